//! Time integration: the stability limits and the two integrators.

use super::{Limit, Simulation, StepInfo, halves, halves_reduce};

impl Simulation {
    /// The time step the limits allow now, and which limit set it.
    pub fn time_step(&self) -> StepInfo {
        if let Some(dt) = self.scene.file.time.fixed_dt {
            return StepInfo {
                dt,
                limit: Limit::Fixed,
            };
        }
        self.limits().into_iter().fold(
            StepInfo {
                dt: f64::INFINITY,
                limit: Limit::Acoustic,
            },
            |best, (limit, dt)| {
                if dt < best.dt {
                    StepInfo { dt, limit }
                } else {
                    best
                }
            },
        )
    }

    /// Every stability limit that applies, with its factor.
    pub fn limits(&self) -> Vec<(Limit, f64)> {
        let t = &self.scene.file.time;
        let h = self.settings.h();
        let nf = self.state.d.n_fluid;
        // maxima: exact whatever the order; both in one loop (every fluid slot has its
        // rate: the simulation is built with them). Of the squared norms, with one square
        // root each at the end: the correctly rounded root is monotone, so the root of
        // the largest square is the largest norm (`norm` is the root of `norm_squared`),
        // bit for bit, without a root per particle
        let (v, acc) = (&self.state.d.v[..nf], &self.state.rates.acc);
        debug_assert_eq!(acc.len(), nf);
        let max2 = |a: (f64, f64), b: (f64, f64)| (a.0.max(b.0), a.1.max(b.1));
        // on the threads that update each half (see `halves`)
        let (vmax2, amax2) = halves_reduce(
            nf,
            (v, &acc[..nf]),
            |_, (v, acc)| {
                v.iter()
                    .zip(acc)
                    .map(|(v, a)| (v.norm_squared(), a.norm_squared()))
                    .fold((0.0, 0.0), max2)
            },
            max2,
        );
        let (vmax, amax) = (vmax2.sqrt(), amax2.sqrt());
        let rho0 = self.model.eos.rho0;
        let mut l = vec![(
            Limit::Acoustic,
            self.settings.cfl * h / (self.model.eos.c0 + vmax),
        )];
        if let Some(mu) = self.model.viscosity {
            l.push((Limit::Viscous, t.viscous * h * h * rho0 / mu));
        }
        if let Some(sigma) = self.model.surface_tension {
            l.push((
                Limit::SurfaceTension,
                t.surface_tension
                    * (rho0 * h * h * h / (2.0 * std::f64::consts::PI * sigma)).sqrt(),
            ));
        }
        if amax > 0.0 {
            l.push((Limit::BodyForce, t.body_force * (h / amax).sqrt()));
        }
        l
    }

    /// [`crate::scene::Integrator::PredictorCorrector`]: kick, drift, and a predicted
    /// velocity and density (v + a dt, ρ + ρ̇ dt with the last evaluation's rates) at which
    /// the rates are evaluated; then the second kick and the trapezoidal density update.
    /// One pair sweep per step. Not symplectic in the density–velocity coupling: an
    /// acoustic mode of frequency ω grows by a factor 1 + O((ω dt)⁴) per step, which the
    /// artificial viscosity and density diffusion hold down in the bulk but not always in
    /// a small cluster or film (measured: at ω dt ≈ 0.8 a six-particle cluster against the
    /// dam break's right wall grew ×1.5 per cycle until it diverged).
    pub(super) fn predictor_corrector(&mut self, dt: f64) {
        let nf = self.state.d.n_fluid;
        let (d, r, ws) = (&mut self.state.d, &self.state.rates, &mut self.ws);
        self.times.time("integration", || {
            for i in 0..nf {
                ws.v_half[i] = d.v[i] + r.acc[i] * (0.5 * dt);
                ws.rho_half[i] = d.rho[i] + r.drho[i] * (0.5 * dt);
                d.x[i] += ws.v_half[i] * dt;
                d.v[i] = ws.v_half[i] + r.acc[i] * (0.5 * dt);
                d.rho[i] = ws.rho_half[i] + r.drho[i] * (0.5 * dt);
            }
        });
        self.evaluate();
        self.second_kick(dt, true);
    }

    /// [`crate::scene::Integrator::Verlet`]: velocity Verlet with the density advanced
    /// like a position. Kick v½ = v + a dt/2, drift x += v½ dt; the continuity pass at the
    /// new positions with v½ gives ρ̇, and ρ += ρ̇ dt; the forces at the new positions and
    /// densities (the viscous terms with the predicted velocity v½ + a dt/2) give the
    /// second kick. For the linear acoustic pair ρ̇ = −ρ0 ∇·v, v̇ = −c²∇ρ/ρ0 this is the
    /// Störmer–Verlet scheme: no growth for ω dt < 2. Cost: the continuity pass.
    pub(super) fn verlet(&mut self, dt: f64) {
        let nf = self.state.d.n_fluid;
        let (d, r, ws) = (&mut self.state.d, &self.state.rates, &mut self.ws);
        self.times.time("integration", || {
            let (x, v, vh) = (&mut d.x[..nf], &mut d.v[..nf], &mut ws.v_half[..nf]);
            halves(nf, (x, v, vh, &r.acc[..nf]), |_, (x, v, vh, a)| {
                for (((x, v), vh), a) in x.iter_mut().zip(v).zip(vh).zip(a) {
                    *vh = *v + a * (0.5 * dt);
                    *x += *vh * dt;
                    *v = *vh;
                }
            });
        });
        self.density_rate();
        let (d, r, ws) = (&mut self.state.d, &self.state.rates, &self.ws);
        self.times.time("integration", || {
            let (rho, v) = (&mut d.rho[..nf], &mut d.v[..nf]);
            let rates = (&r.drho[..nf], &ws.v_half[..nf], &r.acc[..nf]);
            halves(nf, (rho, v, rates), |_, (rho, v, (drho, vh, a))| {
                for ((((rho, v), drho), vh), a) in rho.iter_mut().zip(v).zip(drho).zip(vh).zip(a) {
                    *rho += drho * dt;
                    *v = vh + a * (0.5 * dt);
                }
            });
        });
        self.evaluate();
        self.second_kick(dt, false);
    }

    /// Both integrators' second kick v = v½ + a dt/2 with the new rates (and, for the
    /// predictor-corrector, the trapezoidal density ρ = ρ½ + ρ̇ dt/2), then the pressures.
    fn second_kick(&mut self, dt: f64, trapezoidal_density: bool) {
        let nf = self.state.d.n_fluid;
        let eos = self.model.eos;
        let (d, r, ws) = (&mut self.state.d, &self.state.rates, &self.ws);
        self.times.time("integration", || {
            if trapezoidal_density {
                for i in 0..nf {
                    d.rho[i] = ws.rho_half[i] + r.drho[i] * (0.5 * dt);
                }
            }
            let (v, p) = (&mut d.v[..nf], &mut d.p[..nf]);
            let rates = (&d.rho[..nf], &ws.v_half[..nf], &r.acc[..nf]);
            halves(nf, (v, p, rates), |_, (v, p, (rho, vh, a))| {
                for ((((v, p), rho), vh), a) in v.iter_mut().zip(p).zip(rho).zip(vh).zip(a) {
                    *v = vh + a * (0.5 * dt);
                    *p = eos.pressure(*rho);
                }
            });
        });
    }
}
