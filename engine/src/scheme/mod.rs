//! Particle approximation schemes: how a field's value and gradient at particle i are
//! estimated from its neighbours.
//!
//! All four schemes are built from the same neighbour sums, in dimensionless form
//! (ξ_j = (x_j − x_i)/h_i, g̃_ij = h_i ∇ᵢW_ij, sums weighted by the volumes V_j):
//!
//! ```text
//!        ⎡ Σ W V      Σ ξᵀ W V  ⎤          ⎡ Σ f_j W V ⎤
//! M_∇ =  ⎣ Σ g̃ V     Σ g̃ ξᵀ V ⎦ ,  b_∇ = ⎣ Σ f_j g̃ V ⎦      (test functions W, ∇W)
//!
//!        ⎡ Σ W V      Σ ξᵀ W V  ⎤          ⎡ Σ f_j W V   ⎤
//! M_ξ =  ⎣ Σ ξ W V    Σ ξ ξᵀ W V⎦ ,  b_ξ = ⎣ Σ f_j ξ W V ⎦      (test functions W, ξW)
//! ```
//!
//! A linear field f_j = f_i + (h∇f_i)·ξ_j satisfies M u = b exactly with u = (f_i, h∇f_i),
//! so solving either system (FPM with M_∇, KGF with M_ξ) reproduces it to rounding;
//! [`sph`] reads the value and gradient straight off b_∇; [`dsph`] divides b_∇ by the
//! diagonal of M_∇. Because every entry is dimensionless and O(1) for a full support, the
//! 1-norm condition number of M is a scale-free test of how well posed the correction is.
//!
//! **Fallback.** When the matrix of the chosen scheme is singular or its condition number
//! exceeds [`Approximation::cond_limit`], the particle falls back in the order
//! fpm/kgf → dsph → sph, and the result says which scheme was used ([`Approx::used`]), so
//! callers count and report fallbacks. dsph falls back to sph when a diagonal gradient
//! normaliser is below `1/cond_limit` of the zeroth moment (e.g. all neighbours on one
//! line across that direction). sph never fails.
//!
//! **Split.** With `split` on, only neighbours on the same side of every declared
//! [`Interface`] as particle i enter i's sums (the paper's eq. 9): the support is cut at a
//! discontinuity instead of smearing across it. The split is independent of the scheme.

pub mod dsph;
pub mod fpm;
pub mod kgf;
pub mod sph;

use crate::kernel::Kernel;
use crate::lanes::{Isa, Lane};
use crate::linalg::{MAX_N, SmallMat};
use crate::neighbours::Lists;
use nalgebra::{SMatrix, SVector, Vector2};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// A particle approximation scheme. `Copy`, switchable while a simulation runs.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum, Default,
)]
#[serde(rename_all = "snake_case")]
#[value(rename_all = "snake_case")]
pub enum Scheme {
    /// Traditional SPH (paper eqs. 3–4).
    #[default]
    Sph,
    /// Normalised (CSPM-type) SPH, the paper's DSPH (its figures: without the split).
    Dsph,
    /// Finite particle method (Liu, Xie & Liu 2005), paper eqs. 12–15.
    Fpm,
    /// Kernel-gradient-free SPH (Huang et al. 2015), paper eqs. 16–17.
    Kgf,
}

impl Scheme {
    /// Every scheme, in the order the CLI and the GUI list them.
    pub const ALL: [Scheme; 4] = [Scheme::Sph, Scheme::Dsph, Scheme::Fpm, Scheme::Kgf];

    /// The scheme's name as written in case files, CSV output and on the CLI.
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Sph => "sph",
            Scheme::Dsph => "dsph",
            Scheme::Fpm => "fpm",
            Scheme::Kgf => "kgf",
        }
    }

    /// Parse a name as [`Scheme::name`] writes it.
    pub fn from_name(name: &str) -> Option<Scheme> {
        Scheme::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The split setting that reproduces the paper's figures with this scheme: on for fpm
    /// and kgf, off for sph and dsph (the paper's DSPH errs at the jump, which only the
    /// normalisation across it does; see docs/consistency.md).
    pub fn paper_split(self) -> bool {
        matches!(self, Scheme::Fpm | Scheme::Kgf)
    }

    /// The scheme tried next when this one's correction is ill-posed.
    pub fn fallback(self) -> Option<Scheme> {
        match self {
            Scheme::Fpm | Scheme::Kgf => Some(Scheme::Dsph),
            Scheme::Dsph => Some(Scheme::Sph),
            Scheme::Sph => None,
        }
    }
}

impl std::fmt::Display for Scheme {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A declared discontinuity: the hyperplane n·x = offset. The two sides are
/// n·x < offset and n·x ≥ offset (a particle exactly on it belongs to the upper side).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interface<const D: usize> {
    /// Normal of the plane (need not be unit length).
    pub normal: SVector<f64, D>,
    /// Offset: the plane is n·x = offset.
    pub offset: f64,
}

impl<const D: usize> Interface<D> {
    /// The point x = x0 in 1D, or the plane through `point` with normal `normal`.
    pub fn through(point: SVector<f64, D>, normal: SVector<f64, D>) -> Self {
        Interface {
            normal,
            offset: normal.dot(&point),
        }
    }

    /// Which side of the plane x is on.
    #[inline]
    pub fn side(&self, x: &SVector<f64, D>) -> bool {
        self.normal.dot(x) >= self.offset
    }
}

/// Default condition-number limit of the correction matrices; see
/// [`Approximation::cond_limit`].
pub const DEFAULT_COND_LIMIT: f64 = 1e6;

/// The approximation a simulation or study uses: scheme, kernel, split switch and the
/// conditioning limit that triggers a fallback. `Copy`, cheap to switch mid-run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Approximation {
    /// Scheme.
    pub scheme: Scheme,
    /// Kernel.
    pub kernel: Kernel,
    /// Cut supports at declared interfaces (paper eq. 9).
    pub split: bool,
    /// Largest accepted 1-norm condition number of the dimensionless correction matrix.
    /// 1e6 by default: at that condition the correction amplifies the O(h²) truncation
    /// error of a smooth field by at most ~1e6·h²|f″|, which is still small at the particle
    /// spacings used here, while truly degenerate stencils (collinear, isolated) measure
    /// ≥ 1e12 or are exactly singular. Well-posed stencils measure 1–1e3 (corner particles
    /// of a free patch are the worst: see the tests).
    pub cond_limit: f64,
}

impl Default for Approximation {
    fn default() -> Self {
        Approximation::new(Scheme::default(), Kernel::default())
    }
}

impl Approximation {
    /// Scheme and kernel with the paper's split choice and the default condition limit.
    pub fn new(scheme: Scheme, kernel: Kernel) -> Self {
        Approximation {
            scheme,
            kernel,
            split: scheme.paper_split(),
            cond_limit: DEFAULT_COND_LIMIT,
        }
    }

    /// The same approximation with the split switch set.
    pub fn with_split(mut self, split: bool) -> Self {
        self.split = split;
        self
    }
}

/// A particle cloud as the schemes see it: positions, volumes, smoothing lengths,
/// neighbour lists (gather, within κh_i, see [`crate::neighbours`]) and the declared
/// interfaces used when `split` is on.
#[derive(Clone, Copy)]
pub struct Cloud<'a, const D: usize> {
    /// Positions.
    pub x: &'a [SVector<f64, D>],
    /// Volumes V_j (m_j/ρ_j in a simulation).
    pub volume: &'a [f64],
    /// Smoothing lengths h_i.
    pub h: &'a [f64],
    /// Neighbour lists.
    pub neighbours: &'a dyn Lists,
    /// Declared discontinuities (may be empty).
    pub interfaces: &'a [Interface<D>],
    /// The space the separations are taken in (open, or a periodic box).
    pub space: crate::space::Space,
}

impl<'a, const D: usize> Cloud<'a, D> {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when the cloud is empty.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    #[inline]
    fn same_side(&self, i: usize, j: usize) -> bool {
        self.interfaces
            .iter()
            .all(|p| p.side(&self.x[i]) == p.side(&self.x[j]))
    }
}

/// Which test functions build the moment matrix.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tests {
    /// W and ∇W (sph, dsph, fpm).
    Gradient,
    /// W and ξW (kgf).
    Position,
}

/// The neighbour sums of particle i for F fields: the (d+1)×(d+1) moment matrix and
/// the (d+1) right-hand sides, dimensionless (see the module docs).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Moments<const F: usize> {
    pub m: SmallMat,
    pub b: [[f64; MAX_N]; F],
    pub h: f64,
}

/// Accumulate the moments of particle i with the given test functions. With `matrix`
/// false only the right-hand sides are summed (all that sph needs).
///
/// Both families of test vectors are ξ_j times a scalar: h∇ᵢW_ij = −σ f′(q) ξ_j / q for
/// the kernel shape f, q = |ξ_j|, and ξ_j W_ij. So one loop serves both, and the lower
/// block is Σ s_j ξ_j ξ_jᵀ for either family.
#[inline]
pub(crate) fn moments<const D: usize, const F: usize>(
    c: &Cloud<'_, D>,
    kernel: Kernel,
    split: bool,
    tests: Tests,
    matrix: bool,
    i: usize,
    fields: [&[f64]; F],
) -> Moments<F> {
    moments_shifted(c, kernel, split, tests, matrix, i, fields, |_| 0.0)
}

/// [`moments`] with every neighbour's field values lowered by `shift(j)` (the same for
/// all F fields): Liu, Liu & Lam's jump term, see [`dsph::jumps`]. `shift(i)` must be 0.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn moments_shifted<const D: usize, const F: usize>(
    c: &Cloud<'_, D>,
    kernel: Kernel,
    split: bool,
    tests: Tests,
    matrix: bool,
    i: usize,
    fields: [&[f64]; F],
    shift: impl Fn(usize) -> f64,
) -> Moments<F> {
    // the kernel's shape known at compile time in the loop over the pairs (a match on
    // the kernel per pair otherwise): the same operations
    crate::kernel::with_shape!(kernel, D, shape => {
        // Accumulators in fixed-size locals so they stay in registers; packed at the end.
        let mut m00 = 0.0;
        let mut m_row = SVector::<f64, D>::zeros(); // Σ ξ W V
        let mut m_col = SVector::<f64, D>::zeros(); // Σ s ξ
        let mut m_low = SMatrix::<f64, D, D>::zeros(); // Σ s ξ ξᵀ
        let mut b0 = [0.0; F];
        let mut bg = [SVector::<f64, D>::zeros(); F];
        let xi = c.x[i];
        let h = c.h[i];
        let inv_h = 1.0 / h;
        let sigma = kernel.sigma(h, D);
        let split = split && !c.interfaces.is_empty();
        let gradient_tests = tests == Tests::Gradient;
        for &j in c.neighbours.of(i) {
            let j = j as usize;
            if split && !c.same_side(i, j) {
                continue;
            }
            let xi_j: SVector<f64, D> = c.space.separation_in(&c.x[j], &xi) * inv_h;
            let q = xi_j.norm();
            let (f, df) = shape(q);
            let v = c.volume[j];
            let wv = sigma * f * v;
            // the scalar s_j of the test vector t_j = s_j ξ_j (already times V_j)
            let sv = if gradient_tests {
                let inv_q = if q > 0.0 { 1.0 / q } else { 0.0 };
                -sigma * df * v * inv_q
            } else {
                wv
            };
            let t = xi_j * sv;
            if matrix {
                m00 += wv;
                m_row += xi_j * wv;
                m_col += t;
                m_low += t * xi_j.transpose();
            }
            let dj = shift(j);
            for k in 0..F {
                let fj = fields[k][j] - dj;
                b0[k] += fj * wv;
                bg[k] += t * fj;
            }
        }
        let mut m = SmallMat::zeros(D + 1);
        let mut b = [[0.0; MAX_N]; F];
        m.a[0][0] = m00;
        for a in 0..D {
            m.a[0][1 + a] = m_row[a];
            m.a[1 + a][0] = m_col[a];
            for bb in 0..D {
                m.a[1 + a][1 + bb] = m_low[(a, bb)];
            }
        }
        for k in 0..F {
            b[k][0] = b0[k];
            for a in 0..D {
                b[k][1 + a] = bg[k][a];
            }
        }
        Moments { m, b, h }
    })
}

/// The approximated value and gradient of one field at one particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Approx<const D: usize> {
    /// ⟨f⟩_i.
    pub value: f64,
    /// ⟨∇f⟩_i.
    pub grad: SVector<f64, D>,
    /// 1-norm condition number of the correction the used scheme inverted (1 for sph;
    /// the ratio of the largest to the smallest normaliser for dsph; ∞ when singular).
    pub cond: f64,
    /// The scheme actually applied (differs from the requested one after a fallback).
    pub used: Scheme,
}

/// The solution of one scheme for F fields, in the dimensionless unknowns (f, h∇f).
pub(crate) struct Solved<const F: usize> {
    pub u: [[f64; MAX_N]; F],
    pub cond: f64,
}

/// Invert the moment matrix and apply it to every right-hand side; `None` when it is
/// singular or worse conditioned than `cond_limit`.
#[inline]
pub(crate) fn solve_system<const F: usize>(mo: &Moments<F>, cond_limit: f64) -> Option<Solved<F>> {
    let (inv, cond) = mo.m.inverse_with_condition()?;
    if cond > cond_limit {
        return None;
    }
    let u = std::array::from_fn(|k| inv.mul_vec(&mo.b[k]));
    Some(Solved { u, cond })
}

/// Solve the moments with one scheme (no fallback); `fi` are the fields' own values.
#[inline]
fn solve_with<const D: usize, const F: usize>(
    scheme: Scheme,
    mo: &Moments<F>,
    fi: &[f64; F],
    cond_limit: f64,
) -> Option<Solved<F>> {
    match scheme {
        Scheme::Sph => Some(sph::solve(mo)),
        Scheme::Dsph => dsph::solve::<D, F>(mo, fi, cond_limit),
        Scheme::Fpm => fpm::solve(mo, cond_limit),
        Scheme::Kgf => kgf::solve(mo, cond_limit),
    }
}

/// The moment sums of [`moments`] for one field in 2D, accumulated pair by pair from
/// both ends, for the engine's pair sweep (which visits each pair once; see
/// `physics::pairs`). No interfaces (the engine declares none). The particle's own term
/// (ξ = 0: W(0) in the value row) is added by [`PairMoments::finish`]; coincident
/// particles other than i itself are left out (the sweep skips r = 0).
///
/// Laid out as three blocks of four f64 (m00, row, b0 | col, low xx, xy | low yy, bg, a
/// zero), the corrected sweep's record's order.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct PairMoments {
    m00: f64,
    row: Vector2<f64>,
    b0: f64,
    col: Vector2<f64>,
    /// Σ s ξξᵀ: xx, xy, yy.
    low: [f64; 3],
    bg: Vector2<f64>,
    /// Always 0: the third block's fourth lane.
    pad: f64,
}

/// The pair (i, j)'s increments of i's moment sums and of j's, in
/// [`PairMoments::from_array`]'s order (m00, row, b0, col, low, bg), in lanes: ξ = (x_j −
/// x_i)/h, `w` = W_ij, `s` the test scalar, `fi`, `fj` the field, `vi`, `vj` the volumes
/// (see [`PairMoments::pair_both`]). For j, ξ_ji = −ξ: the odd moments change sign, the
/// even ones do not. The one form of these sums for every pass.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn moment_pair<L: Lane>(
    xi: [L; 2],
    w: L,
    s: L,
    fi: L,
    fj: L,
    vi: L,
    vj: L,
) -> ([L; 11], [L; 11]) {
    let [x, y] = xi;
    let xx = [x * x, x * y, y * y];
    let (wi, si) = (w * vj, s * vj);
    let (wj, sj) = (w * vi, s * vi);
    let (sfj, sfi) = (si * fj, sj * fi);
    (
        [
            wi,
            x * wi,
            y * wi,
            fj * wi,
            x * si,
            y * si,
            si * xx[0],
            si * xx[1],
            si * xx[2],
            x * sfj,
            y * sfj,
        ],
        [
            wj,
            -(x * wj),
            -(y * wj),
            fi * wj,
            -(x * sj),
            -(y * sj),
            sj * xx[0],
            sj * xx[1],
            sj * xx[2],
            -(x * sfi),
            -(y * sfi),
        ],
    )
}

/// The straight-line fpm/kgf solve's arithmetic in lanes, from a particle's 11 moment
/// sums (in [`PairMoments::from_array`]'s order) with its own term W(0) V_i f_i: whether
/// the 3×3 matrix is finite (Σ 0·a over its entries: ±0 where every entry is finite, NaN
/// where one is not), its determinant and condition
/// ([`crate::linalg::inverse3_lanes`]) and the gradient (the inverse's second and third
/// rows times the right-hand side, each a sum from zero, over h).
#[inline(always)]
fn straight_solve<L: Lane>(s: [L; 11], h: L, w0: L, vi: L, fi: L) -> (L, L, L, [L; 2]) {
    let [m00, rx, ry, b0, cx, cy, l0, l1, l2, gx, gy] = s;
    let a = [[m00 + w0 * vi, rx, ry], [cx, l0, l1], [cy, l1, l2]];
    let (mut finite, zero) = (h.splat(0.0), h.splat(0.0));
    for x in [a[0][0], rx, ry, cx, cy, l0, l1, l2] {
        finite = finite + x * zero;
    }
    let b = [b0 + fi * w0 * vi, gx, gy];
    let (inv, det, cond) = crate::linalg::inverse3_lanes(&a);
    let inv_h = h.splat(1.0) / h;
    let (mut gx, mut gy) = (h.splat(0.0), h.splat(0.0));
    for k in 0..3 {
        gx = gx + inv[1][k] * b[k];
        gy = gy + inv[2][k] * b[k];
    }
    (finite, det, cond, [gx * inv_h, gy * inv_h])
}

/// Does the straight-line solve accept a particle's system (else its scheme falls
/// back)? Its matrix finite (`finite` a zero, see [`straight_solve`]), the determinant
/// finite and nonzero, the condition finite and within the limit
/// ([`crate::linalg::inverse3`]'s and the scheme's tests).
#[inline(always)]
fn accepts(finite: f64, det: f64, cond: f64, cond_limit: f64) -> bool {
    finite == 0.0 && det != 0.0 && det.is_finite() && cond.is_finite() && cond <= cond_limit
}

impl PairMoments {
    /// Add the pair (i, j) to i's sums (`self`) and j's (`other`): ξ = (x_j − x_i)/h,
    /// `w` = W_ij, `s` the test scalar (t = s ξ: −σf′(q)/q for the ∇W tests, W for the ξW
    /// tests), `fi`, `fj` the field and `vi`, `vj` the volumes. For j, ξ_ji = −ξ: the
    /// odd moments change sign, the even ones do not.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn pair_both(
        &mut self,
        other: &mut Self,
        xi: Vector2<f64>,
        w: f64,
        s: f64,
        fi: f64,
        fj: f64,
        vi: f64,
        vj: f64,
    ) {
        let (a, b) = moment_pair([xi.x, xi.y], w, s, fi, fj, vi, vj);
        let (sa, sb) = (self.as_array(), other.as_array());
        *self = PairMoments::from_array(std::array::from_fn(|k| sa[k] + a[k]));
        *other = PairMoments::from_array(std::array::from_fn(|k| sb[k] + b[k]));
    }

    /// The 11 sums in [`PairMoments::from_array`]'s order.
    #[inline(always)]
    fn as_array(&self) -> [f64; 11] {
        let (r, c, l, g) = (self.row, self.col, self.low, self.bg);
        [
            self.m00, r.x, r.y, self.b0, c.x, c.y, l[0], l[1], l[2], g.x, g.y,
        ]
    }

    /// The moments from their 11 sums in the order m00, row, b0, col, low, bg (the
    /// corrected sweep's record, see `physics::pairs`).
    #[inline(always)]
    pub(crate) fn from_array(a: [f64; 11]) -> Self {
        PairMoments {
            m00: a[0],
            row: Vector2::new(a[1], a[2]),
            b0: a[3],
            col: Vector2::new(a[4], a[5]),
            low: [a[6], a[7], a[8]],
            bg: Vector2::new(a[9], a[10]),
            pad: 0.0,
        }
    }

    /// The sums as one array (m00, row, col, low, b0, bg), for comparisons in tests.
    #[cfg(test)]
    pub(crate) fn sums(&self) -> [f64; 12] {
        [
            self.m00,
            self.row.x,
            self.row.y,
            self.col.x,
            self.col.y,
            self.low[0],
            self.low[1],
            self.low[2],
            self.b0,
            self.bg.x,
            self.bg.y,
            0.0,
        ]
    }

    #[inline]
    pub(crate) fn gradient_fpm_kgf(
        &self,
        h: f64,
        w0: f64,
        vi: f64,
        fi: f64,
        cond_limit: f64,
    ) -> Option<Vector2<f64>> {
        let (finite, det, cond, g) = straight_solve(self.as_array(), h, w0, vi, fi);
        accepts(finite, det, cond, cond_limit).then(|| Vector2::new(g[0], g[1]))
    }

    /// [`Self::gradient_fpm_kgf`] of a group of [`Isa::WIDTH`] particles in lanes:
    /// `m[l]` with `h[l]`, `w0[l]`, `vi[l]`, `fi[l]` in lane l (each slice at least that
    /// long). Every lane takes the scalar path's operations ([`straight_solve`]) and its
    /// decision ([`accepts`], on the lane's own values), so each particle's result is the
    /// scalar path's bit for bit (tested).
    #[inline(always)]
    pub(crate) fn gradient_fpm_kgf_group<I: Isa>(
        isa: I,
        m: &[PairMoments],
        [h, w0, vi, fi]: [&[f64]; 4],
        cond_limit: f64,
    ) -> [Option<Vector2<f64>>; 4] {
        let width = I::WIDTH;
        // the particles' sums in three blocks of four, each block's sums in lanes
        let mut rows = [[[0.0; 4]; 4]; 3];
        for (l, m) in m.iter().enumerate().take(width) {
            let s = m.as_array();
            rows[0][l] = [s[0], s[1], s[2], s[3]];
            rows[1][l] = [s[4], s[5], s[6], s[7]];
            rows[2][l] = [s[8], s[9], s[10], 0.0];
        }
        let [m00, rx, ry, b0] = isa.columns(&rows[0]);
        let [cx, cy, l0, l1] = isa.columns(&rows[1]);
        let [l2, gx, gy, _] = isa.columns(&rows[2]);
        let s = [m00, rx, ry, b0, cx, cy, l0, l1, l2, gx, gy];
        let (h, w0, vi, fi) = (
            isa.load(h, width),
            isa.load(w0, width),
            isa.load(vi, width),
            isa.load(fi, width),
        );
        let (finite, det, cond, g) = straight_solve(s, h, w0, vi, fi);
        let (finite, det, cond) = (isa.lanes(finite), isa.lanes(det), isa.lanes(cond));
        let (gx, gy) = (isa.lanes(g[0]), isa.lanes(g[1]));
        let mut out = [None; 4];
        for l in 0..width {
            if accepts(finite[l], det[l], cond[l], cond_limit) {
                out[l] = Some(Vector2::new(gx[l], gy[l]));
            }
        }
        out
    }
    /// The moments, with i's own term W(0) V_i f_i (`w0` = W(0)).
    pub(crate) fn finish(&self, h: f64, w0: f64, vi: f64, fi: f64) -> Moments<1> {
        let mut m = SmallMat::zeros(3);
        m.a[0] = [self.m00 + w0 * vi, self.row.x, self.row.y, 0.0];
        m.a[1] = [self.col.x, self.low[0], self.low[1], 0.0];
        m.a[2] = [self.col.y, self.low[1], self.low[2], 0.0];
        let mut b = [[0.0; MAX_N]; 1];
        b[0][..3].copy_from_slice(&[self.b0 + fi * w0 * vi, self.bg.x, self.bg.y]);
        Moments { m, b, h }
    }
}

impl std::ops::AddAssign for PairMoments {
    #[inline(always)]
    fn add_assign(&mut self, o: PairMoments) {
        self.m00 += o.m00;
        self.row += o.row;
        self.col += o.col;
        for (a, b) in self.low.iter_mut().zip(o.low) {
            *a += b;
        }
        self.b0 += o.b0;
        self.bg += o.bg;
    }
}

impl Approximation {
    /// The test functions of this approximation's scheme.
    pub(crate) fn tests(&self) -> Tests {
        if self.scheme == Scheme::Kgf {
            Tests::Position
        } else {
            Tests::Gradient
        }
    }

    /// Value and gradient of one field in 2D from moments summed elsewhere (the
    /// engine's pair sweep), with this scheme only: `None` when it would fall back
    /// (the caller then runs [`Approximation::approximate`], which falls back).
    pub(crate) fn approximate_moments(&self, mo: &Moments<1>, fi: f64) -> Option<Approx<2>> {
        let s = solve_with::<2, 1>(self.scheme, mo, &[fi], self.cond_limit)?;
        let inv_h = 1.0 / mo.h;
        Some(Approx {
            value: s.u[0][0],
            grad: SVector::from([s.u[0][1] * inv_h, s.u[0][2] * inv_h]),
            cond: s.cond,
            used: self.scheme,
        })
    }

    /// Value and gradient of `f` at particle `i`.
    #[inline]
    pub fn approximate<const D: usize>(&self, c: &Cloud<'_, D>, i: usize, f: &[f64]) -> Approx<D> {
        let (vals, grads, cond, used) = self.approximate_fields(c, i, [f]);
        Approx {
            value: vals[0],
            grad: grads[0],
            cond,
            used,
        }
    }

    /// Values and gradients of F fields at particle `i` (one neighbour pass for all).
    /// Returns values, gradients, the condition number and the scheme used.
    #[inline]
    pub fn approximate_fields<const D: usize, const F: usize>(
        &self,
        c: &Cloud<'_, D>,
        i: usize,
        fields: [&[f64]; F],
    ) -> ([f64; F], [SVector<f64, D>; F], f64, Scheme) {
        let fi: [f64; F] = std::array::from_fn(|k| fields[k][i]);
        self.approximate_fields_by(fi, |tests, matrix| {
            moments(c, self.kernel, self.split, tests, matrix, i, fields)
        })
    }

    /// [`Approximation::approximate_fields`] with the fields' own values `fi` and the
    /// moments summed by `sums(tests, matrix)`, which must give what [`moments`] gives
    /// (a pass that sums them its own way: the surface band's, four pairs at a time).
    pub(crate) fn approximate_fields_by<const D: usize, const F: usize>(
        &self,
        fi: [f64; F],
        sums: impl FnMut(Tests, bool) -> Moments<F>,
    ) -> ([f64; F], [SVector<f64, D>; F], f64, Scheme) {
        self.solve_falling_back(fi, sums)
    }

    /// Value and gradient of `f` at particle `i` with Liu, Liu & Lam's jump term instead
    /// of the split: the whole support is used, and every neighbour across a declared
    /// interface enters with its value lowered by the jump there as i sees it
    /// ([`dsph::jumps`]). With [`Scheme::Dsph`] this is their discontinuous SPH (DSPH);
    /// the other schemes take the same shifted values. `self.split` is ignored. Without
    /// interfaces this is [`Approximation::approximate`] without the split.
    pub fn approximate_jump<const D: usize>(
        &self,
        c: &Cloud<'_, D>,
        i: usize,
        f: &[f64],
    ) -> Approx<D> {
        let jumps = dsph::jumps(c, i, f);
        let own: Vec<bool> = c.interfaces.iter().map(|p| p.side(&c.x[i])).collect();
        let shift = |j: usize| -> f64 {
            c.interfaces
                .iter()
                .zip(&own)
                .zip(&jumps)
                .filter(|((p, s), _)| p.side(&c.x[j]) != **s)
                .map(|(_, &d)| d)
                .sum()
        };
        let (vals, grads, cond, used) = self.solve_falling_back([f[i]], |tests, matrix| {
            moments_shifted(c, self.kernel, false, tests, matrix, i, [f], shift)
        });
        Approx {
            value: vals[0],
            grad: grads[0],
            cond,
            used,
        }
    }

    /// Solve the moments `sums(tests, matrix)` with this scheme, falling back as the
    /// module docs say; `fi` are the fields' own values.
    #[inline]
    fn solve_falling_back<const D: usize, const F: usize>(
        &self,
        fi: [f64; F],
        mut sums: impl FnMut(Tests, bool) -> Moments<F>,
    ) -> ([f64; F], [SVector<f64, D>; F], f64, Scheme) {
        let matrix = self.scheme != Scheme::Sph;
        let mut mo = sums(self.tests(), matrix);
        let mut scheme = self.scheme;
        let solved = loop {
            if let Some(s) = solve_with::<D, F>(scheme, &mo, &fi, self.cond_limit) {
                break s;
            }
            let next = scheme.fallback().expect("sph never fails");
            if scheme == Scheme::Kgf {
                // dsph and sph need the ∇W test functions
                mo = sums(Tests::Gradient, true);
            }
            scheme = next;
        };
        let inv_h = 1.0 / mo.h;
        let vals = std::array::from_fn(|k| solved.u[k][0]);
        let grads = std::array::from_fn(|k| SVector::from_fn(|a, _| solved.u[k][1 + a] * inv_h));
        (vals, grads, solved.cond, scheme)
    }

    /// Value and gradient of `f` at every particle, in parallel.
    pub fn approximate_all<const D: usize>(&self, c: &Cloud<'_, D>, f: &[f64]) -> Vec<Approx<D>> {
        (0..c.len())
            .into_par_iter()
            .map(|i| self.approximate(c, i, f))
            .collect()
    }

    /// How far this approximation is from zeroth- and first-order consistency at
    /// particle i: the test fields of `probe` — the constant 1 and the coordinates x_β (from
    /// the cloud's middle), arrays over the cloud as a physical field is — go through [`Self::approximate_fields`],
    /// the path every field takes, and its values and gradients are compared with the exact
    /// ones (1 and 0; x_β(x_i) and e_β). A right-hand side summed with another weight, volume
    /// or kernel gradient than the moment matrix shows here as an error of its size.
    pub fn consistency<const D: usize>(
        &self,
        c: &Cloud<'_, D>,
        probe: &Probe,
        i: usize,
    ) -> Consistency {
        match D {
            1 => self.consistency_of::<D, 2>(c, probe, i),
            2 => self.consistency_of::<D, 3>(c, probe, i),
            _ => self.consistency_of::<D, MAX_N>(c, probe, i),
        }
    }

    /// [`Self::consistency`] at every particle of `c`, in parallel.
    pub fn consistency_all<const D: usize>(&self, c: &Cloud<'_, D>) -> Vec<Consistency> {
        let probe = Probe::of(c);
        (0..c.len())
            .into_par_iter()
            .map(|i| self.consistency(c, &probe, i))
            .collect()
    }

    /// [`Self::consistency`] with its F = D + 1 test fields.
    fn consistency_of<const D: usize, const F: usize>(
        &self,
        c: &Cloud<'_, D>,
        probe: &Probe,
        i: usize,
    ) -> Consistency {
        assert!(
            F == D + 1,
            "{D}D consistency takes {} test fields, not {F}",
            D + 1
        );
        assert_eq!(probe.fields[0].len(), c.len(), "a probe of another cloud");
        let fields: [&[f64]; F] = std::array::from_fn(|k| &probe.fields[k][..]);
        let (vals, grads, cond, used) = self.approximate_fields(c, i, fields);
        let h = c.h[i];
        // ⟨1⟩ = 1, h⟨∇1⟩ = 0
        let zeroth = (0..D).fold((vals[0] - 1.0).abs(), |e, a| e.max((h * grads[0][a]).abs()));
        let (mut first_value, mut first_grad) = (0.0f64, 0.0f64);
        for beta in 0..D {
            // the linear field ξ_β = x_β − x_iβ, which vanishes at x_i, by linearity from
            // the fields: ⟨ξ_β⟩ = ⟨x_β − o_β⟩ − (x_iβ − o_β)⟨1⟩. Its value at x_i is 0 (in
            // units of h) and its gradient e_β; the error of ⟨1⟩ stays in `zeroth`, so
            // neither depends on where the origin is.
            let at = c.x[i][beta] - probe.origin[beta];
            let value = vals[1 + beta] - at * vals[0];
            first_value = first_value.max(value.abs() / h);
            for (a, (g, g1)) in grads[1 + beta].iter().zip(grads[0].iter()).enumerate() {
                let want = if a == beta { 1.0 } else { 0.0 };
                first_grad = first_grad.max((g - at * g1 - want).abs());
            }
        }
        Consistency {
            zeroth,
            first_value,
            first_grad,
            cond,
            used,
        }
    }
}

/// The test fields of [`Approximation::consistency`] over one cloud: the constant 1 and
/// each coordinate x_β − o_β at every particle, measured from the middle o of the cloud's
/// bounding box (unused coordinates past the cloud's dimension are left empty). Measured
/// from the middle, the round-off of a field's values (ε|x − o|) does not grow with how
/// far the cloud sits from the origin: the errors are the scheme's, not the frame's.
#[derive(Clone, Debug)]
pub struct Probe {
    fields: [Vec<f64>; MAX_N],
    origin: [f64; MAX_N],
}

impl Probe {
    /// The test fields at the particles of `c`.
    pub fn of<const D: usize>(c: &Cloud<'_, D>) -> Probe {
        let origin: [f64; MAX_N] = std::array::from_fn(|k| {
            if k >= D || c.x.is_empty() {
                return 0.0;
            }
            let (lo, hi) =
                c.x.iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
                        (l.min(x[k]), h.max(x[k]))
                    });
            0.5 * (lo + hi)
        });
        Probe {
            fields: std::array::from_fn(|k| match k {
                0 => vec![1.0; c.len()],
                k if k <= D => c.x.iter().map(|x| x[k - 1] - origin[k - 1]).collect(),
                _ => Vec::new(),
            }),
            origin,
        }
    }
}

/// Per-particle consistency of an approximation (see [`Approximation::consistency`]).
/// All errors are dimensionless: gradients are scaled by h.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Consistency {
    /// max(|⟨1⟩ − 1|, h|⟨∇1⟩|): zeroth-order error.
    pub zeroth: f64,
    /// max_β |⟨ξ_β⟩(x_i)|: error in the value of a linear field, in units of h.
    pub first_value: f64,
    /// max_{α,β} |h⟨∂_α ξ_β⟩ − δ_αβ|: error in the gradient of a linear field.
    pub first_grad: f64,
    /// Condition number of the correction used.
    pub cond: f64,
    /// The scheme actually applied.
    pub used: Scheme,
}

impl Consistency {
    /// The largest of the three errors: one number per particle for colouring.
    pub fn max_error(&self) -> f64 {
        self.zeroth.max(self.first_value).max(self.first_grad)
    }
}

#[cfg(test)]
mod tests;
