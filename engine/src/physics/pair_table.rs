//! The pairs of one set of positions within the kernel support, with their kernel
//! gradient (and value), computed once and read by every batched pass at those positions.
//!
//! A Verlet step sweeps the pairs twice at the same positions x^{n+1}: the continuity
//! pass at the half-step velocities, then the force sweep at the new densities. Both
//! need the same pairs within the support (the lists carry a skin of 0.45h: about a
//! third of their entries lie beyond it) and the same W′(r)/r, a square root, a division
//! and the kernel's polynomial per pair. The table keeps, for each fluid particle i, its
//! fluid neighbours j > i within the support and its wall neighbours within the support,
//! in list order, with W′(r)/r and (for the corrected schemes' moments) W, so the second
//! pass reads them instead of computing them again. The values are the ones the passes
//! computed themselves before (same expressions, same order): the results are unchanged
//! bit for bit.

use super::Fields;
use super::pairs::{BATCH, Scale, Sums, each_range};
use crate::lanes::{Backend, Isa, Pass, Plain};
use crate::par::range_len;
use crate::space::{Space, norm2, separation};
use nalgebra::Vector2;

// the build's compaction masks its indices with BATCH − 1
const _: () = assert!(BATCH.is_power_of_two());

/// One contiguous range of fluid particles' pairs (built by one task). Aligned to 128
/// bytes (two cache lines, the pair the prefetcher fetches together): the ranges sit side
/// by side in one array, each built by its own thread, and their vectors' lengths change
/// at every push; without it two ranges' fields shared a cache line (measured, sph dam
/// break on two threads, six rounds interleaved: median 1.104 → 1.058 s; one thread
/// unchanged).
///
/// Its invariant, which the batched passes' scatters rely on to index their sum arrays
/// without a bounds check: every fluid neighbour j of particle `first + k` has
/// `first + k < j < reach`. [`Part::build_with`] establishes it (the entries come from
/// the lists' `above(i)`, and `reach` grows past every kept j) and is the only writer of
/// these fields, which are private to this module.
#[derive(Clone, Debug, Default)]
#[repr(align(128))]
pub struct Part {
    /// The first particle of the range.
    first: usize,
    /// One past the largest particle index the range's pairs touch (its own particles
    /// and its fluid neighbours j > i): a batched pass's sums for the range cover
    /// `first..reach`. With the particles in cell order that is the range and a fringe
    /// of about one row of cells, not every particle above it.
    reach: usize,
    /// Start of particle `first + k`'s fluid pairs in `j`/`gw_r`/`w` (one more entry than
    /// particles).
    fluid_start: Vec<u32>,
    /// Fluid neighbour j > i.
    j: Vec<u32>,
    /// W′(r)/r of the fluid pair.
    gw_r: Vec<f64>,
    /// W of the fluid pair (only when the table is built with kernel values).
    w: Vec<f64>,
    /// Start of particle `first + k`'s wall pairs.
    wall_start: Vec<u32>,
    /// Wall neighbour (index into the particle arrays).
    wall_j: Vec<u32>,
    /// W′(r)/r of the wall pair.
    wall_gw_r: Vec<f64>,
    /// The space the pairs' separations are taken in (the batched passes read it).
    space: Space,
    /// The largest kernel support of the range's particles (see [`Space::around`]).
    support: f64,
}

/// The fluid pairs of one particle: neighbours j > i, W′(r)/r and (if built) W.
pub struct FluidPairs<'a> {
    /// Neighbour indices.
    pub j: &'a [u32],
    /// W′(r)/r.
    pub gw_r: &'a [f64],
    /// W (empty unless the table holds kernel values).
    pub w: &'a [f64],
}

impl Part {
    /// The first particle of the range.
    #[inline(always)]
    pub fn first(&self) -> usize {
        self.first
    }

    /// One past the largest particle index the range's pairs touch (see [`Part`]'s
    /// invariant): its sums cover `first()..reach()`.
    #[inline(always)]
    pub fn reach(&self) -> usize {
        self.reach
    }

    /// Number of particles in the range.
    pub fn len(&self) -> usize {
        self.fluid_start.len().saturating_sub(1)
    }

    /// Is the range empty?
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The fluid pairs of particle `first + k`.
    #[inline(always)]
    pub fn fluid(&self, k: usize) -> FluidPairs<'_> {
        self.fluid_of::<true>(k)
    }

    /// [`Part::fluid`], with the kernel values only with `VALUES` (`w` empty without: a
    /// pass that does not read them skips their slice's check).
    #[inline(always)]
    pub fn fluid_of<const VALUES: bool>(&self, k: usize) -> FluidPairs<'_> {
        let (a, b) = (
            self.fluid_start[k] as usize,
            self.fluid_start[k + 1] as usize,
        );
        FluidPairs {
            j: &self.j[a..b],
            gw_r: &self.gw_r[a..b],
            w: if !VALUES || self.w.is_empty() {
                &[]
            } else {
                &self.w[a..b]
            },
        }
    }

    /// Note the space the pairs are taken in and the range's largest support (apart from
    /// the build's loop, whose inlining it would change).
    #[inline(never)]
    fn set_space(&mut self, f: &Fields<'_>, range: std::ops::Range<usize>) {
        self.space = f.space;
        // only a periodic box's pairs ask for it
        self.support = if f.space.is_periodic() {
            range.map(|i| f.kernel.support(f.h[i])).fold(0.0, f64::max)
        } else {
            0.0
        };
    }

    /// The space the pairs of a particle at `x` take their separations in
    /// ([`Space::around`] with the range's largest support).
    #[inline(always)]
    pub fn space_around(&self, x: Vector2<f64>) -> Space {
        *self.space.around(x, self.support)
    }

    /// Is the space the pairs' separations are taken in periodic?
    #[inline(always)]
    pub fn periodic(&self) -> bool {
        self.space.is_periodic()
    }

    /// The wall pairs of particle `first + k`: (indices, W′(r)/r).
    #[inline(always)]
    pub fn walls(&self, k: usize) -> (&[u32], &[f64]) {
        let (a, b) = (self.wall_start[k] as usize, self.wall_start[k + 1] as usize);
        (&self.wall_j[a..b], &self.wall_gw_r[a..b])
    }

    /// Fill with the pairs of particles `range`, their candidates compacted on `isa`'s
    /// lanes, the kernel's shape chosen once per build. In a periodic box a particle by a
    /// side takes its separations' minimum image; the bulk (and an open space) the plain
    /// differences.
    #[inline(always)]
    fn build<I: Isa>(
        &mut self,
        isa: I,
        f: &Fields<'_>,
        range: std::ops::Range<usize>,
        values: bool,
    ) {
        crate::kernel::with_shape!(f.kernel, 2, shape => {
            if f.space.is_periodic() {
                self.build_with::<I, true>(isa, f, range, values, shape)
            } else {
                self.build_with::<I, false>(isa, f, range, values, shape)
            }
        })
    }

    /// [`Part::build`] with the kernel's shape f(q), f′(q) known at compile time. Per
    /// block of a list: the fluid pairs above i within the support are compacted without
    /// a branch (by `compact`: [`compact`], or its AVX2 twin), then their kernel values
    /// computed in a loop the compiler vectorises; a block that holds walls is read again
    /// for its wall pairs within the support.
    #[inline(always)]
    fn build_with<I: Isa, const PERIODIC: bool>(
        &mut self,
        isa: I,
        f: &Fields<'_>,
        range: std::ops::Range<usize>,
        values: bool,
        shape: impl Fn(f64) -> (f64, f64),
    ) {
        self.first = range.start;
        self.reach = range.end;
        for v in [&mut self.fluid_start, &mut self.wall_start] {
            v.clear();
            v.push(0);
        }
        self.j.clear();
        self.gw_r.clear();
        self.w.clear();
        self.wall_j.clear();
        self.wall_gw_r.clear();
        let mut cand: Candidates = ([0u32; BATCH], [0.0f64; BATCH]);
        for i in range {
            let Scale {
                inv_h,
                s2,
                sigma,
                c,
            } = Scale::of(f.kernel, f.h[i]);
            // positions from their own array (16 bytes a particle, not the packed 64)
            let xi = f.x[i];
            for block in f.neighbours.above(i).chunks(BATCH) {
                // the fluid pairs first, compacted without a branch; whether the block
                // holds walls is noted on the way, and only then is it read again for
                // them (a wall push in this loop spilled its registers at every
                // candidate); j > i holds for every entry of `above(i)`
                debug_assert!(block.iter().all(|&j| j as usize > i));
                let (n, walls) = if PERIODIC && f.space.around(xi, s2.sqrt()).is_periodic() {
                    compact::<I, true>(isa, (xi, f.space), (f.x, f.n_fluid), block, s2, &mut cand)
                } else {
                    compact::<I, false>(isa, (xi, f.space), (f.x, f.n_fluid), block, s2, &mut cand)
                };
                let (cj, cr2) = &cand;
                if walls {
                    self.wall_pairs::<PERIODIC>(f, xi, block, (inv_h, s2, c), &shape);
                }
                // with W: the kernel's loop before the index copy (after it the same
                // instructions ran 4% slower, measured)
                if values {
                    self.kernel_values::<true>(&cr2[..n], (inv_h, sigma, c), &shape);
                }
                self.push_indices(cj, n);
                if !values {
                    self.kernel_values::<false>(&cr2[..n], (inv_h, sigma, c), &shape);
                }
            }
            self.fluid_start.push(self.j.len() as u32);
            self.wall_start.push(self.wall_j.len() as u32);
        }
        // past every kept j: one pass over the indices, which the compiler vectorises
        // (a maximum per block of a list took 5% of the build's instructions, counted)
        if let Some(&j) = self.j.iter().max() {
            self.reach = self.reach.max(j as usize + 1);
        }
    }

    /// A block's wall pairs within the support (`inv_h`, s², the gradient's factor c)
    /// into the wall lists, in the block's order.
    #[inline(always)]
    fn wall_pairs<const PERIODIC: bool>(
        &mut self,
        f: &Fields<'_>,
        xi: Vector2<f64>,
        block: &[u32],
        (inv_h, s2, c): (f64, f64, f64),
        shape: &impl Fn(f64) -> (f64, f64),
    ) {
        let nf = f.n_fluid;
        for &j in block.iter().filter(|&&j| j as usize >= nf) {
            let d = if PERIODIC {
                f.space.separation_of(xi, f.x[j as usize])
            } else {
                crate::space::separation_of(xi, f.x[j as usize])
            };
            let r2 = d.norm_squared();
            if r2 < s2 && r2 > 0.0 {
                let inv_r = 1.0 / r2.sqrt();
                self.wall_j.push(j);
                self.wall_gw_r.push(c * shape(r2 * inv_r * inv_h).1 * inv_r);
            }
        }
    }

    /// The kept fluid pairs' W′(r)/r (and with `VALUES` their W) from their r², written
    /// straight into the table's spare capacity (through arrays and a copy it cost two
    /// `memcpy` calls per block; W computed for nothing cost sph's step 3% more
    /// instructions, counted).
    #[inline(always)]
    fn kernel_values<const VALUES: bool>(
        &mut self,
        r2s: &[f64],
        (inv_h, sigma, c): (f64, f64, f64),
        shape: &impl Fn(f64) -> (f64, f64),
    ) {
        let n = r2s.len();
        if !VALUES {
            self.gw_r.extend(r2s.iter().map(|&r2| {
                let inv_r = 1.0 / r2.sqrt();
                c * shape(r2 * inv_r * inv_h).1 * inv_r
            }));
            return;
        }
        let (g0, w0) = (self.gw_r.len(), self.w.len());
        self.gw_r.reserve(n);
        self.w.reserve(n);
        let cg = &mut self.gw_r.spare_capacity_mut()[..n];
        let cw = &mut self.w.spare_capacity_mut()[..n];
        for k in 0..n {
            let r2 = r2s[k];
            let inv_r = 1.0 / r2.sqrt();
            let (wf, df) = shape(r2 * inv_r * inv_h);
            cg[k].write(c * df * inv_r);
            cw[k].write(sigma * wf);
        }
        // SAFETY: the n entries past each length were written just above (within the
        // capacity reserved for them)
        unsafe {
            self.gw_r.set_len(g0 + n);
            self.w.set_len(w0 + n);
        }
    }

    /// The first `n` of a block's compacted indices appended, as one copy of the whole
    /// candidate array (a fixed size, which the compiler writes as vector moves):
    /// `extend_from_slice` of n called `memcpy` for each block (1% of an sph run,
    /// sampled).
    #[inline(always)]
    fn push_indices(&mut self, cj: &[u32; BATCH], n: usize) {
        let j0 = self.j.len();
        self.j.reserve(BATCH);
        let spare = &mut self.j.spare_capacity_mut()[..BATCH];
        for (s, &c) in spare.iter_mut().zip(cj) {
            s.write(c);
        }
        // the kept candidates are the block's (at most BATCH)
        assert!(n <= BATCH);
        // SAFETY: BATCH ≥ n entries past the length were written just above (within the
        // capacity reserved for them)
        unsafe { self.j.set_len(j0 + n) };
    }
}

/// The candidates' indices and r², compacted.
type Candidates = ([u32; BATCH], [f64; BATCH]);

/// Compact the fluid candidates of `block` (particle indices) within the support of a
/// particle at `xi` (0 < r² < `s2`, j < `nf`) into `c` (their indices and r²), in block
/// order, on `isa`'s lanes (the rest of the block, under a group, on the plain path);
/// returns how many, and whether the block holds walls (j ≥ `nf`). Separations of `x`
/// in `space` with `PERIODIC`, else plain differences. Same entries, same order, same
/// bits on every backend (r² = dx·dx + dy·dy, the same IEEE operations in every lane).
#[inline(always)]
fn compact<I: Isa, const PERIODIC: bool>(
    isa: I,
    (xi, space): (Vector2<f64>, Space),
    (x, nf): (&[Vector2<f64>], usize),
    block: &[u32],
    s2: f64,
    c: &mut Candidates,
) -> (usize, bool) {
    assert!(block.len() <= BATCH);
    let whole = block.len() - block.len() % I::WIDTH;
    let (n, walls) =
        compact_groups::<I, PERIODIC>(isa, (xi, space), (x, nf), &block[..whole], s2, c, 0);
    if whole == block.len() {
        return (n, walls);
    }
    let rest = &block[whole..];
    let (m, w) = compact_groups::<Plain, PERIODIC>(Plain, (xi, space), (x, nf), rest, s2, c, n);
    (n + m, walls | w)
}

/// [`compact`]'s groups (`block` a whole number of them), from entry `start` of `c` on
/// (`start + block.len()` ≤ [`BATCH`]): per group one test of the indices, the positions
/// into lanes, r² and one mask of the three conditions, the kept lanes stored at the
/// front of a whole group's store (the next store starts where the kept ones end).
#[inline(always)]
fn compact_groups<I: Isa, const PERIODIC: bool>(
    isa: I,
    (xi, space): (Vector2<f64>, Space),
    (x, nf): (&[Vector2<f64>], usize),
    block: &[u32],
    s2: f64,
    c: &mut Candidates,
    start: usize,
) -> (usize, bool) {
    assert!(start + block.len() <= BATCH);
    let all = (1u32 << I::WIDTH) - 1;
    let xi = [isa.splat(xi.x), isa.splat(xi.y)];
    let (lim, zero) = (isa.splat(s2), isa.splat(0.0));
    let (cj, cr2) = (c.0.as_mut_ptr(), c.1.as_mut_ptr());
    let (mut n, mut walls) = (start, false);
    for js in block.chunks_exact(I::WIDTH) {
        let fluid = isa.below(js, nf);
        walls |= fluid != all;
        let xj = isa.positions(x, js);
        let d = if PERIODIC {
            space.separation(xi, xj)
        } else {
            separation(xi, xj)
        };
        let r2 = norm2(d);
        let keep = fluid & isa.less(r2, lim) & isa.less(zero, r2);
        // SAFETY: n ≤ start + the candidates before this group (at most all of them
        // kept), so a group's writes at n end at or before start + block.len() ≤ BATCH,
        // the arrays' length (asserted); both pointers come from one borrow of each array
        unsafe {
            isa.put_kept(cj.add(n), js, keep);
            isa.put_kept_f64(cr2.add(n), r2, keep);
        }
        n += keep.count_ones() as usize;
    }
    (n - start, walls)
}

/// The pairs within the support of every fluid particle at one set of positions, in
/// [`crate::par::RANGES`] contiguous ranges (see the module docs). Whoever moves the particles
/// must [`PairTable::invalidate`] it; a batched pass builds it when it is not fresh.
#[derive(Clone, Debug, Default)]
pub struct PairTable {
    parts: Vec<Part>,
    /// The batched passes' per-range sum arrays, kept from step to step so that a step
    /// allocates (and faults in) none of them anew.
    sums: Sums,
    /// Fluid particles the table was built for.
    n_fluid: usize,
    /// Holds W beside W′(r)/r.
    values: bool,
    /// Built for the current positions.
    fresh: bool,
}

impl PairTable {
    /// The table of the current positions, built with kernel values W if `values`.
    pub fn of(f: &Fields<'_>, values: bool) -> PairTable {
        let mut t = PairTable::default();
        t.build(f, values);
        t
    }

    /// [`PairTable::of`] on the plain path whatever the CPU (the tests compare the
    /// AVX2 twin's table with it).
    #[cfg(test)]
    pub(crate) fn of_plain(f: &Fields<'_>, values: bool) -> PairTable {
        let mut t = PairTable::default();
        t.build_on(f, values, Backend::Plain);
        t
    }

    /// Do both tables hold the same pairs with the same values, bit for bit?
    #[cfg(test)]
    pub(crate) fn same_bits(&self, other: &PairTable) -> bool {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        self.parts.len() == other.parts.len()
            && self.parts.iter().zip(&other.parts).all(|(a, b)| {
                (a.first, a.reach) == (b.first, b.reach)
                    && a.fluid_start == b.fluid_start
                    && a.j == b.j
                    && bits(&a.gw_r) == bits(&b.gw_r)
                    && bits(&a.w) == bits(&b.w)
                    && a.wall_start == b.wall_start
                    && a.wall_j == b.wall_j
                    && bits(&a.wall_gw_r) == bits(&b.wall_gw_r)
            })
    }

    /// Number of fluid and wall pairs in the table.
    #[cfg(test)]
    pub(crate) fn pairs(&self) -> (usize, usize) {
        let fluid = self.parts.iter().map(|p| p.j.len()).sum();
        (fluid, self.parts.iter().map(|p| p.wall_j.len()).sum())
    }

    /// Free the table and its sum arrays (the next batched pass builds it again): for
    /// a caller that needs the memory more than the reuse, see
    /// [`crate::simulation::Simulation::release_scratch`].
    pub fn release(&mut self) {
        *self = PairTable::default();
    }

    /// Mark the table stale (the particles moved).
    pub fn invalidate(&mut self) {
        self.fresh = false;
    }

    /// Build it for the current positions unless it is fresh and holds what is needed
    /// (`values`: W too).
    pub fn ensure(&mut self, f: &Fields<'_>, values: bool) {
        if !(self.fresh && self.n_fluid == f.n_fluid && (self.values || !values)) {
            self.build(f, values);
        }
    }

    /// Build it for the current positions (in parallel, one task per range, see
    /// [`each_range`]).
    pub fn build(&mut self, f: &Fields<'_>, values: bool) {
        self.build_on(f, values, f.backend);
    }

    /// [`PairTable::build`], on `backend`'s lanes.
    fn build_on(&mut self, f: &Fields<'_>, values: bool, backend: Backend) {
        let nf = f.n_fluid;
        let chunk = range_len(nf);
        let ranges: Vec<_> = (0..nf.div_ceil(chunk))
            .map(|t| t * chunk..((t + 1) * chunk).min(nf))
            .collect();
        self.parts.resize_with(ranges.len(), Part::default);
        each_range(&ranges, &mut self.parts, &|range, part| {
            part.set_space(f, range.clone());
            backend.run(Build {
                part,
                f,
                range: range.clone(),
                values,
            })
        });
        self.n_fluid = nf;
        self.values = values;
        self.fresh = true;
    }

    /// The ranges, in particle order.
    pub fn parts(&self) -> &[Part] {
        &self.parts
    }

    /// The sum arrays the batched passes fill for the ranges.
    pub(crate) fn sums(&self) -> &Sums {
        &self.sums
    }

    /// The ranges and the sum arrays the batched passes fill for them.
    pub(crate) fn parts_and_sums(&mut self) -> (&[Part], &mut Sums) {
        (&self.parts, &mut self.sums)
    }
}

/// A range's build on a backend's lanes ([`Part::build`]).
struct Build<'a, 'f> {
    part: &'a mut Part,
    f: &'a Fields<'f>,
    range: std::ops::Range<usize>,
    values: bool,
}

impl Pass for Build<'_, '_> {
    type Output = ();

    #[inline(always)]
    fn run<I: Isa>(self, isa: I) {
        self.part.build(isa, self.f, self.range, self.values)
    }
}
