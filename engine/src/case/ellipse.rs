//! A drop set moving in a pure strain stays an ellipse, its semi-axes following an
//! ordinary differential equation ([`validation::ellipse`]): free (Monaghan's 1994
//! `elliptical_drop`) or held in a central well −Ω² x, where it swings between a circle
//! and an ellipse (`central_drop`: Monaghan & Rafiee 2013; Antuono et al. 2015).
//!
//! The drop's semi-axes are measured from its second moments: a uniform ellipse of
//! semi-axes a, b has ⟨x²⟩ = a²/4 and ⟨y²⟩ = b²/4 over its area, so a = 2√⟨x²⟩, with the
//! particles' volumes m/ρ as the weights, about the centre of volume. Unlike the farthest
//! particle this reads every particle and no particle-scale ripple of the surface. The
//! farthest particle's reach along the major axis plus Δx/2 is recorded beside it
//! (`semi_major_extent`), as Monaghan measured.

use super::{Case, Line, LineValue, Observed, Plot, SeriesMap};
use crate::frame::Metrics;
use crate::scene::{Initial, Scene, ValidationKind};
use crate::validation::{self, Ellipse, Series};
use nalgebra::{Matrix2, Vector2};
use std::collections::BTreeMap;

/// Samples of the exact solution per scene end time.
const SAMPLES: usize = 4000;

/// The exact semi-axes, integrated as far as the run has gone.
struct Exact {
    radius: f64,
    omega2: f64,
    dt: f64,
    samples: Vec<Ellipse>,
}

impl Exact {
    /// The ellipse at `t`, linearly interpolated between samples every `dt` (the
    /// integration is carried on past the scene's end if the run goes on).
    fn at(&mut self, t: f64) -> Ellipse {
        while self.samples.last().is_some_and(|e| e.t < t) {
            let last = *self.samples.last().expect("a sample");
            self.extend_from(last);
        }
        let k = self.samples.partition_point(|e| e.t < t).max(1);
        let (e0, e1) = (
            self.samples[k - 1],
            self.samples[k.min(self.samples.len() - 1)],
        );
        let w = if e1.t > e0.t {
            (t - e0.t) / (e1.t - e0.t)
        } else {
            0.0
        };
        let mix = |a: f64, b: f64| a * (1.0 - w) + b * w;
        Ellipse {
            t,
            a: mix(e0.a, e1.a),
            b: mix(e0.b, e1.b),
            rate: mix(e0.rate, e1.rate),
        }
    }

    /// Carry the integration on from `last` by as many samples again.
    fn extend_from(&mut self, last: Ellipse) {
        let span = self.dt * SAMPLES as f64;
        let more = ellipse_from(last, self.radius, self.omega2, span, self.dt);
        self.samples.extend(more.into_iter().skip(1));
    }
}

/// [`validation::ellipse`] started from an ellipse `e` rather than the circle.
fn ellipse_from(e: Ellipse, radius: f64, omega2: f64, span: f64, dt: f64) -> Vec<Ellipse> {
    validation::ellipse_between(e, radius, omega2, span, dt, SUBSTEPS)
}

/// Runge–Kutta substeps per sample.
const SUBSTEPS: usize = 8;

/// The drop's measured shape.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shape {
    /// The semi-axes along x and y, m (2√⟨x²⟩, 2√⟨y²⟩).
    pub axes: [f64; 2],
    /// The principal semi-axes, major first, m (2√ of the moment matrix's eigenvalues).
    pub principal: [f64; 2],
    /// The farthest particle's reach along the major axis, plus Δx/2, m.
    pub extent: f64,
}

/// The shape of the particles at `x` with volumes `volume`, Δx = `dx`.
pub fn shape(x: &[Vector2<f64>], volume: &[f64], dx: f64) -> Shape {
    let vt: f64 = volume.iter().sum();
    let c = x
        .iter()
        .zip(volume)
        .fold(Vector2::zeros(), |c, (x, v)| c + x * *v)
        / vt;
    let m = x.iter().zip(volume).fold(Matrix2::zeros(), |m, (x, v)| {
        let r = x - c;
        m + r * r.transpose() * *v
    }) / vt;
    let eig = m.symmetric_eigen();
    let (major, minor) = if eig.eigenvalues[0] >= eig.eigenvalues[1] {
        (0, 1)
    } else {
        (1, 0)
    };
    let axis = eig.eigenvectors.column(major).into_owned();
    let extent = x
        .iter()
        .map(|x| (x - c).dot(&axis).abs())
        .fold(0.0, f64::max)
        + 0.5 * dx;
    Shape {
        axes: [2.0 * m[(0, 0)].sqrt(), 2.0 * m[(1, 1)].sqrt()],
        principal: [
            2.0 * eig.eigenvalues[major].max(0.0).sqrt(),
            2.0 * eig.eigenvalues[minor].max(0.0).sqrt(),
        ],
        extent,
    }
}

/// An elliptical drop, free or in a central well.
pub struct EllipticalDrop {
    exact: Exact,
    /// The drop's centre (the strain's).
    centre: Vector2<f64>,
    /// The well (centre and Ω²), for the central drop.
    well: Option<crate::physics::central::Central>,
    end: f64,
}

impl EllipticalDrop {
    /// The case of a scene whose one fluid shape is a circle in a strain flow
    /// (`[initial] flow = "strain"`); the central drop's scene has `physics.central`.
    pub fn build(scene: &Scene) -> Result<Box<dyn Case>, String> {
        let f = &scene.file;
        let Some(Initial::Strain { rate, centre }) = &f.initial else {
            return Err(
                "an elliptical drop starts in a strain flow: give [initial] flow = \"strain\""
                    .into(),
            );
        };
        let central = matches!(f.validation, Some(ValidationKind::CentralDrop));
        let well = match (&f.physics.central, central) {
            (Some(c), true) => {
                if c.centre != *centre {
                    return Err(format!(
                        "the drop's centre {centre:?} must be the well's {:?}",
                        c.centre
                    ));
                }
                Some(crate::physics::central::Central {
                    centre: Vector2::from(c.centre),
                    omega2: c.omega * c.omega,
                })
            }
            (None, true) => return Err("central_drop needs physics.central".into()),
            (Some(_), false) => {
                return Err("elliptical_drop is a free drop: remove physics.central (or validate it as central_drop)".into());
            }
            (None, false) => None,
        };
        if f.physics.gravity.is_some() || f.physics.surface_tension.is_some() || f.walls.is_some() {
            return Err("the exact ellipse has no gravity, surface tension or walls".into());
        }
        let radius = scene.equivalent_radius();
        let omega2 = well.map_or(0.0, |w| w.omega2);
        let end = f.time.end;
        let dt = end / SAMPLES as f64;
        Ok(Box::new(EllipticalDrop {
            centre: Vector2::from(*centre),
            exact: Exact {
                radius,
                omega2,
                dt,
                samples: validation::ellipse(radius, -rate, omega2, end, dt, SUBSTEPS),
            },
            well,
            end,
        }))
    }
}

impl Case for EllipticalDrop {
    fn measure(&mut self, sim: &dyn Observed, m: &mut Metrics) {
        let f = sim.fluid();
        let volume: Vec<f64> = f.mass.iter().zip(f.rho).map(|(m, r)| m / r).collect();
        let s = shape(f.x, &volume, sim.spacing());
        let e = self.exact.at(sim.time());
        m.set("semi_axis_x", s.axes[0]);
        m.set("semi_axis_y", s.axes[1]);
        m.set("semi_axis_x_exact", e.a);
        m.set("semi_axis_y_exact", e.b);
        m.set("semi_major", s.principal[0]);
        m.set("semi_minor", s.principal[1]);
        m.set("semi_major_extent", s.extent);
        let major = e.a.max(e.b);
        m.set("semi_major_exact", major);
        m.set("semi_major_relative_error", s.principal[0] / major - 1.0);
        if let (Some(w), Some(k)) = (self.well, m.get("kinetic_energy")) {
            let potential: f64 =
                f.x.iter()
                    .zip(f.mass)
                    .map(|(x, m)| w.potential(*x, *m))
                    .sum();
            m.set("potential_energy", potential);
            m.set("mechanical_energy", k + potential);
        }
    }

    fn exact_velocity(&self, x: Vector2<f64>, t: f64) -> Option<Vector2<f64>> {
        // u = A (x − c), v = −A (y − c), A interpolated between the samples (None past
        // those integrated so far)
        let s = &self.exact.samples;
        let k = s.partition_point(|e| e.t < t);
        let e1 = s.get(k)?;
        let a = match k.checked_sub(1).map(|j| s[j]) {
            Some(e0) if e1.t > e0.t => e0.rate + (e1.rate - e0.rate) * (t - e0.t) / (e1.t - e0.t),
            _ => e1.rate,
        };
        let r = x - self.centre;
        Some(Vector2::new(a * r.x, -a * r.y))
    }

    fn plots(&self, _sim: &dyn Observed) -> Vec<Plot> {
        let exact = |pick: fn(&Ellipse) -> f64| {
            // a few hundred points of the exact curve are enough to draw it
            let every = (self.exact.samples.len() / 400).max(1);
            LineValue::Points(
                self.exact
                    .samples
                    .iter()
                    .step_by(every)
                    .filter(|e| e.t <= self.end)
                    .map(|e| (e.t, pick(e)))
                    .collect(),
            )
        };
        let mut plots = vec![Plot {
            id: "semi_axes".into(),
            title: "semi-axes, m".into(),
            lines: vec![
                Line::metric("x", "along x (m)", "semi_axis_x", 1.0),
                Line::metric("y", "along y (m)", "semi_axis_y", 1.0),
                Line::reference("x_exact", "exact, along x (m)", exact(|e| e.a)),
                Line::reference("y_exact", "exact, along y (m)", exact(|e| e.b)),
            ],
        }];
        if self.well.is_some() {
            plots.push(Plot {
                id: "mechanical_energy".into(),
                title: "kinetic + potential energy, J/m".into(),
                lines: vec![
                    Line::metric(
                        "simulation",
                        "kinetic + potential (J/m)",
                        "mechanical_energy",
                        1.0,
                    ),
                    Line::metric("kinetic", "kinetic (J/m)", "kinetic_energy", 1.0),
                ],
            });
        }
        plots
    }

    fn validate(&self, series: &SeriesMap, _end: f64, out: &mut BTreeMap<String, f64>) {
        let get = |n: &str| series.get(n).cloned().unwrap_or_default();
        let (major, exact) = (get("semi_major"), get("semi_major_exact"));
        if let (Some(&a), Some(&b)) = (major.value.last(), exact.value.last()) {
            out.insert("semi_major_end".into(), a);
            out.insert("semi_major_exact_end".into(), b);
            out.insert("semi_major_end_relative_error".into(), a / b - 1.0);
        }
        if let Some(&a) = get("semi_major_extent").value.last()
            && let Some(&b) = exact.value.last()
        {
            out.insert("semi_major_extent_end_relative_error".into(), a / b - 1.0);
        }
        let worst = |s: &Series, e: &Series| {
            s.value
                .iter()
                .zip(&e.value)
                .map(|(a, b)| (a / b - 1.0).abs())
                .fold(0.0, f64::max)
        };
        out.insert(
            "semi_major_max_relative_error".into(),
            worst(&major, &exact),
        );
        let (ax, ax_exact) = (get("semi_axis_x"), get("semi_axis_x_exact"));
        out.insert(
            "semi_axis_x_max_relative_error".into(),
            worst(&ax, &ax_exact),
        );
        if self.well.is_none() {
            return;
        }
        // the period of the swing, measured and exact the same way (upward crossings of
        // the level halfway between the extremes), the exact one on its fine samples over
        // the same span
        let span = ax.t.last().copied().unwrap_or(0.0);
        let fine = Series {
            t: self
                .exact
                .samples
                .iter()
                .filter(|e| e.t <= span)
                .map(|e| e.t)
                .collect(),
            value: self
                .exact
                .samples
                .iter()
                .filter(|e| e.t <= span)
                .map(|e| e.a)
                .collect(),
        };
        let (p, p_exact) = (validation::period(&ax), validation::period(&fine));
        out.insert("period".into(), p);
        out.insert("period_exact".into(), p_exact);
        out.insert("period_relative_error".into(), p / p_exact - 1.0);
        let e = get("mechanical_energy");
        if let Some(&e0) = e.value.first() {
            out.insert(
                "energy_relative_change".into(),
                e.value.last().map_or(f64::NAN, |e1| e1 / e0 - 1.0),
            );
            out.insert(
                "energy_max_relative_change".into(),
                e.value
                    .iter()
                    .map(|v| (v / e0 - 1.0).abs())
                    .fold(0.0, f64::max),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_moments_of_a_filled_ellipse_give_its_semi_axes() {
        // a fine lattice inside x²/a² + y²/b² ≤ 1, rotated by 0.3 rad: the principal
        // semi-axes to the lattice's O(Δx²) and the reach to within Δx
        let (a, b, dx) = (2.0, 0.5, 0.005);
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        let mut x = Vec::new();
        let n = (a / dx) as i64 + 1;
        for i in -n..=n {
            for j in -n..=n {
                let p = Vector2::new((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx);
                if (p.x / a).powi(2) + (p.y / b).powi(2) <= 1.0 {
                    x.push(Vector2::new(
                        c * p.x - s * p.y + 1.0,
                        s * p.x + c * p.y - 2.0,
                    ));
                }
            }
        }
        let v = vec![dx * dx; x.len()];
        let sh = shape(&x, &v, dx);
        assert!((sh.principal[0] / a - 1.0).abs() < 1e-3, "{sh:?}");
        assert!((sh.principal[1] / b - 1.0).abs() < 1e-3, "{sh:?}");
        assert!((sh.extent - a).abs() < dx, "{sh:?}");
    }
}
