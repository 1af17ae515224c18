//! Time integration: the stability limits and the two integrators.

use super::evaluate::Moved;
use super::tank::Change;
use super::{Limit, SKIN, Simulation, StepInfo};
use crate::par::{halves, halves_reduce};
use crate::physics::pairs;
use crate::space::Space;
use nalgebra::Vector2;

/// What the Verlet step's fused end found (see [`Simulation::verlet`]), per half and
/// then for all: whether a particle failed the checks' tests, the fluid's kinetic
/// energy in the check's two halves (each summed in slot order), the largest squared
/// speed and acceleration, and the tank's changes in slot order.
#[derive(Debug, Default)]
pub(super) struct StepEnd {
    pub any: bool,
    pub kinetic: (f64, f64),
    pub maxima: (f64, f64),
    pub tank: Vec<Change>,
}

/// `f64::max(m, x)` for an `m` that is never NaN (the maxima start at 0 and take only
/// larger numbers) and an `x` that is never −0 (a squared norm): a NaN `x` leaves `m`, as
/// `max` does, in one comparison (`max` also orders the zeros' signs and tests `m`).
#[inline(always)]
fn larger(m: f64, x: f64) -> f64 {
    if x > m { x } else { m }
}

impl StepEnd {
    /// The first half's findings and then the second's.
    fn merge(mut a: StepEnd, b: StepEnd) -> StepEnd {
        a.any |= b.any;
        a.kinetic = (a.kinetic.0 + b.kinetic.0, a.kinetic.1 + b.kinetic.1);
        a.maxima = (a.maxima.0.max(b.maxima.0), a.maxima.1.max(b.maxima.1));
        a.tank.extend(b.tank);
        a
    }
}

impl Simulation {
    /// The time step the limits allow now, and which limit set it.
    pub fn time_step(&self) -> StepInfo {
        if let Some(dt) = self.scene.file.time.fixed_dt {
            return StepInfo {
                dt,
                limit: Limit::Fixed,
            };
        }
        self.time_step_of(self.limits())
    }

    /// The smallest of these limits, and which it is.
    pub(super) fn time_step_of(&self, limits: Vec<(Limit, f64)>) -> StepInfo {
        limits.into_iter().fold(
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
        self.limits_of((vmax2, amax2))
    }

    /// [`Simulation::limits`] for the fluid's largest squared speed and acceleration.
    pub(super) fn limits_of(&self, (vmax2, amax2): (f64, f64)) -> Vec<(Limit, f64)> {
        let t = &self.scene.file.time;
        let h = self.settings.h();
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
        let space = self.space;
        let nf = self.state.d.n_fluid;
        let (d, r, ws) = (&mut self.state.d, &self.state.rates, &mut self.ws);
        self.times.time("integration", || {
            for i in 0..nf {
                ws.v_half[i] = d.v[i] + r.acc[i] * (0.5 * dt);
                ws.rho_half[i] = d.rho[i] + r.drho[i] * (0.5 * dt);
                d.x[i] = space.wrap(d.x[i] + ws.v_half[i] * dt);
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
    ///
    /// Without split terms the per-particle work between the pair passes runs in three
    /// loops instead of eight, each particle's updates and reads one after the other
    /// (the same operations on the same values, so the same bits): the kick and drift
    /// with the lists' displacement test and the particles packed for the continuity
    /// pass ("integration+pack"); the density update and the predicted velocity with
    /// the equation of state and the packing for the force sweep
    /// ("integration+eos+pack"); the second kick and the pressures with the step's
    /// checks, the tank's record and the next step's largest speed and acceleration
    /// ("integration+checks"), whose findings it returns for the step to conclude.
    /// With split terms each runs as its own loop under its own name.
    pub(super) fn verlet(&mut self, dt: f64) -> Option<StepEnd> {
        if self.settings.split_terms {
            self.verlet_split(dt);
            return None;
        }
        let moved = self.kick_drift_pack(dt);
        self.density_rate(Some(moved));
        self.density_eos_pack(dt);
        self.evaluate_packed();
        // spray is a drop at the ambient pressure (see physics::spray): before the
        // checks read the densities (the second kick below changes no density, and
        // gives these particles the pressure of ρ0 again)
        self.hold_spray();
        Some(self.kick_and_checks(dt))
    }

    /// [`Simulation::verlet`]'s first loop ("integration+pack"): the kick and drift, the
    /// particles packed for the continuity pass, and whether the lists must be searched
    /// again (their displacement test on the positions just written).
    fn kick_drift_pack(&mut self, dt: f64) -> bool {
        let space = self.space;
        let nf = self.state.d.n_fluid;
        let n = self.state.d.x.len();
        let (d, r, ws) = (&mut self.state.d, &self.state.rates, &mut self.ws);
        ws.packed.resize(n, pairs::Particle::default());
        self.times.time("integration+pack", || {
            // a search is due anyway when the lists' positions are not these slots'
            let x0 = (ws.built_at.len() == nf).then_some(&ws.built_at[..]);
            let (x, v, vh) = (&mut d.x[..nf], &mut d.v[..nf], &mut ws.v_half[..nf]);
            let (vol, out) = (&mut d.volume[..nf], &mut ws.packed[..nf]);
            let read = (&r.acc[..nf], &d.rho[..nf], &d.p[..nf], &d.mass[..nf]);
            let b = halves_reduce(
                nf,
                (x, v, vh, vol, out, (read, x0.map(|x0| &x0[..nf]))),
                |_, (x, v, vh, vol, out, (read, x0))| {
                    // an open space's loop has no wrap in it (its tests of the axes cost
                    // the loop a third more instructions, counted)
                    let (x, v) = (&mut *x, &mut *v);
                    if space.is_periodic() {
                        kick_drift::<true>(space, dt, (x, v, vh, vol, out), read);
                    } else {
                        kick_drift::<false>(space, dt, (x, v, vh, vol, out), read);
                    }
                    // the lists' test on the positions just written (still in this
                    // thread's cache)
                    x0.map_or(Moved::default(), |x0| Moved::of(x, x0, space))
                },
                Moved::merge,
            );
            x0.is_none() || b.bound() > SKIN * self.settings.h()
        })
    }

    /// [`Simulation::verlet`]'s second loop ("integration+eos+pack"): the density update,
    /// the predicted velocity, the equation of state and the packing for the force sweep.
    fn density_eos_pack(&mut self, dt: f64) {
        let nf = self.state.d.n_fluid;
        let eos = self.model.eos;
        let (d, r, ws) = (&mut self.state.d, &self.state.rates, &mut self.ws);
        self.times.time("integration+eos+pack", || {
            let (rho, v, p) = (&mut d.rho[..nf], &mut d.v[..nf], &mut d.p[..nf]);
            let (vol, out) = (&mut d.volume[..nf], &mut ws.packed[..nf]);
            let read = (&r.drho[..nf], &ws.v_half[..nf], &r.acc[..nf]);
            let at = (&d.x[..nf], &d.mass[..nf]);
            halves(
                nf,
                (rho, v, p, vol, out, (read, at)),
                |_, (rho, v, p, vol, out, ((drho, vh, a), (x, mass)))| {
                    let updating = rho.iter_mut().zip(v).zip(drho).zip(vh.iter().zip(a));
                    let packing = p.iter_mut().zip(vol).zip(out).zip(x.iter().zip(mass));
                    for ((((rho, v), drho), (vh, a)), (((p, vol), out), (x, mass))) in
                        updating.zip(packing)
                    {
                        *rho += drho * dt;
                        *v = vh + a * (0.5 * dt);
                        *p = eos.pressure(*rho);
                        *out = pairs::Particle::fluid(*x, *v, *rho, *p, *mass, vol);
                    }
                },
            );
        });
    }

    /// [`Simulation::verlet`]'s third loop ("integration+checks"): the second kick and
    /// the pressures with the step's checks, the tank's record and the next step's
    /// largest speed and acceleration, whose findings it returns.
    fn kick_and_checks(&mut self, dt: f64) -> StepEnd {
        let nf = self.state.d.n_fluid;
        let eos = self.model.eos;
        let tests = self.tests();
        let support = self.settings.kernel.support(self.settings.h());
        let skin = SKIN * self.settings.h();
        let tank = self.book.tank.as_ref();
        let reach = tank.map(|t| t.reach(support, skin));
        let (d, r, ws) = (&mut self.state.d, &self.state.rates, &self.ws);
        let (nb, id) = (&ws.nb, &self.state.id[..nf]);
        let mid = crate::par::range_len(nf);
        self.times.time("integration+checks", || {
            let (v, p) = (&mut d.v[..nf], &mut d.p[..nf]);
            let read = (&d.x[..nf], &d.rho[..nf], &d.mass[..nf], &ws.v_half[..nf]);
            halves_reduce(
                nf,
                (v, p, (read, &r.acc[..nf], id)),
                |first, (v, p, ((x, rho, mass, vh), a, id))| {
                    let mut end = StepEnd::default();
                    // the second kick and the pressures, with what the checks and the
                    // next step's limits read of each particle (`check`'s tests, its
                    // kinetic energy in its two halves, `limits`' maxima)
                    let split = mid.clamp(first, first + v.len()) - first;
                    let mut clear = true;
                    let kick = v.iter_mut().zip(p).zip(vh.iter().zip(a));
                    let state = x.iter().zip(rho).zip(mass);
                    for (k, (((v, p), (vh, a)), ((x, rho), mass))) in kick.zip(state).enumerate() {
                        *v = vh + a * (0.5 * dt);
                        *p = eos.pressure(*rho);
                        let v2 = v.norm_squared();
                        clear &= tests.clear(*x, v2, *rho);
                        let kinetic = 0.5 * mass * v2;
                        if k < split {
                            end.kinetic.0 += kinetic;
                        } else {
                            end.kinetic.1 += kinetic;
                        }
                        end.maxima.0 = larger(end.maxima.0, v2);
                        end.maxima.1 = larger(end.maxima.1, a.norm_squared());
                    }
                    // the particles the fast test does not clear (most steps none)
                    end.any = !clear
                        && (0..v.len())
                            .any(|k| tests.failed(x[k], v[k], rho[k], nb.of(first + k).len()));
                    // the tank's record (`Tank::track`)
                    if let (Some(t), Some(reach)) = (tank, reach) {
                        for (x, &id) in x.iter().zip(id) {
                            t.change(*x, id, reach, &mut end.tank);
                        }
                    }
                    end
                },
                StepEnd::merge,
            )
        })
    }

    /// [`Simulation::verlet`] with split terms: each loop on its own, timed as its
    /// term. The step checks and tracks the tank after it.
    fn verlet_split(&mut self, dt: f64) {
        let space = self.space;
        let nf = self.state.d.n_fluid;
        let (d, r, ws) = (&mut self.state.d, &self.state.rates, &mut self.ws);
        self.times.time("integration", || {
            let (x, v, vh) = (&mut d.x[..nf], &mut d.v[..nf], &mut ws.v_half[..nf]);
            halves(nf, (x, v, vh, &r.acc[..nf]), |_, (x, v, vh, a)| {
                for (((x, v), vh), a) in x.iter_mut().zip(v).zip(vh).zip(a) {
                    *vh = *v + a * (0.5 * dt);
                    *x = space.wrap(*x + *vh * dt);
                    *v = *vh;
                }
            });
        });
        self.density_rate(None);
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

/// The fluid particles' (one half's) kick v½ = v + a dt/2, drift x += v½ dt (into the box
/// along `space`'s periodic axes with `PERIODIC`) and packing, from (a, ρ, p, m).
#[inline(always)]
fn kick_drift<const PERIODIC: bool>(
    space: Space,
    dt: f64,
    (x, v, vh, vol, out): Moving<'_>,
    (a, rho, p, mass): Read<'_>,
) {
    let moving = x.iter_mut().zip(v).zip(vh).zip(a);
    let packing = vol.iter_mut().zip(out).zip(rho.iter().zip(p).zip(mass));
    for ((((x, v), vh), a), ((vol, out), ((rho, p), mass))) in moving.zip(packing) {
        *vh = *v + a * (0.5 * dt);
        *x += *vh * dt;
        if PERIODIC {
            *x = space.wrap(*x);
        }
        *v = *vh;
        *out = pairs::Particle::fluid(*x, *v, *rho, *p, *mass, vol);
    }
}

/// What [`kick_drift`] reads: a, ρ, p, m.
type Read<'a> = (&'a [Vector2<f64>], &'a [f64], &'a [f64], &'a [f64]);

/// What [`kick_drift`] writes: x, v, v½, the volumes and the packed particles.
type Moving<'a> = (
    &'a mut [Vector2<f64>],
    &'a mut [Vector2<f64>],
    &'a mut [Vector2<f64>],
    &'a mut [f64],
    &'a mut [pairs::Particle],
);
