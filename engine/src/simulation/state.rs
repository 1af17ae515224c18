//! What a simulation is made of, kept apart: the particle [`State`] (what a reset or a
//! snapshot restores), the [`Workspace`] (neighbour lists, caches and scratch buffers,
//! never part of a snapshot) and the [`Bookkeeping`] of the scene (the open tank's
//! record of who left it, the energy budget). [`permute_fluid`] is the one place that
//! reorders the fluid's per-slot arrays: it names every array of all three, so a new
//! array that the sort would scramble does not compile until it is listed there.

use super::StepInfo;
use super::tank::Tank;
use crate::kernel::Kernel;
use crate::neighbours::Neighbours;
use crate::physics::{Particles, pair_table, pairs, spray, surface_tension};
use crate::scheme::PairMoments;
use nalgebra::Vector2;

/// The rates the last evaluation gave each fluid slot: aⁿ and Dⁿ of the integrators.
#[derive(Clone, Default)]
pub(crate) struct Rates {
    /// Accelerations, m/s².
    pub acc: Vec<Vector2<f64>>,
    /// Density rates dρ/dt, kg/(m³ s).
    pub drho: Vec<f64>,
}

/// The particle state: positions, velocities, densities and the rates the integrators
/// carry from one step to the next, with the clock.
#[derive(Clone)]
pub(crate) struct State {
    /// Simulated time, s.
    pub time: f64,
    /// Steps taken.
    pub step: u64,
    /// The last step's time step and the limit that set it.
    pub last: StepInfo,
    /// Every particle, fluid first (slots in cell order, see [`permute_fluid`]), then walls.
    pub d: Particles,
    /// The last evaluation's rates.
    pub rates: Rates,
    /// Particle id of each fluid slot: frames and messages use ids.
    pub id: Vec<u32>,
    /// Steps since the last spatial sort.
    pub since_sort: u32,
    /// With `time.fixed_dt`: the largest ratio of the fixed step to a stability limit seen
    /// so far (the limits evaluated before each step), for the divergence message.
    pub fixed_over: Option<Overstep>,
}

/// The step at which a fixed time step was largest against one of the stability limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Overstep {
    /// The limit.
    pub limit: super::Limit,
    /// Its value before that step, s.
    pub value: f64,
    /// dt / value.
    pub ratio: f64,
    /// The step (the number of steps taken before it).
    pub step: u64,
}

/// What the pair sweep and the surface detection derive per fluid slot.
#[derive(Clone, Default)]
pub(crate) struct Surface {
    /// Colour gradient Σ V_j ∇ᵢW_ij.
    pub grad_c: Vec<Vector2<f64>>,
    /// ∇·r.
    pub div_r: Vec<f64>,
    /// Free-surface flags.
    pub flags: Vec<bool>,
    /// The surface band's candidates of these flags (free-surface particles and their
    /// fluid neighbours), as the evaluation that reads them last found them.
    pub near: Vec<bool>,
    /// Curvature, 1/m (NaN where not computed).
    pub curvature: Vec<f64>,
    /// The flags belong to the current positions.
    pub fresh: bool,
}

/// Neighbour lists, caches and scratch buffers.
#[derive(Clone, Default)]
pub(crate) struct Workspace {
    /// Verlet neighbour lists (κh + skin) of every particle.
    pub nb: Neighbours,
    /// The search's cell grid and counts, kept for the next search.
    pub search: crate::neighbours::Search<2>,
    /// The fluid positions at the last search.
    pub built_at: Vec<Vector2<f64>>,
    /// Kernel and h the lists were built for.
    pub built_for: Option<(Kernel, f64)>,
    /// The spray clusters found at the last search.
    pub spray: spray::Clusters,
    /// Surface flags, colour gradient and curvature.
    pub surface: Surface,
    /// Fluid particles whose correction fell back in the last evaluation.
    pub fallbacks: usize,
    /// The particles packed for the pair sweep.
    pub packed: Vec<pairs::Particle>,
    /// The walls' entries of `packed` hold the walls as last updated (every evaluation
    /// packs them after it updates them); false once `packed` is released.
    pub walls_packed: bool,
    /// No-slip walls: the velocity the viscous term sees at each wall particle
    /// ([`crate::physics::walls::update`]).
    pub slip: Vec<Vector2<f64>>,
    /// Dynamic walls: when their densities were last advanced (None: not yet; they start
    /// from the extrapolated ones).
    pub dynamic_since: Option<f64>,
    /// The largest squared speed and acceleration of the fluid, from the Verlet step's
    /// fused end, for the next step's limits; cleared by every evaluation (which changes
    /// the accelerations) and taken by the step that uses them.
    pub maxima: Option<(f64, f64)>,
    /// The pairs within the support at the current positions, with their kernel values
    /// (see [`pair_table`]): built by the first batched pass at a set of positions.
    pub table: pair_table::PairTable,
    /// The table was built at the current positions by the Verlet continuity pass, for
    /// the force sweep that follows it; any other evaluation builds its own.
    pub table_kept: bool,
    /// The fused sweep's symmetric pressure acceleration (corrected schemes).
    pub p_sym: Vec<Vector2<f64>>,
    /// The fused sweep's pressure moments (corrected schemes).
    pub moments: Vec<PairMoments>,
    /// Which fluid particles the last evaluation gave the symmetric pressure form (a
    /// corrected scheme's surface band and wall neighbours; empty with sph, which uses it
    /// everywhere): what the applied operator's fields repeat.
    pub symmetric: Vec<bool>,
    /// The integrators' half-step velocities.
    pub v_half: Vec<Vector2<f64>>,
    /// The predictor–corrector's half-step densities.
    pub rho_half: Vec<f64>,
    /// The surface band's flat-lattice tables and the kernel and h they are for.
    pub st_tables: Option<((Kernel, f64), surface_tension::Tables)>,
    /// The surface band's buffers.
    pub band: surface_tension::Work,
}

/// The scene's bookkeeping beside the particles.
#[derive(Clone)]
pub(crate) struct Bookkeeping {
    /// The open tank, with the particles that flew over its walls.
    pub tank: Option<Tank>,
    /// The potential energy of the initial state above the lowest particle, J/m.
    pub potential: f64,
    /// The initial perimeter of the fluid less the least it could have, m (the surface
    /// energy a σ could release is σ times this).
    pub excess_perimeter: f64,
}

/// Reorder every per-fluid-slot array: slot k takes what slot `order[k]` held. The
/// neighbour lists index the old slots: the next evaluation searches again.
pub(crate) fn permute_fluid(
    state: &mut State,
    ws: &mut Workspace,
    book: &mut Bookkeeping,
    order: &[usize],
) {
    let State {
        time: _,
        step: _,
        last: _,
        d,
        rates,
        id,
        since_sort: _,
        fixed_over: _,
    } = state;
    let Particles {
        n_fluid,
        x,
        v,
        rho,
        p,
        mass,
        volume,
        hs,
    } = d;
    permute(x, order);
    permute(v, order);
    permute(rho, order);
    permute(p, order);
    permute(mass, order);
    permute(volume, order);
    permute(hs, order);
    let Rates { acc, drho } = rates;
    permute(acc, order);
    permute(drho, order);
    permute(id, order);
    let Workspace {
        nb: _,
        // filled afresh by the search the cleared `built_at` forces
        search: _,
        built_at,
        built_for: _,
        spray,
        surface,
        fallbacks: _,
        // written in full before they are read, at every evaluation or step
        packed: _,
        // written again before they are read
        // the walls' entries: the walls are not sorted
        walls_packed: _,
        // the walls' entries: written at every wall update
        slip: _,
        dynamic_since: _,
        maxima: _,
        p_sym: _,
        moments: _,
        symmetric,
        v_half: _,
        rho_half: _,
        st_tables: _,
        // filled afresh by every band evaluation, from the members found then
        band: _,
        table,
        table_kept,
    } = ws;
    // the table holds slots: built again by the next batched pass
    table.invalidate();
    *table_kept = false;
    let Surface {
        grad_c,
        div_r,
        flags,
        // found again from the flags before every read
        near: _,
        curvature,
        fresh: _,
    } = surface;
    permute(grad_c, order);
    permute(div_r, order);
    permute(flags, order);
    permute(curvature, order);
    if symmetric.len() == order.len() {
        permute(symmetric, order);
    }
    // the clusters hold slots: found again at the search the cleared lists force
    *spray = spray::Clusters::none(*n_fluid);
    built_at.clear();
    // the tank's records are by particle id, the energy budget a number
    let Bookkeeping {
        tank: _,
        potential: _,
        excess_perimeter: _,
    } = book;
}

fn permute<T: Copy>(v: &mut [T], order: &[usize]) {
    let old: Vec<T> = v[..order.len()].to_vec();
    for (k, &o) in order.iter().enumerate() {
        v[k] = old[o];
    }
}

/// The slot of each particle id (the inverse of `id`).
pub(crate) fn slot_of_id(id: &[u32]) -> Vec<usize> {
    let mut slot = vec![0; id.len()];
    for (k, &i) in id.iter().enumerate() {
        slot[i as usize] = k;
    }
    slot
}
