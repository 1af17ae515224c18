//! The pair sweep shared by the pairwise terms.
//!
//! Continuity, viscosity, the symmetric pressure force and free-surface detection all sum
//! over the same pairs with the same kernel gradient ∇ᵢW_ij. Each term keeps its formula
//! in its own file as a per-pair accumulator; [`for_pairs`] computes the pair geometry once
//! and [`sweep`] runs every term a step needs in one pass over the neighbour lists, so
//! the kernel is evaluated once per pair instead of once per pair and term, and a fused
//! pass visits each fluid pair once for both particles (measured on the dam break with
//! sph to t = 0.5 s: 18.8 s in separate passes, 7.7 s in one gathering pass, 5.8–6.6 s
//! visiting each pair once). For the corrected schemes the sweep also sums the
//! pressure's moment matrix and right-hand side pair by pair ([`Sweep::moments`]), so the
//! corrected pressure gradient needs no neighbour pass of its own, only a 3×3 solve per
//! particle (measured, fpm dam break to 0.2 s: 2.2 s in a gathering pressure pass, 1.5 s
//! more in the sweep plus 0.5 s of solves). With [`Sweep::split`] each term gets a pass
//! of its own, to time the terms one by one.
//!
//! Pairs beyond the kernel support (the Verlet lists carry a skin) and coincident pairs
//! are skipped before any kernel arithmetic: their ∇W is 0, so every term's sum is the
//! same as over the full lists.

use super::{Fields, continuity, free_surface, pressure, viscosity};
use crate::scheme::{PairMoments, Tests};
use nalgebra::Vector2;
use rayon::prelude::*;

/// What a pairwise term reads of one particle, packed into one 64-byte cache line so a
/// neighbour costs one memory access instead of one per field (the lists visit the
/// neighbours in no particular order).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
pub struct Particle {
    /// Position.
    pub x: Vector2<f64>,
    /// Velocity.
    pub v: Vector2<f64>,
    /// Density ρ.
    pub rho: f64,
    /// p/ρ².
    pub p_rho2: f64,
    /// Mass.
    pub mass: f64,
    /// Volume m/ρ.
    pub volume: f64,
}

/// Pack the particles of a state into `out` (resized to fit).
pub fn pack(f: &Fields<'_>, out: &mut Vec<Particle>) {
    out.resize(f.x.len(), Particle::default());
    // serial: a copy per particle is cheaper than waking the thread pool (measured)
    out.iter_mut().enumerate().for_each(|(i, o)| {
        *o = Particle {
            x: f.x[i],
            v: f.v[i],
            rho: f.rho[i],
            p_rho2: f.p[i] / (f.rho[i] * f.rho[i]),
            mass: f.mass[i],
            volume: f.volume[i],
        }
    });
}

/// One neighbour pair (i, j) within the kernel support, i ≠ j, r > 0.
#[derive(Clone, Copy, Debug)]
pub struct Pair<'a> {
    /// Index of j.
    pub j: usize,
    /// Particle j.
    pub pj: &'a Particle,
    /// x_i − x_j.
    pub xij: Vector2<f64>,
    /// |x_ij|².
    pub r2: f64,
    /// W_ij (0 unless the pass asked for it, see [`pairs_from`]).
    pub w: f64,
    /// ∇ᵢW_ij.
    pub gw: Vector2<f64>,
    /// ∇ᵢW_ij = `gw_r` x_ij, `gw_r` = W′(r)/r ≤ 0: x_ij·∇ᵢW_ij = r² `gw_r` without a
    /// dot product.
    pub gw_r: f64,
    /// Is j a fluid particle?
    pub fluid: bool,
}

/// Call `body` for every neighbour j of particle i within the kernel support. The
/// engine's smoothing length is uniform, so the kernel's scale is that of particle i.
#[inline(always)]
pub fn for_pairs(f: &Fields<'_>, packed: &[Particle], i: usize, body: impl FnMut(&Pair)) {
    pairs_from::<false>(f, packed, i, 0, body)
}

/// [`for_pairs`] without the fluid neighbours j < `from` (skipped before any kernel
/// arithmetic); wall neighbours are always visited. [`Pair::w`] is computed only with
/// `KERNEL_VALUE` (else 0), so the passes that need only ∇W do not pay for W.
#[inline(always)]
pub fn pairs_from<const KERNEL_VALUE: bool>(
    f: &Fields<'_>,
    packed: &[Particle],
    i: usize,
    from: usize,
    mut body: impl FnMut(&Pair),
) {
    let h = f.h[i];
    let inv_h = 1.0 / h;
    let s = f.kernel.support(h);
    let s2 = s * s;
    // W = σ f(q), ∂W/∂r = σ f′(q)/h with σ = σ₂(1)/h² for the 2D kernels
    let sigma = f.kernel.sigma(1.0, 2) * inv_h * inv_h;
    let c = sigma * inv_h;
    let xi = packed[i].x;
    for &j in f.neighbours.of(i) {
        let j = j as usize;
        if j < from {
            continue;
        }
        let pj = &packed[j];
        let xij = xi - pj.x;
        let r2 = xij.norm_squared();
        if r2 >= s2 || r2 == 0.0 {
            continue;
        }
        let inv_r = 1.0 / r2.sqrt();
        let (w, df) = f.kernel.shape(r2 * inv_r * inv_h, 2);
        let gw_r = c * df * inv_r;
        body(&Pair {
            j,
            pj,
            xij,
            r2,
            w: if KERNEL_VALUE { sigma * w } else { 0.0 },
            gw: xij * gw_r,
            gw_r,
            fluid: j < f.n_fluid,
        });
    }
}

/// Particle ranges of a fused pass, each summed by one task into its own array and the
/// arrays added in order, so the result does not depend on the number of threads. Two:
/// the machines this is built for have 2 cores, and more ranges cost more in zeroing
/// and adding the arrays than they gain (measured, sph dam break to 0.5 s: 4 ranges
/// 7.1–7.5 s in the sweep, 2 ranges 5.8–6.6 s, the gathering pass 7.7 s).
const RANGES: usize = 2;

/// Which pairwise terms a sweep evaluates.
#[derive(Clone, Copy, Debug, Default)]
pub struct Sweep {
    /// dρ/dt (continuity with optional δ-SPH).
    pub continuity: Option<continuity::Params>,
    /// Laminar and artificial viscosity.
    pub viscosity: Option<viscosity::Params>,
    /// The symmetric SPH pressure force for every fluid particle, added to `acc`
    /// (scheme sph).
    pub pressure: bool,
    /// For a corrected scheme (dsph, fpm, kgf): the symmetric pressure force into
    /// `p_sym` and the pressure's moment sums with these test functions into `moments`,
    /// from which [`super::pressure::select`] takes each particle's force.
    pub moments: Option<Tests>,
    /// Colour gradient, ∇·r and whether a wall particle is within the support.
    pub detect: bool,
    /// One pass per term instead of one fused pass (for per-term timing).
    pub split: bool,
}

/// What a sweep writes, per fluid particle. `acc` is added to; the others are set by the
/// terms that produce them (continuity: `drho`; detection: `grad_c`, `div_r`, `by_wall`).
pub struct Out<'a> {
    /// dρ/dt.
    pub drho: &'a mut [f64],
    /// Acceleration (added to).
    pub acc: &'a mut [Vector2<f64>],
    /// Colour gradient Σ V_j ∇ᵢW_ij.
    pub grad_c: &'a mut [Vector2<f64>],
    /// ∇·r.
    pub div_r: &'a mut [f64],
    /// A wall particle lies within the kernel support.
    pub by_wall: &'a mut [bool],
    /// With [`Sweep::moments`]: the symmetric pressure acceleration.
    pub p_sym: &'a mut [Vector2<f64>],
    /// With [`Sweep::moments`]: the pressure's moment sums over the fluid neighbours.
    pub moments: &'a mut [PairMoments],
}

/// A corrected scheme's extra sums per particle (see [`Sweep::moments`]): kept apart
/// from [`Acc`] so that sph's sweep moves no more memory than it needs.
#[derive(Clone, Copy, Default)]
struct Corrected {
    p_sym: Vector2<f64>,
    m: PairMoments,
}

#[derive(Clone, Copy, Default)]
struct Acc {
    rate: continuity::Rate,
    force: Vector2<f64>,
    detect: free_surface::Sums,
    by_wall: bool,
}

impl Sweep {
    /// The passes this sweep makes, each with a name for the term timer: one fused pass,
    /// or (split) one per term.
    pub fn passes(&self) -> Vec<(&'static str, Sweep)> {
        let one = Sweep {
            split: false,
            ..Default::default()
        };
        if self.split {
            let mut v = Vec::new();
            if self.continuity.is_some() {
                v.push((
                    "continuity",
                    Sweep {
                        continuity: self.continuity,
                        ..one
                    },
                ));
            }
            if self.pressure {
                v.push((
                    "pressure",
                    Sweep {
                        pressure: true,
                        ..one
                    },
                ));
            }
            if self.viscosity.is_some() {
                v.push((
                    "viscosity",
                    Sweep {
                        viscosity: self.viscosity,
                        ..one
                    },
                ));
            }
            if self.detect {
                v.push((
                    "free_surface",
                    Sweep {
                        detect: true,
                        ..one
                    },
                ));
            }
            return v;
        }
        let name = match (
            self.continuity.is_some(),
            self.pressure || self.moments.is_some(),
            self.viscosity.is_some(),
            self.detect,
        ) {
            (true, true, true, true) => "continuity+pressure+viscosity+free_surface",
            (true, true, true, false) => "continuity+pressure+viscosity",
            (true, true, false, true) => "continuity+pressure+free_surface",
            (true, true, false, false) => "continuity+pressure",
            (true, false, true, true) => "continuity+viscosity+free_surface",
            (true, false, true, false) => "continuity+viscosity",
            (true, false, false, true) => "continuity+free_surface",
            (true, false, false, false) => "continuity",
            (false, true, true, true) => "pressure+viscosity+free_surface",
            (false, true, true, false) => "pressure+viscosity",
            (false, true, false, true) => "pressure+free_surface",
            (false, true, false, false) => "pressure",
            (false, false, true, true) => "viscosity+free_surface",
            (false, false, true, false) => "viscosity",
            (false, false, false, true) => "free_surface",
            (false, false, false, false) => return Vec::new(),
        };
        vec![(name, *self)]
    }

    /// Run one pass of the terms in `self` (ignores `split`; see [`Sweep::passes`]).
    ///
    /// A fused pass visits each fluid pair once, from its lower index, and adds the
    /// terms to both particles (every pairwise term here is symmetric or antisymmetric
    /// in i and j, see the terms' `pair_both`/`shared`), so the kernel is evaluated once
    /// per pair instead of twice. Each worker thread sums into its own array over a
    /// contiguous range of particles; the arrays are added at the end. Wall neighbours
    /// are visited from the fluid side only (walls have no rates). A pass with one term
    /// (the split mode) gathers per particle instead: it is the reference the fused
    /// pass is tested against.
    pub fn run(&self, f: &Fields<'_>, packed: &[Particle], out: &mut Out<'_>) {
        let terms = usize::from(self.continuity.is_some())
            + usize::from(self.pressure || self.moments.is_some())
            + usize::from(self.viscosity.is_some())
            + usize::from(self.detect);
        if terms <= 1 && self.moments.is_none() {
            return self.run_gather(f, packed, out);
        }
        if self.moments.is_some() {
            self.fused::<true>(f, packed, out)
        } else {
            self.fused::<false>(f, packed, out)
        }
    }

    /// The fused pass, with or without the corrected pressure's sums (`MOMENTS`, known at
    /// compile time so that sph's pass carries none of their arithmetic).
    fn fused<const MOMENTS: bool>(&self, f: &Fields<'_>, packed: &[Particle], out: &mut Out<'_>) {
        let nf = f.n_fluid;
        let gradient_tests = self.moments == Some(Tests::Gradient);
        let n_moments = if MOMENTS { nf } else { 0 };
        // a fixed number of ranges, added in order: the result does not depend on the
        // number of threads (rounding included)
        let chunk = nf.div_ceil(RANGES).max(1);
        let parts: Vec<(Vec<Acc>, Vec<Corrected>)> = (0..nf.div_ceil(chunk))
            .into_par_iter()
            .map(|t| {
                let mut acc = vec![Acc::default(); nf];
                let mut mom = vec![Corrected::default(); n_moments];
                for i in t * chunk..((t + 1) * chunk).min(nf) {
                    let me = &packed[i];
                    let pi = pressure::Symmetric::new(me);
                    let vis = self
                        .viscosity
                        .map(|p| viscosity::Pairwise::new(&p, me, f.h[i]));
                    let h = f.h[i];
                    let (inv_h, p_own) = (1.0 / h, me.p_rho2 * me.rho * me.rho);
                    // i's sums stay in registers; only j's go through memory
                    let mut ai = Acc::default();
                    let mut mi = Corrected::default();
                    // fluid pairs from the lower index only (j < i was done by j)
                    pairs_from::<MOMENTS>(f, packed, i, i + 1, |p| {
                        let j = p.j;
                        if p.fluid {
                            let aj = &mut acc[j];
                            if let Some(c) = &self.continuity {
                                let (ri, rj) = continuity::Rate::pair_both(c, me, p);
                                ai.rate += ri;
                                aj.rate += rj;
                            }
                            // pressure and viscosity as one vector w along ∇ᵢW_ij
                            // (and v_ij for Morris): a_i += m_j w, a_j −= m_i w
                            if self.pressure || vis.is_some() {
                                let (mut along_gw, mut along_v) = (0.0, 0.0);
                                if self.pressure {
                                    along_gw -= pi.factor(p);
                                }
                                if let Some(v) = &vis {
                                    let (a, b) = v.factors(me, p);
                                    along_gw += a;
                                    along_v = b;
                                }
                                let mut w = p.gw * along_gw;
                                if vis.as_ref().is_some_and(|v| v.along_v()) {
                                    w += (me.v - p.pj.v) * along_v;
                                }
                                ai.force += w * p.pj.mass;
                                aj.force -= w * me.mass;
                            }
                            if self.detect {
                                let (di, dj) = free_surface::Sums::pair_both(me.volume, p);
                                ai.detect += di;
                                aj.detect += dj;
                            }
                            if MOMENTS {
                                // t = s ξ: h∇ᵢW (s = −h² x_ij·∇ᵢW/r²) or ξW
                                let s = if gradient_tests { -h * h * p.gw_r } else { p.w };
                                let pj = p.pj;
                                let mj = &mut mom[j];
                                let sp = pi.shared(p);
                                mi.p_sym -= sp * pj.mass;
                                mj.p_sym += sp * me.mass;
                                mi.m.pair_both(
                                    &mut mj.m,
                                    -p.xij * inv_h,
                                    p.w,
                                    s,
                                    p_own,
                                    pj.p_rho2 * pj.rho * pj.rho,
                                    me.volume,
                                    pj.volume,
                                );
                            }
                        } else {
                            if let Some(c) = &self.continuity {
                                ai.rate.add(c, me, p);
                            }
                            if self.pressure {
                                ai.force -= pi.pair(p);
                            }
                            if MOMENTS {
                                mi.p_sym -= pi.pair(p);
                            }
                            if self.detect {
                                ai.detect.add(p);
                                ai.by_wall = true;
                            }
                        }
                    });
                    let a = &mut acc[i];
                    a.rate += ai.rate;
                    a.force += ai.force;
                    a.detect += ai.detect;
                    a.by_wall |= ai.by_wall;
                    if let Some(m) = mom.get_mut(i) {
                        m.p_sym += mi.p_sym;
                        m.m += mi.m;
                    }
                }
                (acc, mom)
            })
            .collect();
        let mut parts = parts.into_iter();
        let (mut res, mut mom) = parts.next().unwrap_or_default();
        for (b, bm) in parts {
            for (x, y) in res.iter_mut().zip(b) {
                x.rate += y.rate;
                x.force += y.force;
                x.detect += y.detect;
                x.by_wall |= y.by_wall;
            }
            for (x, y) in mom.iter_mut().zip(bm) {
                x.p_sym += y.p_sym;
                x.m += y.m;
            }
        }
        if MOMENTS {
            for (i, c) in mom.iter().enumerate() {
                out.p_sym[i] = c.p_sym;
                out.moments[i] = c.m;
            }
        }
        self.write(f, packed, res, out);
    }

    /// The gathering pass: each particle sums over its own list.
    fn run_gather(&self, f: &Fields<'_>, packed: &[Particle], out: &mut Out<'_>) {
        debug_assert!(
            self.moments.is_none(),
            "moments are summed by the fused pass"
        );
        let nf = f.n_fluid;
        let res: Vec<Acc> = (0..nf)
            .into_par_iter()
            .map(|i| {
                let mut a = Acc::default();
                let me = &packed[i];
                let pi = pressure::Symmetric::new(me);
                let vis = self
                    .viscosity
                    .map(|p| viscosity::Pairwise::new(&p, me, f.h[i]));
                for_pairs(f, packed, i, |p| {
                    if let Some(c) = &self.continuity {
                        a.rate.add(c, me, p);
                    }
                    if self.pressure {
                        a.force -= pi.pair(p);
                    }
                    if let Some(v) = &vis {
                        a.force += v.pair(me, p);
                    }
                    if self.detect {
                        a.detect.add(p);
                        a.by_wall |= !p.fluid;
                    }
                });
                a
            })
            .collect();
        self.write(f, packed, res, out);
    }

    fn write(&self, f: &Fields<'_>, packed: &[Particle], res: Vec<Acc>, out: &mut Out<'_>) {
        for (i, a) in res.into_iter().enumerate() {
            if let Some(c) = &self.continuity {
                out.drho[i] = a.rate.value(c, packed[i].rho, f.h[i]);
            }
            out.acc[i] += a.force;
            if self.detect {
                out.grad_c[i] = a.detect.grad_c;
                out.div_r[i] = a.detect.div_r;
                out.by_wall[i] = a.by_wall;
            }
        }
    }
}
