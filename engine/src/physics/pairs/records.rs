//! The pair passes' sums: a corrected particle's record of 20 ([`Rec`], its [`slot`]s),
//! sph's lean sums ([`Lean`]), the per-pair pass's ([`Acc`], [`Corrected`]), the per-range
//! arrays the batched passes keep in the pair table ([`Sums`]) and how a particle's total
//! is read from them in range order ([`total`], [`TableSums`]).

use super::pressure;
use crate::physics::pair_table::{PairTable, Part};
use crate::physics::{continuity, free_surface};
use crate::scheme::PairMoments;
use nalgebra::Vector2;

/// The batched corrected sweep's sums in `table`, as [`pressure::select`] reads them:
/// each particle's symmetric pressure acceleration and pressure moments, the ranges'
/// records added in range order (as the sweep adds them for its outputs, so with the
/// same bits). Valid after that sweep until the table is built again.
pub(crate) struct TableSums<'a>(pub &'a PairTable);

impl TableSums<'_> {
    /// Particle i's record (see [`total`]); the callers read only some of its sums, and
    /// the compiler adds only those.
    #[inline(always)]
    fn total(&self, i: usize) -> Rec {
        total(self.0.parts(), &self.0.sums().rec, i)
    }
}

impl pressure::Sums for TableSums<'_> {
    #[inline(always)]
    fn p_sym(&self, i: usize) -> Vector2<f64> {
        self.total(i).moments().0
    }
    #[inline(always)]
    fn moments_into(&self, i: usize, m: &mut PairMoments) {
        *m = self.total(i).moments().1;
    }
}

/// The corrected sweep's sums of one particle in one record: the 20 that a pair adds to
/// i and to j (moments, symmetric pressure, detection, force, continuity), in five
/// blocks of four, so that on the vector lanes a pair's increments add to i's record and
/// to j's a block at a time — the same additions, sum by sum, in the same order, as one
/// pair at a time on the plain path.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
pub(super) struct Rec(pub(super) [f64; REC]);

/// Sums in a [`Rec`].
pub(super) const REC: usize = 20;

/// Where each sum lies in a [`Rec`]: the moments in [`PairMoments::from_array`]'s order
/// first (m00, row, b0, col, low, bg), then ∇·r, ∇c, the force, the symmetric pressure
/// and the continuity sums (divergence, diffusion).
pub(super) mod slot {
    pub const MOMENTS: usize = 0;
    pub const DIV_R: usize = 11;
    pub const GRAD_C: usize = 12;
    pub const FORCE: usize = 14;
    pub const P_SYM: usize = 16;
    pub const CONT: usize = 18;
}

impl std::ops::AddAssign for Rec {
    #[inline(always)]
    fn add_assign(&mut self, o: Rec) {
        for (a, b) in self.0.iter_mut().zip(o.0) {
            *a += b;
        }
    }
}

impl Rec {
    /// The record of i's wall sums (`ai`: continuity, detection; `p_sym`).
    #[inline(always)]
    pub(super) fn of(ai: &Acc, p_sym: Vector2<f64>) -> Rec {
        use slot::*;
        let mut r = Rec::default();
        let (div, diff) = ai.rate.sums();
        r.0[CONT] = div;
        r.0[CONT + 1] = diff;
        r.0[FORCE] = ai.force.x;
        r.0[FORCE + 1] = ai.force.y;
        r.0[GRAD_C] = ai.detect.grad_c.x;
        r.0[GRAD_C + 1] = ai.detect.grad_c.y;
        r.0[DIV_R] = ai.detect.div_r;
        r.0[P_SYM] = p_sym.x;
        r.0[P_SYM + 1] = p_sym.y;
        r
    }

    /// The sums other than the moments, as [`Sweep::write`] takes them.
    #[inline(always)]
    pub(super) fn acc(&self, by_wall: bool) -> Acc {
        use slot::*;
        let v = &self.0;
        Acc {
            rate: continuity::Rate::from_sums(v[CONT], v[CONT + 1]),
            force: Vector2::new(v[FORCE], v[FORCE + 1]),
            detect: free_surface::Sums {
                grad_c: Vector2::new(v[GRAD_C], v[GRAD_C + 1]),
                div_r: v[DIV_R],
            },
            by_wall,
        }
    }

    /// The symmetric pressure and the moments.
    #[inline(always)]
    pub(super) fn moments(&self) -> (Vector2<f64>, PairMoments) {
        use slot::*;
        let v = &self.0;
        let mut m = [0.0; 11];
        m.copy_from_slice(&v[MOMENTS..MOMENTS + 11]);
        (
            Vector2::new(v[P_SYM], v[P_SYM + 1]),
            PairMoments::from_array(m),
        )
    }
}

/// A corrected scheme's extra sums per particle (see [`Sweep::moments`]): kept apart
/// from [`Acc`] so that sph's sweep moves no more memory than it needs.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Corrected {
    pub(super) p_sym: Vector2<f64>,
    pub(super) m: PairMoments,
}

/// What the batched pass sums per particle: half of [`Acc`]'s 64 bytes, so its arrays
/// (zeroed, scattered into and added every step) move half the memory.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
pub(super) struct Lean {
    pub(super) rate: continuity::Rate,
    pub(super) force: Vector2<f64>,
}

impl std::ops::AddAssign for Lean {
    #[inline(always)]
    fn add_assign(&mut self, o: Lean) {
        self.rate += o.rate;
        self.force += o.force;
    }
}

#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Acc {
    pub(super) rate: continuity::Rate,
    pub(super) force: Vector2<f64>,
    pub(super) detect: free_surface::Sums,
    pub(super) by_wall: bool,
}

impl std::ops::AddAssign for Acc {
    #[inline(always)]
    fn add_assign(&mut self, o: Acc) {
        self.rate += o.rate;
        self.force += o.force;
        self.detect += o.detect;
        self.by_wall |= o.by_wall;
    }
}

impl std::ops::AddAssign for Corrected {
    #[inline(always)]
    fn add_assign(&mut self, o: Corrected) {
        self.p_sym += o.p_sym;
        self.m += o.m;
    }
}

/// The batched passes' per-range sum arrays (kept in the [`PairTable`] from step to
/// step): one array per range and kind of sum, each covering its range's
/// [`Part::first`]`..`[`Part::reach`] (a range scatters only to its own particles and
/// their neighbours j > i); the corrected sweep's by-wall flags only the range's own.
#[derive(Clone, Debug, Default)]
pub(crate) struct Sums {
    pub(super) lean: Vec<Vec<Lean>>,
    pub(super) rec: Vec<Vec<Rec>>,
    pub(super) wall: Vec<Vec<bool>>,
    pub(super) rate: Vec<Vec<continuity::Rate>>,
}

/// `f` for each range of `parts` with its own state (`state`, one per range), the ranges
/// side by side: halves on [`crate::par::join_awake`], whose wait for the other
/// half never sleeps (each of these passes is two ranges of some 100–400 µs, and waking
/// the thread that finished first cost more than a tenth of that).
pub(crate) fn each_range<P: Sync, S: Send>(
    parts: &[P],
    state: &mut [S],
    f: &(impl Fn(&P, &mut S) + Sync),
) {
    assert_eq!(parts.len(), state.len());
    match parts.len() {
        0 => {}
        1 => f(&parts[0], &mut state[0]),
        n => {
            let (pa, pb) = parts.split_at(n / 2);
            let (sa, sb) = state.split_at_mut(n / 2);
            crate::par::join_awake(|| each_range(pa, sa, f), || each_range(pb, sb, f));
        }
    }
}

/// One array per range in `v` (kept arrays are reused).
pub(super) fn per_range<T>(v: &mut Vec<Vec<T>>, parts: &[Part]) {
    v.resize_with(parts.len(), Vec::new);
}

/// `a` zeroed to cover `part`'s particles `first..reach`. A kept array that must grow
/// grows to the length and a sixty-fourth more, not to twice its capacity (`resize`'s
/// doubling): the ranges' reaches creep up by a few particles as the flow moves, and
/// with 160-byte records a doubled array cost some 50 bytes per particle at the peak.
#[inline(always)]
pub(super) fn zeroed<T: Clone + Default>(a: &mut Vec<T>, part: &Part) {
    let len = part.reach() - part.first();
    a.clear();
    if a.capacity() < len {
        a.reserve_exact(len + len / 64);
    }
    a.resize(len, T::default());
}

/// Particle i's sums: the ranges' arrays that cover it, added in range order (so the
/// result does not depend on the number of threads). The arrays start at +0.0 and are
/// only added to, so they hold no −0.0 and adding them to +0.0 changes no bit.
#[inline(always)]
pub(super) fn total<T: Copy + Default + std::ops::AddAssign>(
    parts: &[Part],
    sums: &[Vec<T>],
    i: usize,
) -> T {
    let mut t = T::default();
    for (p, s) in parts.iter().zip(sums) {
        if let Some(v) = i.checked_sub(p.first()).and_then(|k| s.get(k)) {
            t += *v;
        }
    }
    t
}
