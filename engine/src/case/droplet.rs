//! What the two drop cases measure alike: the surface's curvature, the interior pressure,
//! the shape's modes and the surface energy, with Young–Laplace's references.

use super::{Line, LineValue, Observed, Plot};
use crate::diagnostics;
use crate::frame::Metrics;
use crate::scene::Scene;

/// A drop's equivalent radius and surface tension.
#[derive(Clone, Copy, Debug)]
pub(super) struct Drop {
    /// Equivalent radius R = √(A/π), m.
    pub radius: f64,
    /// Surface tension σ, N/m.
    pub sigma: f64,
}

impl Drop {
    /// A scene's drop (it must model surface tension).
    pub fn of(scene: &Scene) -> Result<Drop, String> {
        let sigma = scene
            .file
            .physics
            .surface_tension
            .ok_or("a droplet validation needs physics.surface_tension")?;
        Ok(Drop {
            radius: scene.equivalent_radius(),
            sigma,
        })
    }

    /// The drop's metrics: `mean_surface_curvature`, `surface_curvature_std`,
    /// `interior_pressure`, `surface_energy` (σ × the surface polygon's perimeter),
    /// `total_energy` (that plus the kinetic energy), `mode2_amplitude`,
    /// `mode2_quadrupole`, `mode4_amplitude`, `mean_surface_radius`.
    pub fn measure(&self, sim: &dyn Observed, m: &mut Metrics) {
        let f = sim.fluid();
        let d = diagnostics::droplet(f.x, f.mass, f.p, f.surface, f.curvature, self.radius);
        m.set("mean_surface_curvature", d.mean_curvature);
        m.set("surface_curvature_std", d.curvature_std);
        m.set("interior_pressure", d.interior_pressure);
        let surface = self.sigma * d.perimeter;
        m.set("surface_energy", surface);
        if let Some(k) = m.get("kinetic_energy") {
            m.set("total_energy", surface + k);
        }
        m.set("mode2_amplitude", d.mode2_cos);
        m.set("mode2_quadrupole", d.mode2_quadrupole);
        m.set("mode4_amplitude", d.mode4);
        m.set("mean_surface_radius", d.mean_radius);
    }

    /// Curvature against 1/R, interior pressure against σ/R, and the shape modes.
    pub fn plots(&self) -> Vec<Plot> {
        let r = self.radius;
        vec![
            Plot {
                id: "surface_curvature".into(),
                title: "mean surface curvature, 1/m".into(),
                lines: vec![
                    Line::metric(
                        "simulation",
                        "mean surface curvature (1/m)",
                        "mean_surface_curvature",
                        1.0,
                    ),
                    Line::reference("young_laplace", "1/R (1/m)", LineValue::Constant(1.0 / r)),
                ],
            },
            Plot {
                id: "interior_pressure".into(),
                title: "interior pressure, Pa".into(),
                lines: vec![
                    Line::metric(
                        "simulation",
                        "interior pressure (Pa)",
                        "interior_pressure",
                        1.0,
                    ),
                    Line::reference("laplace", "σ/R (Pa)", LineValue::Constant(self.sigma / r)),
                ],
            },
            Plot {
                id: "shape_modes".into(),
                title: "shape modes, % of R".into(),
                lines: vec![
                    Line::metric(
                        "mode2",
                        "mode 2, mass quadrupole (% of R)",
                        "mode2_quadrupole",
                        100.0 / r,
                    ),
                    Line::metric(
                        "mode4",
                        "mode 4, surface radius (% of R)",
                        "mode4_amplitude",
                        100.0 / r,
                    ),
                ],
            },
        ]
    }
}

/// The growth of kinetic + surface energy over its initial value (a drop without forcing
/// must not gain energy): `energy_relative_growth`.
pub(super) fn energy_growth(
    e: &crate::validation::Series,
    out: &mut std::collections::BTreeMap<String, f64>,
) {
    if let Some(&e0) = e.value.first() {
        let max = e.value.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        out.insert("energy_relative_growth".into(), (max - e0) / e0);
    }
}
