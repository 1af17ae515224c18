//! Channel flows between two plates a distance L apart, periodic along x, from rest
//! (Morris, Fox & Zhu 1997, their eqs. 22 and 23), with u_x(y, t) for y from the bottom
//! plate:
//!
//! ```text
//! Poiseuille (body force F along x, both plates at rest):
//!   u = F y (L − y)/(2ν) − Σ_{n odd} 4 F L²/(ν π³ n³) sin(nπy/L) e^{−n²π²νt/L²}
//! Couette (the top plate sliding at U):
//!   u = U y/L + Σ_{n ≥ 1} 2U (−1)ⁿ/(nπ) sin(nπy/L) e^{−n²π²νt/L²}
//! ```
//!
//! measured as the velocity profile's L2 error over the fluid particles,
//! √(mean |v − u|²) over the reference speed (u_max = F L²/(8ν) or U), and the wall shear
//! stress μ ∂u/∂y at the bottom plate from a least-squares quadratic in y, against its
//! exact ρ F L/2 or μ U/L at steady state.

use super::{Case, Line, LineValue, Observed, Plot, SeriesMap};
use crate::frame::Metrics;
use crate::scene::{Scene, Side};
use nalgebra::Vector2;
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// What drives the channel.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Drive {
    /// A body force F along x, m/s².
    Force(f64),
    /// The top plate sliding at U, m/s.
    Plate(f64),
}

/// A channel flow.
pub struct Channel {
    drive: Drive,
    /// The bottom plate's y and the plates' distance L, m.
    bottom: f64,
    width: f64,
    /// ν and μ.
    nu: f64,
    mu: f64,
}

/// The series' terms are summed while e^{−n²π²νt/L²} is above this (the sum's
/// round-off); at t = 0 the flow is at rest.
const CUTOFF: f64 = 1e-17;

/// The frames' times at which the start-up is reported, in units of L²/ν (Morris et al.'s
/// figure: 0.0225, 0.045, 0.1125 and 0.225 s for L = 1 mm, ν = 1e-6 m²/s).
pub const REPORTED: [f64; 4] = [0.0225, 0.045, 0.1125, 0.225];

/// L²/ν of Morris et al.'s channels (L = 1 mm, ν = 1e-6 m²/s), s.
const MORRIS_TIME: f64 = 1.0;

impl Channel {
    /// The Poiseuille case of a scene: a box periodic along x with no-slip walls at its
    /// bottom and top, at rest, and gravity along x as the driving force.
    pub fn poiseuille(scene: &Scene) -> Result<Box<dyn Case>, String> {
        let g = scene.file.physics.gravity.unwrap_or([0.0, 0.0]);
        if g[1] != 0.0 || g[0] == 0.0 {
            return Err("poiseuille is driven by physics.gravity along x: give [F, 0]".into());
        }
        Self::build(scene, Drive::Force(g[0]), "poiseuille")
    }

    /// The Couette case of a scene: a box periodic along x with no-slip walls at its
    /// bottom and top, the top sliding along x, no body force.
    pub fn couette(scene: &Scene) -> Result<Box<dyn Case>, String> {
        let w = scene.file.walls.as_ref();
        let u = w.map_or(Vector2::zeros(), |w| w.velocity_of(Side::Top));
        let still = w.is_some_and(|w| w.velocity_of(Side::Bottom) == Vector2::zeros());
        if u.x == 0.0 || !still || scene.file.physics.gravity.is_some() {
            return Err(
                "couette needs the top wall moving along x ([[walls.moving]] side = \"top\"), the bottom at rest and no gravity"
                    .into(),
            );
        }
        Self::build(scene, Drive::Plate(u.x), "couette")
    }

    fn build(scene: &Scene, drive: Drive, name: &str) -> Result<Box<dyn Case>, String> {
        let f = &scene.file;
        let (Some(w), Some(d)) = (&f.walls, &f.domain) else {
            return Err(format!(
                "{name} needs [walls] and a [domain] periodic along x"
            ));
        };
        if d.periodic != [true, false] || !(w.has(Side::Bottom) && w.has(Side::Top)) {
            return Err(format!(
                "{name} is a channel: [domain] periodic = [true, false], walls.sides = [\"bottom\", \"top\"]"
            ));
        }
        if f.initial.is_some() || f.physics.surface_tension.is_some() || f.physics.central.is_some()
        {
            return Err(format!("{name} starts from rest with no other force"));
        }
        let mu = f.material.viscosity;
        if mu <= 0.0 {
            return Err(format!(
                "{name} is a viscous flow: give material.viscosity > 0"
            ));
        }
        Ok(Box::new(Channel {
            drive,
            bottom: w.min[1],
            width: w.max[1] - w.min[1],
            nu: mu / f.material.density,
            mu,
        }))
    }

    /// The reference speed: u_max of the steady parabola, or the plate's U.
    fn speed(&self) -> f64 {
        match self.drive {
            Drive::Force(f) => f * self.width * self.width / (8.0 * self.nu),
            Drive::Plate(u) => u,
        }
    }

    /// The exact u_x at height y (from the bottom plate's inner side) and time t.
    pub fn exact(&self, y: f64, t: f64) -> f64 {
        let (l, nu) = (self.width, self.nu);
        let eta = ((y - self.bottom) / l).clamp(0.0, 1.0);
        if t <= 0.0 {
            // from rest (the moving plate's own particles are walls, not fluid)
            return 0.0;
        }
        let decay = |n: f64| (-(n * PI).powi(2) * nu * t / (l * l)).exp();
        // the modes n until their decay is below the cut-off
        let modes = |step: usize, first: usize| {
            (0..)
                .map(move |k| (first + step * k) as f64)
                .take_while(move |&n| decay(n) > CUTOFF)
        };
        match self.drive {
            Drive::Force(f) => {
                let steady = f * l * l * eta * (1.0 - eta) / (2.0 * nu);
                let c = 4.0 * f * l * l / (nu * PI.powi(3));
                steady
                    - modes(2, 1)
                        .map(|n| c / n.powi(3) * (n * PI * eta).sin() * decay(n))
                        .sum::<f64>()
            }
            Drive::Plate(u) => {
                u * eta
                    + modes(1, 1)
                        .map(|n| {
                            let sign = if (n as usize).is_multiple_of(2) {
                                1.0
                            } else {
                                -1.0
                            };
                            2.0 * u * sign / (n * PI) * (n * PI * eta).sin() * decay(n)
                        })
                        .sum::<f64>()
            }
        }
    }

    /// The exact wall shear stress μ ∂u/∂y at the bottom plate, steady.
    fn shear_exact(&self) -> f64 {
        match self.drive {
            Drive::Force(f) => self.mu * f * self.width / (2.0 * self.nu),
            Drive::Plate(u) => self.mu * u / self.width,
        }
    }
}

/// The least-squares quadratic a + b y + c y² through the points; (a, b, c).
fn quadratic(points: &[(f64, f64)]) -> Option<[f64; 3]> {
    // normal equations of the monomials 1, y, y²
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    for &(y, u) in points {
        let phi = nalgebra::Vector3::new(1.0, y, y * y);
        m += phi * phi.transpose();
        r += phi * u;
    }
    m.lu().solve(&r).map(|s| [s[0], s[1], s[2]])
}

impl Case for Channel {
    fn measure(&mut self, sim: &dyn Observed, m: &mut Metrics) {
        let f = sim.fluid();
        let t = sim.time();
        let n = f.x.len().max(1) as f64;
        let l2 =
            (f.x.iter()
                .zip(f.v)
                .map(|(x, v)| (v - Vector2::new(self.exact(x.y, t), 0.0)).norm_squared())
                .sum::<f64>()
                / n)
                .sqrt();
        m.set("profile_l2_error", l2 / self.speed());
        // the shear stress at the bottom plate: the profile's quadratic fit, its slope at
        // the plate (measured from the plate, so the fit is well conditioned)
        let points: Vec<(f64, f64)> =
            f.x.iter()
                .zip(f.v)
                .map(|(x, v)| ((x.y - self.bottom) / self.width, v.x))
                .collect();
        if let Some([_, b, _]) = quadratic(&points) {
            m.set("wall_shear_stress", self.mu * b / self.width);
        }
        // the same fit of the series solution at the same particles: what the measure
        // reads on the exact flow (the steady value once the flow has settled; in the
        // start-up the profile is not a quadratic and the fit's slope is not the wall's)
        let exact: Vec<(f64, f64)> = points
            .iter()
            .zip(f.x)
            .map(|(&(eta, _), x)| (eta, self.exact(x.y, t)))
            .collect();
        if let Some([_, b, _]) = quadratic(&exact) {
            m.set("wall_shear_stress_exact", self.mu * b / self.width);
        }
        let mid =
            f.x.iter()
                .zip(f.v)
                .filter(|(x, _)| ((x.y - self.bottom) / self.width - 0.5).abs() < 0.05)
                .map(|(_, v)| v.x)
                .collect::<Vec<_>>();
        if !mid.is_empty() {
            m.set("centre_speed", mid.iter().sum::<f64>() / mid.len() as f64);
        }
        m.set(
            "centre_speed_exact",
            self.exact(self.bottom + 0.5 * self.width, t),
        );
    }

    fn exact_velocity(&self, x: Vector2<f64>, t: f64) -> Option<Vector2<f64>> {
        Some(Vector2::new(self.exact(x.y, t), 0.0))
    }

    fn plots(&self, _sim: &dyn Observed) -> Vec<Plot> {
        vec![
            Plot {
                id: "centre_speed".into(),
                title: "speed at the channel's centre, m/s".into(),
                lines: vec![
                    Line::metric(
                        "simulation",
                        "mean u_x within L/20 of the centre (m/s)",
                        "centre_speed",
                        1.0,
                    ),
                    Line::metric("exact", "series solution (m/s)", "centre_speed_exact", 1.0),
                ],
            },
            Plot {
                id: "profile_error".into(),
                title: "velocity profile's L2 error / reference speed".into(),
                lines: vec![Line::metric(
                    "simulation",
                    "√(mean |v − u|²) / u_ref",
                    "profile_l2_error",
                    1.0,
                )],
            },
            Plot {
                id: "wall_shear_stress".into(),
                title: "wall shear stress at the bottom plate, Pa".into(),
                lines: vec![
                    Line::metric(
                        "simulation",
                        "μ ∂u/∂y of the profile's quadratic fit (Pa)",
                        "wall_shear_stress",
                        1.0,
                    ),
                    Line::metric(
                        "series",
                        "the series solution through the same fit (Pa)",
                        "wall_shear_stress_exact",
                        1.0,
                    ),
                    Line::reference(
                        "steady",
                        "steady exact (Pa)",
                        LineValue::Constant(self.shear_exact()),
                    ),
                ],
            },
        ]
    }

    fn validate(&self, series: &SeriesMap, _end: f64, out: &mut BTreeMap<String, f64>) {
        let get = |n: &str| series.get(n).cloned().unwrap_or_default();
        let l2 = get("profile_l2_error");
        if let Some(&last) = l2.value.last() {
            out.insert("profile_l2_error_end".into(), last);
        }
        // at Morris et al.'s times (scaled by L²/ν against their 1 mm and 1e-6 m²/s):
        // the frame nearest each
        let scale = self.width * self.width / self.nu / MORRIS_TIME;
        for (k, at) in REPORTED.iter().enumerate() {
            let want = at * scale;
            if let Some((_, v)) =
                l2.t.iter()
                    .zip(&l2.value)
                    .min_by(|a, b| (a.0 - want).abs().total_cmp(&(b.0 - want).abs()))
            {
                out.insert(format!("profile_l2_error_t{}", k + 1), *v);
            }
        }
        if let Some(&tau) = get("wall_shear_stress").value.last() {
            out.insert("wall_shear_stress_end".into(), tau);
            out.insert(
                "wall_shear_stress_relative_error".into(),
                tau / self.shear_exact() - 1.0,
            );
            // against the series through the same fit, at the end: a measure that holds
            // before the flow has settled too (the trade study's shorter runs)
            if let Some(&exact) = get("wall_shear_stress_exact").value.last() {
                out.insert(
                    "wall_shear_stress_series_relative_error".into(),
                    tau / exact - 1.0,
                );
            }
        }
    }
}
