//! Viscous forces between fluid particles (walls are free-slip, see [`super::walls`]).
//!
//! - laminar, two forms ([`Form`]), both ν∇²v for a divergence-free flow in the bulk:
//!   - Monaghan–Cleary (Monaghan 2005; the default):
//!     `a_i += Σ_j m_j K (μ_i + μ_j)/(2ρ_i ρ_j) · (v_ij·x_ij)/(r_ij² + 0.01h²) · ∇ᵢW_ij`,
//!     K = 2(d + 2) = 8 in 2D, whose continuum limit is ν∇²v + 2ν∇(∇·v) (Español &
//!     Revenga 2003). A central force: it conserves angular momentum, and at a free surface
//!     its truncated sum supplies the viscous normal stress that damps capillary and
//!     gravity waves (Colagrossi et al. 2013, Phys. Rev. E 87, 023302). Measured here:
//!     the square drop's mode-4 amplitude decays at ≈ 53 1/s (theory 2n(n−1)ν/R² = 75)
//!     against ≈ 40 1/s with the Morris form, and its curvature scatter drops from 23% to
//!     15%.
//!   - Morris, Fox & Zhu (1997):
//!     `a_i += Σ_j m_j (μ_i + μ_j)/(ρ_i ρ_j) · (x_ij·∇ᵢW_ij)/(r_ij² + 0.01h²) · v_ij`,
//!     the Laplacian alone: exact in the bulk, but in a potential flow (∇²v = 0) it
//!     leaves the surface's viscous stress out and capillary modes ring too long.
//! - artificial (Monaghan 1992), only for approaching pairs (v_ij·x_ij < 0):
//!   `a_i −= Σ_j m_j Π_ij ∇ᵢW_ij`, `Π_ij = −α c0 μ_ij / ρ̄_ij`, `μ_ij = h v_ij·x_ij/(r_ij² + 0.01h²)`

use super::pairs::{Pair, Particle};
use crate::lanes::Lane;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// The discrete form of the laminar viscous term (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
#[value(rename_all = "snake_case")]
pub enum Form {
    /// Monaghan–Cleary central-force form, K = 2(d + 2).
    #[default]
    MonaghanCleary,
    /// Morris, Fox & Zhu Laplacian form.
    Morris,
}

/// Parameters of the viscous terms (at least one of μ and α is set).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Dynamic viscosity μ (None: no laminar term).
    pub mu: Option<f64>,
    /// The laminar term's form.
    pub form: Form,
    /// Artificial-viscosity α (None: none).
    pub alpha: Option<f64>,
    /// Sound speed c0.
    pub c0: f64,
}

impl Params {
    /// The viscous terms of a model, if any.
    pub fn new(mu: Option<f64>, form: Form, alpha: Option<f64>, c0: f64) -> Option<Self> {
        (mu.is_some() || alpha.is_some()).then_some(Params {
            mu,
            form,
            alpha,
            c0,
        })
    }
}

impl Params {
    /// Does the laminar term act along v_ij (the Morris form with a viscosity)? The
    /// central-force terms act along ∇ᵢW_ij only.
    pub fn along_v(&self) -> bool {
        self.mu.is_some() && self.form == Form::Morris
    }
}

/// The per-pair formula of the central-force viscous terms: the factor of ∇ᵢW_ij in
/// a_i += m_j w (and a_j −= m_i w) for the Monaghan–Cleary laminar term (`two_mu_rho` =
/// 2μ/ρ_i; 0: none) and the artificial viscosity (`ah` = 2 α c0 h; 0: none), with
/// `vx` = v_ij·x_ij, `eta2` = 0.01h², r² and the densities. One division per pair: with
/// d = r² + η² and ρ̄' = ρ_i + ρ_j, q = 1/(d ρ̄' ρ_j) gives 1/(d ρ_j) = ρ̄' q and
/// 1/(d ρ̄') = ρ_j q. Monaghan–Cleary: K (μ_i + μ_j)/(2ρ_iρ_j) (v·x)/d with K/2 = 4 in
/// 2D; artificial: −Π_ij = 2 α c0 μ_ij/ρ̄' with μ_ij = h min(v·x, 0)/d, ρ̄' = 2ρ̄. Every
/// pass of [`super::pairs`] uses this.
#[inline(always)]
pub fn central<L: Lane>(two_mu_rho: L, ah: L, eta2: L, vx: L, r2: L, rho_i: L, rho_j: L) -> L {
    let rr = rho_i + rho_j;
    let q = vx.splat(1.0) / ((r2 + eta2) * rr * rho_j);
    vx.splat(4.0) * two_mu_rho * rr * q * vx + ah * vx.min_of(0.0) * rho_j * q
}

/// The per-pair formula of the Morris form's laminar term: the factor of v_ij in
/// a_i += m_j w (and a_j −= m_i w), k/(ρ_j d) (x_ij·∇ᵢW_ij) with k = `two_mu_rho` = 2μ/ρ_i,
/// d = r² + η² (`eta2` = 0.01h²) and x_ij·∇ᵢW_ij = r² W′(r)/r.
#[inline(always)]
pub fn morris<L: Lane>(two_mu_rho: L, eta2: L, r2: L, gw_r: L, rho_j: L) -> L {
    two_mu_rho / (rho_j * (r2 + eta2)) * r2 * gw_r
}

/// The viscous acceleration of particle i, pair by pair.
#[derive(Clone, Copy, Debug)]
pub struct Pairwise {
    h: f64,
    eta2: f64,
    two_mu_rho: Option<f64>,
    form: Form,
    along_v: bool,
    alpha_c0: Option<f64>,
}

impl Pairwise {
    /// Set up for particle i (`me`, smoothing length h).
    #[inline(always)]
    pub fn new(c: &Params, me: &Particle, h: f64) -> Self {
        Pairwise {
            h,
            eta2: 0.01 * h * h,
            two_mu_rho: c.mu.map(|mu| 2.0 * mu / me.rho),
            form: c.form,
            along_v: c.along_v(),
            alpha_c0: c.alpha.map(|a| a * c.c0),
        }
    }

    /// For a fluid pair, the shared vector w with a_i += m_j w and a_j −= m_i w: both
    /// terms are antisymmetric (2μ/(ρ_iρ_j), Π_ij and h are symmetric in i, j).
    #[inline(always)]
    pub fn shared(&self, me: &Particle, p: &Pair) -> Vector2<f64> {
        let (along_gw, along_v) = self.factors(me, p);
        if self.along_v() {
            p.gw * along_gw + (me.v - p.pj.v) * along_v
        } else {
            p.gw * along_gw
        }
    }

    /// Does the laminar form have a term along v_ij (Morris)? If not, [`Self::factors`]'
    /// second factor is 0.
    #[inline(always)]
    pub fn along_v(&self) -> bool {
        self.along_v
    }

    /// [`Self::shared`] as its factors (a, b): w = a ∇ᵢW_ij + b v_ij, so that a pass can
    /// add the pressure's factor of ∇ᵢW_ij before forming the vector.
    #[inline(always)]
    pub fn factors(&self, me: &Particle, p: &Pair) -> (f64, f64) {
        let pj = p.pj;
        let vij = me.v - pj.v;
        let vx = vij.x * p.xij.x + vij.y * p.xij.y;
        let morris = self.form == Form::Morris;
        let central_mu = if morris { None } else { self.two_mu_rho };
        let ah = self.alpha_c0.map_or(0.0, |ac| 2.0 * ac * self.h);
        let along_gw = central(
            central_mu.unwrap_or(0.0),
            ah,
            self.eta2,
            vx,
            p.r2,
            me.rho,
            pj.rho,
        );
        let along_v = match (morris, self.two_mu_rho) {
            // Morris: k/(ρ_j d) (x·∇ᵢW) with k = 2μ/ρ_i, d = r² + η²
            (true, Some(k)) => self::morris(k, self.eta2, p.r2, p.gw_r, pj.rho),
            _ => 0.0,
        };
        (along_gw, along_v)
    }

    /// The pair's contribution to a_i (0 for wall neighbours: the walls are free-slip).
    #[inline(always)]
    pub fn pair(&self, me: &Particle, p: &Pair) -> Vector2<f64> {
        if !p.fluid {
            return Vector2::zeros();
        }
        self.shared(me, p) * p.pj.mass
    }
}
