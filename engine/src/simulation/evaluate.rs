//! Evaluating the rates at the current state: neighbour lists, the equation of state, the
//! walls, the pair sweep and the terms after it.

use super::state::Surface;
use super::{Observer, SKIN, Simulation};
use crate::par::{PARTICLES_PER_TASK, halves};
use crate::physics::{
    central, continuity, free_surface, gravity, pairs, pairs::Sweep, pressure, spray,
    surface_tension, viscosity, walls,
};
use crate::scene::Integrator;
use crate::scheme::{PairMoments, Scheme};
use crate::space::Space;
use nalgebra::Vector2;
use rayon::prelude::*;

impl Simulation {
    /// Evaluate accelerations and density rates at the current state.
    pub(super) fn evaluate(&mut self) {
        self.evaluate_with(None, false);
    }

    /// [`Simulation::evaluate`] with the fluid's pressures, volumes and packed entries
    /// already set at this state (by the Verlet step's density update, see
    /// [`Simulation::verlet`]).
    pub(super) fn evaluate_packed(&mut self) {
        self.evaluate_with(None, true);
    }

    /// [`Simulation::evaluate`], handing each force term's contribution to the fluid's
    /// accelerations to `observe` (term name, acceleration before the term, after it).
    /// Pass-by-pass contributions need the split passes: `observe` is only given with
    /// split terms on (see [`Simulation::term_accelerations`]).
    fn evaluate_with(&mut self, mut observe: Option<&mut Observer<'_>>, packed: bool) {
        let kept = std::mem::take(&mut self.ws.table_kept);
        if !kept {
            self.ws.table.invalidate();
        }
        // the accelerations change: the last step's maxima are no longer theirs
        self.ws.maxima = None;
        // with the table kept the positions are those the continuity pass just checked
        self.refresh_neighbours(kept.then_some(false));
        if !packed {
            self.eos_and_pack();
        }
        if self.model.walls {
            self.update_walls();
        }
        self.pack_walls();
        let mut acc = std::mem::take(&mut self.state.rates.acc);
        // each half on the thread that sums its pairs and updates it (see `halves`): on
        // one thread these loops over every particle leave the other half's cache lines
        // in this core's cache, from where the other thread fetches them
        halves(acc.len(), &mut acc[..], |_, acc| acc.fill(Vector2::zeros()));
        let by_wall = self.pair_sweep(&mut observe, &mut acc);
        if self.model.walls && self.model.wall_model.viscous() {
            let before = observe.as_ref().map(|_| acc.clone());
            self.wall_viscosity(&mut acc);
            if let (Some(obs), Some(before)) = (observe.as_mut(), before) {
                obs("wall_viscosity", &before, &acc);
            }
        }
        let corrected = self.settings.scheme != Scheme::Sph;
        let surface_tension = self.model.surface_tension.is_some();
        if (corrected && self.model.free_surface_pressure) || surface_tension {
            self.near_surface("surface_band");
        }
        let mut fallbacks = 0;
        if corrected {
            fallbacks += self.corrected_pressure(&mut observe, &by_wall, &mut acc);
        }
        if let Some(sigma) = self.model.surface_tension {
            fallbacks += self.surface_tension(&mut observe, sigma, &mut acc);
        }
        if let Some(g) = self.model.gravity {
            let before = observe.as_ref().map(|_| acc.clone());
            self.times.time("gravity", || {
                halves(acc.len(), &mut acc[..], |_, acc| gravity::apply(g, acc))
            });
            if let (Some(obs), Some(before)) = (observe.as_mut(), before) {
                obs("gravity", &before, &acc);
            }
        }
        if let Some(c) = self.model.central {
            let before = observe.as_ref().map(|_| acc.clone());
            let x = &self.state.d.x[..acc.len()];
            self.times
                .time("central", || central::apply(c, x, &mut acc));
            if let (Some(obs), Some(before)) = (observe.as_mut(), before) {
                obs("central", &before, &acc);
            }
        }
        self.ws.fallbacks = fallbacks;
        self.state.rates.acc = acc;
        self.fly_spray();
        self.freeze_left();
    }

    /// Does the scene need the free-surface flags (surface tension, or a corrected
    /// pressure with the free-surface condition)?
    fn needs_surface(&self) -> bool {
        self.model.surface_tension.is_some()
            || (self.settings.scheme != Scheme::Sph && self.model.free_surface_pressure)
    }

    /// Rebuild the neighbour lists and the spray clusters if the particles moved more
    /// than the lists' skin allows (or the kernel or h changed); else release the
    /// clusters that touched other fluid. With `known` the test's answer is known: false
    /// where the positions are those of the last call (the Verlet force evaluation after
    /// its continuity pass), or what the Verlet step's drift measured on its way
    /// ([`Moved`], see [`Simulation::verlet`]); without it the displacements are measured
    /// here.
    fn refresh_neighbours(&mut self, known: Option<bool>) {
        let nf = self.state.d.n_fluid;
        let kernel = self.settings.kernel;
        let h = self.settings.h();
        // Verlet lists: search within κh + skin and rebuild only once a pair's separation
        // may have shrunk by more than the skin since the last search (or the kernel
        // changed); then every pair within κh is always in the lists, and pairs beyond κh
        // contribute W = ∇W = 0. A pair's separation changes by |Δx_i − Δx_j| (Δ: the
        // displacement since the search), which is at most the two largest displacements
        // added, d_1 + d_2, and at most the diagonal of the box around every displacement
        // and the walls' zero. The smaller bound is taken: the box's is about d_1 where
        // the fast particles move alike (a surge, a falling column; the sph dam break
        // searched 2,112 times in its 7,923 steps with d_1 + d_2 alone, 1,600 with both).
        let skin = SKIN * h;
        let space = self.space;
        let ws = &mut self.ws;
        let x = &self.state.d.x;
        let moved = known.unwrap_or_else(|| {
            ws.built_at.len() != nf || {
                let b = crate::par::halves_reduce(
                    nf,
                    (&x[..nf], &ws.built_at[..]),
                    |_, (x, x0)| Moved::of(x, x0, space),
                    Moved::merge,
                );
                b.bound() > skin
            }
        });
        let support = kernel.support(h);
        if moved || ws.built_for != Some((kernel, h)) {
            let radius = vec![support + skin; x.len()];
            // wall particles need only their fluid neighbours (the wall condition sums
            // over the fluid; walls never interact with walls); with each fluid
            // particle's neighbour counts within the support, from which the spray
            // clusters are found (physics::spray). Into the old lists' storage: one set
            // of lists at a time (at 200,000 particles two would be the run's peak
            // memory), and no fresh pages to fault in at each search.
            let (nb, search) = (&mut ws.nb, &mut ws.search);
            let backend = self.settings.backend();
            self.times.time("neighbours", || {
                if space.is_periodic() {
                    // the particles and their images across the box's sides, whose list
                    // entries become their particles. A channel's walls run along a
                    // periodic side: they are imaged too (so that the fluid sees the walls
                    // across it), and their lists are searched in full (so that a wall
                    // particle sees the fluid's images; its wall entries are not summed)
                    let walls = x.len() > nf;
                    let imaged = if walls { &x[..] } else { &x[..nf] };
                    let (images, of) = space.images(imaged, support + skin);
                    let all: Vec<Vector2<f64>> = x.iter().chain(&images).copied().collect();
                    let radius = vec![support + skin; all.len()];
                    let sources = if walls { x.len() } else { nf };
                    nb.search_counting_into(search, &all, &radius, sources, support, backend);
                    nb.fold_images(x.len(), &of);
                } else {
                    nb.search_counting_into(search, x, &radius, nf, support, backend)
                }
            });
            let counts = ws.search.counts();
            // into the array the last search filled (a new one is faulted in afresh)
            ws.built_at.clear();
            ws.built_at.extend_from_slice(&x[..nf]);
            ws.built_for = Some((kernel, h));
            let max = spray::max_cluster(support, self.settings.spacing);
            // particles that left the tank stay frozen, in no cluster
            let out: Vec<bool> = match &self.book.tank {
                Some(t) if t.left() > 0 => self.state.id.iter().map(|&id| t.has_left(id)).collect(),
                _ => Vec::new(),
            };
            let nb = &ws.nb;
            ws.spray = self.times.time("spray", || {
                spray::Clusters::find(x, nb, nf, support, max, counts, &out, space)
            });
        } else if !ws.spray.members().is_empty() {
            let (nb, sp) = (&ws.nb, &mut ws.spray);
            self.times
                .time("spray", || sp.release_touched(x, nb, nf, support, space));
        }
    }

    /// Fluid pressures from the equation of state and volumes m/ρ, and the fluid
    /// particles packed for the pair sweep, in one pass (see [`pairs::pack_fluid`]);
    /// with split terms the equation of state in a pass of its own, timed apart.
    fn eos_and_pack(&mut self) {
        let eos = self.model.eos;
        let (d, packed) = (&mut self.state.d, &mut self.ws.packed);
        if !self.settings.split_terms {
            self.times
                .time("eos+pack", || pairs::pack_fluid(d, Some(eos), packed));
            return;
        }
        let nf = d.n_fluid;
        let (p, rho) = (&mut d.p[..nf], &d.rho[..nf]);
        self.times.time("eos", || {
            p.par_iter_mut()
                .zip(rho)
                .with_min_len(PARTICLES_PER_TASK)
                .for_each(move |(p, rho)| *p = eos.pressure(*rho))
        });
        self.times
            .time("pack", || pairs::pack_fluid(d, None, packed));
    }

    /// The wall particles packed for the pair sweep (after their update), timed with
    /// the packing.
    fn pack_walls(&mut self) {
        let f = self.state.d.fields(
            self.settings.kernel,
            &self.ws.nb,
            self.settings.backend(),
            self.space,
        );
        let packed = &mut self.ws.packed;
        self.times.time("pack", || pairs::pack_walls(&f, packed));
        self.ws.walls_packed = true;
    }

    /// The wall particles' pressure, density and mass from the fluid beside them.
    fn update_walls(&mut self) {
        let (eos, gravity) = (self.model.eos, self.model.gravity);
        let nw = self.walls.len();
        let model = self.model.wall_model;
        if model == walls::WallModel::Dynamic
            && let Some(since) = self.ws.dynamic_since
        {
            // the walls' own continuity equation, over the time since their last update
            let dt = self.state.time - since;
            self.ws.dynamic_since = Some(self.state.time);
            let (f, out) = self.state.d.wall_update(
                self.settings.kernel,
                &self.ws.nb,
                self.settings.backend(),
                self.space,
            );
            self.times
                .time("walls", || walls::dynamic(&f, &eos, dt, out));
            // the viscous term sees them at their own velocity
            self.ws.slip.clear();
            self.ws
                .slip
                .extend_from_slice(&self.state.d.v[self.state.d.n_fluid..]);
            return;
        }
        // dynamic walls start from the extrapolated densities
        self.ws.dynamic_since = (model == walls::WallModel::Dynamic).then_some(self.state.time);
        let no_slip = model.viscous();
        let (f, mut out) = self.state.d.wall_update(
            self.settings.kernel,
            &self.ws.nb,
            self.settings.backend(),
            self.space,
        );
        if no_slip {
            self.ws.slip.resize(nw, Vector2::zeros());
            out.slip = Some(&mut self.ws.slip[..]);
        } else {
            self.ws.slip = Vec::new();
        }
        self.times
            .time("walls", || walls::update(&f, &eos, gravity, out));
    }

    /// No-slip walls' viscous acceleration of the fluid ([`walls::viscous`]).
    fn wall_viscosity(&mut self, acc: &mut [Vector2<f64>]) {
        let m = &self.model;
        let Some(params) = viscosity::Params::new(m.viscosity, m.viscous_form, None, m.eos.c0)
            .filter(|_| m.walls && m.wall_model.viscous() && m.viscosity.is_some())
        else {
            return;
        };
        let f = self.state.d.fields(
            self.settings.kernel,
            &self.ws.nb,
            self.settings.backend(),
            self.space,
        );
        let (packed, slip) = (&self.ws.packed, &self.ws.slip);
        self.times.time("wall_viscosity", || {
            walls::viscous(&f, packed, &params, slip, acc)
        });
    }

    /// The continuity equation's parameters for the model.
    fn continuity_params(&self) -> continuity::Params {
        let m = &self.model;
        continuity::Params::new(
            m.density_diffusion,
            m.eos.c0,
            m.eos.rho0,
            m.gravity.unwrap_or_else(Vector2::zeros),
        )
    }

    /// The pairwise terms in one sweep (see [`crate::physics::pairs`]): continuity,
    /// viscosity, free-surface detection when needed, and with sph its symmetric pressure
    /// force; with a corrected scheme the pressure's moments ride on it. Sets the density
    /// rates and the surface flags; returns which fluid particles have a wall within
    /// their support.
    fn pair_sweep(
        &mut self,
        observe: &mut Option<&mut Observer<'_>>,
        acc: &mut [Vector2<f64>],
    ) -> Vec<bool> {
        let nf = self.state.d.n_fluid;
        let corrected = self.settings.scheme != Scheme::Sph;
        let model = &self.model;
        let split = self.settings.split_terms;
        // the Verlet integrator takes its density rate from its own continuity pass
        // (`density_rate`), which runs before the rate is read again: the force sweep's
        // would be overwritten unread, so it sums none (measured: the dam break 4–6%
        // faster, sph and fpm, one and two threads)
        let verlet = self.settings.integrator == Integrator::Verlet;
        let sweep = Sweep {
            continuity: (!verlet).then(|| self.continuity_params()),
            viscosity: viscosity::Params::new(
                model.viscosity,
                model.viscous_form,
                model.artificial_viscosity,
                model.eos.c0,
            ),
            pressure: !corrected,
            // the corrected pressure's sums ride on the fused sweep; with split terms
            // the pressure pass of its own (physics::pressure::accelerate) is timed
            moments: (corrected && !split).then(|| self.settings.approximation().tests()),
            detect: self.needs_surface() || (corrected && model.walls),
            split,
        };
        let ws = &mut self.ws;
        if sweep.moments.is_some() && !sweep.batches_corrected() {
            ws.p_sym.resize(nf, Vector2::zeros());
            ws.moments.resize(nf, PairMoments::default());
        } else {
            // the batched corrected sweep's moments stay in the pair table (no arrays
            // of them beside it: 104 bytes per particle less at the peak)
            ws.p_sym = Vec::new();
            ws.moments = Vec::new();
        }
        let f = self.state.d.fields(
            self.settings.kernel,
            &ws.nb,
            self.settings.backend(),
            self.space,
        );
        let mut by_wall = vec![false; nf];
        let Surface {
            grad_c,
            div_r,
            flags,
            fresh,
            ..
        } = &mut ws.surface;
        let mut out = pairs::Out {
            drho: &mut self.state.rates.drho,
            acc,
            grad_c,
            div_r,
            by_wall: &mut by_wall,
            p_sym: &mut ws.p_sym,
            moments: &mut ws.moments,
        };
        for (name, pass) in sweep.passes() {
            let before = observe.as_ref().map(|_| out.acc.to_vec());
            let table = &mut ws.table;
            let variant = self
                .times
                .time(name, || pass.run(&f, &ws.packed, table, &mut out));
            *self.sweeps.entry(variant).or_default() += 1;
            // continuity and detection passes produce rates and flags only
            let accelerates = pass.pressure || pass.viscosity.is_some();
            if let (Some(obs), Some(before), true) = (observe.as_mut(), before, accelerates) {
                obs(name, &before, out.acc);
            }
        }
        *fresh = sweep.detect;
        if sweep.detect {
            halves(nf, (&mut flags[..nf], &div_r[..nf]), |_, (flags, div_r)| {
                for (s, &d) in flags.iter_mut().zip(div_r) {
                    *s = free_surface::is_surface(d);
                }
            });
        }
        by_wall
    }

    /// A corrected scheme's pressure: the symmetric form in the surface band and beside
    /// walls, the scheme's corrected gradient elsewhere (see [`crate::physics::pressure`]).
    /// Returns the fallbacks.
    fn corrected_pressure(
        &mut self,
        observe: &mut Option<&mut Observer<'_>>,
        by_wall: &[bool],
        acc: &mut [Vector2<f64>],
    ) -> usize {
        let nf = self.state.d.n_fluid;
        let model = &self.model;
        let f = self.state.d.fields(
            self.settings.kernel,
            &self.ws.nb,
            self.settings.backend(),
            self.space,
        );
        let mut symmetric = if model.free_surface_pressure {
            self.ws.surface.near.clone()
        } else {
            vec![false; nf]
        };
        if model.walls {
            symmetric
                .iter_mut()
                .zip(by_wall)
                .for_each(|(s, &w)| *s |= w);
        }
        let before = observe.as_ref().map(|_| acc.to_vec());
        let approx = self.settings.approximation();
        let ws = &self.ws;
        let fused = !self.settings.split_terms;
        let backend = self.settings.backend();
        let fallbacks = self.times.time("pressure", || {
            if fused {
                if ws.p_sym.is_empty() {
                    let sums = pairs::TableSums(&ws.table);
                    pressure::select(&f, &ws.packed, &approx, &symmetric, &sums, acc, backend)
                } else {
                    let sums = (&ws.p_sym[..], &ws.moments[..]);
                    pressure::select(&f, &ws.packed, &approx, &symmetric, &sums, acc, backend)
                }
            } else {
                pressure::accelerate(&f, &ws.packed, &approx, &symmetric, acc)
            }
        });
        if let (Some(obs), Some(before)) = (observe.as_mut(), before) {
            obs("pressure", &before, acc);
        }
        self.ws.symmetric = symmetric;
        fallbacks
    }

    /// The surface band's curvature and, with `sigma`, the surface-tension force (see
    /// [`crate::physics::surface_tension`]). Returns the fallbacks.
    fn surface_tension(
        &mut self,
        observe: &mut Option<&mut Observer<'_>>,
        sigma: f64,
        acc: &mut [Vector2<f64>],
    ) -> usize {
        let before = observe.as_ref().map(|_| acc.to_vec());
        let band = self.curvature_band(Some(sigma), Some(&mut *acc), "surface_tension");
        if let (Some(obs), Some(before)) = (observe.as_mut(), before) {
            obs("surface_tension", &before, acc);
        }
        band
    }

    /// Curvature of the surface band into the workspace (and the force with `sigma`
    /// into `acc`), timed as `term`; returns the fallbacks.
    pub(super) fn curvature_band(
        &mut self,
        sigma: Option<f64>,
        acc: Option<&mut [Vector2<f64>]>,
        term: &'static str,
    ) -> usize {
        let kernel = self.settings.kernel;
        let (h, dx) = (self.settings.h(), self.settings.spacing);
        let ws = &mut self.ws;
        if ws.st_tables.as_ref().is_none_or(|(k, _)| *k != (kernel, h)) {
            ws.st_tables = Some(((kernel, h), surface_tension::Tables::new(kernel, h, dx)));
        }
        let f = self
            .state
            .d
            .fields(kernel, &ws.nb, self.settings.backend(), self.space);
        let approx = self.settings.approximation();
        let tables = &ws.st_tables.as_ref().expect("built above").1;
        let s = &mut ws.surface;
        let band = surface_tension::Band {
            f: &f,
            approx: &approx,
            grad_c: &s.grad_c,
            near: &s.near,
            tables,
            backend: f.backend,
        };
        let (work, curvature) = (&mut ws.band, &mut s.curvature);
        self.times.time(term, || {
            band.curvature_and_force(sigma, acc, work, curvature)
        })
    }

    /// The surface band's candidates of the current free-surface flags (free-surface
    /// particles and their fluid neighbours, [`free_surface::near_surface`]) into the
    /// workspace, timed as `term`: once an evaluation, for the corrected pressure's
    /// switch and for the band.
    pub(super) fn near_surface(&mut self, term: &'static str) {
        let f = self.state.d.fields(
            self.settings.kernel,
            &self.ws.nb,
            self.settings.backend(),
            self.space,
        );
        let s = &mut self.ws.surface;
        s.near = self
            .times
            .time(term, || free_surface::near_surface(&f, &s.flags));
    }

    /// The density rate alone at the current state (positions, velocities, densities;
    /// the walls as last updated) into the rates: the continuity pass of
    /// [`crate::scene::Integrator::Verlet`], whose velocities are the half-step ones. It
    /// builds the pair table of these positions (timed with it), which the force sweep
    /// that follows at the same positions reuses. With `packed`, the fluid is packed
    /// and the lists' test answered already (by the step's drift, see
    /// [`Simulation::verlet`]): whether the particles moved too far for the lists.
    pub(super) fn density_rate(&mut self, packed: Option<bool>) {
        self.ws.table.invalidate();
        self.refresh_neighbours(packed);
        // the volumes m/ρ at these densities, and the particles packed; the walls as
        // last updated, which every evaluation packs after it updates them: packed
        // again only if `packed` was released since
        if packed.is_none() {
            let (d, packed) = (&mut self.state.d, &mut self.ws.packed);
            self.times
                .time("pack", || pairs::pack_fluid(d, None, packed));
        }
        if !self.ws.walls_packed {
            self.pack_walls();
        }
        let c = self.continuity_params();
        let ws = &mut self.ws;
        let f = self.state.d.fields(
            self.settings.kernel,
            &ws.nb,
            self.settings.backend(),
            self.space,
        );
        // the corrected schemes' force sweep needs W as well
        let values = self.settings.scheme != Scheme::Sph;
        let (table, packed) = (&mut ws.table, &ws.packed);
        let drho = &mut self.state.rates.drho;
        let variant = self.times.time("continuity_half_step", || {
            Sweep::continuity(c, &f, packed, table, values, drho)
        });
        ws.table_kept = true;
        *self.sweeps.entry(variant).or_default() += 1;
        // spray and particles that left keep their rates (what the last evaluation gave
        // them: g and 0), their density rate 0
        self.fly_spray();
        self.freeze_left();
    }

    /// Colour gradient, ∇·r and free-surface flags of the current state, timed as `term`.
    pub(super) fn detect_surface(&mut self, term: &'static str) {
        let f = self.state.d.fields(
            self.settings.kernel,
            &self.ws.nb,
            self.settings.backend(),
            self.space,
        );
        let s = &mut self.ws.surface;
        self.times.time(term, || {
            free_surface::detect(&f, &mut s.grad_c, &mut s.div_r, &mut s.flags)
        });
        s.fresh = true;
    }

    /// The acceleration of every fluid particle (in slot order, like the engine's own
    /// arrays) by each force term on its own, at the current state: `(term,
    /// accelerations)` for the terms the scene models, in evaluation order — sph:
    /// `pressure`, `viscosity` (laminar and artificial); the corrected schemes:
    /// `viscosity`, then their `pressure`; then `surface_tension`, `gravity`. Their sum
    /// is what the fused evaluation gives at this state, to rounding (the step's own
    /// accelerations were evaluated at its predicted velocity, these at the current
    /// one), except for spray (see [`crate::physics::spray`]), which the engine then
    /// moves by gravity alone whatever its terms. The terms are evaluated one pass each
    /// on a copy, so the simulation is left untouched and a run that asks for them
    /// follows the same trajectory bit for bit.
    pub fn term_accelerations(&self) -> Vec<(&'static str, Vec<Vector2<f64>>)> {
        let mut probe = self.clone();
        probe.settings.split_terms = true;
        let mut terms: Vec<(&'static str, Vec<Vector2<f64>>)> = Vec::new();
        let mut observe = |name: &'static str, before: &[Vector2<f64>], after: &[Vector2<f64>]| {
            let delta: Vec<Vector2<f64>> = after.iter().zip(before).map(|(a, b)| a - b).collect();
            match terms.iter_mut().find(|(n, _)| *n == name) {
                Some((_, sum)) => sum.iter_mut().zip(&delta).for_each(|(s, d)| *s += d),
                None => terms.push((name, delta)),
            }
        };
        probe.evaluate_with(Some(&mut observe), false);
        terms
    }
}

/// The displacements since the last neighbour search, as far as the lists' validity
/// needs them (see [`Simulation::refresh_neighbours`]): the two largest squared lengths,
/// and the box around every displacement and the origin. Merged in any order to the
/// same result (maxima and minima are exact).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Moved {
    d1: f64,
    d2: f64,
    lo: Vector2<f64>,
    hi: Vector2<f64>,
}

impl Moved {
    /// The displacements `x − x0` (the minimum image in a periodic box), particle by
    /// particle.
    pub(super) fn of(x: &[Vector2<f64>], x0: &[Vector2<f64>], space: Space) -> Moved {
        if space.is_periodic() {
            return x.iter().zip(x0).fold(Moved::default(), |b, (x, x0)| {
                b.add(space.separation_of(*x, *x0))
            });
        }
        let open = crate::space::separation_of;
        x.iter()
            .zip(x0)
            .fold(Moved::default(), |b, (x, x0)| b.add(open(*x, *x0)))
    }

    /// With one more displacement.
    #[inline]
    fn add(self, d: Vector2<f64>) -> Moved {
        self.largest(d.norm_squared()).boxed(d, d)
    }

    /// With `d` (a squared length) among the two largest.
    #[inline]
    fn largest(self, d: f64) -> Moved {
        let (d1, d2) = if d > self.d1 {
            (d, self.d1)
        } else if d > self.d2 {
            (self.d1, d)
        } else {
            (self.d1, self.d2)
        };
        Moved { d1, d2, ..self }
    }

    /// With the box grown to hold `lo..hi`.
    #[inline]
    fn boxed(self, lo: Vector2<f64>, hi: Vector2<f64>) -> Moved {
        Moved {
            lo: self.lo.inf(&lo),
            hi: self.hi.sup(&hi),
            ..self
        }
    }

    /// Both sets of displacements.
    pub(super) fn merge(a: Moved, b: Moved) -> Moved {
        a.largest(b.d1).largest(b.d2).boxed(b.lo, b.hi)
    }

    /// The most any pair's separation can have shrunk: the smaller of d_1 + d_2 and
    /// the box's diagonal.
    pub(super) fn bound(&self) -> f64 {
        let pair = self.d1.sqrt() + self.d2.sqrt();
        pair.min((self.hi - self.lo).norm())
    }
}

#[cfg(test)]
mod tests {
    use super::Moved;
    use crate::rng::SplitMix64;
    use nalgebra::Vector2;

    fn of(d: &[Vector2<f64>]) -> Moved {
        d.iter().fold(Moved::default(), |b, &d| b.add(d))
    }

    #[test]
    fn the_lists_bound_holds_every_pairs_approach() {
        // Sound: no pair of displacements (and none against a wall's zero) differs by
        // more than the bound, for clouds of displacements alike, opposed and random;
        // and it is the smaller of the two bounds, whichever order the parts merge in.
        let mut rng = SplitMix64::new(11);
        let mut r = |s: f64| s * (rng.unit() - 0.5);
        for case in 0..200 {
            let n = 2 + case % 40;
            let drift = Vector2::new(r(4.0), r(4.0));
            let spread = [0.0, 0.01, 0.3, 3.0][case % 4];
            let d: Vec<Vector2<f64>> = (0..n)
                .map(|_| drift + Vector2::new(r(spread), r(spread)))
                .collect();
            let b = of(&d);
            let zero = Vector2::zeros();
            let widest = d
                .iter()
                .flat_map(|a| d.iter().chain([&zero]).map(move |c| (a - c).norm()))
                .fold(0.0, f64::max);
            assert!(b.bound() >= widest, "{case}: {} < {widest}", b.bound());
            let mut len: Vec<f64> = d.iter().map(|d| d.norm()).collect();
            len.sort_by(|a, b| b.total_cmp(a));
            let lo = d.iter().fold(zero, |l, d| l.inf(d));
            let hi = d.iter().fold(zero, |h, d| h.sup(d));
            let expect = (len[0] + len[1]).min((hi - lo).norm());
            assert!((b.bound() - expect).abs() <= 1e-12 * expect, "{case}");
            let (a, c) = d.split_at(n / 2);
            let merged = [Moved::merge(of(a), of(c)), Moved::merge(of(c), of(a))];
            for m in merged {
                assert_eq!(m.bound().to_bits(), b.bound().to_bits(), "{case}");
            }
        }
    }

    #[test]
    fn particles_moving_alike_cost_half_the_searches() {
        // The surge moves its fast particles alike: the box's bound is the largest
        // displacement, where d_1 + d_2 counted it twice; particles moving apart keep
        // d_1 + d_2 (the box's diagonal, √5/2 of it, would be larger there).
        let alike = [
            Vector2::new(0.3, 0.1),
            Vector2::new(0.3, 0.1),
            Vector2::zeros(),
        ];
        let b = of(&alike);
        assert!((b.bound() - alike[0].norm()).abs() < 1e-15, "{}", b.bound());
        let apart = [0.1, -0.1].map(|x| Vector2::new(x, 0.0));
        let b = of(&[apart[0], apart[1], Vector2::new(0.0, 0.1)]);
        assert!((b.bound() - 0.2).abs() < 1e-15, "{}", b.bound());
    }
}
