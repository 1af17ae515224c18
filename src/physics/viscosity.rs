//! Viscous forces between fluid particles (walls are free-slip, see [`super::walls`]).
//!
//! - laminar (Morris, Fox & Zhu 1997):
//!   `a_i += Σ_j m_j (μ_i + μ_j)/(ρ_i ρ_j) · (x_ij·∇ᵢW_ij)/(r_ij² + 0.01h²) · v_ij`
//! - artificial (Monaghan 1992), only for approaching pairs (v_ij·x_ij < 0):
//!   `a_i −= Σ_j m_j Π_ij ∇ᵢW_ij`, `Π_ij = −α c0 μ_ij / ρ̄_ij`, `μ_ij = h v_ij·x_ij/(r_ij² + 0.01h²)`

use super::Fields;
use nalgebra::Vector2;
use rayon::prelude::*;

/// Add the viscous accelerations to `acc`.
pub fn accelerate(
    f: &Fields<'_>,
    mu: Option<f64>,
    alpha: Option<f64>,
    c0: f64,
    acc: &mut [Vector2<f64>],
) {
    if mu.is_none() && alpha.is_none() {
        return;
    }
    acc[..f.n_fluid]
        .par_iter_mut()
        .enumerate()
        .for_each(|(i, a)| {
            let h = f.h[i];
            let eta2 = 0.01 * h * h;
            let mut s = Vector2::zeros();
            for &j in f.neighbours.of(i) {
                let j = j as usize;
                if j == i || !f.is_fluid(j) {
                    continue;
                }
                let (xij, r2, gw) = f.grad_w(i, j);
                let vij = f.v[i] - f.v[j];
                if let Some(mu) = mu {
                    s += vij
                        * (f.mass[j] * 2.0 * mu / (f.rho[i] * f.rho[j]) * xij.dot(&gw)
                            / (r2 + eta2));
                }
                if let Some(alpha) = alpha {
                    // min(·, 0) instead of a branch: approaching and receding pairs come
                    // in random order, and a branch mispredicts about half the time
                    let mu_ij = h * vij.dot(&xij).min(0.0) / (r2 + eta2);
                    let pi_ij = -alpha * c0 * mu_ij / (0.5 * (f.rho[i] + f.rho[j]));
                    s -= gw * (f.mass[j] * pi_ij);
                }
            }
            *a += s;
        });
}
