//! The continuity equation with δ-SPH density diffusion (Molteni & Colagrossi 2009;
//! Antuono et al. 2010):
//!
//! ```text
//! dρ_i/dt = ρ_i Σ_j (v_i − v_j)·∇ᵢW_ij V_j  +  δ h c0 Σ_j ψ_ij·∇ᵢW_ij V_j
//! ψ_ij = 2 [(ρ_j − ρ_i) − (ρ_j − ρ_i)_H] (x_j − x_i)/|x_ij|²
//! ```
//!
//! The divergence uses the plain SPH difference form for every scheme (it only ever sees
//! velocity differences, which SPH handles without a constant-field error). Wall particles
//! enter the divergence with zero velocity. The diffusion acts between fluid particles only,
//! and with gravity the hydrostatic density difference (ρ_j − ρ_i)_H = ρ0 g·(x_j − x_i)/c0²
//! is removed from it, so a resting column keeps its hydrostatic density (the correction
//! of Antuono et al. 2012, linearised).

use super::Fields;
use nalgebra::Vector2;
use rayon::prelude::*;

/// dρ/dt of every fluid particle into `out`. `delta` is the δ-SPH coefficient (None: off).
pub fn rate(
    f: &Fields<'_>,
    delta: Option<f64>,
    c0: f64,
    rho0: f64,
    gravity: Option<Vector2<f64>>,
    out: &mut [f64],
) {
    let g = gravity.unwrap_or_else(Vector2::zeros);
    out[..f.n_fluid]
        .par_iter_mut()
        .enumerate()
        .for_each(|(i, out)| {
            let h = f.h[i];
            let mut div = 0.0;
            let mut diff = 0.0;
            for &j in f.neighbours.of(i) {
                let j = j as usize;
                if j == i {
                    continue;
                }
                let (xij, r2, gw) = f.grad_w(i, j);
                let vj = f.volume[j];
                div += (f.v[i] - f.v[j]).dot(&gw) * vj;
                if delta.is_some() && f.is_fluid(j) && r2 > 0.0 {
                    // x_j − x_i = −x_ij
                    let drho = (f.rho[j] - f.rho[i]) - rho0 * g.dot(&(-xij)) / (c0 * c0);
                    diff += 2.0 * drho * (-xij).dot(&gw) / r2 * vj;
                }
            }
            *out = f.rho[i] * div + delta.map_or(0.0, |d| d * h * c0 * diff);
        });
}
