//! Fixed boundary particles with the generalised wall condition of Adami, Hu & Adams
//! (2012): each wall particle w takes the pressure that keeps the fluid beside it in
//! hydrostatic balance,
//!
//! ```text
//! p_w = [Σ_f p_f W_wf + (g − a_w)·Σ_f ρ_f (x_w − x_f) W_wf] / Σ_f W_wf
//! ```
//!
//! (walls are fixed, a_w = 0), clamped at p_w ≥ 0 so a wall never pulls fluid onto it,
//! and the density ρ_w = EOS⁻¹(p_w). Wall particles then enter the fluid's continuity and
//! pressure sums like fluid particles with zero velocity (no penetration). They are
//! left out of the viscous terms: the walls are free-slip, which at μ = 1e-3 Pa·s and
//! these scales changes the flow less than resolving a no-slip boundary layer would need.
//! Layers: ⌈3h/Δx⌉, enough for the widest kernel support (3h) a user can switch to.

use super::Fields;
use super::eos::Tait;
use nalgebra::Vector2;
use rayon::prelude::*;

/// Pressure and density of every wall particle (indices n_fluid.., in order).
pub fn update(f: &Fields<'_>, eos: &Tait, gravity: Option<Vector2<f64>>) -> Vec<(f64, f64)> {
    let g = gravity.unwrap_or_else(Vector2::zeros);
    let nf = f.n_fluid;
    (nf..f.x.len())
        .into_par_iter()
        .map(|w| {
            let h = f.h[w];
            let s2 = f.kernel.support(h).powi(2);
            let (mut sw, mut sp, mut sr) = (0.0, 0.0, Vector2::zeros());
            // the engine's lists of wall particles hold fluid neighbours only
            // (Neighbours::search_with_sources); other lists may hold walls too. The
            // lists' skin pairs (a third of them) are skipped before the square root.
            for &j in f.neighbours.of(w) {
                let j = j as usize;
                if j >= nf {
                    continue;
                }
                let d = f.x[w] - f.x[j];
                let r2 = d.norm_squared();
                if r2 >= s2 {
                    continue;
                }
                let wk = f.kernel.w(r2.sqrt(), h, 2);
                sw += wk;
                sp += f.p[j] * wk;
                sr += d * (f.rho[j] * wk);
            }
            let p = if sw > 0.0 {
                ((sp + g.dot(&sr)) / sw).max(0.0)
            } else {
                0.0
            };
            // most wall particles have no fluid near them: skip the fractional power
            (p, if p > 0.0 { eos.density(p) } else { eos.rho0 })
        })
        .collect()
}
