//! Settings: every parameter a user may change while a run goes on, in one place.
//!
//! A [`Settings`] is plain data, derived from a [`Scene`] ([`Settings::of_scene`]) and
//! changed one [`Change`] at a time ([`Settings::set`]), which validates the new value
//! against the scene. The case file, the command line's overrides and the live panel all
//! go through [`Settings::set`], so they refuse the same values with the same words.
//! Nothing else keeps a copy of these parameters: the engine reads them from here.
//!
//! Each parameter is described once in [`KEYS`] — its name, label, unit, case-file field,
//! command-line flag, widget and whether it applies *live* (from the next step on) or
//! needs a *rebuild* (a reset: the spacing lays out new particles). A panel builds its
//! controls from that list.

use crate::kernel::Kernel;
use crate::physics::walls::WallModel;
use crate::scene::{Integrator, Scene};
use crate::scheme::{Approximation, Scheme};
use serde::Serialize;

/// When a changed setting takes effect.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Applies {
    /// At the next step, without a restart.
    Live,
    /// At the next reset (the particles are laid out anew).
    Rebuild,
}

/// The control a panel shows for a setting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Widget {
    /// One of these names.
    Choice(&'static [&'static str]),
    /// On or off.
    Toggle,
    /// A number in [min, max] (a slider's range; `log`: on a logarithmic scale).
    Number {
        /// Smallest value the control offers.
        min: f64,
        /// Largest value the control offers.
        max: f64,
        /// Logarithmic scale.
        log: bool,
    },
}

/// A setting.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Key {
    /// The approximation scheme.
    Scheme,
    /// The kernel.
    Kernel,
    /// Support split at declared interfaces.
    Split,
    /// h/Δx.
    HFactor,
    /// Particle spacing Δx.
    Spacing,
    /// Acoustic CFL factor.
    Cfl,
    /// Time integrator.
    Integrator,
    /// Monaghan's artificial-viscosity α.
    ArtificialViscosity,
    /// δ-SPH's δ.
    DensityDiffusion,
    /// Surface tension on or off (σ from the case).
    SurfaceTension,
    /// What the walls do to the viscous terms (free-slip, no-slip).
    Walls,
    /// Particle shifting on or off.
    Shifting,
    /// Simulated time between frames.
    FrameInterval,
    /// End time.
    End,
    /// Time the pairwise terms one by one.
    SplitTerms,
    /// Compute the surface curvature as a diagnostic.
    Curvature,
    /// Run the pair passes on the CPU's vector lanes.
    Simd,
}

/// What [`KEYS`] says of a setting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeyInfo {
    /// The setting.
    pub key: Key,
    /// Its name in events and summaries (snake case).
    pub name: &'static str,
    /// Its label on a panel.
    pub label: &'static str,
    /// Its unit ("" for none).
    pub unit: &'static str,
    /// Its field in a case file.
    pub field: &'static str,
    /// Its command-line flag.
    pub flag: &'static str,
    /// When a change takes effect.
    pub applies: Applies,
    /// The control for it.
    pub widget: Widget,
    /// One line of help.
    pub help: &'static str,
}

const SCHEMES: &[&str] = &["sph", "dsph", "fpm", "kgf"];
const KERNELS: &[&str] = &["cubic_spline", "quintic_spline", "gaussian", "wendland_c2"];
const INTEGRATORS: &[&str] = &["verlet", "predictor_corrector"];
const WALL_MODELS: &[&str] = &["free_slip", "no_slip", "dynamic"];

/// Every setting, in the order a panel lists them.
pub const KEYS: [KeyInfo; 17] = [
    KeyInfo {
        key: Key::Scheme,
        name: "scheme",
        label: "scheme",
        unit: "",
        field: "method.scheme",
        flag: "--scheme",
        applies: Applies::Live,
        widget: Widget::Choice(SCHEMES),
        help: "the particle approximation of the pressure gradient and the curvature",
    },
    KeyInfo {
        key: Key::Kernel,
        name: "kernel",
        label: "kernel",
        unit: "",
        field: "method.kernel",
        flag: "--kernel",
        applies: Applies::Live,
        widget: Widget::Choice(KERNELS),
        help: "the smoothing kernel",
    },
    KeyInfo {
        key: Key::Split,
        name: "split",
        label: "support split",
        unit: "",
        field: "method.split",
        flag: "--split",
        applies: Applies::Live,
        widget: Widget::Toggle,
        help: "cut the supports at declared interfaces",
    },
    KeyInfo {
        key: Key::HFactor,
        name: "h_factor",
        label: "h/Δx",
        unit: "",
        field: "method.h_factor",
        flag: "--h-factor",
        applies: Applies::Live,
        widget: Widget::Number {
            min: H_FACTOR.0,
            max: H_FACTOR.1,
            log: false,
        },
        help: "smoothing length over spacing (live within the walls' layers, else at a reset)",
    },
    KeyInfo {
        key: Key::Spacing,
        name: "spacing",
        label: "spacing Δx",
        unit: "m",
        field: "method.spacing",
        flag: "--spacing",
        applies: Applies::Rebuild,
        widget: Widget::Number {
            min: 0.0,
            max: f64::INFINITY,
            log: true,
        },
        help: "particle spacing: a new layout, applied at a reset",
    },
    KeyInfo {
        key: Key::Cfl,
        name: "cfl",
        label: "CFL",
        unit: "",
        field: "time.cfl",
        flag: "--cfl",
        applies: Applies::Live,
        widget: Widget::Number {
            min: 0.05,
            max: 1.0,
            log: false,
        },
        help: "acoustic time-step factor: dt ≤ cfl·h/(c0 + |v|max)",
    },
    KeyInfo {
        key: Key::Integrator,
        name: "integrator",
        label: "integrator",
        unit: "",
        field: "time.integrator",
        flag: "--integrator",
        applies: Applies::Live,
        widget: Widget::Choice(INTEGRATORS),
        help: "time integration",
    },
    KeyInfo {
        key: Key::ArtificialViscosity,
        name: "artificial_viscosity",
        label: "artificial viscosity α",
        unit: "",
        field: "physics.artificial_viscosity",
        flag: "--alpha",
        applies: Applies::Live,
        widget: Widget::Number {
            min: 0.0,
            max: 0.5,
            log: false,
        },
        help: "Monaghan's artificial viscosity (0: off)",
    },
    KeyInfo {
        key: Key::DensityDiffusion,
        name: "density_diffusion",
        label: "δ-SPH δ",
        unit: "",
        field: "physics.density_diffusion",
        flag: "--delta",
        applies: Applies::Live,
        widget: Widget::Number {
            min: 0.0,
            max: 0.5,
            log: false,
        },
        help: "density diffusion (0: off)",
    },
    KeyInfo {
        key: Key::SurfaceTension,
        name: "surface_tension",
        label: "surface tension",
        unit: "",
        field: "physics.surface_tension",
        flag: "--surface-tension",
        applies: Applies::Live,
        widget: Widget::Toggle,
        help: "the case's surface tension on or off",
    },
    KeyInfo {
        key: Key::Walls,
        name: "walls",
        label: "walls",
        unit: "",
        field: "walls.model",
        flag: "--walls",
        applies: Applies::Live,
        widget: Widget::Choice(WALL_MODELS),
        help: "the wall model: free_slip or no_slip (Adami et al. 2012's extrapolated pressure), or dynamic (Crespo et al. 2007's boundary particles)",
    },
    KeyInfo {
        key: Key::Shifting,
        name: "shifting",
        label: "particle shifting",
        unit: "",
        field: "physics.shifting",
        flag: "--shifting",
        applies: Applies::Live,
        widget: Widget::Toggle,
        help: "shift the particles along the concentration gradient after each step (Lind et al. 2012; δ⁺-SPH's form)",
    },
    KeyInfo {
        key: Key::FrameInterval,
        name: "frame_interval",
        label: "frame interval",
        unit: "s",
        field: "output.frame_interval",
        flag: "--frame-interval",
        applies: Applies::Live,
        widget: Widget::Number {
            min: 0.0,
            max: f64::INFINITY,
            log: true,
        },
        help: "simulated time between recorded frames",
    },
    KeyInfo {
        key: Key::End,
        name: "end",
        label: "end time",
        unit: "s",
        field: "time.end",
        flag: "--until",
        applies: Applies::Live,
        widget: Widget::Number {
            min: 0.0,
            max: f64::INFINITY,
            log: true,
        },
        help: "the run stops here",
    },
    KeyInfo {
        key: Key::SplitTerms,
        name: "split_terms",
        label: "time terms one by one",
        unit: "",
        field: "",
        flag: "--split-terms",
        applies: Applies::Live,
        widget: Widget::Toggle,
        help: "separate pair passes per term, for per-term timing (slower)",
    },
    KeyInfo {
        key: Key::Curvature,
        name: "curvature",
        label: "curvature diagnostic",
        unit: "",
        field: "",
        flag: "--curvature",
        applies: Applies::Live,
        widget: Widget::Toggle,
        help: "compute the surface curvature at frames even without surface tension",
    },
    KeyInfo {
        key: Key::Simd,
        name: "simd",
        label: "vector lanes (SIMD)",
        unit: "",
        field: "",
        flag: "--simd",
        applies: Applies::Live,
        widget: Widget::Toggle,
        help: "the pair passes on the CPU's vector instructions (off: the plain path; the same bits)",
    },
];

/// The allowed range of h/Δx.
pub const H_FACTOR: (f64, f64) = (0.8, 3.0);

impl Key {
    /// What [`KEYS`] says of this key.
    pub fn info(self) -> &'static KeyInfo {
        KEYS.iter()
            .find(|k| k.key == self)
            .expect("every key is in KEYS")
    }
}

impl std::fmt::Display for Key {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.info().name)
    }
}

/// One setting's new value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Change {
    /// [`Key::Scheme`].
    Scheme(Scheme),
    /// [`Key::Kernel`].
    Kernel(Kernel),
    /// [`Key::Split`].
    Split(bool),
    /// [`Key::HFactor`].
    HFactor(f64),
    /// [`Key::Spacing`], m.
    Spacing(f64),
    /// [`Key::Cfl`].
    Cfl(f64),
    /// [`Key::Integrator`].
    Integrator(Integrator),
    /// [`Key::ArtificialViscosity`].
    ArtificialViscosity(f64),
    /// [`Key::DensityDiffusion`].
    DensityDiffusion(f64),
    /// [`Key::SurfaceTension`].
    SurfaceTension(bool),
    /// [`Key::Walls`].
    Walls(WallModel),
    /// [`Key::Shifting`].
    Shifting(bool),
    /// [`Key::FrameInterval`], s.
    FrameInterval(f64),
    /// [`Key::End`], s.
    End(f64),
    /// [`Key::SplitTerms`].
    SplitTerms(bool),
    /// [`Key::Curvature`].
    Curvature(bool),
    /// [`Key::Simd`].
    Simd(bool),
}

impl Change {
    /// The setting this changes.
    pub fn key(&self) -> Key {
        match self {
            Change::Scheme(_) => Key::Scheme,
            Change::Kernel(_) => Key::Kernel,
            Change::Split(_) => Key::Split,
            Change::HFactor(_) => Key::HFactor,
            Change::Spacing(_) => Key::Spacing,
            Change::Cfl(_) => Key::Cfl,
            Change::Integrator(_) => Key::Integrator,
            Change::ArtificialViscosity(_) => Key::ArtificialViscosity,
            Change::DensityDiffusion(_) => Key::DensityDiffusion,
            Change::SurfaceTension(_) => Key::SurfaceTension,
            Change::Walls(_) => Key::Walls,
            Change::Shifting(_) => Key::Shifting,
            Change::FrameInterval(_) => Key::FrameInterval,
            Change::End(_) => Key::End,
            Change::SplitTerms(_) => Key::SplitTerms,
            Change::Curvature(_) => Key::Curvature,
            Change::Simd(_) => Key::Simd,
        }
    }

    /// The value as text (names for choices, `on`/`off` for toggles).
    pub fn value_text(&self) -> String {
        let onoff = |b: bool| if b { "on" } else { "off" }.to_string();
        match *self {
            Change::Scheme(s) => s.name().into(),
            Change::Kernel(k) => k.name().into(),
            Change::Integrator(i) => i.to_string(),
            Change::Walls(w) => w.name().into(),
            Change::Split(b)
            | Change::SurfaceTension(b)
            | Change::Shifting(b)
            | Change::SplitTerms(b)
            | Change::Curvature(b)
            | Change::Simd(b) => onoff(b),
            // the numeric settings
            _ => format!("{}", self.number().unwrap_or(f64::NAN)),
        }
    }

    /// The number this sets, for the numeric settings.
    pub fn number(&self) -> Option<f64> {
        match *self {
            Change::HFactor(v)
            | Change::Spacing(v)
            | Change::Cfl(v)
            | Change::ArtificialViscosity(v)
            | Change::DensityDiffusion(v)
            | Change::FrameInterval(v)
            | Change::End(v) => Some(v),
            _ => None,
        }
    }

    /// The same numeric setting with another value (None for the others).
    pub fn with_number(&self, v: f64) -> Option<Change> {
        Some(match self {
            Change::HFactor(_) => Change::HFactor(v),
            Change::Spacing(_) => Change::Spacing(v),
            Change::Cfl(_) => Change::Cfl(v),
            Change::ArtificialViscosity(_) => Change::ArtificialViscosity(v),
            Change::DensityDiffusion(_) => Change::DensityDiffusion(v),
            Change::FrameInterval(_) => Change::FrameInterval(v),
            Change::End(_) => Change::End(v),
            _ => return None,
        })
    }

    /// The same choice setting with the named value (None if the name is not allowed or
    /// the setting is not a choice).
    pub fn with_name(&self, name: &str) -> Option<Change> {
        Some(match self {
            Change::Scheme(_) => Change::Scheme(Scheme::from_name(name)?),
            Change::Kernel(_) => Change::Kernel(Kernel::from_name(name)?),
            Change::Integrator(_) => Change::Integrator(match name {
                "verlet" => Integrator::Verlet,
                "predictor_corrector" => Integrator::PredictorCorrector,
                _ => return None,
            }),
            Change::Walls(_) => Change::Walls(match name {
                "free_slip" => WallModel::FreeSlip,
                "no_slip" => WallModel::NoSlip,
                "dynamic" => WallModel::Dynamic,
                _ => return None,
            }),
            _ => return None,
        })
    }

    /// The same toggle with another state (None for the others).
    pub fn with_flag(&self, on: bool) -> Option<Change> {
        Some(match self {
            Change::Split(_) => Change::Split(on),
            Change::SurfaceTension(_) => Change::SurfaceTension(on),
            Change::Shifting(_) => Change::Shifting(on),
            Change::SplitTerms(_) => Change::SplitTerms(on),
            Change::Curvature(_) => Change::Curvature(on),
            Change::Simd(_) => Change::Simd(on),
            _ => return None,
        })
    }
}

impl std::fmt::Display for Change {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} = {}", self.key(), self.value_text())
    }
}

/// A value a setting does not allow.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{}: {problem}", key.info().label)]
pub struct SettingError {
    /// The setting.
    pub key: Key,
    /// The case-file field the problem is in, when it is not the setting's own (a
    /// spacing larger than a fluid block names the block).
    pub field: Option<String>,
    /// What is wrong and what is allowed.
    pub problem: String,
}

impl SettingError {
    fn new(key: Key, problem: impl Into<String>) -> Self {
        SettingError {
            key,
            field: None,
            problem: problem.into(),
        }
    }

    /// The case-file field to name.
    pub fn file_field(&self) -> String {
        self.field
            .clone()
            .unwrap_or_else(|| self.key.info().field.to_string())
    }

    /// The message with the command-line flag in front (`--spacing: …`).
    pub fn for_cli(&self) -> String {
        format!("{}: {}", self.key.info().flag, self.problem)
    }
}

/// Every live-changeable parameter of a run (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Settings {
    /// The approximation scheme.
    pub scheme: Scheme,
    /// The kernel.
    pub kernel: Kernel,
    /// Support split at declared interfaces.
    pub split: bool,
    /// h/Δx.
    pub h_factor: f64,
    /// Particle spacing Δx, m.
    pub spacing: f64,
    /// Acoustic CFL factor.
    pub cfl: f64,
    /// Time integrator.
    pub integrator: Integrator,
    /// Artificial-viscosity α (0: off).
    pub artificial_viscosity: f64,
    /// δ-SPH δ (0: off).
    pub density_diffusion: f64,
    /// Surface tension on (with the case's σ).
    pub surface_tension: bool,
    /// [`Key::Walls`] (the case's `walls.model`; free-slip without walls).
    pub walls: WallModel,
    /// [`Key::Shifting`].
    pub shifting: bool,
    /// Simulated time between frames, s.
    pub frame_interval: f64,
    /// End time, s.
    pub end: f64,
    /// Evaluate the pairwise terms one pass each (per-term timing).
    pub split_terms: bool,
    /// Compute the curvature at frames even without surface tension.
    pub curvature: bool,
    /// Run the pair passes on the CPU's vector lanes ([`crate::lanes::Backend::of`]).
    pub simd: bool,
}

impl Settings {
    /// The case's own settings (as its file gives them, validated with the scene).
    pub fn of_scene(scene: &Scene) -> Settings {
        let f = &scene.file;
        Settings {
            scheme: f.method.scheme,
            kernel: f.method.kernel,
            split: f.method.split,
            h_factor: f.method.h_factor,
            spacing: f.method.spacing,
            cfl: f.time.cfl,
            integrator: f.time.integrator,
            artificial_viscosity: f.physics.artificial_viscosity,
            density_diffusion: f.physics.density_diffusion,
            surface_tension: f.physics.surface_tension.is_some(),
            walls: f.walls.as_ref().map_or(WallModel::FreeSlip, |w| w.model),
            shifting: f.physics.shifting,
            frame_interval: f.output.frame_interval,
            end: f.time.end,
            split_terms: false,
            curvature: false,
            simd: true,
        }
    }

    /// The case's settings with `changes` applied in order, each validated.
    pub fn new(scene: &Scene, changes: &[Change]) -> Result<Settings, SettingError> {
        let mut s = Settings::of_scene(scene);
        for &c in changes {
            s.set(scene, c)?;
        }
        Ok(s)
    }

    /// The current value of a setting.
    pub fn get(&self, key: Key) -> Change {
        match key {
            Key::Scheme => Change::Scheme(self.scheme),
            Key::Kernel => Change::Kernel(self.kernel),
            Key::Split => Change::Split(self.split),
            Key::HFactor => Change::HFactor(self.h_factor),
            Key::Spacing => Change::Spacing(self.spacing),
            Key::Cfl => Change::Cfl(self.cfl),
            Key::Integrator => Change::Integrator(self.integrator),
            Key::ArtificialViscosity => Change::ArtificialViscosity(self.artificial_viscosity),
            Key::DensityDiffusion => Change::DensityDiffusion(self.density_diffusion),
            Key::SurfaceTension => Change::SurfaceTension(self.surface_tension),
            Key::Walls => Change::Walls(self.walls),
            Key::Shifting => Change::Shifting(self.shifting),
            Key::FrameInterval => Change::FrameInterval(self.frame_interval),
            Key::End => Change::End(self.end),
            Key::SplitTerms => Change::SplitTerms(self.split_terms),
            Key::Curvature => Change::Curvature(self.curvature),
            Key::Simd => Change::Simd(self.simd),
        }
    }

    /// Validate `change` against the scene and apply it; on error nothing changes.
    pub fn set(&mut self, scene: &Scene, change: Change) -> Result<(), SettingError> {
        check(scene, change)?;
        match change {
            Change::Scheme(s) => self.scheme = s,
            Change::Kernel(k) => self.kernel = k,
            Change::Split(b) => self.split = b,
            Change::HFactor(v) => self.h_factor = v,
            Change::Spacing(v) => self.spacing = v,
            Change::Cfl(v) => self.cfl = v,
            Change::Integrator(i) => self.integrator = i,
            Change::ArtificialViscosity(v) => self.artificial_viscosity = v,
            Change::DensityDiffusion(v) => self.density_diffusion = v,
            Change::SurfaceTension(b) => self.surface_tension = b,
            Change::Walls(w) => self.walls = w,
            Change::Shifting(b) => self.shifting = b,
            Change::FrameInterval(v) => self.frame_interval = v,
            Change::End(v) => self.end = v,
            Change::SplitTerms(b) => self.split_terms = b,
            Change::Curvature(b) => self.curvature = b,
            Change::Simd(b) => self.simd = b,
        }
        Ok(())
    }

    /// Check every setting against the scene (what loading a case file does).
    pub fn check(&self, scene: &Scene) -> Result<(), SettingError> {
        KEYS.iter().try_for_each(|k| check(scene, self.get(k.key)))
    }

    /// The smoothing length h = h_factor · Δx, m.
    pub fn h(&self) -> f64 {
        self.h_factor * self.spacing
    }

    /// The vector backend the engine's passes run on ([`crate::lanes::Backend::of`]).
    pub fn backend(&self) -> crate::lanes::Backend {
        crate::lanes::Backend::of(self.simd)
    }

    /// Scheme, kernel and split as the schemes take them.
    pub fn approximation(&self) -> Approximation {
        Approximation::new(self.scheme, self.kernel).with_split(self.split)
    }

    /// The settings that differ from `other`, as the changes that turn `other` into these.
    pub fn changes_from(&self, other: &Settings) -> Vec<Change> {
        KEYS.iter()
            .map(|k| self.get(k.key))
            .filter(|c| other.get(c.key()) != *c)
            .collect()
    }
}

/// Is `change` a value the scene allows?
fn check(scene: &Scene, change: Change) -> Result<(), SettingError> {
    let key = change.key();
    let positive = |v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(SettingError::new(
                key,
                format!("{v} is not allowed; it must be a positive, finite number"),
            ))
        }
    };
    let non_negative = |v: f64| {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(SettingError::new(
                key,
                format!("{v} is not allowed; it must be a finite number ≥ 0"),
            ))
        }
    };
    match change {
        Change::Scheme(_)
        | Change::Kernel(_)
        | Change::Split(_)
        | Change::Integrator(_)
        | Change::SplitTerms(_)
        | Change::Curvature(_)
        | Change::Shifting(_)
        | Change::Simd(_) => Ok(()),
        Change::HFactor(v) => {
            positive(v)?;
            if v < H_FACTOR.0 || v > H_FACTOR.1 {
                return Err(SettingError::new(
                    key,
                    format!(
                        "{v} is not allowed; use {} to {} (h/Δx)",
                        H_FACTOR.0, H_FACTOR.1
                    ),
                ));
            }
            Ok(())
        }
        Change::Spacing(v) => {
            positive(v)?;
            scene
                .check_spacing(v)
                .map_err(|(field, problem)| SettingError {
                    key,
                    field,
                    problem,
                })
        }
        Change::Cfl(v) => {
            positive(v)?;
            if v > 1.0 {
                return Err(SettingError::new(
                    key,
                    format!("{v} is not allowed; a stability factor must be in (0, 1]"),
                ));
            }
            Ok(())
        }
        Change::ArtificialViscosity(v) | Change::DensityDiffusion(v) => non_negative(v),
        Change::SurfaceTension(on) => {
            if on && scene.file.physics.surface_tension.is_none() {
                return Err(SettingError::new(
                    key,
                    "the case has no physics.surface_tension (σ) to switch on",
                ));
            }
            Ok(())
        }
        Change::Walls(w) => {
            if w != WallModel::FreeSlip && scene.file.walls.is_none() {
                return Err(SettingError::new(
                    key,
                    format!("the case has no [walls] to be {w}"),
                ));
            }
            Ok(())
        }
        Change::FrameInterval(v) | Change::End(v) => positive(v),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_is_listed_once_and_reads_back_what_was_set() {
        let scene = Scene::builtin("dam_break").expect("built-in case");
        let mut s = Settings::of_scene(&scene);
        for (k, info) in KEYS.iter().enumerate() {
            assert_eq!(info.key.info(), info);
            assert!(
                KEYS[..k]
                    .iter()
                    .all(|o| o.key != info.key && o.name != info.name)
            );
            assert_eq!(s.get(info.key).key(), info.key);
        }
        let changes = [
            Change::Scheme(Scheme::Kgf),
            Change::Kernel(Kernel::QuinticSpline),
            Change::Split(true),
            Change::HFactor(1.5),
            Change::Spacing(0.02),
            Change::Cfl(0.3),
            Change::Integrator(Integrator::PredictorCorrector),
            Change::ArtificialViscosity(0.05),
            Change::DensityDiffusion(0.0),
            Change::FrameInterval(0.02),
            Change::End(0.5),
            Change::SplitTerms(true),
            Change::Curvature(true),
            Change::Simd(false),
            Change::Walls(WallModel::NoSlip),
            Change::Shifting(true),
        ];
        let before = s.clone();
        for c in changes {
            s.set(&scene, c).expect("allowed");
            assert_eq!(s.get(c.key()), c);
        }
        // every key but surface tension (the dam break has none) changed
        let changed = s.changes_from(&before);
        assert_eq!(changed.len(), KEYS.len() - 1);
        assert_eq!(Settings::new(&scene, &changed).expect("valid"), s);
    }

    #[test]
    fn bad_values_are_refused_with_what_is_allowed_and_nothing_changes() {
        let scene = Scene::builtin("dam_break").expect("built-in case");
        let mut s = Settings::of_scene(&scene);
        let before = s.clone();
        for (c, words) in [
            (Change::Cfl(1.5), "(0, 1]"),
            (Change::Cfl(f64::NAN), "positive, finite"),
            (Change::HFactor(0.5), "0.8 to 3"),
            (Change::Spacing(-1.0), "positive, finite"),
            (Change::Spacing(1e-5), "5,000,000"),
            (Change::Spacing(0.6), "one spacing"),
            (Change::ArtificialViscosity(-0.1), "≥ 0"),
            (Change::SurfaceTension(true), "physics.surface_tension"),
            (Change::FrameInterval(0.0), "positive"),
        ] {
            let e = s.set(&scene, c).expect_err("refused");
            assert_eq!(e.key, c.key());
            assert!(e.problem.contains(words), "{c}: {e}");
            assert!(e.for_cli().starts_with(c.key().info().flag));
            assert_eq!(s, before, "{c} changed the settings");
        }
        // a spacing wider than the column names the column in the case file
        let e = s.set(&scene, Change::Spacing(0.6)).unwrap_err();
        assert_eq!(e.file_field(), "fluid[0].max");
    }

    #[test]
    fn a_change_turns_into_its_siblings_by_value() {
        let c = Change::Cfl(0.4);
        assert_eq!(c.number(), Some(0.4));
        assert_eq!(c.with_number(0.2), Some(Change::Cfl(0.2)));
        assert_eq!(c.with_flag(true), None);
        let k = Change::Kernel(Kernel::CubicSpline);
        assert_eq!(
            k.with_name("gaussian"),
            Some(Change::Kernel(Kernel::Gaussian))
        );
        assert_eq!(k.with_name("bogus"), None);
        for info in KEYS {
            if let Widget::Choice(names) = info.widget {
                let any = Settings::of_scene(&Scene::builtin("dam_break").unwrap()).get(info.key);
                for n in names {
                    let c = any.with_name(n).expect("every listed name parses");
                    assert_eq!(c.value_text(), *n);
                }
            }
        }
        assert_eq!(Change::Scheme(Scheme::Kgf).to_string(), "scheme = kgf");
    }

    #[test]
    fn a_wall_model_needs_walls() {
        let scene = Scene::builtin("taylor_green").expect("built-in case");
        let mut s = Settings::of_scene(&scene);
        let e = s
            .set(&scene, Change::Walls(WallModel::NoSlip))
            .expect_err("refused");
        assert!(e.problem.contains("no [walls]"), "{e}");
        s.set(&scene, Change::Walls(WallModel::FreeSlip))
            .expect("free-slip, the default, is every case's");
    }
}
