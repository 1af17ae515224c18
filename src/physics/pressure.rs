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
use crate::scheme::{Approximation, PairMoments, Scheme};
use nalgebra::Vector2;
use rayon::prelude::*;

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
            if approx.scheme == Scheme::Sph || symmetric[i] {
                let s = Symmetric::new(&packed[i]);
                for_pairs(f, packed, i, |p| *a -= s.pair(p));
                0
            } else {
                let r = approx.approximate(&cloud, i, f.p);
                *a -= r.grad / f.rho[i];
                usize::from(r.used != approx.scheme)
            }
        })
        .sum()
}

/// [`accelerate`] from the fused pair sweep's sums (see [`super::pairs::Sweep::moments`]):
/// `sums(i)` particle i's symmetric acceleration and pressure moment sums. Where the
/// scheme would fall back, the particle is recomputed by [`accelerate`]'s own path (the
/// generic scheme code, which falls back). Same forces as [`accelerate`] to rounding
/// (tested: the engine's fused and split passes agree). With `wide` (a CPU with AVX2:
/// asserted) fpm's and kgf's solves go four at a time, with the same results (tested).
pub fn select(
    f: &Fields<'_>,
    packed: &[Particle],
    approx: &Approximation,
    symmetric: &[bool],
    sums: &(impl Fn(usize) -> (Vector2<f64>, PairMoments) + Sync),
    acc: &mut [Vector2<f64>],
    wide: bool,
) -> usize {
    assert!(!wide || crate::simd::avx2(), "four at a time needs AVX2");
    let cloud = f.cloud();
    let w0 = approx.kernel.sigma(1.0, 2) * approx.kernel.shape(0.0, 2).0;
    let nf = f.n_fluid;
    // fpm and kgf solve their 3×3 systems in straight-line code (the same bits), four
    // particles at a time where the CPU has AVX2
    let straight = matches!(approx.scheme, Scheme::Fpm | Scheme::Kgf);
    let four = straight && wide;
    let arrays = (&mut acc[..nf], &symmetric[..nf]);
    // on the threads that summed each half's moments (see `halves`)
    crate::simulation::halves_reduce(
        nf,
        arrays,
        |first, (acc, symmetric)| {
            let mut fallbacks = 0;
            // particle `first + q`'s gradient (None: the scheme falls back) applied
            let mut apply = |acc: &mut [Vector2<f64>], q: usize, grad: Option<Vector2<f64>>| {
                let i = first + q;
                let (grad, fell_back) = match grad {
                    Some(g) => (g, false),
                    None => {
                        let r = approx.approximate(&cloud, i, f.p);
                        (r.grad, r.used != approx.scheme)
                    }
                };
                acc[q] -= grad / f.rho[i];
                fallbacks += usize::from(fell_back);
            };
            // the corrected particles waiting for a four: q, moments, h, W(0)/h², V, p
            let mut waiting = [(0, PairMoments::default(), 0.0, 0.0, 0.0, 0.0); 4];
            let mut k = 0;
            for q in 0..acc.len() {
                let i = first + q;
                let (p_sym, moments) = sums(i);
                if symmetric[q] {
                    acc[q] += p_sym;
                    continue;
                }
                let (h, vi, fi) = (f.h[i], packed[i].volume, f.p[i]);
                let w0h = w0 / (h * h);
                if four {
                    waiting[k] = (q, moments, h, w0h, vi, fi);
                    k += 1;
                    if k == 4 {
                        k = 0;
                        #[cfg(target_arch = "x86_64")]
                        {
                            let w = &waiting;
                            // SAFETY: `four` only where the CPU has AVX2 (asserted above)
                            let grads = unsafe {
                                PairMoments::gradient4_fpm_kgf(
                                    std::array::from_fn(|l| &w[l].1),
                                    std::array::from_fn(|l| w[l].2),
                                    std::array::from_fn(|l| w[l].3),
                                    std::array::from_fn(|l| w[l].4),
                                    std::array::from_fn(|l| w[l].5),
                                    approx.cond_limit,
                                )
                            };
                            for (w, g) in w.iter().zip(grads) {
                                apply(acc, w.0, g);
                            }
                        }
                    }
                    continue;
                }
                let grad = if straight {
                    moments.gradient_fpm_kgf(h, w0h, vi, fi, approx.cond_limit)
                } else {
                    let mo = moments.finish(h, w0h, vi, fi);
                    approx.approximate_moments(&mo, fi).map(|r| r.grad)
                };
                apply(acc, q, grad);
            }
            // the last fewer than four one at a time
            for &(q, moments, h, w0h, vi, fi) in &waiting[..k] {
                apply(
                    acc,
                    q,
                    moments.gradient_fpm_kgf(h, w0h, vi, fi, approx.cond_limit),
                );
            }
            fallbacks
        },
        |a, b| a + b,
    )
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
        self.pi + pj_rho2
    }

    /// The pair's term (to be subtracted from a_i).
    #[inline(always)]
    pub fn pair(&self, p: &Pair) -> Vector2<f64> {
        let own = if p.fluid { self.pi } else { self.pi_wall };
        p.gw * (p.pj.mass * (own + p.pj.p_rho2))
    }
}
