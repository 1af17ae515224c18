//! Frames: the fields asked for, in particle-id order, and the engine's metrics.

use super::Simulation;
use super::state::slot_of_id;
use crate::case::Case;
use crate::fields::{Cost, Field, FieldSet, Sample, WallSample};
use crate::frame::{Frame, Metrics};
use crate::physics::continuity;
use crate::physics::pair_table::PairTable;
use crate::physics::pairs::{Out, Particle, Sweep};
use crate::physics::pressure::{self, Operator};
use crate::physics::{Fields, viscosity, walls};
use crate::scheme::Probe;
use nalgebra::Vector2;
use rayon::prelude::*;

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

    /// [`Simulation::frame`] with the case's exact solution for the fields that compare
    /// with it ([`Cost::Exact`]; without one they are NaN).
    pub fn frame_with(
        &mut self,
        fields: FieldSet,
        surface: bool,
        case: Option<&dyn Case>,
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
        let applied = fields
            .needs(Cost::AppliedPressure)
            .then(|| self.diagnose(Simulation::applied_pressure));
        let divergence = fields
            .needs(Cost::AppliedDivergence)
            .then(|| self.diagnose(Simulation::applied_divergence));
        let laplacian = fields
            .needs(Cost::AppliedLaplacian)
            .then(|| self.diagnose(Simulation::applied_laplacian));
        let t = self.state.time;
        let solution = case.filter(|_| fields.needs(Cost::Exact));
        let wall_fields = self.wall_fields(fields, solution);
        let exact: Option<Vec<_>> = solution.map(|c| {
            self.state.d.x[..self.state.d.n_fluid]
                .iter()
                .map(|&x| (c.exact_velocity(x, t), c.exact_pressure(x, t)))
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
            exact_velocity: exact.as_ref().and_then(|e| e[k].0),
            exact_pressure: exact.as_ref().and_then(|e| e[k].1),
            scheme,
            applied: applied.as_ref().map(|a| a[k]),
            divergence_error: divergence.as_ref().map(|e| e[k]),
            laplacian_error: laplacian.as_ref().map(|e| e[k]),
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
            wall_fields,
            domain: self
                .scene
                .file
                .domain
                .as_ref()
                .map(|d| [Vector2::from(d.min), Vector2::from(d.max)]),
            metrics: self.metrics(&slot),
        }
    }

    /// The wall values of the fields of `fields` that a wall model computes
    /// ([`crate::fields::FieldInfo::wall`]), in the order of [`Simulation::walls`]; with
    /// the case's exact solution for those that compare with it.
    fn wall_fields(&self, fields: FieldSet, exact: Option<&dyn Case>) -> Vec<(Field, Vec<f64>)> {
        let d = &self.state.d;
        let nf = d.n_fluid;
        let wanted: Vec<_> = fields
            .iter()
            .filter_map(|f| f.info().wall.map(|value| (f, value)))
            .collect();
        if wanted.is_empty() || self.walls.is_empty() {
            return Vec::new();
        }
        let kernel = self.settings.kernel;
        let t = self.state.time;
        // one pass over the wall particles' short lists, on this thread (a case need not
        // be shareable between threads)
        let samples: Vec<WallSample> = (nf..d.x.len())
            .map(|w| {
                let s2 = kernel.support(d.hs[w]).powi(2);
                // a wall particle's list holds its fluid neighbours (with the search's skin)
                let wet = self.ws.nb.of(w).iter().any(|&j| {
                    let j = j as usize;
                    j < nf && self.space.separation_of(d.x[w], d.x[j]).norm_squared() < s2
                });
                WallSample {
                    pressure: d.p[w],
                    density: d.rho[w],
                    velocity: d.v[w],
                    wet,
                    exact_pressure: exact.and_then(|c| c.exact_pressure(d.x[w], t)),
                }
            })
            .collect();
        wanted
            .into_iter()
            .map(|(f, value)| (f, samples.iter().map(value).collect()))
            .collect()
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

impl Simulation {
    /// The pressure operator the last evaluation applied at every fluid particle (the
    /// same code and the same choice per particle, [`pressure::applied`]) and its error
    /// on two test fields, each given at every particle, walls included: p = 1 Pa, and
    /// p = b·(x − x₀) with b = (1, 1)/√2 Pa/m and x₀ the particles' lower corner (so that
    /// p ≥ 0 everywhere: a wall pair's own pressure is clamped at 0, and above it the
    /// operators are linear in p). From the applied gradients G(1) and G(b·(x − x₀)) —
    /// G = −ρ a, with a the applied acceleration — the error at particle i is
    /// max(h |G(1)|, |G(b·(x − x₀)) − b·(x_i − x₀) G(1) − b| / |b|): the gradient of a
    /// constant, and of the linear field that vanishes at i, against their exact values.
    /// (In a periodic box, NaN within a support of a periodic side.)
    pub fn applied_pressure(&self) -> Vec<(Operator, f64)> {
        let d = &self.state.d;
        let nf = d.n_fluid;
        let low = self.lower_corner();
        let b = Vector2::new(1.0, 1.0) / 2f64.sqrt();
        let linear: Vec<f64> = d.x.iter().map(|x| b.dot(&(x - low))).collect();
        let constant = self.pressure_operator_on(&vec![1.0; d.x.len()]);
        let sloped = self.pressure_operator_on(&linear);
        (0..nf)
            .map(|i| {
                let (g1, gl) = (-constant[i].0 * d.rho[i], -sloped[i].0 * d.rho[i]);
                let centred = gl - g1 * linear[i];
                let error = (d.hs[i] * g1.norm()).max((centred - b).norm());
                let by_side = self.by_periodic_side(i);
                (constant[i].1, if by_side { f64::NAN } else { error })
            })
            .collect()
    }

    /// The pressure operator the last evaluation applied, run on the pressure `p` (every
    /// particle's, fluid then walls) in place of the state's: per fluid particle the
    /// applied −∇p/ρ and the operator ([`pressure::applied`], with the evaluation's own
    /// choice of the symmetric form per particle).
    pub fn pressure_operator_on(&self, p: &[f64]) -> Vec<(Vector2<f64>, Operator)> {
        let d = &self.state.d;
        let f = d.fields(
            self.settings.kernel,
            &self.ws.nb,
            self.settings.backend(),
            self.space,
        );
        // the last evaluation's choice (with sph the symmetric form everywhere)
        let all;
        let symmetric = if self.ws.symmetric.len() == d.n_fluid {
            &self.ws.symmetric[..]
        } else {
            all = vec![true; d.n_fluid];
            &all[..]
        };
        pressure::applied(&f, &self.settings.approximation(), symmetric, p)
    }

    /// The continuity term's error at every fluid particle on a linear velocity: the
    /// step's own continuity pass ([`Sweep::continuity`], without its density diffusion)
    /// run on v = A(x − x₀), A = [[0.6, 0.3], [−0.2, 0.4]] s⁻¹, and on the two constant
    /// velocities e_x, e_y (the walls at their prescribed velocities, as the step has them). With D(v) the applied
    /// ∇·v (−(dρ/dt)/ρ), the error at particle i is |D(A(x − x₀)) − c_x D(e_x) − c_y D(e_y)
    /// − tr A| / |A| with c = A(x_i − x₀): the divergence of the linear field that vanishes
    /// at i, against its exact value. (In a periodic box, NaN within a support of a
    /// periodic side.)
    pub fn applied_divergence(&self) -> Vec<f64> {
        let d = &self.state.d;
        let nf = d.n_fluid;
        let a = nalgebra::Matrix2::new(0.6, 0.3, -0.2, 0.4);
        let low = self.lower_corner();
        let linear: Vec<Vector2<f64>> = d.x[..nf].iter().map(|x| a * (x - low)).collect();
        let mut table = PairTable::default();
        let mut div = |v: &dyn Fn(usize) -> Vector2<f64>| {
            let v: Vec<Vector2<f64>> = (0..nf).map(v).collect();
            self.divergence_operator_on(&v, &mut table)
        };
        let sloped = div(&|i| linear[i]);
        let ex = div(&|_| Vector2::x());
        let ey = div(&|_| Vector2::y());
        (0..nf)
            .map(|i| {
                let c = linear[i];
                let centred = sloped[i] - c.x * ex[i] - c.y * ey[i];
                let by_side = self.by_periodic_side(i);
                if by_side {
                    f64::NAN
                } else {
                    (centred - a.trace()).abs() / a.norm()
                }
            })
            .collect()
    }

    /// The continuity term's ∇·v at every fluid particle for the fluid velocities `v`
    /// (the walls at their prescribed velocities): the step's continuity pass without density diffusion, −(dρ/dt)/ρ.
    pub fn divergence_operator_on(&self, v: &[Vector2<f64>], table: &mut PairTable) -> Vec<f64> {
        let d = &self.state.d;
        let nf = d.n_fluid;
        assert_eq!(v.len(), nf);
        let f = d.fields(
            self.settings.kernel,
            &self.ws.nb,
            self.settings.backend(),
            self.space,
        );
        let packed = self.packed_with(v);
        let m = &self.model;
        let c = continuity::Params::new(None, m.eos.c0, m.eos.rho0, Vector2::zeros());
        let mut drho = vec![0.0; nf];
        Sweep::continuity(c, &f, &packed, table, false, &mut drho);
        drho.iter().zip(&d.rho).map(|(r, rho)| -r / rho).collect()
    }

    /// The laminar viscous term's error at every fluid particle on a quadratic velocity:
    /// the step's own viscous pass (its form, its μ; the artificial viscosity off) run on
    /// v = (Y², X²), (Y, 0) and (0, X), with (X, Y) = x − x₀. With L(v) = ρa/μ the applied
    /// ∇²v, the centred field ((y − y_i)², (x − x_i)²) has L = L((Y², X²)) − 2Y_i L((Y, 0))
    /// − 2X_i L((0, X)) (a constant velocity gives no viscous force: the term sees
    /// velocity differences only), against the exact ∇²v = (2, 2) (divergence-free, so
    /// both forms' continuum limits are ν∇²v). Empty without a laminar viscosity. (In a
    /// periodic box, NaN within a support of a periodic side.)
    pub fn applied_laplacian(&self) -> Vec<f64> {
        let d = &self.state.d;
        let nf = d.n_fluid;
        let Some(mu) = self.model.viscosity else {
            return vec![f64::NAN; nf];
        };
        let low = self.lower_corner();
        // the fluid's and the walls' positions: no-slip walls take the test field's value
        // at them as their prescribed velocity (the field continued into the wall)
        let at: Vec<Vector2<f64>> = d.x.iter().map(|x| x - low).collect();
        let mut table = PairTable::default();
        let mut lap = |v: &dyn Fn(Vector2<f64>) -> Vector2<f64>| {
            let v: Vec<Vector2<f64>> = at.iter().map(|&x| v(x)).collect();
            self.viscous_operator_on(mu, &v, &mut table)
        };
        let square = lap(&|x| Vector2::new(x.y * x.y, x.x * x.x));
        let ys = lap(&|x| Vector2::new(x.y, 0.0));
        let xs = lap(&|x| Vector2::new(0.0, x.x));
        let exact = Vector2::new(2.0, 2.0);
        (0..nf)
            .map(|i| {
                let centred = square[i] - ys[i] * (2.0 * at[i].y) - xs[i] * (2.0 * at[i].x);
                let by_side = self.by_periodic_side(i);
                if by_side {
                    f64::NAN
                } else {
                    (centred - exact).norm() / exact.norm()
                }
            })
            .collect()
    }

    /// The laminar viscous term's ∇²v at every fluid particle for the velocities `v` (the
    /// fluid's, then the walls' prescribed ones) with viscosity `mu`: the step's viscous
    /// pass alone (its form; no artificial viscosity) and, with no-slip walls, their pass
    /// ([`walls::viscous`], the walls' no-slip velocities from `v`), ρa/μ.
    pub fn viscous_operator_on(
        &self,
        mu: f64,
        v: &[Vector2<f64>],
        table: &mut PairTable,
    ) -> Vec<Vector2<f64>> {
        let d = &self.state.d;
        let nf = d.n_fluid;
        assert_eq!(v.len(), d.x.len());
        let f = d.fields(
            self.settings.kernel,
            &self.ws.nb,
            self.settings.backend(),
            self.space,
        );
        let packed = self.packed_with(&v[..nf]);
        let m = &self.model;
        let sweep = Sweep {
            continuity: None,
            viscosity: viscosity::Params::new(Some(mu), m.viscous_form, None, m.eos.c0),
            pressure: false,
            moments: None,
            detect: false,
            split: false,
        };
        let mut acc = vec![Vector2::zeros(); nf];
        let (mut drho, mut grad_c, mut div_r) =
            (vec![0.0; nf], vec![Vector2::zeros(); nf], vec![0.0; nf]);
        let (mut by_wall, mut p_sym) = (vec![false; nf], vec![Vector2::zeros(); nf]);
        let mut moments = Vec::new();
        let mut out = Out {
            drho: &mut drho,
            acc: &mut acc,
            grad_c: &mut grad_c,
            div_r: &mut div_r,
            by_wall: &mut by_wall,
            p_sym: &mut p_sym,
            moments: &mut moments,
        };
        sweep.run(&f, &packed, table, &mut out);
        if let (true, Some(params)) = (m.walls && m.wall_model.viscous(), sweep.viscosity) {
            let f = Fields { v, ..f };
            let slip = if m.wall_model == walls::WallModel::Dynamic {
                v[nf..].to_vec()
            } else {
                walls::slip_of(&f, &m.eos)
            };
            walls::viscous(&f, &packed, &params, &slip, &mut acc);
        }
        acc.iter()
            .zip(&d.rho)
            .map(|(a, rho)| a * (rho / mu))
            .collect()
    }

    /// `what` of this state, timed as the frame's diagnostics.
    fn diagnose<T>(&mut self, what: impl FnOnce(&Simulation) -> T) -> T {
        let mut times = std::mem::take(&mut self.times);
        let out = times.time("diagnostics", || what(self));
        self.times = times;
        out
    }

    /// The particles' lower corner, from which the test fields are laid (the pressure's
    /// stays positive from it).
    fn lower_corner(&self) -> Vector2<f64> {
        let x = &self.state.d.x;
        x.iter()
            .fold(Vector2::repeat(f64::INFINITY), |m, x| m.inf(x))
    }

    /// Is fluid particle `i` within its support of a periodic side? There a test field
    /// that is not periodic reads its jump across the side, not the operator's error.
    fn by_periodic_side(&self, i: usize) -> bool {
        let d = &self.state.d;
        let support = self.settings.kernel.support(d.hs[i]);
        self.space.around(d.x[i], support).is_periodic()
    }

    /// The particles packed with the test velocities `v` for the fluid, the walls at their prescribed velocities
    /// (as the step has them).
    fn packed_with(&self, v: &[Vector2<f64>]) -> Vec<Particle> {
        let d = &self.state.d;
        let nf = d.n_fluid;
        assert_eq!(v.len(), nf);
        (0..d.x.len())
            .map(|j| {
                let mut volume = d.volume[j];
                // the walls at their prescribed velocities, as the step has them
                let vj = if j < nf { v[j] } else { d.v[j] };
                Particle::fluid(d.x[j], vj, d.rho[j], d.p[j], d.mass[j], &mut volume)
            })
            .collect()
    }
}
