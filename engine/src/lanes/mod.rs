//! The engine's vector lanes: each pairwise formula is written once, generic over a
//! [`Lane`] (one f64, or a vector of f64 lanes, one pair per lane), and instantiated for
//! the plain path and for the vector path of the CPU's instruction set ([`Isa`]).
//!
//! Lanes use plain IEEE add, sub, mul, div and negation (no fused multiply-add) and a
//! minimum and maximum of one compare-and-select rule ([`Lane::min`]: [`f64::min`]'s
//! answer, but at zeros of opposite signs always the first, where `f64::min` may return
//! either and does differ: +0 on x86-64, −0 on aarch64), so every instruction set gives
//! the same bits
//! as the plain path: a sum over pairs adds the same increments in the same order
//! whatever the width (the whole-run tests compare the backends bit for bit). What must
//! stay per instruction set — reading the neighbours' packed records into lanes, adding a
//! group of pairs' increments to their sums pair by pair — is behind [`Isa`], in one
//! module per instruction set (`x86`, `neon`). A pass generic over [`Isa`] is a [`Pass`], run on
//! the backend a simulation chose once ([`Backend::run`]), the only place that asks the
//! CPU what it has (with [`crate::simd`]'s pair-table compaction, which has no plain twin
//! to share a formula with).

#[cfg(target_arch = "aarch64")]
pub mod neon;
#[cfg(target_arch = "x86_64")]
pub mod x86;

use nalgebra::Vector2;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// One f64 or a vector of them (see the module docs): the arithmetic a pair formula uses.
pub trait Lane:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// `x` in every lane, of this lane's kind (`self` carries the instruction set).
    fn splat(self, x: f64) -> Self;
    /// The lanes' minima as a compare and a select: `other` where it is smaller or `self`
    /// is a NaN, else `self` (so a NaN loses to a number, as with [`f64::min`], and of two
    /// equal values, +0 and −0 among them, `self` is kept).
    fn min(self, other: Self) -> Self;
    /// [`Lane::min`] with the number `c`.
    #[inline(always)]
    fn min_of(self, c: f64) -> Self {
        self.min(self.splat(c))
    }
    /// The lanes' maxima, as [`Lane::min`] with "larger".
    fn max(self, other: Self) -> Self;
    /// [`Lane::max`] with the number `c`.
    #[inline(always)]
    fn max_of(self, c: f64) -> Self {
        self.max(self.splat(c))
    }
    /// `f` of each lane (a function the lanes have no instruction for, lane by lane: the
    /// same function, so the same bits).
    fn each(self, f: impl Fn(f64) -> f64) -> Self;
    /// The lanes' magnitudes (the sign bit cleared, as [`f64::abs`]).
    fn abs(self) -> Self;
    /// The lanes' square roots (correctly rounded, as [`f64::sqrt`]).
    fn sqrt(self) -> Self;
    /// The lanes where `test` > 0, +0.0 in the others (a NaN test among them).
    fn where_positive(self, test: Self) -> Self;
}

impl Lane for f64 {
    #[inline(always)]
    fn splat(self, x: f64) -> f64 {
        x
    }
    #[inline(always)]
    fn min(self, other: f64) -> f64 {
        if other < self || self.is_nan() {
            other
        } else {
            self
        }
    }
    #[inline(always)]
    fn max(self, other: f64) -> f64 {
        if other > self || self.is_nan() {
            other
        } else {
            self
        }
    }
    #[inline(always)]
    fn each(self, f: impl Fn(f64) -> f64) -> f64 {
        f(self)
    }
    #[inline(always)]
    fn abs(self) -> f64 {
        f64::abs(self)
    }
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn where_positive(self, test: f64) -> f64 {
        if test > 0.0 { self } else { 0.0 }
    }
}

// the lanes read a 2D position as two f64 in a row (x at f64 offset 2j, y at 2j + 1)
const _: () = {
    use std::mem::{align_of, size_of};
    assert!(size_of::<Vector2<f64>>() == 16 && align_of::<Vector2<f64>>() == 8);
};

/// A particle record the lanes read whole: eight f64 in one 64-byte line (x, y, vx, vy,
/// then four more), as [`Isa::gather`] loads it.
///
/// # Safety
/// The type is `repr(C)`, 64 bytes, aligned to 64, and holds eight f64 and nothing else.
pub unsafe trait Record: Copy {
    /// The record's eight f64.
    #[inline(always)]
    fn fields(&self) -> &[f64; 8] {
        // SAFETY: the trait's contract: the record is eight f64 (repr(C))
        unsafe { &*(self as *const Self).cast::<[f64; 8]>() }
    }
}

/// The lanes of one instruction set and what must be written per set: reading records
/// and arrays into lanes, and adding a group of pairs' increments to the particles' sums
/// pair by pair. A group is [`Isa::WIDTH`] pairs, the last one of a list padded.
pub trait Isa: Copy + Send + Sync {
    /// A lane vector: pair l of a group in lane l.
    type L: Lane;
    /// Running sums of four, as a pass adds to particle i's.
    type Four: Copy;
    /// Running sums of two.
    type Two: Copy;
    /// Pairs per group (at most 4).
    const WIDTH: usize;

    /// `x` in every lane.
    fn splat(self, x: f64) -> Self::L;

    /// `a[..pairs]` in the lanes (pairs ≤ [`Isa::WIDTH`], `a` at least that long), zeros
    /// past `pairs`.
    fn load(self, a: &[f64], pairs: usize) -> Self::L;

    /// The records of `me`'s neighbours `js[..pairs]` (pairs ≤ [`Isa::WIDTH`]) as eight
    /// lane vectors, one per field. A lane past `pairs` is padding: `me`'s own first four
    /// fields and (fifth, 0, 0, 0) of its last four (so no separation, no velocity
    /// difference; for the packed particles: i's density, no mass, no volume).
    ///
    /// # Safety
    /// Every `js[l]`, l < pairs, indexes `records`.
    unsafe fn gather<R: Record>(
        self,
        me: &R,
        records: &[R],
        js: &[u32],
        pairs: usize,
    ) -> [Self::L; 8];

    /// The lanes as f64, pair (or particle) l in entry l; entries past [`Isa::WIDTH`] are
    /// zeros.
    fn lanes(self, l: Self::L) -> [f64; 4];

    /// Rows of four f64 (one per pair or particle, at least [`Isa::WIDTH`] of them) as four
    /// lane vectors: column c of row l in lane l of vector c.
    fn columns(self, rows: &[[f64; 4]]) -> [Self::L; 4];

    /// The lanes of `l` whose bit is set in `keep`, +0.0 in the others.
    #[inline(always)]
    fn keep(self, l: Self::L, keep: u32) -> Self::L {
        let bit = |b: usize| if keep >> b & 1 != 0 { 1.0 } else { 0.0 };
        let test = [bit(0), bit(1), bit(2), bit(3)];
        l.where_positive(self.load(&test, Self::WIDTH))
    }

    /// `values[l]` appended to `out` for each l < [`Isa::WIDTH`] whose bit is set in
    /// `keep`, in order (without a branch per lane where the instruction set has a
    /// shuffle).
    #[inline(always)]
    fn push_kept(self, out: &mut Vec<u32>, values: &[u32], keep: u32) {
        out.reserve(Self::WIDTH);
        let len = out.len();
        // SAFETY: WIDTH entries past the length were reserved just above; the first
        // popcount(keep) of them are the kept values (put_kept's contract)
        unsafe {
            self.put_kept(out.as_mut_ptr().add(len), values, keep);
            out.set_len(len + keep.count_ones() as usize);
        }
    }

    /// Bit l set for each lane l < [`Isa::WIDTH`] where `js[l] < bound` (`js` at least
    /// that long).
    fn below(self, js: &[u32], bound: usize) -> u32;

    /// Bit l set for each lane where `a < b` (clear where either is a NaN).
    fn less(self, a: Self::L, b: Self::L) -> u32;

    /// The 2D positions `x[js[l]]` (`js` at least [`Isa::WIDTH`] long) as their x lanes
    /// and their y lanes. Panics if an index is beyond `x`.
    fn positions(self, x: &[Vector2<f64>], js: &[u32]) -> [Self::L; 2];

    /// The 2D positions `x[..WIDTH]`, side by side, as their x lanes and their y lanes.
    fn run_of(self, x: &[Vector2<f64>]) -> [Self::L; 2];

    /// `js[..WIDTH]` written at `out`, the lanes whose bit is set in `keep` first, in
    /// lane order (what follows them is not specified): the kept ones compacted without
    /// a branch per lane.
    ///
    /// # Safety
    /// `out` is valid for writes of [`Isa::WIDTH`] u32.
    unsafe fn put_kept(self, out: *mut u32, js: &[u32], keep: u32);

    /// [`Isa::put_kept`] for the lanes of `v`.
    ///
    /// # Safety
    /// `out` is valid for writes of [`Isa::WIDTH`] f64.
    unsafe fn put_kept_f64(self, out: *mut f64, v: Self::L, keep: u32);

    /// The four sums at `s[..4]` as running sums.
    fn four(self, s: &[f64]) -> Self::Four;
    /// The four sums into `out[..4]`.
    fn four_sums(self, s: Self::Four, out: &mut [f64]);
    /// Two sums as running sums.
    fn two(self, s: [f64; 2]) -> Self::Two;
    /// The two sums.
    fn two_sums(self, s: Self::Two) -> [f64; 2];

    /// A group's increments of four sums added pair by pair, in lane order: lane l of
    /// `of_i` to `si` (every lane: a padding lane's increments are zeros, which change
    /// no sum that started at +0.0), lane l of `of_j` to the four f64 at `rj[l]`, l < pairs.
    ///
    /// # Safety
    /// Each `rj[l]`, l < pairs, is valid for reads and writes of four f64, aligned to 32
    /// bytes, and the `pairs` of them are distinct.
    unsafe fn add_four(
        self,
        si: &mut Self::Four,
        of_i: [Self::L; 4],
        of_j: [Self::L; 4],
        rj: &[*mut f64; 4],
        pairs: usize,
    );

    /// [`Isa::add_four`] for two sums (`rj[l]` valid for two f64, aligned to 8 bytes).
    ///
    /// # Safety
    /// As [`Isa::add_four`]'s, for two f64 at each `rj[l]`.
    unsafe fn add_two(
        self,
        si: &mut Self::Two,
        of_i: [Self::L; 2],
        of_j: [Self::L; 2],
        rj: &[*mut f64; 4],
        pairs: usize,
    );
}

/// The plain path: one pair at a time in f64.
#[derive(Clone, Copy, Debug, Default)]
pub struct Plain;

impl Isa for Plain {
    type L = f64;
    type Four = [f64; 4];
    type Two = [f64; 2];
    const WIDTH: usize = 1;

    #[inline(always)]
    fn splat(self, x: f64) -> f64 {
        x
    }

    #[inline(always)]
    fn load(self, a: &[f64], _pairs: usize) -> f64 {
        a[0]
    }

    #[inline(always)]
    unsafe fn gather<R: Record>(
        self,
        _me: &R,
        records: &[R],
        js: &[u32],
        _pairs: usize,
    ) -> [f64; 8] {
        *records[js[0] as usize].fields()
    }

    #[inline(always)]
    fn lanes(self, l: f64) -> [f64; 4] {
        [l, 0.0, 0.0, 0.0]
    }

    #[inline(always)]
    fn columns(self, rows: &[[f64; 4]]) -> [f64; 4] {
        rows[0]
    }

    #[inline(always)]
    fn below(self, js: &[u32], bound: usize) -> u32 {
        u32::from((js[0] as usize) < bound)
    }

    #[inline(always)]
    fn less(self, a: f64, b: f64) -> u32 {
        u32::from(a < b)
    }

    #[inline(always)]
    fn positions(self, x: &[Vector2<f64>], js: &[u32]) -> [f64; 2] {
        let p = x[js[0] as usize];
        [p.x, p.y]
    }

    #[inline(always)]
    fn run_of(self, x: &[Vector2<f64>]) -> [f64; 2] {
        [x[0].x, x[0].y]
    }

    #[inline(always)]
    unsafe fn put_kept(self, out: *mut u32, js: &[u32], _keep: u32) {
        // SAFETY: `out` is valid for one write (the contract)
        unsafe { out.write(js[0]) }
    }

    #[inline(always)]
    unsafe fn put_kept_f64(self, out: *mut f64, v: f64, _keep: u32) {
        // SAFETY: `out` is valid for one write (the contract)
        unsafe { out.write(v) }
    }

    #[inline(always)]
    fn four(self, s: &[f64]) -> [f64; 4] {
        [s[0], s[1], s[2], s[3]]
    }
    #[inline(always)]
    fn four_sums(self, s: [f64; 4], out: &mut [f64]) {
        out[..4].copy_from_slice(&s);
    }
    #[inline(always)]
    fn two(self, s: [f64; 2]) -> [f64; 2] {
        s
    }
    #[inline(always)]
    fn two_sums(self, s: [f64; 2]) -> [f64; 2] {
        s
    }

    #[inline(always)]
    unsafe fn add_four(
        self,
        si: &mut [f64; 4],
        of_i: [f64; 4],
        of_j: [f64; 4],
        rj: &[*mut f64; 4],
        pairs: usize,
    ) {
        for m in 0..4 {
            si[m] += of_i[m];
        }
        if pairs > 0 {
            // SAFETY: rj[0] points at four f64 (the contract, for pairs = 1: a group here
            // is one pair)
            let sj = unsafe { &mut *rj[0].cast::<[f64; 4]>() };
            for m in 0..4 {
                sj[m] += of_j[m];
            }
        }
    }

    #[inline(always)]
    unsafe fn add_two(
        self,
        si: &mut [f64; 2],
        of_i: [f64; 2],
        of_j: [f64; 2],
        rj: &[*mut f64; 4],
        pairs: usize,
    ) {
        for m in 0..2 {
            si[m] += of_i[m];
        }
        if pairs > 0 {
            // SAFETY: rj[0] points at two f64 (the contract, for pairs = 1: a group here
            // is one pair)
            let sj = unsafe { &mut *rj[0].cast::<[f64; 2]>() };
            for m in 0..2 {
                sj[m] += of_j[m];
            }
        }
    }
}

/// A computation written for any [`Isa`], run on a simulation's backend by
/// [`Backend::run`]. Its `run` must be `#[inline(always)]` (and what it calls), so that
/// it is compiled inside the instruction set's own function.
pub trait Pass {
    /// What it gives.
    type Output;
    /// Run it with `isa`'s lanes.
    fn run<I: Isa>(self, isa: I) -> Self::Output;
}

/// Which lanes the engine's passes run on: chosen once for a simulation from its `simd`
/// setting ([`Backend::of`]). Every backend gives the same bits (the whole-run tests
/// compare them).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// The plain path: one pair at a time.
    Plain,
    /// Four f64 lanes with AVX2 (x86-64).
    Avx2,
    /// Two f64 lanes with NEON (aarch64).
    Neon,
}

impl Backend {
    /// The fastest backend this CPU has.
    pub fn best() -> Backend {
        #[cfg(target_arch = "x86_64")]
        if x86::Avx2::new().is_some() {
            return Backend::Avx2;
        }
        #[cfg(target_arch = "aarch64")]
        if neon::Neon::new().is_some() {
            return Backend::Neon;
        }
        Backend::Plain
    }

    /// The backend of a simulation whose `simd` setting is `on`: the fastest the CPU has,
    /// or the plain path.
    pub fn of(on: bool) -> Backend {
        if on { Backend::best() } else { Backend::Plain }
    }

    /// Its name in summaries and recordings.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Plain => "plain",
            Backend::Avx2 => "avx2",
            Backend::Neon => "neon",
        }
    }

    /// Run `pass` with this backend's lanes (the plain path where the CPU lacks them).
    #[inline(always)]
    pub fn run<P: Pass>(self, pass: P) -> P::Output {
        #[cfg(target_arch = "x86_64")]
        if self == Backend::Avx2
            && let Some(isa) = x86::Avx2::new()
        {
            return isa.vectorize(pass);
        }
        #[cfg(target_arch = "aarch64")]
        if self == Backend::Neon
            && let Some(isa) = neon::Neon::new()
        {
            return pass.run(isa);
        }
        pass.run(Plain)
    }
}

impl std::fmt::Display for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Awkward values: zeros of both signs, infinities, a NaN, subnormal and huge ones.
    const VALUES: [f64; 12] = [
        0.0,
        -0.0,
        1.0,
        -2.5,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        5e-324,
        -1e308,
        1.0 / 3.0,
        7.0e-3,
        -123.456,
    ];

    /// [`Lane::min`]'s rule on two f64: `f64::min`'s answer (checked below) but at zeros
    /// of opposite signs the first.
    fn rule_min(a: f64, b: f64) -> f64 {
        if a == b || b.is_nan() { a } else { a.min(b) }
    }

    /// [`Lane::max`]'s rule on two f64.
    fn rule_max(a: f64, b: f64) -> f64 {
        if a == b || b.is_nan() { a } else { a.max(b) }
    }

    #[test]
    fn the_rule_is_f64s_min_and_max_but_at_signed_zeros() {
        for a in VALUES {
            for b in VALUES {
                let zeros = a == 0.0 && b == 0.0;
                let same =
                    |x: f64, y: f64| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan());
                if !zeros {
                    assert!(same(rule_min(a, b), a.min(b)), "min({a}, {b})");
                    assert!(same(rule_max(a, b), a.max(b)), "max({a}, {b})");
                }
            }
        }
        assert_eq!(rule_min(0.0, -0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(rule_min(-0.0, 0.0).to_bits(), (-0.0f64).to_bits());
    }

    /// An operation's name, its lanes' result and the f64 operation it must equal.
    type Case<L> = (&'static str, L, fn(f64, f64) -> f64);

    /// Every lane operation on `isa` against the plain path's f64 operation, lane by
    /// lane, bit for bit (a NaN's payload aside: any NaN matches a NaN), over every pair
    /// of awkward values.
    struct Ops;

    impl Pass for Ops {
        type Output = Vec<String>;

        fn run<I: Isa>(self, isa: I) -> Vec<String> {
            let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
            let mut bad = Vec::new();
            let w = I::WIDTH;
            for a in VALUES.chunks(w) {
                for &b in &VALUES {
                    let mut av = [0.0; 4];
                    av[..a.len()].copy_from_slice(a);
                    let (x, y) = (isa.load(&av, a.len()), isa.splat(b));
                    let ops: [Case<I::L>; 11] = [
                        ("+", x + y, |a, b| a + b),
                        ("-", x - y, |a, b| a - b),
                        ("*", x * y, |a, b| a * b),
                        ("/", x / y, |a, b| a / b),
                        ("neg", -x, |a, _| -a),
                        ("min", x.min(y), rule_min),
                        ("max", x.max(y), rule_max),
                        ("abs", x.abs(), |a, _| a.abs()),
                        ("sqrt", x.sqrt(), |a, _| a.sqrt()),
                        ("where_positive", x.where_positive(y), |a, b| {
                            if b > 0.0 { a } else { 0.0 }
                        }),
                        ("each exp", x.each(f64::exp), |a, _| a.exp()),
                    ];
                    for (name, got, want) in ops {
                        let got = isa.lanes(got);
                        for (l, &av) in a.iter().enumerate() {
                            if !same(got[l], want(av, b)) {
                                bad.push(format!(
                                    "{name}({av}, {b}) = {} not {}",
                                    got[l],
                                    want(av, b)
                                ));
                            }
                        }
                    }
                    if !b.is_nan() {
                        let (lo, hi) = (isa.lanes(x.min_of(b)), isa.lanes(x.max_of(b)));
                        for (l, &av) in a.iter().enumerate() {
                            if !same(lo[l], rule_min(av, b)) || !same(hi[l], rule_max(av, b)) {
                                bad.push(format!("min_of/max_of({av}, {b})"));
                            }
                        }
                    }
                }
            }
            // keep and push_kept: every mask of the group's lanes
            for m in 0..(1u32 << w) {
                let keep = [0, 1, 2, 3].map(|l| l < w && m & (1 << l) != 0);
                let kept = isa.lanes(isa.keep(isa.splat(-3.0), m));
                let mut out = vec![7];
                isa.push_kept(&mut out, &[10, 11, 12, 13], m);
                let want: Vec<u32> = std::iter::once(7)
                    .chain((0..w).filter(|&l| keep[l]).map(|l| 10 + l as u32))
                    .collect();
                if out != want {
                    bad.push(format!("push_kept {m:b}: {out:?} not {want:?}"));
                }
                for l in 0..w {
                    let want = if keep[l] { -3.0 } else { 0.0 };
                    if !same(kept[l], want) {
                        bad.push(format!("keep {m:b} lane {l}"));
                    }
                }
            }
            bad
        }
    }

    #[test]
    fn every_lane_operation_is_the_plain_one_bit_for_bit() {
        let plain = Backend::Plain.run(Ops);
        assert!(plain.is_empty(), "plain: {plain:?}");
        if crate::testing::require_lanes("every_lane_operation_is_the_plain_one_bit_for_bit") {
            let best = Backend::best();
            let wide = best.run(Ops);
            assert!(wide.is_empty(), "{best}: {wide:?}");
        }
    }
}
