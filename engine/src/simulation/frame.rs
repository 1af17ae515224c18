//! Frames: the fields asked for, in particle-id order, and the engine's metrics.

use super::Simulation;
use super::state::slot_of_id;
use crate::fields::{Cost, FieldSet, Sample};
use crate::frame::{Frame, Metrics};
use crate::scheme::Probe;
use nalgebra::Vector2;
use rayon::prelude::*;

/// A case's exact velocity at x and t (None where it has none).
pub type ExactVelocity<'a> = dyn Fn(Vector2<f64>, f64) -> Option<Vector2<f64>> + 'a;

impl Simulation {
    /// A frame of the current state with `fields` (see [`crate::fields`]): only what they
    /// need is computed — the consistency error costs a moment matrix per particle, the
    /// free-surface flags a pass over the pairs when the step made none. With `surface`
    /// the surface flags and the curvature are brought up to date even if no field shows
    /// them (a case that measures the surface reads them, [`Simulation::fluid`]); so they
    /// are with the curvature setting on.
    pub fn frame(&mut self, fields: FieldSet, surface: bool) -> Frame {
        self.frame_with(fields, surface, None)
    }

    /// [`Simulation::frame`] with the case's exact velocity `exact(x, t)` for the fields
    /// that compare with it ([`Cost::Exact`]; without it they are NaN).
    pub fn frame_with(
        &mut self,
        fields: FieldSet,
        surface: bool,
        exact: Option<&ExactVelocity<'_>>,
    ) -> Frame {
        let curvature = surface || self.settings.curvature || fields.needs(Cost::Curvature);
        if (curvature || fields.needs(Cost::Surface)) && !self.ws.surface.fresh {
            self.detect_surface("diagnostics");
        }
        if curvature && self.model.surface_tension.is_none() {
            self.near_surface("diagnostics");
            self.curvature_band(None, None, "diagnostics");
            // a band for a frame only: its buffers are not kept until the next frame
            // (the dam break's at 200,000 particles held 2.7 MB of them through its
            // recording's peak)
            self.ws.band = Default::default();
        }
        let consistency = fields.needs(Cost::Consistency).then(|| {
            let f = self.state.d.fields(
                self.settings.kernel,
                &self.ws.nb,
                self.settings.backend(),
                self.space,
            );
            let (cloud, approx) = (f.cloud(), self.settings.approximation());
            self.times.time("diagnostics", || {
                let probe = Probe::of(&cloud);
                (0..f.n_fluid)
                    .into_par_iter()
                    .map(|i| approx.consistency(&cloud, &probe, i))
                    .collect::<Vec<_>>()
            })
        });
        let t = self.state.time;
        let exact: Option<Vec<Option<Vector2<f64>>>> =
            exact.filter(|_| fields.needs(Cost::Exact)).map(|e| {
                self.state.d.x[..self.state.d.n_fluid]
                    .iter()
                    .map(|x| e(*x, t))
                    .collect()
            });
        let slot = slot_of_id(&self.state.id);
        let d = &self.state.d;
        let (s, spray) = (&self.ws.surface, self.ws.spray.flags());
        let scheme = self.settings.scheme;
        let sample = |k: usize| Sample {
            density: d.rho[k],
            pressure: d.p[k],
            velocity: d.v[k],
            curvature: s.curvature[k],
            free_surface: s.flags[k],
            spray: spray[k],
            consistency: consistency.as_ref().map(|c| &c[k]),
            exact_velocity: exact.as_ref().and_then(|e| e[k]),
            scheme,
        };
        let values = fields
            .iter()
            .map(|field| {
                let value = field.info().value;
                (field, slot.iter().map(|&k| value(&sample(k))).collect())
            })
            .collect();
        let by_id = |v: &[Vector2<f64>]| slot.iter().map(|&k| v[k]).collect::<Vec<_>>();
        let last = self.state.last;
        Frame {
            step: self.state.step,
            time: self.state.time,
            dt: last.dt,
            limit: last.limit,
            approximation: self.settings.approximation(),
            spacing: self.settings.spacing,
            h: self.settings.h(),
            position: by_id(&d.x),
            velocity: by_id(&d.v),
            fields: values,
            walls: self.walls.clone(),
            domain: self
                .scene
                .file
                .domain
                .as_ref()
                .map(|d| [Vector2::from(d.min), Vector2::from(d.max)]),
            metrics: self.metrics(&slot),
        }
    }

    /// The engine's metrics (see [`Metrics`]); `slot` is the slot of each particle id.
    pub(super) fn metrics(&self, slot: &[usize]) -> Metrics {
        let nf = self.state.d.n_fluid;
        let d = &self.state.d;
        let mut m = Metrics::default();
        m.set(
            "kinetic_energy",
            (0..nf)
                .map(|i| 0.5 * d.mass[i] * d.v[i].norm_squared())
                .sum(),
        );
        // conserved quantities are summed in particle-id order, so the slot order of the
        // sort cannot change their rounding
        m.set("total_mass", slot.iter().map(|&k| d.mass[k]).sum());
        m.set(
            "fluid_volume",
            slot.iter().map(|&k| d.mass[k] / d.rho[k]).sum(),
        );
        let momentum: Vector2<f64> = slot.iter().map(|&k| d.v[k] * d.mass[k]).sum();
        m.set("momentum_x", momentum.x);
        m.set("momentum_y", momentum.y);
        m.set("fallbacks", self.ws.fallbacks as f64);
        m.set("spray", self.ws.spray.members().len() as f64);
        if let Some(t) = &self.book.tank {
            let tol = 0.5 * self.settings.spacing;
            let (escaped, overtopped) = t.outside(&d.x[..nf], &self.state.id, tol);
            m.set("escaped", escaped as f64);
            m.set("overtopped", overtopped as f64);
        }
        m
    }
}
