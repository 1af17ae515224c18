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
//! The common sweeps run batched over the pair table (its pairs within the support,
//! with W′(r)/r and W computed once per set of positions): [`batched`]'s passes, each
//! written once over lanes ([`crate::lanes`]) and run on the simulation's backend, every
//! backend with the same bits — sph's sweep ([`Sweep::fused_batch`]), a corrected
//! scheme's ([`Sweep::fused_batch_corrected`]) and the Verlet integrator's continuity
//! pass ([`Sweep::continuity`]), with either laminar form.
//!
//! Pairs beyond the kernel support (the Verlet lists carry a skin) and coincident pairs
//! are skipped before any kernel arithmetic: their ∇W is 0, so every term's sum is the
//! same as over the full lists.

use super::pair_table::{PairTable, Part};
use super::{Fields, continuity, free_surface, pressure, viscosity};
use crate::kernel::Kernel;
use crate::par::range_len;
use crate::scheme::{PairMoments, Tests};
use crate::space::{Space, separation_of};
use nalgebra::Vector2;
use rayon::prelude::*;

/// `$run!(RATE, MORRIS)` with the two flags as literals, so that a batched pass is
/// compiled for each of the four combinations and runs the one the sweep needs.
macro_rules! with_flags {
    ($rate:expr, $morris:expr, $run:ident) => {
        match ($rate, $morris) {
            (true, false) => $run!(true, false),
            (false, false) => $run!(false, false),
            (true, true) => $run!(true, true),
            (false, true) => $run!(false, true),
        }
    };
}

mod batched;
mod particle;
mod records;
#[cfg(test)]
mod tests;

pub(crate) use particle::pack_fluid;
pub use particle::{Particle, pack, pack_walls, packed_of};
use records::{Acc, Corrected, Lean, REC, Rec, per_range, slot, total, zeroed};
pub(crate) use records::{Sums, TableSums, each_range};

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

/// A 2D kernel's scale at one smoothing length h.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Scale {
    /// 1/h.
    pub inv_h: f64,
    /// The support's square.
    pub s2: f64,
    /// σ = σ₂(1)/h²: W = σ f(q).
    pub sigma: f64,
    /// σ/h: ∂W/∂r = (σ/h) f′(q).
    pub c: f64,
}

impl Scale {
    /// The scale of `kernel` at `h`.
    #[inline(always)]
    pub fn of(kernel: Kernel, h: f64) -> Scale {
        let inv_h = 1.0 / h;
        let s = kernel.support(h);
        let sigma = kernel.sigma(1.0, 2) * inv_h * inv_h;
        Scale {
            inv_h,
            s2: s * s,
            sigma,
            c: sigma * inv_h,
        }
    }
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
    let Scale {
        inv_h,
        s2,
        sigma,
        c,
    } = Scale::of(f.kernel, f.h[i]);
    let xi = packed[i].x;
    // from i + 1 on: the lists' upper part holds exactly the j > i
    let list = if from == i + 1 {
        f.neighbours.above(i)
    } else {
        f.neighbours.of(i)
    };
    for &j in list {
        let j = j as usize;
        if j < from {
            continue;
        }
        let pj = &packed[j];
        let xij = f.space.separation_of(xi, pj.x);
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
    /// With [`Sweep::moments`]: the symmetric pressure acceleration. The batched
    /// corrected sweep ([`Sweep::batches_corrected`]) writes it only if it holds every
    /// fluid particle: its sums stay in the pair table (`moments_in`).
    pub p_sym: &'a mut [Vector2<f64>],
    /// With [`Sweep::moments`]: the pressure's moment sums over the fluid neighbours
    /// (as `p_sym`).
    pub moments: &'a mut [PairMoments],
}

/// List entries compacted at a time by [`Sweep::fused_batch`] and the pair table.
pub(crate) const BATCH: usize = 64;

/// The coefficients of [`Sweep::fused_batch`] (absent terms are zeros).
#[derive(Clone, Copy, Debug)]
struct Batch {
    /// Continuity's parameters, if the sweep sums the continuity equation (the Verlet
    /// integrator's force sweep does not: its density rate comes from its own continuity
    /// pass, see [`Sweep::continuity`]).
    cont: Option<continuity::Params>,
    mu: f64,
    alpha_c0: f64,
    /// The laminar term is the Morris form's (along v_ij), else Monaghan–Cleary's.
    morris: bool,
}

/// What the batched passes' per-pair formulas need of particle i.
struct PerI {
    /// δ-SPH on (1) or off (0).
    delta: f64,
    /// ρ0 g/c0² (δ-SPH's hydrostatic part).
    hydrostatic: Vector2<f64>,
    /// 0.01 h²: the viscous terms' regularisation.
    eta2: f64,
    /// 2μ/ρ_i.
    two_mu_rho: f64,
    /// 2 α c0 h.
    ah: f64,
}

impl PerI {
    fn new(b: &Batch, me: &Particle, h: f64) -> Self {
        PerI {
            delta: if b.cont.is_some_and(|c| c.delta.is_some()) {
                1.0
            } else {
                0.0
            },
            hydrostatic: b.cont.map_or(Vector2::zeros(), |c| c.hydrostatic),
            eta2: 0.01 * h * h,
            two_mu_rho: 2.0 * b.mu / me.rho,
            ah: 2.0 * b.alpha_c0 * h,
        }
    }
}

impl Sweep {
    /// The passes this sweep makes, each with a name for the term timer: one fused pass,
    /// or (split) one per term.
    pub fn passes(&self) -> Vec<(&'static str, Sweep)> {
        // each term's own pass is marked split: it gathers (see `gathers`)
        let one = Sweep {
            split: true,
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
    /// of the split mode gathers per particle instead: it is the reference the fused
    /// pass is tested against. The batched variants read the pairs and their kernel
    /// values from `table`, building it first unless it is fresh (see
    /// [`PairTable`]). Returns which of these variants ran: `gather`, `per_pair`,
    /// `per_pair_corrected`, `batched`, `batched_corrected`.
    pub fn run(
        &self,
        f: &Fields<'_>,
        packed: &[Particle],
        table: &mut PairTable,
        out: &mut Out<'_>,
    ) -> &'static str {
        if self.gathers() {
            self.run_gather(f, packed, out);
            return "gather";
        }
        if let Some(b) = self.batch_corrected() {
            table.ensure(f, true);
            self.fused_batch_corrected(f, packed, table, out, b);
            "batched_corrected"
        } else if self.moments.is_some() {
            self.fused::<true>(f, packed, out);
            "per_pair_corrected"
        } else if let Some(b) = self.batch() {
            table.ensure(f, false);
            self.fused_batch(f, packed, table, out, b);
            "batched"
        } else {
            self.fused::<false>(f, packed, out);
            "per_pair"
        }
    }

    /// The continuity equation alone (with δ-SPH: `c`) into `drho`, batched like
    /// [`Sweep::fused_batch`] and reading the pairs from `table` (built first unless
    /// fresh, with kernel values W if `values`): the Verlet integrator's continuity pass,
    /// whose table the force sweep at the same positions then reuses (a corrected
    /// scheme's sweep needs W). The same sums in the same order as the fused sweeps'
    /// continuity. Returns the variant's name, `batched_continuity`.
    pub fn continuity(
        c: continuity::Params,
        f: &Fields<'_>,
        packed: &[Particle],
        table: &mut PairTable,
        values: bool,
        drho: &mut [f64],
    ) -> &'static str {
        table.ensure(f, values);
        let nf = f.n_fluid;
        let (parts, sums) = table.parts_and_sums();
        per_range(&mut sums.rate, parts);
        each_range(parts, &mut sums.rate, &|part, acc| {
            let c = &c;
            f.backend.run(batched::ContinuityRange {
                c,
                packed,
                part,
                acc,
            })
        });
        let sums = &sums.rate[..];
        let arrays = (&mut drho[..nf], &packed[..nf], &f.h[..nf]);
        crate::par::halves(nf, arrays, |first, (drho, packed, h)| {
            for (q, ((d, p), &h)) in drho.iter_mut().zip(packed).zip(h).enumerate() {
                *d = total(parts, sums, first + q).value(&c, p.rho, h);
            }
        });
        "batched_continuity"
    }

    /// The coefficients of [`Sweep::fused_batch`], if this sweep is one it evaluates:
    /// continuity, the symmetric pressure and a viscosity (either laminar form and/or
    /// artificial viscosity), no detection, no moments — scheme sph's sweep in a scene
    /// without a free-surface model.
    fn batch(&self) -> Option<Batch> {
        (self.pressure && !self.detect && self.moments.is_none()).then(|| self.coefficients())
    }

    /// Does this sweep take the batched corrected pass (whose moments stay in the pair
    /// table, see [`Out::p_sym`])?
    pub fn batches_corrected(&self) -> bool {
        !self.gathers() && self.batch_corrected().is_some()
    }

    /// Does [`Sweep::run`] take the gathering pass (a split mode's pass of one term, no
    /// moments)? A sweep of one term that is not split (the sph pressure of an inviscid
    /// flow) takes the fused passes: the gathering pass evaluates each pair twice.
    fn gathers(&self) -> bool {
        let terms = usize::from(self.continuity.is_some())
            + usize::from(self.pressure || self.moments.is_some())
            + usize::from(self.viscosity.is_some())
            + usize::from(self.detect);
        self.split && terms <= 1 && self.moments.is_none()
    }

    /// The coefficients of [`Sweep::fused_batch_corrected`], if this sweep is one it
    /// evaluates: a corrected scheme's sweep (moments, no sph pressure) with continuity
    /// and a viscosity, with or without detection.
    fn batch_corrected(&self) -> Option<Batch> {
        (!self.pressure && self.moments.is_some()).then(|| self.coefficients())
    }

    /// Continuity's parameters and the viscosity's coefficients of a batched pass.
    fn coefficients(&self) -> Batch {
        let (mu, alpha, morris) = match &self.viscosity {
            None => (None, None, false),
            Some(v) => (v.mu, v.alpha.map(|a| a * v.c0), v.along_v()),
        };
        Batch {
            cont: self.continuity,
            mu: mu.unwrap_or(0.0),
            alpha_c0: alpha.unwrap_or(0.0),
            morris,
        }
    }

    /// The fused pass for the sweep [`Sweep::batch`] describes: per particle, one loop
    /// over its fluid pairs above i within the support (from the pair table, with their
    /// W′(r)/r), i's sums added up in pair order and j's increments scattered. Wall
    /// pairs take the per-pair terms of [`Sweep::fused`]. The formulas are the terms'
    /// own — continuity with δ-SPH (see [`continuity`]), the symmetric pressure
    /// ([`pressure::Symmetric`]), the Monaghan–Cleary and artificial viscosity
    /// ([`viscosity::Pairwise`]) — with absent terms as zero coefficients;
    /// `tests/engine.rs` checks this pass against the split passes, which use the terms'
    /// code.
    fn fused_batch(
        &self,
        f: &Fields<'_>,
        packed: &[Particle],
        table: &mut PairTable,
        out: &mut Out<'_>,
        b: Batch,
    ) {
        let nf = f.n_fluid;
        let (parts, sums) = table.parts_and_sums();
        per_range(&mut sums.lean, parts);
        each_range(parts, &mut sums.lean, &|part, acc| {
            let (batch, h) = (&b, f.h);
            macro_rules! run {
                ($rate:literal, $morris:literal) => {
                    f.backend.run(batched::LeanRange::<$rate, $morris> {
                        batch,
                        h,
                        packed,
                        part,
                        acc,
                    })
                };
            }
            with_flags!(b.cont.is_some(), b.morris, run)
        });
        let sums = &sums.lean[..];
        let arrays = (
            &mut out.drho[..nf],
            &mut out.acc[..nf],
            &packed[..nf],
            &f.h[..nf],
        );
        crate::par::halves(nf, arrays, |first, (drho, acc, packed, h)| {
            let rest = packed.iter().zip(h);
            for (q, ((d, a), (p, &h))) in drho.iter_mut().zip(acc).zip(rest).enumerate() {
                let r = total(parts, sums, first + q);
                if let Some(c) = &b.cont {
                    *d = r.rate.value(c, p.rho, h);
                }
                *a += r.force;
            }
        });
    }

    /// The fused pass of a corrected scheme ([`Sweep::batch_corrected`]): per range of
    /// the pair table, [`batched::CorrectedRange`] on the simulation's lanes (continuity
    /// with δ-SPH, the viscosity, detection, the symmetric pressure and the pressure's
    /// moments of each fluid pair into i's and j's [`Rec`]), then each particle's record
    /// read in range order into the outputs. Checked against [`Sweep::fused`] in this
    /// module's tests, every backend against the plain path bit for bit.
    fn fused_batch_corrected(
        &self,
        f: &Fields<'_>,
        packed: &[Particle],
        table: &mut PairTable,
        out: &mut Out<'_>,
        b: Batch,
    ) {
        let gradient_tests = self.moments == Some(Tests::Gradient);
        let nf = f.n_fluid;
        let (parts, sums) = table.parts_and_sums();
        per_range(&mut sums.rec, parts);
        per_range(&mut sums.wall, parts);
        let mut state: Vec<_> = sums.rec.iter_mut().zip(sums.wall.iter_mut()).collect();
        each_range(parts, &mut state, &|part, (rec, wall)| {
            let (batch, h) = (&b, f.h);
            macro_rules! run {
                ($rate:literal, $morris:literal) => {
                    f.backend.run(batched::CorrectedRange::<$rate, $morris> {
                        batch,
                        h,
                        gradient_tests,
                        packed,
                        part,
                        rec,
                        wall,
                    })
                };
            }
            with_flags!(b.cont.is_some(), b.morris, run)
        });
        // each particle's sums: the records of the ranges that reach it, in range order
        // (its own range's and, with two ranges, the other's), in halves on the threads
        // that summed them (see `halves`)
        let recs = &sums.rec[..];
        if out.p_sym.len() >= nf && out.moments.len() >= nf {
            let moments = (&mut out.p_sym[..nf], &mut out.moments[..nf]);
            crate::par::halves(nf, moments, |first, (p_sym, m)| {
                for (q, (p, m)) in p_sym.iter_mut().zip(m.iter_mut()).enumerate() {
                    (*p, *m) = total(parts, recs, first + q).moments();
                }
            });
        }
        let walls = &sums.wall[..];
        let by_wall = |i: usize| {
            parts
                .iter()
                .zip(walls)
                .any(|(p, w)| i.checked_sub(p.first()).and_then(|k| w.get(k)) == Some(&true))
        };
        self.write(f, packed, |i| total(parts, recs, i).acc(by_wall(i)), out);
    }

    /// The fused pass, with or without the corrected pressure's sums (`MOMENTS`, known at
    /// compile time so that sph's pass carries none of their arithmetic).
    fn fused<const MOMENTS: bool>(&self, f: &Fields<'_>, packed: &[Particle], out: &mut Out<'_>) {
        let nf = f.n_fluid;
        let gradient_tests = self.moments == Some(Tests::Gradient);
        let n_moments = if MOMENTS { nf } else { 0 };
        // a fixed number of ranges, added in order: the result does not depend on the
        // number of threads (rounding included)
        let chunk = range_len(nf);
        let parts: Vec<(Vec<Acc>, Vec<Corrected>)> = (0..nf.div_ceil(chunk))
            .into_par_iter()
            .map(|t| {
                let range = t * chunk..((t + 1) * chunk).min(nf);
                self.fused_range::<MOMENTS>(f, packed, gradient_tests, n_moments, range)
            })
            .collect();
        let (res, mom) = merge(parts);
        if MOMENTS {
            write_moments(&mom, out);
        }
        self.write(f, packed, |i| res[i], out);
    }

    /// [`Sweep::fused`]'s work for one range of particles, into arrays of all fluid
    /// particles (the moments' only with `MOMENTS`).
    fn fused_range<const MOMENTS: bool>(
        &self,
        f: &Fields<'_>,
        packed: &[Particle],
        gradient_tests: bool,
        n_moments: usize,
        range: std::ops::Range<usize>,
    ) -> (Vec<Acc>, Vec<Corrected>) {
        let nf = f.n_fluid;
        let mut acc = vec![Acc::default(); nf];
        let mut mom = vec![Corrected::default(); n_moments];
        for i in range {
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
                    self.wall_pair::<MOMENTS>(me, &pi, p, &mut ai, &mut mi);
                }
            });
            acc[i] += ai;
            if let Some(m) = mom.get_mut(i) {
                *m += mi;
            }
        }
        (acc, mom)
    }

    /// A wall pair's terms in [`Sweep::fused`] (walls have no rates: i's sums only).
    #[inline(always)]
    fn wall_pair<const MOMENTS: bool>(
        &self,
        me: &Particle,
        pi: &pressure::Symmetric,
        p: &Pair,
        ai: &mut Acc,
        mi: &mut Corrected,
    ) {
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
        self.write(f, packed, |i| res[i], out);
    }

    /// Each fluid particle's sums `res(i)` into the outputs of this sweep's terms, in
    /// halves on the threads that summed them (see [`crate::par::halves`]).
    fn write(
        &self,
        f: &Fields<'_>,
        packed: &[Particle],
        res: impl Fn(usize) -> Acc + Sync,
        out: &mut Out<'_>,
    ) {
        let nf = f.n_fluid;
        let accelerates = self.pressure || self.viscosity.is_some();
        let arrays = (
            self.continuity.map(|_| &mut out.drho[..nf]),
            accelerates.then(|| &mut out.acc[..nf]),
            self.detect.then(|| {
                (
                    &mut out.grad_c[..nf],
                    &mut out.div_r[..nf],
                    &mut out.by_wall[..nf],
                )
            }),
            (&packed[..nf], &f.h[..nf]),
        );
        crate::par::halves(
            nf,
            arrays,
            |first, (mut drho, mut accel, mut detect, (packed, h))| {
                for (q, (p, &h)) in packed.iter().zip(h).enumerate() {
                    let a = res(first + q);
                    if let (Some(drho), Some(c)) = (drho.as_deref_mut(), &self.continuity) {
                        drho[q] = a.rate.value(c, p.rho, h);
                    }
                    if let Some(accel) = accel.as_deref_mut() {
                        accel[q] += a.force;
                    }
                    if let Some((grad_c, div_r, by_wall)) = detect.as_mut() {
                        grad_c[q] = a.detect.grad_c;
                        div_r[q] = a.detect.div_r;
                        by_wall[q] = a.by_wall;
                    }
                }
            },
        );
    }
}

/// The per-range sums of a fused pass added in range order (so the result does not
/// depend on the number of threads).
fn merge(parts: Vec<(Vec<Acc>, Vec<Corrected>)>) -> (Vec<Acc>, Vec<Corrected>) {
    let mut parts = parts.into_iter();
    let (mut res, mut mom) = parts.next().unwrap_or_default();
    for (r, m) in parts {
        res.iter_mut().zip(r).for_each(|(x, y)| *x += y);
        mom.iter_mut().zip(m).for_each(|(x, y)| *x += y);
    }
    (res, mom)
}

/// Particle i's (`me`, entry k of `part`) sums over its wall pairs, per pair as in
/// [`Sweep::fused`]: continuity (with `RATE`) and the symmetric pressure `pi`.
#[inline(always)]
fn lean_walls<const RATE: bool>(
    space: &Space,
    cont: Option<&continuity::Params>,
    me: &Particle,
    packed: &[Particle],
    part: &Part,
    k: usize,
    pi: &pressure::Symmetric,
) -> Lean {
    let mut ai = Lean::default();
    for (j, gw_r) in wall_pairs(part, k) {
        let p = wall_pair(space, me, packed, j, gw_r);
        if let (true, Some(c)) = (RATE, cont) {
            ai.rate.add(c, me, &p);
        }
        ai.force -= pi.pair(&p);
    }
    ai
}

/// Particle `part.first() + k`'s wall pairs from the table: (index, W′(r)/r).
#[inline(always)]
fn wall_pairs(part: &Part, k: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
    let (js, gws) = part.walls(k);
    js.iter().zip(gws).map(|(&j, &g)| (j as usize, g))
}

/// The [`Pair`] of fluid particle `me` and wall particle `j` with W′(r)/r `gw_r`, their
/// separation the nearest image's in `space` (a channel's walls run along a periodic
/// axis).
#[inline(always)]
fn wall_pair<'p>(
    space: &Space,
    me: &Particle,
    packed: &'p [Particle],
    j: usize,
    gw_r: f64,
) -> Pair<'p> {
    let pj = &packed[j];
    let xij = if space.is_periodic() {
        space.separation_of(me.x, pj.x)
    } else {
        separation_of(me.x, pj.x)
    };
    Pair {
        j,
        pj,
        xij,
        r2: xij.norm_squared(),
        w: 0.0,
        gw: xij * gw_r,
        gw_r,
        fluid: false,
    }
}

/// The corrected schemes' sums into the output.
fn write_moments(mom: &[Corrected], out: &mut Out<'_>) {
    for (i, c) in mom.iter().enumerate() {
        out.p_sym[i] = c.p_sym;
        out.moments[i] = c.m;
    }
}
