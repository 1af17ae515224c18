//! Divergence: the tests after every step, the energy budget, and the message that says
//! where, when and why.

use super::state::Overstep;
use super::{Limit, SKIN, Simulation};
use crate::scene::{Integrator, Scene};
use nalgebra::Vector2;

/// Largest accepted |ρ/ρ0 − 1| before a run is declared diverged.
pub const DENSITY_LIMIT: f64 = 0.2;

/// A run diverges when the fluid's kinetic energy exceeds this many times the energy its
/// initial state could release ([`Simulation::energy_budget`]). Measured peaks of kinetic energy over
/// budget in the shipped cases: dam break 0.73 (sph, Δx = 0.01 m: the surge's kinetic
/// energy against the column's potential energy above the tank's lowest particle),
/// square drop 0.27, oscillating drop 0.03. The square drop with the cubic spline at
/// h = 2Δx, which breaks up into spray (spray holds ρ0, so no particle test fails),
/// passes 2 at t = 22.2 ms (the case's CFL 0.8; 24.3 ms at 0.25) and stops there.
pub const ENERGY_FACTOR: f64 = 2.0;

/// A run that blew up.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "diverged at t = {time:.6e} s (step {step}): fluid particle {particle} at ({x:.4e}, {y:.4e}) m has {field} = {value:.4e}; {cause}"
)]
pub struct Divergence {
    /// Fluid particle index.
    pub particle: usize,
    /// The field that failed (`position`, `velocity`, `density`, `speed`; `speed` also
    /// names the fastest particle when the whole fluid's kinetic energy exceeds what the
    /// scene could release, which the cause then says).
    pub field: &'static str,
    /// Its value (|v| for velocity).
    pub value: f64,
    /// Its position.
    pub x: f64,
    /// Its position.
    pub y: f64,
    /// Simulated time, s.
    pub time: f64,
    /// Step number.
    pub step: u64,
    /// The likely cause, in words.
    pub cause: String,
}

/// The per-particle tests of [`Simulation::check`], for the check itself and for the
/// Verlet step's fused end (see [`Simulation::verlet`]).
#[derive(Clone, Copy, Debug)]
pub(super) struct Tests {
    c0: f64,
    rho0: f64,
    /// 0.98 c0²: [`Tests::clear`]'s speed test.
    slow2: f64,
    /// The density test's fewest neighbours ([`Simulation::bulk_neighbours`]).
    bulk: usize,
}

impl Tests {
    /// Which test a particle at `x` with velocity `v`, density `rho` and `neighbours`
    /// in its lists fails first, with the value that fails it. The density test is for
    /// particles inside the fluid: an isolated spray particle's continuity density
    /// drifts without harm.
    #[inline]
    pub(super) fn fails(
        &self,
        x: Vector2<f64>,
        v: Vector2<f64>,
        r: f64,
        neighbours: usize,
    ) -> Option<(&'static str, f64)> {
        if !(x.x.is_finite() && x.y.is_finite()) {
            Some(("position", f64::NAN))
        } else if !(v.x.is_finite() && v.y.is_finite()) {
            Some(("velocity", f64::NAN))
        } else if !r.is_finite() {
            Some(("density", r))
        } else if v.norm() > self.c0 {
            Some(("speed", v.norm()))
        } else if (r / self.rho0 - 1.0).abs() > DENSITY_LIMIT && neighbours >= self.bulk {
            Some(("density", r))
        } else {
            None
        }
    }

    /// Does the particle fail a test: [`Tests::fails`], asked only if [`Tests::clear`]
    /// does not clear it.
    #[inline]
    pub(super) fn failed(
        &self,
        x: Vector2<f64>,
        v: Vector2<f64>,
        r: f64,
        neighbours: usize,
    ) -> bool {
        !self.clear(x, v.norm_squared(), r) && self.fails(x, v, r, neighbours).is_some()
    }

    /// A test without branches or a square root, which every particle that
    /// [`Tests::fails`] also fails (NaN compares false; the speed's test at 0.99 c0,
    /// clear of the rounding of |v| against |v|², `v2`): `fails` is asked only of the
    /// particles it does not clear.
    #[inline]
    pub(super) fn clear(&self, x: Vector2<f64>, v2: f64, r: f64) -> bool {
        (x.x.is_finite() & x.y.is_finite())
            & (v2 < self.slow2)
            & ((r / self.rho0 - 1.0).abs() <= DENSITY_LIMIT)
    }
}

impl Simulation {
    /// The per-particle tests of [`Simulation::check`].
    pub(super) fn tests(&self) -> Tests {
        let c0 = self.model.eos.c0;
        Tests {
            c0,
            rho0: self.model.eos.rho0,
            slow2: 0.98 * c0 * c0,
            bulk: self.bulk_neighbours(),
        }
    }

    pub(super) fn check(&self) -> Result<(), Divergence> {
        let tests = self.tests();
        let (x, v, rho) = (&self.state.d.x, &self.state.d.v, &self.state.d.rho);
        let nf = self.state.d.n_fluid;
        let m = &self.state.d.mass;
        let nb = &self.ws.nb;
        // on the threads that update each half (see `halves`), with the fluid's kinetic
        // energy for `check_energy`: summed in order within each of the two halves and
        // the halves added, in one piece too, so the sum does not depend on the number
        // of threads
        let mid = crate::par::range_len(nf);
        let (any, first, second) = crate::par::halves_reduce(
            nf,
            0..nf,
            |_, slots| {
                let any = slots
                    .clone()
                    .any(|i| tests.failed(x[i], v[i], rho[i], nb.of(i).len()));
                let kinetic = |r: std::ops::Range<usize>| -> f64 {
                    r.map(|i| 0.5 * m[i] * v[i].norm_squared()).sum()
                };
                let (a, b) = (slots.start, slots.end);
                (
                    any,
                    kinetic(a..mid.clamp(a, b)),
                    kinetic(mid.clamp(a, b)..b),
                )
            },
            |a, b| (a.0 || b.0, a.1 + b.1, a.2 + b.2),
        );
        self.conclude(tests, any, first + second)
    }

    /// The check's verdict from its scan: whether a particle failed its tests
    /// (`any`), and the fluid's kinetic energy (the two halves' sums added). Names the
    /// failing particle with the smallest id.
    pub(super) fn conclude(&self, tests: Tests, any: bool, kinetic: f64) -> Result<(), Divergence> {
        if !any {
            return self.check_energy(kinetic);
        }
        let nf = self.state.d.n_fluid;
        let (x, v, rho) = (&self.state.d.x, &self.state.d.v, &self.state.d.rho);
        let fails = |k: usize| tests.fails(x[k], v[k], rho[k], self.ws.nb.of(k).len());
        // the offender with the smallest particle id (slots are in sorted order)
        let k = (0..nf)
            .filter(|&k| fails(k).is_some())
            .min_by_key(|&k| self.state.id[k])
            .expect("one fails");
        let (field, value) = fails(k).expect("fails");
        let x = self.state.d.x[k];
        Err(Divergence {
            particle: self.state.id[k] as usize,
            field,
            value,
            x: x.x,
            y: x.y,
            time: self.state.time,
            step: self.state.step,
            cause: self.likely_cause(field, value, k),
        })
    }

    /// The fewest neighbours of a particle inside the fluid: 60% of the neighbour count
    /// of a full lattice support (π(κh + skin)²/Δx²).
    pub(super) fn bulk_neighbours(&self) -> usize {
        let h = self.settings.h();
        let reach = self.settings.kernel.support(h) + SKIN * h;
        let dx = self.settings.spacing;
        (0.6 * std::f64::consts::PI * reach * reach / (dx * dx)) as usize
    }

    /// Energy is being created: the fluid's kinetic energy above [`ENERGY_FACTOR`] times
    /// the [`energy_budget`] (a drop can break up into spray, which holds ρ0, without any
    /// particle failing [`Simulation::check`]'s tests), `kinetic` summed by the check.
    /// Names the fastest particle.
    fn check_energy(&self, kinetic: f64) -> Result<(), Divergence> {
        let budget = self.energy_budget();
        if budget <= 0.0 {
            return Ok(());
        }
        let nf = self.state.d.n_fluid;
        let v = &self.state.d.v[..nf];
        if kinetic <= ENERGY_FACTOR * budget {
            return Ok(());
        }
        let k = (0..nf)
            .max_by(|&a, &b| v[a].norm_squared().total_cmp(&v[b].norm_squared()))
            .expect("a fluid particle");
        let x = self.state.d.x[k];
        let cause = if let Some(fixed) = self.fixed_step_cause() {
            fixed
        } else {
            format!(
                "likely cause: the fluid's kinetic energy {kinetic:.3e} J/m is more than {ENERGY_FACTOR}× the {:.3e} J/m its initial potential and surface energy could release — energy is being created by a numerical instability of this scheme, kernel and h/Δx for the scene (the case's own settings are the validated ones)",
                budget
            )
        };
        Err(Divergence {
            particle: self.state.id[k] as usize,
            field: "speed",
            value: v[k].norm(),
            x: x.x,
            y: x.y,
            time: self.state.time,
            step: self.state.step,
            cause,
        })
    }

    /// With `time.fixed_dt`: before each step, keep the largest ratio of the step to a
    /// stability limit evaluated at the state the step starts from (the limits at the
    /// moment of a divergence are those of the blown-up state, far too small to say by
    /// how much the step was too long).
    pub(super) fn record_overstep(&mut self, dt: f64) {
        let worst = self
            .limits()
            .into_iter()
            .map(|(limit, value)| (limit, value, dt / value))
            .max_by(|a, b| a.2.total_cmp(&b.2));
        if let Some((limit, value, ratio)) = worst
            && self.state.fixed_over.is_none_or(|o| ratio > o.ratio)
        {
            self.state.fixed_over = Some(Overstep {
                limit,
                value,
                ratio,
                step: self.state.step,
            });
        }
    }

    /// With `time.fixed_dt`: the stability limit the fixed step exceeded most so far, the
    /// limit's value (s) and the ratio dt / limit (below 1: within every limit); `None`
    /// without a fixed step or before the first step.
    pub fn fixed_step_excess(&self) -> Option<(Limit, f64, f64)> {
        self.state.fixed_over.map(|o| (o.limit, o.value, o.ratio))
    }

    /// With a fixed time step above a stability limit, that is the likely cause: which
    /// limit, by what factor and when (the largest ratio over the run, see
    /// [`Simulation::record_overstep`]).
    fn fixed_step_cause(&self) -> Option<String> {
        if self.state.last.limit != Limit::Fixed {
            return None;
        }
        let o = self.state.fixed_over?;
        (o.ratio > 1.0).then(|| {
            format!(
                "likely cause: the fixed time step {:.3e} s (time.fixed_dt) is {:.3}× the {} limit {:.3e} s that held before step {} — an unstable step; use at most {:.3e} s or remove time.fixed_dt",
                self.state.last.dt,
                o.ratio,
                o.limit,
                o.value,
                o.step + 1,
                o.value
            )
        })
    }

    /// The likely cause of the particle in slot `k` failing [`Simulation::check`] on
    /// `field` with `value`.
    fn likely_cause(&self, field: &str, value: f64, k: usize) -> String {
        if let Some(fixed) = self.fixed_step_cause() {
            return fixed;
        }
        let c0 = self.model.eos.c0;
        // the predictor-corrector amplifies acoustic modes (see Integrator)
        let integrator = if self.settings.integrator == Integrator::PredictorCorrector {
            ", or set time.integrator = \"verlet\" (stable for larger steps)"
        } else {
            ""
        };
        let cause = match field {
            // a particle that separated from the fluid (too few neighbours for the
            // density test) with a continuity density far below ρ0 holds the Tait
            // equation's tension, and p/ρ² pulls it ever harder
            "speed"
                if self.state.d.rho[k] < (1.0 - DENSITY_LIMIT) * self.model.eos.rho0
                    && self.ws.nb.of(k).len() < self.bulk_neighbours() =>
            {
                format!(
                    "likely cause: a particle separated from the fluid (density {:.3e} kg/m³, {} neighbours) was flung by the tension its density implies — lower time.cfl (now {}) or refine the spacing",
                    self.state.d.rho[k],
                    self.ws.nb.of(k).len(),
                    self.settings.cfl
                )
            }
            "speed" => format!(
                "likely cause: the flow reached the sound speed c0 = {c0:.3e} m/s — raise material.sound_speed"
            ),
            "density" if value < self.model.eos.rho0 => format!(
                "likely cause: tension beyond the weakly-compressible range (ρ below (1 − {DENSITY_LIMIT})ρ0: the fluid is being pulled apart, as in a sheet or film too thin for the spacing) — lower time.cfl (now {}), raise material.sound_speed (now {c0:.3e} m/s) or refine the spacing",
                self.settings.cfl
            ),
            "density" => format!(
                "likely cause: compression beyond the weakly-compressible range (ρ above (1 + {DENSITY_LIMIT})ρ0) — raise material.sound_speed (now {c0:.3e} m/s) or lower time.cfl (now {})",
                self.settings.cfl
            ),
            _ => format!(
                "likely cause: a force became non-finite — lower the time-step factors (time.cfl = {}) or check the scene's scales",
                self.settings.cfl
            ),
        };
        cause + integrator
    }
}

/// The mechanical part of the energy a scene's initial state can release, J/m: the
/// potential energy of the fluid above the lowest particle (fluid or wall) along g, in a
/// central well its potential energy ½ Ω² |x − c|², and its initial kinetic energy.
/// With surface tension σ the budget adds σ × [`excess_perimeter`] (see
/// [`Simulation::energy_budget`]). A generous bound: nothing is subtracted for the
/// potential energy the fluid keeps, or for compression.
pub(crate) fn potential_budget(
    scene: &Scene,
    x: &[Vector2<f64>],
    v: &[Vector2<f64>],
    mass: &[f64],
    walls: &[Vector2<f64>],
) -> f64 {
    let mut budget: f64 = v
        .iter()
        .zip(mass)
        .map(|(v, m)| 0.5 * m * v.norm_squared())
        .sum();
    if let Some(c) = &scene.file.physics.central {
        let well = crate::physics::central::Central {
            centre: Vector2::from(c.centre),
            omega2: c.omega * c.omega,
        };
        budget += x
            .iter()
            .zip(mass)
            .map(|(x, m)| well.potential(*x, *m))
            .sum::<f64>();
    }
    if let Some(g) = scene.file.physics.gravity.map(Vector2::from) {
        let gn = g.norm();
        if gn > 0.0 {
            let up = -g / gn;
            let low = x
                .iter()
                .chain(walls)
                .map(|p| up.dot(p))
                .fold(f64::INFINITY, f64::min);
            budget += x
                .iter()
                .zip(mass)
                .map(|(p, m)| m * gn * (up.dot(p) - low))
                .sum::<f64>();
        }
    }
    budget
}

/// The initial perimeter of the fluid shapes less the smallest perimeter their area
/// could have — a circle compressed to the density limit (1 + [`DENSITY_LIMIT`])ρ0, or 0
/// when walls could take up surface — m: σ times this is the surface energy the initial
/// shape could release.
pub(crate) fn excess_perimeter(scene: &Scene) -> f64 {
    let f = &scene.file;
    let (mut perimeter, mut area) = (0.0, 0.0);
    for shape in &f.fluid {
        match shape {
            crate::scene::FluidShape::Rectangle { min, max, .. } => {
                let (w, h) = (max[0] - min[0], max[1] - min[1]);
                perimeter += 2.0 * (w + h);
                area += w * h;
            }
            crate::scene::FluidShape::Circle {
                radius,
                amplitude,
                mode,
                ..
            } => {
                // r = R(1 + ε cos nθ): L = ∫ √(r² + r′²) dθ, A = ½∫ r² dθ
                let m = 2048;
                let dt = 2.0 * std::f64::consts::PI / m as f64;
                for q in 0..m {
                    let (t, n) = (q as f64 * dt, *mode as f64);
                    let r = radius * (1.0 + amplitude * (n * t).cos());
                    let dr = -radius * amplitude * n * (n * t).sin();
                    perimeter += (r * r + dr * dr).sqrt() * dt;
                    area += 0.5 * r * r * dt;
                }
            }
        }
    }
    let least = if f.walls.is_some() {
        0.0
    } else {
        2.0 * (std::f64::consts::PI * area / (1.0 + DENSITY_LIMIT)).sqrt()
    };
    (perimeter - least).max(0.0)
}
