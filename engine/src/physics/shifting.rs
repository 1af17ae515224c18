//! Particle shifting: after each step every fluid particle moves a little down the
//! gradient of the particle concentration, which keeps the particles evenly spread where
//! the flow's strain would line them up or cluster them (Lind, Xu, Stansby & Rogers 2012).
//! The form is δ⁺-SPH's (Sun, Colagrossi, Marrone & Zhang 2017):
//!
//! ```text
//! δr_i = −C Σ_j V_j [1 + R (W_ij / W(Δx))ⁿ] ∇ᵢW_ij,   C = CFL · Ma · (2h)²,  R = 0.2, n = 4
//! ```
//!
//! (Ma = |v|max/c0, CFL the step's acoustic factor; the walls are in the sum, so the
//! fluid is shifted away from them), capped at |δr| ≤ 0.2h here (a bound of ours). At a
//! free surface the concentration gradient points out of the fluid, which would shift the
//! surface particles out: there, and in the band beside it (∇·r below [`BAND_DIV_R`]),
//! only the component along the surface is kept, δr ← (I − n nᵀ) δr with n along the
//! colour gradient (Sun et al.'s treatment). The velocity and density are not corrected
//! for the shift (δ⁺-SPH as first published). Off unless a case (`physics.shifting`) or
//! the user (`--shifting on`, the panel) asks for it.

use super::Fields;
use super::pairs::{Particle, pairs_from};
use nalgebra::Vector2;
use rayon::prelude::*;

/// Below this ∇·r (2 in a full support in 2D; the free surface's below 1.5) a particle
/// is in the surface band, where only the tangential shift is kept (a threshold of ours).
pub const BAND_DIV_R: f64 = 1.8;

/// The shift's parameters at one step.
#[derive(Clone, Copy, Debug)]
pub struct Params {
    /// C = CFL · Ma · (2h)², m².
    pub c: f64,
    /// W(Δx) at the smoothing length.
    pub w_dx: f64,
    /// The largest shift, 0.2h, m.
    pub cap: f64,
}

/// The shift of every fluid particle (the walls' entries are not shifted); `surface`
/// gives each fluid particle's colour gradient and ∇·r where a free surface may be (None
/// in a box periodic both ways or a channel: no surface).
pub fn displacements(
    f: &Fields<'_>,
    packed: &[Particle],
    p: &Params,
    surface: Option<(&[Vector2<f64>], &[f64])>,
) -> Vec<Vector2<f64>> {
    (0..f.n_fluid)
        .into_par_iter()
        .map(|i| {
            let mut g = Vector2::zeros();
            pairs_from::<true>(f, packed, i, 0, |q| {
                let ratio = q.w / p.w_dx;
                let r2 = ratio * ratio;
                g += q.gw * (q.pj.volume * (1.0 + 0.2 * r2 * r2));
            });
            let mut dr = g * -p.c;
            if let Some((grad_c, div_r)) = surface
                && div_r[i] < BAND_DIV_R
            {
                let n = grad_c[i]
                    .try_normalize(1e-300)
                    .unwrap_or_else(Vector2::zeros);
                dr -= n * n.dot(&dr);
            }
            let len = dr.norm();
            if len > p.cap {
                dr *= p.cap / len;
            }
            dr
        })
        .collect()
}
