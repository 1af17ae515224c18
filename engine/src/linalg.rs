//! A small dense square matrix (n ≤ 4) on the stack, for the (d+1)×(d+1) moment
//! matrices of the corrected schemes.
//!
//! nalgebra's fixed-size matrices cannot be sized `D + 1` from a const generic `D` on
//! stable Rust, so the correction matrices use this fixed 4×4 buffer with an active size.
//! Inversion is Gauss–Jordan with partial pivoting; conditioning is the 1-norm
//! condition number κ₁ = ‖A‖₁ ‖A⁻¹‖₁, which is scale-free when the matrix is built from
//! dimensionless moments (see [`crate::scheme`]).

use crate::lanes::Lane;

/// Largest supported size: d + 1 for d = 3.
pub const MAX_N: usize = 4;

/// An n×n matrix, n ≤ [`MAX_N`], stored row-major in a 4×4 buffer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmallMat {
    /// Active size.
    pub n: usize,
    /// Entries; only `a[r][c]` with r, c < n are meaningful.
    pub a: [[f64; MAX_N]; MAX_N],
}

impl SmallMat {
    /// The n×n zero matrix.
    #[inline]
    pub fn zeros(n: usize) -> Self {
        debug_assert!(n <= MAX_N);
        SmallMat {
            n,
            a: [[0.0; MAX_N]; MAX_N],
        }
    }

    /// The n×n identity.
    #[inline]
    pub fn identity(n: usize) -> Self {
        let mut m = Self::zeros(n);
        for i in 0..n {
            m.a[i][i] = 1.0;
        }
        m
    }

    /// ‖A‖₁: the largest absolute column sum.
    pub fn norm1(&self) -> f64 {
        (0..self.n)
            .map(|c| (0..self.n).map(|r| self.a[r][c].abs()).sum::<f64>())
            .fold(0.0, f64::max)
    }

    /// y = A x for the first n entries of x.
    #[inline]
    pub fn mul_vec(&self, x: &[f64; MAX_N]) -> [f64; MAX_N] {
        let mut y = [0.0; MAX_N];
        for (r, yr) in y.iter_mut().enumerate().take(self.n) {
            let mut s = 0.0;
            for (c, xc) in x.iter().enumerate().take(self.n) {
                s += self.a[r][c] * xc;
            }
            *yr = s;
        }
        y
    }

    /// The inverse and the 1-norm condition number, or `None` when a pivot vanishes
    /// (exactly singular, or non-finite entries).
    pub fn inverse_with_condition(&self) -> Option<(SmallMat, f64)> {
        let n = self.n;
        if (0..n).any(|r| (0..n).any(|c| !self.a[r][c].is_finite())) {
            return None;
        }
        if n == 3 {
            self.inverse3()
        } else {
            self.inverse_pivoted()
        }
    }

    /// Gauss–Jordan elimination with partial pivoting (any n ≤ 4; non-finite entries
    /// already excluded).
    fn inverse_pivoted(&self) -> Option<(SmallMat, f64)> {
        let n = self.n;
        let mut m = self.a;
        let mut inv = SmallMat::identity(n).a;
        for col in 0..n {
            // partial pivoting
            let mut p = col;
            let mut best = m[col][col].abs();
            for (r, row) in m.iter().enumerate().take(n).skip(col + 1) {
                if row[col].abs() > best {
                    best = row[col].abs();
                    p = r;
                }
            }
            if best == 0.0 || !best.is_finite() {
                return None;
            }
            m.swap(col, p);
            inv.swap(col, p);
            let d = 1.0 / m[col][col];
            for c in 0..n {
                m[col][c] *= d;
                inv[col][c] *= d;
            }
            for r in 0..n {
                if r != col {
                    let f = m[r][col];
                    if f != 0.0 {
                        for c in 0..n {
                            m[r][c] -= f * m[col][c];
                            inv[r][c] -= f * inv[col][c];
                        }
                    }
                }
            }
        }
        let inv = SmallMat { n, a: inv };
        let cond = self.norm1() * inv.norm1();
        if cond.is_finite() {
            Some((inv, cond))
        } else {
            None
        }
    }
}

impl SmallMat {
    /// The 3×3 inverse by cofactors (the 2D correction matrices, once per particle and
    /// step in the engine): [`inverse3`] of the leading 3×3 block.
    fn inverse3(&self) -> Option<(SmallMat, f64)> {
        let a = &self.a;
        let block = [0, 1, 2].map(|r| [a[r][0], a[r][1], a[r][2]]);
        let (inv3, cond) = inverse3(&block)?;
        let mut inv = SmallMat::zeros(3);
        for (row, r3) in inv.a.iter_mut().zip(inv3) {
            row[..3].copy_from_slice(&r3);
        }
        Some((inv, cond))
    }
}

/// The inverse of a 3×3 matrix (finite entries) by cofactors, A⁻¹ = adj(A)/det A, and
/// its 1-norm condition number κ₁ = ‖A‖₁ ‖A⁻¹‖₁, with the pivoted elimination's
/// contract: `None` when det A is 0 or the result is not finite. For the conditions
/// accepted here (κ₁ ≤ 1e6) its error is of the same order, κ·ε. (The same operations
/// as [`SmallMat::norm1`] for the norms, so [`SmallMat::inverse_with_condition`] and the
/// engine's straight-line solve give the same bits.)
#[inline]
pub fn inverse3(a: &[[f64; 3]; 3]) -> Option<([[f64; 3]; 3], f64)> {
    let (inv, det, cond) = inverse3_lanes(a);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    cond.is_finite().then_some((inv, cond))
}

/// [`inverse3`]'s arithmetic in lanes (one f64, or one 3×3 system per lane): the inverse
/// by cofactors, the determinant and the 1-norm condition number ‖A‖₁‖A⁻¹‖₁, whatever
/// they are (the caller decides what a zero or non-finite determinant or condition means).
#[inline(always)]
pub fn inverse3_lanes<L: Lane>(a: &[[L; 3]; 3]) -> ([[L; 3]; 3], L, L) {
    let c00 = a[1][1] * a[2][2] - a[1][2] * a[2][1];
    let c01 = a[1][2] * a[2][0] - a[1][0] * a[2][2];
    let c02 = a[1][0] * a[2][1] - a[1][1] * a[2][0];
    let det = a[0][0] * c00 + a[0][1] * c01 + a[0][2] * c02;
    let d = det.splat(1.0) / det;
    let inv = [
        [
            c00 * d,
            (a[0][2] * a[2][1] - a[0][1] * a[2][2]) * d,
            (a[0][1] * a[1][2] - a[0][2] * a[1][1]) * d,
        ],
        [
            c01 * d,
            (a[0][0] * a[2][2] - a[0][2] * a[2][0]) * d,
            (a[0][2] * a[1][0] - a[0][0] * a[1][2]) * d,
        ],
        [
            c02 * d,
            (a[0][1] * a[2][0] - a[0][0] * a[2][1]) * d,
            (a[0][0] * a[1][1] - a[0][1] * a[1][0]) * d,
        ],
    ];
    let cond = norm1_3(a) * norm1_3(&inv);
    (inv, det, cond)
}

/// A 3×3 matrix's 1-norm in lanes: each column's sum of magnitudes (a sum from zero: its
/// first addition gives the first magnitude), their maximum from zero. (A function, not
/// a closure: a closure is compiled without the lanes' instruction set and would call
/// each lane operation.)
#[inline(always)]
fn norm1_3<L: Lane>(m: &[[L; 3]; 3]) -> L {
    let col = |c: usize| [m[0][c], m[1][c], m[2][c]];
    let mut n = m[0][0].splat(0.0);
    for [a, b, c] in [col(0), col(1), col(2)] {
        n = n.max(a.abs() + b.abs() + c.abs());
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_of_known_matrix() {
        let mut m = SmallMat::zeros(3);
        m.a[0] = [2.0, 1.0, 0.0, 0.0];
        m.a[1] = [1.0, 3.0, 1.0, 0.0];
        m.a[2] = [0.0, 1.0, 4.0, 0.0];
        let (inv, cond) = m.inverse_with_condition().unwrap();
        for r in 0..3 {
            let mut e = [0.0; MAX_N];
            e[r] = 1.0;
            let col = inv.mul_vec(&e);
            let back = m.mul_vec(&col);
            for (c, b) in back.iter().enumerate().take(3) {
                let want = if c == r { 1.0 } else { 0.0 };
                assert!((b - want).abs() < 1e-14);
            }
        }
        // ‖A‖₁ = 5; by hand A⁻¹ = [11 −4 1; −4 8 −2; 1 −2 5]/18, so ‖A⁻¹‖₁ = 16/18
        assert!((cond - 5.0 * 16.0 / 18.0).abs() < 1e-12, "{cond}");
    }

    #[test]
    fn singular_and_nearly_singular() {
        let mut m = SmallMat::zeros(2);
        m.a[0] = [1.0, 2.0, 0.0, 0.0];
        m.a[1] = [2.0, 4.0, 0.0, 0.0];
        // exactly singular in floating point: the second pivot is 0
        assert!(m.inverse_with_condition().is_none());
        m.a[1][1] = 4.0 + 1e-12;
        let (_, cond) = m.inverse_with_condition().unwrap();
        assert!(cond > 1e12);
        assert!(SmallMat::zeros(3).inverse_with_condition().is_none());
        let mut nan = SmallMat::identity(2);
        nan.a[0][1] = f64::NAN;
        assert!(nan.inverse_with_condition().is_none());
        // rank 2 in 3×3: the cofactor determinant is exactly 0 in floating point
        let mut r2 = SmallMat::zeros(3);
        r2.a[0] = [1.0, 2.0, 3.0, 0.0];
        r2.a[1] = [2.0, 4.0, 6.0, 0.0];
        r2.a[2] = [1.0, 0.0, 1.0, 0.0];
        assert!(r2.inverse_with_condition().is_none());
        assert!(r2.inverse_pivoted().is_none());
    }

    #[test]
    fn cofactor_and_pivoted_inverses_agree() {
        // The 3×3 cofactor inverse and the pivoted elimination are both accurate to
        // about κ·ε: on random matrices with κ₁ up to ~1e4 they agree to 1e-15·κ
        // relative to ‖A⁻¹‖ (a wrong cofactor would be O(1) off); the condition
        // numbers to the same relative tolerance.
        let mut rng = crate::rng::SplitMix64::new(9);
        let mut tested = 0;
        for _ in 0..2000 {
            let mut m = SmallMat::zeros(3);
            for r in 0..3 {
                for c in 0..3 {
                    m.a[r][c] = rng.uniform(-1.0, 1.0);
                }
            }
            let (Some((a, ca)), Some((b, cb))) = (m.inverse3(), m.inverse_pivoted()) else {
                continue;
            };
            if cb > 1e4 {
                continue;
            }
            tested += 1;
            let scale = b.norm1();
            for r in 0..3 {
                for c in 0..3 {
                    let d = (a.a[r][c] - b.a[r][c]).abs();
                    assert!(d <= 1e-15 * cb * scale, "{d} at κ = {cb}");
                }
            }
            assert!((ca - cb).abs() <= 1e-15 * cb * cb, "κ {ca} vs {cb}");
        }
        assert!(tested > 1500, "{tested}");
    }
}
