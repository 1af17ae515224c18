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
use super::pairs::{Pair, for_pairs, packed_of};
use crate::lanes::Lane;
use nalgebra::Vector2;
use rayon::prelude::*;

/// ∇·r below this marks a free-surface particle (2D).
pub const DIV_R_THRESHOLD: f64 = 1.5;

/// The colour gradient and ∇·r of one particle, summed pair by pair.
#[derive(Clone, Copy, Debug, Default)]
pub struct Sums {
    /// Σ_j V_j ∇ᵢW_ij.
    pub grad_c: Vector2<f64>,
    /// Σ_j V_j (x_j − x_i)·∇ᵢW_ij.
    pub div_r: f64,
}

impl Sums {
    /// Add the pair (i, j).
    #[inline(always)]
    pub fn add(&mut self, p: &Pair) {
        *self += Sums::pair_both(0.0, p).0;
    }

    /// The pair (i, j) for both particles (each pair visited once): i's and j's
    /// increments (∇ⱼW_ji = −∇ᵢW_ij, x_ji = −x_ij).
    #[inline(always)]
    pub fn pair_both(vi: f64, p: &Pair) -> (Sums, Sums) {
        Sums::of_pair(p.gw, p.r2 * p.gw_r, vi, p.pj.volume)
    }

    /// The per-pair formula: i's and j's increments from ∇ᵢW_ij, x_ij·∇ᵢW_ij (`xgw`)
    /// and the volumes. Every pass of [`super::pairs`] uses this.
    #[inline(always)]
    pub fn of_pair(gw: Vector2<f64>, xgw: f64, vol_i: f64, vol_j: f64) -> (Sums, Sums) {
        let ([gx, gy, di], [gxj, gyj, dj]) = detection_pair([gw.x, gw.y], xgw, vol_i, vol_j);
        (
            Sums {
                grad_c: Vector2::new(gx, gy),
                div_r: di,
            },
            Sums {
                grad_c: Vector2::new(gxj, gyj),
                div_r: dj,
            },
        )
    }
}

/// The detection sums' per-pair formula in lanes: i's and j's increments of (∇c, ∇·r)
/// from ∇ᵢW_ij (`gw`), x_ij·∇ᵢW_ij (`xgw`) and the volumes (∇ⱼW_ji = −∇ᵢW_ij, and
/// x_ji·∇ⱼW_ji = x_ij·∇ᵢW_ij).
#[inline(always)]
pub fn detection_pair<L: Lane>(gw: [L; 2], xgw: L, vol_i: L, vol_j: L) -> ([L; 3], [L; 3]) {
    (
        [gw[0] * vol_j, gw[1] * vol_j, -xgw * vol_j],
        [-gw[0] * vol_i, -gw[1] * vol_i, -xgw * vol_i],
    )
}

impl std::ops::AddAssign for Sums {
    #[inline(always)]
    fn add_assign(&mut self, o: Sums) {
        self.grad_c += o.grad_c;
        self.div_r += o.div_r;
    }
}

/// Is a particle with this ∇·r on the free surface?
#[inline]
pub fn is_surface(div_r: f64) -> bool {
    div_r < DIV_R_THRESHOLD
}

/// Colour gradient, ∇·r and the free-surface flag of every fluid particle.
pub fn detect(
    f: &Fields<'_>,
    grad_c: &mut [Vector2<f64>],
    div_r: &mut [f64],
    surface: &mut [bool],
) {
    let packed = packed_of(f);
    let res: Vec<Sums> = (0..f.n_fluid)
        .into_par_iter()
        .map(|i| {
            let mut s = Sums::default();
            for_pairs(f, &packed, i, |p| s.add(p));
            s
        })
        .collect();
    for (i, s) in res.into_iter().enumerate() {
        grad_c[i] = s.grad_c;
        div_r[i] = s.div_r;
        surface[i] = is_surface(s.div_r);
    }
}

/// How far beyond the kernel support of a free-surface particle the surface band
/// reaches, in units of h.
///
/// The band decides where a corrected scheme's pressure falls back to the symmetric form
/// and which particles carry the surface-tension force. It was validated with the band
/// reaching the Verlet lists' 0.3h skin beyond the support, and it is kept there
/// explicitly so that it does not change with the skin. Measured with the band ending
/// at the support instead (kgf, quintic, default spacings): oscillating drop decay rate
/// −6.0 1/s instead of +0.2 to +0.4 (theory 12.55), period +3.8% instead of +4.1 to +4.3%;
/// square drop mode-4 RMS over the last quarter 1.01% R instead of 0.79–0.89% (the target
/// is 1%), interior pressure −3.9% instead of −1.9 to −2.5%; with 0.45h: oscillating drop
/// −0.5 1/s. (Those were measured while the surface-tension delta was the flat lattice's
/// |∇c|/S; see [`super::surface_tension`] for the normalised delta and the decay now.)
pub const BAND_REACH: f64 = 0.3;

/// Free-surface particles and the fluid particles within κh + [`BAND_REACH`] h of them:
/// the surface band. Each half of the particles marks its surface particles' band on
/// the thread that updates it (see [`crate::par::halves`]), the two marks then
/// joined (a particle is in the band if either half put it there: the same band on any
/// threads).
pub fn near_surface(f: &Fields<'_>, surface: &[bool]) -> Vec<bool> {
    let nf = f.n_fluid;
    let mark = |first: usize, surface: &[bool]| {
        let mut near = vec![false; nf];
        for (q, _) in surface.iter().enumerate().filter(|(_, s)| **s) {
            let i = first + q;
            near[i] = true;
            let s = f.kernel.support(f.h[i]) + BAND_REACH * f.h[i];
            for &j in f.neighbours.of(i) {
                let j = j as usize;
                if j < nf && f.space.separation_of(f.x[j], f.x[i]).norm_squared() < s * s {
                    near[j] = true;
                }
            }
        }
        near
    };
    crate::par::halves_reduce(nf, &surface[..nf], mark, |mut a, b| {
        a.iter_mut().zip(b).for_each(|(x, y)| *x |= y);
        a
    })
}
