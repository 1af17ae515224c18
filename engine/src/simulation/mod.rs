//! The stepping engine: weakly-compressible SPH in 2D.
//!
//! [`Simulation`] is plain data (no globals, `Send`): build it from a [`Scene`] and its
//! [`Settings`], call [`Simulation::step`] to advance one time step,
//! [`Simulation::frame`] for a snapshot with the per-particle fields asked for, and
//! [`Simulation::apply`] to change a setting while it runs (a live setting applies from
//! the next step on, without a restart). It holds the particle [`state`] (what a
//! [`Snapshot`] restores), a workspace of neighbour lists and scratch buffers, the scene's
//! bookkeeping (the open tank, the energy budget) and the [`Model`] of the terms the
//! scene needs. It knows no case: what a dam break or a drop measures is in
//! [`crate::case`], and the one stepping loop that drives it is [`crate::session`].
//!
//! **Integration**: see [`Integrator`]: velocity Verlet with the density advanced like a
//! position (the default), or a predictor–corrector.
//!
//! **Time step**: the smallest of the acoustic CFL limit cfl·h/(c0 + |v|max), the viscous
//! limit viscous·h²/ν, the surface-tension limit st·√(ρ0h³/(2πσ)) and the body-force limit
//! bf·√(h/|a|max), with the factors of the settings and the scene (or `time.fixed_dt`).
//!
//! **Divergence**: after every step each fluid particle is checked for non-finite
//! position, velocity or density, |v| > c0 and (inside the fluid, not for isolated spray)
//! |ρ/ρ0 − 1| > 20%, and the fluid's kinetic energy against what the scene could release;
//! the first offender stops the run with a [`Divergence`] naming the particle, the field,
//! the time and the likely cause.
//!
//! **Spray**: small clusters of fluid particles cut off from the rest of the fluid and
//! from the walls fly as one body under gravity alone, their density held at ρ0 (see
//! [`crate::physics::spray`]); particles that flew over a side wall and fell beyond the
//! walls' reach are frozen where they left (see `tank`).

mod check;
mod evaluate;
mod frame;
mod integrate;
mod observed;
pub(crate) mod state;
mod tank;
#[cfg(test)]
mod tests;

pub use crate::frame::{FluidView, Limit};
pub use check::{DENSITY_LIMIT, Divergence, ENERGY_FACTOR};

use crate::par::spin_until;
use crate::physics::{Model, Particles, TermTimes, eos, free_surface, spray};
use crate::scene::{Integrator, Scene};
use crate::scheme::Approximation;
use crate::settings::{Change, Key, SettingError, Settings};
use crate::space::Space;
use nalgebra::Vector2;
use state::{Bookkeeping, Rates, State, Workspace};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Verlet skin of the neighbour lists, in units of h. Longer lists against fewer
/// searches: on the sph dam break (Δx = 0.01 m, CFL 0.4, to 1 s) 0.3h spent 2.5 s in
/// searches and 11.8 s in all, 0.45h 1.75 s and 11.2 s, 0.6h 1.45 s and 11.0–11.3 s (the
/// pair sweep and the walls pay for the longer lists).
pub const SKIN: f64 = 0.45;
// the surface band reaches BAND_REACH·h past the support: the lists must hold it
const _: () = assert!(SKIN >= free_surface::BAND_REACH);

/// Steps between two spatial sorts of the fluid particles.
pub const SORT_INTERVAL: u32 = 100;

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepInfo {
    /// The time step taken, s.
    pub dt: f64,
    /// The limit that set it.
    pub limit: Limit,
}

/// How an accepted change took effect.
#[derive(Clone, Debug, PartialEq)]
pub enum Applied {
    /// From the next step on.
    Live,
    /// Not in this simulation: it needs a reset (the reason says why).
    AtReset(String),
}

/// A copy of a simulation's particle state and bookkeeping, to start another simulation
/// from ([`Simulation::from_snapshot`]).
#[derive(Clone)]
pub struct Snapshot {
    state: State,
    book: Bookkeeping,
}

impl Snapshot {
    /// Simulated time of the snapshot, s.
    pub fn time(&self) -> f64 {
        self.state.time
    }
}

/// What [`Simulation::evaluate_with`] calls after each force term: the term's name and
/// the fluid's accelerations before and after it.
type Observer<'a> = dyn FnMut(&'static str, &[Vector2<f64>], &[Vector2<f64>]) + 'a;

/// A running simulation (see the module docs).
#[derive(Clone)]
pub struct Simulation {
    scene: Arc<Scene>,
    settings: Settings,
    model: Model,
    state: State,
    ws: Workspace,
    book: Bookkeeping,
    walls: Arc<Vec<Vector2<f64>>>,
    /// Open, or the scene's periodic box.
    space: Space,
    times: TermTimes,
    /// How often each variant of the pair sweep ran (see [`crate::physics::pairs`]).
    sweeps: BTreeMap<&'static str, u64>,
}

// the session moves simulations between threads
const _: () = {
    const fn send<T: Send>() {}
    send::<Simulation>();
    send::<Snapshot>();
};

impl Simulation {
    /// The initial state of `scene` with `settings` (validated with [`Settings::new`]).
    pub fn new(scene: &Scene, settings: Settings) -> Simulation {
        Simulation::build(Arc::new(scene.clone()), settings)
    }

    /// The initial state of `scene` with its own settings changed by `changes`.
    pub fn of(scene: &Scene, changes: &[Change]) -> Result<Simulation, SettingError> {
        Ok(Simulation::new(scene, Settings::new(scene, changes)?))
    }

    /// The initial state of a shared scene.
    pub fn build(scene: Arc<Scene>, settings: Settings) -> Simulation {
        let (state, walls, layers) = initial_state(&scene, &settings);
        let nf = state.d.n_fluid;
        let book = Bookkeeping {
            tank: tank::Tank::of(&scene, nf, settings.spacing, layers),
            potential: check::potential_budget(
                &scene,
                &state.d.x[..nf],
                &state.d.v[..nf],
                &state.d.mass[..nf],
                &walls,
            ),
            excess_perimeter: check::excess_perimeter(&scene),
        };
        Simulation::assemble(scene, settings, state, book, walls)
    }

    /// A simulation of `scene` with `settings` from another's snapshot (same spacing: the
    /// same particles), its forces evaluated afresh at the snapshot's state.
    pub fn from_snapshot(
        scene: Arc<Scene>,
        settings: Settings,
        snap: &Snapshot,
    ) -> Result<Simulation, SettingError> {
        let nf = snap.state.d.n_fluid;
        let walls: Vec<Vector2<f64>> = snap.state.d.x[nf..].to_vec();
        let mut state = snap.state.clone();
        state.d.hs.iter_mut().for_each(|h| *h = settings.h());
        if let Some(t) = &snap.book.tank
            && crate::scene::geometry::wall_layers(settings.h_factor) > t.layers
        {
            return Err(SettingError {
                key: Key::HFactor,
                field: None,
                problem: "the snapshot's walls have too few layers for this h/Δx".into(),
            });
        }
        let book = snap.book.clone();
        Ok(Simulation::assemble(
            scene,
            settings,
            state,
            book,
            Arc::new(walls),
        ))
    }

    fn assemble(
        scene: Arc<Scene>,
        settings: Settings,
        state: State,
        book: Bookkeeping,
        walls: Arc<Vec<Vector2<f64>>>,
    ) -> Simulation {
        let nf = state.d.n_fluid;
        let ws = Workspace {
            spray: spray::Clusters::none(nf),
            surface: state::Surface {
                grad_c: vec![Vector2::zeros(); nf],
                div_r: vec![0.0; nf],
                flags: vec![false; nf],
                near: vec![false; nf],
                curvature: vec![f64::NAN; nf],
                fresh: false,
            },
            v_half: vec![Vector2::zeros(); nf],
            rho_half: vec![0.0; nf],
            ..Default::default()
        };
        let mut sim = Simulation {
            model: model_of(&scene, &settings),
            space: scene.space(),
            scene,
            settings,
            state,
            ws,
            book,
            walls,
            times: TermTimes::default(),
            sweeps: BTreeMap::new(),
        };
        sim.evaluate();
        sim
    }

    /// The scene as loaded (geometry, material, the terms it models).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The scene, shared.
    pub fn shared_scene(&self) -> Arc<Scene> {
        self.scene.clone()
    }

    /// The settings in use.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The instructions the vector passes run on (chosen from the `simd` setting).
    pub fn backend(&self) -> crate::lanes::Backend {
        self.settings.backend()
    }

    /// The approximation in use.
    pub fn approximation(&self) -> Approximation {
        self.settings.approximation()
    }

    /// The physics model built for the scene and settings.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.state.time
    }

    /// Free the memory a step fills in full before it reads it and keeps only to reuse:
    /// the pair table with its sum arrays, the packed particles, the corrected sweep's
    /// sums, the neighbour search's grid (at 200,000 particles about a third of the
    /// engine's memory). Between steps nothing reads them, so the results do not
    /// change; the next step allocates them again. The session calls it before each
    /// frame, where a recording's copies of the fields would otherwise come on top of
    /// them.
    pub fn release_scratch(&mut self) {
        let ws = &mut self.ws;
        ws.table.release();
        ws.table_kept = false;
        ws.packed = Vec::new();
        ws.walls_packed = false;
        ws.p_sym = Vec::new();
        ws.moments = Vec::new();
        ws.search = Default::default();
        ws.band = Default::default();
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.state.step
    }

    /// The last step's time step and the limit that set it (dt 0 before the first).
    pub fn last_step(&self) -> StepInfo {
        self.state.last
    }

    /// Number of fluid particles.
    pub fn fluid_particles(&self) -> usize {
        self.state.d.n_fluid
    }

    /// Wall particle positions.
    pub fn walls(&self) -> &Arc<Vec<Vector2<f64>>> {
        &self.walls
    }

    /// Time spent per physics term so far.
    pub fn term_times(&self) -> &TermTimes {
        &self.times
    }

    /// How many times each variant of the pair sweep ran (see [`crate::physics::pairs`]).
    pub fn sweep_variants(&self) -> &BTreeMap<&'static str, u64> {
        &self.sweeps
    }

    /// The fluid's arrays, in slot order.
    pub fn fluid(&self) -> FluidView<'_> {
        let nf = self.state.d.n_fluid;
        let d = &self.state.d;
        FluidView {
            x: &d.x[..nf],
            v: &d.v[..nf],
            rho: &d.rho[..nf],
            p: &d.p[..nf],
            mass: &d.mass[..nf],
            surface: &self.ws.surface.flags,
            curvature: &self.ws.surface.curvature,
            id: &self.state.id,
        }
    }

    /// The wall particles' pressures (in the order of [`Simulation::walls`]), Pa.
    pub fn wall_pressures(&self) -> &[f64] {
        &self.state.d.p[self.state.d.n_fluid..]
    }

    /// The last evaluation's accelerations and density rates, in slot order.
    pub fn rates(&self) -> (&[Vector2<f64>], &[f64]) {
        (&self.state.rates.acc, &self.state.rates.drho)
    }

    /// The neighbour list of fluid slot `k` (slot indices; entries ≥ the fluid count are
    /// wall particles).
    pub fn neighbours_of(&self, k: usize) -> &[u32] {
        self.ws.nb.of(k)
    }

    /// The neighbours of the particle with id `id` within the kernel's support: fluid
    /// particle ids, and wall particles as indices into [`Simulation::walls`]. Empty for an
    /// id that is not a fluid particle.
    pub fn neighbours_of_particle(&self, id: u32) -> (Vec<u32>, Vec<u32>) {
        let nf = self.state.d.n_fluid;
        let Some(k) = self.state.id.iter().position(|&i| i == id) else {
            return (Vec::new(), Vec::new());
        };
        let x = &self.state.d.x;
        let h = self.settings.h();
        let s2 = self.settings.kernel.support(h).powi(2);
        let (mut fluid, mut walls) = (Vec::new(), Vec::new());
        for &j in self.ws.nb.of(k) {
            let j = j as usize;
            if self.space.separation_of(x[j], x[k]).norm_squared() >= s2 {
                continue;
            }
            if j < nf {
                fluid.push(self.state.id[j]);
            } else {
                walls.push((j - nf) as u32);
            }
        }
        (fluid, walls)
    }

    /// A copy of the particle state and bookkeeping.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            state: self.state.clone(),
            book: self.book.clone(),
        }
    }

    /// The most kinetic energy the initial state (at rest) could release, J/m (see
    /// [`check::potential_budget`] and [`check::excess_perimeter`]); 0: no check.
    pub fn energy_budget(&self) -> f64 {
        self.book.potential
            + self
                .model
                .surface_tension
                .map_or(0.0, |s| s * self.book.excess_perimeter)
    }

    /// Apply a change. A live one takes effect from the next step on (when it changes the
    /// forces they are re-evaluated at once at the current state, so the next step is
    /// consistent); a rebuild one (the spacing), or an h/Δx the tank's wall layers do not
    /// cover, is left for a reset ([`Applied::AtReset`]). A value the scene does not allow
    /// is refused and nothing changes.
    pub fn apply(&mut self, change: Change) -> Result<Applied, SettingError> {
        let mut next = self.settings.clone();
        next.set(&self.scene, change)?;
        if change.key().info().applies == crate::settings::Applies::Rebuild {
            return Ok(Applied::AtReset(format!(
                "{} lays out new particles",
                change.key().info().label
            )));
        }
        if let (Change::HFactor(hf), Some(t)) = (change, &self.book.tank) {
            let need = crate::scene::geometry::wall_layers(hf);
            if need > t.layers {
                return Ok(Applied::AtReset(format!(
                    "h/Δx = {hf} needs {need} wall layers; the tank was laid out with {}",
                    t.layers
                )));
            }
        }
        let forces = matches!(
            change.key(),
            Key::Scheme
                | Key::Kernel
                | Key::Split
                | Key::HFactor
                | Key::ArtificialViscosity
                | Key::DensityDiffusion
                | Key::SurfaceTension
                | Key::Walls
        );
        if change.key() == Key::SplitTerms
            && next.split_terms != self.settings.split_terms
            && self.state.step == 0
        {
            // the constructor's one evaluation must not appear under the other mode's names
            self.times = TermTimes::default();
        }
        // the predictor–corrector's first step reads the last evaluation's density rate,
        // which the Verlet integrator's evaluations do not sum (see `pair_sweep`)
        let to_pc = change == Change::Integrator(Integrator::PredictorCorrector)
            && self.settings.integrator != Integrator::PredictorCorrector;
        self.settings = next;
        self.model = model_of(&self.scene, &self.settings);
        if let Change::HFactor(_) = change {
            let h = self.settings.h();
            self.state.d.hs.iter_mut().for_each(|x| *x = h);
        }
        if forces || to_pc {
            self.evaluate();
        }
        Ok(Applied::Live)
    }

    /// Advance one time step.
    pub fn step(&mut self) -> Result<StepInfo, Divergence> {
        self.step_with(None)
    }

    /// Advance one step of `dt` instead of the limits' (two simulations in lockstep take
    /// the smaller of their steps; see [`crate::session::Command::Compare`]). The step is
    /// reported under the limit that sets this simulation's own step, or
    /// [`Limit::Lockstep`] when `dt` is smaller.
    pub fn step_with(&mut self, dt: Option<f64>) -> Result<StepInfo, Divergence> {
        // the whole step on a thread of the pool: its parallel loops then start from a
        // worker (no hand-over from an outside thread for each of them), and a loop too
        // short to split runs in place; the pool's other threads stay awake for the step
        // (see `help_until`)
        awake(|| self.step_in_pool(dt))
    }

    /// [`Simulation::step_with`]'s work.
    fn step_in_pool(&mut self, dt: Option<f64>) -> Result<StepInfo, Divergence> {
        self.state.since_sort += 1;
        if self.state.since_sort >= SORT_INTERVAL {
            self.sort_particles();
        }
        // the last step's end found the largest speed and acceleration (`verlet`)
        let own = match self.ws.maxima.take() {
            Some(maxima) if self.scene.file.time.fixed_dt.is_none() => {
                self.time_step_of(self.limits_of(maxima))
            }
            _ => self.time_step(),
        };
        if own.limit == Limit::Fixed {
            self.record_overstep(own.dt);
        }
        let info = match dt {
            Some(dt) if dt < own.dt => StepInfo {
                dt,
                limit: Limit::Lockstep,
            },
            _ => own,
        };
        let dt = info.dt;
        // spray clusters move as one body (physics::spray)
        self.ws
            .spray
            .move_together(&self.state.d.mass, &mut self.state.d.v);
        let end = if self.settings.integrator == Integrator::Verlet {
            self.verlet(dt)
        } else {
            self.predictor_corrector(dt);
            None
        };
        if end.is_none() {
            self.hold_spray();
        }
        self.state.time += dt;
        self.state.step += 1;
        self.state.last = info;
        if self.settings.shifting {
            self.shift();
        }
        let Some(end) = end else {
            self.track_tank();
            return self.check().map(|()| info);
        };
        // the fused end's findings (see `verlet`); if a particle left the flow now,
        // freezing it changes velocities those findings read: then the tank's own
        // check and the next step's limits from the state
        let newly = match &mut self.book.tank {
            Some(t) => t.apply(end.tank),
            None => false,
        };
        if newly {
            self.freeze_left();
            return self.check().map(|()| info);
        }
        let tests = self.tests();
        self.conclude(tests, end.any, end.kinetic.0 + end.kinetic.1)?;
        self.ws.maxima = Some(end.maxima);
        Ok(info)
    }

    /// Shift the fluid particles along the concentration gradient
    /// ([`crate::physics::shifting`]), at the step's end: the next step's neighbour test
    /// measures the shift with the drift (from the lists' own positions). Spray and the
    /// particles that left the tank are not shifted.
    fn shift(&mut self) {
        use crate::physics::shifting;
        let nf = self.state.d.n_fluid;
        let h = self.settings.h();
        let kernel = self.settings.kernel;
        let vmax = self.state.d.v[..nf]
            .iter()
            .map(|v| v.norm())
            .fold(0.0, f64::max);
        let params = shifting::Params {
            c: self.settings.cfl * vmax / self.model.eos.c0 * (2.0 * h).powi(2),
            w_dx: kernel.w(self.settings.spacing, h, 2),
            cap: 0.2 * h,
        };
        // a free surface is possible unless the box is periodic both ways or a channel
        let closed = self.space.period.iter().all(|p| p.is_some())
            || self.scene.file.walls.as_ref().is_some_and(|w| {
                w.has(crate::scene::Side::Bottom) && w.has(crate::scene::Side::Top)
            });
        if !closed && !self.ws.surface.fresh {
            self.detect_surface("shifting");
        }
        let f = self
            .state
            .d
            .fields(kernel, &self.ws.nb, self.settings.backend(), self.space);
        let packed = crate::physics::pairs::packed_of(&f);
        let s = &self.ws.surface;
        let surface = (!closed).then_some((&s.grad_c[..], &s.div_r[..]));
        let dr = self.times.time("shifting", || {
            shifting::displacements(&f, &packed, &params, surface)
        });
        let spray = self.ws.spray.flags();
        let left = |k: usize| {
            self.book
                .tank
                .as_ref()
                .is_some_and(|t| t.has_left(self.state.id[k]))
        };
        let keep: Vec<bool> = (0..nf).map(|k| left(k) || spray[k]).collect();
        let space = self.space;
        for (k, (x, d)) in self.state.d.x[..nf].iter_mut().zip(&dr).enumerate() {
            if !keep[k] {
                *x = space.wrap(*x + d);
            }
        }
        // the surface flags, the pair table and the packed entries were the old positions'
        self.ws.surface.fresh = false;
        self.ws.table.invalidate();
        self.ws.table_kept = false;
    }

    /// Spray is a drop at the ambient pressure (see physics::spray): its particles'
    /// density ρ0 and pressure p(ρ0).
    fn hold_spray(&mut self) {
        let eos = self.model.eos;
        for &k in self.ws.spray.members() {
            self.state.d.rho[k] = eos.rho0;
            self.state.d.p[k] = eos.pressure(eos.rho0);
        }
    }

    /// Sort the fluid particles by grid cell (edge: the search radius), so neighbours
    /// sit close in memory: as the flow mixes an unsorted order makes every pair a cache
    /// miss (measured: the dam break's step became 45% slower by t = 0.7 s). Walls
    /// never move and stay as laid out. The neighbour lists are rebuilt at the next
    /// evaluation.
    fn sort_particles(&mut self) {
        self.state.since_sort = 0;
        let nf = self.state.d.n_fluid;
        let x = &self.state.d.x[..nf];
        let h = self.settings.h();
        let cell = self.settings.kernel.support(h) + SKIN * h;
        let (mut lo, mut hi) = (
            Vector2::repeat(f64::INFINITY),
            Vector2::repeat(f64::NEG_INFINITY),
        );
        for p in x.iter().filter(|p| p.x.is_finite() && p.y.is_finite()) {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        if !lo.x.is_finite() {
            return;
        }
        let nx = ((hi.x - lo.x) / cell) as usize + 1;
        let ny = ((hi.y - lo.y) / cell) as usize + 1;
        let key = |p: &Vector2<f64>| {
            let cx = (((p.x - lo.x) / cell).max(0.0) as usize).min(nx - 1);
            let cy = (((p.y - lo.y) / cell).max(0.0) as usize).min(ny - 1);
            cy * nx + cx
        };
        // each particle's key computed once (a comparison computed two, with two
        // divisions each: the sort took 0.5% of a run), ties in slot order: the order a
        // stable sort by the key gives
        let keys: Vec<usize> = x.iter().map(key).collect();
        let mut order: Vec<usize> = (0..nf).collect();
        order.sort_unstable_by_key(|&k| (keys[k], k));
        state::permute_fluid(&mut self.state, &mut self.ws, &mut self.book, &order);
    }

    /// Update the open tank's record (see `tank`) and freeze who left.
    fn track_tank(&mut self) {
        let Some(t) = &mut self.book.tank else {
            return;
        };
        let h = self.settings.h();
        let nf = self.state.d.n_fluid;
        let support = self.settings.kernel.support(h);
        if t.track(&self.state.d.x[..nf], &self.state.id, support, SKIN * h) {
            self.freeze_left();
        }
    }

    /// Let the spray clusters (see [`crate::physics::spray`]) fly: the body force alone
    /// accelerates their particles, their density no longer changes (the step then
    /// holds it at ρ0).
    fn fly_spray(&mut self) {
        let g = self.model.gravity.unwrap_or_else(Vector2::zeros);
        let Rates { acc, drho } = &mut self.state.rates;
        for &k in self.ws.spray.members() {
            acc[k] = g;
            drho[k] = 0.0;
        }
    }

    /// Hold the particles that left the flow (see `tank`) where they are: no
    /// acceleration, no density rate.
    fn freeze_left(&mut self) {
        let Some(t) = &self.book.tank else {
            return;
        };
        if t.left() == 0 {
            return;
        }
        let Rates { acc, drho } = &mut self.state.rates;
        for (k, &id) in self.state.id.iter().enumerate() {
            if t.has_left(id) {
                acc[k] = Vector2::zeros();
                drho[k] = 0.0;
                self.state.d.v[k] = Vector2::zeros();
            }
        }
    }
}

/// A scene's particles at t = 0 with these settings: the fluid in its initial flow (at
/// rest without one, with a hydrostatic density under gravity), the walls, and how many
/// wall layers were laid out.
fn initial_state(scene: &Scene, settings: &Settings) -> (State, Arc<Vec<Vector2<f64>>>, usize) {
    let f = &scene.file;
    let dx = settings.spacing;
    let h = settings.h();
    let eos = crate::physics::eos::Tait::new(f.material.density, scene.sound_speed())
        .with_background(f.material.background_pressure);
    let layout = scene.layout(dx, settings.h_factor);
    let n_fluid = layout.fluid.len();
    let n = n_fluid + layout.walls.len();
    let rho0 = f.material.density;
    let mut x = layout.fluid.clone();
    x.extend_from_slice(&layout.walls);
    let mut rho = vec![rho0; n];
    let mut v = vec![Vector2::zeros(); n_fluid];
    // the walls at their prescribed velocities (a moving side's; the rest at rest)
    v.extend_from_slice(&layout.wall_velocity);
    if f.initial.is_some() {
        // a given flow: its velocity, and ρ from its pressure
        for i in 0..n_fluid {
            if let Some((u, p)) = scene.initial_flow(x[i]) {
                v[i] = u;
                // the flow's pressure over the background
                rho[i] = eos.density(eos.background + p);
            }
        }
    } else if let Some(g) = f.physics.gravity.map(Vector2::from) {
        // hydrostatic start under gravity: ρ from p = ρ0 |g| (top − y); along a periodic
        // axis the body force drives a flow (a channel's) that no pressure balances
        let space = scene.space();
        let g = Vector2::from_fn(|k, _| if space.period[k].is_some() { 0.0 } else { g[k] });
        let gn = g.norm();
        if gn > 0.0 {
            let (_, hi) = scene.fluid_bounds();
            let up = -g / gn;
            let top = up.dot(&hi).max(up.dot(&Vector2::new(0.0, hi.y)));
            for i in 0..n_fluid {
                let depth = (top - up.dot(&x[i])).max(0.0);
                rho[i] = eos.density(rho0 * gn * depth);
            }
        }
    }
    let mut mass = vec![0.0; n];
    let mut volume = vec![dx * dx; n];
    for i in 0..n_fluid {
        mass[i] = rho[i] * layout.area[i];
        volume[i] = layout.area[i];
    }
    for m in &mut mass[n_fluid..] {
        *m = rho0 * dx * dx;
    }
    let p = rho.iter().map(|&r| eos.pressure(r)).collect();
    let state = State {
        time: 0.0,
        step: 0,
        last: StepInfo {
            dt: 0.0,
            limit: Limit::Acoustic,
        },
        d: Particles {
            n_fluid,
            v,
            p,
            mass,
            volume,
            hs: vec![h; n],
            x,
            rho,
        },
        rates: Rates {
            acc: vec![Vector2::zeros(); n_fluid],
            drho: vec![0.0; n_fluid],
        },
        id: (0..n_fluid as u32).collect(),
        since_sort: 0,
        fixed_over: None,
    };
    (state, Arc::new(layout.walls), layout.layers)
}

/// The physics model's terms that a scene needs with these settings (α, δ and surface tension come from
/// the settings, the rest from the scene).
fn model_of(scene: &Scene, settings: &Settings) -> Model {
    let f = &scene.file;
    let positive = |v: f64| (v > 0.0).then_some(v);
    Model {
        eos: eos::Tait::new(f.material.density, scene.sound_speed())
            .with_background(f.material.background_pressure),
        gravity: f.physics.gravity.map(Vector2::from),
        central: f
            .physics
            .central
            .as_ref()
            .map(|c| crate::physics::central::Central {
                centre: Vector2::from(c.centre),
                omega2: c.omega * c.omega,
            }),
        viscosity: positive(f.material.viscosity),
        viscous_form: f.physics.viscous_form,
        artificial_viscosity: positive(settings.artificial_viscosity),
        density_diffusion: positive(settings.density_diffusion),
        surface_tension: f
            .physics
            .surface_tension
            .filter(|_| settings.surface_tension),
        walls: f.walls.is_some(),
        wall_model: settings.walls,
        free_surface_pressure: f.physics.free_surface_pressure,
    }
}

/// Run `work` on a thread of the pool with the pool's other threads awake until it
/// ends (see [`help_until`]); returns its result, or passes its panic on.
fn awake<R: Send>(work: impl FnOnce() -> R + Send) -> R {
    let done = AtomicBool::new(false);
    rayon::scope(|s| {
        for _ in 1..rayon::current_num_threads() {
            let done = &done;
            s.spawn(move |_| help_until(done));
        }
        // undone however the work ends (a panic too: the helpers must stop for the
        // scope to end and pass the panic on)
        let _stepping = Stepping::on(&done);
        work()
    })
}

thread_local! {
    /// Steps in progress on this thread (a step's loops may run another simulation's
    /// step in their waits, so more than one).
    static STEPPING: std::cell::Cell<u32> = const { std::cell::Cell::new(0) };
}

/// A step in progress on this thread: counted in [`STEPPING`] while it lives; when
/// dropped, the step is over, however it ended, and its helpers are told so.
struct Stepping<'a>(&'a AtomicBool);

impl<'a> Stepping<'a> {
    fn on(done: &'a AtomicBool) -> Self {
        STEPPING.with(|s| s.set(s.get() + 1));
        Stepping(done)
    }
}

impl Drop for Stepping<'_> {
    fn drop(&mut self) {
        STEPPING.with(|s| s.set(s.get() - 1));
        self.0.store(true, Ordering::Release);
    }
}

/// One of the pool's threads during a step: take the step's parallel work as it appears
/// until `done`, instead of sleeping between the step's loops. A step runs some twenty
/// parallel loops of 20–500 µs with short serial stretches between them; a rayon thread
/// that finds no work goes to sleep within microseconds, and waking it again cost
/// 60–200 µs on the 2-core VMs here (measured with two 50 µs halves of a `rayon::join`:
/// 85–186 µs a join with the pool's own sleeping, 57–90 µs with a thread kept awake so),
/// longer than many of the loops themselves. This is the spin-wait an OpenMP runtime
/// does before it sleeps. A thread that finds nothing offers its core to the system
/// now and then (`yield_now`), so a GUI's thread or another process still gets it.
/// Which thread runs which part of a loop does not change any result.
///
/// A thread with a step in progress beneath it returns at once: the step's own thread
/// (it took this task back while waiting in one of its loops) must not wait for its own
/// step, and a thread waiting inside another simulation's step must not wait for this
/// one (two simulations stepping at once, each on a thread that waits for the other's
/// helper beneath it, would wait for ever). So a helper only ever spins on a thread with
/// nothing of its own to finish.
fn help_until(done: &AtomicBool) {
    if STEPPING.with(|s| s.get()) > 0 {
        return;
    }
    spin_until(done);
}

#[cfg(test)]
mod pool_tests {
    use super::*;
    use crate::par::test_pool::{pool, without_hanging};
    use rayon::prelude::*;

    #[test]
    fn work_kept_awake_gives_its_result_and_ends() {
        // many short parallel loops, as in a step; each sum is exact in any order
        for threads in [1, 2, 3] {
            let sums = pool(threads).install(|| {
                awake(|| {
                    (0..200u64)
                        .map(|k| {
                            (0..4096usize)
                                .into_par_iter()
                                .with_min_len(64)
                                .map(|i| i as u64 * k)
                                .sum::<u64>()
                        })
                        .collect::<Vec<_>>()
                })
            });
            assert!(
                sums.iter()
                    .enumerate()
                    .all(|(k, &s)| s == k as u64 * 4095 * 4096 / 2)
            );
        }
    }

    #[test]
    fn works_kept_awake_side_by_side_end() {
        // two simulations stepping at once on one pool (the tests do, and so may a
        // driver): each one's helpers may land on the other's thread
        let ok = without_hanging(|| {
            let steps = || {
                (0..400u64).all(|k| {
                    let sum = awake(|| {
                        (0..65536usize)
                            .into_par_iter()
                            .with_min_len(1024)
                            .map(|i| std::hint::black_box(i as u64 + k))
                            .sum::<u64>()
                    });
                    sum == 65535 * 65536 / 2 + 65536 * k
                })
            };
            let (a, b) = pool(2).install(|| rayon::join(steps, steps));
            a && b
        });
        assert!(ok);
    }

    #[test]
    fn a_helper_on_the_works_own_thread_returns_at_once() {
        // with one thread the helper can only run on the work's own thread (when the
        // scope ends, the work still counted as in progress): it must not wait for the
        // work it is part of (that would hang)
        let stopped = without_hanging(|| {
            let done = AtomicBool::new(false);
            pool(1).install(|| {
                rayon::scope(|s| {
                    let done = &done;
                    s.spawn(move |_| help_until(done));
                    std::mem::forget(Stepping::on(done));
                })
            });
            done.load(Ordering::Acquire)
        });
        assert!(!stopped);
    }

    #[test]
    fn a_panic_in_the_work_is_passed_on_and_the_helpers_stop() {
        let r = without_hanging(|| {
            pool(2).install(|| {
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    awake(|| {
                        let s: u64 = (0..10_000u64).into_par_iter().sum();
                        if s > 0 {
                            panic!("diverged");
                        }
                        s
                    })
                }))
                .is_err()
            })
        });
        assert!(r);
    }
}
