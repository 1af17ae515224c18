//! The batched pair passes, each written once over lanes ([`crate::lanes`]): per fluid
//! particle i, its fluid pairs above i within the support (from the pair table, with
//! W′(r)/r and W) a group of lanes at a time, every pair's increments formed by the terms'
//! own per-pair formulas in lanes ([`continuity::fluid_pair`], [`viscosity::central`],
//! [`viscosity::morris`], [`pressure::symmetric_factor`], [`free_surface::detection_pair`],
//! [`moment_pair`]) and added to i's sums and to j's pair by pair, in list order — the
//! same additions in the same order whatever the lanes' width, so every backend gives
//! the same bits. Wall pairs take the per-pair terms of the fused pass ([`super::Sweep`]).
//!
//! Three passes: the continuity equation alone ([`ContinuityRange`], the Verlet
//! integrator's), sph's force sweep ([`LeanRange`]: continuity, symmetric pressure,
//! viscosity) and a corrected scheme's sweep ([`CorrectedRange`]: those with detection
//! and the pressure's moments). Each is one range of the pair table ([`Part`]) into its
//! own sum array.

use super::{Batch, Lean, PerI, Rec, lean_walls, wall_pair, wall_pairs, zeroed};
use super::{Particle, continuity, free_surface, pressure, viscosity};
use crate::lanes::{Isa, Lane, Pass, Record};
use crate::physics::pair_table::{FluidPairs, Part};
use crate::scheme::moment_pair;
use crate::space::{Space, norm2};

// SAFETY: a Particle is repr(C), eight f64 (x, v, ρ, p/ρ², m, V) aligned to 64 bytes
// (asserted below)
unsafe impl Record for Particle {}

const _: () = {
    use std::mem::{align_of, offset_of, size_of};
    assert!(size_of::<Particle>() == 64 && align_of::<Particle>() == 64);
    assert!(offset_of!(Particle, x) == 0 && offset_of!(Particle, v) == 16);
    assert!(offset_of!(Particle, rho) == 32 && offset_of!(Particle, p_rho2) == 40);
    assert!(offset_of!(Particle, mass) == 48 && offset_of!(Particle, volume) == 56);
    // the sums the passes add four (or two) at a time
    assert!(size_of::<Lean>() == 32 && align_of::<Lean>() == 32);
    assert!(size_of::<Rec>() == 8 * super::REC && align_of::<Rec>() == 32);
    assert!(size_of::<continuity::Rate>() == 16);
};

/// Particle i's own values in lanes.
struct Own<L> {
    x: [L; 2],
    v: [L; 2],
    rho: L,
    p_rho2: L,
    mass: L,
    vol: L,
}

impl<L: Lane> Own<L> {
    #[inline(always)]
    fn of<I: Isa<L = L>>(isa: I, me: &Particle) -> Self {
        Own {
            x: [isa.splat(me.x.x), isa.splat(me.x.y)],
            v: [isa.splat(me.v.x), isa.splat(me.v.y)],
            rho: isa.splat(me.rho),
            p_rho2: isa.splat(me.p_rho2),
            mass: isa.splat(me.mass),
            vol: isa.splat(me.volume),
        }
    }
}

/// One group of particle i's fluid pairs in lanes (pair l in lane l).
struct Group<L> {
    /// x_ij.
    x: [L; 2],
    r2: L,
    /// v_ij.
    dv: [L; 2],
    /// v_ij·x_ij.
    vx: L,
    rho: L,
    p_rho2: L,
    mass: L,
    vol: L,
    /// W′(r)/r.
    gw_r: L,
    /// W (zeros without `VALUES`).
    w: L,
}

/// Pairs `at..at + pairs` of i's (`me`'s) fluid list `fl` as a group, W only with
/// `VALUES`. The separation is `space`'s ([`Space::separation`]).
///
/// # Safety
/// Every `fl.j[at + l]`, l < pairs, indexes `packed`.
#[inline(always)]
unsafe fn group<I: Isa, const VALUES: bool, const PERIODIC: bool>(
    isa: I,
    space: Space,
    me: &Particle,
    own: &Own<I::L>,
    packed: &[Particle],
    fl: &FluidPairs<'_>,
    (at, pairs): (usize, usize),
) -> Group<I::L> {
    // SAFETY: the contract
    let [xj, yj, vxj, vyj, rho, p_rho2, mass, vol] =
        unsafe { isa.gather(me, packed, &fl.j[at..], pairs) };
    let x = if PERIODIC {
        space.separation(own.x, [xj, yj])
    } else {
        crate::space::separation(own.x, [xj, yj])
    };
    let dv = [own.v[0] - vxj, own.v[1] - vyj];
    Group {
        x,
        r2: norm2(x),
        dv,
        vx: dv[0] * x[0] + dv[1] * x[1],
        rho,
        p_rho2,
        mass,
        vol,
        gw_r: isa.load(&fl.gw_r[at..], pairs),
        w: if VALUES {
            isa.load(&fl.w[at..], pairs)
        } else {
            isa.splat(0.0)
        },
    }
}

/// The groups of a list of `n` pairs, `WIDTH` at a time: the whole groups (their width a
/// constant, so that the lanes' tests of `pairs` fold away), then the rest.
macro_rules! each_group {
    ($width:expr, $n:expr, |$g:ident| $body:block) => {{
        let (width, n): (usize, usize) = ($width, $n);
        for q in 0..n / width {
            let $g = (q * width, width);
            $body
        }
        if n % width != 0 {
            let $g = (n - n % width, n % width);
            $body
        }
    }};
}

/// Where the sums of the group's neighbours j = `js[at + l]`, l < pairs, lie in a range's
/// sum array `base` (covering a part's particles `first..reach`), `offset` f64 in.
///
/// # Safety
/// Every `js[at + l]`, l < pairs, is a fluid neighbour in the part's table (so `first < j
/// < reach`, [`Part`]'s invariant), and `base` is the part's array of `reach - first` sums,
/// each at least `offset` + 4 f64 long.
#[inline(always)]
unsafe fn targets<T>(
    base: *mut T,
    first: usize,
    js: &[u32],
    (at, pairs): (usize, usize),
    offset: usize,
) -> [*mut f64; 4] {
    let mut rj = [std::ptr::null_mut(); 4];
    for (l, r) in rj.iter_mut().enumerate().take(pairs) {
        let j = js[at + l] as usize;
        debug_assert!(first < j);
        // SAFETY: j − first < reach − first, inside base's array (the contract)
        *r = unsafe { base.add(j - first).cast::<f64>().add(offset) };
    }
    rj
}

/// What the force sweeps need of particle i in lanes: the continuity and viscosity
/// coefficients ([`PerI`]).
struct Coefficients<L> {
    delta: L,
    hydrostatic: [L; 2],
    eta2: L,
    /// 2μ/ρ_i of the Monaghan–Cleary form (zero with Morris's).
    central_mu: L,
    /// 2μ/ρ_i of the Morris form.
    morris_mu: L,
    ah: L,
}

impl<L: Lane> Coefficients<L> {
    #[inline(always)]
    fn of<I: Isa<L = L>>(isa: I, c: &PerI, morris: bool) -> Self {
        let (central, along_v) = if morris {
            (0.0, c.two_mu_rho)
        } else {
            (c.two_mu_rho, 0.0)
        };
        Coefficients {
            delta: isa.splat(c.delta),
            hydrostatic: [isa.splat(c.hydrostatic.x), isa.splat(c.hydrostatic.y)],
            eta2: isa.splat(c.eta2),
            central_mu: isa.splat(central),
            morris_mu: isa.splat(along_v),
            ah: isa.splat(c.ah),
        }
    }

    /// The pair's continuity increments (i's divergence and diffusion, j's), zeros
    /// without `RATE`.
    #[inline(always)]
    fn rate<const RATE: bool>(&self, own: &Own<L>, g: &Group<L>) -> [L; 4] {
        if RATE {
            let drho = continuity::density_difference(own.rho, g.rho, self.hydrostatic, g.x);
            continuity::fluid_pair(self.delta, g.vx, g.gw_r, drho, own.vol, g.vol)
        } else {
            [g.vx.splat(0.0); 4]
        }
    }

    /// The pair's force per unit mass a_i += m_j w (a_j −= m_i w): the viscosity less
    /// `pressure` (the symmetric pressure's factor) along ∇ᵢW_ij, and with `MORRIS` the
    /// Morris term along v_ij.
    #[inline(always)]
    fn force<const MORRIS: bool>(&self, own: &Own<L>, g: &Group<L>, pressure: L) -> [L; 2] {
        let visc = viscosity::central(
            self.central_mu,
            self.ah,
            self.eta2,
            g.vx,
            g.r2,
            own.rho,
            g.rho,
        );
        let w = (visc - pressure) * g.gw_r;
        let along_x = [w * g.x[0], w * g.x[1]];
        if MORRIS {
            let m = viscosity::morris(self.morris_mu, self.eta2, g.r2, g.gw_r, g.rho);
            [along_x[0] + m * g.dv[0], along_x[1] + m * g.dv[1]]
        } else {
            along_x
        }
    }
}

/// [`super::Sweep::continuity`]'s work for one range of particles (its table part), into
/// `acc` (zeroed here to cover the range's `first..reach`): [`continuity::fluid_pair`]
/// for the fluid pairs (both particles), [`continuity::Rate::add`] for the walls.
pub(super) struct ContinuityRange<'a> {
    pub c: &'a continuity::Params,
    pub packed: &'a [Particle],
    pub part: &'a Part,
    pub acc: &'a mut Vec<continuity::Rate>,
}

impl Pass for ContinuityRange<'_> {
    type Output = ();

    #[inline(always)]
    fn run<I: Isa>(self, isa: I) {
        // an open space's pass is its own instance, its separations plain differences
        if self.part.periodic() {
            self.run_in::<I, true>(isa)
        } else {
            self.run_in::<I, false>(isa)
        }
    }
}

impl ContinuityRange<'_> {
    /// The pass, its pairs' separations in the periodic box with `PERIODIC` (else plain
    /// differences).
    #[inline(always)]
    fn run_in<I: Isa, const PERIODIC: bool>(self, isa: I) {
        let ContinuityRange {
            c,
            packed,
            part,
            acc,
        } = self;
        zeroed(acc, part);
        // the fluid neighbours (below reach) index packed: `group`'s contract
        assert!(part.reach() <= packed.len());
        let delta = isa.splat(c.delta_on());
        let hydrostatic = [isa.splat(c.hydrostatic.x), isa.splat(c.hydrostatic.y)];
        let (base, first) = (acc.as_mut_ptr(), part.first());
        for k in 0..part.len() {
            let i = first + k;
            let me = &packed[i];
            let space = if PERIODIC {
                part.space_around(me.x)
            } else {
                Space::OPEN
            };
            let mut ai = continuity::Rate::default();
            for (j, gw_r) in wall_pairs(part, k) {
                ai.add(c, me, &wall_pair(&space, me, packed, j, gw_r));
            }
            let own = Own::of(isa, me);
            let (div, diff) = ai.sums();
            let mut si = isa.two([div, diff]);
            let fl = part.fluid_of::<false>(k);
            each_group!(I::WIDTH, fl.j.len(), |g| {
                // SAFETY: fl.j are part's fluid neighbours, below reach <= packed.len()
                let p =
                    unsafe { group::<I, false, PERIODIC>(isa, space, me, &own, packed, &fl, g) };
                let drho = continuity::density_difference(own.rho, p.rho, hydrostatic, p.x);
                let [di, fi, dj, fj] =
                    continuity::fluid_pair(delta, p.vx, p.gw_r, drho, own.vol, p.vol);
                // SAFETY: fl.j are part's fluid neighbours and `zeroed` sized acc to cover
                // first..reach; a Rate is two f64; the group's neighbours are distinct
                unsafe {
                    let rj = targets(base, first, fl.j, g, 0);
                    isa.add_two(&mut si, [di, fi], [dj, fj], &rj, g.1);
                }
            });
            let [div, diff] = isa.two_sums(si);
            // SAFETY: k < part.len() <= acc's length, and no reference into acc is live
            unsafe { *base.add(k) += continuity::Rate::from_sums(div, diff) };
        }
    }
}

/// [`super::Sweep::fused_batch`]'s work for one range of particles, into `acc` (zeroed
/// here to cover the range's `first..reach`); the continuity sums only with `RATE`, the
/// Morris term only with `MORRIS`.
pub(super) struct LeanRange<'a, const RATE: bool, const MORRIS: bool> {
    pub batch: &'a Batch,
    pub h: &'a [f64],
    pub packed: &'a [Particle],
    pub part: &'a Part,
    pub acc: &'a mut Vec<Lean>,
}

impl<const RATE: bool, const MORRIS: bool> Pass for LeanRange<'_, RATE, MORRIS> {
    type Output = ();

    #[inline(always)]
    fn run<I: Isa>(self, isa: I) {
        // an open space's pass is its own instance, its separations plain differences
        if self.part.periodic() {
            self.run_in::<I, true>(isa)
        } else {
            self.run_in::<I, false>(isa)
        }
    }
}

impl<const RATE: bool, const MORRIS: bool> LeanRange<'_, RATE, MORRIS> {
    /// The pass, its pairs' separations in the periodic box with `PERIODIC` (else plain
    /// differences).
    #[inline(always)]
    fn run_in<I: Isa, const PERIODIC: bool>(self, isa: I) {
        let LeanRange {
            batch: b,
            h,
            packed,
            part,
            acc,
        } = self;
        zeroed(acc, part);
        // the fluid neighbours (below reach) index packed: `group`'s contract
        assert!(part.reach() <= packed.len());
        let (base, first) = (acc.as_mut_ptr(), part.first());
        for k in 0..part.len() {
            let i = first + k;
            let me = &packed[i];
            let pi = pressure::Symmetric::new(me);
            let c = Coefficients::of(isa, &PerI::new(b, me, h[i]), MORRIS);
            let space = if PERIODIC {
                part.space_around(me.x)
            } else {
                Space::OPEN
            };
            let ai = lean_walls::<RATE>(&space, b.cont.as_ref(), me, packed, part, k, &pi);
            let own = Own::of(isa, me);
            let (div, diff) = ai.rate.sums();
            let mut si = isa.four(&[div, diff, ai.force.x, ai.force.y]);
            let fl = part.fluid_of::<false>(k);
            each_group!(I::WIDTH, fl.j.len(), |g| {
                // SAFETY: fl.j are part's fluid neighbours, below reach <= packed.len()
                let p =
                    unsafe { group::<I, false, PERIODIC>(isa, space, me, &own, packed, &fl, g) };
                let rate = c.rate::<RATE>(&own, &p);
                let sym = pressure::symmetric_factor(own.p_rho2, p.p_rho2);
                let [wx, wy] = c.force::<MORRIS>(&own, &p, sym);
                let of_i = [rate[0], rate[1], wx * p.mass, wy * p.mass];
                let of_j = [rate[2], rate[3], -(wx * own.mass), -(wy * own.mass)];
                // SAFETY: fl.j are part's fluid neighbours and `zeroed` sized acc to cover
                // first..reach; a Lean is four f64 aligned to 32 bytes; the group's
                // neighbours are distinct
                unsafe {
                    let rj = targets(base, first, fl.j, g, 0);
                    isa.add_four(&mut si, of_i, of_j, &rj, g.1);
                }
            });
            let mut s = [0.0; 4];
            isa.four_sums(si, &mut s);
            let [div, diff, fx, fy] = s;
            let sums = Lean {
                rate: continuity::Rate::from_sums(div, diff),
                force: nalgebra::Vector2::new(fx, fy),
            };
            // SAFETY: k < part.len() <= acc's length, and no reference into acc is live
            unsafe { *base.add(k) += sums };
        }
    }
}

/// [`super::Sweep::fused_batch_corrected`]'s work for one range of particles, into `rec`
/// (zeroed here to cover the range's `first..reach`) and `wall` (its own particles'
/// by-wall flags); the continuity sums only with `RATE`, the Morris term only with
/// `MORRIS`. A pair's increments are the 20 sums of a [`Rec`], in five blocks of four
/// (see [`super::slot`]).
pub(super) struct CorrectedRange<'a, const RATE: bool, const MORRIS: bool> {
    pub batch: &'a Batch,
    pub h: &'a [f64],
    /// The ∇W tests (else ξW).
    pub gradient_tests: bool,
    pub packed: &'a [Particle],
    pub part: &'a Part,
    pub rec: &'a mut Vec<Rec>,
    pub wall: &'a mut Vec<bool>,
}

impl<const RATE: bool, const MORRIS: bool> Pass for CorrectedRange<'_, RATE, MORRIS> {
    type Output = ();

    #[inline(always)]
    fn run<I: Isa>(self, isa: I) {
        // an open space's pass is its own instance, its separations plain differences
        if self.part.periodic() {
            self.run_in::<I, true>(isa)
        } else {
            self.run_in::<I, false>(isa)
        }
    }
}

impl<const RATE: bool, const MORRIS: bool> CorrectedRange<'_, RATE, MORRIS> {
    /// The pass, its pairs' separations in the periodic box with `PERIODIC` (else plain
    /// differences).
    #[inline(always)]
    fn run_in<I: Isa, const PERIODIC: bool>(self, isa: I) {
        let CorrectedRange {
            batch: b,
            h,
            gradient_tests,
            packed,
            part,
            rec,
            wall,
        } = self;
        zeroed(rec, part);
        // the fluid neighbours (below reach) index packed: `group`'s contract
        assert!(part.reach() <= packed.len());
        wall.clear();
        wall.resize(part.len(), false);
        let (base, first) = (rec.as_mut_ptr(), part.first());
        // k indexes the part's lists, the records and the by-wall flags alike
        #[allow(clippy::needless_range_loop)]
        for k in 0..part.len() {
            let i = first + k;
            let me = &packed[i];
            let h = h[i];
            let pi = pressure::Symmetric::new(me);
            let c = Coefficients::of(isa, &PerI::new(b, me, h), MORRIS);
            let space = if PERIODIC {
                part.space_around(me.x)
            } else {
                Space::OPEN
            };
            let mut ai = super::Acc::default();
            let mut p_sym = nalgebra::Vector2::zeros();
            // walls per pair, as in the fused pass
            for (j, gw_r) in wall_pairs(part, k) {
                let p = wall_pair(&space, me, packed, j, gw_r);
                if let (true, Some(c)) = (RATE, b.cont.as_ref()) {
                    ai.rate.add(c, me, &p);
                }
                p_sym -= pi.pair(&p);
                ai.detect.add(&p);
                wall[k] = true;
            }
            let ri = Rec::of(&ai, p_sym);
            let own = Own::of(isa, me);
            let inv_h = isa.splat(1.0 / h);
            // the test scalar s of t = s ξ: −h² W′(r)/r for the ∇W tests, W for the ξW
            let gradient = gradient_tests.then(|| isa.splat(-h * h));
            let p_own = isa.splat(me.p_rho2 * me.rho * me.rho);
            let r = &ri.0;
            let mut si = [
                isa.four(&r[0..]),
                isa.four(&r[4..]),
                isa.four(&r[8..]),
                isa.four(&r[12..]),
                isa.four(&r[16..]),
            ];
            let fl = part.fluid(k);
            each_group!(I::WIDTH, fl.j.len(), |g| {
                // SAFETY: fl.j are part's fluid neighbours, below reach <= packed.len()
                let p = unsafe { group::<I, true, PERIODIC>(isa, space, me, &own, packed, &fl, g) };
                // SAFETY: fl.j are part's fluid neighbours and `zeroed` sized rec to cover
                // first..reach
                let rj = unsafe { targets(base, first, fl.j, g, 0) };
                let mut out = ToRecords {
                    isa,
                    si: &mut si,
                    rj,
                    pairs: g.1,
                };
                corrected_pair::<I::L, RATE, MORRIS>(
                    &c,
                    &own,
                    &p,
                    (inv_h, gradient, p_own),
                    &mut out,
                );
            });
            let mut sums = Rec::default();
            for (blk, s) in si.into_iter().enumerate() {
                isa.four_sums(s, &mut sums.0[4 * blk..]);
            }
            // SAFETY: k < part.len() <= rec's length, and no reference into rec is live
            unsafe { *base.add(k) += sums };
        }
    }
}

/// Where a pass puts a group's increments, a block of four of a record's sums at a time
/// (i's, j's): added at once, so that a pair's increments are formed where they are
/// added and stay in registers.
trait Blocks<L> {
    /// Block `b`'s increments of i's sums and of j's.
    fn add(&mut self, b: usize, of_i: [L; 4], of_j: [L; 4]);
}

/// The corrected sweep's [`Blocks`]: i's five running sums and the group's neighbours'
/// records (`rj`, of which the first `pairs` are real).
struct ToRecords<'a, I: Isa> {
    isa: I,
    si: &'a mut [I::Four; 5],
    rj: [*mut f64; 4],
    pairs: usize,
}

impl<I: Isa> Blocks<I::L> for ToRecords<'_, I> {
    #[inline(always)]
    fn add(&mut self, b: usize, of_i: [I::L; 4], of_j: [I::L; 4]) {
        let o = 4 * b;
        let rj = self.rj;
        let at = [
            rj[0].wrapping_add(o),
            rj[1].wrapping_add(o),
            rj[2].wrapping_add(o),
            rj[3].wrapping_add(o),
        ];
        // SAFETY: rj are the group's neighbours' records (distinct; 20 f64 aligned to 32
        // bytes each, see `targets`), block b at 4b inside each
        unsafe {
            self.isa
                .add_four(&mut self.si[b], of_i, of_j, &at, self.pairs)
        };
    }
}

// the blocks `corrected_pair` forms: the moments (11 sums) first, then ∇·r, ∇c, the
// force, the symmetric pressure and continuity
const _: () = {
    use super::slot::*;
    assert!(MOMENTS == 0 && DIV_R == 11 && GRAD_C == 12 && FORCE == 14);
    assert!(P_SYM == 16 && CONT == 18 && super::REC == 20);
};

/// A fluid pair's increments of i's [`Rec`] and of j's in a corrected sweep, into `out`
/// block by block in [`super::slot`]'s order: the moments ([`moment_pair`], with the
/// pressure p_j = (p/ρ²)_j ρ_j² as the field), ∇·r and ∇c
/// ([`free_surface::detection_pair`]), the viscous force, the symmetric pressure and
/// continuity. `(inv_h, gradient, p_own)`: 1/h, −h² for the ∇W tests (None: ξW), p_i.
#[inline(always)]
fn corrected_pair<L: Lane, const RATE: bool, const MORRIS: bool>(
    c: &Coefficients<L>,
    own: &Own<L>,
    p: &Group<L>,
    (inv_h, gradient, p_own): (L, Option<L>, L),
    out: &mut impl Blocks<L>,
) {
    let test = gradient.map_or(p.w, |nh2| nh2 * p.gw_r);
    let xi = [-p.x[0] * inv_h, -p.x[1] * inv_h];
    let fj = p.p_rho2 * p.rho * p.rho;
    let (mi, mj) = moment_pair(xi, p.w, test, p_own, fj, own.vol, p.vol);
    out.add(
        0,
        [mi[0], mi[1], mi[2], mi[3]],
        [mj[0], mj[1], mj[2], mj[3]],
    );
    out.add(
        1,
        [mi[4], mi[5], mi[6], mi[7]],
        [mj[4], mj[5], mj[6], mj[7]],
    );
    let gw = [p.x[0] * p.gw_r, p.x[1] * p.gw_r];
    let (di, dj) = free_surface::detection_pair(gw, p.r2 * p.gw_r, own.vol, p.vol);
    out.add(
        2,
        [mi[8], mi[9], mi[10], di[2]],
        [mj[8], mj[9], mj[10], dj[2]],
    );
    // no pressure along ∇W here: +0.0, whose subtraction changes no bit of the viscosity
    let [fx, fy] = c.force::<MORRIS>(own, p, p.gw_r.splat(0.0));
    out.add(
        3,
        [di[0], di[1], fx * p.mass, fy * p.mass],
        [dj[0], dj[1], -(fx * own.mass), -(fy * own.mass)],
    );
    let sym = pressure::symmetric_factor(own.p_rho2, p.p_rho2) * p.gw_r;
    let (spx, spy) = (p.x[0] * sym, p.x[1] * sym);
    let rate = c.rate::<RATE>(own, p);
    out.add(
        4,
        [-(spx * p.mass), -(spy * p.mass), rate[0], rate[1]],
        [spx * own.mass, spy * own.mass, rate[2], rate[3]],
    );
}
