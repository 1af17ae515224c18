//! Cases: what a scene is validated against, one file each.
//!
//! A [`Case`] declares what it measures at every frame (its metrics, which become time
//! series), what it plots with which reference curves, and how the series are validated
//! at the end of a run. The engine knows no case; the session asks the scene's case
//! ([`for_scene`]) and hands its plots to the sinks. Adding a case is one file with a
//! [`Case`] and a line in [`REGISTRY`].
//!
//! - [`dam_break`]: the collapse of a water column against Martin & Moyce (1952);
//! - [`static_drop`]: a drop relaxing to a circle, against Young–Laplace;
//! - [`oscillating_drop`]: a perturbed drop's capillary oscillation, against Lamb (1932);
//! - [`ellipse`]: a drop in a strain flow, free or in a central well, against its exact
//!   ellipse (Monaghan 1994; Monaghan & Rafiee 2013);
//! - [`hydrostatic`]: water at rest in a tank, against p = ρ0 g (H − y);
//! - [`taylor_green`]: the Taylor–Green vortex in a periodic box, against its exact decay.

pub mod channel;
pub mod dam_break;
mod droplet;
pub mod ellipse;
pub mod hydrostatic;
pub mod oscillating_drop;
pub mod static_drop;
pub mod taylor_green;

use crate::frame::{FluidView, Metrics};
use crate::scene::{Scene, ValidationKind};
use crate::validation::Series;
use nalgebra::Vector2;
use std::collections::BTreeMap;

/// The time series of a run by metric name.
pub type SeriesMap = BTreeMap<String, Series>;

/// What a line of a plot shows.
#[derive(Clone, Debug, PartialEq)]
pub enum LineValue {
    /// A metric of the frames, times `scale`.
    Metric {
        /// The metric's name.
        name: String,
        /// The factor it is plotted with.
        scale: f64,
    },
    /// A constant (a theory's value), drawn at every frame.
    Constant(f64),
    /// Reference points (t in s, value).
    Points(Vec<(f64, f64)>),
}

/// One line of a plot.
#[derive(Clone, Debug, PartialEq)]
pub struct Line {
    /// Its id within the plot (an entity name in a recording).
    pub id: String,
    /// Its label in a legend.
    pub label: String,
    /// What it shows.
    pub value: LineValue,
    /// Reference data (experiment or theory) rather than the simulation.
    pub reference: bool,
}

impl Line {
    /// The simulation's line of metric `name`, times `scale`.
    pub fn metric(id: &str, label: &str, name: &str, scale: f64) -> Line {
        Line {
            id: id.into(),
            label: label.into(),
            value: LineValue::Metric {
                name: name.into(),
                scale,
            },
            reference: false,
        }
    }

    /// A reference line.
    pub fn reference(id: &str, label: &str, value: LineValue) -> Line {
        Line {
            id: id.into(),
            label: label.into(),
            value,
            reference: true,
        }
    }
}

/// A time-series plot.
#[derive(Clone, Debug, PartialEq)]
pub struct Plot {
    /// Its id (an entity path under `plots/` in a recording).
    pub id: String,
    /// Its title.
    pub title: String,
    /// Its lines.
    pub lines: Vec<Line>,
}

/// A reference line that became known during the run, for the plot `plot`.
#[derive(Clone, Debug, PartialEq)]
pub struct LateReference {
    /// The plot's id.
    pub plot: String,
    /// The line.
    pub line: Line,
}

/// What a case reads of a running simulation: the fluid's arrays, the clock, the scene
/// and each force term's accelerations, not the engine itself (the session, which knows
/// both, hands its simulation to the case as this view).
pub trait Observed {
    /// The simulated time, s.
    fn time(&self) -> f64;
    /// The particle spacing Δx, m.
    fn spacing(&self) -> f64;
    /// The fluid particles' arrays.
    fn fluid(&self) -> FluidView<'_>;
    /// The wall particles' positions and pressures (empty without walls).
    fn walls(&self) -> (&[Vector2<f64>], &[f64]);
    /// The scene.
    fn scene(&self) -> &Scene;
    /// Each force term's accelerations of the fluid, by term (an evaluation per term).
    fn term_accelerations(&self) -> Vec<(&'static str, Vec<Vector2<f64>>)>;
}

/// What a scene is validated against (see the module docs).
pub trait Case: Send {
    /// The frames must carry current surface flags and curvature (the case measures the
    /// surface).
    fn needs_surface(&self) -> bool {
        false
    }

    /// Add the case's metrics of the current state to a frame's.
    fn measure(&mut self, sim: &dyn Observed, metrics: &mut Metrics);

    /// The exact velocity at x and t, for a case with an exact solution (the field
    /// `velocity_error` compares with it).
    fn exact_velocity(&self, _x: Vector2<f64>, _t: f64) -> Option<Vector2<f64>> {
        None
    }

    /// The exact pressure at x and t, for a case with one (the field `pressure_error`
    /// compares with it, at the fluid and at the wall particles).
    fn exact_pressure(&self, _x: Vector2<f64>, _t: f64) -> Option<f64> {
        None
    }

    /// The case's plots (beyond [`common_plots`]).
    fn plots(&self, sim: &dyn Observed) -> Vec<Plot>;

    /// Reference lines that the series so far have made known (each returned once).
    fn late_references(&mut self, _series: &SeriesMap) -> Vec<LateReference> {
        Vec::new()
    }

    /// The case's validation metrics from the run's series (ending at `end_time`).
    fn validate(&self, series: &SeriesMap, end_time: f64, out: &mut BTreeMap<String, f64>);
}

/// A scene without a validation: the common metrics only.
struct Plain;

impl Case for Plain {
    fn measure(&mut self, _sim: &dyn Observed, _metrics: &mut Metrics) {}

    fn plots(&self, _sim: &dyn Observed) -> Vec<Plot> {
        Vec::new()
    }

    fn validate(&self, _series: &SeriesMap, _end: f64, _out: &mut BTreeMap<String, f64>) {}
}

/// A case's constructor: the case of a scene, or why the scene does not fit it.
type Build = fn(&Scene) -> Result<Box<dyn Case>, String>;

/// The cases by validation kind: adding a case adds a line here.
pub const REGISTRY: [(ValidationKind, Build); 9] = [
    (ValidationKind::Poiseuille, channel::Channel::poiseuille),
    (ValidationKind::Couette, channel::Channel::couette),
    (
        ValidationKind::TaylorGreen,
        taylor_green::TaylorGreen::build,
    ),
    (
        ValidationKind::EllipticalDrop,
        ellipse::EllipticalDrop::build,
    ),
    (ValidationKind::CentralDrop, ellipse::EllipticalDrop::build),
    (
        ValidationKind::HydrostaticTank,
        hydrostatic::Hydrostatic::build,
    ),
    (ValidationKind::DamBreak, dam_break::DamBreak::build),
    (
        ValidationKind::StaticDroplet,
        static_drop::StaticDrop::build,
    ),
    (
        ValidationKind::OscillatingDroplet,
        oscillating_drop::OscillatingDrop::build,
    ),
];

/// The case of a scene (a plain one without `validation`). The scene was validated,
/// which checked that it fits its case.
pub fn for_scene(scene: &Scene) -> Box<dyn Case> {
    match scene.file.validation {
        None => Box::new(Plain),
        Some(kind) => {
            let build = REGISTRY
                .iter()
                .find(|(k, _)| *k == kind)
                .map(|(_, b)| b)
                .expect("every validation kind is registered");
            build(scene).expect("a validated scene fits its case")
        }
    }
}

/// Does the scene fit its case? (What the scene's validation checks.)
pub fn check_scene(scene: &Scene) -> Result<(), String> {
    match scene.file.validation {
        None => Ok(()),
        Some(kind) => REGISTRY
            .iter()
            .find(|(k, _)| *k == kind)
            .map_or(Ok(()), |(_, build)| build(scene).map(|_| ())),
    }
}

/// The plots every run has: kinetic energy, fluid volume, fallbacks and spray.
pub fn common_plots() -> Vec<Plot> {
    let one = |id: &str, title: &str, label: &str| Plot {
        id: id.into(),
        title: title.into(),
        lines: vec![Line::metric("simulation", label, id, 1.0)],
    };
    vec![
        one(
            "kinetic_energy",
            "kinetic energy, J/m",
            "kinetic energy (J/m)",
        ),
        one(
            "fluid_volume",
            "fluid volume Σ m/ρ, m²",
            "fluid volume (m²)",
        ),
        one("fallbacks", "fallback particles", "fallback particles"),
        one(
            "spray",
            "spray particles",
            "fluid particles flying in spray clusters",
        ),
    ]
}

/// The validation every run gets from its series: the fluid volume's change (Σ m/ρ: the
/// masses are fixed, the densities drift), the most particles outside the tank and in
/// spray, and for a free fluid (no walls, no gravity, no central force) the drift of its
/// momentum.
pub fn common_validation(scene: &Scene, series: &SeriesMap, out: &mut BTreeMap<String, f64>) {
    if let Some(v) = series.get("fluid_volume")
        && let (Some(&v0), Some(&v1)) = (v.value.first(), v.value.last())
    {
        out.insert("volume_relative_change".into(), (v1 - v0) / v0);
        let worst = v.value.iter().map(|x| (x - v0).abs()).fold(0.0, f64::max);
        out.insert("volume_max_relative_change".into(), worst / v0);
    }
    for name in ["escaped", "overtopped", "spray"] {
        if let Some(e) = series.get(name) {
            out.insert(
                format!("{name}_max"),
                e.value.iter().cloned().fold(0.0, f64::max),
            );
        }
    }
    let free = scene.file.walls.is_none()
        && scene.file.physics.gravity.is_none()
        && scene.file.physics.central.is_none();
    if let (true, Some(px), Some(py), Some(m)) = (
        free,
        series.get("momentum_x"),
        series.get("momentum_y"),
        series.get("total_mass"),
    ) && let (Some(&m0), Some(&x0), Some(&y0)) =
        (m.value.first(), px.value.first(), py.value.first())
    {
        // against the momentum the fluid would have moving as a whole at the scene's
        // expected speed (the Laplace speed for a drop)
        let scale = m0 * scene.expected_speed();
        let drift = px
            .value
            .iter()
            .zip(&py.value)
            .map(|(x, y)| (x - x0).hypot(y - y0))
            .fold(0.0, f64::max);
        out.insert("momentum_drift".into(), drift / scale);
    }
}
