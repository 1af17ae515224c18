//! The speed–accuracy trade study (`sphlab tradeoff`): every scheme × kernel at several
//! resolutions and h/Δx, on smooth fields (1D and 2D, jittered particles, free
//! boundaries), on the two drops and on the dam break; error against cost.
//!
//! The study is a list of independent **points** ([`plan`]): one scheme, kernel,
//! resolution, h/Δx and variant of one case each, numbered in a fixed order, so that a
//! batch system can run them anywhere (`--list`, `--point K`, `--collect DIR`; see
//! [`batch`]) and a single `sphlab tradeoff` runs them as child processes of its own, a
//! few at a time. A point's result is a [`Row`]: its errors (deterministic: the same on
//! every machine and in every order) and its cost (measured: wall seconds per step and per
//! simulated second, particle-steps per second, peak memory, seconds per physics term).
//! [`report`] turns rows into the tables, the convergence orders, the per-term costs, the
//! Pareto figures and the recording.
//!
//! Every point runs its work on one thread (its own rayon pool) unless told otherwise:
//! points run side by side, and one thread each keeps their costs comparable (cost per
//! core) instead of fighting over the cores.

pub mod batch;
pub mod report;

use super::smooth;
use crate::kernel::Kernel;
use crate::physics::walls::WallModel;
use crate::scene::Scene;
use crate::scheme::Scheme;
use crate::session::{Session, SessionOptions};
use crate::settings::{Change, Settings};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::time::Instant;

/// How much of the study to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Coarser resolutions and shorter runs: minutes on two cores.
    Quick,
    /// The full study.
    Full,
}

impl Mode {
    /// "quick" or "full".
    pub fn name(self) -> &'static str {
        match self {
            Mode::Quick => "quick",
            Mode::Full => "full",
        }
    }
}

/// The cases of the study.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    /// cos 2πx on jittered 1D particles ([`smooth`]).
    #[serde(rename = "smooth_1d")]
    Smooth1d,
    /// sin 2πx · cos πy on jittered 2D particles.
    #[serde(rename = "smooth_2d")]
    Smooth2d,
    /// The square drop relaxing to a circle: curvature and Laplace pressure.
    SquareDroplet,
    /// The oscillating drop: period and decay rate against Lamb.
    OscillatingDroplet,
    /// The dam break: surge front and residual height against Martin & Moyce.
    DamBreak,
    /// Monaghan's elliptical drop: the semi-major axis against the exact ellipse.
    EllipticalDrop,
    /// The drop in a central field: period, semi-axis and energy against the exact flow.
    CentralDrop,
    /// Water at rest in a tank: pressure against ρ0 g (H − y), spurious kinetic energy.
    HydrostaticTank,
    /// The Taylor–Green vortex on the regular lattice: speed, decay and pressure.
    TaylorGreen,
    /// The Taylor–Green vortex on a lattice jittered by ±10% of Δx.
    TaylorGreenJittered,
    /// Plane Poiseuille start-up between no-slip plates against the series solution.
    Poiseuille,
    /// Plane Couette start-up, the top plate sliding, against the series solution.
    Couette,
}

impl Family {
    /// Every case, in the order of the study.
    pub const ALL: [Family; 12] = [
        Family::Smooth1d,
        Family::Smooth2d,
        Family::SquareDroplet,
        Family::OscillatingDroplet,
        Family::DamBreak,
        Family::EllipticalDrop,
        Family::CentralDrop,
        Family::HydrostaticTank,
        Family::TaylorGreen,
        Family::TaylorGreenJittered,
        Family::Poiseuille,
        Family::Couette,
    ];

    /// The name used on the command line and in the outputs.
    pub fn name(self) -> &'static str {
        match self {
            Family::Smooth1d => "smooth_1d",
            Family::Smooth2d => "smooth_2d",
            Family::SquareDroplet => "square_droplet",
            Family::OscillatingDroplet => "oscillating_droplet",
            Family::DamBreak => "dam_break",
            Family::EllipticalDrop => "elliptical_drop",
            Family::CentralDrop => "central_drop",
            Family::HydrostaticTank => "hydrostatic_tank",
            Family::TaylorGreen => "taylor_green",
            Family::TaylorGreenJittered => "taylor_green_jittered",
            Family::Poiseuille => "poiseuille",
            Family::Couette => "couette",
        }
    }

    /// Parse [`Family::name`].
    pub fn from_name(s: &str) -> Option<Family> {
        Family::ALL.into_iter().find(|f| f.name() == s)
    }

    /// True for the simulated cases (the others approximate a field once).
    pub fn simulated(self) -> bool {
        !matches!(self, Family::Smooth1d | Family::Smooth2d)
    }

    /// True for the channel flows.
    pub fn channel(self) -> bool {
        matches!(self, Family::Poiseuille | Family::Couette)
    }

    /// The error metrics of this case, (key, description): each is ≥ 0, smaller is better.
    pub fn metrics(self) -> &'static [(&'static str, &'static str)] {
        match self {
            Family::Smooth1d | Family::Smooth2d => &[
                ("value_interior", "max |<f> − f| / max|f|, interior"),
                ("value_boundary", "max |<f> − f| / max|f|, boundary"),
                (
                    "grad_interior",
                    "max |<grad f> − grad f| / max|grad f|, interior",
                ),
                (
                    "grad_boundary",
                    "max |<grad f> − grad f| / max|grad f|, boundary",
                ),
            ],
            Family::SquareDroplet => &[
                ("curvature", "|mean curvature · R − 1|"),
                ("laplace_pressure", "|interior pressure / (σ/R) − 1|"),
            ],
            Family::OscillatingDroplet => &[
                ("period", "|period / Lamb's − 1|"),
                ("decay", "|decay rate / Lamb's − 1|"),
            ],
            Family::DamBreak => &[
                (
                    "front",
                    "max |ΔZ| of the surge front, Martin & Moyce's clock (T = 1.19 at Z = 1.44)",
                ),
                ("height", "max |ΔH| of the residual column height"),
            ],
            Family::EllipticalDrop => &[
                (
                    "semi_major",
                    "max over the run of |semi-major axis / exact − 1| (second moments)",
                ),
                (
                    "extent",
                    "|farthest reach + Δx/2 / exact − 1| at the end (Monaghan's measure)",
                ),
            ],
            Family::CentralDrop => &[
                ("period", "|period / exact − 1|"),
                (
                    "semi_axis",
                    "max over the run of |semi-axis along x / exact − 1|",
                ),
                (
                    "energy",
                    "|kinetic + potential energy at the end / start − 1|",
                ),
            ],
            Family::TaylorGreen | Family::TaylorGreenJittered => &[
                ("speed", "L1 speed error / mean exact speed at the end"),
                ("decay", "|decay rate of the largest speed / b − 1|"),
                (
                    "pressure",
                    "L1 pressure error (means removed) / largest exact, at the end",
                ),
            ],
            Family::HydrostaticTank => &[
                (
                    "pressure",
                    "L1 |p − ρ0 g (H − y)| / ρ0 g H in the fluid, settled",
                ),
                (
                    "floor_pressure",
                    "|floor wall pressure / ρ0 g (H + Δx/2) − 1|, settled",
                ),
                ("kinetic", "kinetic energy left / M g H, settled"),
            ],
            Family::Poiseuille | Family::Couette => &[
                (
                    "profile",
                    "√(mean |v − u|²) / u_ref at the end, u the series solution",
                ),
                (
                    "startup",
                    "the largest of that at Morris et al.'s four start-up times",
                ),
                (
                    "shear",
                    "|wall shear stress / the series' − 1| at the end, the same fit of both",
                ),
            ],
        }
    }

    /// The metrics the Pareto figures plot: for the smooth fields the worst of interior
    /// and boundary, for the others each metric.
    pub fn pareto_metrics(self) -> &'static [&'static str] {
        match self {
            Family::Smooth1d | Family::Smooth2d => &["value", "grad"],
            Family::SquareDroplet => &["curvature", "laplace_pressure"],
            Family::OscillatingDroplet => &["period", "decay"],
            Family::DamBreak => &["front", "height"],
            Family::EllipticalDrop => &["semi_major", "extent"],
            Family::CentralDrop => &["period", "semi_axis", "energy"],
            Family::HydrostaticTank => &["pressure", "floor_pressure", "kinetic"],
            Family::TaylorGreen | Family::TaylorGreenJittered => &["speed", "decay", "pressure"],
            Family::Poiseuille | Family::Couette => &["profile", "startup", "shear"],
        }
    }

    /// What the cost axis measures for this case.
    pub fn cost_label(self) -> &'static str {
        if self.simulated() {
            "wall seconds per simulated second (one core)"
        } else {
            "seconds per pass: neighbour search + value and gradient (one core)"
        }
    }
}

/// A variant of a point: the case as it is, with one optional term off or on (particle
/// shifting), with another wall model, or with the pairwise terms in separate passes (to
/// time each term).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    /// The case's physics.
    Base,
    /// The pairwise terms evaluated one by one (`--split-terms`): the time per term.
    SplitTerms,
    /// Surface tension off.
    NoSurfaceTension,
    /// δ-SPH density diffusion off.
    NoDensityDiffusion,
    /// Artificial viscosity off.
    NoArtificialViscosity,
    /// Particle shifting on.
    Shifting,
    /// Adami's walls, free-slip (the channels' are no-slip).
    FreeSlipWalls,
    /// Adami's walls, no-slip (the case's are free-slip).
    NoSlipWalls,
    /// Dynamic boundary particles.
    DynamicWalls,
}

impl Variant {
    /// The name used in the outputs.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Base => "base",
            Variant::SplitTerms => "split_terms",
            Variant::NoSurfaceTension => "no_surface_tension",
            Variant::NoDensityDiffusion => "no_density_diffusion",
            Variant::NoArtificialViscosity => "no_artificial_viscosity",
            Variant::Shifting => "shifting",
            Variant::FreeSlipWalls => "free_slip_walls",
            Variant::NoSlipWalls => "no_slip_walls",
            Variant::DynamicWalls => "dynamic_walls",
        }
    }

    /// The step's own timed term that the variant adds, drops or replaces (the report
    /// gives its share of the step), if it has one of its own: shifting's pass, the
    /// no-slip walls' viscous pass, the walls' update (dynamic particles integrate their
    /// continuity equation there, Adami's extrapolate).
    pub fn term(self) -> Option<&'static str> {
        match self {
            Variant::Shifting => Some("shifting"),
            Variant::FreeSlipWalls | Variant::NoSlipWalls => Some("wall_viscosity"),
            Variant::DynamicWalls => Some("walls"),
            _ => None,
        }
    }

    /// What the variant does, for the report's table.
    pub fn label(self) -> &'static str {
        match self {
            Variant::Base => "the case",
            Variant::SplitTerms => "terms one by one",
            Variant::NoSurfaceTension => "surface_tension off",
            Variant::NoDensityDiffusion => "density_diffusion off",
            Variant::NoArtificialViscosity => "artificial_viscosity off",
            Variant::Shifting => "shifting on",
            Variant::FreeSlipWalls => "free-slip walls",
            Variant::NoSlipWalls => "no-slip walls",
            Variant::DynamicWalls => "dynamic walls",
        }
    }

    /// The setting changes this variant makes.
    fn changes(self) -> Vec<Change> {
        match self {
            Variant::Base => vec![],
            Variant::SplitTerms => vec![Change::SplitTerms(true)],
            Variant::NoSurfaceTension => vec![Change::SurfaceTension(false)],
            Variant::NoDensityDiffusion => vec![Change::DensityDiffusion(0.0)],
            Variant::NoArtificialViscosity => vec![Change::ArtificialViscosity(0.0)],
            Variant::Shifting => vec![Change::Shifting(true)],
            Variant::FreeSlipWalls => vec![Change::Walls(WallModel::FreeSlip)],
            Variant::NoSlipWalls => vec![Change::Walls(WallModel::NoSlip)],
            Variant::DynamicWalls => vec![Change::Walls(WallModel::Dynamic)],
        }
    }
}

/// One point of the study.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Its number in the study (stable for a mode: `--point K`).
    pub id: usize,
    /// The case.
    pub family: Family,
    /// Scheme.
    pub scheme: Scheme,
    /// Kernel.
    pub kernel: Kernel,
    /// Resolution level, 0 = coarsest.
    pub level: usize,
    /// The particle spacing Δx: 1/N for the smooth fields, metres for the others.
    pub spacing: f64,
    /// h/Δx.
    pub h_factor: f64,
    /// Variant.
    pub variant: Variant,
}

impl Point {
    /// One line: id, case, scheme, kernel, level, Δx, h/Δx, variant (tab-separated).
    pub fn line(&self) -> String {
        format!(
            "{}\t{}\t{}\t{}\t{}\t{}\t{}\t{}",
            self.id,
            self.family.name(),
            self.scheme.name(),
            self.kernel.name(),
            self.level,
            self.spacing,
            self.h_factor,
            self.variant.name()
        )
    }

    /// An estimate of the point's work (arbitrary units), to start the long points first
    /// and to estimate the time left.
    pub fn weight(&self, mode: Mode) -> f64 {
        let support = self.kernel.support_factor() * self.h_factor;
        let corrected = if self.scheme == Scheme::Sph { 1.0 } else { 1.3 };
        let g = grid(self.family, mode);
        match self.family {
            Family::Smooth1d => 1e-3,
            Family::Smooth2d => 1e-6 / (self.spacing * self.spacing) * support * support,
            _ => {
                // particles ∝ Δx⁻², steps ∝ Δx⁻¹ (acoustic limit; the channels' viscous
                // limit: Δx⁻²), pairs ∝ support²
                let rel = g.spacings[0] / self.spacing;
                let end = g.end.unwrap_or(1.0);
                let order = if self.family.channel() { 4 } else { 3 };
                rel.powi(order) * support * support * corrected * end / g.end_scale
            }
        }
    }
}

/// The resolutions, h/Δx and end time of one case in one mode.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    /// Δx per level, coarsest first (1/N for the smooth fields).
    pub spacings: Vec<f64>,
    /// h/Δx values.
    pub h_factors: Vec<f64>,
    /// End time, s (None: the case's own).
    pub end: Option<f64>,
    /// With γ: a second sequence with h/Δx growing as Δx shrinks, h/Δx = h0 (Δx0/Δx)^γ
    /// from the first of `h_factors` at the coarsest level (Quinlan et al. 2006: plain SPH
    /// converges only with h/Δx → ∞ as Δx → 0). Its points are base points too.
    pub growing: Option<f64>,
    /// The case's default end time, for [`Point::weight`].
    end_scale: f64,
}

/// The jitter of the smooth-field particles: ±20% of Δx per coordinate.
pub const SMOOTH_JITTER: f64 = 0.2;

/// The grid of a case in a mode.
pub fn grid(family: Family, mode: Mode) -> Grid {
    let quick = mode == Mode::Quick;
    let per = |ns: &[usize]| ns.iter().map(|&n| 1.0 / n as f64).collect::<Vec<_>>();
    match family {
        Family::TaylorGreen | Family::TaylorGreenJittered => vortex_grid(quick),
        Family::Smooth1d => Grid {
            spacings: per(if quick {
                &[20, 40, 80, 160]
            } else {
                &[20, 40, 80, 160, 320]
            }),
            h_factors: vec![1.2, 1.6, 2.0],
            end: None,
            growing: None,
            end_scale: 1.0,
        },
        Family::Smooth2d => Grid {
            spacings: per(if quick {
                &[16, 32, 64]
            } else {
                &[16, 32, 64, 128]
            }),
            h_factors: vec![1.2, 1.6, 2.0],
            end: None,
            growing: None,
            end_scale: 1.0,
        },
        // the case runs h = 2.0Δx with the quintic spline: 1.6 is the other h/Δx; 10 to 20
        // particles across the 1 mm square (the case's own 40 take 3 minutes a run on one
        // core; quick: 8 to 12, half the relaxation time)
        Family::SquareDroplet => Grid {
            spacings: if quick {
                vec![1.25e-4, 1e-4, 8.33e-5]
            } else {
                vec![1e-4, 6.67e-5, 5e-5]
            },
            h_factors: vec![1.6, 2.0],
            end: Some(if quick { 0.03 } else { 0.06 }),
            growing: None,
            end_scale: 0.06,
        },
        Family::OscillatingDroplet => Grid {
            spacings: if quick {
                vec![1e-4, 8.33e-5, 7.07e-5]
            } else {
                vec![7.07e-5, 5e-5, 3.54e-5]
            },
            h_factors: vec![1.3, 1.6],
            end: Some(if quick { 0.012 } else { 0.02 }),
            growing: None,
            end_scale: 0.02,
        },
        Family::DamBreak => Grid {
            spacings: if quick {
                vec![0.06, 0.045, 0.035]
            } else {
                vec![0.04, 0.028, 0.02]
            },
            h_factors: vec![1.3, 1.6],
            // quick: past the front table's end (t = 0.53 s) and a third of the height's
            end: Some(if quick { 0.6 } else { 1.7 }),
            growing: None,
            end_scale: 1.7,
        },
        // the exact cases: four resolutions √2 apart (quick: the coarser ones), at two
        // fixed h/Δx and with h/Δx growing as (Δx0/Δx)^½ (1.3 to 2.2 over four levels)
        Family::EllipticalDrop => Grid {
            spacings: if quick {
                vec![1.0 / 10.0, 1.0 / 14.14, 1.0 / 20.0, 1.0 / 28.28]
            } else {
                vec![1.0 / 20.0, 1.0 / 28.28, 1.0 / 40.0, 1.0 / 56.57]
            },
            h_factors: vec![1.3, 1.6],
            end: None,
            growing: Some(0.5),
            end_scale: 0.0076,
        },
        // quick: 2.2 periods (the period needs two upward crossings of the semi-axis; at
        // 1.5 periods the coarse runs' second one fell just past the end)
        Family::CentralDrop => Grid {
            spacings: if quick {
                vec![0.2, 0.141, 0.1, 0.0707]
            } else {
                vec![0.1, 0.0707, 0.05, 0.0354]
            },
            h_factors: vec![1.3, 1.6],
            end: Some(if quick { 10.0 } else { 14.0 }),
            growing: Some(0.5),
            end_scale: 14.0,
        },
        Family::HydrostaticTank => Grid {
            spacings: if quick {
                vec![0.1, 0.0707, 0.05, 0.0354]
            } else {
                vec![0.05, 0.0354, 0.025, 0.0177]
            },
            // the case's own 2 s in both modes: at 1 s the finer columns still ring with
            // the start's acoustic transient (fpm's fluid pressure error 2.9% at Δx =
            // 0.035 m against 0.12% at 0.05 m, measured)
            h_factors: vec![1.3, 1.6],
            end: Some(2.0),
            growing: Some(0.5),
            end_scale: 2.0,
        },
        // 20 to 30 spacings across the plates (the case's own: 40), in a box twice the
        // case's length so that the coarsest still tiles the period (see `scene_of`); the
        // time step is viscous (∝ Δx²). Full: to the case's settled end; quick: past the
        // start-up's last reported time (0.225 s), the flow 8.5% short of settled
        Family::Poiseuille | Family::Couette => Grid {
            spacings: if quick {
                vec![5e-5, 4e-5, 3.333_333_333_333_333e-5]
            } else {
                vec![5e-5, 3.333_333_333_333_333e-5, 2.5e-5]
            },
            h_factors: vec![1.3, 1.6],
            end: Some(if quick { 0.25 } else { 1.0125 }),
            growing: None,
            end_scale: 1.0125,
        },
    }
}

/// The vortex's grid, regular or jittered: 25² to 200² (quick: to 100², half the time),
/// h/Δx growing as (Δx0/Δx)^⅓ (1.3 to 2.6, within the largest h/Δx allowed).
fn vortex_grid(quick: bool) -> Grid {
    Grid {
        spacings: if quick {
            vec![1.0 / 25.0, 1.0 / 50.0, 1.0 / 100.0]
        } else {
            vec![1.0 / 25.0, 1.0 / 50.0, 1.0 / 100.0, 1.0 / 200.0]
        },
        h_factors: vec![1.3, 1.6],
        end: Some(if quick { 0.5 } else { 1.0 }),
        growing: Some(1.0 / 3.0),
        end_scale: 1.0,
    }
}

impl Grid {
    /// The growing sequence's h/Δx at `level` (None without one).
    pub fn growing_h(&self, level: usize) -> Option<f64> {
        let gamma = self.growing?;
        let h0 = *self.h_factors.first()?;
        let h = h0 * (self.spacings[0] / self.spacings[level]).powf(gamma);
        // two digits, as a user would type it
        Some((h * 100.0).round() / 100.0)
    }
}

/// The built-in scene of a simulated case (the jittered vortex: the vortex's file with
/// its commented jitter switched on).
fn scene_of(family: Family) -> Scene {
    if family == Family::TaylorGreenJittered {
        let text = crate::scene::BUILTIN
            .iter()
            .find(|b| b.0 == "taylor_green")
            .expect("the vortex is a built-in case")
            .1
            .replace("# perturb = 0.1", "perturb = 0.1");
        return crate::load::text(
            &text,
            crate::scene::Source::Builtin("taylor_green_jittered"),
        )
        .expect("the jittered vortex is valid");
    }
    if family.channel() {
        // twice the case's period along x: the periodic box must hold 20.7 spacings (no
        // support reaching its own image), 12 at the coarsest level in the case's box
        let text = crate::scene::BUILTIN
            .iter()
            .find(|b| b.0 == family.name())
            .expect("the channels are built-in cases")
            .1
            .replace("max = [6.0e-4, 1.0e-3]", "max = [1.2e-3, 1.0e-3]");
        return crate::load::text(&text, crate::scene::Source::Builtin(family.name()))
            .expect("the doubled channel is valid");
    }
    crate::load::builtin(family.name()).expect("every simulated family is a built-in case")
}

/// The optional terms a case builds, as the variants that switch one off; shifting where
/// it acts (the vortex and the dam break: a flow that disorders its particles), and the
/// other wall models where the case has walls.
fn optional_terms(family: Family) -> Vec<Variant> {
    if !family.simulated() {
        return vec![];
    }
    let scene = scene_of(family);
    let m = crate::simulation::Simulation::new(&scene, Settings::of_scene(&scene))
        .model()
        .clone();
    let mut v = vec![];
    if m.surface_tension.is_some() {
        v.push(Variant::NoSurfaceTension);
    }
    if m.density_diffusion.is_some() {
        v.push(Variant::NoDensityDiffusion);
    }
    if m.artificial_viscosity.is_some() {
        v.push(Variant::NoArtificialViscosity);
    }
    if matches!(family, Family::TaylorGreen | Family::DamBreak) && !scene.file.physics.shifting {
        v.push(Variant::Shifting);
    }
    if m.walls {
        for (model, variant) in [
            (WallModel::FreeSlip, Variant::FreeSlipWalls),
            (WallModel::NoSlip, Variant::NoSlipWalls),
            (WallModel::Dynamic, Variant::DynamicWalls),
        ] {
            if m.wall_model != model {
                v.push(variant);
            }
        }
    }
    v
}

/// Every point of the study in a mode, numbered 0, 1, …: for each case, scheme × kernel ×
/// level × h/Δx with the case's physics; then for each simulated case, with its own
/// scheme, kernel and h/Δx at every level, the pairwise terms timed one by one and each
/// optional term it builds switched off.
pub fn plan(mode: Mode) -> Vec<Point> {
    let mut out = Vec::new();
    let mut push = |family, scheme, kernel, level, spacing, h_factor, variant| {
        let id = out.len();
        out.push(Point {
            id,
            family,
            scheme,
            kernel,
            level,
            spacing,
            h_factor,
            variant,
        });
    };
    for family in Family::ALL {
        let g = grid(family, mode);
        for scheme in Scheme::ALL {
            for kernel in Kernel::ALL {
                for (level, &dx) in g.spacings.iter().enumerate() {
                    for &hf in &g.h_factors {
                        push(family, scheme, kernel, level, dx, hf, Variant::Base);
                    }
                    if let Some(hf) = g.growing_h(level)
                        && !g.h_factors.contains(&hf)
                    {
                        push(family, scheme, kernel, level, dx, hf, Variant::Base);
                    }
                }
            }
        }
    }
    for family in Family::ALL.into_iter().filter(|f| f.simulated()) {
        let g = grid(family, mode);
        let s = Settings::of_scene(&scene_of(family));
        let variants = std::iter::once(Variant::SplitTerms).chain(optional_terms(family));
        for variant in variants {
            for (level, &dx) in g.spacings.iter().enumerate() {
                push(family, s.scheme, s.kernel, level, dx, s.h_factor, variant);
            }
        }
    }
    out
}

/// What a point cost.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Cost {
    /// Wall seconds of the measured work.
    pub wall_seconds: f64,
    /// Wall seconds per step (per pass for the smooth fields).
    pub seconds_per_step: f64,
    /// Wall seconds per simulated second (simulated cases).
    pub seconds_per_simulated_second: Option<f64>,
    /// Particles × steps (passes) per wall second.
    pub particle_steps_per_second: f64,
    /// Peak resident memory of the process that ran the point, bytes (Linux; None
    /// elsewhere or when several points shared the process).
    pub peak_memory_bytes: Option<u64>,
    /// Seconds per physics term (and neighbours, integration, …).
    pub term_seconds: BTreeMap<String, f64>,
    /// Threads the point ran on.
    pub threads: usize,
    /// How many times the work was repeated to time it (the smooth fields' passes are
    /// repeated until they take a measurable time; 1 for the simulations).
    pub repeats: u64,
}

/// The result of one point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// The study mode the point belongs to.
    pub mode: Mode,
    /// The point.
    pub point: Point,
    /// `ok`, `diverged` or `refused`.
    pub status: String,
    /// Why it diverged or was refused.
    pub message: Option<String>,
    /// Fluid particles.
    pub particles: usize,
    /// Steps taken (1 for the smooth fields: one approximation pass).
    pub steps: u64,
    /// Simulated time reached, s (0 for the smooth fields).
    pub simulated_seconds: f64,
    /// The errors, by [`Family::metrics`] key; a metric the run could not measure is absent.
    pub errors: BTreeMap<String, f64>,
    /// Particles whose correction fell back (smooth fields).
    pub fallbacks: Option<usize>,
    /// What it cost.
    pub cost: Cost,
}

impl Row {
    /// The error plotted as `metric` of [`Family::pareto_metrics`].
    pub fn pareto_error(&self, metric: &str) -> Option<f64> {
        let e = |k: &str| self.errors.get(k).copied();
        match metric {
            "value" | "grad" => {
                let (a, b) = (
                    e(&format!("{metric}_interior")),
                    e(&format!("{metric}_boundary")),
                );
                match (a, b) {
                    (Some(a), Some(b)) => Some(a.max(b)),
                    (a, b) => a.or(b),
                }
            }
            m => e(m),
        }
    }

    /// The cost plotted on the Pareto figures ([`Family::cost_label`]).
    pub fn pareto_cost(&self) -> Option<f64> {
        if self.point.family.simulated() {
            self.cost.seconds_per_simulated_second
        } else {
            Some(self.cost.seconds_per_step)
        }
    }

    /// The row without its measured cost: what must be the same wherever and however the
    /// point ran.
    pub fn accuracy(&self) -> Row {
        Row {
            cost: Cost::default(),
            ..self.clone()
        }
    }
}

/// The peak resident memory of this process, bytes (Linux: `VmHWM`).
pub fn peak_memory() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    s.lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse::<u64>().ok())
        .map(|kb| kb * 1024)
}

/// Run one point on `threads` threads. `own_process`: the point is the only work of this
/// process, so its peak memory is the process's.
pub fn run_point(mode: Mode, p: &Point, threads: usize, own_process: bool) -> Row {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .expect("a thread pool");
    let mut row = pool.install(|| {
        if p.family.simulated() {
            run_simulated(mode, p)
        } else {
            run_smooth(mode, p)
        }
    });
    row.cost.threads = threads.max(1);
    if own_process {
        row.cost.peak_memory_bytes = peak_memory();
    }
    row
}

fn run_smooth(mode: Mode, p: &Point) -> Row {
    let n = (1.0 / p.spacing).round() as usize;
    let min_seconds = if mode == Mode::Quick { 0.02 } else { 0.1 };
    // the same particles for every scheme, kernel and h/Δx at a resolution
    let seed = n as u64;
    let r = match p.family {
        Family::Smooth1d => smooth::run::<1>(
            p.scheme,
            p.kernel,
            n,
            p.h_factor,
            SMOOTH_JITTER,
            seed,
            min_seconds,
        ),
        _ => smooth::run::<2>(
            p.scheme,
            p.kernel,
            n,
            p.h_factor,
            SMOOTH_JITTER,
            seed,
            min_seconds,
        ),
    };
    let e = r.errors;
    let mut errors = BTreeMap::new();
    errors.insert("value_interior".into(), e.value_interior);
    errors.insert("value_boundary".into(), e.value_boundary);
    errors.insert("grad_interior".into(), e.grad_interior);
    errors.insert("grad_boundary".into(), e.grad_boundary);
    if e.interior == 0 {
        errors.remove("value_interior");
        errors.remove("grad_interior");
    }
    // the fastest of the repeated passes
    let wall = r.neighbour_seconds + r.approximation_seconds;
    let mut term_seconds = BTreeMap::new();
    term_seconds.insert("neighbours".into(), r.neighbour_seconds);
    term_seconds.insert("approximation".into(), r.approximation_seconds);
    Row {
        mode,
        point: *p,
        status: "ok".into(),
        message: None,
        particles: r.particles,
        steps: 1,
        simulated_seconds: 0.0,
        errors,
        fallbacks: Some(e.fallbacks),
        cost: Cost {
            wall_seconds: wall,
            seconds_per_step: wall,
            seconds_per_simulated_second: None,
            particle_steps_per_second: r.particles as f64 / wall.max(1e-12),
            peak_memory_bytes: None,
            // of one pass, like the simulations' per-step split
            term_seconds,
            threads: 1,
            repeats: r.passes,
        },
    }
}

fn run_simulated(mode: Mode, p: &Point) -> Row {
    let scene = scene_of(p.family);
    let g = grid(p.family, mode);
    let mut changes = vec![
        Change::Scheme(p.scheme),
        Change::Kernel(p.kernel),
        Change::HFactor(p.h_factor),
        Change::Spacing(p.spacing),
    ];
    if let Some(end) = g.end {
        changes.push(Change::End(end));
    }
    changes.extend(p.variant.changes());
    let refused = |message: String| Row {
        mode,
        point: *p,
        status: "refused".into(),
        message: Some(message),
        particles: 0,
        steps: 0,
        simulated_seconds: 0.0,
        errors: BTreeMap::new(),
        fallbacks: None,
        cost: Cost::default(),
    };
    let settings = match Settings::new(&scene, &changes) {
        Ok(s) => s,
        Err(e) => return refused(e.to_string()),
    };
    let opts = SessionOptions {
        progress: false,
        every: 1,
        hold: false,
    };
    let t0 = Instant::now();
    let mut session = Session::new(&scene, settings, opts);
    let summary = match session.run() {
        Ok(s) => s,
        Err(e) => return refused(e.to_string()),
    };
    let wall = t0.elapsed().as_secs_f64().max(summary.wall_seconds);
    let v = &summary.validation;
    let abs = |k: &str| v.get(k).map(|x| x.abs()).filter(|x| x.is_finite());
    let mut errors = BTreeMap::new();
    let mut put = |name: &str, val: Option<f64>| {
        if let Some(x) = val {
            errors.insert(name.to_string(), x);
        }
    };
    match p.family {
        Family::SquareDroplet => {
            put("curvature", abs("curvature_relative_error"));
            put("laplace_pressure", abs("pressure_relative_error"));
        }
        Family::OscillatingDroplet => {
            put("period", abs("period_relative_error"));
            put("decay", abs("decay_relative_error"));
        }
        Family::DamBreak => {
            put("front", abs("front_anchored_max_dz"));
            put("height", abs("height_max_dh"));
        }
        Family::EllipticalDrop => {
            put("semi_major", abs("semi_major_max_relative_error"));
            put("extent", abs("semi_major_extent_end_relative_error"));
        }
        Family::CentralDrop => {
            put("period", abs("period_relative_error"));
            put("semi_axis", abs("semi_axis_x_max_relative_error"));
            put("energy", abs("energy_relative_change"));
        }
        Family::TaylorGreen | Family::TaylorGreenJittered => {
            put("speed", abs("speed_l1_error_end"));
            put("decay", abs("decay_rate_relative_error"));
            put("pressure", abs("pressure_l1_error_end"));
        }
        Family::HydrostaticTank => {
            put("pressure", abs("pressure_l1_error"));
            put("floor_pressure", abs("floor_pressure_relative_error"));
            put("kinetic", abs("spurious_kinetic_energy"));
        }
        Family::Poiseuille | Family::Couette => {
            put("profile", abs("profile_l2_error_end"));
            let startup = (1..=4)
                .map(|k| abs(&format!("profile_l2_error_t{k}")))
                .collect::<Option<Vec<f64>>>()
                .map(|v| v.into_iter().fold(0.0, f64::max));
            put("startup", startup);
            put("shear", abs("wall_shear_stress_series_relative_error"));
        }
        Family::Smooth1d | Family::Smooth2d => unreachable!("a simulated family"),
    }
    let diverged = summary.ending == "diverged";
    if diverged {
        // a metric of a run that blew up measures the blow-up, not the scheme
        errors.clear();
    }
    let steps = summary.steps.max(1) as f64;
    Row {
        mode,
        point: *p,
        status: if diverged { "diverged" } else { "ok" }.into(),
        message: summary.divergence.clone(),
        particles: summary.particles,
        steps: summary.steps,
        simulated_seconds: summary.end_time,
        errors,
        fallbacks: None,
        cost: Cost {
            wall_seconds: wall,
            seconds_per_step: wall / steps,
            seconds_per_simulated_second: (summary.end_time > 0.0).then(|| wall / summary.end_time),
            particle_steps_per_second: summary.particles as f64 * steps / wall.max(1e-12),
            peak_memory_bytes: None,
            term_seconds: summary.term_seconds.clone(),
            threads: 1,
            repeats: 1,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plan_covers_every_scheme_kernel_level_and_h_and_numbers_its_points() {
        for mode in [Mode::Quick, Mode::Full] {
            let p = plan(mode);
            for (k, pt) in p.iter().enumerate() {
                assert_eq!(pt.id, k);
            }
            for family in Family::ALL {
                let g = grid(family, mode);
                assert!(
                    g.spacings.len() >= 3 && g.h_factors.len() >= 2,
                    "{family:?}"
                );
                let base = p
                    .iter()
                    .filter(|q| q.family == family && q.variant == Variant::Base)
                    .count();
                let growing = (0..g.spacings.len())
                    .filter_map(|l| g.growing_h(l))
                    .filter(|h| !g.h_factors.contains(h))
                    .count();
                assert_eq!(
                    base,
                    Scheme::ALL.len()
                        * Kernel::ALL.len()
                        * (g.spacings.len() * g.h_factors.len() + growing)
                );
            }
            // the optional terms each case builds, and only those
            let has = |f: Family, v: Variant| p.iter().any(|q| q.family == f && q.variant == v);
            assert!(has(Family::SquareDroplet, Variant::NoSurfaceTension));
            assert!(!has(Family::SquareDroplet, Variant::NoArtificialViscosity));
            assert!(has(Family::DamBreak, Variant::NoArtificialViscosity));
            assert!(has(Family::DamBreak, Variant::NoDensityDiffusion));
            assert!(!has(Family::DamBreak, Variant::NoSurfaceTension));
            // shifting where a flow disorders its particles; the wall models where there
            // are walls
            assert!(has(Family::TaylorGreen, Variant::Shifting));
            assert!(has(Family::DamBreak, Variant::Shifting));
            assert!(!has(Family::HydrostaticTank, Variant::Shifting));
            for v in [Variant::NoSlipWalls, Variant::DynamicWalls] {
                assert!(has(Family::HydrostaticTank, v) && has(Family::DamBreak, v));
                assert!(!has(Family::TaylorGreen, v));
            }
            // the channels' walls are no-slip: free-slip and dynamic are their variants
            for f in [Family::Poiseuille, Family::Couette] {
                assert!(has(f, Variant::FreeSlipWalls) && has(f, Variant::DynamicWalls));
                assert!(!has(f, Variant::NoSlipWalls) && !has(f, Variant::Shifting));
            }
            assert!(!has(Family::DamBreak, Variant::FreeSlipWalls));
        }
    }

    #[test]
    fn a_channel_point_runs_in_its_doubled_box_and_free_slip_walls_spoil_it() {
        // The quick study's coarsest Poiseuille point (20 spacings across, 24 along the
        // doubled period, 0.25 s) with the case's sph and quintic spline at h = 1.3Δx:
        // measured profile 0.71% off the series at the end, 0.67% at worst at Morris et
        // al.'s four times, the shear read by the fit 0.15% off the series' through the
        // same fit; the bounds sit 10% above. Free-slip walls let the fluid slide as a plug
        // (u = F t, twice u_ref by 0.25 s): measured 1.40 u_ref off, and no shear at all.
        let p = plan(Mode::Quick)
            .into_iter()
            .find(|p| {
                p.family == Family::Poiseuille
                    && p.scheme == Scheme::Sph
                    && p.kernel == Kernel::QuinticSpline
                    && p.level == 0
                    && p.h_factor == 1.3
                    && p.variant == Variant::Base
            })
            .expect("the point");
        let r = run_point(Mode::Quick, &p, 1, false);
        assert_eq!(r.status, "ok", "{:?}", r.message);
        assert_eq!(r.particles, 24 * 20);
        // the first step past the end (Δt = 5.3e-4 s, viscous)
        assert!(r.simulated_seconds >= 0.25 && r.simulated_seconds < 0.251);
        let e = &r.errors;
        assert!(e["profile"] < 0.0078, "{e:?}");
        assert!(e["startup"] < 0.0074, "{e:?}");
        assert!(e["shear"] < 0.0017, "{e:?}");
        let free = Point {
            variant: Variant::FreeSlipWalls,
            ..p
        };
        let f = run_point(Mode::Quick, &free, 1, false);
        assert!(
            f.errors["profile"] > 1.3 && f.errors["shear"] > 0.99,
            "{:?}",
            f.errors
        );
    }

    #[test]
    fn a_point_of_the_smooth_field_runs_and_reports_its_errors_and_cost() {
        // The quick study's 2D smooth field on jittered particles, cubic spline at
        // h = 1.2Δx, N = 16, 32, 64 per side: fpm reproduces linear fields, so its interior
        // value error is the O(h²) of the curvature — order 2 — and below sph's, whose
        // random particle volumes leave an error that does not fall with Δx.
        let points: Vec<Point> = plan(Mode::Quick)
            .into_iter()
            .filter(|p| {
                p.family == Family::Smooth2d
                    && p.kernel == Kernel::CubicSpline
                    && p.h_factor == 1.2
                    && p.variant == Variant::Base
            })
            .collect();
        let rows = |scheme: Scheme| -> Vec<Row> {
            let mut r: Vec<Row> = points
                .iter()
                .filter(|p| p.scheme == scheme)
                .map(|p| run_point(Mode::Quick, p, 1, false))
                .collect();
            r.sort_by_key(|r| r.point.level);
            r
        };
        let (fpm, sph) = (rows(Scheme::Fpm), rows(Scheme::Sph));
        assert_eq!(fpm.len(), 3);
        let r = &fpm[0];
        assert_eq!(r.status, "ok");
        assert_eq!(r.particles, 16 * 16);
        assert!(r.cost.seconds_per_step > 0.0 && r.cost.particle_steps_per_second > 0.0);
        for (k, _) in Family::Smooth2d.metrics() {
            let e = r.errors[*k];
            assert!(e.is_finite() && e >= 0.0, "{k}: {e}");
        }
        assert_eq!(sph.len(), 3);
        // fpm's error against sph's, level by level. Measured (seeded jitter, so these
        // are the numbers until the code changes): 0.0401 against 0.1065 (ratio 0.377),
        // 0.0113 against 0.1225 (0.092), 0.00297 against 0.1644 (0.018) — sph's error grows
        // with refinement, fpm's falls by ~4 per halving. Bounds 5–10% above each ratio.
        for ((f, s), bound) in fpm.iter().zip(&sph).zip([0.40, 0.10, 0.02]) {
            let (ef, es) = (f.errors["value_interior"], s.errors["value_interior"]);
            assert!(
                ef < bound * es,
                "level {}: fpm {ef} against sph {es}",
                f.point.level
            );
        }
        let sph_err = |k: usize| sph[k].errors["value_interior"];
        assert!(sph_err(2) > sph_err(0), "sph's error does not fall with Δx");
        let pts: Vec<(f64, f64)> = fpm
            .iter()
            .map(|r| (r.point.spacing.ln(), r.errors["value_interior"].ln()))
            .collect();
        let order = report::slope(&pts).expect("three levels");
        // measured 1.878: second order, short of 2 at these coarse levels (N = 16 has
        // a boundary band that is a large part of the patch); ±0.05 holds it there
        assert!((order - 1.878).abs() < 0.05, "fpm's value order {order}");
        // deterministic: the same errors again
        assert_eq!(run_point(Mode::Quick, &r.point, 1, false).errors, r.errors);
    }
}
