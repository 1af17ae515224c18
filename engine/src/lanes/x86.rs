//! The x86-64 lanes: four f64 with AVX2 ([`Avx2`], [`X4`]), through `pulp`'s token for
//! the x86-64-v3 level, which proves the CPU has the instructions and makes them safe to
//! call. No fused multiply-add is used (the level has it; the lanes never ask for it, and
//! Rust never contracts a multiply and an add), so the lanes' arithmetic is the plain
//! path's.

use super::{Isa, Lane, Pass, Record};
use nalgebra::Vector2;
use pulp::x86::V3;
use std::arch::x86_64::{__m128d, __m128i, __m256d, __m256i};
use std::ops::{Add, Div, Mul, Neg, Sub};

/// The AVX2 instruction set (the x86-64-v3 level), as a token: a value exists only on a
/// CPU that has it.
#[derive(Clone, Copy, Debug)]
pub struct Avx2(V3);

impl Avx2 {
    /// The token, if this CPU has the level (detected once, then cached).
    #[inline(always)]
    pub fn new() -> Option<Avx2> {
        V3::try_new().map(Avx2)
    }

    /// `pass` compiled with the level's instructions, run.
    #[inline(always)]
    pub fn vectorize<P: Pass>(self, pass: P) -> P::Output {
        struct Run<P>(P, Avx2);
        impl<P: Pass> pulp::NullaryFnOnce for Run<P> {
            type Output = P::Output;
            #[inline(always)]
            fn call(self) -> P::Output {
                self.0.run(self.1)
            }
        }
        self.0.vectorize(Run(pass, self))
    }

    /// Four vectors of four lanes transposed: lane l of each into vector l. Only moves
    /// bits.
    #[inline(always)]
    pub fn transpose(self, r: [__m256d; 4]) -> [__m256d; 4] {
        let a = self.0.avx;
        let (t0, t1) = (
            a._mm256_unpacklo_pd(r[0], r[1]),
            a._mm256_unpackhi_pd(r[0], r[1]),
        );
        let (t2, t3) = (
            a._mm256_unpacklo_pd(r[2], r[3]),
            a._mm256_unpackhi_pd(r[2], r[3]),
        );
        [
            a._mm256_permute2f128_pd::<0x20>(t0, t2),
            a._mm256_permute2f128_pd::<0x20>(t1, t3),
            a._mm256_permute2f128_pd::<0x31>(t0, t2),
            a._mm256_permute2f128_pd::<0x31>(t1, t3),
        ]
    }

    /// Four 2D vectors (x, y) as their x lanes and their y lanes.
    #[inline(always)]
    fn xy(self, p: [__m128d; 4]) -> [X4; 2] {
        let x = self.0.avx;
        // (x0 y0 x2 y2), (x1 y1 x3 y3) -> (x0 x1 x2 x3), (y0 y1 y2 y3)
        let a = x._mm256_insertf128_pd::<1>(x._mm256_castpd128_pd256(p[0]), p[2]);
        let b = x._mm256_insertf128_pd::<1>(x._mm256_castpd128_pd256(p[1]), p[3]);
        let l = |v| X4 { isa: self.0, v };
        [l(x._mm256_unpacklo_pd(a, b)), l(x._mm256_unpackhi_pd(a, b))]
    }

    /// Two vectors of four lanes into four pairs: lane l of each into pair l.
    #[inline(always)]
    fn pairs(self, a: __m256d, b: __m256d) -> [__m128d; 4] {
        let x = self.0.avx;
        // (a0 b0 a2 b2), (a1 b1 a3 b3)
        let (lo, hi) = (x._mm256_unpacklo_pd(a, b), x._mm256_unpackhi_pd(a, b));
        [
            x._mm256_castpd256_pd128(lo),
            x._mm256_castpd256_pd128(hi),
            x._mm256_extractf128_pd::<1>(lo),
            x._mm256_extractf128_pd::<1>(hi),
        ]
    }
}

/// Four f64 lanes (see [`Avx2`]).
#[derive(Clone, Copy, Debug)]
pub struct X4 {
    isa: V3,
    v: __m256d,
}

impl X4 {
    #[inline(always)]
    fn of(&self, v: __m256d) -> X4 {
        X4 { isa: self.isa, v }
    }

    /// All ones in the lanes that are a NaN.
    #[inline(always)]
    fn nan(&self) -> __m256d {
        // _CMP_UNORD_Q
        self.isa.avx._mm256_cmp_pd::<3>(self.v, self.v)
    }
}

macro_rules! op {
    ($trait:ident, $f:ident, $intr:ident) => {
        impl $trait for X4 {
            type Output = X4;
            #[inline(always)]
            fn $f(self, o: X4) -> X4 {
                self.of(self.isa.avx.$intr(self.v, o.v))
            }
        }
    };
}
op!(Add, add, _mm256_add_pd);
op!(Sub, sub, _mm256_sub_pd);
op!(Mul, mul, _mm256_mul_pd);
op!(Div, div, _mm256_div_pd);

impl Neg for X4 {
    type Output = X4;
    /// The sign bit flipped, as f64's negation.
    #[inline(always)]
    fn neg(self) -> X4 {
        let a = self.isa.avx;
        self.of(a._mm256_xor_pd(self.v, a._mm256_set1_pd(-0.0)))
    }
}

impl Lane for X4 {
    #[inline(always)]
    fn splat(self, x: f64) -> X4 {
        self.of(self.isa.avx._mm256_set1_pd(x))
    }

    /// `minpd(other, self)` takes `self` where they are equal or either is a NaN, and
    /// `other` where it is smaller; where `self` is a NaN, `other` is selected instead
    /// ([`Lane::min`]'s rule).
    #[inline(always)]
    fn min(self, o: X4) -> X4 {
        let a = self.isa.avx;
        let m = a._mm256_min_pd(o.v, self.v);
        self.of(a._mm256_blendv_pd(m, o.v, self.nan()))
    }

    /// As [`X4::min`], with `maxpd`.
    #[inline(always)]
    fn max(self, o: X4) -> X4 {
        let a = self.isa.avx;
        let m = a._mm256_max_pd(o.v, self.v);
        self.of(a._mm256_blendv_pd(m, o.v, self.nan()))
    }

    #[inline(always)]
    fn each(self, f: impl Fn(f64) -> f64) -> X4 {
        let a = self.isa.avx;
        let mut l = [0.0; 4];
        // SAFETY: four f64 stored into and loaded from a four-f64 array
        unsafe { a._mm256_storeu_pd(l.as_mut_ptr(), self.v) };
        let l = [f(l[0]), f(l[1]), f(l[2]), f(l[3])];
        self.of(unsafe { a._mm256_loadu_pd(l.as_ptr()) })
    }

    #[inline(always)]
    fn abs(self) -> X4 {
        let a = self.isa.avx;
        self.of(a._mm256_andnot_pd(a._mm256_set1_pd(-0.0), self.v))
    }

    #[inline(always)]
    fn sqrt(self) -> X4 {
        self.of(self.isa.avx._mm256_sqrt_pd(self.v))
    }

    #[inline(always)]
    fn where_positive(self, test: X4) -> X4 {
        let a = self.isa.avx;
        // _CMP_GT_OQ: false where test is a NaN
        let positive = a._mm256_cmp_pd::<30>(test.v, a._mm256_setzero_pd());
        self.of(a._mm256_and_pd(self.v, positive))
    }
}

/// For each 4-bit mask of kept lanes: the byte shuffle that moves the kept 32-bit
/// lanes to the front, in order (unused bytes zeroed).
pub static KEEP_U32: [[u8; 16]; 16] = {
    let mut t = [[0x80u8; 16]; 16];
    let mut m = 0;
    while m < 16 {
        let (mut k, mut lane) = (0, 0);
        while lane < 4 {
            if m & (1 << lane) != 0 {
                let mut b = 0;
                while b < 4 {
                    t[m][4 * k + b] = (4 * lane + b) as u8;
                    b += 1;
                }
                k += 1;
            }
            lane += 1;
        }
        m += 1;
    }
    t
};

/// For each 4-bit mask of kept lanes: the 32-bit permutation that moves the kept
/// 64-bit lanes to the front, in order (unused lanes take lane 0), read off [`KEEP_U32`]
/// (whose kth kept 32-bit lane starts at byte 4 × lane).
pub static KEEP_U64: [[i32; 8]; 16] = {
    let mut t = [[0i32; 8]; 16];
    let mut e = 0;
    while e < 16 * 8 {
        let (m, half) = (e / 8, e % 8);
        let byte = KEEP_U32[m][4 * (half / 2)];
        if byte != 0x80 {
            t[m][half] = (byte / 4 * 2) as i32 + (half % 2) as i32;
        }
        e += 1;
    }
    t
};

/// The masks of [`Avx2::load`]'s first lanes: row p has p lanes set.
const FIRST: [[i64; 4]; 4] = [[0; 4], [-1, 0, 0, 0], [-1, -1, 0, 0], [-1, -1, -1, 0]];

impl Isa for Avx2 {
    type L = X4;
    type Four = __m256d;
    type Two = __m128d;
    const WIDTH: usize = 4;

    #[inline(always)]
    fn splat(self, x: f64) -> X4 {
        X4 {
            isa: self.0,
            v: self.0.avx._mm256_set1_pd(x),
        }
    }

    #[inline(always)]
    fn load(self, a: &[f64], pairs: usize) -> X4 {
        let x = self.0.avx;
        let v = if pairs == 4 {
            let a = &a[..4];
            x._mm256_set_pd(a[3], a[2], a[1], a[0])
        } else {
            let a = &a[..pairs.min(3)];
            // SAFETY: the mask's set lanes are a's (its length checked by the slicing
            // above); a masked-off lane reads no memory
            unsafe {
                let m = x._mm256_loadu_si256(FIRST[a.len()].as_ptr().cast::<__m256i>());
                x._mm256_maskload_pd(a.as_ptr(), m)
            }
        };
        X4 { isa: self.0, v }
    }

    #[inline(always)]
    unsafe fn gather<R: Record>(self, me: &R, records: &[R], js: &[u32], pairs: usize) -> [X4; 8] {
        assert!(pairs <= js.len().min(4));
        let x = self.0.avx;
        let own = me.fields();
        let pad = x._mm256_set_pd(0.0, 0.0, 0.0, own[4]);
        let (mut a, mut b) = ([x._mm256_setzero_pd(); 4], [pad; 4]);
        for l in 0..4 {
            let r = if l < pairs {
                // SAFETY: l < pairs <= js.len() (asserted), and js[l] indexes records
                // (the contract); a bounds check per lane cost some 8 instructions a
                // pair in the pair passes' innermost work (counted)
                unsafe { records.get_unchecked(*js.get_unchecked(l) as usize) }.fields()
            } else {
                own
            };
            // SAFETY: a Record is eight f64 aligned to 64 bytes (its contract): two
            // aligned 32-byte reads inside it
            a[l] = unsafe { x._mm256_load_pd(r.as_ptr()) };
            if l < pairs {
                b[l] = unsafe { x._mm256_load_pd(r.as_ptr().add(4)) };
            }
        }
        let (a, b) = (self.transpose(a), self.transpose(b));
        let l = |v| X4 { isa: self.0, v };
        [
            l(a[0]),
            l(a[1]),
            l(a[2]),
            l(a[3]),
            l(b[0]),
            l(b[1]),
            l(b[2]),
            l(b[3]),
        ]
    }

    #[inline(always)]
    fn lanes(self, l: X4) -> [f64; 4] {
        let mut out = [0.0; 4];
        self.four_sums(l.v, &mut out);
        out
    }

    #[inline(always)]
    fn columns(self, rows: &[[f64; 4]]) -> [X4; 4] {
        let x = self.0.avx;
        let rows = &rows[..4];
        // SAFETY: four reads of four f64 from arrays of four
        let r = unsafe {
            [
                x._mm256_loadu_pd(rows[0].as_ptr()),
                x._mm256_loadu_pd(rows[1].as_ptr()),
                x._mm256_loadu_pd(rows[2].as_ptr()),
                x._mm256_loadu_pd(rows[3].as_ptr()),
            ]
        };
        let t = self.transpose(r);
        let l = |v| X4 { isa: self.0, v };
        [l(t[0]), l(t[1]), l(t[2]), l(t[3])]
    }

    #[inline(always)]
    fn below(self, js: &[u32], bound: usize) -> u32 {
        let s = self.0.sse2;
        let js = &js[..4];
        // SAFETY: a read of four u32 from a slice of four
        let idx = unsafe { s._mm_loadu_si128(js.as_ptr().cast::<__m128i>()) };
        // j < bound unsigned, as a signed compare of both with the top bit flipped
        // (a bound past u32::MAX: every u32 below it but u32::MAX itself, which no index
        // into a slice of u32-indexed particles reaches)
        let flip = s._mm_set1_epi32(i32::MIN);
        let b = s._mm_set1_epi32(bound.min(u32::MAX as usize) as u32 as i32);
        let lower = s._mm_cmpgt_epi32(s._mm_xor_si128(b, flip), s._mm_xor_si128(idx, flip));
        self.0.sse._mm_movemask_ps(s._mm_castsi128_ps(lower)) as u32
    }

    #[inline(always)]
    fn less(self, a: X4, b: X4) -> u32 {
        let x = self.0.avx;
        // _CMP_LT_OQ
        x._mm256_movemask_pd(x._mm256_cmp_pd::<0x11>(a.v, b.v)) as u32
    }

    #[inline(always)]
    fn positions(self, x: &[Vector2<f64>], js: &[u32]) -> [X4; 2] {
        assert!(
            self.below(js, x.len()) == 0b1111,
            "a neighbour index beyond the particles"
        );
        let s = self.0.sse2;
        let base = x.as_ptr().cast::<f64>();
        // SAFETY: every js[l] < x.len() (asserted), and a Vector2<f64> is two f64 in a
        // row (asserted in `super`): x[j]'s two f64 at f64 offsets 2j and 2j + 1
        let (j, p) = (
            |l: usize| 2 * unsafe { *js.get_unchecked(l) } as usize,
            base,
        );
        // SAFETY: as above, for each of the four
        let p = unsafe {
            [
                s._mm_loadu_pd(p.add(j(0))),
                s._mm_loadu_pd(p.add(j(1))),
                s._mm_loadu_pd(p.add(j(2))),
                s._mm_loadu_pd(p.add(j(3))),
            ]
        };
        self.xy(p)
    }

    #[inline(always)]
    fn run_of(self, x: &[Vector2<f64>]) -> [X4; 2] {
        let (s, x) = (self.0.sse2, &x[..4]);
        // SAFETY: the two f64 of each of x[..4] (a Vector2<f64> is two f64 in a row)
        let p = unsafe { [0, 1, 2, 3].map(|k| s._mm_loadu_pd(x[k].as_ptr())) };
        self.xy(p)
    }

    #[inline(always)]
    unsafe fn put_kept(self, out: *mut u32, js: &[u32], keep: u32) {
        let (s, s3) = (self.0.sse2, self.0.ssse3);
        let js = &js[..4];
        let m = keep as usize & 0b1111;
        // SAFETY: reads of four u32 from a slice of four and of a 16-entry table's row;
        // a write of four u32 at `out` (the contract)
        unsafe {
            let idx = s._mm_loadu_si128(js.as_ptr().cast::<__m128i>());
            let shuffle = s._mm_loadu_si128(KEEP_U32[m].as_ptr().cast::<__m128i>());
            s._mm_storeu_si128(out.cast::<__m128i>(), s3._mm_shuffle_epi8(idx, shuffle));
        }
    }

    #[inline(always)]
    unsafe fn put_kept_f64(self, out: *mut f64, v: X4, keep: u32) {
        let (a, a2) = (self.0.avx, self.0.avx2);
        let m = keep as usize & 0b1111;
        // SAFETY: a read of a 16-entry table's row; a write of four f64 at `out` (the
        // contract)
        unsafe {
            let perm = a._mm256_loadu_si256(KEEP_U64[m].as_ptr().cast::<__m256i>());
            let kept = a2._mm256_permutevar8x32_ps(a._mm256_castpd_ps(v.v), perm);
            a._mm256_storeu_pd(out, a._mm256_castps_pd(kept));
        }
    }

    #[inline(always)]
    fn four(self, s: &[f64]) -> __m256d {
        let s = &s[..4];
        // SAFETY: a read of four f64 from a slice of four
        unsafe { self.0.avx._mm256_loadu_pd(s.as_ptr()) }
    }
    #[inline(always)]
    fn four_sums(self, s: __m256d, out: &mut [f64]) {
        let out = &mut out[..4];
        // SAFETY: a write of four f64 into a slice of four
        unsafe { self.0.avx._mm256_storeu_pd(out.as_mut_ptr(), s) };
    }
    #[inline(always)]
    fn two(self, s: [f64; 2]) -> __m128d {
        self.0.sse2._mm_set_pd(s[1], s[0])
    }
    #[inline(always)]
    fn two_sums(self, s: __m128d) -> [f64; 2] {
        let mut out = [0.0; 2];
        // SAFETY: a write of two f64 into an array of two
        unsafe { self.0.sse2._mm_storeu_pd(out.as_mut_ptr(), s) };
        out
    }

    #[inline(always)]
    unsafe fn add_four(
        self,
        si: &mut __m256d,
        of_i: [X4; 4],
        of_j: [X4; 4],
        rj: &[*mut f64; 4],
        pairs: usize,
    ) {
        let x = self.0.avx;
        let ti = self.transpose([of_i[0].v, of_i[1].v, of_i[2].v, of_i[3].v]);
        let tj = self.transpose([of_j[0].v, of_j[1].v, of_j[2].v, of_j[3].v]);
        for l in 0..4 {
            *si = x._mm256_add_pd(*si, ti[l]);
            if l < pairs {
                // SAFETY: rj[l] (l < pairs) points at four f64 aligned to 32 bytes (the
                // contract)
                unsafe {
                    let p = rj[l];
                    x._mm256_store_pd(p, x._mm256_add_pd(x._mm256_load_pd(p), tj[l]));
                }
            }
        }
    }

    #[inline(always)]
    unsafe fn add_two(
        self,
        si: &mut __m128d,
        of_i: [X4; 2],
        of_j: [X4; 2],
        rj: &[*mut f64; 4],
        pairs: usize,
    ) {
        let s = self.0.sse2;
        let pi = self.pairs(of_i[0].v, of_i[1].v);
        let pj = self.pairs(of_j[0].v, of_j[1].v);
        for l in 0..4 {
            *si = s._mm_add_pd(*si, pi[l]);
            if l < pairs {
                // SAFETY: rj[l] (l < pairs) points at two f64 (the contract)
                unsafe {
                    let p = rj[l];
                    s._mm_storeu_pd(p, s._mm_add_pd(s._mm_loadu_pd(p), pj[l]));
                }
            }
        }
    }
}
