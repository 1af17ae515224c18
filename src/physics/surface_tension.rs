//! Surface tension by the continuum-surface-force model (Brackbill, Kothe & Zemach 1992;
//! in SPH Morris 2000), for a free surface (one fluid, nothing outside):
//!
//! ```text
//! f_i = σ κ_i ∇c_i / S          a_i += f_i / ρ_i
//! n̂_i = −∇c_i / |∇c_i|          (outward unit normal)
//! κ_i = ∇·n̂ at i                (1/R > 0 for a convex drop)
//! ```
//!
//! - ∇c_i = Σ_j V_j ∇ᵢW_ij is the SPH colour gradient (see [`super::free_surface`]).
//! - Only the **surface band** is evaluated: free-surface particles and their neighbours
//!   with |∇c_i| h ≥ [`BAND`]; their normals are the colour gradient Shepard-filtered over
//!   the band once (W V weights), which removes the particle-scale ripple of the layout. The
//!   divergence of n̂ is computed *with the selected scheme* over band neighbours only
//!   (Morris 2000 likewise drops neighbours whose normal is unreliable): sph and dsph then
//!   see a truncated support, fpm and kgf fit a linear n̂ through what is there.
//! - S normalises the smoothed delta function. With particles on one side only, ∫|∇c| dn
//!   across a surface is not 1 (the colour only drops from 1 to ≈ ½ inside the fluid), so
//!   S is that integral measured once on a flat lattice surface of the scene's kernel,
//!   h and Δx ([`flat_surface_integral`]). Then Σ f_i V_i over a strip of surface is σκ per
//!   unit length, and the pressure jump across the surface is σκ.

use super::Fields;
use crate::kernel::Kernel;
use crate::neighbours::Neighbours;
use crate::scheme::{Approximation, Cloud};
use nalgebra::Vector2;
use rayon::prelude::*;

/// Band threshold on |∇c| h.
pub const BAND: f64 = 0.05;

/// ∫|∇c| dn across a flat free surface of a square lattice with spacing `dx`, smoothing
/// length `h` and the given kernel: the rows at depths (k + ½)Δx each sample |∇c| once per
/// Δx of depth.
pub fn flat_surface_integral(kernel: Kernel, h: f64, dx: f64) -> f64 {
    let reach = (kernel.support(h) / dx).ceil() as i64 + 1;
    let mut total = 0.0;
    for k in 0..=reach {
        // particle at (0, −(k+½)dx); neighbours at (a dx, −(b+½)dx), b ≥ 0
        let yi = -(k as f64 + 0.5) * dx;
        let mut gy = 0.0;
        for a in -reach..=reach {
            for b in 0..=(k + reach) {
                let xj = a as f64 * dx;
                let yj = -(b as f64 + 0.5) * dx;
                let (dxij, dyij) = (-xj, yi - yj);
                let r = (dxij * dxij + dyij * dyij).sqrt();
                if r > 0.0 {
                    gy += kernel.dw_dr(r, h, 2) * dyij / r * dx * dx;
                }
            }
        }
        total += gy.abs() * dx;
    }
    total
}

/// Curvature and surface-tension acceleration of the band particles.
pub struct Band {
    /// Curvature of each fluid particle (NaN outside the band).
    pub curvature: Vec<f64>,
    /// Particles in the band whose divergence fell back to a simpler scheme.
    pub fallbacks: usize,
}

/// Compute κ on the surface band and, if `sigma` is given, add σκ∇c/(Sρ) to `acc`.
pub fn curvature_and_force(
    f: &Fields<'_>,
    approx: &Approximation,
    grad_c: &[Vector2<f64>],
    surface: &[bool],
    sigma_over_s: Option<f64>,
    acc: Option<&mut [Vector2<f64>]>,
) -> Band {
    let nf = f.n_fluid;
    // band membership: free-surface particles and their fluid neighbours, where the
    // colour gradient is large enough to define a direction
    let in_band = super::free_surface::near_surface(f, surface);
    let mut local = vec![u32::MAX; nf];
    let mut members = Vec::new();
    for i in 0..nf {
        if in_band[i] && grad_c[i].norm() * f.h[i] >= BAND {
            local[i] = members.len() as u32;
            members.push(i);
        }
    }
    let mut curvature = vec![f64::NAN; nf];
    if members.is_empty() {
        return Band {
            curvature,
            fallbacks: 0,
        };
    }
    // the band as its own cloud, with neighbour lists restricted to band members
    let lists: Vec<Vec<u32>> = members
        .par_iter()
        .map(|&i| {
            f.neighbours
                .of(i)
                .iter()
                .filter_map(|&j| {
                    let j = j as usize;
                    (j < nf && local[j] != u32::MAX).then_some(local[j])
                })
                .collect()
        })
        .collect();
    let nb = Neighbours::from_lists(lists);
    let x: Vec<Vector2<f64>> = members.iter().map(|&i| f.x[i]).collect();
    let vol: Vec<f64> = members.iter().map(|&i| f.volume[i]).collect();
    let h: Vec<f64> = members.iter().map(|&i| f.h[i]).collect();
    // outward normals from the colour gradient, Shepard-filtered over the band once
    // (W V weights): the raw gradient carries particle-scale ripples of the layout, and
    // differentiating a rippled direction over h amplifies them into curvature noise
    let smooth = shepard(f, &members, &local, Vector2::zeros(), |j| grad_c[j]);
    let nx: Vec<f64> = smooth.iter().map(|g| -g.x / g.norm()).collect();
    let ny: Vec<f64> = smooth.iter().map(|g| -g.y / g.norm()).collect();
    let cloud = Cloud {
        x: &x,
        volume: &vol,
        h: &h,
        neighbours: &nb,
        interfaces: &[],
    };
    let res: Vec<(f64, bool)> = (0..members.len())
        .into_par_iter()
        .map(|k| {
            let (_, g, _, used) = approx.approximate_fields(&cloud, k, [&nx, &ny]);
            (g[0].x + g[1].y, used != approx.scheme)
        })
        .collect();
    let mut fallbacks = 0;
    for (k, &i) in members.iter().enumerate() {
        curvature[i] = res[k].0;
        fallbacks += usize::from(res[k].1);
    }
    // one Shepard filter of κ over the band (W V weights), for the same reason as the
    // normals: the force then follows the smooth part of the curvature field
    let smooth_k = shepard(f, &members, &local, 0.0, |j| curvature[j]);
    for (k, &i) in members.iter().enumerate() {
        curvature[i] = smooth_k[k];
    }
    if let (Some(s), Some(acc)) = (sigma_over_s, acc) {
        for &i in &members {
            acc[i] += grad_c[i] * (s * curvature[i] / f.rho[i]);
        }
    }
    Band {
        curvature,
        fallbacks,
    }
}

/// One Shepard filter over the band: Σ_j v_j W_ij V_j / Σ_j W_ij V_j over band neighbours.
fn shepard<T>(
    f: &Fields<'_>,
    members: &[usize],
    local: &[u32],
    zero: T,
    value: impl Fn(usize) -> T + Sync,
) -> Vec<T>
where
    T: Copy
        + Send
        + Sync
        + std::ops::Add<Output = T>
        + std::ops::Mul<f64, Output = T>
        + std::ops::Div<f64, Output = T>,
{
    let nf = f.n_fluid;
    members
        .par_iter()
        .map(|&i| {
            let (mut s, mut w) = (zero, 0.0);
            for &j in f.neighbours.of(i) {
                let j = j as usize;
                if j < nf && local[j] != u32::MAX {
                    let wk = f.kernel.w((f.x[i] - f.x[j]).norm(), f.h[i], 2) * f.volume[j];
                    s = s + value(j) * wk;
                    w += wk;
                }
            }
            s / w
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_surface_integral_is_order_one_half_and_kernel_independent_in_the_limit() {
        // The colour falls from ≈1 to ≈½ over the sampled side, so S is ½ to within the
        // lattice error of each kernel (a few per cent at h = 1.3Δx, less at 2Δx).
        for k in Kernel::ALL {
            let s13 = flat_surface_integral(k, 1.3, 1.0);
            let s20 = flat_surface_integral(k, 2.0, 1.0);
            assert!((0.35..0.75).contains(&s13), "{k}: S = {s13}");
            assert!((s20 - 0.5).abs() < 0.1, "{k}: S(h=2Δx) = {s20}");
            // scale-free: Δx and h scaled together leave S unchanged
            let s = flat_surface_integral(k, 1.3e-3, 1e-3);
            assert!((s - s13).abs() < 1e-9 * s13.max(1.0) + 1e-12);
        }
    }
}
