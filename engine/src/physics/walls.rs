//! Fixed boundary particles with the generalised wall condition of Adami, Hu & Adams
//! (2012): each wall particle w takes the pressure that keeps the fluid beside it in
//! hydrostatic balance,
//!
//! ```text
//! p_w = [Σ_f p_f W_wf + (g − a_w)·Σ_f ρ_f (x_w − x_f) W_wf] / Σ_f W_wf
//! ```
//!
//! (walls do not accelerate, a_w = 0: at rest, or sliding along themselves at a constant
//! velocity), clamped at p_w ≥ 0 so a wall never pulls fluid onto it, and the density
//! ρ_w = EOS⁻¹(p_w). Wall particles then enter the fluid's continuity and pressure sums
//! like fluid particles with their prescribed velocity u_w (no penetration). What they
//! do to the viscous terms is the wall model's ([`WallModel`]):
//!
//! - free-slip (the default): they are left out of the viscous terms, which at
//!   μ = 1e-3 Pa·s and a tank's scales changes the flow less than resolving a no-slip
//!   boundary layer would need;
//! - no-slip (Adami et al. 2012, their eq. 23): each wall particle takes for the laminar
//!   viscous term the velocity v_w = 2u_w − ṽ_w, ṽ_w = Σ_f v_f W_wf / Σ_f W_wf the fluid's
//!   velocity smoothed at it, so that the velocity interpolated on the wall is u_w; the
//!   term then sums over the wall pairs with the fluid pairs' formula
//!   ([`viscous`]). The continuity term keeps the prescribed u_w, as Adami et al. have it.
//!
//! Layers: ⌈3h/Δx⌉, enough for the widest kernel support (3h) a user can switch to.

use super::Fields;
use super::eos::Tait;
use super::pairs::{Pair, Particle};
use super::viscosity;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// What the walls do to the viscous terms (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
#[value(rename_all = "snake_case")]
pub enum WallModel {
    /// Left out of the viscous terms (Adami et al.'s pressure only).
    #[default]
    FreeSlip,
    /// The laminar viscous term sums over the walls with v_w = 2u_w − ṽ_w (Adami et al.
    /// 2012).
    NoSlip,
    /// Dynamic boundary particles (Crespo, Gómez-Gesteira & Dalrymple 2007; DualSPHysics'
    /// default): each wall particle's density follows the continuity equation with the
    /// fluid beside it, its pressure the equation of state ([`dynamic`]); the viscous term
    /// sees it at its own velocity u_w.
    Dynamic,
}

impl WallModel {
    /// Its name in case files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            WallModel::FreeSlip => "free_slip",
            WallModel::NoSlip => "no_slip",
            WallModel::Dynamic => "dynamic",
        }
    }

    /// Do the walls enter the laminar viscous term ([`viscous`])?
    pub fn viscous(self) -> bool {
        self != WallModel::FreeSlip
    }
}

impl std::fmt::Display for WallModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Pressure, density and mass of every wall particle, written into `out` (the walls'
/// entries, in order; `f`'s pressures and densities need only the fluid's). On two or
/// more threads in two parts side by side on the step's awake threads
/// ([`crate::par::join_awake`]), split where their work (the wall particles, their
/// lists' entries and their pressures' inversions) is halved (`split`): most wall
/// particles have no fluid near them, and those that do lie together in the index order. (With rayon's splitting,
/// whose waiting thread sleeps and is woken, this term took 0.039 s of the dam break's
/// 0.2 s with sph on two threads, 0.044 s on one; split here 0.029 s.) Each wall
/// particle's result depends on it alone: the same bits on any threads.
pub fn update(f: &Fields<'_>, eos: &Tait, gravity: Option<Vector2<f64>>, out: Out<'_>) {
    let g = gravity.unwrap_or_else(Vector2::zeros);
    let nf = f.n_fluid;
    assert!(out.p.len() == f.x.len() - nf && out.rho.len() == out.p.len());
    assert!(out.mass.len() == out.p.len() && out.volume.len() == out.p.len());
    assert!(out.slip.as_ref().is_none_or(|s| s.len() == out.p.len()));
    // the model and the space chosen once, not per wall particle
    let fill = |first: usize, o: Out<'_>| match (o.slip.is_some(), f.space.is_periodic()) {
        (false, false) => fill::<false, false>(f, eos, g, first, o),
        (false, true) => fill::<false, true>(f, eos, g, first, o),
        (true, false) => fill::<true, false>(f, eos, g, first, o),
        (true, true) => fill::<true, true>(f, eos, g, first, o),
    };
    let Some(mid) = split(f) else {
        fill(nf, out);
        return;
    };
    let (a, b) = out.split_at(mid - nf);
    crate::par::join_awake(|| fill(nf, a), || fill(mid, b));
}

/// [`update`]'s work on the wall particles of `o` (the first of them is `first`): with
/// `SMOOTH` their no-slip velocities too, with `PERIODIC` their pairs by the nearest
/// image.
fn fill<const SMOOTH: bool, const PERIODIC: bool>(
    f: &Fields<'_>,
    eos: &Tait,
    g: Vector2<f64>,
    first: usize,
    o: Out<'_>,
) {
    let entries = o.p.iter_mut().zip(o.rho.iter_mut());
    let mut slip = o.slip;
    for (k, ((p, rho), (m, v))) in entries.zip(o.mass.iter_mut().zip(o.volume)).enumerate() {
        let w = first + k;
        let (pw, rw, smoothed) = wall::<SMOOTH, PERIODIC>(f, eos, g, w);
        (*p, *rho) = (pw, rw);
        if SMOOTH && let Some(slip) = slip.as_deref_mut() {
            slip[k] = no_slip(f.v[w], smoothed);
        }
        *m = *rho * v;
    }
}

/// The wall particles' entries that [`update`] writes (pressure, density, mass = ρ V,
/// with no-slip walls the velocity the viscous term sees) and their volumes.
pub struct Out<'a> {
    /// Pressures.
    pub p: &'a mut [f64],
    /// Densities.
    pub rho: &'a mut [f64],
    /// Masses.
    pub mass: &'a mut [f64],
    /// Volumes.
    pub volume: &'a [f64],
    /// No-slip walls: v_w = 2u_w − ṽ_w per wall particle (None: free-slip).
    pub slip: Option<&'a mut [Vector2<f64>]>,
}

impl<'a> Out<'a> {
    /// The first `mid` wall particles' entries and the rest's.
    fn split_at(self, mid: usize) -> (Out<'a>, Out<'a>) {
        let (p0, p1) = self.p.split_at_mut(mid);
        let (r0, r1) = self.rho.split_at_mut(mid);
        let (m0, m1) = self.mass.split_at_mut(mid);
        let (v0, v1) = self.volume.split_at(mid);
        let (s0, s1) = match self.slip {
            Some(s) => {
                let (a, b) = s.split_at_mut(mid);
                (Some(a), Some(b))
            }
            None => (None, None),
        };
        (
            Out {
                p: p0,
                rho: r0,
                mass: m0,
                volume: v0,
                slip: s0,
            },
            Out {
                p: p1,
                rho: r1,
                mass: m1,
                volume: v1,
                slip: s1,
            },
        )
    }
}

/// Where [`update`] splits the wall particles on two or more threads (the first wall
/// particle of the second part), or None for one piece.
pub(crate) fn split(f: &Fields<'_>) -> Option<usize> {
    let (nf, n) = (f.n_fluid, f.x.len());
    // the work of a wall particle: one for itself (most have an empty list), one per
    // entry of its list, and for one with fluid near it about twenty more: the inverse
    // equation of state's fractional power (measured, sph dam break on two threads, three
    // rounds interleaved: with the entries alone the first part took 33–41 µs a step and
    // the second 24–25; with the power counted 31–33 and 21–31, the term 1.1× shorter)
    let cost = |w: usize| {
        let list = f.neighbours.of(w).len();
        1 + list + if list > 0 { 20 } else { 0 }
    };
    let work: usize = (nf..n).map(cost).sum();
    if rayon::current_num_threads() == 1 || work < MIN_SPLIT {
        return None;
    }
    let mut mid = nf;
    let mut seen = 0;
    while mid < n && 2 * seen < work {
        seen += cost(mid);
        mid += 1;
    }
    Some(mid)
}

/// Less work than this ([`update`]'s units: wall particles and their lists' entries) is
/// done on one thread (a few microseconds, about what handing half of it to another
/// thread costs).
const MIN_SPLIT: usize = 2048;

/// The velocity a no-slip wall particle shows the viscous term: 2u_w − ṽ_w, so that the
/// velocity interpolated between it and the fluid is its prescribed u_w where the wall is
/// (a dry wall particle, with no ṽ_w, keeps u_w).
#[inline]
fn no_slip(u: Vector2<f64>, smoothed: Option<Vector2<f64>>) -> Vector2<f64> {
    smoothed.map_or(u, |s| 2.0 * u - s)
}

/// The no-slip velocities of every wall particle of `f` (their prescribed velocities
/// `f.v[n_f..]`, the fluid's `f.v[..n_f]`), as [`update`] sets them: for the applied
/// viscous operator's test velocities.
pub fn slip_of(f: &Fields<'_>, eos: &Tait) -> Vec<Vector2<f64>> {
    (f.n_fluid..f.x.len())
        .map(|w| no_slip(f.v[w], wall::<true, true>(f, eos, Vector2::zeros(), w).2))
        .collect()
}

/// Dynamic boundary particles' update over `dt` (Crespo et al. 2007): each wall particle's
/// density advanced by the continuity equation's rate
/// dρ_w/dt = Σ_f m_f (u_w − v_f)·∇_w W_wf over the fluid beside it (explicit, at the
/// current state), held at ρ_w ≥ ρ0 so that a wall never pulls the fluid (as DualSPHysics
/// does), its pressure from the equation of state and its mass ρ_w V_w. The density it
/// starts from is the one the particles have (Adami's extrapolation at a run's start or
/// a switch to this model). Each wall particle's result is its own: the same bits on any
/// threads.
pub fn dynamic(f: &Fields<'_>, eos: &Tait, dt: f64, out: Out<'_>) {
    use rayon::prelude::*;
    let nf = f.n_fluid;
    let Out {
        p,
        rho,
        mass,
        volume,
        slip: _,
    } = out;
    p.par_iter_mut()
        .zip(rho.par_iter_mut())
        .zip(mass.par_iter_mut().zip(volume.par_iter()))
        .enumerate()
        .for_each(|(k, ((p, rho), (m, vol)))| {
            let w = nf + k;
            let h = f.h[w];
            let s2 = f.kernel.support(h).powi(2);
            let mut rate = 0.0;
            for &j in f.neighbours.of(w) {
                let j = j as usize;
                if j >= nf {
                    continue;
                }
                let d = f.space.separation_of(f.x[w], f.x[j]);
                let r2 = d.norm_squared();
                if r2 >= s2 || r2 == 0.0 {
                    continue;
                }
                let r = r2.sqrt();
                let gw = d * (f.kernel.dw_dr(r, h, 2) / r);
                rate += f.mass[j] * (f.v[w] - f.v[j]).dot(&gw);
            }
            *rho = (*rho + dt * rate).max(eos.rho0);
            *p = eos.pressure(*rho);
            *m = *rho * vol;
        });
}

/// Wall particle w's pressure and density, and with `SMOOTH` the fluid's velocity
/// smoothed at it (None where no fluid is within its support); with `PERIODIC` its pairs
/// by the nearest image (in an open space the plain difference is the same).
#[inline]
fn wall<const SMOOTH: bool, const PERIODIC: bool>(
    f: &Fields<'_>,
    eos: &Tait,
    g: Vector2<f64>,
    w: usize,
) -> (f64, f64, Option<Vector2<f64>>) {
    let nf = f.n_fluid;
    let h = f.h[w];
    let s2 = f.kernel.support(h).powi(2);
    let (mut sw, mut sp, mut sr, mut sv) = (0.0, 0.0, Vector2::zeros(), Vector2::zeros());
    // the engine's lists of wall particles hold fluid neighbours (and in a periodic
    // channel walls too); other lists may hold walls too. The lists' skin pairs (a third
    // of them) are skipped before the square root.
    for &j in f.neighbours.of(w) {
        let j = j as usize;
        if j >= nf {
            continue;
        }
        let d = if PERIODIC {
            f.space.separation_of(f.x[w], f.x[j])
        } else {
            f.x[w] - f.x[j]
        };
        let r2 = d.norm_squared();
        if r2 >= s2 {
            continue;
        }
        let wk = f.kernel.w(r2.sqrt(), h, 2);
        sw += wk;
        sp += f.p[j] * wk;
        sr += d * (f.rho[j] * wk);
        if SMOOTH {
            sv += f.v[j] * wk;
        }
    }
    let p = if sw > 0.0 {
        ((sp + g.dot(&sr)) / sw).max(0.0)
    } else {
        0.0
    };
    let smoothed = (SMOOTH && sw > 0.0).then(|| sv / sw);
    // most wall particles have no fluid near them: skip the fractional power
    (p, if p > 0.0 { eos.density(p) } else { eos.rho0 }, smoothed)
}

/// No-slip walls' laminar viscous acceleration of the fluid, added to `acc`: for each
/// fluid particle the fluid pairs' own formula ([`viscosity::Pairwise`], its laminar term
/// only) over its wall pairs, each wall particle w taken at the velocity `slip[w − n_f]`
/// that [`update`] gave it. One pass over the fluid particles' lists, whose fluid entries
/// are skipped unread; those with no wall in their support add nothing. Each particle's sum is its own: the same bits on any
/// threads.
pub fn viscous(
    f: &Fields<'_>,
    packed: &[Particle],
    params: &viscosity::Params,
    slip: &[Vector2<f64>],
    acc: &mut [Vector2<f64>],
) {
    use rayon::prelude::*;
    let nf = f.n_fluid;
    assert!(acc.len() == nf && slip.len() == f.x.len() - nf);
    let laminar = viscosity::Params {
        alpha: None,
        ..*params
    };
    if laminar.mu.is_none() {
        return;
    }
    acc.par_iter_mut().enumerate().for_each(|(i, a)| {
        let me = &packed[i];
        let vis = viscosity::Pairwise::new(&laminar, me, f.h[i]);
        let mut sum = Vector2::zeros();
        // the wall pairs only: the fluid neighbours (j < n_f) are skipped before any
        // kernel arithmetic
        super::pairs::pairs_from::<false>(f, packed, i, nf, |p| {
            if p.fluid {
                return;
            }
            // the wall particle as the viscous term sees it
            let pj = Particle {
                v: slip[p.j - nf],
                ..*p.pj
            };
            let pair = Pair { pj: &pj, ..*p };
            sum += vis.shared(me, &pair) * pj.mass;
        });
        *a += sum;
    });
}
