//! What the engine hands to every view: one [`Frame`] per output interval.

use crate::scheme::Approximation;
use nalgebra::Vector2;
use serde::Serialize;
use std::sync::Arc;

/// Scalar metrics of a frame (SI units). `None` where the scene does not define them.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Metrics {
    /// Σ ½ m v², J/m (per unit depth in 2D).
    pub kinetic_energy: f64,
    /// Σ m, kg/m.
    pub total_mass: f64,
    /// Fluid particles whose correction fell back to a simpler scheme in the last step.
    pub fallbacks: usize,
    /// Fluid particles outside the tank that got there through a wall (should stay 0).
    pub escaped: usize,
    /// Fluid particles outside the tank that left it over the top of a side wall (the
    /// tank is open: spray may fly over its walls).
    pub overtopped: usize,
    /// Fluid particles in spray clusters, flying ballistically (see
    /// [`crate::physics::spray`]).
    pub spray: usize,
    /// Dam break: the surge front, m (rightmost fluid particle + Δx/2).
    pub front_x: Option<f64>,
    /// Dam break: the residual column height at the left wall, m.
    pub column_height: Option<f64>,
    /// Droplets: mean curvature of the free-surface particles, 1/m.
    pub mean_surface_curvature: Option<f64>,
    /// Droplets: standard deviation of that curvature, 1/m.
    pub surface_curvature_std: Option<f64>,
    /// Droplets: mean pressure of particles within R/2 of the centre, Pa.
    pub interior_pressure: Option<f64>,
    /// Droplets: σ × the perimeter of the free-surface polygon, J/m.
    pub surface_energy: Option<f64>,
    /// Droplets: the cos(2θ) Fourier coefficient of the surface radius, m (signed).
    pub mode2_amplitude: Option<f64>,
    /// Droplets: the mode-2 amplitude from the mass quadrupole, m (signed; see
    /// [`crate::diagnostics::Droplet::mode2_quadrupole`]).
    pub mode2_quadrupole: Option<f64>,
    /// Droplets: the magnitude of the mode-4 Fourier coefficient of the surface radius, m.
    pub mode4_amplitude: Option<f64>,
    /// Droplets: mean radius of the free-surface particles, m.
    pub mean_surface_radius: Option<f64>,
    /// Oscillating drop: how each force term drives mode 2 (see
    /// [`crate::simulation::Simulation::mode2_forcing`]); `None` for other scenes.
    pub mode2_forcing: Option<ModeForcing>,
}

/// A shape mode's modal rate, modal mass and each force term's modal acceleration: the
/// power a term puts into the mode is `mass × acceleration × rate`.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ModeForcing {
    /// ȧ = Σ m v·ψ / Σ m |ψ|², m/s.
    pub rate: f64,
    /// Σ m |ψ|², kg/m.
    pub mass: f64,
    /// (term, Σ m a·ψ / Σ m |ψ|² in m/s²), in evaluation order.
    pub terms: Vec<(&'static str, f64)>,
}

/// One snapshot of the simulation with every per-particle field a view shows.
/// Per-particle vectors have one entry per fluid particle.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Steps taken so far.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Last time step, s.
    pub dt: f64,
    /// The approximation in use.
    pub approximation: Approximation,
    /// Particle spacing Δx, m.
    pub spacing: f64,
    /// Smoothing length h, m.
    pub h: f64,
    /// Positions, m.
    pub position: Vec<Vector2<f64>>,
    /// Velocities, m/s.
    pub velocity: Vec<Vector2<f64>>,
    /// Densities, kg/m³.
    pub density: Vec<f64>,
    /// Pressures, Pa.
    pub pressure: Vec<f64>,
    /// Curvature, 1/m (NaN where not computed: outside the surface band, or when the scene
    /// computes no curvature).
    pub curvature: Vec<f64>,
    /// Free-surface flags.
    pub free_surface: Vec<bool>,
    /// Zeroth-order consistency error max(|⟨1⟩ − 1|, h|⟨∇1⟩|) of the scheme at the particle.
    pub zeroth_error: Vec<f64>,
    /// First-order consistency error: the worst of |⟨ξ⟩| and |h⟨∇ξ⟩ − I| (dimensionless).
    pub first_error: Vec<f64>,
    /// Condition number of the correction used at the particle.
    pub condition: Vec<f64>,
    /// The particle's correction fell back to a simpler scheme.
    pub fallback: Vec<bool>,
    /// The particle is in a spray cluster and flies ballistically (see
    /// [`crate::physics::spray`]).
    pub spray: Vec<bool>,
    /// Wall particle positions (static; shared between frames).
    pub walls: Arc<Vec<Vector2<f64>>>,
    /// Scalar metrics.
    pub metrics: Metrics,
}

impl Frame {
    /// Speeds |v|.
    pub fn speed(&self) -> Vec<f64> {
        self.velocity.iter().map(|v| v.norm()).collect()
    }

    /// Number of fluid particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// True with no fluid particles.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }
}
