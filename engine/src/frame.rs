//! What the engine hands to every view: a [`Frame`] with the per-particle fields asked
//! for (see [`crate::fields`]) and the scalar [`Metrics`].

use crate::fields::Field;
use crate::scheme::Approximation;
use nalgebra::Vector2;
use std::sync::Arc;

/// Which stability limit set the time step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Limit {
    /// cfl·h/(c0 + |v|max)
    Acoustic,
    /// viscous·h²/ν
    Viscous,
    /// st·√(ρ0h³/(2πσ))
    SurfaceTension,
    /// bf·√(h/|a|max)
    BodyForce,
    /// `time.fixed_dt`
    Fixed,
    /// A smaller step imposed from outside: the second simulation's, stepping in lockstep
    /// with this one (the simulation's `step_with`).
    Lockstep,
}

impl std::fmt::Display for Limit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Limit::Acoustic => "acoustic (CFL)",
            Limit::Viscous => "viscous",
            Limit::SurfaceTension => "surface-tension",
            Limit::BodyForce => "body-force",
            Limit::Fixed => "fixed",
            Limit::Lockstep => "lockstep: the second simulation's",
        })
    }
}

/// The fluid particles' arrays in slot order (the engine keeps the fluid sorted by cell;
/// [`FluidView::id`] gives each slot's particle id): what a case reads of a running
/// simulation.
#[derive(Clone, Copy)]
pub struct FluidView<'a> {
    /// Positions, m.
    pub x: &'a [Vector2<f64>],
    /// Velocities, m/s.
    pub v: &'a [Vector2<f64>],
    /// Densities, kg/m³.
    pub rho: &'a [f64],
    /// Pressures, Pa.
    pub p: &'a [f64],
    /// Masses, kg/m.
    pub mass: &'a [f64],
    /// Free-surface flags (as last detected).
    pub surface: &'a [bool],
    /// Curvature, 1/m (NaN where not computed).
    pub curvature: &'a [f64],
    /// Particle id of each slot.
    pub id: &'a [u32],
}

/// Scalar metrics of a frame by name, SI units: the engine's own (`kinetic_energy`,
/// `total_mass`, `fluid_volume`, `momentum_x`, `momentum_y`, `fallbacks`, `spray`, and
/// with walls `escaped`, `overtopped`) and the case's (see [`crate::case`]). Each becomes a
/// time series of the run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Metrics(Vec<(String, f64)>);

impl Metrics {
    /// The value called `name`.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.0.iter().find(|(n, _)| n == name).map(|(_, v)| *v)
    }

    /// Set `name` to `v` (added if new).
    pub fn set(&mut self, name: &str, v: f64) {
        match self.0.iter_mut().find(|(n, _)| n == name) {
            Some((_, x)) => *x = v,
            None => self.0.push((name.to_string(), v)),
        }
    }

    /// Every metric, in the order they were set.
    pub fn iter(&self) -> impl Iterator<Item = (&str, f64)> {
        self.0.iter().map(|(n, v)| (n.as_str(), *v))
    }
}

/// One snapshot of the simulation. Per-particle vectors have one entry per fluid
/// particle, in particle-id order.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Steps taken so far.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Last time step, s.
    pub dt: f64,
    /// The limit that set it.
    pub limit: Limit,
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
    /// The fields asked for, in registry order (flags as 0 and 1).
    pub fields: Vec<(Field, Vec<f64>)>,
    /// Wall particle positions (static; shared between frames).
    pub walls: Arc<Vec<Vector2<f64>>>,
    /// The wall values of the fields asked for that a wall model computes (the pressure
    /// it extrapolated, the density, the error against an exact pressure), in the order
    /// of `walls` ([`crate::fields::FieldInfo::wall`]); empty without walls.
    pub wall_fields: Vec<(Field, Vec<f64>)>,
    /// A periodic box's lower-left and upper-right corners (None: no periodic box).
    pub domain: Option<[Vector2<f64>; 2]>,
    /// Scalar metrics.
    pub metrics: Metrics,
}

impl Frame {
    /// The values of `field`, if the frame carries it.
    pub fn field(&self, field: Field) -> Option<&[f64]> {
        self.fields
            .iter()
            .find(|(f, _)| *f == field)
            .map(|(_, v)| v.as_slice())
    }

    /// The wall values of `field`, if the frame carries them.
    pub fn wall_field(&self, field: Field) -> Option<&[f64]> {
        self.wall_fields
            .iter()
            .find(|(f, _)| *f == field)
            .map(|(_, v)| v.as_slice())
    }

    /// A flag field as booleans (None if the frame does not carry it).
    pub fn flags(&self, field: Field) -> Option<Vec<bool>> {
        self.field(field)
            .map(|v| v.iter().map(|&x| x != 0.0).collect())
    }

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
