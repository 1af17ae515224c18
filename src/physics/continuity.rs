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
    /// δ (None: no diffusion), c0, ρ0 and gravity (zero: none).
    pub fn new(delta: Option<f64>, c0: f64, rho0: f64, gravity: Vector2<f64>) -> Self {
        Params {
            delta,
            c0,
            hydrostatic: gravity * (rho0 / (c0 * c0)),
        }
    }
}

/// The sums of dρ_i/dt over i's pairs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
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
    /// the increments of i's and of j's sums. ∇ⱼW_ji = −∇ᵢW_ij and x_ji = −x_ij, so the
    /// divergence term is the same product weighted by the other particle's volume, and
    /// the diffusion term changes sign with the density difference.
    #[inline(always)]
    pub fn pair_both(c: &Params, me: &Particle, p: &Pair) -> (Rate, Rate) {
        let pj = p.pj;
        let d = (me.v - pj.v).dot(&p.gw);
        let k = if c.delta.is_some() {
            let drho = (pj.rho - me.rho) + c.hydrostatic.dot(&p.xij);
            2.0 * drho * p.gw_r
        } else {
            0.0
        };
        (
            Rate {
                div: d * pj.volume,
                diff: -k * pj.volume,
            },
            Rate {
                div: d * me.volume,
                diff: k * me.volume,
            },
        )
    }

    /// The sums themselves: Σ (v_i − v_j)·∇ᵢW_ij V_j and Σ ψ_ij·∇ᵢW_ij V_j (for a pass
    /// that forms them in its own layout, see `pairs::Sweep::fused_batch`).
    #[inline(always)]
    pub fn from_sums(div: f64, diff: f64) -> Rate {
        Rate { div, diff }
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
