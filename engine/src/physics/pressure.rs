//! The pressure force −∇p/ρ.
//!
//! - **sph**: the symmetric, momentum-conserving form
//!   `a_i = −Σ_j m_j (p_i/ρ_i² + p_j/ρ_j²) ∇ᵢW_ij` (Monaghan 1992). Its zeroth-order error
//!   at a free surface acts as the condition p = 0 beyond the surface.
//! - **dsph, fpm, kgf**: `a_i = −⟨∇p⟩_i/ρ_i` with ⟨∇p⟩ from the scheme (see
//!   [`crate::scheme`]), over fluid and wall neighbours. These reproduce a linear pressure
//!   exactly (a resting column is in exact balance), but being consistent they do not see
//!   the missing neighbours at a free surface: nothing ties the surface pressure to 0, and
//!   a compressed surface particle is pushed *further* inward by the one-sided gradient
//!   — the run blows up within a few hundred steps (measured: dam break and droplets).
//!   With `free_surface_pressure` on (the default), particles in the surface band — those
//!   flagged free-surface (see [`super::free_surface`]) and their fluid neighbours — take
//!   the symmetric SPH form instead, whose missing-neighbour term is the condition p = 0
//!   beyond the surface. (Switching only the flagged layer is not enough: the layer below
//!   then carries the same one-sided instability; measured on the droplets.) Fluid
//!   particles with a wall particle in their support use the symmetric form too: the
//!   wall condition of [`super::walls`] is built for it, and with the corrected gradient
//!   beside walls particles leaked through the tank's corners (measured with kgf). This follows the common practice of
//!   switching gradient corrections off at the free surface (Oger et al. 2007; the
//!   free-surface-aware correction of SPHinXsys). Everywhere else the scheme's gradient is
//!   used, and the frames flag those surface particles so a user sees where.

use super::Fields;
use super::pairs::{Pair, Particle, for_pairs};
use crate::lanes::{Backend, Isa, Lane, Pass};
use crate::scheme::{Approximation, Cloud, PairMoments, Scheme};
use nalgebra::Vector2;
use rayon::prelude::*;

/// Which operator turned a fluid particle's pressure into its acceleration (see the
/// module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Operator {
    /// The scheme's corrected gradient −⟨∇p⟩/ρ.
    Corrected,
    /// The symmetric SPH form (scheme sph; the surface band and beside walls otherwise).
    Symmetric,
    /// The corrected gradient, fallen back to a simpler scheme (its matrix was singular or
    /// ill-conditioned).
    Fallback,
}

impl Operator {
    /// Its value as a field: 0 corrected, 1 symmetric, 2 fallback.
    pub fn code(self) -> f64 {
        match self {
            Operator::Corrected => 0.0,
            Operator::Symmetric => 1.0,
            Operator::Fallback => 2.0,
        }
    }

    /// The operator of a field value ([`Operator::code`]).
    pub fn of_code(v: f64) -> Option<Operator> {
        [Operator::Corrected, Operator::Symmetric, Operator::Fallback]
            .into_iter()
            .find(|o| o.code() == v)
    }

    /// Its name, as the panel shows it.
    pub fn name(self) -> &'static str {
        match self {
            Operator::Corrected => "corrected",
            Operator::Symmetric => "symmetric",
            Operator::Fallback => "fallback",
        }
    }
}

/// Add the pressure acceleration of every fluid particle that takes the scheme's
/// corrected gradient, or the symmetric form where `symmetric[i]`, to `acc`; returns the
/// number of particles whose corrected gradient fell back to a simpler scheme. (With
/// scheme sph, the symmetric force is part of the pair sweep, [`super::pairs`].)
pub fn accelerate(
    f: &Fields<'_>,
    packed: &[Particle],
    approx: &Approximation,
    symmetric: &[bool],
    acc: &mut [Vector2<f64>],
) -> usize {
    let cloud = f.cloud();
    acc[..f.n_fluid]
        .par_iter_mut()
        .enumerate()
        .map(|(i, a)| {
            let op = one(f, packed, (approx, &cloud), (symmetric[i], i), a);
            usize::from(op == Operator::Fallback)
        })
        .sum()
}

/// Particle i's pressure acceleration −∇p/ρ added to `a`, and the operator that gave it:
/// the symmetric form with scheme sph or where `symmetric`, else the scheme's corrected
/// gradient (which may fall back).
#[inline]
fn one(
    f: &Fields<'_>,
    packed: &[Particle],
    (approx, cloud): (&Approximation, &Cloud<'_, 2>),
    (symmetric, i): (bool, usize),
    a: &mut Vector2<f64>,
) -> Operator {
    if approx.scheme == Scheme::Sph || symmetric {
        let s = Symmetric::new(&packed[i]);
        for_pairs(f, packed, i, |p| *a -= s.pair(p));
        Operator::Symmetric
    } else {
        let r = approx.approximate(cloud, i, f.p);
        *a -= r.grad / f.rho[i];
        if r.used != approx.scheme {
            Operator::Fallback
        } else {
            Operator::Corrected
        }
    }
}

/// The pressure operator a step applies (the same per-particle code as [`accelerate`],
/// the same choice per particle: `symmetric` as the step had it), on a test pressure
/// field `p` given at every particle, walls included, in place of the state's: per fluid
/// particle, the applied −∇p/ρ and the operator.
pub fn applied(
    f: &Fields<'_>,
    approx: &Approximation,
    symmetric: &[bool],
    p: &[f64],
) -> Vec<(Vector2<f64>, Operator)> {
    assert_eq!(p.len(), f.x.len());
    let test = Fields { p, ..*f };
    let packed: Vec<Particle> = (0..f.x.len())
        .map(|j| {
            let mut volume = f.volume[j];
            Particle::fluid(f.x[j], f.v[j], f.rho[j], p[j], f.mass[j], &mut volume)
        })
        .collect();
    let cloud = test.cloud();
    (0..f.n_fluid)
        .into_par_iter()
        .map(|i| {
            let mut a = Vector2::zeros();
            let op = one(&test, &packed, (approx, &cloud), (symmetric[i], i), &mut a);
            (a, op)
        })
        .collect()
}

/// A fluid particle's sums from the fused pair sweep (see [`super::pairs::Sweep::moments`])
/// that [`select`] reads: each only where it is used.
pub trait Sums: Sync {
    /// Particle i's symmetric pressure acceleration.
    fn p_sym(&self, i: usize) -> Vector2<f64>;
    /// Particle i's pressure moment sums, into `m`.
    fn moments_into(&self, i: usize, m: &mut PairMoments);
}

/// The sums held in arrays, one entry per fluid particle (symmetric acceleration,
/// moments).
impl Sums for (&[Vector2<f64>], &[PairMoments]) {
    #[inline(always)]
    fn p_sym(&self, i: usize) -> Vector2<f64> {
        self.0[i]
    }
    #[inline(always)]
    fn moments_into(&self, i: usize, m: &mut PairMoments) {
        *m = self.1[i];
    }
}

/// [`accelerate`] from the fused pair sweep's sums (see [`super::pairs::Sweep::moments`]):
/// `sums` particle i's symmetric acceleration and pressure moment sums. Where the
/// scheme would fall back, the particle is recomputed by [`accelerate`]'s own path (the
/// generic scheme code, which falls back). Same forces as [`accelerate`] to rounding
/// (tested: the engine's fused and split passes agree). fpm's and kgf's solves go a group
/// of `backend`'s lanes at a time, with the same results on every backend (tested).
pub fn select(
    f: &Fields<'_>,
    packed: &[Particle],
    approx: &Approximation,
    symmetric: &[bool],
    sums: &impl Sums,
    acc: &mut [Vector2<f64>],
    backend: Backend,
) -> usize {
    let nf = f.n_fluid;
    let one = Select {
        f,
        packed,
        approx,
        cloud: f.cloud(),
        sums,
        w0: approx.kernel.sigma(1.0, 2) * approx.kernel.shape(0.0, 2).0,
        // fpm and kgf solve their 3×3 systems in straight-line code (the same bits)
        straight: matches!(approx.scheme, Scheme::Fpm | Scheme::Kgf),
    };
    let arrays = (&mut acc[..nf], &symmetric[..nf]);
    // on the threads that summed each half's moments (see `halves`)
    crate::par::halves_reduce(
        nf,
        arrays,
        |first, (acc, symmetric)| {
            let one = &one;
            backend.run(Half {
                one,
                first,
                acc,
                symmetric,
            })
        },
        |a, b| a + b,
    )
}

/// [`select`]'s inputs.
struct Select<'a, S> {
    f: &'a Fields<'a>,
    packed: &'a [Particle],
    approx: &'a Approximation,
    cloud: Cloud<'a, 2>,
    sums: &'a S,
    /// W(0) for h = 1.
    w0: f64,
    /// fpm or kgf: the straight-line solve.
    straight: bool,
}

/// One half of [`select`]'s particles on a backend's lanes.
struct Half<'a, 'b, S> {
    one: &'a Select<'b, S>,
    first: usize,
    acc: &'a mut [Vector2<f64>],
    symmetric: &'a [bool],
}

impl<S: Sums> Pass for Half<'_, '_, S> {
    type Output = usize;

    #[inline(always)]
    fn run<I: Isa>(self, isa: I) -> usize {
        self.one.half(isa, self.first, self.acc, self.symmetric)
    }
}

impl<S: Sums> Select<'_, S> {
    /// The fluid particles `first..first + acc.len()`' pressure accelerations added to
    /// `acc`; returns their fallbacks. The straight-line solves a group of `isa`'s lanes
    /// at a time ([`PairMoments::gradient_fpm_kgf_group`]), the last fewer one at a time.
    #[inline(always)]
    fn half<I: Isa>(
        &self,
        isa: I,
        first: usize,
        acc: &mut [Vector2<f64>],
        symmetric: &[bool],
    ) -> usize {
        let mut fallbacks = 0;
        // particle `first + q`'s gradient (None: the scheme falls back) applied
        let mut apply = |acc: &mut [Vector2<f64>], q: usize, grad: Option<Vector2<f64>>| {
            let i = first + q;
            let (grad, fell_back) = match grad {
                Some(g) => (g, false),
                None => {
                    let r = self.approx.approximate(&self.cloud, i, self.f.p);
                    (r.grad, r.used != self.approx.scheme)
                }
            };
            acc[q] -= grad / self.f.rho[i];
            fallbacks += usize::from(fell_back);
        };
        let limit = self.approx.cond_limit;
        // the corrected particles waiting for a group: q, moments, h, W(0)/h², V, p
        // (one array per quantity, as the group's solve reads them)
        let mut qs = [0; 4];
        let mut ms = [PairMoments::default(); 4];
        let (mut hs, mut w0s, mut vs, mut ps) = ([0.0; 4], [0.0; 4], [0.0; 4], [0.0; 4]);
        let mut k = 0;
        for q in 0..acc.len() {
            let i = first + q;
            if symmetric[q] {
                acc[q] += self.sums.p_sym(i);
                continue;
            }
            let (h, vi, fi) = (self.f.h[i], self.packed[i].volume, self.f.p[i]);
            let w0h = self.w0 / (h * h);
            if self.straight {
                (qs[k], hs[k], w0s[k], vs[k], ps[k]) = (q, h, w0h, vi, fi);
                self.sums.moments_into(i, &mut ms[k]);
                k += 1;
                if k == I::WIDTH {
                    k = 0;
                    let inputs = [&hs[..], &w0s[..], &vs[..], &ps[..]];
                    let grads = PairMoments::gradient_fpm_kgf_group(isa, &ms, inputs, limit);
                    for (&q, g) in qs.iter().zip(grads).take(I::WIDTH) {
                        apply(acc, q, g);
                    }
                }
                continue;
            }
            let mut moments = PairMoments::default();
            self.sums.moments_into(i, &mut moments);
            let mo = moments.finish(h, w0h, vi, fi);
            let grad = self.approx.approximate_moments(&mo, fi).map(|r| r.grad);
            apply(acc, q, grad);
        }
        // the last fewer than a group one at a time
        for l in 0..k {
            let g = ms[l].gradient_fpm_kgf(hs[l], w0s[l], vs[l], ps[l], limit);
            apply(acc, qs[l], g);
        }
        fallbacks
    }
}

/// The symmetric SPH pressure term of particle i, pair by pair:
/// Σ_j m_j (p_i/ρ_i² + p_j/ρ_j²) ∇ᵢW_ij (= ∇p/ρ). Against a wall particle a negative
/// fluid pressure is taken as 0: a wall pushes, it never pulls fluid into itself (without
/// this, splash particles in tension were drawn through the wall in the dam break;
/// measured).
#[derive(Clone, Copy, Debug)]
pub struct Symmetric {
    pi: f64,
    pi_wall: f64,
}

/// The symmetric pressure's per-pair factor of ∇ᵢW_ij, p_i/ρ_i² + p_j/ρ_j², in lanes: a_i −=
/// m_j (factor) ∇ᵢW_ij, a_j += m_i (factor) ∇ᵢW_ij.
#[inline(always)]
pub fn symmetric_factor<L: Lane>(p_rho2_i: L, p_rho2_j: L) -> L {
    p_rho2_i + p_rho2_j
}

impl Symmetric {
    /// Set up for particle i.
    #[inline(always)]
    pub fn new(me: &Particle) -> Self {
        Symmetric {
            pi: me.p_rho2,
            pi_wall: me.p_rho2.max(0.0),
        }
    }

    /// For a fluid pair, the shared vector s = (p_i/ρ_i² + p_j/ρ_j²)∇ᵢW_ij:
    /// a_i −= m_j s and a_j += m_i s (the force is antisymmetric).
    #[inline(always)]
    pub fn shared(&self, p: &Pair) -> Vector2<f64> {
        p.gw * self.factor(p)
    }

    /// The factor of ∇ᵢW_ij in [`Self::shared`], p_i/ρ_i² + p_j/ρ_j².
    #[inline(always)]
    pub fn factor(&self, p: &Pair) -> f64 {
        self.factor_of(p.pj.p_rho2)
    }

    /// [`Self::factor`] from p_j/ρ_j².
    #[inline(always)]
    pub fn factor_of(&self, pj_rho2: f64) -> f64 {
        symmetric_factor(self.pi, pj_rho2)
    }

    /// The pair's term (to be subtracted from a_i).
    #[inline(always)]
    pub fn pair(&self, p: &Pair) -> Vector2<f64> {
        let own = if p.fluid { self.pi } else { self.pi_wall };
        p.gw * (p.pj.mass * (own + p.pj.p_rho2))
    }
}
