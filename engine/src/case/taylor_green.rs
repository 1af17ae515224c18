//! The Taylor–Green vortex in a periodic square box of side L (k = 2π/L): the exact
//! decaying solution of the Navier–Stokes equations,
//!
//! ```text
//! u = −U e^{bt} cos kx sin ky,  v = U e^{bt} sin kx cos ky,
//! p = −ρ0 U² e^{2bt} (cos 2kx + cos 2ky)/4,  b = −2νk² (= −8π²/Re for L = 1, Re = UL/ν)
//! ```
//!
//! measured as the SPH literature reports it: the L1 error of the speed (and of the
//! velocity) over the particles divided by the mean exact speed, the decay rate of the
//! largest speed against b (a least-squares fit of ln max|v| against t), and the L1
//! pressure error after each side's mean is removed (a weakly compressible pressure
//! carries a constant offset the exact one does not), divided by the largest exact
//! pressure ρ0 U² e^{2bt}/2.

use super::{Case, Line, LineValue, Observed, Plot, SeriesMap};
use crate::frame::Metrics;
use crate::scene::{Initial, Scene};
use nalgebra::Vector2;
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// A Taylor–Green vortex.
pub struct TaylorGreen {
    /// The box's corner and k = 2π/L.
    corner: Vector2<f64>,
    k: f64,
    /// U, ρ0 and the exact decay rate b = −2νk².
    speed: f64,
    rho: f64,
    b: f64,
}

impl TaylorGreen {
    /// The case of a scene whose initial flow is the vortex (`[initial] flow =
    /// "taylor_green"`, which asks for a square box periodic along both axes).
    pub fn build(scene: &Scene) -> Result<Box<dyn Case>, String> {
        let f = &scene.file;
        let (Some(Initial::TaylorGreen { speed }), Some(d)) = (&f.initial, &f.domain) else {
            return Err("taylor_green starts from its exact flow: give [initial] flow = \"taylor_green\" and a periodic [domain]".into());
        };
        if f.physics.gravity.is_some()
            || f.physics.surface_tension.is_some()
            || f.physics.central.is_some()
        {
            return Err("the exact vortex has no gravity, surface tension or central force".into());
        }
        let nu = f.material.viscosity / f.material.density;
        if nu <= 0.0 {
            return Err("the vortex decays by its viscosity: give material.viscosity > 0".into());
        }
        let k = 2.0 * PI / (d.max[0] - d.min[0]);
        Ok(Box::new(TaylorGreen {
            corner: Vector2::from(d.min),
            k,
            speed: *speed,
            rho: f.material.density,
            b: -2.0 * nu * k * k,
        }))
    }

    /// The exact velocity and pressure at x and t.
    pub fn exact(&self, x: Vector2<f64>, t: f64) -> (Vector2<f64>, f64) {
        let (a, c) = (
            self.k * (x.x - self.corner.x),
            self.k * (x.y - self.corner.y),
        );
        let e = (self.b * t).exp();
        let u = Vector2::new(-a.cos() * c.sin(), a.sin() * c.cos()) * (self.speed * e);
        let p = -0.25 * self.rho * (self.speed * e).powi(2) * ((2.0 * a).cos() + (2.0 * c).cos());
        (u, p)
    }
}

/// The mean of a slice (0 when empty).
fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { 0.0 } else { s / n as f64 }
}

impl Case for TaylorGreen {
    fn measure(&mut self, sim: &dyn Observed, m: &mut Metrics) {
        let f = sim.fluid();
        let t = sim.time();
        let exact: Vec<(Vector2<f64>, f64)> = f.x.iter().map(|x| self.exact(*x, t)).collect();
        let mean_speed = mean(exact.iter().map(|(u, _)| u.norm()));
        let speed = mean(
            f.v.iter()
                .zip(&exact)
                .map(|(v, (u, _))| (v.norm() - u.norm()).abs()),
        );
        let velocity = mean(f.v.iter().zip(&exact).map(|(v, (u, _))| (v - u).norm()));
        m.set("speed_l1_error", speed / mean_speed);
        m.set("velocity_l1_error", velocity / mean_speed);
        let vmax = f.v.iter().map(|v| v.norm()).fold(0.0, f64::max);
        m.set("max_speed", vmax);
        m.set("max_speed_exact", self.speed * (self.b * t).exp());
        let (pm, pe) = (mean(f.p.iter().copied()), mean(exact.iter().map(|e| e.1)));
        let p_err = mean(
            f.p.iter()
                .zip(&exact)
                .map(|(p, (_, e))| ((p - pm) - (e - pe)).abs()),
        );
        let p_max = 0.5 * self.rho * (self.speed * (self.b * t).exp()).powi(2);
        m.set("pressure_l1_error", p_err / p_max);
    }

    fn exact_velocity(&self, x: Vector2<f64>, t: f64) -> Option<Vector2<f64>> {
        Some(self.exact(x, t).0)
    }

    fn plots(&self, sim: &dyn Observed) -> Vec<Plot> {
        let end = sim.scene().file.time.end;
        let decay: Vec<(f64, f64)> = (0..=200)
            .map(|i| {
                let t = end * i as f64 / 200.0;
                (t, self.speed * (self.b * t).exp())
            })
            .collect();
        vec![
            Plot {
                id: "max_speed".into(),
                title: "largest speed, m/s".into(),
                lines: vec![
                    Line::metric("simulation", "max |v| (m/s)", "max_speed", 1.0),
                    Line::reference("exact", "U e^{bt} (m/s)", LineValue::Points(decay)),
                ],
            },
            Plot {
                id: "vortex_errors".into(),
                title: "L1 errors against the exact vortex".into(),
                lines: vec![
                    Line::metric("speed", "speed / mean exact speed", "speed_l1_error", 1.0),
                    Line::metric(
                        "velocity",
                        "velocity / mean exact speed",
                        "velocity_l1_error",
                        1.0,
                    ),
                    Line::metric(
                        "pressure",
                        "pressure − mean / max exact",
                        "pressure_l1_error",
                        1.0,
                    ),
                ],
            },
        ]
    }

    fn validate(&self, series: &SeriesMap, _end: f64, out: &mut BTreeMap<String, f64>) {
        let get = |n: &str| series.get(n).cloned().unwrap_or_default();
        for name in ["speed_l1_error", "velocity_l1_error", "pressure_l1_error"] {
            let s = get(name);
            if let Some(&last) = s.value.last() {
                out.insert(format!("{name}_end"), last);
                // the start's errors are the lattice's sampling of the exact field: the
                // largest over the run after it
                let worst = s.value.iter().skip(1).copied().fold(0.0, f64::max);
                out.insert(format!("{name}_max"), worst);
            }
        }
        // the decay rate: least squares of ln max|v| against t
        let s = get("max_speed");
        let pts: Vec<(f64, f64)> =
            s.t.iter()
                .zip(&s.value)
                .filter(|(_, v)| **v > 0.0)
                .map(|(t, v)| (*t, v.ln()))
                .collect();
        if pts.len() >= 2 {
            let (mt, ml) = (mean(pts.iter().map(|p| p.0)), mean(pts.iter().map(|p| p.1)));
            let sxy: f64 = pts.iter().map(|p| (p.0 - mt) * (p.1 - ml)).sum();
            let sxx: f64 = pts.iter().map(|p| (p.0 - mt) * (p.0 - mt)).sum();
            let rate = sxy / sxx;
            out.insert("decay_rate".into(), rate);
            out.insert("decay_rate_exact".into(), self.b);
            out.insert("decay_rate_relative_error".into(), rate / self.b - 1.0);
        }
    }
}
