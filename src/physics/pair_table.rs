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
use super::pairs::{BATCH, RANGES, Scale, Sums};
use crate::kernel::Kernel;
use rayon::prelude::*;

// the build's compaction masks its indices with BATCH − 1
const _: () = assert!(BATCH.is_power_of_two());

/// One contiguous range of fluid particles' pairs (built by one task). Aligned to 128
/// bytes (two cache lines, the pair the prefetcher fetches together): the ranges sit side
/// by side in one array, each built by its own thread, and their vectors' lengths change
/// at every push; without it two ranges' fields shared a cache line (measured, sph dam
/// break on two threads, six rounds interleaved: median 1.104 → 1.058 s; one thread
/// unchanged).
#[derive(Clone, Debug, Default)]
#[repr(align(128))]
pub struct Part {
    /// The first particle of the range.
    pub first: usize,
    /// One past the largest particle index the range's pairs touch (its own particles
    /// and its fluid neighbours j > i): a batched pass's sums for the range cover
    /// `first..reach`. With the particles in cell order that is the range and a fringe
    /// of about one row of cells, not every particle above it.
    pub reach: usize,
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
        let (a, b) = (
            self.fluid_start[k] as usize,
            self.fluid_start[k + 1] as usize,
        );
        FluidPairs {
            j: &self.j[a..b],
            gw_r: &self.gw_r[a..b],
            w: if self.w.is_empty() {
                &[]
            } else {
                &self.w[a..b]
            },
        }
    }

    /// The wall pairs of particle `first + k`: (indices, W′(r)/r).
    #[inline(always)]
    pub fn walls(&self, k: usize) -> (&[u32], &[f64]) {
        let (a, b) = (self.wall_start[k] as usize, self.wall_start[k + 1] as usize);
        (&self.wall_j[a..b], &self.wall_gw_r[a..b])
    }

    /// Fill with the pairs of particles `range`.
    #[inline(always)]
    fn build(&mut self, f: &Fields<'_>, range: std::ops::Range<usize>, values: bool) {
        match f.kernel {
            Kernel::CubicSpline => {
                self.build_with(f, range, values, |q| Kernel::CubicSpline.shape(q, 2))
            }
            Kernel::QuinticSpline => {
                self.build_with(f, range, values, |q| Kernel::QuinticSpline.shape(q, 2))
            }
            Kernel::Gaussian => self.build_with(f, range, values, |q| Kernel::Gaussian.shape(q, 2)),
            Kernel::WendlandC2 => {
                self.build_with(f, range, values, |q| Kernel::WendlandC2.shape(q, 2))
            }
        }
    }

    /// [`Part::build`] compiled for AVX2 (see [`crate::simd`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn build_avx2(&mut self, f: &Fields<'_>, range: std::ops::Range<usize>, values: bool) {
        self.build(f, range, values)
    }

    /// [`Part::build`] with the kernel's shape f(q), f′(q) known at compile time. Per
    /// block of a list: the fluid pairs above i within the support are compacted without
    /// a branch, then their kernel values computed in a loop the compiler vectorises;
    /// a block that holds walls is read again for its wall pairs within the support.
    #[inline(always)]
    fn build_with(
        &mut self,
        f: &Fields<'_>,
        range: std::ops::Range<usize>,
        values: bool,
        shape: impl Fn(f64) -> (f64, f64),
    ) {
        let nf = f.n_fluid;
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
        let (mut cj, mut cr2) = ([0u32; BATCH], [0.0f64; BATCH]);
        let (mut cg, mut cw) = ([0.0f64; BATCH], [0.0f64; BATCH]);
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
                // candidate)
                let mut n = 0;
                let mut walls = false;
                for &j in block {
                    let ju = j as usize;
                    let xij = xi - f.x[ju];
                    let r2 = xij.norm_squared();
                    // n < block.len() ≤ BATCH (a power of two) here: the mask changes
                    // no index, and spares a bounds check per candidate
                    cj[n & (BATCH - 1)] = j;
                    cr2[n & (BATCH - 1)] = r2;
                    // j > i holds for every entry of `above(i)`
                    debug_assert!(ju > i);
                    walls |= ju >= nf;
                    n += usize::from(ju < nf && r2 < s2 && r2 > 0.0);
                }
                if walls {
                    for &j in block.iter().filter(|&&j| j as usize >= nf) {
                        let r2 = (xi - f.x[j as usize]).norm_squared();
                        if r2 < s2 && r2 > 0.0 {
                            let inv_r = 1.0 / r2.sqrt();
                            self.wall_j.push(j);
                            self.wall_gw_r.push(c * shape(r2 * inv_r * inv_h).1 * inv_r);
                        }
                    }
                }
                for k in 0..n {
                    let r2 = cr2[k];
                    let inv_r = 1.0 / r2.sqrt();
                    let (wf, df) = shape(r2 * inv_r * inv_h);
                    cg[k] = c * df * inv_r;
                    cw[k] = sigma * wf;
                }
                if let Some(&j) = cj[..n].iter().max() {
                    self.reach = self.reach.max(j as usize + 1);
                }
                self.j.extend_from_slice(&cj[..n]);
                self.gw_r.extend_from_slice(&cg[..n]);
                if values {
                    self.w.extend_from_slice(&cw[..n]);
                }
            }
            self.fluid_start.push(self.j.len() as u32);
            self.wall_start.push(self.wall_j.len() as u32);
        }
    }
}

/// The pairs within the support of every fluid particle at one set of positions, in
/// [`RANGES`] contiguous ranges (see the module docs). Whoever moves the particles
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

    /// Build it for the current positions (in parallel, one task per range).
    pub fn build(&mut self, f: &Fields<'_>, values: bool) {
        let nf = f.n_fluid;
        let chunk = nf.div_ceil(RANGES).max(1);
        let ranges = nf.div_ceil(chunk);
        self.parts.resize_with(ranges, Part::default);
        self.parts.par_iter_mut().enumerate().for_each(|(t, part)| {
            let range = t * chunk..((t + 1) * chunk).min(nf);
            #[cfg(target_arch = "x86_64")]
            if crate::simd::avx2() {
                // SAFETY: the twin's only requirement is a CPU with AVX2, checked on the
                // line above (see crate::simd)
                return unsafe { part.build_avx2(f, range.clone(), values) };
            }
            part.build(f, range, values)
        });
        self.n_fluid = nf;
        self.values = values;
        self.fresh = true;
    }

    /// The ranges, in particle order.
    pub fn parts(&self) -> &[Part] {
        &self.parts
    }

    /// The ranges and the sum arrays the batched passes fill for them.
    pub(crate) fn parts_and_sums(&mut self) -> (&[Part], &mut Sums) {
        (&self.parts, &mut self.sums)
    }
}
