//! Free-surface detection and the SPH colour gradient.
//!
//! ```text
//! ∇c_i  = Σ_j V_j ∇ᵢW_ij                 (points into the fluid; 0 in the bulk)
//! ∇·r_i = Σ_j V_j (x_j − x_i)·∇ᵢW_ij     (2 in the bulk in 2D, ≈ 1 at a free surface)
//! ```
//!
//! A particle is on the free surface when ∇·r_i < 1.5 (Lee et al. 2008; Marrone et al.
//! 2010 use the same quantity). Walls count as neighbours, so fluid beside a wall is not
//! flagged. The plain SPH sums are used on purpose: they are what "sees" the missing
//! neighbours — a corrected scheme would return exactly 0 and 2.

use super::Fields;
use nalgebra::Vector2;
use rayon::prelude::*;

/// ∇·r below this marks a free-surface particle (2D).
pub const DIV_R_THRESHOLD: f64 = 1.5;

/// Colour gradient, ∇·r and the free-surface flag of every fluid particle.
pub fn detect(
    f: &Fields<'_>,
    grad_c: &mut [Vector2<f64>],
    div_r: &mut [f64],
    surface: &mut [bool],
) {
    let res: Vec<(Vector2<f64>, f64)> = (0..f.n_fluid)
        .into_par_iter()
        .map(|i| {
            let mut gc = Vector2::zeros();
            let mut dr = 0.0;
            for &j in f.neighbours.of(i) {
                let j = j as usize;
                if j == i {
                    continue;
                }
                let (xij, _, gw) = f.grad_w(i, j);
                gc += gw * f.volume[j];
                dr -= xij.dot(&gw) * f.volume[j];
            }
            (gc, dr)
        })
        .collect();
    for (i, (gc, dr)) in res.into_iter().enumerate() {
        grad_c[i] = gc;
        div_r[i] = dr;
        surface[i] = dr < DIV_R_THRESHOLD;
    }
}

/// Free-surface particles and their fluid neighbours: the surface band.
pub fn near_surface(f: &Fields<'_>, surface: &[bool]) -> Vec<bool> {
    let nf = f.n_fluid;
    let mut near = surface[..nf].to_vec();
    for (i, _) in surface[..nf].iter().enumerate().filter(|(_, s)| **s) {
        for &j in f.neighbours.of(i) {
            if (j as usize) < nf {
                near[j as usize] = true;
            }
        }
    }
    near
}
