//! The aarch64 lanes: two f64 with NEON ([`Neon`], [`X2`]), through `pulp`'s NEON token,
//! which proves the CPU has the instructions and makes them safe to call (NEON is part of
//! the aarch64 target's baseline: every function is compiled with it, so no trampoline
//! into code compiled for it is needed). No fused multiply-add is used, so the lanes'
//! arithmetic is the plain path's.

use super::{Isa, Lane, Record};
use core::arch::aarch64::{float64x2_t, uint64x2_t};
use nalgebra::Vector2;
use pulp::core_arch::aarch64::Neon as N;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// The NEON instruction set, as a token: a value exists only on a CPU that has it.
#[derive(Clone, Copy, Debug)]
pub struct Neon(N);

impl Neon {
    /// The token, if this CPU has NEON (every aarch64 CPU Linux runs on).
    #[inline(always)]
    pub fn new() -> Option<Neon> {
        pulp::aarch64::Neon::try_new().map(|t| Neon(t.neon))
    }

    /// Lanes of a raw vector.
    #[inline(always)]
    fn x2(self, v: float64x2_t) -> X2 {
        X2(self.0, v)
    }
}

/// Two f64 lanes (see [`Neon`]).
#[derive(Clone, Copy, Debug)]
pub struct X2(N, float64x2_t);

macro_rules! op {
    ($trait:ident, $f:ident, $intr:ident) => {
        impl $trait for X2 {
            type Output = X2;
            #[inline(always)]
            fn $f(self, o: X2) -> X2 {
                X2(self.0, self.0.$intr(self.1, o.1))
            }
        }
    };
}
op!(Add, add, vaddq_f64);
op!(Sub, sub, vsubq_f64);
op!(Mul, mul, vmulq_f64);
op!(Div, div, vdivq_f64);

impl Neg for X2 {
    type Output = X2;
    /// The sign bit flipped, as f64's negation.
    #[inline(always)]
    fn neg(self) -> X2 {
        X2(self.0, self.0.vnegq_f64(self.1))
    }
}

impl X2 {
    /// `o` where `take` or where `self` is a NaN, else `self` ([`Lane::min`]'s
    /// compare-and-select rule).
    #[inline(always)]
    fn or_where(self, take: uint64x2_t, o: X2) -> X2 {
        let n = self.0;
        // self = self is false only for a NaN
        let number = n.vceqq_f64(self.1, self.1);
        let take = n.vorrq_u64(take, n.veorq_u64(number, n.vdupq_n_u64(u64::MAX)));
        X2(n, n.vbslq_f64(take, o.1, self.1))
    }
}

impl Lane for X2 {
    #[inline(always)]
    fn splat(self, x: f64) -> X2 {
        X2(self.0, self.0.vdupq_n_f64(x))
    }
    #[inline(always)]
    fn min(self, o: X2) -> X2 {
        self.or_where(self.0.vcltq_f64(o.1, self.1), o)
    }
    #[inline(always)]
    fn max(self, o: X2) -> X2 {
        self.or_where(self.0.vcgtq_f64(o.1, self.1), o)
    }
    #[inline(always)]
    fn each(self, f: impl Fn(f64) -> f64) -> X2 {
        let isa = Neon(self.0);
        let l = isa.lanes(self);
        isa.load(&[f(l[0]), f(l[1])], 2)
    }
    #[inline(always)]
    fn abs(self) -> X2 {
        X2(self.0, self.0.vabsq_f64(self.1))
    }
    #[inline(always)]
    fn sqrt(self) -> X2 {
        X2(self.0, self.0.vsqrtq_f64(self.1))
    }
    #[inline(always)]
    fn where_positive(self, test: X2) -> X2 {
        let n = self.0;
        // false where test is a NaN
        let positive = n.vcgtq_f64(test.1, n.vdupq_n_f64(0.0));
        let kept = n.vandq_u64(n.vreinterpretq_u64_f64(self.1), positive);
        X2(n, n.vreinterpretq_f64_u64(kept))
    }
}

impl Neon {
    /// Lane l of `a` and of `b` as a pair (lane 0: (a0, b0); lane 1: (a1, b1)).
    #[inline(always)]
    fn pair(self, a: float64x2_t, b: float64x2_t, l: usize) -> float64x2_t {
        if l == 0 {
            self.0.vzip1q_f64(a, b)
        } else {
            self.0.vzip2q_f64(a, b)
        }
    }

    /// Two f64 at `p`.
    ///
    /// # Safety
    /// `p` is valid for reads of two f64.
    #[inline(always)]
    unsafe fn read(self, p: *const f64) -> float64x2_t {
        // SAFETY: the contract
        unsafe { self.0.vld1q_f64(p) }
    }

    /// Two f64 to `p`.
    ///
    /// # Safety
    /// `p` is valid for writes of two f64.
    #[inline(always)]
    unsafe fn write(self, p: *mut f64, v: float64x2_t) {
        // SAFETY: the contract
        unsafe { self.0.vst1q_f64(p, v) }
    }
}

impl Isa for Neon {
    type L = X2;
    type Four = [float64x2_t; 2];
    type Two = float64x2_t;
    const WIDTH: usize = 2;

    #[inline(always)]
    fn splat(self, x: f64) -> X2 {
        self.x2(self.0.vdupq_n_f64(x))
    }

    #[inline(always)]
    fn load(self, a: &[f64], pairs: usize) -> X2 {
        if pairs >= 2 {
            let a = &a[..2];
            // SAFETY: a read of two f64 from a slice of two
            self.x2(unsafe { self.read(a.as_ptr()) })
        } else {
            let first = if pairs == 1 { a[0] } else { 0.0 };
            self.x2(self.0.vsetq_lane_f64::<0>(first, self.0.vdupq_n_f64(0.0)))
        }
    }

    #[inline(always)]
    unsafe fn gather<R: Record>(self, me: &R, records: &[R], js: &[u32], pairs: usize) -> [X2; 8] {
        assert!(pairs <= js.len().min(2));
        let own = me.fields();
        let pad = [own[0], own[1], own[2], own[3], own[4], 0.0, 0.0, 0.0];
        let rec = |l: usize| -> [f64; 8] {
            if l < pairs {
                // SAFETY: l < pairs ≤ js.len() (asserted), and js[l] indexes records
                // (the contract)
                *unsafe { records.get_unchecked(*js.get_unchecked(l) as usize) }.fields()
            } else {
                pad
            }
        };
        let (a, b) = (rec(0), rec(1));
        let mut out = [self.splat(0.0); 8];
        for k in [0, 2, 4, 6] {
            // SAFETY: reads of two f64 from arrays of eight, at offset k ≤ 6
            let (va, vb) = unsafe { (self.read(a.as_ptr().add(k)), self.read(b.as_ptr().add(k))) };
            out[k] = self.x2(self.0.vzip1q_f64(va, vb));
            out[k + 1] = self.x2(self.0.vzip2q_f64(va, vb));
        }
        out
    }

    #[inline(always)]
    fn lanes(self, l: X2) -> [f64; 4] {
        let n = self.0;
        [
            n.vgetq_lane_f64::<0>(l.1),
            n.vgetq_lane_f64::<1>(l.1),
            0.0,
            0.0,
        ]
    }

    #[inline(always)]
    fn columns(self, rows: &[[f64; 4]]) -> [X2; 4] {
        let rows = &rows[..2];
        // SAFETY: reads of two f64 from arrays of four, at offsets 0 and 2
        let (a, b) = unsafe {
            let (r0, r1) = (rows[0].as_ptr(), rows[1].as_ptr());
            (
                [self.read(r0), self.read(r0.add(2))],
                [self.read(r1), self.read(r1.add(2))],
            )
        };
        let n = self.0;
        [
            self.x2(n.vzip1q_f64(a[0], b[0])),
            self.x2(n.vzip2q_f64(a[0], b[0])),
            self.x2(n.vzip1q_f64(a[1], b[1])),
            self.x2(n.vzip2q_f64(a[1], b[1])),
        ]
    }

    #[inline(always)]
    fn below(self, js: &[u32], bound: usize) -> u32 {
        u32::from((js[0] as usize) < bound) | u32::from((js[1] as usize) < bound) << 1
    }

    #[inline(always)]
    fn less(self, a: X2, b: X2) -> u32 {
        let n = self.0;
        let m = n.vcltq_f64(a.1, b.1);
        (n.vgetq_lane_u64::<0>(m) & 1 | n.vgetq_lane_u64::<1>(m) & 2) as u32
    }

    #[inline(always)]
    fn positions(self, x: &[Vector2<f64>], js: &[u32]) -> [X2; 2] {
        self.run_of(&[x[js[0] as usize], x[js[1] as usize]])
    }

    #[inline(always)]
    fn run_of(self, x: &[Vector2<f64>]) -> [X2; 2] {
        let x = &x[..2];
        // SAFETY: the four f64 of x[..2] (a Vector2<f64> is two f64 in a row, asserted
        // in `super`)
        let (p, q) = unsafe {
            let base = x.as_ptr().cast::<f64>();
            (self.read(base), self.read(base.add(2)))
        };
        let n = self.0;
        [self.x2(n.vzip1q_f64(p, q)), self.x2(n.vzip2q_f64(p, q))]
    }

    #[inline(always)]
    unsafe fn put_kept(self, out: *mut u32, js: &[u32], keep: u32) {
        let (a, b) = (js[0], js[1]);
        // SAFETY: writes within the two u32 at `out` (the contract): lane 1 lands after
        // lane 0 where lane 0 is kept, on it where it is not
        unsafe {
            out.add(1).write(b);
            out.write(a);
            out.add((keep & 1) as usize).write(b);
        }
    }

    #[inline(always)]
    unsafe fn put_kept_f64(self, out: *mut f64, v: X2, keep: u32) {
        let [a, b, _, _] = self.lanes(v);
        // SAFETY: as put_kept's, for two f64
        unsafe {
            out.add(1).write(b);
            out.write(a);
            out.add((keep & 1) as usize).write(b);
        }
    }

    #[inline(always)]
    fn four(self, s: &[f64]) -> [float64x2_t; 2] {
        let s = &s[..4];
        // SAFETY: reads of two f64 from a slice of four, at offsets 0 and 2
        unsafe { [self.read(s.as_ptr()), self.read(s.as_ptr().add(2))] }
    }
    #[inline(always)]
    fn four_sums(self, s: [float64x2_t; 2], out: &mut [f64]) {
        let out = &mut out[..4];
        // SAFETY: writes of two f64 into a slice of four, at offsets 0 and 2
        unsafe {
            self.write(out.as_mut_ptr(), s[0]);
            self.write(out.as_mut_ptr().add(2), s[1]);
        }
    }
    #[inline(always)]
    fn two(self, s: [f64; 2]) -> float64x2_t {
        // SAFETY: a read of two f64 from an array of two
        unsafe { self.read(s.as_ptr()) }
    }
    #[inline(always)]
    fn two_sums(self, s: float64x2_t) -> [f64; 2] {
        let [a, b, _, _] = self.lanes(self.x2(s));
        [a, b]
    }

    #[inline(always)]
    unsafe fn add_four(
        self,
        si: &mut [float64x2_t; 2],
        of_i: [X2; 4],
        of_j: [X2; 4],
        rj: &[*mut f64; 4],
        pairs: usize,
    ) {
        let n = self.0;
        for (l, &p) in rj[..2].iter().enumerate() {
            si[0] = n.vaddq_f64(si[0], self.pair(of_i[0].1, of_i[1].1, l));
            si[1] = n.vaddq_f64(si[1], self.pair(of_i[2].1, of_i[3].1, l));
            if l < pairs {
                // SAFETY: rj[l] (l < pairs) points at four f64 (the contract)
                unsafe {
                    let q = p.add(2);
                    let add = |at: *mut f64, a: X2, b: X2| {
                        self.write(at, n.vaddq_f64(self.read(at), self.pair(a.1, b.1, l)))
                    };
                    add(p, of_j[0], of_j[1]);
                    add(q, of_j[2], of_j[3]);
                }
            }
        }
    }

    #[inline(always)]
    unsafe fn add_two(
        self,
        si: &mut float64x2_t,
        of_i: [X2; 2],
        of_j: [X2; 2],
        rj: &[*mut f64; 4],
        pairs: usize,
    ) {
        let n = self.0;
        for (l, &p) in rj[..2].iter().enumerate() {
            *si = n.vaddq_f64(*si, self.pair(of_i[0].1, of_i[1].1, l));
            if l < pairs {
                // SAFETY: rj[l] (l < pairs) points at two f64 (the contract)
                unsafe {
                    let sum = n.vaddq_f64(self.read(p), self.pair(of_j[0].1, of_j[1].1, l));
                    self.write(p, sum);
                }
            }
        }
    }
}
