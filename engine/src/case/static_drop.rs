//! A drop relaxing to a circle (the square drop): over the last quarter of the run, the
//! mean curvature of its surface against 1/R and its interior pressure against the
//! Laplace pressure σ/R (Young–Laplace), and its roundness (mode 4).

use super::droplet::{Drop, energy_growth};
use super::{Case, Observed, Plot, SeriesMap};
use crate::frame::Metrics;
use crate::scene::Scene;
use crate::validation;
use std::collections::BTreeMap;

/// A drop at rest.
pub struct StaticDrop {
    drop: Drop,
}

impl StaticDrop {
    /// The case of a scene with surface tension.
    pub fn build(scene: &Scene) -> Result<Box<dyn Case>, String> {
        Ok(Box::new(StaticDrop {
            drop: Drop::of(scene)?,
        }))
    }
}

impl Case for StaticDrop {
    fn needs_surface(&self) -> bool {
        true
    }

    fn measure(&mut self, sim: &dyn Observed, m: &mut Metrics) {
        self.drop.measure(sim, m);
    }

    fn plots(&self, _sim: &dyn Observed) -> Vec<Plot> {
        self.drop.plots()
    }

    fn validate(&self, series: &SeriesMap, end: f64, out: &mut BTreeMap<String, f64>) {
        let get = |n: &str| series.get(n).cloned().unwrap_or_default();
        let (r, sigma) = (self.drop.radius, self.drop.sigma);
        let from = 0.75 * end;
        let kappa = validation::tail_mean(&get("mean_surface_curvature"), from);
        let kstd = validation::tail_mean(&get("surface_curvature_std"), from);
        let p = validation::tail_mean(&get("interior_pressure"), from);
        out.insert("curvature_mean".into(), kappa);
        out.insert("curvature_target".into(), 1.0 / r);
        out.insert("curvature_relative_error".into(), kappa * r - 1.0);
        out.insert("curvature_relative_scatter".into(), kstd / kappa);
        out.insert("interior_pressure".into(), p);
        out.insert("laplace_pressure".into(), sigma / r);
        out.insert("pressure_relative_error".into(), p / (sigma / r) - 1.0);
        if let Some(m4) = get("mode4_amplitude").value.last() {
            out.insert("mode4_over_radius".into(), m4 / r);
        }
        // the last frame's mode 4 can catch a residual oscillation at a node: the RMS over
        // the last quarter is the steadier statistic
        out.insert(
            "mode4_tail_rms_over_radius".into(),
            validation::tail_rms(&get("mode4_amplitude"), from) / r,
        );
        energy_growth(&get("total_energy"), out);
    }
}
