//! Normalised SPH — the paper's DSPH (the corrective smoothed particle method, CSPM, of
//! Chen, Beraun & Carney 1999):
//!
//! ```text
//! ⟨f⟩_i     = Σ_j f_j W_ij V_j / Σ_j W_ij V_j
//! ⟨∂_α f⟩_i = Σ_j (f_j − f_i) ∂_α W_ij V_j / Σ_j (x_j − x_i)_α ∂_α W_ij V_j
//! ```
//!
//! (∂_α W_ij = ∂W_ij/∂x_{i,α}; no sum over α in the denominator.) The value normalisation
//! restores zeroth-order consistency everywhere; the gradient normalisation makes it exact
//! for linear fields in 1D. In 2D and 3D only the diagonal of the moment matrix is used
//! (CSPM drops the cross terms that FPM keeps), so a linear field's gradient is exact only
//! where those cross moments vanish, and a linear field's *value* is not exact where the
//! support is one-sided (Σ (x_j − x_i) W_ij V_j ≠ 0), e.g. at a boundary.
//!
//! At a declared discontinuity there are three treatments (docs/consistency.md measures
//! them against the paper): the sums run across it (split off: what the paper's figures of
//! DSPH show), stop at it (split on, the paper's eq. 9), or run across it with the jump
//! subtracted — Liu, Liu & Lam's discontinuous SPH (2003), see [`jumps`] and
//! `Approximation::approximate_jump`:
//!
//! ```text
//! ⟨f⟩_i     = [Σ_j f_j W_ij V_j − Σ_{j across} J_i W_ij V_j] / Σ_j W_ij V_j
//! ⟨∂_α f⟩_i = [Σ_j (f_j − f_i) ∂_α W_ij V_j − Σ_{j across} J_i ∂_α W_ij V_j]
//!             / Σ_j (x_j − x_i)_α ∂_α W_ij V_j
//! ```
//!
//! with J_i = f(x_d on the far side) − f(x_d on i's side) the jump as seen from i.
//!
//! Falls back to sph when a diagonal normaliser is below 1/cond_limit of Σ W V.

use super::{Cloud, Moments, Solved};
use crate::linalg::MAX_N;

/// Divide the right-hand sides by the diagonal moments; `fi` are the fields' own values.
#[inline]
pub(crate) fn solve<const D: usize, const F: usize>(
    mo: &Moments<F>,
    fi: &[f64; F],
    cond_limit: f64,
) -> Option<Solved<F>> {
    let m = &mo.m;
    let m00 = m.a[0][0];
    if !(m00 > 0.0 && m00.is_finite()) {
        return None;
    }
    let (mut lo, mut hi) = (m00, m00);
    let mut inv_d = [0.0; MAX_N];
    for (a, inv) in inv_d.iter_mut().enumerate().take(D) {
        let d = m.a[1 + a][1 + a];
        if !(d.is_finite() && d * cond_limit > m00) {
            return None;
        }
        lo = lo.min(d);
        hi = hi.max(d);
        *inv = 1.0 / d;
    }
    let mut u = [[0.0; MAX_N]; F];
    for k in 0..F {
        u[k][0] = mo.b[k][0] / m00;
        for a in 0..D {
            u[k][1 + a] = (mo.b[k][1 + a] - fi[k] * m.a[1 + a][0]) * inv_d[a];
        }
    }
    Some(Solved { u, cond: hi / lo })
}

/// The jump of `f` across each of the cloud's interfaces as particle i sees it, for Liu,
/// Liu & Lam's jump term: J_p = f_b − f_a, where a is the particle of i's neighbour list
/// (i included) nearest to interface p on i's side and b the one nearest to it on the far
/// side — the zeroth-order estimate of f(x_d⁺) − f(x_d⁻) from particles across the
/// discontinuity, the same order as the normalisation. 0 when no neighbour is across
/// (then no sum needs it). Exact for piecewise-constant data; for a piecewise-linear f it
/// is off by the slopes times the two particles' distances from the interface.
pub(crate) fn jumps<const D: usize>(c: &Cloud<'_, D>, i: usize, f: &[f64]) -> Vec<f64> {
    c.interfaces
        .iter()
        .map(|p| {
            let own = p.side(&c.x[i]);
            // (distance, value) of the nearest particle on i's side and on the far side
            let (mut near, mut far) = ((f64::INFINITY, f[i]), (f64::INFINITY, None));
            for &j in c.neighbours.of(i) {
                let j = j as usize;
                let d = (p.normal.dot(&c.x[j]) - p.offset).abs();
                if p.side(&c.x[j]) == own {
                    if d < near.0 {
                        near = (d, f[j]);
                    }
                } else if d < far.0 {
                    far = (d, Some(f[j]));
                }
            }
            far.1.map_or(0.0, |fb| fb - near.1)
        })
        .collect()
}
