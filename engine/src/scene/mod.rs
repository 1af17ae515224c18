//! Scenes: the case-file schema (TOML, serde, unknown fields rejected), its validation,
//! and what the validated scene derives (sound speed, smoothing length, the physics terms
//! it needs).
//!
//! Loading never panics and never exits: it returns a [`SceneError`] that names the file,
//! the field and what was wrong. A scene states only the physics it needs: a missing
//! `gravity` or `surface_tension` means that term is not modelled at all.
//!
//! ```toml
//! name = "dam_break"
//! [[fluid]]                      # one or more blocks or shapes
//! shape = "rectangle"            # rectangle | circle
//! min = [0.0, 0.0]
//! max = [0.5, 1.0]
//! [walls]                        # optional: a tank of fixed boundary particles
//! min = [0.0, 0.0]
//! max = [3.0, 1.5]
//! sides = ["left", "right", "bottom"]   # the default: a tank open at the top
//! model = "free_slip"            # free_slip | no_slip (Adami et al. 2012)
//! [material]
//! density = 1000.0               # ρ0, kg/m³
//! viscosity = 0.001              # μ, Pa·s
//! [physics]
//! gravity = [0.0, -9.81]         # optional
//! surface_tension = 0.072        # optional, σ in N/m
//! [method]
//! scheme = "fpm"
//! kernel = "cubic_spline"
//! spacing = 0.01
//! [time]
//! end = 1.0
//! [output]
//! frame_interval = 0.01
//! ```

pub mod geometry;

use crate::kernel::Kernel;
use crate::scheme::Scheme;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Where a scene came from, for error messages.
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    /// A file on disk.
    File(PathBuf),
    /// A case built into the binary.
    Builtin(&'static str),
}

impl std::fmt::Display for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Source::File(p) => write!(f, "{}", p.display()),
            Source::Builtin(n) => write!(f, "built-in case {n}"),
        }
    }
}

/// Why a scene could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("{source_name}: cannot read the file: {err}")]
    Read {
        /// The file.
        source_name: Source,
        /// The I/O error.
        err: std::io::Error,
    },
    /// The TOML did not parse or did not match the schema.
    #[error("{source_name}: {message}")]
    Parse {
        /// The file.
        source_name: Source,
        /// What toml/serde said, with the line and the field.
        message: String,
    },
    /// A field has a value outside its allowed range.
    #[error("{source_name}: field `{field}`: {problem}")]
    Invalid {
        /// The file.
        source_name: Source,
        /// The dotted field path.
        field: String,
        /// What is wrong and what is allowed.
        problem: String,
    },
}

/// A fluid shape.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum FluidShape {
    /// An axis-aligned rectangle filled on a square lattice, optionally jittered: each
    /// particle moved by up to ±`perturb`·Δx per coordinate (uniform, seeded by `seed`).
    Rectangle {
        /// Lower-left corner, m.
        min: [f64; 2],
        /// Upper-right corner, m.
        max: [f64; 2],
        /// The jitter's amplitude as a fraction of Δx (default 0: the regular lattice).
        #[serde(default)]
        perturb: f64,
        /// The jitter's seed (default 1).
        #[serde(default = "default_seed")]
        seed: u64,
    },
    /// A disc filled with concentric rings, optionally perturbed as
    /// r = R (1 + amplitude·cos(mode·θ)).
    Circle {
        /// Centre, m.
        centre: [f64; 2],
        /// Radius R, m.
        radius: f64,
        /// Relative amplitude of the perturbation (default 0).
        #[serde(default)]
        amplitude: f64,
        /// Mode number n of the perturbation (default 2).
        #[serde(default = "default_mode")]
        mode: u32,
    },
}

fn default_seed() -> u64 {
    1
}

fn default_mode() -> u32 {
    2
}

/// Fixed boundary particles on the sides of the box [min, max]: by default a tank, the
/// left, right and bottom sides, open at the top; a channel's bottom and top in a box
/// periodic along x.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Walls {
    /// Lower-left inner corner, m.
    pub min: [f64; 2],
    /// Upper-right inner corner, m.
    pub max: [f64; 2],
    /// The sides that have walls.
    #[serde(default = "tank_sides")]
    pub sides: Vec<Side>,
    /// How the walls act on the fluid ([`crate::physics::walls::WallModel`]).
    #[serde(default)]
    pub model: crate::physics::walls::WallModel,
    /// A side's prescribed velocity, m/s, along the side (the wall slides along itself:
    /// a Couette flow's moving plate); the others are at rest.
    #[serde(default)]
    pub moving: Vec<Moving>,
}

/// A side of the walls' box.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// x = min.x.
    Left,
    /// x = max.x.
    Right,
    /// y = min.y.
    Bottom,
    /// y = max.y.
    Top,
}

/// A side's prescribed velocity.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Moving {
    /// The side.
    pub side: Side,
    /// Its velocity, m/s (along the side).
    pub velocity: [f64; 2],
}

fn tank_sides() -> Vec<Side> {
    vec![Side::Left, Side::Right, Side::Bottom]
}

impl Walls {
    /// Has the box a wall on `side`?
    pub fn has(&self, side: Side) -> bool {
        self.sides.contains(&side)
    }

    /// The prescribed velocity of `side` (zero unless it moves).
    pub fn velocity_of(&self, side: Side) -> Vector2<f64> {
        self.moving
            .iter()
            .find(|m| m.side == side)
            .map_or_else(Vector2::zeros, |m| Vector2::from(m.velocity))
    }
}

/// The box the particles live in, periodic along the axes marked so: a particle leaving
/// through one side comes back through the other, and pairs see each other across the
/// sides by the minimum image ([`crate::space::Space`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    /// Lower-left corner, m.
    pub min: [f64; 2],
    /// Upper-right corner, m.
    pub max: [f64; 2],
    /// Periodic along x, along y.
    pub periodic: [bool; 2],
}

/// The fluid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Rest density ρ0, kg/m³.
    pub density: f64,
    /// Dynamic viscosity μ, Pa·s (0 for inviscid).
    #[serde(default)]
    pub viscosity: f64,
    /// Artificial sound speed c0, m/s; derived from the scene when absent (see
    /// [`Scene::sound_speed`]).
    #[serde(default)]
    pub sound_speed: Option<f64>,
    /// Background pressure p_b added to the equation of state, Pa (default 0; only in a
    /// box periodic along both axes, where no free surface holds p = 0: see
    /// [`crate::physics::eos`]).
    #[serde(default)]
    pub background_pressure: f64,
}

/// The physics the scene needs. Absent terms are not modelled.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Physics {
    /// Body acceleration g, m/s².
    #[serde(default)]
    pub gravity: Option<[f64; 2]>,
    /// Surface-tension coefficient σ, N/m.
    #[serde(default)]
    pub surface_tension: Option<f64>,
    /// A central body force a = −Ω² (x − centre) (the `central_drop`).
    #[serde(default)]
    pub central: Option<Central>,
    /// The discrete form of the laminar viscous term: "monaghan_cleary" (default) or
    /// "morris"; see [`crate::physics::viscosity`].
    #[serde(default)]
    pub viscous_form: crate::physics::viscosity::Form,
    /// Monaghan's artificial-viscosity α (0 switches it off). Default 0.01: enough to
    /// damp particle-scale noise in a dam break while adding an effective viscosity
    /// α h c0 / 8 well below the grid scale.
    #[serde(default = "default_alpha")]
    pub artificial_viscosity: f64,
    /// δ of the δ-SPH density diffusion (Molteni & Colagrossi 2009; 0 switches it off).
    /// Default 0.1, the value Antuono et al. (2010) recommend.
    #[serde(default = "default_delta")]
    pub density_diffusion: f64,
    /// Add the free-surface pressure condition (p → 0 beyond the surface) to corrected
    /// pressure gradients; see [`crate::physics::pressure`]. Default true.
    #[serde(default = "default_true")]
    pub free_surface_pressure: bool,
    /// Particle shifting after each step ([`crate::physics::shifting`]; default off).
    #[serde(default)]
    pub shifting: bool,
}

/// A central body force a = −Ω² (x − centre): a harmonic well that holds a drop together
/// (Monaghan & Rafiee 2013; Antuono et al. 2015).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Central {
    /// Ω, 1/s.
    pub omega: f64,
    /// The centre of the well, m (default the origin).
    #[serde(default)]
    pub centre: [f64; 2],
}

/// How the fluid moves at t = 0 (without it: at rest, hydrostatic under gravity).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "flow", rename_all = "snake_case", deny_unknown_fields)]
pub enum Initial {
    /// A circular drop of radius R (the scene's equivalent radius) about `centre` in a
    /// pure strain, u = −σ0 (x − c_x), v = σ0 (y − c_y), with the pressure of that flow,
    /// p = ρ0 (σ0² + Ω²)(R² − r²)/2 (Ω of a central force, 0 without one): the start of
    /// Monaghan's (1994) elliptical drop and of the drop in a central field.
    Strain {
        /// σ0, 1/s.
        rate: f64,
        /// The drop's centre, m (default the origin).
        #[serde(default)]
        centre: [f64; 2],
    },
    /// The Taylor–Green vortex of the periodic square box [x0, x0 + L)²: with k = 2π/L,
    /// u = −U cos kx sin ky, v = U sin kx cos ky, p = −ρ0 U² (cos 2kx + cos 2ky)/4 (x, y
    /// from the box's corner).
    TaylorGreen {
        /// U, m/s.
        speed: f64,
    },
}

impl Initial {
    /// In words, with its parameters.
    pub fn describe(&self) -> String {
        match self {
            Initial::Strain { rate, centre } => {
                format!("a strain u = −σ0 x, v = σ0 y about {centre:?}, σ0 = {rate} 1/s")
            }
            Initial::TaylorGreen { speed } => format!("the Taylor–Green vortex, U = {speed} m/s"),
        }
    }

    /// The largest speed of the flow at t = 0 in a fluid within `radius` of its centre.
    pub fn speed(&self, radius: f64) -> f64 {
        match self {
            Initial::Strain { rate, .. } => rate.abs() * radius,
            Initial::TaylorGreen { speed } => speed.abs(),
        }
    }
}

fn default_alpha() -> f64 {
    0.01
}
fn default_delta() -> f64 {
    0.1
}
fn default_true() -> bool {
    true
}

impl Default for Physics {
    fn default() -> Self {
        Physics {
            gravity: None,
            surface_tension: None,
            central: None,
            viscous_form: Default::default(),
            artificial_viscosity: default_alpha(),
            density_diffusion: default_delta(),
            free_surface_pressure: true,
            shifting: false,
        }
    }
}

/// The numerical method.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Method {
    /// Scheme for the pressure gradient and the curvature.
    #[serde(default)]
    pub scheme: Scheme,
    /// Kernel.
    #[serde(default)]
    pub kernel: Kernel,
    /// h/Δx (default 1.3).
    #[serde(default = "default_h_factor")]
    pub h_factor: f64,
    /// Split supports at declared interfaces (none in these scenes; default false).
    #[serde(default)]
    pub split: bool,
    /// Particle spacing Δx, m.
    pub spacing: f64,
}

fn default_h_factor() -> f64 {
    1.3
}

/// Time integration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Time {
    /// End time, s.
    pub end: f64,
    /// Acoustic CFL factor: dt ≤ cfl · h/(c0 + |v|max). Default 0.25.
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    /// Viscous factor: dt ≤ viscous · h²/ν. Default 0.125.
    #[serde(default = "default_viscous")]
    pub viscous: f64,
    /// Surface-tension factor: dt ≤ factor · √(ρ0 h³/(2πσ)). Default 0.25.
    #[serde(default = "default_cfl")]
    pub surface_tension: f64,
    /// Body-force factor: dt ≤ factor · √(h/|a|max). Default 0.25.
    #[serde(default = "default_cfl")]
    pub body_force: f64,
    /// A fixed time step, s, instead of the stability limits (for probing stability at
    /// the extremes; a run whose fixed step exceeds a limit is told so when it diverges).
    #[serde(default)]
    pub fixed_dt: Option<f64>,
    /// The time integrator. Default `verlet`.
    #[serde(default)]
    pub integrator: Integrator,
}

/// How a step advances positions, velocities and densities (see
/// [`crate::simulation::Simulation::step`]).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum, Default,
)]
#[serde(rename_all = "snake_case")]
#[value(rename_all = "snake_case")]
pub enum Integrator {
    /// Velocity Verlet with the density advanced like a position, by the rate at the
    /// half-step velocity: symplectic for the acoustic coupling of density and velocity,
    /// so no acoustic mode grows for ω dt < 2. One continuity pass per step more than
    /// `predictor_corrector`.
    #[default]
    Verlet,
    /// Velocity Verlet for positions, with the density advanced by the trapezoidal rule
    /// from a predicted state: one pair sweep per step, but acoustic modes grow by a factor
    /// 1 + O((ω dt)⁴) per step unless dissipation holds them down.
    PredictorCorrector,
}

impl std::fmt::Display for Integrator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Integrator::PredictorCorrector => "predictor_corrector",
            Integrator::Verlet => "verlet",
        })
    }
}

fn default_cfl() -> f64 {
    0.25
}
fn default_viscous() -> f64 {
    0.125
}

/// Output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// Simulated time between frames, s.
    pub frame_interval: f64,
}

/// What the scene is validated against.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ValidationKind {
    /// Martin & Moyce (1952) collapse of a water column; the first fluid block is the column.
    DamBreak,
    /// A drop relaxing to a circle: curvature 1/R and Laplace pressure σ/R.
    StaticDroplet,
    /// A perturbed circular drop: mode-n frequency and decay (Lamb 1932, 2D).
    OscillatingDroplet,
    /// A drop in a strain flow stays an ellipse whose semi-axes follow an ordinary
    /// differential equation (Monaghan 1994).
    EllipticalDrop,
    /// The elliptical drop in a central force field: it oscillates between a circle and an
    /// ellipse (Monaghan & Rafiee 2013; Antuono et al. 2015).
    CentralDrop,
    /// Water at rest in a tank: p = ρ0 g (H − y) (Adami, Hu & Adams 2012).
    HydrostaticTank,
    /// The Taylor–Green vortex in a periodic box: its exact decaying flow.
    TaylorGreen,
    /// Plane Poiseuille start-up between no-slip plates (Morris, Fox & Zhu 1997).
    Poiseuille,
    /// Plane Couette start-up, the top plate sliding (Morris, Fox & Zhu 1997).
    Couette,
}

/// The case file as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Name of the case.
    pub name: String,
    /// A line about it.
    #[serde(default)]
    pub description: String,
    /// Fluid blocks and shapes.
    pub fluid: Vec<FluidShape>,
    /// The tank, if any.
    #[serde(default)]
    pub walls: Option<Walls>,
    /// A periodic box, if any.
    #[serde(default)]
    pub domain: Option<Domain>,
    /// The fluid's properties.
    pub material: Material,
    /// The physics terms.
    #[serde(default)]
    pub physics: Physics,
    /// How the fluid moves at t = 0 (default: at rest).
    #[serde(default)]
    pub initial: Option<Initial>,
    /// The method.
    pub method: Method,
    /// Time integration.
    pub time: Time,
    /// Output.
    pub output: Output,
    /// What to validate against, if anything.
    #[serde(default)]
    pub validation: Option<ValidationKind>,
}

/// A validated scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The file's content, validated.
    pub file: SceneFile,
    /// Where it came from.
    pub source: Source,
}

/// The fewest spacings a periodic box may have along a periodic axis: twice the farthest
/// reach of a neighbour search, (3 + skin 0.45) h at the largest h/Δx (3), so that a
/// particle never meets its own image or a neighbour twice.
pub const PERIODIC_SPACINGS: f64 = 2.0 * 3.45 * 3.0;

/// The case files built into the binary: name and TOML text.
pub const BUILTIN: [(&str, &str); 9] = [
    ("dam_break", include_str!("../../../cases/dam_break.toml")),
    (
        "square_droplet",
        include_str!("../../../cases/square_droplet.toml"),
    ),
    (
        "oscillating_droplet",
        include_str!("../../../cases/oscillating_droplet.toml"),
    ),
    (
        "elliptical_drop",
        include_str!("../../../cases/elliptical_drop.toml"),
    ),
    (
        "central_drop",
        include_str!("../../../cases/central_drop.toml"),
    ),
    (
        "hydrostatic_tank",
        include_str!("../../../cases/hydrostatic_tank.toml"),
    ),
    (
        "taylor_green",
        include_str!("../../../cases/taylor_green.toml"),
    ),
    ("poiseuille", include_str!("../../../cases/poiseuille.toml")),
    ("couette", include_str!("../../../cases/couette.toml")),
];

impl Scene {
    /// Load a case file and check its own fields (the settings and the case it starts
    /// are checked by [`crate::load`], which knows them).
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let source = Source::File(path.to_path_buf());
        let text = std::fs::read_to_string(path).map_err(|err| SceneError::Read {
            source_name: source.clone(),
            err,
        })?;
        Scene::parse(&text, source)
    }

    /// A built-in case by name (see [`BUILTIN`]).
    pub fn builtin(name: &str) -> Option<Scene> {
        BUILTIN.iter().find(|(n, _)| *n == name).map(|(n, text)| {
            Scene::parse(text, Source::Builtin(n)).expect("built-in cases are valid")
        })
    }

    /// Parse TOML text and check its own fields (see [`Scene::load`]).
    pub fn parse(text: &str, source: Source) -> Result<Scene, SceneError> {
        let file: SceneFile = toml::from_str(text).map_err(|e| SceneError::Parse {
            source_name: source.clone(),
            message: e.to_string().trim_end().replace('\n', " "),
        })?;
        let scene = Scene { file, source };
        scene.validate()?;
        Ok(scene)
    }

    /// The error of a field of this scene's file: the source, the field, the problem.
    pub fn invalid(&self, field: &str, problem: impl Into<String>) -> SceneError {
        SceneError::Invalid {
            source_name: self.source.clone(),
            field: field.to_string(),
            problem: problem.into(),
        }
    }

    fn positive(&self, field: &str, v: f64) -> Result<(), SceneError> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(self.invalid(
                field,
                format!("{v} is not allowed; it must be a positive, finite number"),
            ))
        }
    }

    fn non_negative(&self, field: &str, v: f64) -> Result<(), SceneError> {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(self.invalid(
                field,
                format!("{v} is not allowed; it must be a finite number ≥ 0"),
            ))
        }
    }

    fn finite2(&self, field: &str, v: [f64; 2]) -> Result<(), SceneError> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(self.invalid(
                field,
                format!("{v:?} is not allowed; both coordinates must be finite"),
            ))
        }
    }

    /// Check every field's range and the geometry's consistency. The fields that are
    /// [`crate::settings::Settings`] (scheme, spacing, h/Δx, CFL, α, δ, …) are checked by
    /// [`crate::settings::Settings::check`], as every override of them is.
    pub fn validate(&self) -> Result<(), SceneError> {
        let f = &self.file;
        if f.fluid.is_empty() {
            return Err(self.invalid("fluid", "no fluid: give at least one [[fluid]] block"));
        }
        self.check_shapes()?;
        if let Some(w) = &f.walls {
            self.finite2("walls.min", w.min)?;
            self.finite2("walls.max", w.max)?;
            // a tank is open at the top
            self.fluid_within("walls", "tank", (w.min, w.max), w.has(Side::Top))?;
            self.check_moving(w)?;
        }
        if let Some(d) = &f.domain {
            self.check_domain(d)?;
        }
        self.check_material()?;
        let p = &f.physics;
        if let Some(g) = p.gravity {
            self.finite2("physics.gravity", g)?;
        }
        if let Some(s) = p.surface_tension {
            self.positive("physics.surface_tension", s)?;
        }
        if let Some(c) = &p.central {
            self.positive("physics.central.omega", c.omega)?;
            self.finite2("physics.central.centre", c.centre)?;
        }
        self.check_initial()?;
        self.check_time()
    }

    /// The fluid blocks' own fields.
    fn check_shapes(&self) -> Result<(), SceneError> {
        for (k, shape) in self.file.fluid.iter().enumerate() {
            match shape {
                FluidShape::Rectangle {
                    min, max, perturb, ..
                } => {
                    self.finite2(&format!("fluid[{k}].min"), *min)?;
                    self.finite2(&format!("fluid[{k}].max"), *max)?;
                    if !(perturb.is_finite() && (0.0..0.5).contains(perturb)) {
                        return Err(self.invalid(
                            &format!("fluid[{k}].perturb"),
                            format!(
                                "{perturb} is not allowed; use 0 ≤ perturb < 0.5 (a fraction of Δx)"
                            ),
                        ));
                    }
                }
                FluidShape::Circle {
                    centre,
                    radius,
                    amplitude,
                    mode,
                } => {
                    self.finite2(&format!("fluid[{k}].centre"), *centre)?;
                    self.positive(&format!("fluid[{k}].radius"), *radius)?;
                    if !(amplitude.is_finite() && amplitude.abs() < 0.5) {
                        return Err(self.invalid(
                            &format!("fluid[{k}].amplitude"),
                            format!("{amplitude} is not allowed; use |amplitude| < 0.5"),
                        ));
                    }
                    if *mode < 1 || *mode > 32 {
                        return Err(self.invalid(
                            &format!("fluid[{k}].mode"),
                            format!("{mode} is not allowed; use 1 to 32"),
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// The material's fields (a background pressure only in a box periodic both ways).
    fn check_material(&self) -> Result<(), SceneError> {
        let f = &self.file;
        let m = &f.material;
        self.positive("material.density", m.density)?;
        self.non_negative("material.viscosity", m.viscosity)?;
        if let Some(c) = m.sound_speed {
            self.positive("material.sound_speed", c)?;
        }
        self.non_negative("material.background_pressure", m.background_pressure)?;
        let closed = f
            .domain
            .as_ref()
            .is_some_and(|d| d.periodic == [true, true]);
        if m.background_pressure > 0.0 && !closed {
            return Err(self.invalid(
                "material.background_pressure",
                "a background pressure needs a box periodic along both axes ([domain] periodic = [true, true]): a free surface holds p = 0",
            ));
        }
        Ok(())
    }

    /// The initial flow's fields and the scene it needs.
    fn check_initial(&self) -> Result<(), SceneError> {
        let f = &self.file;
        match &f.initial {
            None => {}
            Some(Initial::Strain { rate, centre }) => {
                if !rate.is_finite() {
                    return Err(self.invalid(
                        "initial.rate",
                        format!("{rate} is not allowed; it must be a finite number"),
                    ));
                }
                self.finite2("initial.centre", *centre)?;
                if !matches!(f.fluid.as_slice(), [FluidShape::Circle { amplitude, .. }] if *amplitude == 0.0)
                {
                    return Err(self.invalid(
                        "initial",
                        "a strain flow starts a circular drop: give one [[fluid]] circle without amplitude",
                    ));
                }
            }
            Some(Initial::TaylorGreen { speed }) => {
                self.positive("initial.speed", *speed)?;
                let square = f.domain.as_ref().is_some_and(|d| {
                    d.periodic == [true, true]
                        && ((d.max[0] - d.min[0]) - (d.max[1] - d.min[1])).abs()
                            <= 1e-12 * (d.max[0] - d.min[0])
                });
                if !square {
                    return Err(self.invalid(
                        "initial",
                        "the Taylor–Green vortex needs a square [domain] periodic along both axes",
                    ));
                }
            }
        }
        Ok(())
    }

    /// The time step's factors.
    fn check_time(&self) -> Result<(), SceneError> {
        let f = &self.file;
        let t = &f.time;
        for (name, v) in [
            ("time.viscous", t.viscous),
            ("time.surface_tension", t.surface_tension),
            ("time.body_force", t.body_force),
        ] {
            self.positive(name, v)?;
            if v > 1.0 {
                return Err(self.invalid(
                    name,
                    format!("{v} is not allowed; a stability factor must be in (0, 1]"),
                ));
            }
        }
        if let Some(dt) = t.fixed_dt {
            self.positive("time.fixed_dt", dt)?;
        }
        Ok(())
    }

    /// The walls' moving sides: sides with walls, each once, moving along themselves.
    fn check_moving(&self, w: &Walls) -> Result<(), SceneError> {
        for (k, m) in w.moving.iter().enumerate() {
            let field = format!("walls.moving[{k}]");
            self.finite2(&format!("{field}.velocity"), m.velocity)?;
            if !w.has(m.side) {
                return Err(self.invalid(
                    &field,
                    format!(
                        "the side {:?} has no wall (walls.sides = {:?})",
                        m.side, w.sides
                    ),
                ));
            }
            if w.moving[..k].iter().any(|o| o.side == m.side) {
                return Err(self.invalid(&field, format!("the side {:?} moves twice", m.side)));
            }
            let normal = match m.side {
                Side::Left | Side::Right => m.velocity[0],
                Side::Bottom | Side::Top => m.velocity[1],
            };
            if normal != 0.0 {
                return Err(self.invalid(
                    &format!("{field}.velocity"),
                    format!(
                        "{:?} crosses its side: a wall slides along itself only (its component across the side must be 0)",
                        m.velocity
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The periodic box's own fields: finite corners, a positive size, a periodic axis at
    /// least, walls only as a channel along a periodic axis, the fluid inside it.
    fn check_domain(&self, d: &Domain) -> Result<(), SceneError> {
        self.finite2("domain.min", d.min)?;
        self.finite2("domain.max", d.max)?;
        if !(d.max[0] > d.min[0] && d.max[1] > d.min[1]) {
            return Err(self.invalid(
                "domain.max",
                format!(
                    "{:?} must lie above and right of domain.min {:?}",
                    d.max, d.min
                ),
            ));
        }
        if !d.periodic.iter().any(|p| *p) {
            return Err(self.invalid(
                "domain.periodic",
                "no axis is periodic; give periodic = [true, false], [false, true] or [true, true] (or remove [domain])",
            ));
        }
        if let Some(w) = &self.file.walls {
            self.check_channel(d, w)?;
        }
        self.fluid_within("domain", "box", (d.min, d.max), true)
    }

    /// Walls in a periodic box: a channel, its walls on the sides across the periodic
    /// axis only, running the box's whole length along it.
    fn check_channel(&self, d: &Domain, w: &Walls) -> Result<(), SceneError> {
        for (k, across) in [
            (0, [Side::Left, Side::Right]),
            (1, [Side::Bottom, Side::Top]),
        ] {
            if !d.periodic[k] {
                continue;
            }
            let axis = ["x", "y"][k];
            if across.iter().any(|s| w.has(*s)) {
                return Err(self.invalid(
                    "walls.sides",
                    format!(
                        "the box is periodic along {axis}: walls go only on the sides along it (a channel), not across it"
                    ),
                ));
            }
            let eps = 1e-9 * (d.max[k] - d.min[k]);
            if (w.min[k] - d.min[k]).abs() > eps || (w.max[k] - d.max[k]).abs() > eps {
                return Err(self.invalid(
                    "walls",
                    format!(
                        "along the periodic {axis} axis the walls must run the box's length: walls.min/max[{k}] = {}/{} against domain {}/{}",
                        w.min[k], w.max[k], d.min[k], d.max[k]
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Does the fluid lie within `min`–`max` (its top too with `top`)? Else the error of
    /// `field`, naming the `what` it reaches out of.
    fn fluid_within(
        &self,
        field: &str,
        what: &str,
        (min, max): ([f64; 2], [f64; 2]),
        top: bool,
    ) -> Result<(), SceneError> {
        let (lo, hi) = self.fluid_bounds();
        let eps = 1e-9 * (max[0] - min[0]).abs().max((max[1] - min[1]).abs());
        let above = top && hi.y > max[1] + eps;
        if lo.x < min[0] - eps || lo.y < min[1] - eps || hi.x > max[0] + eps || above {
            return Err(self.invalid(
                field,
                format!(
                    "the fluid ({:?}–{:?}) reaches outside the {what} ({min:?}–{max:?})",
                    [lo.x, lo.y],
                    [hi.x, hi.y],
                ),
            ));
        }
        Ok(())
    }

    /// The space the particles live in: open, or the periodic box of `[domain]`.
    pub fn space(&self) -> crate::space::Space {
        let mut s = crate::space::Space::OPEN;
        if let Some(d) = &self.file.domain {
            for k in 0..2 {
                if d.periodic[k] {
                    s.period[k] = Some(crate::space::Period {
                        low: d.min[k],
                        length: d.max[k] - d.min[k],
                    });
                }
            }
        }
        s
    }

    /// Along each periodic axis, does the fluid tile the box at spacing `dx`? One
    /// rectangle must span the box along that axis with a whole number of spacings, and
    /// the box must hold at least [`PERIODIC_SPACINGS`] of them, so that no kernel support
    /// (3h at the largest h/Δx, with the neighbour lists' skin) reaches a particle's own
    /// image.
    fn check_period(&self, dx: f64) -> Result<(), (Option<String>, String)> {
        let Some(d) = &self.file.domain else {
            return Ok(());
        };
        for k in (0..2).filter(|&k| d.periodic[k]) {
            let axis = ["x", "y"][k];
            let length = d.max[k] - d.min[k];
            let cells = length / dx;
            if cells < PERIODIC_SPACINGS {
                return Err((
                    Some("domain.max".into()),
                    format!(
                        "the periodic box is {cells:.1} spacings along {axis}: at least {PERIODIC_SPACINGS:.1} are needed so that no support reaches a particle's own image; use a spacing of at most {:.4e} m",
                        length / PERIODIC_SPACINGS
                    ),
                ));
            }
            if (cells - cells.round()).abs() > 1e-6 * cells {
                return Err((
                    None,
                    format!(
                        "the periodic box's {length} m along {axis} is not a whole number of spacings ({cells:.4}): the fluid would not tile it"
                    ),
                ));
            }
            let spans = self.file.fluid.iter().any(|s| match s {
                FluidShape::Rectangle { min, max, .. } => {
                    (min[k] - d.min[k]).abs() <= 1e-9 * length
                        && (max[k] - d.max[k]).abs() <= 1e-9 * length
                }
                FluidShape::Circle { .. } => false,
            });
            if !spans {
                return Err((
                    Some("fluid".into()),
                    format!(
                        "along the periodic {axis} axis the fluid must tile the box: give a rectangle from domain.min to domain.max along {axis}"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Is `dx` a spacing this scene's geometry allows? Each fluid block at least one
    /// spacing across, the tank at least two, and at most 5,000,000 particles. The error
    /// names the case-file field at fault when it is not `method.spacing`.
    pub fn check_spacing(&self, dx: f64) -> Result<(), (Option<String>, String)> {
        for (k, shape) in self.file.fluid.iter().enumerate() {
            match shape {
                FluidShape::Rectangle { min, max, .. } => {
                    if !(max[0] - min[0] >= dx && max[1] - min[1] >= dx) {
                        return Err((
                            Some(format!("fluid[{k}].max")),
                            format!(
                                "the rectangle {min:?}–{max:?} must be at least one spacing ({dx}) wide and high"
                            ),
                        ));
                    }
                }
                FluidShape::Circle { radius, .. } => {
                    if *radius < dx {
                        return Err((
                            Some(format!("fluid[{k}].radius")),
                            format!("{radius} is smaller than the spacing {dx}"),
                        ));
                    }
                }
            }
        }
        if let Some(w) = &self.file.walls
            && !(w.max[0] - w.min[0] >= 2.0 * dx && w.max[1] - w.min[1] >= 2.0 * dx)
        {
            return Err((
                Some("walls.max".into()),
                format!("the tank must be at least two spacings ({dx}) wide and high"),
            ));
        }
        self.check_period(dx)?;
        let n = self.estimated_particles(dx);
        if n > 5_000_000 {
            return Err((
                None,
                format!(
                    "{dx} gives about {n} particles; the limit is 5,000,000 — use a larger spacing"
                ),
            ));
        }
        Ok(())
    }

    /// Bounding box of the fluid.
    pub fn fluid_bounds(&self) -> (Vector2<f64>, Vector2<f64>) {
        let mut lo = Vector2::repeat(f64::INFINITY);
        let mut hi = Vector2::repeat(f64::NEG_INFINITY);
        for s in &self.file.fluid {
            let (a, b) = match s {
                FluidShape::Rectangle { min, max, .. } => {
                    (Vector2::from(*min), Vector2::from(*max))
                }
                FluidShape::Circle {
                    centre,
                    radius,
                    amplitude,
                    ..
                } => {
                    let r = radius * (1.0 + amplitude.abs());
                    let c = Vector2::from(*centre);
                    (c.add_scalar(-r), c.add_scalar(r))
                }
            };
            lo = lo.inf(&a);
            hi = hi.sup(&b);
        }
        (lo, hi)
    }

    fn estimated_particles(&self, dx: f64) -> usize {
        let mut area = 0.0;
        for s in &self.file.fluid {
            area += match s {
                FluidShape::Rectangle { min, max, .. } => (max[0] - min[0]) * (max[1] - min[1]),
                FluidShape::Circle { radius, .. } => std::f64::consts::PI * radius * radius,
            };
        }
        if let Some(w) = &self.file.walls {
            area += 2.0 * 3.0 * dx * (w.max[0] - w.min[0] + 2.0 * (w.max[1] - w.min[1]));
        }
        (area / (dx * dx)).min(1e12) as usize
    }

    /// The fastest speed the scene is expected to reach: √(2 g H) for a column of height
    /// H under gravity; for surface tension, the Laplace-pressure speed √(σ/(ρ0 R)) with
    /// R the smallest radius of curvature the fluid has at start (half the smallest side
    /// of a rectangle, or the radius of a circle, divided by (1 + 4n²·amplitude) for a
    /// perturbed one, which bounds its curvature); in a central force field Ω times the
    /// fluid's farthest reach from the centre; for a fluid set moving, its initial
    /// flow's largest speed ([`Initial::speed`]).
    pub fn expected_speed(&self) -> f64 {
        let f = &self.file;
        let mut u: f64 = 0.0;
        if let Some(g) = f.physics.gravity {
            let (lo, hi) = self.fluid_bounds();
            let gm = Vector2::from(g).norm();
            u = u.max((2.0 * gm * (hi.y - lo.y)).sqrt());
        }
        if let Some(sigma) = f.physics.surface_tension {
            let r = self.min_radius_of_curvature();
            u = u.max((sigma / (f.material.density * r)).sqrt());
        }
        let (lo, hi) = self.fluid_bounds();
        let reach = |c: [f64; 2]| {
            let c = Vector2::from(c);
            (lo - c).abs().sup(&(hi - c).abs()).norm()
        };
        if let Some(c) = &f.physics.central {
            // a fluid released at rest in the well reaches Ω r at the centre
            u = u.max(c.omega * reach(c.centre));
        }
        if let Some(flow) = &f.initial {
            let centre = match flow {
                Initial::Strain { centre, .. } => *centre,
                Initial::TaylorGreen { .. } => [lo.x, lo.y],
            };
            u = u.max(flow.speed(reach(centre)));
        }
        u
    }

    fn min_radius_of_curvature(&self) -> f64 {
        let mut r = f64::INFINITY;
        for s in &self.file.fluid {
            r = r.min(match s {
                FluidShape::Rectangle { min, max, .. } => {
                    0.5 * (max[0] - min[0]).min(max[1] - min[1])
                }
                FluidShape::Circle {
                    radius,
                    amplitude,
                    mode,
                    ..
                } => radius / (1.0 + (*mode as f64).powi(2) * amplitude.abs()),
            });
        }
        r
    }

    /// c0: the given one, or 10 × [`Scene::expected_speed`] so that density varies by
    /// about 1% (Mach 0.1), and never below 1e-6 m/s.
    pub fn sound_speed(&self) -> f64 {
        self.file
            .material
            .sound_speed
            .unwrap_or_else(|| (10.0 * self.expected_speed()).max(1e-6))
    }

    /// The initial flow's velocity and pressure at x ([`Initial`]; None: at rest).
    pub fn initial_flow(&self, x: Vector2<f64>) -> Option<(Vector2<f64>, f64)> {
        let f = &self.file;
        match f.initial.as_ref()? {
            Initial::Strain { rate, centre } => {
                let r = x - Vector2::from(*centre);
                let omega2 = f.physics.central.as_ref().map_or(0.0, |c| c.omega.powi(2));
                let big_r = self.equivalent_radius();
                let p = 0.5
                    * f.material.density
                    * (rate * rate + omega2)
                    * (big_r * big_r - r.norm_squared());
                Some((Vector2::new(-rate * r.x, rate * r.y), p))
            }
            Initial::TaylorGreen { speed } => {
                let d = f.domain.as_ref()?;
                let k = 2.0 * std::f64::consts::PI / (d.max[0] - d.min[0]);
                let (a, b) = (k * (x.x - d.min[0]), k * (x.y - d.min[1]));
                let u = Vector2::new(-speed * a.cos() * b.sin(), speed * a.sin() * b.cos());
                let p = -0.25
                    * f.material.density
                    * speed
                    * speed
                    * ((2.0 * a).cos() + (2.0 * b).cos());
                Some((u, p))
            }
        }
    }

    /// The equivalent radius of the fluid, √(A/π), for droplet validations.
    pub fn equivalent_radius(&self) -> f64 {
        let mut area = 0.0;
        for s in &self.file.fluid {
            area += match s {
                FluidShape::Rectangle { min, max, .. } => (max[0] - min[0]) * (max[1] - min[1]),
                FluidShape::Circle {
                    radius, amplitude, ..
                } => std::f64::consts::PI * radius * radius * (1.0 + 0.5 * amplitude * amplitude),
            };
        }
        (area / std::f64::consts::PI).sqrt()
    }
}

#[cfg(test)]
mod tests;
