//! Neighbour search on a uniform cell grid, in parallel with rayon.
//!
//! Gather form with variable smoothing length: the neighbours of particle i are all j
//! (i itself included) with |x_i − x_j| < r_i, where r_i is i's own search radius
//! (κ h_i for the kernel in use). The grid's cell edge is half the largest radius, so
//! every neighbour of i lies in the 5^d cells around i's cell. Lists are stored compressed,
//! back to back in one index array per block of [`CHUNK`] particles (the blocks the
//! parallel search fills: kept as they are, the search never holds the lists twice). Each
//! list holds its entries j ≤ i
//! first, then j > i, each part ordered by cell and then by index, so a search is
//! deterministic whatever the number of threads.
//!
//! [`Neighbours::brute_force`] is the O(n²) oracle the tests compare against.

use crate::lanes::{Backend, Isa, Pass, Plain};
use crate::space::{norm2, separation};
use nalgebra::{SVector, Vector2};
use rayon::prelude::*;

/// Candidates tested at a time in [`CellGrid::gather`].
const ROW: usize = 32;

/// Particles per parallel work item of the search.
const CHUNK: usize = 256;

/// Particles per parallel work item of the grid's per-particle loops (bounding box,
/// cell keys, positions in cell order).
const GRID_TASK: usize = 2048;

/// The cell key of a particle in no cell (a non-finite position).
const NO_CELL: u32 = u32::MAX;

/// Neighbour lists of every particle, compressed per block of [`CHUNK`] particles. Each
/// list holds its entries j ≤ i first and j > i after them ([`Neighbours::above`]: a pass
/// that visits each pair once, from its lower index, reads only that part).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Neighbours {
    /// Per block of [`CHUNK`] particles: their lists back to back.
    chunks: Vec<Vec<u32>>,
    /// Per particle, within its block's array: where its list starts, where its
    /// entries j > i start, where it ends.
    spans: Vec<[u32; 3]>,
}

/// A list's span in its block's array: its start, the start of its entries j > i (`low`
/// entries after the start), its end.
fn span(start: usize, low: usize, end: usize) -> [u32; 3] {
    let at = |k: usize| u32::try_from(k).expect("a block of lists holds < 2^32 entries");
    [at(start), at(start + low), at(end)]
}

/// Reorder `list` (particle i's) so the entries j ≤ i come first, each part in its
/// original order; returns how many are ≤ i. (For lists built by hand; the search sorts
/// its candidates so as it keeps them, [`Block::fill`].)
fn split_at_self(list: &mut [u32], i: usize, scratch: &mut Vec<u32>) -> usize {
    // without a branch per entry (j ≤ i is a coin toss to a branch predictor): each
    // entry is written to both ends of the scratch and kept at the one it belongs to
    let n = list.len();
    scratch.clear();
    scratch.resize(2 * n, 0);
    let (lower, upper) = scratch.split_at_mut(n);
    let (mut a, mut b) = (0, 0);
    for &j in list.iter() {
        let high = usize::from(j as usize > i);
        lower[a] = j;
        upper[b] = j;
        a += 1 - high;
        b += high;
    }
    list[..a].copy_from_slice(&lower[..a]);
    list[a..].copy_from_slice(&upper[..b]);
    a
}

/// Neighbour lists as the schemes read them ([`crate::scheme::Cloud`]): particle i's
/// list, its entries j ≤ i first. [`Neighbours`] holds every particle's; a pass over a
/// subset of the particles (the surface band, [`crate::physics::surface_tension`]) keeps
/// its own.
pub trait Lists: Sync {
    /// The neighbours of particle `i`, as indices.
    fn of(&self, i: usize) -> &[u32];
}

impl Lists for Neighbours {
    #[inline]
    fn of(&self, i: usize) -> &[u32] {
        Neighbours::of(self, i)
    }
}

impl Neighbours {
    /// The neighbours of particle `i` (including `i`), as indices.
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        let [a, _, b] = self.spans[i];
        &self.chunks[i / CHUNK][a as usize..b as usize]
    }

    /// The neighbours j > i of particle `i` (the tail of [`Neighbours::of`]).
    #[inline]
    pub fn above(&self, i: usize) -> &[u32] {
        let [_, a, b] = self.spans[i];
        &self.chunks[i / CHUNK][a as usize..b as usize]
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.spans.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Total number of (i, j) pairs over all lists.
    pub fn pairs(&self) -> usize {
        self.chunks.iter().map(Vec::len).sum()
    }

    /// Build the lists from explicit per-particle lists (each sorted or not).
    pub fn from_lists(lists: Vec<Vec<u32>>) -> Self {
        let mut chunks: Vec<Vec<u32>> = Vec::new();
        let mut spans = Vec::with_capacity(lists.len());
        let mut scratch = Vec::new();
        for (i, l) in lists.into_iter().enumerate() {
            if i % CHUNK == 0 {
                chunks.push(Vec::new());
            }
            let block = chunks.last_mut().expect("a block was pushed");
            let start = block.len();
            block.extend_from_slice(&l);
            let low = split_at_self(&mut block[start..], i, &mut scratch);
            spans.push(span(start, low, block.len()));
        }
        Neighbours { chunks, spans }
    }

    /// Lists searched over `n` particles and their periodic images (particles `n..`,
    /// image k of particle `image_of[k]`, see [`crate::space::Space::images`]) made the
    /// `n` particles' lists: each image entry becomes its particle, the lists of the
    /// images are dropped, and each list is split again into its entries j ≤ i and j > i.
    /// A box at least twice the search radius wide holds no pair twice (the scene
    /// checks it), so no entry repeats.
    pub fn fold_images(&mut self, n: usize, image_of: &[u32]) {
        self.spans.truncate(n);
        let blocks = n.div_ceil(CHUNK);
        self.chunks.truncate(blocks);
        if let Some(last) = self.spans.last() {
            let end = last[2] as usize;
            if let Some(c) = self.chunks.last_mut() {
                c.truncate(end);
            }
        }
        self.chunks
            .par_iter_mut()
            .zip(self.spans.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (block, spans))| {
                let mut scratch = Vec::new();
                for (k, sp) in spans.iter_mut().enumerate() {
                    let i = c * CHUNK + k;
                    let (a, b) = (sp[0] as usize, sp[2] as usize);
                    let list = &mut block[a..b];
                    for j in list.iter_mut() {
                        if *j as usize >= n {
                            *j = image_of[*j as usize - n];
                        }
                    }
                    let low = split_at_self(list, i, &mut scratch);
                    *sp = span(a, low, b);
                }
            });
    }

    /// The O(n²) reference search with the same predicate as [`Neighbours::search`].
    pub fn brute_force<const D: usize>(x: &[SVector<f64, D>], radius: &[f64]) -> Self {
        assert_eq!(x.len(), radius.len());
        let lists = (0..x.len())
            .map(|i| {
                let r2 = radius[i] * radius[i];
                (0..x.len())
                    .filter(|&j| crate::space::separation_in(&x[j], &x[i]).norm_squared() < r2)
                    .map(|j| j as u32)
                    .collect()
            })
            .collect();
        Self::from_lists(lists)
    }

    /// Grid search: the neighbours of i are the j with |x_i − x_j| < `radius[i]`.
    ///
    /// Radii must be positive and finite and positions finite (the callers validate
    /// them); a non-finite position is never anyone's neighbour but its own.
    pub fn search<const D: usize>(x: &[SVector<f64, D>], radius: &[f64]) -> Self {
        Self::search_with_sources(x, radius, x.len())
    }

    /// [`Neighbours::search`], except that the lists of particles `sources..` hold only
    /// neighbours below `sources` (with particles stored fluid first and
    /// `sources = n_fluid`: a wall particle's list holds its fluid neighbours only, the
    /// only ones the wall condition sums over). Particles below `sources` get full lists.
    pub fn search_with_sources<const D: usize>(
        x: &[SVector<f64, D>],
        radius: &[f64],
        sources: usize,
    ) -> Self {
        Self::search_counting(x, radius, sources, 0.0).0
    }

    /// [`Neighbours::search_with_sources`], and for each particle i < `sources` how many
    /// of its neighbours j ≠ i lie within `inner` (≤ its radius) of it, strictly (0 for
    /// the others): counted in the search's own distance tests, at no extra pass over
    /// the lists.
    pub fn search_counting<const D: usize>(
        x: &[SVector<f64, D>],
        radius: &[f64],
        sources: usize,
        inner: f64,
    ) -> (Self, Vec<u32>) {
        let mut nb = Neighbours::default();
        let mut scratch = Search::default();
        nb.search_counting_into(&mut scratch, x, radius, sources, inner, Backend::best());
        (nb, scratch.counts)
    }

    /// [`Neighbours::search_counting`] into these lists' storage and `scratch`'s (the
    /// cell grid, its sort, the counts, then in [`Search::counts`]): every array is
    /// cleared and filled again, so a repeated search writes to memory it already holds
    /// instead of allocating and faulting in fresh pages. (Measured, sph dam break on two
    /// threads to t = 0.6 s: the arrays freed after a search went back to the allocator
    /// of the pool thread that made them, which returned their pages to the system, and
    /// the next search faulted them in again: 30,000–88,000 page faults, against 6,457
    /// on one thread, and up to 1.0 s of system time; now about 2,300.)
    pub fn search_counting_into<const D: usize>(
        &mut self,
        scratch: &mut Search<D>,
        x: &[SVector<f64, D>],
        radius: &[f64],
        sources: usize,
        inner: f64,
        backend: Backend,
    ) {
        self.search_on(scratch, x, radius, sources, inner, (backend, false));
    }

    /// [`Neighbours::search_counting_into`], its 2D candidates tested on `backend`'s
    /// lanes ([`lane_row`]), or every row by the reference [`plain_row`] if `reference`
    /// (the tests compare the two).
    fn search_on<const D: usize>(
        &mut self,
        scratch: &mut Search<D>,
        x: &[SVector<f64, D>],
        radius: &[f64],
        sources: usize,
        inner: f64,
        (backend, reference): (Backend, bool),
    ) {
        let Search { grid, counts } = scratch;
        grid.rebuild(x, radius);
        let grid = &*grid;
        let n = x.len();
        let inner2 = inner * inner;
        let blocks = n.div_ceil(CHUNK);
        self.chunks.truncate(blocks);
        self.chunks.resize_with(blocks, Vec::new);
        self.spans.clear();
        self.spans.resize(n, [0; 3]);
        counts.clear();
        counts.resize(n, 0);
        self.chunks
            .par_iter_mut()
            .zip(self.spans.par_chunks_mut(CHUNK))
            .zip(counts.par_chunks_mut(CHUNK))
            .enumerate()
            // one task per block: rayon's default split left each thread a contiguous
            // quarter or half of the blocks, and with the wall particles' blocks (short
            // lists, fluid neighbours only) all at the end one thread had most of the
            // work (measured, sph dam break on two threads to t = 0.2 s, medians of four
            // interleaved rounds: the search term 0.150 -> 0.137 s)
            .with_max_len(1)
            .for_each(|(c, ((idx, spans), counts))| {
                let lo = c * CHUNK;
                idx.clear();
                if idx.capacity() == 0 {
                    // a fluid particle's list holds about 32 entries at the shipped
                    // cases' h and skin: room for 48 spares most blocks a growth (a
                    // copy of the block's array) at the first search
                    idx.reserve_exact(spans.len() * 48);
                }
                // the array is kept for the next search with an eighth to spare (the
                // lists' lengths drift between searches); more slack than a quarter
                // (the first search's 48 entries per particle, or a growth's doubling)
                // is given back
                let trim = |idx: &mut Vec<u32>| {
                    let len = idx.len();
                    if idx.capacity() > len + len / 4 {
                        idx.shrink_to(len + len / 8);
                    }
                };
                let block = Block {
                    grid,
                    x,
                    radius,
                    sources,
                    inner2,
                    lo,
                };
                // the 2D candidates on the backend's lanes (the same lists)
                if D == 2 && !reference {
                    backend.run(Fill {
                        block: &block,
                        idx: &mut *idx,
                        spans,
                        counts,
                    });
                } else {
                    block.fill(idx, spans, counts, &PlainRow);
                }
                trim(idx);
            });
    }
}

/// One block of a search: the lists of particles `lo..` (as many as the block holds).
struct Block<'a, const D: usize> {
    grid: &'a CellGrid<D>,
    x: &'a [SVector<f64, D>],
    radius: &'a [f64],
    sources: usize,
    inner2: f64,
    lo: usize,
}

impl<const D: usize> Block<'_, D> {
    /// Append the block's lists to `idx`, their spans and inner counts into `spans` and
    /// `counts` (one per particle of the block), each row of candidates tested by `row`
    /// ([`plain_row`] or its AVX2 twin), which sorts the kept ones into those j ≤ i and
    /// those j > i as it goes (each part in candidate order: what [`split_at_self`]
    /// makes of the whole list, without a second pass over it).
    #[inline(always)]
    fn fill(
        &self,
        idx: &mut Vec<u32>,
        spans: &mut [[u32; 3]],
        counts: &mut [u32],
        row: &impl Row<D>,
    ) {
        let Block {
            grid,
            x,
            radius,
            sources,
            inner2,
            lo,
        } = *self;
        let n = x.len();
        let mut high = Vec::new();
        for (k, (sp, count)) in spans.iter_mut().zip(counts.iter_mut()).enumerate() {
            let i = lo + k;
            let r = radius[i];
            let before = idx.len();
            let below = if i < sources { n } else { sources };
            // the lists of particles `sources..` are not counted
            let inner2 = if i < sources { inner2 } else { 0.0 };
            high.clear();
            let mut inner = grid.gather(x, i, r, below, inner2.min(r * r), idx, &mut high, row);
            // i itself (distance 0) was counted when `inner` > 0
            if inner2 > 0.0 && x[i].iter().all(|v| v.is_finite()) {
                inner -= 1;
            }
            let low = idx.len() - before;
            idx.extend_from_slice(&high);
            *sp = span(before, low, idx.len());
            *count = inner;
        }
    }
}

/// A block's fill with its 2D rows tested on a backend's lanes ([`LaneRow`]).
struct Fill<'a, 'b, const D: usize> {
    block: &'a Block<'b, D>,
    idx: &'a mut Vec<u32>,
    spans: &'a mut [[u32; 3]],
    counts: &'a mut [u32],
}

impl<const D: usize> Pass for Fill<'_, '_, D> {
    type Output = ();

    #[inline(always)]
    fn run<I: Isa>(self, isa: I) {
        self.block
            .fill(self.idx, self.spans, self.counts, &LaneRow(isa))
    }
}

/// What a row of candidates is tested against: kept if j < `below` and r² < `r2`, into
/// the lower part if j ≤ `me` (the particle whose list it is); counted if r² < `inner2`.
#[derive(Clone, Copy)]
struct RowTest {
    below: usize,
    me: usize,
    r2: f64,
    inner2: f64,
}

/// A row's test ([`PlainRow`] or [`LaneRow`]): the kept candidates' indices j ≤ i into
/// `low` and j > i into `high`, each from its start in row order; returns how many
/// candidates (kept or not) lie within the inner radius.
trait Row<const D: usize> {
    /// Test the candidates at `xs` (indices `js`) against the particle at `xi`.
    fn test(
        &self,
        xs: &[SVector<f64, D>],
        js: &[u32],
        xi: &SVector<f64, D>,
        t: RowTest,
        low: &mut Vec<u32>,
        high: &mut Vec<u32>,
    ) -> u32;
}

/// [`plain_row`], in any dimension.
struct PlainRow;

impl<const D: usize> Row<D> for PlainRow {
    #[inline(always)]
    fn test(
        &self,
        xs: &[SVector<f64, D>],
        js: &[u32],
        xi: &SVector<f64, D>,
        t: RowTest,
        low: &mut Vec<u32>,
        high: &mut Vec<u32>,
    ) -> u32 {
        plain_row(xs, js, xi, t, low, high)
    }
}

/// [`lane_row`] on `I`'s lanes for 2D positions ([`plain_row`] in another dimension).
struct LaneRow<I>(I);

impl<I: Isa, const D: usize> Row<D> for LaneRow<I> {
    #[inline(always)]
    fn test(
        &self,
        xs: &[SVector<f64, D>],
        js: &[u32],
        xi: &SVector<f64, D>,
        t: RowTest,
        low: &mut Vec<u32>,
        high: &mut Vec<u32>,
    ) -> u32 {
        if D != 2 {
            return plain_row(xs, js, xi, t, low, high);
        }
        // SAFETY: with D = 2, SVector<f64, D> is the type Vector2<f64>: the same slice
        let xs =
            unsafe { std::slice::from_raw_parts(xs.as_ptr().cast::<Vector2<f64>>(), xs.len()) };
        lane_row(self.0, xs, js, Vector2::new(xi[0], xi[1]), t, (low, high))
    }
}

/// Test up to [`ROW`] candidates (positions `xs`, indices `js`) against a particle at
/// `xi` and append the kept ones to the list's two parts, `low` (j ≤ i) and `high`
/// (j > i), in row order; returns how many candidates lie within the inner radius.
/// Without a branch per candidate (about half of a row's candidates are within r, and
/// j ≤ i is a coin toss, in no order a branch predictor can learn): each candidate is
/// written to both parts of a buffer and kept in the one it belongs to.
#[inline(always)]
fn plain_row<const D: usize>(
    xs: &[SVector<f64, D>],
    js: &[u32],
    xi: &SVector<f64, D>,
    t: RowTest,
    low: &mut Vec<u32>,
    high: &mut Vec<u32>,
) -> u32 {
    let (mut lower, mut upper) = ([0u32; ROW], [0u32; ROW]);
    let (mut a, mut b) = (0, 0);
    let mut count = 0;
    for (p, &j) in xs.iter().zip(js) {
        lower[a] = j;
        upper[b] = j;
        let (l, u, inner) = t.of(p, j, xi);
        a += usize::from(l);
        b += usize::from(u);
        count += u32::from(inner);
    }
    low.extend_from_slice(&lower[..a]);
    high.extend_from_slice(&upper[..b]);
    count
}

impl RowTest {
    /// Candidate j at `p` for the particle at `xi`: kept in the lower part, kept in the
    /// upper part, within the inner radius.
    #[inline(always)]
    fn of<const D: usize>(
        &self,
        p: &SVector<f64, D>,
        j: u32,
        xi: &SVector<f64, D>,
    ) -> (bool, bool, bool) {
        let d2 = (p - xi).norm_squared();
        let keep = (j as usize) < self.below && d2 < self.r2;
        let up = j as usize > self.me;
        (keep && !up, keep && up, d2 < self.inner2)
    }
}

/// [`plain_row`] for 2D positions on `isa`'s lanes: per group of candidates one test of
/// their indices, their positions into lanes (the grid keeps a row's side by side), r²
/// (the same IEEE operations in every lane: dx·dx + dy·dy), the kept ones j ≤ i and j > i
/// each stored at the front of a whole group's store straight into their part's spare
/// capacity, and the inner ones counted; the rest of the row (under a group) on the plain
/// path. The same entries in the same order, the same count.
#[inline(always)]
fn lane_row<I: Isa>(
    isa: I,
    xs: &[Vector2<f64>],
    js: &[u32],
    xi: Vector2<f64>,
    t: RowTest,
    (low, high): (&mut Vec<u32>, &mut Vec<u32>),
) -> u32 {
    assert!(xs.len() == js.len() && js.len() <= ROW);
    // room for every candidate and a whole group past them in either part
    low.reserve(js.len() + I::WIDTH);
    high.reserve(js.len() + I::WIDTH);
    let (l0, h0) = (low.len(), high.len());
    let parts = (
        low.spare_capacity_mut().as_mut_ptr().cast::<u32>(),
        high.spare_capacity_mut().as_mut_ptr().cast::<u32>(),
    );
    let whole = js.len() - js.len() % I::WIDTH;
    let run = (&xs[..whole], &js[..whole]);
    // SAFETY: the parts' spare capacity holds js.len() + WIDTH entries (reserved above)
    let (mut ab, mut count) = unsafe { row_groups(isa, run, xi, t, parts, (0, 0)) };
    if whole < js.len() {
        let rest = (&xs[whole..], &js[whole..]);
        // SAFETY: as above
        let (ab2, c) = unsafe { row_groups(Plain, rest, xi, t, parts, ab) };
        (ab, count) = (ab2, count + c);
    }
    // SAFETY: the first ab.0 (ab.1) spare entries were written (every kept one, in order,
    // within the room reserved for them)
    unsafe {
        low.set_len(l0 + ab.0);
        high.set_len(h0 + ab.1);
    }
    count
}

/// [`lane_row`]'s groups (`xs`, `js` a whole number of them), the kept ones written at
/// `parts` from entries `ab` on; returns the entries written to and the inner count.
///
/// # Safety
/// Each part is valid for writes of `ab` + `js.len()` entries (every candidate kept in
/// one part).
#[inline(always)]
unsafe fn row_groups<I: Isa>(
    isa: I,
    (xs, js): (&[Vector2<f64>], &[u32]),
    xi: Vector2<f64>,
    t: RowTest,
    (lp, hp): (*mut u32, *mut u32),
    (mut a, mut b): (usize, usize),
) -> ((usize, usize), u32) {
    let c = [isa.splat(xi.x), isa.splat(xi.y)];
    let (lim, inner) = (isa.splat(t.r2), isa.splat(t.inner2));
    let mut count = 0;
    let w = I::WIDTH;
    for (p, j) in xs.chunks_exact(w).zip(js.chunks_exact(w)) {
        let d2 = norm2(separation(isa.run_of(p), c));
        let keep = isa.below(j, t.below) & isa.less(d2, lim);
        // j ≤ i
        let not_above = isa.below(j, t.me + 1);
        let (ml, mh) = (keep & not_above, keep & !not_above);
        count += isa.less(d2, inner).count_ones();
        // SAFETY: a, b ≤ the candidates before this group, so a group's writes end within
        // the room the contract gives
        unsafe {
            isa.put_kept(lp.add(a), j, ml);
            isa.put_kept(hp.add(b), j, mh);
        }
        a += ml.count_ones() as usize;
        b += mh.count_ones() as usize;
    }
    ((a, b), count)
}

/// The search's working arrays, kept from one search to the next
/// ([`Neighbours::search_counting_into`]).
#[derive(Clone, Debug, Default)]
pub struct Search<const D: usize> {
    grid: CellGrid<D>,
    counts: Vec<u32>,
}

impl<const D: usize> Search<D> {
    /// Per particle, the last search's count of neighbours within `inner`
    /// ([`Neighbours::search_counting`]).
    pub fn counts(&self) -> &[u32] {
        &self.counts
    }
}

/// Particles sorted into cubic cells of edge `cell`, dense over the bounding box.
#[derive(Clone, Debug)]
struct CellGrid<const D: usize> {
    origin: SVector<f64, D>,
    cell: f64,
    dims: [usize; D],
    /// `start[c]..start[c+1]` indexes `sorted` for cell c.
    start: Vec<u32>,
    sorted: Vec<u32>,
    /// The positions in `sorted`'s order: a row of cells is one contiguous run of
    /// memory, scanned without an index lookup per candidate.
    xs: Vec<SVector<f64, D>>,
    /// The counting sort's scratch: each particle's cell key, and each cell's next
    /// free place in `sorted`.
    keys: Vec<u32>,
    fill: Vec<u32>,
}

impl<const D: usize> Default for CellGrid<D> {
    fn default() -> Self {
        CellGrid {
            origin: SVector::zeros(),
            cell: 1.0,
            dims: [1; D],
            start: Vec::new(),
            sorted: Vec::new(),
            xs: Vec::new(),
            keys: Vec::new(),
            fill: Vec::new(),
        }
    }
}

impl<const D: usize> CellGrid<D> {
    /// Sort `x` into cells again, in the arrays the last sort filled.
    fn rebuild(&mut self, x: &[SVector<f64, D>], radius: &[f64]) {
        // the bounding box of the finite positions, in parallel (min and max are exact
        // whatever the order)
        let empty = || {
            (
                SVector::<f64, D>::repeat(f64::INFINITY),
                SVector::<f64, D>::repeat(f64::NEG_INFINITY),
            )
        };
        let (mut lo, mut hi) = x
            .par_iter()
            .with_min_len(GRID_TASK)
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .fold(empty, |(lo, hi), p| (lo.inf(p), hi.sup(p)))
            .reduce(empty, |a, b| (a.0.inf(&b.0), a.1.sup(&b.1)));
        if !lo[0].is_finite() {
            lo = SVector::zeros();
            hi = SVector::zeros();
        }
        let rmax = radius.iter().cloned().fold(0.0, f64::max);
        let extent = (hi - lo).max();
        // Cells no smaller than the largest radius; coarser if the box would need more
        // than ~4 cells per particle (very sparse clouds), so memory stays O(n).
        // Cells of half the largest radius: a search then scans 5^d cells of area
        // (r/2)^d, (5/2)^d r^d in all, against 3^d r^d with cells of edge r (2D: 30%
        // fewer candidates), and each row of cells is one contiguous run.
        let mut cell = if rmax > 0.0 {
            0.5 * rmax
        } else {
            extent.max(1.0)
        };
        let budget = (4 * x.len()).max(64) as f64;
        loop {
            let cells: f64 = (0..D)
                .map(|d| ((hi[d] - lo[d]) / cell).floor() + 1.0)
                .product();
            if cells <= budget {
                break;
            }
            cell *= 2.0;
        }
        let mut dims = [1usize; D];
        for (d, dim) in dims.iter_mut().enumerate() {
            *dim = ((hi[d] - lo[d]) / cell).floor() as usize + 1;
        }
        let ncell: usize = dims.iter().product();
        self.origin = lo;
        self.cell = cell;
        self.dims = dims;
        self.start.clear();
        self.start.resize(ncell + 1, 0);
        self.sorted.clear();
        self.sorted.resize(x.len(), 0);
        // counting sort by cell, the cells' keys computed in parallel; particles with
        // non-finite positions are left out. Keys and cell starts are u32 (the grid
        // holds at most ~4 cells per particle).
        // (out of `self` while `key` reads the grid)
        let mut keys = std::mem::take(&mut self.keys);
        keys.clear();
        keys.par_extend(
            x.par_iter()
                .with_min_len(GRID_TASK)
                .map(|p| self.key(p).map_or(NO_CELL, |k| k as u32)),
        );
        for &k in keys.iter().filter(|&&k| k != NO_CELL) {
            self.start[k as usize + 1] += 1;
        }
        for c in 0..ncell {
            self.start[c + 1] += self.start[c];
        }
        let fill = &mut self.fill;
        fill.clear();
        fill.extend_from_slice(&self.start);
        for (i, &k) in keys.iter().enumerate() {
            if k != NO_CELL {
                self.sorted[fill[k as usize] as usize] = i as u32;
                fill[k as usize] += 1;
            }
        }
        self.keys = keys;
        self.sorted.truncate(self.start[ncell] as usize);
        self.xs.clear();
        self.xs.par_extend(
            self.sorted
                .par_iter()
                .with_min_len(GRID_TASK)
                .map(|&j| x[j as usize]),
        );
    }

    #[inline]
    fn coords(&self, p: &SVector<f64, D>) -> Option<[usize; D]> {
        let mut c = [0usize; D];
        for d in 0..D {
            let v = ((p[d] - self.origin[d]) / self.cell).floor();
            if !v.is_finite() {
                return None;
            }
            c[d] = (v.max(0.0) as usize).min(self.dims[d] - 1);
        }
        Some(c)
    }

    #[inline]
    fn key(&self, p: &SVector<f64, D>) -> Option<usize> {
        self.coords(p).map(|c| {
            let mut k = 0;
            for d in (0..D).rev() {
                k = k * self.dims[d] + c[d];
            }
            k
        })
    }

    /// Append to `out` the neighbours j ≤ i (i itself when i < `below`) and to `high`
    /// the neighbours j > i, among the j < `below` within `r` of i, each in candidate
    /// order (the rows of cells in key order), as `test` sorts them; returns how many
    /// candidates of any index lie within √`inner2` (≤ `r`; i itself included).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn gather(
        &self,
        x: &[SVector<f64, D>],
        i: usize,
        r: f64,
        below: usize,
        inner2: f64,
        out: &mut Vec<u32>,
        high: &mut Vec<u32>,
        test: &impl Row<D>,
    ) -> u32 {
        let Some(c) = self.coords(&x[i]) else {
            if i < below {
                out.push(i as u32);
            }
            return 0;
        };
        let mut count = 0u32;
        let r2 = r * r;
        // how many cells to reach on each side (2 for the largest radius, fewer for
        // smaller ones, more where sparse clouds coarsened the grid)
        let reach = (r / self.cell).ceil().max(1.0) as usize;
        let mut lo = [0usize; D];
        let mut hi = [0usize; D];
        for d in 0..D {
            lo[d] = c[d].saturating_sub(reach);
            hi[d] = (c[d] + reach).min(self.dims[d] - 1);
        }
        // iterate the rows of cells (lo[0]..=hi[0], contiguous in `sorted`) over the
        // box of the other coordinates, in the same order as the keys
        let xi = x[i];
        let mut cur = lo;
        loop {
            let mut k = 0;
            for d in (1..D).rev() {
                k = k * self.dims[d] + cur[d];
            }
            let row = k * self.dims[0];
            let (a, b) = (
                self.start[row + lo[0]] as usize,
                self.start[row + hi[0] + 1] as usize,
            );
            let t = RowTest {
                below,
                me: i,
                r2,
                inner2,
            };
            for (xs, js) in self.xs[a..b].chunks(ROW).zip(self.sorted[a..b].chunks(ROW)) {
                count += test.test(xs, js, &xi, t, out, high);
            }
            let mut d = 1;
            loop {
                if d >= D {
                    return count;
                }
                if cur[d] < hi[d] {
                    cur[d] += 1;
                    break;
                }
                cur[d] = lo[d];
                d += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    #[test]
    fn inner_counts_match_a_brute_force_count() {
        let mut rng = SplitMix64::new(7);
        let x: Vec<SVector<f64, 2>> = (0..500)
            .map(|_| SVector::from_fn(|_, _| rng.uniform(-1.0, 1.0)))
            .collect();
        let (sources, inner) = (300, 0.11);
        let radius = vec![0.15; x.len()];
        let (nb, counts) = Neighbours::search_counting(&x, &radius, sources, inner);
        assert_eq!(nb, Neighbours::search_with_sources(&x, &radius, sources));
        for i in 0..x.len() {
            let below = if i < sources { x.len() } else { 0 };
            let want = (0..below)
                .filter(|&j| j != i && crate::space::separation_of(x[j], x[i]).norm() < inner)
                .count();
            assert_eq!(counts[i] as usize, want, "particle {i}");
        }
        assert!(counts[..sources].iter().any(|&c| c > 0));
    }

    fn sorted(n: &Neighbours) -> Vec<Vec<u32>> {
        (0..n.len())
            .map(|i| {
                let mut v = n.of(i).to_vec();
                v.sort_unstable();
                v
            })
            .collect()
    }

    fn check<const D: usize>(seed: u64, n: usize, spread: f64, variable: bool) {
        let mut rng = SplitMix64::new(seed);
        let x: Vec<SVector<f64, D>> = (0..n)
            .map(|_| SVector::from_fn(|_, _| rng.uniform(-spread, spread)))
            .collect();
        let radius: Vec<f64> = (0..n)
            .map(|_| {
                if variable {
                    rng.uniform(0.05, 0.4)
                } else {
                    0.2
                }
            })
            .collect();
        let g = Neighbours::search(&x, &radius);
        let b = Neighbours::brute_force(&x, &radius);
        assert_eq!(sorted(&g), sorted(&b), "D={D} seed={seed} n={n}");
        for i in 0..n {
            assert!(g.of(i).contains(&(i as u32)), "self missing");
        }
    }

    #[test]
    fn grid_matches_brute_force_1d() {
        for seed in 0..20 {
            check::<1>(seed, 300, 1.0, false);
            check::<1>(seed, 300, 3.0, true);
        }
    }

    #[test]
    fn grid_matches_brute_force_2d() {
        for seed in 0..20 {
            check::<2>(seed, 800, 1.0, false);
            check::<2>(seed, 800, 2.0, true);
        }
        // clustered and sparse: one tight cluster plus far outliers (the grid coarsens)
        let mut x: Vec<SVector<f64, 2>> = (0..200)
            .map(|k| SVector::from([(k % 20) as f64 * 0.01, (k / 20) as f64 * 0.01]))
            .collect();
        x.push(SVector::from([1e4, -1e4]));
        x.push(SVector::from([-3e3, 5e2]));
        let radius = vec![0.025; x.len()];
        assert_eq!(
            sorted(&Neighbours::search(&x, &radius)),
            sorted(&Neighbours::brute_force(&x, &radius))
        );
    }

    #[test]
    fn grid_matches_brute_force_3d() {
        for seed in 0..5 {
            check::<3>(seed, 600, 1.0, true);
        }
    }

    #[test]
    fn rows_past_sources_hold_only_source_neighbours() {
        let mut rng = SplitMix64::new(4);
        let x: Vec<SVector<f64, 2>> = (0..600)
            .map(|_| SVector::from_fn(|_, _| rng.uniform(-1.0, 1.0)))
            .collect();
        let r = vec![0.2; x.len()];
        let full = sorted(&Neighbours::search(&x, &r));
        let part = sorted(&Neighbours::search_with_sources(&x, &r, 400));
        for i in 0..x.len() {
            let want: Vec<u32> = if i < 400 {
                full[i].clone()
            } else {
                full[i].iter().copied().filter(|&j| j < 400).collect()
            };
            assert_eq!(part[i], want, "row {i}");
        }
    }

    #[test]
    fn each_list_holds_its_lower_entries_first_and_above_the_rest() {
        // A pass from the lower index reads `above(i)` only: it must be exactly the
        // entries j > i, after every j ≤ i, for the searched lists and for lists built
        // by hand alike.
        let mut rng = SplitMix64::new(11);
        let x: Vec<SVector<f64, 2>> = (0..600)
            .map(|_| SVector::from([10.0 * rng.unit(), 10.0 * rng.unit()]))
            .collect();
        let r = vec![1.0; x.len()];
        let searched = Neighbours::search(&x, &r);
        let lists: Vec<Vec<u32>> = (0..x.len())
            .map(|i| searched.of(i).iter().rev().copied().collect())
            .collect();
        for n in [searched.clone(), Neighbours::from_lists(lists)] {
            for i in 0..x.len() {
                let all = n.of(i);
                let above = n.above(i);
                let low = all.len() - above.len();
                assert!(all[..low].iter().all(|&j| j as usize <= i), "particle {i}");
                assert!(above.iter().all(|&j| j as usize > i), "particle {i}");
                let mut want: Vec<u32> = searched
                    .of(i)
                    .iter()
                    .copied()
                    .filter(|&j| j as usize > i)
                    .collect();
                let mut got = above.to_vec();
                want.sort_unstable();
                got.sort_unstable();
                assert_eq!(got, want, "particle {i}");
            }
        }
    }

    #[test]
    fn a_search_into_used_storage_matches_a_fresh_one() {
        // the arrays a search leaves (lists, grid, counts) are refilled by the next: a
        // larger cloud first, then a smaller one with other radii and sources, then
        // the larger again; each must equal a search from empty storage, lists and
        // counts alike (stale entries or a wrong block count would show)
        let cloud = |seed: u64, n: usize, rmax: f64| {
            let mut rng = SplitMix64::new(seed);
            let x: Vec<SVector<f64, 2>> = (0..n)
                .map(|_| SVector::from_fn(|_, _| rng.uniform(-1.0, 1.0)))
                .collect();
            let r: Vec<f64> = (0..n).map(|_| rng.uniform(0.05, rmax)).collect();
            (x, r)
        };
        let mut nb = Neighbours::default();
        let mut scratch = Search::default();
        for (seed, n, rmax, sources) in
            [(1, 3000, 0.2, 2000), (2, 700, 0.35, 700), (3, 3000, 0.1, 0)]
        {
            let (x, r) = cloud(seed, n, rmax);
            nb.search_counting_into(&mut scratch, &x, &r, sources, 0.04, Backend::best());
            let (fresh, counts) = Neighbours::search_counting(&x, &r, sources, 0.04);
            assert_eq!(nb, fresh, "seed {seed}");
            assert_eq!(scratch.counts(), &counts[..], "seed {seed}");
            assert!(counts.iter().any(|&c| c > 0) || sources == 0, "seed {seed}");
        }
    }

    #[test]
    fn the_candidates_on_lanes_give_the_plain_lists_and_counts() {
        // The lanes' row test, on the plain path and on the CPU's vector lanes, must keep
        // the same candidates in the same order and count the same inner ones as the
        // reference loop: lists compared entry by entry (not sorted), spans and counts
        // too. A random cloud (rows of candidates of every length, so the tails under a
        // group too), sources below n (the kept test j < below), a lattice whose
        // neighbours lie at the radius, and coincident points (r² = 0).
        crate::testing::require_lanes("the_candidates_on_lanes_give_the_plain_lists_and_counts");
        let mut rng = SplitMix64::new(21);
        let mut x: Vec<SVector<f64, 2>> = (0..3000)
            .map(|_| SVector::from_fn(|_, _| rng.uniform(-1.0, 1.0)))
            .collect();
        // a lattice with spacing 0.05 (neighbours at exactly r = 0.1 apart) and a few
        // points twice
        x.extend((0..400).map(|k| SVector::from([(k % 20) as f64 * 0.05, (k / 20) as f64 * 0.05])));
        x.extend_from_within(3000..3010);
        let n = x.len();
        for (radius, sources, inner) in [
            (vec![0.1; n], n, 0.05),
            (vec![0.1; n], 2000, 0.07),
            ((0..n).map(|_| rng.uniform(0.02, 0.2)).collect(), 1500, 0.04),
        ] {
            let on = |how: (Backend, bool)| {
                let mut nb = Neighbours::default();
                let mut scratch = Search::default();
                nb.search_on(&mut scratch, &x, &radius, sources, inner, how);
                (nb, scratch.counts)
            };
            let (reference, rc) = on((Backend::Plain, true));
            for backend in [Backend::Plain, Backend::best()] {
                let (lists, counts) = on((backend, false));
                assert_eq!(reference, lists, "{backend}, sources {sources}");
                assert_eq!(rc, counts, "{backend}, sources {sources}");
            }
            assert!(rc.iter().any(|&c| c > 1), "sources {sources}");
        }
    }

    #[test]
    fn degenerate_inputs() {
        let none: Vec<SVector<f64, 2>> = vec![];
        assert!(Neighbours::search(&none, &[]).is_empty());
        let one = vec![SVector::<f64, 2>::new(0.3, 0.4)];
        assert_eq!(Neighbours::search(&one, &[0.1]).of(0), &[0]);
        // coincident points are each other's neighbours
        let two = vec![SVector::<f64, 1>::new(1.0); 2];
        let n = Neighbours::search(&two, &[0.1, 0.1]);
        assert_eq!(n.pairs(), 4);
        // a NaN position is nobody's neighbour and has only itself
        let bad = vec![
            SVector::<f64, 1>::new(0.0),
            SVector::<f64, 1>::new(f64::NAN),
        ];
        let n = Neighbours::search(&bad, &[1.0, 1.0]);
        assert_eq!(n.of(0), &[0]);
        assert_eq!(n.of(1), &[1]);
    }
}
