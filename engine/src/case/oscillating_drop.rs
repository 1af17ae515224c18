//! A perturbed drop r = R(1 + ε cos nθ): its mode-n capillary oscillation against Lamb's
//! (1932) 2D theory — ω² = n(n² − 1)σ/(ρR³), amplitude decay 2n(n − 1)ν/R² — and the
//! decay split into the force terms' shares: each frame records how every term drives
//! mode 2 ([`mode2_forcing`]) and the work it has done on the mode since t = 0.

use super::droplet::{Drop, energy_growth};
use super::{Case, Line, Observed, Plot, SeriesMap};
use crate::diagnostics;
use crate::frame::Metrics;
use crate::scene::{FluidShape, Scene};
use crate::validation;
use nalgebra::Vector2;
use std::collections::BTreeMap;

/// A shape mode's modal rate, modal mass and each force term's modal acceleration: the
/// power a term puts into the mode is `mass × acceleration × rate`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ModeForcing {
    /// ȧ = Σ m v·ψ / Σ m |ψ|², m/s.
    pub rate: f64,
    /// Σ m |ψ|², kg/m.
    pub mass: f64,
    /// (term, Σ m a·ψ / Σ m |ψ|² in m/s²), in evaluation order.
    pub terms: Vec<(&'static str, f64)>,
}

/// How each force term drives a drop's mode 2: the term's modal acceleration (m/s²),
/// its accelerations ([`Observed::term_accelerations`]) projected on the mode's
/// displacement field ψ = (x, −y)/R (about the centre of mass; R the drop's equivalent
/// radius), Σ m a·ψ / Σ m |ψ|². ψ moves the surface r = R(1 + ε cos 2θ) by εR cos 2θ and
/// is the potential flow of the mode, so the mode's amplitude a = εR (the quadrupole
/// amplitude, [`diagnostics::Droplet::mode2_quadrupole`]) obeys ä = Σ of these. A term
/// in phase with −a restores (sets the frequency), one in phase with −ȧ damps:
/// [`validation::modal_fit`] splits the measured decay into the terms' shares. With
/// them the modal rate ȧ (the velocities projected the same way) and the modal mass
/// Σ m |ψ|²: a term's power into the mode is mass × acceleration × ȧ.
pub fn mode2_forcing(sim: &dyn Observed) -> ModeForcing {
    let f = sim.fluid();
    let (x, m) = (f.x, f.mass);
    let c = diagnostics::centre_of_mass(x, m);
    let r = sim.scene().equivalent_radius();
    let psi: Vec<Vector2<f64>> = x
        .iter()
        .map(|p| Vector2::new(p.x - c.x, c.y - p.y) / r)
        .collect();
    let mass: f64 = psi.iter().zip(m).map(|(p, m)| m * p.norm_squared()).sum();
    let project = |a: &[Vector2<f64>]| -> f64 {
        a.iter()
            .zip(&psi)
            .zip(m)
            .map(|((a, p), m)| m * a.dot(p))
            .sum::<f64>()
            / mass
    };
    ModeForcing {
        rate: project(f.v),
        mass,
        terms: sim
            .term_accelerations()
            .into_iter()
            .map(|(name, a)| (name, project(&a)))
            .collect(),
    }
}

/// An oscillating drop.
pub struct OscillatingDrop {
    drop: Drop,
    /// Mode number n of the initial perturbation.
    mode: f64,
    /// Density ρ0 and kinematic viscosity ν.
    rho: f64,
    nu: f64,
    /// The previous frame's time and the terms' powers into mode 2, W/m.
    last: Option<(f64, Vec<f64>)>,
    /// (term, work done on mode 2 so far in J/m).
    work: Vec<(&'static str, f64)>,
}

impl OscillatingDrop {
    /// The case of a scene with surface tension (its first fluid shape is the drop).
    pub fn build(scene: &Scene) -> Result<Box<dyn Case>, String> {
        let f = &scene.file;
        let mode = match f.fluid.first() {
            Some(FluidShape::Circle { mode, .. }) => *mode as f64,
            _ => 2.0,
        };
        Ok(Box::new(OscillatingDrop {
            drop: Drop::of(scene)?,
            mode,
            rho: f.material.density,
            nu: f.material.viscosity / f.material.density,
            last: None,
            work: Vec::new(),
        }))
    }

    /// Integrate the terms' power into the mode by the trapezoid rule from the last frame.
    fn add_work(&mut self, t: f64, m: &ModeForcing) {
        let power: Vec<f64> = m.terms.iter().map(|(_, a)| m.mass * a * m.rate).collect();
        if self.work.is_empty() {
            self.work = m.terms.iter().map(|(n, _)| (*n, 0.0)).collect();
        }
        if let Some((t0, p0)) = &self.last {
            for ((_, w), (a, b)) in self.work.iter_mut().zip(p0.iter().zip(&power)) {
                *w += 0.5 * (a + b) * (t - t0);
            }
        }
        self.last = Some((t, power));
    }
}

impl Case for OscillatingDrop {
    fn needs_surface(&self) -> bool {
        true
    }

    fn measure(&mut self, sim: &dyn Observed, m: &mut Metrics) {
        self.drop.measure(sim, m);
        let forcing = mode2_forcing(sim);
        m.set("mode2_rate", forcing.rate);
        m.set("mode2_modal_mass", forcing.mass);
        for (term, a) in &forcing.terms {
            m.set(&format!("mode2_forcing_{term}"), *a);
        }
        self.add_work(sim.time(), &forcing);
        for (term, w) in &self.work {
            m.set(&format!("mode2_work_{term}"), *w);
        }
    }

    fn plots(&self, sim: &dyn Observed) -> Vec<Plot> {
        let mut plots = self.drop.plots();
        plots.push(Plot {
            id: "mode2_work".into(),
            title: "work on mode 2 by each force since t = 0, nJ/m".into(),
            lines: sim
                .term_accelerations()
                .into_iter()
                .map(|(term, _)| {
                    Line::metric(
                        term,
                        &format!("{term} (nJ/m)"),
                        &format!("mode2_work_{term}"),
                        1e9,
                    )
                })
                .collect(),
        });
        plots
    }

    fn validate(&self, series: &SeriesMap, _end: f64, out: &mut BTreeMap<String, f64>) {
        let get = |n: &str| series.get(n).cloned().unwrap_or_default();
        let (r, sigma) = (self.drop.radius, self.drop.sigma);
        let osc = validation::oscillation(&get("mode2_amplitude"), 0.0);
        let period =
            2.0 * std::f64::consts::PI / validation::capillary_omega(self.mode, sigma, self.rho, r);
        let decay = validation::capillary_decay(self.mode, self.nu, r);
        out.insert("period".into(), osc.period);
        out.insert("period_theory".into(), period);
        out.insert("period_relative_error".into(), osc.period / period - 1.0);
        out.insert("decay_rate".into(), osc.decay_rate);
        out.insert("decay_rate_theory".into(), decay);
        out.insert("decay_relative_error".into(), osc.decay_rate / decay - 1.0);
        out.insert("half_periods".into(), osc.half_periods as f64);
        // the decay split into the force terms' shares (mode2_forcing)
        let amplitude = get("mode2_quadrupole");
        let (mut decay_sum, mut stiffness_sum, mut fitted) = (0.0, 0.0, 0);
        for (name, q) in series.iter() {
            let Some(term) = name.strip_prefix("mode2_forcing_") else {
                continue;
            };
            if let Some(fit) = validation::modal_fit(&amplitude, q) {
                out.insert(format!("decay_rate_{term}"), 0.5 * fit.damping);
                decay_sum += 0.5 * fit.damping;
                stiffness_sum += fit.stiffness;
                fitted += 1;
            }
        }
        if fitted > 0 {
            out.insert("decay_rate_from_forces".into(), decay_sum);
            let w2 = stiffness_sum - decay_sum * decay_sum;
            out.insert(
                "period_from_forces".into(),
                2.0 * std::f64::consts::PI / w2.max(0.0).sqrt(),
            );
        }
        energy_growth(&get("total_energy"), out);
    }
}
