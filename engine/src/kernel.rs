//! Smoothing kernels W(r, h) for 1, 2 and 3 dimensions.
//!
//! Every kernel is radial, W(r, h) = α_d(h) f(R) with R = r/h, and vanishes for
//! r ≥ κh, where κ is the kernel's [`Kernel::support_factor`]. The normalisation
//! α_d makes ∫ W dV = 1 over ℝ^d; the unit tests check every constant by quadrature
//! instead of trusting a printed value.
//!
//! | kernel | f(R) | κ | α₁ | α₂ | α₃ |
//! |---|---|---|---|---|---|
//! | cubic spline (paper eq. 6) | 2/3 − R² + R³/2 (R<1); (2−R)³/6 (R<2) | 2 | 1/h | 15/(7πh²) | 3/(2πh³) |
//! | quintic spline (paper eq. 7) | (3−R)⁵ − 6(2−R)⁵ + 15(1−R)⁵, terms dropped as R passes 1, 2 | 3 | 1/(120h) | 7/(478πh²) | 1/(120πh³) |
//! | Gaussian | exp(−R²), **truncated at R = 3** | 3 | 1/(√π h) | 1/(πh²) | 1/(π^{3/2}h³) |
//! | Wendland C2 | 1D: (1−q)³(1+3q); 2D/3D: (1−q)⁴(1+4q), q = R/2 | 2 | 5/(8h) | 7/(4πh²) | 21/(16πh³) |
//!
//! The Gaussian is cut at 3h and *not* renormalised: its integral falls short of 1 by
//! erfc(3) ≈ 2.2e-5 in 1D, e^{−9} ≈ 1.2e-4 in 2D and erfc(3) + 6e^{−9}/√π ≈ 4.4e-4
//! in 3D, and W jumps by α e^{−9} at the cut. This is the usual practice (Liu & Liu 2003)
//! and keeps the kernel equal to the one in the paper inside its support.
//!
//! **The cut is decided away from rounding.** Because of the jump, a neighbour exactly at
//! r = 3h — which lattices produce whenever 3h is a lattice distance, e.g. h = Δx —
//! would contribute α e^{−9} or nothing depending on the last bit of |x_j − x_i|/h, so a
//! result would change with the unit of length or the place of the origin. The support is
//! open (W = 0 for R ≥ 3, as for the splines at R = κ) and a neighbour counts as outside
//! already for R ≥ [`GAUSSIAN_CUT`] = 3(1 − [`CUT_BAND`]): a dimensionless band of 1e-9
//! that covers the rounding of R (a few 1e-16 relative, times |x|/h for coordinates far
//! from the origin: safe up to |x| ~ 10⁶ h) while moving the cut by a negligible amount
//! (the Gaussian over the band carries ~3e-9 · α e^{−9} of weight). The splines vanish
//! continuously at R = κ, so rounding there changes W only by O(ε³) and needs no band.
//!
//! "The paper" throughout sphlab is the study that compares traditional SPH, DSPH, FPM-SPH
//! and KGF-SPH with the cubic spline, quintic spline and Gaussian kernels. Its printed 2D
//! quintic constant has a typo; every constant here is the one quadrature confirms.

use crate::lanes::Lane;
use nalgebra::SVector;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A smoothing kernel. `Copy`, switchable while a simulation runs.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum, Default,
)]
#[serde(rename_all = "snake_case")]
#[value(rename_all = "snake_case")]
pub enum Kernel {
    /// Cubic B-spline, support 2h (Monaghan & Lattanzio 1985; paper eq. 6).
    #[default]
    CubicSpline,
    /// Quintic B-spline, support 3h (Morris 1996; paper eq. 7).
    QuinticSpline,
    /// Gaussian exp(−r²/h²), truncated at 3h without renormalisation.
    Gaussian,
    /// Wendland C2, support 2h (Wendland 1995; Dehnen & Aly 2012). Not in the paper.
    WendlandC2,
}

/// Relative width of the band below the Gaussian's cut R = 3 in which a neighbour
/// already counts as outside the support (see the module docs). Dimensionless: no unit of
/// length enters the decision.
pub const CUT_BAND: f64 = 1e-9;

/// Where the truncated Gaussian is cut, in units of h: W = 0 for R ≥ 3(1 − [`CUT_BAND`]).
pub const GAUSSIAN_CUT: f64 = 3.0 * (1.0 - CUT_BAND);

/// `$body` with `$shape` bound to `$kernel`'s shape f(q), f′(q) in dimension `$dim`
/// ([`Kernel::shape`]) as a closure whose kernel is known at compile time: one copy of
/// `$body` per kernel, for a loop over pairs that would otherwise match on the kernel at
/// every pair (the same operations).
macro_rules! with_shape {
    ($kernel:expr, $dim:expr, $shape:ident => $body:expr) => {
        match $kernel {
            $crate::kernel::Kernel::CubicSpline => {
                let $shape = |q: f64| $crate::kernel::Kernel::CubicSpline.shape(q, $dim);
                $body
            }
            $crate::kernel::Kernel::QuinticSpline => {
                let $shape = |q: f64| $crate::kernel::Kernel::QuinticSpline.shape(q, $dim);
                $body
            }
            $crate::kernel::Kernel::Gaussian => {
                let $shape = |q: f64| $crate::kernel::Kernel::Gaussian.shape(q, $dim);
                $body
            }
            $crate::kernel::Kernel::WendlandC2 => {
                let $shape = |q: f64| $crate::kernel::Kernel::WendlandC2.shape(q, $dim);
                $body
            }
        }
    };
}
pub(crate) use with_shape;

impl Kernel {
    /// Every kernel, in the order the CLI and the GUI list them.
    pub const ALL: [Kernel; 4] = [
        Kernel::CubicSpline,
        Kernel::QuinticSpline,
        Kernel::Gaussian,
        Kernel::WendlandC2,
    ];

    /// The kernel's name as written in case files, the CSV output and the CLI.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::CubicSpline => "cubic_spline",
            Kernel::QuinticSpline => "quintic_spline",
            Kernel::Gaussian => "gaussian",
            Kernel::WendlandC2 => "wendland_c2",
        }
    }

    /// Parse a name as [`Kernel::name`] writes it.
    pub fn from_name(name: &str) -> Option<Kernel> {
        Kernel::ALL.into_iter().find(|k| k.name() == name)
    }

    /// κ: the kernel vanishes for r ≥ κh.
    #[inline]
    pub fn support_factor(self) -> f64 {
        match self {
            Kernel::CubicSpline | Kernel::WendlandC2 => 2.0,
            Kernel::QuinticSpline | Kernel::Gaussian => 3.0,
        }
    }

    /// Support radius κh.
    #[inline]
    pub fn support(self, h: f64) -> f64 {
        self.support_factor() * h
    }

    /// α_d(h): the normalisation constant in dimension `dim` (1, 2 or 3).
    ///
    /// # Panics
    /// If `dim` is not 1, 2 or 3 (a programming error: dimensions are const generics).
    #[inline(always)]
    pub fn sigma(self, h: f64, dim: usize) -> f64 {
        let c = match (self, dim) {
            (Kernel::CubicSpline, 1) => 1.0,
            (Kernel::CubicSpline, 2) => 15.0 / (7.0 * PI),
            (Kernel::CubicSpline, 3) => 3.0 / (2.0 * PI),
            (Kernel::QuinticSpline, 1) => 1.0 / 120.0,
            (Kernel::QuinticSpline, 2) => 7.0 / (478.0 * PI),
            (Kernel::QuinticSpline, 3) => 1.0 / (120.0 * PI),
            (Kernel::Gaussian, 1) => 1.0 / PI.sqrt(),
            (Kernel::Gaussian, 2) => 1.0 / PI,
            (Kernel::Gaussian, 3) => 1.0 / (PI * PI.sqrt()),
            (Kernel::WendlandC2, 1) => 5.0 / 8.0,
            (Kernel::WendlandC2, 2) => 7.0 / (4.0 * PI),
            (Kernel::WendlandC2, 3) => 21.0 / (16.0 * PI),
            (_, d) => panic!("kernels are defined for dimensions 1 to 3, not {d}"),
        };
        c / h.powi(dim as i32)
    }

    /// The shape f(R) and its derivative f′(R), without normalisation:
    #[inline(always)]
    /// W = [`Kernel::sigma`] · f(r/h) and ∂W/∂r = sigma · f′(r/h) / h.
    pub fn shape(self, q: f64, dim: usize) -> (f64, f64) {
        self.shape_lanes(q, dim)
    }

    /// [`Kernel::shape`] in lanes (one f64, or one q per lane): its formulas, written once.
    #[inline(always)]
    pub fn shape_lanes<L: Lane>(self, q: L, dim: usize) -> (L, L) {
        // Written branch-free with truncated powers t₊ = max(t, 0): neighbour distances
        // are in random order, and a branch per spline piece mispredicts about half the
        // time. The piecewise forms in the table are these sums expanded. (c − q)₊ is
        // never −0 (c − q is +0 where they are equal), so the maximum's choice between
        // zeros of both signs cannot arise.
        match self {
            Kernel::CubicSpline => {
                // [(2−q)₊³ − 4(1−q)₊³]/6
                let t2 = (q.splat(2.0) - q).max_of(0.0);
                let t1 = (q.splat(1.0) - q).max_of(0.0);
                (
                    (t2 * t2 * t2 - q.splat(4.0) * t1 * t1 * t1) * q.splat(1.0 / 6.0),
                    q.splat(2.0) * t1 * t1 - q.splat(0.5) * t2 * t2,
                )
            }
            Kernel::QuinticSpline => {
                // (3−q)₊⁵ − 6(2−q)₊⁵ + 15(1−q)₊⁵
                let t3 = (q.splat(3.0) - q).max_of(0.0);
                let t2 = (q.splat(2.0) - q).max_of(0.0);
                let t1 = (q.splat(1.0) - q).max_of(0.0);
                let (p3, p2, p1) = (t3 * t3 * t3 * t3, t2 * t2 * t2 * t2, t1 * t1 * t1 * t1);
                (
                    p3 * t3 - q.splat(6.0) * p2 * t2 + q.splat(15.0) * p1 * t1,
                    q.splat(-5.0) * p3 + q.splat(30.0) * p2 - q.splat(75.0) * p1,
                )
            }
            Kernel::Gaussian => {
                let e = (-q * q).each(f64::exp);
                let inside = q.each(|q| if q < GAUSSIAN_CUT { 1.0 } else { 0.0 });
                (inside * e, q.splat(-2.0) * q * e * inside)
            }
            Kernel::WendlandC2 => {
                let s = q.splat(0.5) * q;
                let t = (q.splat(1.0) - s).max_of(0.0);
                if dim == 1 {
                    // (1−s)₊³(1+3s); d/dq = ½ d/ds = ½(−12 s (1−s)²)
                    (
                        t * t * t * (q.splat(1.0) + q.splat(3.0) * s),
                        q.splat(-6.0) * s * t * t,
                    )
                } else {
                    // (1−s)₊⁴(1+4s); d/ds = −20 s (1−s)³
                    let t3 = t * t * t;
                    (
                        t3 * t * (q.splat(1.0) + q.splat(4.0) * s),
                        q.splat(-10.0) * s * t3,
                    )
                }
            }
        }
    }

    /// W(r, h) in dimension `dim`.
    #[inline]
    pub fn w(self, r: f64, h: f64, dim: usize) -> f64 {
        self.sigma(h, dim) * self.shape(r / h, dim).0
    }

    /// ∂W/∂r (r, h) in dimension `dim`; ≤ 0 for every kernel here.
    #[inline]
    pub fn dw_dr(self, r: f64, h: f64, dim: usize) -> f64 {
        self.sigma(h, dim) / h * self.shape(r / h, dim).1
    }

    /// W and ∂W/∂r together (one evaluation of the shape).
    #[inline]
    pub fn w_dw(self, r: f64, h: f64, dim: usize) -> (f64, f64) {
        let s = self.sigma(h, dim);
        let (f, df) = self.shape(r / h, dim);
        (s * f, s / h * df)
    }

    /// W(x_i − x_j) and its gradient with respect to x_i, ∇ᵢW = W′(r) (x_i − x_j)/r.
    /// The gradient is zero at r = 0.
    #[inline]
    pub fn w_grad<const D: usize>(self, dx: SVector<f64, D>, h: f64) -> (f64, SVector<f64, D>) {
        let r = dx.norm();
        let (w, dw) = self.w_dw(r, h, D);
        if r > 0.0 {
            (w, dx * (dw / r))
        } else {
            (w, SVector::zeros())
        }
    }
}

impl std::fmt::Display for Kernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gauss–Legendre nodes and weights on [−1, 1], 8 points: exact for polynomials of
    /// degree ≤ 15, so exact for every spline piece here (degree ≤ 5, times r² in 3D).
    const GL8: [(f64, f64); 8] = [
        (-0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
        (-0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
        (-0.525_532_409_916_329, 0.313_706_645_877_887),
        (-0.183_434_642_495_65, 0.362_683_783_378_362),
        (0.183_434_642_495_65, 0.362_683_783_378_362),
        (0.525_532_409_916_329, 0.313_706_645_877_887),
        (0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
        (0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
    ];

    /// ∫ over ℝ^d of W, as a radial integral split at every integer R (where the
    /// splines change piece) into 64 sub-intervals each integrated by 8-point Gauss.
    fn radial_integral(k: Kernel, h: f64, dim: usize) -> f64 {
        let rmax = k.support(h);
        let n = 64 * k.support_factor() as usize;
        let dr = rmax / n as f64;
        let mut sum = 0.0;
        for s in 0..n {
            let a = s as f64 * dr;
            for (x, wt) in GL8 {
                let r = a + 0.5 * dr * (x + 1.0);
                let jac = match dim {
                    1 => 2.0,
                    2 => 2.0 * PI * r,
                    _ => 4.0 * PI * r * r,
                };
                sum += 0.5 * dr * wt * jac * k.w(r, h, dim);
            }
        }
        sum
    }

    /// What ∫W should be: 1, except for the Gaussian cut at R = 3.
    fn expected_integral(k: Kernel, dim: usize) -> f64 {
        if k != Kernel::Gaussian {
            return 1.0;
        }
        let e9 = (-9.0f64).exp();
        // erfc(3) to 1e-16 (Abramowitz & Stegun table value).
        let erfc3 = 2.209_049_699_858_544e-5;
        match dim {
            1 => 1.0 - erfc3,
            2 => 1.0 - e9,
            _ => 1.0 - erfc3 - 6.0 / PI.sqrt() * e9,
        }
    }

    #[test]
    fn normalisation_by_radial_quadrature() {
        // The quadrature is exact on polynomial pieces and converges like exp for the
        // Gaussian, so 1e-12 only leaves room for rounding.
        for k in Kernel::ALL {
            for dim in 1..=3 {
                for h in [0.37, 1.0, 2.5] {
                    let i = radial_integral(k, h, dim);
                    let e = expected_integral(k, dim);
                    assert!(
                        (i - e).abs() < 1e-12,
                        "{k} dim {dim} h {h}: ∫W = {i}, want {e}"
                    );
                }
            }
        }
    }

    #[test]
    fn normalisation_by_cartesian_sum_2d() {
        // An independent check that does not use the radial Jacobian: the midpoint sum
        // Σ W(x_c) ΔA on a fine 2D grid. The midpoint rule on a C¹ kernel with a
        // grid 200 times finer than h is accurate to ~1e-6.
        for k in Kernel::ALL {
            let h = 1.0;
            let n = 1400;
            let l = 3.5;
            let d = 2.0 * l / n as f64;
            let mut s = 0.0;
            for a in 0..n {
                for b in 0..n {
                    let x = -l + (a as f64 + 0.5) * d;
                    let y = -l + (b as f64 + 0.5) * d;
                    s += k.w((x * x + y * y).sqrt(), h, 2) * d * d;
                }
            }
            let e = expected_integral(k, 2);
            assert!((s - e).abs() < 2e-6, "{k}: Σ W ΔA = {s}, want {e}");
        }
    }

    #[test]
    fn non_negative_monotone_and_compact() {
        for k in Kernel::ALL {
            for dim in 1..=3 {
                let h = 0.8;
                let mut prev = f64::INFINITY;
                for s in 0..=3000 {
                    let r = s as f64 * 1e-3 * h;
                    let w = k.w(r, h, dim);
                    assert!(w >= 0.0, "{k} dim {dim}: W({r}) = {w} < 0");
                    assert!(w <= prev + 1e-15, "{k} dim {dim}: W increases at r = {r}");
                    assert!(
                        k.dw_dr(r, h, dim) <= 1e-15,
                        "{k} dim {dim}: W' > 0 at r = {r}"
                    );
                    if r >= k.support(h) {
                        assert_eq!(w, 0.0, "{k} dim {dim}: W({r}) ≠ 0 outside support");
                        assert_eq!(k.dw_dr(r, h, dim), 0.0);
                    }
                    prev = w;
                }
                assert_eq!(k.w(k.support(h) * 1.0001, h, dim), 0.0);
            }
        }
    }

    #[test]
    fn derivative_matches_finite_differences() {
        // Central differences with step 1e-6 h have truncation error ~1e-12 |W'''| h²
        // and rounding ~1e-10 |W|/1e-6: 1e-6 relative to max|W'| is a safe margin
        // that still catches a wrong coefficient (which would be O(1)).
        for k in Kernel::ALL {
            for dim in 1..=3 {
                let h = 1.3;
                let scale = (0..300)
                    .map(|s| k.dw_dr(s as f64 * 0.01 * h, h, dim).abs())
                    .fold(0.0, f64::max);
                for s in 1..600 {
                    let r = s as f64 * 0.005 * h;
                    // skip the points where a spline changes piece, and the Gaussian cut
                    if (r / h - (r / h).round()).abs() < 1e-4 {
                        continue;
                    }
                    let e = 1e-6 * h;
                    let fd = (k.w(r + e, h, dim) - k.w(r - e, h, dim)) / (2.0 * e);
                    let an = k.dw_dr(r, h, dim);
                    assert!(
                        (fd - an).abs() < 1e-6 * scale,
                        "{k} dim {dim} r {r}: W' = {an}, FD = {fd}"
                    );
                }
            }
        }
    }

    #[test]
    fn gradient_is_odd_and_radial() {
        for k in Kernel::ALL {
            let h = 0.9;
            for &(x, y) in &[(0.3, 0.1), (-0.7, 1.2), (1.5, -0.2), (0.0, 0.0)] {
                let d = SVector::<f64, 2>::new(x, y);
                let (w1, g1) = k.w_grad(d, h);
                let (w2, g2) = k.w_grad(-d, h);
                assert_eq!(w1, w2);
                assert!((g1 + g2).norm() < 1e-15, "{k}: ∇W not odd at {d:?}");
                // ∇W is parallel to d and points inward (towards the centre).
                assert!(g1.dot(&d) <= 0.0);
                assert!((g1.x * d.y - g1.y * d.x).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn names_round_trip() {
        for k in Kernel::ALL {
            assert_eq!(Kernel::from_name(k.name()), Some(k));
        }
        assert_eq!(Kernel::from_name("spline"), None);
    }
}
