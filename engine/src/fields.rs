//! The per-particle fields, declared once: name, unit, description, colour scale, what
//! it costs, and how it is computed from the engine's arrays. Frames
//! ([`crate::frame::Frame`]), the rerun sink's components and colouring, the panel's
//! legend and the CSV output read this list; adding a field is one entry in [`FIELDS`]
//! (its computation is the entry's `value`).

use crate::physics::pressure::Operator;
use crate::scheme::{Consistency, Scheme};
use nalgebra::Vector2;
use serde::Serialize;

/// A per-particle field (see [`FIELDS`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
#[value(rename_all = "snake_case")]
pub enum Field {
    /// Pressure, Pa.
    Pressure,
    /// Density, kg/m³.
    Density,
    /// Speed |v|, m/s.
    Speed,
    /// Curvature, 1/m.
    Curvature,
    /// Zeroth-order consistency error.
    ZerothError,
    /// First-order consistency error.
    FirstError,
    /// Condition number of the correction.
    Condition,
    /// Free-surface flag.
    FreeSurface,
    /// Fallback flag.
    Fallback,
    /// Spray flag.
    Spray,
    /// |v − v_exact| against the case's exact flow, m/s.
    VelocityError,
    /// |p − p_exact| against the case's exact pressure, Pa (at the fluid and the walls).
    PressureError,
    /// Which operator turned the particle's pressure into its acceleration.
    PressureOperator,
    /// The error of the applied pressure operator on test fields.
    PressureGradientError,
    /// The error of the continuity term's velocity divergence on a linear velocity.
    DivergenceError,
    /// The error of the laminar viscous term's Laplacian on a quadratic velocity.
    LaplacianError,
}

/// How a field's values map to colours.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Scale {
    /// Linearly.
    Linear,
    /// By log10 (errors and condition numbers span decades).
    Log,
    /// A flag: 0 or 1.
    Flag,
}

/// What computing a field takes beyond the particle state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Cost {
    /// Read from the state.
    State,
    /// The free-surface detection (a pass over the pairs, unless the step made one).
    Surface,
    /// The surface band's curvature (unless the scene's surface tension computes it).
    Curvature,
    /// One moment matrix and solve per particle ([`crate::scheme::Approximation::consistency`]).
    Consistency,
    /// The case's exact velocity or pressure at every particle (cases with an exact
    /// solution).
    Exact,
    /// The step's own pressure operator run on two test fields (a constant and a linear
    /// pressure): two passes of it ([`crate::physics::pressure::applied`]).
    AppliedPressure,
    /// The step's own continuity pass run on three test velocities (a linear field and
    /// the two constant ones): three passes of it.
    AppliedDivergence,
    /// The step's own laminar viscous term run on a quadratic velocity and the two
    /// linear ones that centre it: three passes of it.
    AppliedLaplacian,
}

impl Cost {
    /// Is it one of the applied operators' test passes (a few passes of a term per frame:
    /// the fields a recording carries only when asked, [`FieldSet::RECORDED`])?
    pub const fn is_applied(self) -> bool {
        matches!(
            self,
            Cost::AppliedPressure | Cost::AppliedDivergence | Cost::AppliedLaplacian
        )
    }
}

/// The engine's arrays at one fluid slot, from which a field's value is computed.
#[derive(Clone, Copy)]
pub struct Sample<'a> {
    /// Density, kg/m³.
    pub density: f64,
    /// Pressure, Pa.
    pub pressure: f64,
    /// Velocity, m/s.
    pub velocity: Vector2<f64>,
    /// Curvature, 1/m (NaN outside the band).
    pub curvature: f64,
    /// Free-surface flag.
    pub free_surface: bool,
    /// Spray flag.
    pub spray: bool,
    /// The approximation's consistency at the particle (when a field needs it).
    pub consistency: Option<&'a Consistency>,
    /// The case's exact velocity at the particle (when a field needs it and the case has
    /// one).
    pub exact_velocity: Option<Vector2<f64>>,
    /// The scheme in use.
    pub scheme: Scheme,
    /// The applied pressure operator at the particle and its error (when a field needs
    /// them).
    pub applied: Option<(Operator, f64)>,
    /// The error of the continuity term's divergence at the particle (when a field needs
    /// it).
    pub divergence_error: Option<f64>,
    /// The error of the viscous term's Laplacian at the particle (when a field needs it).
    pub laplacian_error: Option<f64>,
    /// The case's exact pressure at the particle (when a field needs it and the case has
    /// one).
    pub exact_pressure: Option<f64>,
}

/// The engine's arrays at one wall particle, from which a field's wall value is computed.
#[derive(Clone, Copy)]
pub struct WallSample {
    /// The pressure the wall model gave it, Pa.
    pub pressure: f64,
    /// Its density, kg/m³.
    pub density: f64,
    /// Its prescribed velocity, m/s (0 but on a moving side).
    pub velocity: Vector2<f64>,
    /// Has it a fluid particle within its support (does the fluid see it)? A dry wall
    /// particle's values enter no sum.
    pub wet: bool,
    /// The case's exact pressure at it (when a field needs it and the case has one).
    pub exact_pressure: Option<f64>,
}

impl WallSample {
    /// `v` where the fluid sees the wall particle, else NaN (grey: a value no sum takes).
    pub fn seen(&self, v: f64) -> f64 {
        if self.wet { v } else { f64::NAN }
    }
}

/// What [`FIELDS`] says of a field.
#[derive(Clone, Copy)]
pub struct FieldInfo {
    /// The field.
    pub field: Field,
    /// Its name on the command line, in recordings and CSV columns.
    pub name: &'static str,
    /// Its unit ("" for dimensionless, "flag" for flags).
    pub unit: &'static str,
    /// One line on what it is.
    pub description: &'static str,
    /// Its colour scale.
    pub scale: Scale,
    /// What it costs.
    pub cost: Cost,
    /// Its value at a particle (flags: 0 or 1; NaN where undefined).
    pub value: fn(&Sample<'_>) -> f64,
    /// Its value at a wall particle, for the fields a wall model computes (None: the field
    /// is the fluid's only; the walls are drawn grey). NaN at a wall particle that no
    /// fluid particle sees ([`WallSample::seen`]).
    pub wall: Option<fn(&WallSample) -> f64>,
}

/// |p − p_exact|, NaN without an exact pressure.
fn pressure_error(p: f64, exact: Option<f64>) -> f64 {
    exact.map_or(f64::NAN, |e| (p - e).abs())
}

fn flag(b: bool) -> f64 {
    if b { 1.0 } else { 0.0 }
}

fn consistency(s: &Sample<'_>, f: impl Fn(&Consistency) -> f64) -> f64 {
    s.consistency.map_or(f64::NAN, f)
}

/// Every field, in the order menus list them.
pub const FIELDS: [FieldInfo; 16] = [
    FieldInfo {
        field: Field::Pressure,
        name: "pressure",
        unit: "Pa",
        description: "pressure from the Tait equation of state",
        scale: Scale::Linear,
        cost: Cost::State,
        value: |s| s.pressure,
        wall: Some(|w| w.seen(w.pressure)),
    },
    FieldInfo {
        field: Field::Density,
        name: "density",
        unit: "kg/m³",
        description: "density from the continuity equation",
        scale: Scale::Linear,
        cost: Cost::State,
        value: |s| s.density,
        wall: Some(|w| w.seen(w.density)),
    },
    FieldInfo {
        field: Field::Speed,
        name: "speed",
        unit: "m/s",
        description: "speed |v| (at a wall particle its prescribed speed: a sliding plate's)",
        scale: Scale::Linear,
        cost: Cost::State,
        value: |s| s.velocity.norm(),
        wall: Some(|w| w.seen(w.velocity.norm())),
    },
    FieldInfo {
        field: Field::Curvature,
        name: "curvature",
        unit: "1/m",
        description: "curvature of the surface band (grey where not computed)",
        scale: Scale::Linear,
        cost: Cost::Curvature,
        value: |s| s.curvature,
        wall: None,
    },
    FieldInfo {
        field: Field::ZerothError,
        name: "zeroth_error",
        unit: "",
        description: "zeroth-order consistency error max(|<1> − 1|, h|<grad 1>|) of the scheme",
        scale: Scale::Log,
        cost: Cost::Consistency,
        value: |s| consistency(s, |c| c.zeroth),
        wall: None,
    },
    FieldInfo {
        field: Field::FirstError,
        name: "first_error",
        unit: "",
        description: "first-order consistency error: the worst of |<ξ>| and |h<grad ξ> − I|",
        scale: Scale::Log,
        cost: Cost::Consistency,
        value: |s| consistency(s, |c| c.first_value.max(c.first_grad)),
        wall: None,
    },
    FieldInfo {
        field: Field::Condition,
        name: "condition",
        unit: "",
        description: "1-norm condition number of the correction used",
        scale: Scale::Log,
        cost: Cost::Consistency,
        value: |s| consistency(s, |c| c.cond),
        wall: None,
    },
    FieldInfo {
        field: Field::FreeSurface,
        name: "free_surface",
        unit: "flag",
        description: "on the free surface (div r < 1.5)",
        scale: Scale::Flag,
        cost: Cost::Surface,
        value: |s| flag(s.free_surface),
        wall: None,
    },
    FieldInfo {
        field: Field::Fallback,
        name: "fallback",
        unit: "flag",
        description: "the correction fell back to a simpler scheme",
        scale: Scale::Flag,
        cost: Cost::Consistency,
        value: |s| consistency(s, |c| flag(c.used != s.scheme)),
        wall: None,
    },
    FieldInfo {
        field: Field::Spray,
        name: "spray",
        unit: "flag",
        description: "flies in a spray cluster",
        scale: Scale::Flag,
        cost: Cost::State,
        value: |s| flag(s.spray),
        wall: None,
    },
    FieldInfo {
        field: Field::VelocityError,
        name: "velocity_error",
        unit: "m/s",
        description: "|v − v_exact| against the case's exact flow (the exact cases only)",
        scale: Scale::Log,
        cost: Cost::Exact,
        value: |s| {
            s.exact_velocity
                .map_or(f64::NAN, |u| (s.velocity - u).norm())
        },
        wall: None,
    },
    FieldInfo {
        field: Field::PressureError,
        name: "pressure_error",
        unit: "Pa",
        description: "|p − p_exact| against the case's exact pressure (the hydrostatic tank's \
                      ρ0 g (H − y)); at a wall particle the pressure its wall model \
                      extrapolated from the fluid (NaN where no fluid sees it)",
        scale: Scale::Log,
        cost: Cost::Exact,
        value: |s| pressure_error(s.pressure, s.exact_pressure),
        wall: Some(|w| w.seen(pressure_error(w.pressure, w.exact_pressure))),
    },
    FieldInfo {
        field: Field::PressureOperator,
        name: "pressure_operator",
        unit: "",
        description: "the operator the step turned pressure into acceleration with: 0 the \
                      scheme's corrected gradient, 1 the symmetric SPH form, 2 a fallback",
        scale: Scale::Linear,
        cost: Cost::AppliedPressure,
        value: |s| s.applied.map_or(f64::NAN, |(op, _)| op.code()),
        wall: None,
    },
    FieldInfo {
        field: Field::PressureGradientError,
        name: "pressure_gradient_error",
        unit: "",
        description: "error of the applied −grad p/ρ (the step's own operator) on a constant and \
                      a linear pressure: max(h|grad 1|, |grad(b·x) − b|/|b|)",
        scale: Scale::Log,
        cost: Cost::AppliedPressure,
        value: |s| s.applied.map_or(f64::NAN, |(_, e)| e),
        wall: None,
    },
    FieldInfo {
        field: Field::DivergenceError,
        name: "divergence_error",
        unit: "",
        description: "error of the continuity term's div v (the step's own pass) on a linear \
                      velocity A(x − x_i): |<div v> − tr A|/|A|",
        scale: Scale::Log,
        cost: Cost::AppliedDivergence,
        value: |s| s.divergence_error.unwrap_or(f64::NAN),
        wall: None,
    },
    FieldInfo {
        field: Field::LaplacianError,
        name: "laplacian_error",
        unit: "",
        description: "error of the laminar viscous term's Laplacian of v (the step's own pass and form) \
                      on the quadratic velocity ((y − y_i)², (x − x_i)²): |<lap v> − (2, 2)|/|(2, 2)| \
                      (NaN without a laminar viscosity)",
        scale: Scale::Log,
        cost: Cost::AppliedLaplacian,
        value: |s| s.laplacian_error.unwrap_or(f64::NAN),
        wall: None,
    },
];

impl Field {
    /// Every field, in the order of [`FIELDS`].
    pub const ALL: [Field; 16] = {
        let mut all = [Field::Pressure; 16];
        let mut k = 0;
        while k < FIELDS.len() {
            all[k] = FIELDS[k].field;
            k += 1;
        }
        all
    };

    /// What [`FIELDS`] says of this field.
    pub fn info(self) -> &'static FieldInfo {
        &FIELDS[self as usize]
    }

    /// Its name (see [`FieldInfo::name`]).
    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// The field called `name`.
    pub fn from_name(name: &str) -> Option<Field> {
        Field::ALL.into_iter().find(|f| f.name() == name)
    }
}

impl std::fmt::Display for Field {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A set of fields (which a frame carries).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct FieldSet(u32);

impl FieldSet {
    /// No field.
    pub const NONE: FieldSet = FieldSet(0);
    /// Every field.
    pub const ALL: FieldSet = FieldSet((1 << FIELDS.len()) - 1);
    /// The applied operators' error fields ([`Cost::is_applied`]).
    pub const APPLIED: FieldSet = {
        let (mut bits, mut k) = (0, 0);
        while k < FIELDS.len() {
            if FIELDS[k].cost.is_applied() {
                bits |= 1 << k;
            }
            k += 1;
        }
        FieldSet(bits)
    };
    /// What a recording and `--csv` carry unless asked for more: every field but the
    /// applied operators' errors, whose test passes cost a recorded dam break about a
    /// sixth of its run (`sphlab run --applied-errors` adds them; a colour field is always
    /// carried).
    pub const RECORDED: FieldSet = FieldSet(FieldSet::ALL.0 & !FieldSet::APPLIED.0);

    /// The set of these fields.
    pub fn of(fields: &[Field]) -> FieldSet {
        fields.iter().fold(FieldSet::NONE, |s, &f| s.with(f))
    }

    /// This set with `f`.
    pub fn with(self, f: Field) -> FieldSet {
        FieldSet(self.0 | 1 << f as u32)
    }

    /// Both sets' fields.
    pub fn union(self, other: FieldSet) -> FieldSet {
        FieldSet(self.0 | other.0)
    }

    /// Is `f` in the set?
    pub fn contains(self, f: Field) -> bool {
        self.0 & (1 << f as u32) != 0
    }

    /// The fields in the set, in registry order.
    pub fn iter(self) -> impl Iterator<Item = Field> {
        Field::ALL.into_iter().filter(move |&f| self.contains(f))
    }

    /// Does a field of the set cost `cost`?
    pub fn needs(self, cost: Cost) -> bool {
        self.iter().any(|f| f.info().cost == cost)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_registry_lists_each_field_once_in_enum_order() {
        for (k, info) in FIELDS.iter().enumerate() {
            assert_eq!(info.field as usize, k, "{}", info.name);
            assert_eq!(Field::from_name(info.name), Some(info.field));
            assert_eq!(info.field.info().name, info.name);
        }
        use clap::ValueEnum;
        for f in Field::value_variants() {
            assert_eq!(f.to_possible_value().unwrap().get_name(), f.name());
        }
        let s = FieldSet::of(&[Field::Spray, Field::Pressure]);
        assert_eq!(
            s.iter().collect::<Vec<_>>(),
            [Field::Pressure, Field::Spray]
        );
        assert!(!s.needs(Cost::Consistency) && FieldSet::ALL.needs(Cost::Consistency));
        assert_eq!(FieldSet::ALL.iter().count(), FIELDS.len());
    }
}
