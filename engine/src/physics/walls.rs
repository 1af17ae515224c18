//! Fixed boundary particles with the generalised wall condition of Adami, Hu & Adams
//! (2012): each wall particle w takes the pressure that keeps the fluid beside it in
//! hydrostatic balance,
//!
//! ```text
//! p_w = [Σ_f p_f W_wf + (g − a_w)·Σ_f ρ_f (x_w − x_f) W_wf] / Σ_f W_wf
//! ```
//!
//! (walls are fixed, a_w = 0), clamped at p_w ≥ 0 so a wall never pulls fluid onto it,
//! and the density ρ_w = EOS⁻¹(p_w). Wall particles then enter the fluid's continuity and
//! pressure sums like fluid particles with zero velocity (no penetration). They are
//! left out of the viscous terms: the walls are free-slip, which at μ = 1e-3 Pa·s and
//! these scales changes the flow less than resolving a no-slip boundary layer would need.
//! Layers: ⌈3h/Δx⌉, enough for the widest kernel support (3h) a user can switch to.

use super::Fields;
use super::eos::Tait;
use nalgebra::Vector2;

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
    let fill = |first: usize, o: Out<'_>| {
        let entries = o.p.iter_mut().zip(o.rho.iter_mut());
        for (k, ((p, rho), (m, v))) in entries.zip(o.mass.iter_mut().zip(o.volume)).enumerate() {
            (*p, *rho) = wall(f, eos, g, first + k);
            *m = *rho * v;
        }
    };
    let Some(mid) = split(f) else {
        fill(nf, out);
        return;
    };
    let (a, b) = out.split_at(mid - nf);
    crate::par::join_awake(|| fill(nf, a), || fill(mid, b));
}

/// The wall particles' entries that [`update`] writes (pressure, density, mass = ρ V) and
/// their volumes.
pub struct Out<'a> {
    /// Pressures.
    pub p: &'a mut [f64],
    /// Densities.
    pub rho: &'a mut [f64],
    /// Masses.
    pub mass: &'a mut [f64],
    /// Volumes.
    pub volume: &'a [f64],
}

impl<'a> Out<'a> {
    /// The first `mid` wall particles' entries and the rest's.
    fn split_at(self, mid: usize) -> (Out<'a>, Out<'a>) {
        let (p0, p1) = self.p.split_at_mut(mid);
        let (r0, r1) = self.rho.split_at_mut(mid);
        let (m0, m1) = self.mass.split_at_mut(mid);
        let (v0, v1) = self.volume.split_at(mid);
        (
            Out {
                p: p0,
                rho: r0,
                mass: m0,
                volume: v0,
            },
            Out {
                p: p1,
                rho: r1,
                mass: m1,
                volume: v1,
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

/// Wall particle w's pressure and density.
#[inline]
fn wall(f: &Fields<'_>, eos: &Tait, g: Vector2<f64>, w: usize) -> (f64, f64) {
    let nf = f.n_fluid;
    let h = f.h[w];
    let s2 = f.kernel.support(h).powi(2);
    let (mut sw, mut sp, mut sr) = (0.0, 0.0, Vector2::zeros());
    // the engine's lists of wall particles hold fluid neighbours only
    // (Neighbours::search_with_sources); other lists may hold walls too. The
    // lists' skin pairs (a third of them) are skipped before the square root.
    for &j in f.neighbours.of(w) {
        let j = j as usize;
        if j >= nf {
            continue;
        }
        let d = f.x[w] - f.x[j];
        let r2 = d.norm_squared();
        if r2 >= s2 {
            continue;
        }
        let wk = f.kernel.w(r2.sqrt(), h, 2);
        sw += wk;
        sp += f.p[j] * wk;
        sr += d * (f.rho[j] * wk);
    }
    let p = if sw > 0.0 {
        ((sp + g.dot(&sr)) / sw).max(0.0)
    } else {
        0.0
    };
    // most wall particles have no fluid near them: skip the fractional power
    (p, if p > 0.0 { eos.density(p) } else { eos.rho0 })
}
