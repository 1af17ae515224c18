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

use super::pairs::{Pair, Particle};
use crate::lanes::Lane;
use nalgebra::Vector2;

/// Parameters of the continuity equation (build with [`Params::new`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// δ-SPH coefficient (None: no diffusion).
    pub delta: Option<f64>,
    /// Sound speed c0.
    pub c0: f64,
    /// ρ0 g/c0²: (ρ_j − ρ_i)_H = −ρ0 g·x_ij/c0² = −hydrostatic·x_ij (zero without gravity).
    /// Computed once here, not per pair.
    pub hydrostatic: Vector2<f64>,
}

impl Params {
    /// 1 with δ-SPH, 0 without: the factor of the diffusion sums in [`fluid_pair`].
    #[inline(always)]
    pub fn delta_on(&self) -> f64 {
        if self.delta.is_some() { 1.0 } else { 0.0 }
    }

    /// δ (None: no diffusion), c0, ρ0 and gravity (zero: none).
    pub fn new(delta: Option<f64>, c0: f64, rho0: f64, gravity: Vector2<f64>) -> Self {
        Params {
            delta,
            c0,
            hydrostatic: gravity * (rho0 / (c0 * c0)),
        }
    }
}

/// The per-pair formula of the continuity equation for a fluid pair (i, j), for both
/// particles at once: (i's divergence and diffusion increments, j's). `vx` is
/// v_ij·x_ij, `gw_r` = W′(r)/r (so ∇ᵢW_ij = `gw_r` x_ij), `drho` the density difference
/// less its hydrostatic part, (ρ_j − ρ_i) + ρ0 g·x_ij/c0², `delta_on` 1 with δ-SPH and 0
/// without. ∇ⱼW_ji = −∇ᵢW_ij and x_ji = −x_ij, so the divergence term is the same product
/// weighted by the other particle's volume, and the diffusion term changes sign with the
/// density difference. Every pass of [`super::pairs`] uses this for fluid pairs.
#[inline(always)]
pub fn fluid_pair<L: Lane>(delta_on: L, vx: L, gw_r: L, drho: L, vol_i: L, vol_j: L) -> [L; 4] {
    let d = vx * gw_r;
    let kd = delta_on * vx.splat(2.0) * drho * gw_r;
    [d * vol_j, -kd * vol_j, d * vol_i, kd * vol_i]
}

/// The density difference of [`fluid_pair`], (ρ_j − ρ_i) + ρ0 g·x_ij/c0², from ρ_i, ρ_j,
/// `hydrostatic` = ρ0 g/c0² and x_ij.
#[inline(always)]
pub fn density_difference<L: Lane>(rho_i: L, rho_j: L, hydrostatic: [L; 2], xij: [L; 2]) -> L {
    (rho_j - rho_i) + hydrostatic[0] * xij[0] + hydrostatic[1] * xij[1]
}

/// [`fluid_pair`] for fluid particles i (`me`) and j (`pj`) at x_ij = `xij`, with
/// `vx` = v_ij·x_ij: the density difference less its hydrostatic part, (ρ_j − ρ_i) +
/// ρ0 g·x_ij/c0² (`hydrostatic` = ρ0 g/c0², see [`Params`]), formed here. The one form
/// of the pair's continuity terms for the passes that read the particles themselves.
#[inline(always)]
pub fn fluid_pair_of(
    delta_on: f64,
    hydrostatic: Vector2<f64>,
    me: &Particle,
    pj: &Particle,
    xij: Vector2<f64>,
    vx: f64,
    gw_r: f64,
) -> [f64; 4] {
    let h = [hydrostatic.x, hydrostatic.y];
    let drho = density_difference(me.rho, pj.rho, h, [xij.x, xij.y]);
    fluid_pair(delta_on, vx, gw_r, drho, me.volume, pj.volume)
}

/// The sums of dρ_i/dt over i's pairs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct Rate {
    div: f64,
    diff: f64,
}

impl Rate {
    /// Add the pair (i, j): the divergence over every neighbour, the diffusion over
    /// fluid neighbours only.
    #[inline(always)]
    pub fn add(&mut self, c: &Params, me: &Particle, p: &Pair) {
        if p.fluid {
            *self += Rate::pair_both(c, me, p).0;
        } else {
            self.div += (me.v - p.pj.v).dot(&p.gw) * p.pj.volume;
        }
    }

    /// The fluid pair (i, j) for both particles at once (each pair visited once):
    /// the increments of i's and of j's sums ([`fluid_pair`]).
    #[inline(always)]
    pub fn pair_both(c: &Params, me: &Particle, p: &Pair) -> (Rate, Rate) {
        let pj = p.pj;
        let vij = me.v - pj.v;
        let vx = vij.x * p.xij.x + vij.y * p.xij.y;
        let [div_i, diff_i, div_j, diff_j] =
            fluid_pair_of(c.delta_on(), c.hydrostatic, me, pj, p.xij, vx, p.gw_r);
        (
            Rate {
                div: div_i,
                diff: diff_i,
            },
            Rate {
                div: div_j,
                diff: diff_j,
            },
        )
    }

    /// The sums themselves: Σ (v_i − v_j)·∇ᵢW_ij V_j and Σ ψ_ij·∇ᵢW_ij V_j (for a pass
    /// that forms them in its own layout, see `pairs::Sweep::fused_batch`).
    #[inline(always)]
    pub fn from_sums(div: f64, diff: f64) -> Rate {
        Rate { div, diff }
    }

    /// The two sums (divergence, diffusion): [`Rate::from_sums`]'s inverse.
    #[inline(always)]
    pub fn sums(&self) -> (f64, f64) {
        (self.div, self.diff)
    }

    /// dρ_i/dt from the sums, with ρ_i and h_i.
    #[inline]
    pub fn value(&self, c: &Params, rho: f64, h: f64) -> f64 {
        rho * self.div + c.delta.map_or(0.0, |d| d * h * c.c0 * self.diff)
    }
}

impl std::ops::AddAssign for Rate {
    #[inline(always)]
    fn add_assign(&mut self, o: Rate) {
        self.div += o.div;
        self.diff += o.diff;
    }
}
