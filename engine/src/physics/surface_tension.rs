//! Surface tension by the continuum-surface-force model (Brackbill, Kothe & Zemach 1992;
//! in SPH Morris 2000), for a free surface (one fluid, nothing outside):
//!
//! ```text
//! f_i = −σ κ_i δ_i n̂_i           a_i += f_i / ρ_i   (inward for κ > 0)
//! n̂_i = −∇c_i / |∇c_i|           (outward unit normal, filtered over the band)
//! κ_i = ∇·n̂ at i                 (1/R > 0 for a convex drop)
//! δ_i = w |∇c_i| / L_i,  L_i = Σ_j V_j |∇c_j| K(t_ij)   (the smoothed delta)
//! ```
//!
//! - ∇c_i = Σ_j V_j ∇ᵢW_ij is the SPH colour gradient (see [`super::free_surface`]).
//! - Only the **surface band** is evaluated: free-surface particles and their neighbours
//!   with |∇c_i| h ≥ [`BAND`]; their normals are the colour gradient Shepard-filtered over
//!   the band once (W V weights), which removes the particle-scale ripple of the layout. The
//!   divergence of n̂ is computed *with the selected scheme* over band neighbours only
//!   (Morris 2000 likewise drops neighbours whose normal is unreliable): sph and dsph then
//!   see a truncated support, fpm and kgf fit a linear n̂ through what is there.
//! - ∇·n̂ at a band particle at depth d below the interface is the curvature of the
//!   parallel curve through it, κ_d = κ/(1 − dκ); each value is carried back to the
//!   interface, κ = κ_d/(1 + dκ_d), with d read from the particle's colour Σ_j V_j W_ij
//!   (see [`flat_surface_colour`]) and the inward offset of the neighbours the divergence
//!   is fitted over. The force and the reported curvature are the interface's
//!   (measured on ringed discs: +4.6% to +8% without this, within 1.0% with it).
//! - δ is the smoothed delta function, normalised where it is sampled. With particles
//!   on one side only, ∫|∇c| dn across a surface is not 1 (the colour only drops from 1
//!   to ≈ ½ inside the fluid), and how much it is depends on how densely the band's
//!   particles sample the surface along it: a surface just stretched by the flow carries
//!   fewer particles per unit length, each seeing fewer neighbours (∫ falls as 1/s² for
//!   a stretch s). So each band particle divides |∇c_i| by the measure it samples along
//!   the surface, L_i = Σ_j V_j |∇c_j| K(t_ij) over band neighbours j, with t_ij the
//!   offset along the surface (⟂ n̂_i) and K the 1D cubic spline of the scene's h; w
//!   ([`flat_window`]) makes δ integrate to exactly 1 across a flat lattice surface.
//!   Then Σ f_i V_i over a strip of surface is σκ per unit length, and the pressure jump
//!   across the surface is σκ, however the surface is sampled. With the flat lattice's
//!   |∇c|/S instead, the force did net work over each cycle of an oscillating drop (its
//!   particles rearrange with a lag behind the motion) and fed the mode as fast as
//!   viscosity damps it (measured; see the README).

use super::Fields;
use crate::kernel::Kernel;
use crate::lanes::{Isa, Lane, Pass};
use crate::linalg::{MAX_N, SmallMat};
use crate::neighbours::Lists;
use crate::par::Split;
use crate::scheme::{Approximation, Cloud, Moments, Tests};
use nalgebra::Vector2;

/// Band threshold on |∇c| h.
pub const BAND: f64 = 0.05;

/// |∇c| at each row of a flat free surface of a square lattice with spacing `dx` and
/// smoothing length `h`: row k at depth (k + ½)Δx, from the surface row down to where
/// the support no longer reaches the surface.
pub fn flat_surface_gradient(kernel: Kernel, h: f64, dx: f64) -> Vec<f64> {
    flat_rows(kernel, h, dx, |dxij, dyij| {
        let r = (dxij * dxij + dyij * dyij).sqrt();
        if r > 0.0 {
            kernel.dw_dr(r, h, 2) * dyij / r
        } else {
            0.0
        }
    })
    .into_iter()
    .map(|(_, gy)| gy.abs())
    .collect()
}

/// For each row k of a flat free surface of a square lattice (particle i at depth
/// (k + ½)Δx, below the surface at y = 0), `(depth, Σ_j term(x_i − x_j) Δx²)` over the
/// lattice's particles j, rows k = 0 to where the support no longer reaches the surface.
fn flat_rows(kernel: Kernel, h: f64, dx: f64, term: impl Fn(f64, f64) -> f64) -> Vec<(f64, f64)> {
    let reach = (kernel.support(h) / dx).ceil() as i64 + 1;
    (0..=reach)
        .map(|k| {
            // particle at (0, −(k+½)dx); neighbours at (a dx, −(b+½)dx), b ≥ 0
            let yi = -(k as f64 + 0.5) * dx;
            let mut sum = 0.0;
            for a in -reach..=reach {
                for b in 0..=(k + reach) {
                    let (dxij, dyij) = (-(a as f64) * dx, yi + (b as f64 + 0.5) * dx);
                    sum += term(dxij, dyij) * dx * dx;
                }
            }
            (-yi, sum)
        })
        .collect()
}

/// ∫|∇c| dn across a flat free surface of a square lattice with spacing `dx`, smoothing
/// length `h` and the given kernel: the rows at depths (k + ½)Δx each sample |∇c| once per
/// Δx of depth.
pub fn flat_surface_integral(kernel: Kernel, h: f64, dx: f64) -> f64 {
    flat_surface_gradient(kernel, h, dx).iter().sum::<f64>() * dx
}

/// The window along the surface over which a band particle samples the surface measure
/// (see [`sample`]): the 1D cubic spline with the scene's smoothing length
/// (support 2h either side).
#[inline]
fn along(t: f64, h: f64) -> f64 {
    along_scaled(Kernel::CubicSpline.sigma(h, 1), t, h)
}

/// [`along`] with its normalisation `sigma` (the 1D cubic spline's at h) given.
#[inline(always)]
fn along_scaled(sigma: f64, t: f64, h: f64) -> f64 {
    sigma * Kernel::CubicSpline.shape(t.abs() / h, 1).0
}

/// The window factor of the delta's normalisation on a flat lattice surface: a band
/// particle there samples the surface measure L = Σ_j V_j |∇c_j| K(t_ij) over the band
/// particles j within its support (K [`along`]; see [`sample`]), and this is
/// L / ∫|∇c| dn with the integral taken over the band's rows (those with |∇c| h ≥
/// [`BAND`]). It is the same for every row of the band to within 0.1% (the window
/// reaches all of it) and a little below 1 where the support cuts the window's tails.
/// Then δ_i = w |∇c_i| / L_i integrates to exactly 1 across the band of a flat lattice,
/// and to 1 wherever the surface is sampled more sparsely or densely along it.
pub fn flat_window(kernel: Kernel, h: f64, dx: f64) -> f64 {
    let g = flat_surface_gradient(kernel, h, dx);
    let support = kernel.support(h);
    let reach = (support / dx).ceil() as i64 + 1;
    let (mut sample, mut band) = (0.0, 0.0);
    for (b, gb) in g.iter().enumerate() {
        if gb * h < BAND {
            continue;
        }
        band += gb * dx;
        for a in -reach..=reach {
            let (t, d) = (a as f64 * dx, b as f64 * dx);
            if t * t + d * d < support * support {
                sample += dx * dx * gb * along(t, h);
            }
        }
    }
    sample / band
}

/// The colour Σ_j V_j W_ij that a particle sees at each row below a flat free surface of
/// a square lattice (spacing `dx`, smoothing length `h`): `(depth, colour)` with row k at
/// depth (k + ½)Δx below the surface, from the surface row (above the interface's ½)
/// to the bulk (≈ 1).
pub fn flat_surface_colour(kernel: Kernel, h: f64, dx: f64) -> Vec<(f64, f64)> {
    flat_rows(kernel, h, dx, |dxij, dyij| {
        kernel.w((dxij * dxij + dyij * dyij).sqrt(), h, 2)
    })
}

/// Depth below the surface of a particle with colour `c`, by linear interpolation in
/// [`flat_surface_colour`]'s table (extrapolated above the surface row, never below 0;
/// the deepest row's depth for bulk colours).
pub fn depth_of_colour(table: &[(f64, f64)], c: f64) -> f64 {
    let k = table
        .partition_point(|&(_, ck)| ck < c)
        .clamp(1, table.len() - 1);
    let ((d0, c0), (d1, c1)) = (table[k - 1], table[k]);
    if c >= table[table.len() - 1].1 {
        return table[table.len() - 1].0;
    }
    let d = if c1 > c0 {
        d0 + (d1 - d0) * (c - c0) / (c1 - c0)
    } else {
        d0
    };
    d.max(0.0)
}

/// The flat-lattice references the band uses, for one kernel, smoothing length and
/// spacing: the colour a particle sees at each depth ([`flat_surface_colour`]) and the
/// delta's window factor ([`flat_window`]). Built once per kernel, not at every
/// evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct Tables {
    /// The kernel they were built for.
    pub kernel: Kernel,
    /// [`flat_surface_colour`].
    pub colour: Vec<(f64, f64)>,
    /// [`flat_window`].
    pub window: f64,
}

impl Tables {
    /// The tables of `kernel` at smoothing length `h` and spacing `dx`.
    pub fn new(kernel: Kernel, h: f64, dx: f64) -> Tables {
        Tables {
            kernel,
            colour: flat_surface_colour(kernel, h, dx),
            window: flat_window(kernel, h, dx),
        }
    }
}

/// What the surface band is computed from: the fluid, the scheme, the colour gradients,
/// the band's candidates (free-surface particles and their fluid neighbours,
/// [`super::free_surface::near_surface`]) and the flat-lattice tables (built for
/// `f.kernel`, the band's smoothing length and the spacing).
pub struct Band<'a> {
    /// The particles.
    pub f: &'a Fields<'a>,
    /// The scheme and kernel of the divergence.
    pub approx: &'a Approximation,
    /// Colour gradients Σ_j V_j ∇ᵢW_ij of the fluid.
    pub grad_c: &'a [Vector2<f64>],
    /// The band's candidates.
    pub near: &'a [bool],
    /// [`Tables`].
    pub tables: &'a Tables,
    /// The lanes the band's passes run on (every backend gives the same bits).
    pub backend: crate::lanes::Backend,
}

/// The band's buffers, kept from one evaluation to the next (a step allocates none of
/// them anew).
#[derive(Clone, Debug, Default)]
pub struct Work {
    /// Each fluid slot's index among the members (`u32::MAX` outside the band).
    local: Vec<u32>,
    /// The members' slots, in slot order.
    members: Vec<usize>,
    /// The members' lists of band members within the support (local indices).
    lists: BandLists,
    /// The members' positions, volumes and smoothing lengths (the band's cloud).
    x: Vec<Vector2<f64>>,
    vol: Vec<f64>,
    h: Vec<f64>,
    /// The members' filtered outward normals.
    nx: Vec<f64>,
    ny: Vec<f64>,
    /// The members' sums for their depth ([`Depth`]).
    depth: Vec<Depth>,
    /// The members' |∇c|.
    gnorm: Vec<f64>,
}

/// The band members' neighbour lists: in two parts, each filled by one half of the
/// members (`mid` the first member of the second), a span per member in its part.
#[derive(Clone, Debug, Default)]
struct BandLists {
    parts: [Vec<u32>; 2],
    mid: usize,
    spans: Vec<[u32; 2]>,
}

impl Lists for BandLists {
    #[inline]
    fn of(&self, k: usize) -> &[u32] {
        let [a, b] = self.spans[k];
        &self.parts[usize::from(k >= self.mid)][a as usize..b as usize]
    }
}

/// A member's sums for its depth below the interface: its colour Σ_j V_j W_ij over every
/// neighbour, and over the band members among them Σ V_j W_ij and Σ (x_j − x_i) V_j W_ij
/// (where the divergence's neighbours sit).
#[derive(Clone, Copy, Debug, Default)]
struct Depth {
    colour: f64,
    band: f64,
    offset: Vector2<f64>,
}

/// What [`Band::lists`] writes for each member of its half: its span in its part of the
/// lists; its position, volume and smoothing length; its normal (x and y); its depth's
/// sums and its |∇c|.
type Outs<'a> = (
    &'a mut [[u32; 2]],
    (&'a mut [Vector2<f64>], &'a mut [f64], &'a mut [f64]),
    (&'a mut [f64], &'a mut [f64]),
    (&'a mut [Depth], &'a mut [f64]),
);

/// Fewer band members than this are computed on one thread.
const MIN_SPLIT: usize = 64;

impl Band<'_> {
    /// Compute κ on the surface band into `curvature` (one entry per fluid particle, NaN
    /// outside the band) and, if `sigma` is given, add σκ n̂ δ/ρ to `acc` (the module's
    /// documentation gives δ); returns the members whose divergence fell back to a
    /// simpler scheme. In two halves of the members side by side on the step's awake
    /// threads ([`crate::par::join_awake`]); each member's results depend on it
    /// alone, the same bits on any threads.
    ///
    /// Each member's neighbours are read once for the kernel values W_ij V_j that its
    /// colour, its depth's sums and its normal's filter share, and kept where they are
    /// band members within the support: the divergence and the surface measure read
    /// those. A neighbour beyond the support adds an exact zero to every one of these
    /// sums (every kernel is 0 there), so leaving it out changes no bit: the results are
    /// those of a pass per quantity over the whole lists (tested against one).
    pub fn curvature_and_force(
        &self,
        sigma: Option<f64>,
        acc: Option<&mut [Vector2<f64>]>,
        work: &mut Work,
        curvature: &mut Vec<f64>,
    ) -> usize {
        debug_assert_eq!(
            self.tables.kernel, self.f.kernel,
            "tables built for another kernel"
        );
        let nf = self.f.n_fluid;
        curvature.clear();
        curvature.resize(nf, f64::NAN);
        self.members(work);
        let n = work.members.len();
        if n == 0 {
            return 0;
        }
        let mid = if n >= MIN_SPLIT && rayon::current_num_threads() > 1 {
            n / 2
        } else {
            n
        };
        // the lists, the normals and the depths' sums: each member's own
        let Work {
            local,
            members,
            lists,
            x,
            vol,
            h,
            nx,
            ny,
            depth,
            gnorm,
        } = work;
        let (local, members) = (&local[..], &members[..]);
        lists.mid = mid;
        lists.spans.resize(n, [0; 2]);
        for v in [&mut *vol, &mut *h, &mut *nx, &mut *ny] {
            v.resize(n, 0.0);
        }
        x.resize(n, Vector2::zeros());
        depth.resize(n, Depth::default());
        gnorm.resize(n, 0.0);
        {
            let outs = (
                &mut lists.spans[..],
                (&mut x[..], &mut vol[..], &mut h[..]),
                (&mut nx[..], &mut ny[..]),
                (&mut depth[..], &mut gnorm[..]),
            );
            let [pa, pb] = &mut lists.parts;
            let fill =
                |first, part: &mut Vec<u32>, outs| self.lists(local, members, first, part, outs);
            if mid < n {
                let (a, b) = outs.split_at(mid);
                crate::par::join_awake(|| fill(0, pa, a), || fill(mid, pb, b));
            } else {
                fill(0, pa, outs);
            }
        }
        // the divergence, the curvature at the interface and the force
        let cloud = Cloud {
            x,
            volume: vol,
            h,
            neighbours: &*lists,
            interfaces: &[],
            space: self.f.space,
        };
        let normals = (&nx[..], &ny[..]);
        let ends = (0..mid, mid..n);
        let at = if mid < n { members[mid] } else { nf };
        let (ca, cb) = curvature.split_at_mut(at);
        // the force's σ and accelerations, split where the curvatures are
        let (fa, fb) = match (sigma, acc) {
            (Some(sigma), Some(acc)) => {
                let (aa, ab) = acc[..nf].split_at_mut(at);
                (Some((sigma, aa)), Some((sigma, ab)))
            }
            _ => (None, None),
        };
        let own = (&depth[..], &gnorm[..]);
        let run = |ks, first, c: &mut [f64], force: Option<(f64, &mut [Vector2<f64>])>| {
            self.curvatures(&cloud, members, normals, own, ks, first, c, force)
        };
        if mid < n {
            let (a, b) =
                crate::par::join_awake(|| run(ends.0, 0, ca, fa), || run(ends.1, at, cb, fb));
            a + b
        } else {
            run(ends.0, 0, ca, fa)
        }
    }

    /// The band: the candidates where the colour gradient defines a direction
    /// (|∇c| h ≥ [`BAND`]), into `work`'s local indices and members.
    fn members(&self, work: &mut Work) {
        let f = self.f;
        let nf = f.n_fluid;
        work.local.clear();
        work.local.resize(nf, u32::MAX);
        work.members.clear();
        for i in 0..nf {
            if self.near[i] && self.grad_c[i].norm() * f.h[i] >= BAND {
                work.local[i] = work.members.len() as u32;
                work.members.push(i);
            }
        }
    }

    /// Members `first..first + outs.len()`: each one's list of band members within the
    /// support into `part` (in the order of its list in `f`), its span in `part`, its
    /// position, volume and smoothing length, its outward normal (the colour gradient
    /// Shepard-filtered over the band once, W V weights: the raw gradient carries
    /// particle-scale ripples of the layout, and differentiating a rippled direction
    /// over h amplifies them into curvature noise) and its depth's sums.
    fn lists(
        &self,
        local: &[u32],
        members: &[usize],
        first: usize,
        part: &mut Vec<u32>,
        outs: Outs<'_>,
    ) {
        self.lists_with(local, members, first, part, outs)
    }

    /// [`Band::lists`]: per member, its candidates by [`Candidates`] on the band's lanes.
    #[inline(always)]
    fn lists_with(
        &self,
        local: &[u32],
        members: &[usize],
        first: usize,
        part: &mut Vec<u32>,
        (spans, (x, vol, h), (nx, ny), (depth, gnorm)): Outs<'_>,
    ) {
        let f = self.f;
        part.clear();
        for q in 0..spans.len() {
            let i = members[first + q];
            let (xi, hi) = (f.x[i], f.h[i]);
            let sigma = f.kernel.sigma(hi, 2);
            // beyond this every kernel value below is exactly 0 (the support's square
            // with a margin far above its rounding)
            let reach = f.kernel.support(hi).powi(2) * (1.0 + 1e-9);
            let start = part.len();
            // the colour Σ V W, the filter's Σ ∇c_j V W and Σ V W over the band (also
            // the depth's), and the depth's Σ (x_j − x_i) V W
            let list = f.neighbours.of(i);
            let [c, sx, sy, ww, ox, oy] = self.backend.run(Candidates {
                band: self,
                local,
                at: (xi, hi, sigma, reach),
                list,
                part,
            });
            let (colour, s, w, offset) = (c, Vector2::new(sx, sy), ww, Vector2::new(ox, oy));
            let d = Depth {
                colour,
                band: w,
                offset,
            };
            let at = |k: usize| u32::try_from(k).expect("a band list part holds < 2^32 entries");
            spans[q] = [at(start), at(part.len())];
            (x[q], vol[q], h[q]) = (xi, f.volume[i], hi);
            let g = s / w;
            (nx[q], ny[q]) = (-g.x / g.norm(), -g.y / g.norm());
            depth[q] = d;
            gnorm[q] = self.grad_c[i].norm();
        }
    }

    /// Members `ks` (their depths' sums and |∇c|): the divergence of the normals with
    /// the scheme over the band neighbours (`cloud`), carried to the interface as the
    /// curvature into `curv`
    /// (fluid slots from `first`), and with `force` = (σ, the accelerations from slot
    /// `first`) the force; returns the fallbacks.
    #[allow(clippy::too_many_arguments)]
    fn curvatures(
        &self,
        cloud: &Cloud<'_, 2>,
        members: &[usize],
        (nx, ny): (&[f64], &[f64]),
        (depth, gnorm): (&[Depth], &[f64]),
        ks: std::ops::Range<usize>,
        first: usize,
        curv: &mut [f64],
        mut force: Option<(f64, &mut [Vector2<f64>])>,
    ) -> usize {
        let f = self.f;
        let mut fallbacks = 0;
        for k in ks {
            let i = members[k];
            let fi = [nx[k], ny[k]];
            let (_, g, _, used) = self
                .approx
                .approximate_fields_by::<2, 2>(fi, |tests, matrix| {
                    let split = self.approx.split && !cloud.interfaces.is_empty();
                    if matrix && !split {
                        let (c, kernel, fields) = (cloud, f.kernel, [nx, ny]);
                        return self.backend.run(BandMoments {
                            c,
                            kernel,
                            tests,
                            i: k,
                            fields,
                        });
                    }
                    let split = self.approx.split;
                    crate::scheme::moments(cloud, f.kernel, split, tests, matrix, k, [nx, ny])
                });
            let kd = g[0].x + g[1].y;
            fallbacks += usize::from(used != self.approx.scheme);
            // ∇·n̂ at a band particle is the curvature of the parallel curve through it,
            // at depth d below the interface: κ_d = κ/(1 − dκ) for every smooth curve
            // (exact geometry, not a fit). Each value is carried to the interface,
            // κ = κ_d/(1 + dκ_d). d is the particle's depth, read from its colour
            // c_i = Σ_j V_j W_ij through the colour a particle sees at each depth below a
            // flat lattice surface ([`flat_surface_colour`]: the particle surface lies
            // half a spacing outside the outermost centres), plus how far inward the
            // divergence's neighbours sit: a fit of a linear n̂ over one-sided neighbours
            // returns the divergence at their (W V weighted) centroid, not at x_i.
            // Without this the deeper band layers report 1/(R − d) and bias the force
            // and the mean curvature upwards (measured on the square drop at h = 2Δx:
            // +10.5%; on ringed discs +4.6% to +8%, and +0.9% to +1.7% with the
            // particle's own depth only).
            let n = Vector2::new(nx[k], ny[k]);
            let dk = &depth[k];
            let inward = if dk.band > 0.0 {
                -(n.dot(&dk.offset) / dk.band)
            } else {
                0.0
            };
            let d = depth_of_colour(&self.tables.colour, dk.colour) + inward.max(0.0);
            // 1 + dκ_d > 0 for any curve whose radius exceeds the depth; clamp noise
            let kappa = kd / (1.0 + d * kd).max(0.25);
            curv[i - first] = kappa;
            // κ is not filtered again: once carried to the interface every band particle
            // estimates the same curvature, but a second Shepard filter (as on the
            // normals) also damps the curvature perturbation that drives capillary
            // waves. Measured with the filter: mode-2 period +5.1% (oscillating drop,
            // R/22.6), square-drop scatter 12%; without: +4.3%, scatter 22%.
            // The smoothed delta function, normalised where it is sampled. |∇c_i|/S is
            // the surface's delta only where the band's particles sample it as a flat
            // lattice does: where the surface has just been stretched fewer particles per
            // unit length carry it, where compressed more, and the particles rearrange
            // with a lag behind the motion, so the force does work over a cycle of a
            // drop's oscillation. Each band particle therefore divides by the measure it
            // samples along the surface, L_i = Σ_j V_j |∇c_j| K(t_ij) ([`sample`]), times
            // the flat lattice's [`flat_window`], and the force acts along the filtered
            // normal whose divergence is κ. Measured on the oscillating drop (kgf,
            // R/22.6): the surface-tension share of the mode-2 decay rate went from
            // −15.1 1/s (feeding the mode nearly as fast as viscosity damps it) to
            // +0.6 1/s.
            if let Some((sigma, acc)) = force.as_mut() {
                let js = cloud.neighbours.of(k).iter();
                let sample = sample(
                    f,
                    i,
                    n,
                    js.map(|&l| (members[l as usize], gnorm[l as usize])),
                );
                let delta = self.tables.window * gnorm[k] / sample;
                acc[i - first] += -n * (*sigma * delta * kappa / f.rho[i]);
            }
        }
        fallbacks
    }
}

/// [`crate::scheme::moments`] of member `i` of the band's cloud `c` with the moment
/// matrix for the two fields `fields` (no interface split), a group of the lanes' width
/// of neighbours at a time: every increment the scalar sum's operations in the lanes,
/// added neighbour by neighbour in order; a group's lanes past the list are the member
/// itself at zero volume and zero fields, whose increments are ±0 and change no sum. The
/// same bits as [`crate::scheme::moments`] (this module's tests compare them).
struct BandMoments<'a> {
    c: &'a Cloud<'a, 2>,
    kernel: Kernel,
    tests: Tests,
    i: usize,
    fields: [&'a [f64]; 2],
}

impl Pass for BandMoments<'_> {
    type Output = Moments<2>;

    #[inline(always)]
    fn run<I: Isa>(self, isa: I) -> Moments<2> {
        let BandMoments {
            c,
            kernel,
            tests,
            i,
            fields,
        } = self;
        let n = c.x.len();
        assert!(c.volume.len() == n && fields[0].len() == n && fields[1].len() == n);
        let (xi, h) = (c.x[i], c.h[i]);
        let inv_h = 1.0 / h;
        let sigma = kernel.sigma(h, 2);
        let gradient = tests == Tests::Gradient;
        let (xx, xy, ih) = (isa.splat(xi.x), isa.splat(xi.y), isa.splat(inv_h));
        let (sg, nsg, zero) = (isa.splat(sigma), isa.splat(-sigma), isa.splat(0.0));
        let mut acc = [isa.four(&[0.0; 4]); 4];
        let width = I::WIDTH;
        let none = [std::ptr::null_mut(); 4];
        for js in c.neighbours.of(i).chunks(width) {
            // a lane past the list is the member itself, at zero volume and fields
            let (mut xs, mut ys) = ([xi.x; 4], [xi.y; 4]);
            let (mut vol, mut f0, mut f1) = ([0.0; 4], [0.0; 4], [0.0; 4]);
            for (l, &j) in js.iter().enumerate() {
                let j = j as usize;
                let xj = c.x[j];
                (xs[l], ys[l], vol[l]) = (xj[0], xj[1], c.volume[j]);
                (f0[l], f1[l]) = (fields[0][j], fields[1][j]);
            }
            // ξ = (x_j − x_i)/h as (x_j − x_i)·(1/h), q = |ξ|
            let [ex, ey] = c
                .space
                .separation([isa.load(&xs, width), isa.load(&ys, width)], [xx, xy]);
            let (ex, ey) = (ex * ih, ey * ih);
            let q = (ex * ex + ey * ey).sqrt();
            let (fq, dq) = kernel.shape_lanes(q, 2);
            let vol = isa.load(&vol, width);
            let wv = sg * fq * vol;
            let sv = if gradient {
                // 1/q, 0 where q = 0
                let inv_q = (q.splat(1.0) / q).where_positive(q);
                nsg * dq * vol * inv_q
            } else {
                wv
            };
            let (tx, ty) = (ex * sv, ey * sv);
            // the field values less the shift 0
            let (f0, f1) = (isa.load(&f0, width) - zero, isa.load(&f1, width) - zero);
            // m00, the row, the column, the lower block (a, b) = t_a ξ_b, then b0 and bg
            // of each field, added neighbour by neighbour (no j sums: none)
            let z = [zero; 4];
            // SAFETY: no j's sums (pairs = 0): `none` is never read
            unsafe {
                isa.add_four(&mut acc[0], [wv, ex * wv, ey * wv, tx], z, &none, 0);
                isa.add_four(&mut acc[1], [ty, tx * ex, ty * ex, tx * ey], z, &none, 0);
                isa.add_four(
                    &mut acc[2],
                    [ty * ey, f0 * wv, f1 * wv, tx * f0],
                    z,
                    &none,
                    0,
                );
                isa.add_four(&mut acc[3], [ty * f0, tx * f1, ty * f1, zero], z, &none, 0);
            }
        }
        let mut s = [[0.0; 4]; 4];
        for (o, a) in s.iter_mut().zip(acc) {
            isa.four_sums(a, o);
        }
        let [
            [m00, rx, ry, cx],
            [cy, l00, l10, l01],
            [l11, b00, b10, g0x],
            [g0y, g1x, g1y, _],
        ] = s;
        let mut m = SmallMat::zeros(3);
        m.a[0][0] = m00;
        (m.a[0][1], m.a[0][2]) = (rx, ry);
        (m.a[1][0], m.a[2][0]) = (cx, cy);
        (m.a[1][1], m.a[2][1], m.a[1][2], m.a[2][2]) = (l00, l10, l01, l11);
        let mut b = [[0.0; MAX_N]; 2];
        b[0][..3].copy_from_slice(&[b00, g0x, g0y]);
        b[1][..3].copy_from_slice(&[b10, g1x, g1y]);
        Moments { m, b, h }
    }
}

/// Is r² not beyond the reach (the plain loop's test: a NaN is not beyond it)?
#[inline(always)]
fn not_beyond(r2: f64, reach: f64) -> bool {
    r2.partial_cmp(&reach) != Some(std::cmp::Ordering::Greater)
}

/// [`Band::lists_with`]'s candidates of one member (at `xi`, smoothing length `hi`, the
/// kernel's σ(hi) and the squared reach: `at`), a group of the lanes' width at a time:
/// each candidate's W_ij V_j added to the sums (colour, the filter's Σ ∇c V W in x and
/// y, Σ V W over the band, the offset's x and y, in that order) and the band members
/// within reach appended to `part` in the list's order. A candidate beyond reach or
/// outside the band adds an exact +0 (its lanes kept as zeros), which changes no sum; a
/// group's lanes past the list are the member itself at zero volume, outside the band.
/// The same bits on every backend (this module's tests compare them with the passes
/// they were fused from).
struct Candidates<'a, 'b> {
    band: &'a Band<'b>,
    local: &'a [u32],
    at: (Vector2<f64>, f64, f64, f64),
    list: &'a [u32],
    part: &'a mut Vec<u32>,
}

impl Pass for Candidates<'_, '_> {
    type Output = [f64; 6];

    #[inline(always)]
    fn run<I: Isa>(self, isa: I) -> [f64; 6] {
        let Candidates {
            band,
            local,
            at: (xi, hi, sigma, reach),
            list,
            part,
        } = self;
        let f = band.f;
        let (nf, n) = (f.n_fluid, f.x.len());
        assert!(f.volume.len() == n && local.len() == nf && band.grad_c.len() >= nf);
        let (xx, xy) = (isa.splat(xi.x), isa.splat(xi.y));
        let (sg, h, zero) = (isa.splat(sigma), isa.splat(hi), isa.splat(0.0));
        let (mut acc0, mut acc1) = (isa.four(&[0.0; 4]), isa.four(&[0.0; 4]));
        let width = I::WIDTH;
        let none = [std::ptr::null_mut(); 4];
        for js in list.chunks(width) {
            let (mut xs, mut ys, mut vol) = ([xi.x; 4], [xi.y; 4], [0.0; 4]);
            let (mut cx, mut cy, mut locals) = ([0.0; 4], [0.0; 4], [0u32; 4]);
            let mut member = 0u32;
            for (l, &j) in js.iter().enumerate() {
                let j = j as usize;
                let xj = f.x[j];
                (xs[l], ys[l], vol[l]) = (xj.x, xj.y, f.volume[j]);
                if j < nf && local[j] != u32::MAX {
                    member |= 1 << l;
                    (cx[l], cy[l], locals[l]) = (band.grad_c[j].x, band.grad_c[j].y, local[j]);
                }
            }
            // r = x_i − x_j, |r|², W V = σ f(|r|/h) V
            let [rx, ry] = f
                .space
                .separation([xx, xy], [isa.load(&xs, width), isa.load(&ys, width)]);
            let r2 = rx * rx + ry * ry;
            let fq = f.kernel.shape_lanes(r2.sqrt() / h, 2).0;
            let wk = sg * fq * isa.load(&vol, width);
            // within reach (as the plain loop's test: not beyond it)
            let r2s = isa.lanes(r2);
            let within = (0..width).fold(0, |m, l| m | u32::from(not_beyond(r2s[l], reach)) << l);
            let wk = isa.keep(wk, within);
            let wb = isa.keep(wk, member);
            let (cx, cy) = (isa.load(&cx, width), isa.load(&cy, width));
            // SAFETY: no j's sums (pairs = 0): `none` is never read
            unsafe {
                isa.add_four(&mut acc0, [wk, cx * wb, cy * wb, wb], [zero; 4], &none, 0);
                isa.add_four(
                    &mut acc1,
                    [-rx * wb, -ry * wb, zero, zero],
                    [zero; 4],
                    &none,
                    0,
                );
            }
            // the band members within reach, kept in order
            isa.push_kept(part, &locals, within & member);
        }
        let (mut a, mut b) = ([0.0; 4], [0.0; 4]);
        isa.four_sums(acc0, &mut a);
        isa.four_sums(acc1, &mut b);
        [a[0], a[1], a[2], a[3], b[0], b[1]]
    }
}

/// The surface measure band member i (outward normal `n`) samples,
/// Σ_j V_j |∇c_j| K(t_ij) over the band members `js` within its support, in their order,
/// t_ij = (x_j − x_i)·t̂_i along the surface (t̂ ⟂ n̂) and K the window [`along`]; `js`
/// (each with its |∇c_j|) includes the member itself, so it is never 0.
fn sample(
    f: &Fields<'_>,
    i: usize,
    n: Vector2<f64>,
    js: impl Iterator<Item = (usize, f64)>,
) -> f64 {
    let tangent = Vector2::new(-n.y, n.x);
    let (h, support) = (f.h[i], f.kernel.support(f.h[i]));
    let s1 = Kernel::CubicSpline.sigma(h, 1);
    let mut sum = 0.0;
    for (j, grad_c) in js {
        let d = f.space.separation_of(f.x[j], f.x[i]);
        if d.norm_squared() < support * support {
            sum += f.volume[j] * grad_c * along_scaled(s1, d.dot(&tangent), h);
        }
    }
    sum
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbours::Neighbours;
    use crate::scheme::Scheme;

    /// The band as it was computed before its passes were fused: a pass per quantity
    /// over every member's whole list (allocating its lists), which the fused passes
    /// must reproduce bit for bit.
    mod reference {
        use super::super::*;
        use crate::neighbours::Neighbours;
        use rayon::prelude::*;

        /// Compute κ on the surface band and, if `sigma` is given, add σκ n̂ δ/ρ to `acc`
        /// (the module's documentation gives δ). `tables` must be built for `f.kernel`, the
        /// band's smoothing length and the spacing.
        pub(super) fn curvature_and_force(
            f: &Fields<'_>,
            approx: &Approximation,
            grad_c: &[Vector2<f64>],
            surface: &[bool],
            tables: &Tables,
            sigma: Option<f64>,
            acc: Option<&mut [Vector2<f64>]>,
        ) -> (Vec<f64>, usize) {
            debug_assert_eq!(tables.kernel, f.kernel, "tables built for another kernel");
            let nf = f.n_fluid;
            // band membership: free-surface particles and their fluid neighbours, where the
            // colour gradient is large enough to define a direction
            let (local, members) = band_members(f, grad_c, surface);
            let mut curvature = vec![f64::NAN; nf];
            if members.is_empty() {
                return (curvature, 0);
            }
            // the band as its own cloud, with neighbour lists restricted to band members
            let lists: Vec<Vec<u32>> = members
                .par_iter()
                .map(|&i| {
                    f.neighbours
                        .of(i)
                        .iter()
                        .filter_map(|&j| {
                            let j = j as usize;
                            (j < nf && local[j] != u32::MAX).then(|| local[j])
                        })
                        .collect()
                })
                .collect();
            let nb = Neighbours::from_lists(lists);
            let x: Vec<Vector2<f64>> = members.iter().map(|&i| f.x[i]).collect();
            let vol: Vec<f64> = members.iter().map(|&i| f.volume[i]).collect();
            let h: Vec<f64> = members.iter().map(|&i| f.h[i]).collect();
            // outward normals from the colour gradient, Shepard-filtered over the band once
            // (W V weights): the raw gradient carries particle-scale ripples of the layout, and
            // differentiating a rippled direction over h amplifies them into curvature noise
            let smooth = shepard(f, &members, &local, Vector2::zeros(), |j| grad_c[j]);
            let nx: Vec<f64> = smooth.iter().map(|g| -g.x / g.norm()).collect();
            let ny: Vec<f64> = smooth.iter().map(|g| -g.y / g.norm()).collect();
            let cloud = Cloud {
                x: &x,
                volume: &vol,
                h: &h,
                neighbours: &nb,
                interfaces: &[],
                space: f.space,
            };
            let res: Vec<(f64, bool)> = (0..members.len())
                .into_par_iter()
                .map(|k| {
                    let (_, g, _, used) = approx.approximate_fields(&cloud, k, [&nx, &ny]);
                    (g[0].x + g[1].y, used != approx.scheme)
                })
                .collect();
            // ∇·n̂ at a band particle is the curvature of the parallel curve through it, at
            // depth d below the interface: κ_d = κ/(1 − dκ) for every smooth curve (exact
            // geometry, not a fit). Each value is carried to the interface, κ = κ_d/(1 + dκ_d).
            // d is the particle's depth, read from its colour c_i = Σ_j V_j W_ij through the
            // colour a particle sees at each depth below a flat lattice surface
            // ([`flat_surface_colour`]: the particle surface lies half a spacing outside the
            // outermost centres), plus how far inward the divergence's neighbours sit: a fit of
            // a linear n̂ over one-sided neighbours returns the divergence at their (W V
            // weighted) centroid, not at x_i. Without this the deeper band layers report
            // 1/(R − d) and bias the force and the mean curvature upwards (measured on the
            // square drop at h = 2Δx: +10.5%; on ringed discs +4.6% to +8%, and +0.9% to +1.7%
            // with the particle's own depth only).
            let depth = band_depth(f, &members, &local, &nx, &ny, &tables.colour);
            let mut fallbacks = 0;
            for (k, &i) in members.iter().enumerate() {
                let kd = res[k].0;
                // 1 + dκ_d > 0 for any curve whose radius exceeds the depth; clamp noise
                curvature[i] = kd / (1.0 + depth[k] * kd).max(0.25);
                fallbacks += usize::from(res[k].1);
            }
            // κ is not filtered again: once carried to the interface every band particle
            // estimates the same curvature, but a second Shepard filter (as on the normals)
            // also damps the curvature perturbation that drives capillary waves. Measured with
            // the filter: mode-2 period +5.1% (oscillating drop, R/22.6), square-drop scatter
            // 12%; without: +4.3%, scatter 22%.
            // The smoothed delta function, normalised where it is sampled. |∇c_i|/S is the
            // surface's delta only where the band's particles sample it as a flat lattice does:
            // where the surface has just been stretched fewer particles per unit length carry
            // it, where compressed more, and the particles rearrange with a lag behind the
            // motion, so the force does work over a cycle of a drop's oscillation. Each band
            // particle therefore divides by the measure it samples along the surface,
            // L_i = Σ_j V_j |∇c_j| K(t_ij) ([`surface_sample`]), times the flat lattice's
            // [`flat_window`], and the force acts along the filtered normal whose divergence is
            // κ. Measured on the oscillating drop (kgf, R/22.6): the surface-tension share of the
            // mode-2 decay rate went from −15.1 1/s (feeding the mode nearly as fast as viscosity
            // damps it) to +0.6 1/s.
            if let (Some(sigma), Some(acc)) = (sigma, acc) {
                let window = tables.window;
                let sample = surface_sample(f, &members, &local, grad_c, &nx, &ny);
                for (k, &i) in members.iter().enumerate() {
                    let inward = -Vector2::new(nx[k], ny[k]);
                    let delta = window * grad_c[i].norm() / sample[k];
                    acc[i] += inward * (sigma * delta * curvature[i] / f.rho[i]);
                }
            }
            (curvature, fallbacks)
        }

        /// The band: free-surface particles and their fluid neighbours where the colour
        /// gradient defines a direction (|∇c| h ≥ [`BAND`]); each fluid slot's index among the
        /// members (`u32::MAX` outside), and the members' slots.
        fn band_members(
            f: &Fields<'_>,
            grad_c: &[Vector2<f64>],
            surface: &[bool],
        ) -> (Vec<u32>, Vec<usize>) {
            let nf = f.n_fluid;
            let in_band = crate::physics::free_surface::near_surface(f, surface);
            let mut local = vec![u32::MAX; nf];
            let mut members = Vec::new();
            for i in 0..nf {
                if in_band[i] && grad_c[i].norm() * f.h[i] >= BAND {
                    local[i] = members.len() as u32;
                    members.push(i);
                }
            }
            (local, members)
        }

        /// Each band member's depth below the interface: read from its colour Σ_j V_j W_ij
        /// through the flat lattice's `table`, plus how far inward (along −n̂) the band
        /// neighbours its divergence is fitted over sit (see [`curvature_and_force`]).
        fn band_depth(
            f: &Fields<'_>,
            members: &[usize],
            local: &[u32],
            nx: &[f64],
            ny: &[f64],
            table: &[(f64, f64)],
        ) -> Vec<f64> {
            let nf = f.n_fluid;
            (0..members.len())
                .into_par_iter()
                .map(|k| {
                    let i = members[k];
                    let n = Vector2::new(nx[k], ny[k]);
                    let (mut c, mut cw, mut xw) = (0.0, 0.0, Vector2::zeros());
                    for &j in f.neighbours.of(i) {
                        let j = j as usize;
                        let w = f
                            .kernel
                            .w(f.space.separation_of(f.x[i], f.x[j]).norm(), f.h[i], 2)
                            * f.volume[j];
                        c += w;
                        if j < nf && local[j] != u32::MAX {
                            cw += w;
                            xw += f.space.separation_of(f.x[j], f.x[i]) * w;
                        }
                    }
                    let inward = if cw > 0.0 { -(n.dot(&xw) / cw) } else { 0.0 };
                    depth_of_colour(table, c) + inward.max(0.0)
                })
                .collect()
        }

        /// The surface measure each band member samples, Σ_j V_j |∇c_j| K(t_ij) over the band
        /// members j within its support, t_ij = (x_j − x_i)·t̂_i along the surface (t̂ ⟂ n̂) and
        /// K the window [`along`]; it includes the member itself, so it is never 0.
        fn surface_sample(
            f: &Fields<'_>,
            members: &[usize],
            local: &[u32],
            grad_c: &[Vector2<f64>],
            nx: &[f64],
            ny: &[f64],
        ) -> Vec<f64> {
            let nf = f.n_fluid;
            members
                .par_iter()
                .enumerate()
                .map(|(k, &i)| {
                    let tangent = Vector2::new(-ny[k], nx[k]);
                    let (h, support) = (f.h[i], f.kernel.support(f.h[i]));
                    let mut sum = 0.0;
                    for &j in f.neighbours.of(i) {
                        let j = j as usize;
                        if j < nf && local[j] != u32::MAX {
                            let d = f.space.separation_of(f.x[j], f.x[i]);
                            if d.norm_squared() < support * support {
                                sum += f.volume[j] * grad_c[j].norm() * along(d.dot(&tangent), h);
                            }
                        }
                    }
                    sum
                })
                .collect()
        }

        /// One Shepard filter over the band: Σ_j v_j W_ij V_j / Σ_j W_ij V_j over band neighbours.
        fn shepard<T>(
            f: &Fields<'_>,
            members: &[usize],
            local: &[u32],
            zero: T,
            value: impl Fn(usize) -> T + Sync,
        ) -> Vec<T>
        where
            T: Copy
                + Send
                + Sync
                + std::ops::Add<Output = T>
                + std::ops::Mul<f64, Output = T>
                + std::ops::Div<f64, Output = T>,
        {
            let nf = f.n_fluid;
            members
                .par_iter()
                .map(|&i| {
                    let (mut s, mut w) = (zero, 0.0);
                    for &j in f.neighbours.of(i) {
                        let j = j as usize;
                        if j < nf && local[j] != u32::MAX {
                            let wk =
                                f.kernel
                                    .w(f.space.separation_of(f.x[i], f.x[j]).norm(), f.h[i], 2)
                                    * f.volume[j];
                            s = s + value(j) * wk;
                            w += wk;
                        }
                    }
                    s / w
                })
                .collect()
        }
    }

    /// Concentric rings at R − (k + ½)Δx (Δx = 1), each evenly filled at a spacing ≈ Δx
    /// and staggered from the next: what the relaxed drop's surface layers look like.
    fn ringed_disc(r_dx: f64) -> Vec<Vector2<f64>> {
        let mut x = Vec::new();
        let mut r = r_dx - 0.5;
        while r > 0.3 {
            let m = ((2.0 * std::f64::consts::PI * r).round() as usize).max(1);
            let stagger = 0.5 * (r as i64 % 2) as f64;
            for q in 0..m {
                let t = 2.0 * std::f64::consts::PI * (q as f64 + stagger) / m as f64;
                x.push(Vector2::new(r * t.cos(), r * t.sin()));
            }
            r -= 1.0;
        }
        x
    }

    /// Unit-volume particles at rest (ρ = 1, p = 0, smoothing length h): the arrays a
    /// [`Fields`] over their positions borrows.
    struct Rest {
        v: Vec<Vector2<f64>>,
        one: Vec<f64>,
        zero: Vec<f64>,
        h: Vec<f64>,
        nb: Neighbours,
        kernel: Kernel,
    }

    impl Rest {
        fn new(x: &[Vector2<f64>], kernel: Kernel, h: f64) -> Rest {
            let np = x.len();
            Rest {
                v: vec![Vector2::zeros(); np],
                one: vec![1.0; np],
                zero: vec![0.0; np],
                h: vec![h; np],
                nb: Neighbours::search(x, &vec![kernel.support(h); np]),
                kernel,
            }
        }

        fn fields<'a>(&'a self, x: &'a [Vector2<f64>]) -> Fields<'a> {
            Fields {
                x,
                v: &self.v,
                rho: &self.one,
                p: &self.zero,
                mass: &self.one,
                volume: &self.one,
                h: &self.h,
                n_fluid: x.len(),
                neighbours: &self.nb,
                kernel: self.kernel,
                backend: crate::lanes::Backend::best(),
                space: crate::space::Space::OPEN,
            }
        }
    }

    /// The colour gradients and free-surface flags of `f`.
    fn surface_of(f: &Fields<'_>) -> (Vec<Vector2<f64>>, Vec<bool>) {
        let np = f.n_fluid;
        let (mut gc, mut dr, mut sf) = (vec![Vector2::zeros(); np], vec![0.0; np], vec![false; np]);
        super::super::free_surface::detect(f, &mut gc, &mut dr, &mut sf);
        (gc, sf)
    }

    /// Particles at rest at `x` (Δx = 1, ρ = 1, smoothing length `h`): the band's
    /// curvature, the free-surface flags and, with `sigma`, the CSF acceleration.
    fn at_rest(
        x: &[Vector2<f64>],
        kernel: Kernel,
        h: f64,
        scheme: Scheme,
        sigma: Option<f64>,
    ) -> (Vec<f64>, Vec<bool>, Vec<Vector2<f64>>) {
        let rest = Rest::new(x, kernel, h);
        let f = rest.fields(x);
        let (gc, sf) = surface_of(&f);
        let mut acc = vec![Vector2::zeros(); x.len()];
        let approx = Approximation::new(scheme, kernel);
        let tables = Tables::new(kernel, h, 1.0);
        let near = super::super::free_surface::near_surface(&f, &sf);
        let band = Band {
            f: &f,
            approx: &approx,
            grad_c: &gc,
            near: &near,
            tables: &tables,
            backend: f.backend,
        };
        let mut curvature = Vec::new();
        band.curvature_and_force(sigma, Some(&mut acc), &mut Work::default(), &mut curvature);
        (curvature, sf, acc)
    }

    #[test]
    fn the_fused_band_is_the_same_bits_as_a_pass_per_quantity() {
        // the band's curvature, force and fallbacks against the passes they were fused
        // from (one per quantity over every member's whole list), bit for bit: on a
        // ringed disc and on a jittered square of particles (a surface of every
        // orientation and spacing), with each scheme and kernel, on one thread and on
        // two (the members in halves), with one workspace reused across all of them
        let mut rng = crate::rng::SplitMix64::new(7);
        let mut square = Vec::new();
        for a in 0..30 {
            for b in 0..30 {
                let jitter = Vector2::new(rng.uniform(-0.15, 0.15), rng.uniform(-0.15, 0.15));
                square.push(Vector2::new(a as f64, b as f64) + jitter);
            }
        }
        let mut work = Work::default();
        let mut curvature = Vec::new();
        let mut compared = 0;
        // both paths where the CPU has AVX2 (the four-at-a-time one then)
        let avx2 =
            crate::testing::require_lanes("the_fused_band_is_the_same_bits_as_a_pass_per_quantity");
        for (x, h) in [(ringed_disc(22.6), 2.0), (square, 1.3)] {
            let volumes: Vec<f64> = x.iter().map(|_| rng.uniform(0.9, 1.1)).collect();
            for scheme in Scheme::ALL {
                for kernel in Kernel::ALL {
                    let rest = Rest::new(&x, kernel, h);
                    // volumes of ±10% (with equal ones, products with a volume of 1 would
                    // hide the order of the operations)
                    let f = Fields {
                        volume: &volumes,
                        ..rest.fields(&x)
                    };
                    let (gc, sf) = surface_of(&f);
                    let approx = Approximation::new(scheme, kernel);
                    let tables = Tables::new(kernel, h, 1.0);
                    let mut acc0 = vec![Vector2::new(0.5, -0.25); x.len()];
                    let (curv0, fb0) = reference::curvature_and_force(
                        &f,
                        &approx,
                        &gc,
                        &sf,
                        &tables,
                        Some(0.7),
                        Some(&mut acc0),
                    );
                    let near = super::super::free_surface::near_surface(&f, &sf);
                    let paths = if avx2 {
                        vec![crate::lanes::Backend::Plain, crate::lanes::Backend::best()]
                    } else {
                        vec![crate::lanes::Backend::Plain]
                    };
                    let runs = [1, 2]
                        .into_iter()
                        .flat_map(|t| paths.iter().map(move |&b| (t, b)));
                    for (threads, backend) in runs {
                        let pool = rayon::ThreadPoolBuilder::new()
                            .num_threads(threads)
                            .build()
                            .unwrap();
                        let mut acc = vec![Vector2::new(0.5, -0.25); x.len()];
                        let band = Band {
                            f: &f,
                            approx: &approx,
                            grad_c: &gc,
                            near: &near,
                            tables: &tables,
                            backend,
                        };
                        let fb = pool.install(|| {
                            band.curvature_and_force(
                                Some(0.7),
                                Some(&mut acc),
                                &mut work,
                                &mut curvature,
                            )
                        });
                        let at = format!("{scheme} {kernel} h = {h}, {threads} threads, {backend}");
                        assert_eq!(fb, fb0, "{at}: fallbacks");
                        let bits = |v: &[f64]| v.iter().map(|a| a.to_bits()).collect::<Vec<_>>();
                        assert_eq!(bits(&curvature), bits(&curv0), "{at}: curvature");
                        let flat = |v: &[Vector2<f64>]| {
                            v.iter().flat_map(|a| [a.x, a.y]).collect::<Vec<_>>()
                        };
                        assert_eq!(bits(&flat(&acc)), bits(&flat(&acc0)), "{at}: force");
                        compared += curvature.iter().filter(|k| k.is_finite()).count();
                    }
                }
            }
        }
        // every case had a band
        assert!(
            compared > 2 * 4 * Scheme::ALL.len() * Kernel::ALL.len() * 100,
            "{compared}"
        );
    }

    /// Mean and relative scatter of κ R over the free-surface particles of a ringed disc
    /// of radius R = `r_dx` Δx.
    fn disc_curvature(scheme: Scheme, kernel: Kernel, h_dx: f64, r_dx: f64) -> (f64, f64) {
        let x = ringed_disc(r_dx);
        let np = x.len();
        let (curvature, sf, _) = at_rest(&x, kernel, h_dx, scheme, None);
        let k: Vec<f64> = (0..np)
            .filter(|&i| sf[i])
            .map(|i| curvature[i] * r_dx)
            .collect();
        let mean = k.iter().sum::<f64>() / k.len() as f64;
        let sd = (k.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / k.len() as f64).sqrt();
        (mean, sd / mean)
    }

    #[test]
    fn curvature_of_a_ringed_disc_is_the_interface_curvature() {
        // Particles on concentric rings at R − (k + ½)Δx: the interface is the circle R,
        // so the surface particles' κR must be 1. ∇·n̂ alone gives the curvature of the
        // parallel circles the band particles sit on, 1/(R − d): measured +4.6% to +8%
        // (R/Δx = 22.6, h = 1.3Δx and 2Δx) before the depth correction, and +0.1% to
        // +1.0% after it. The tolerance is the issue's 2% for the square drop's mean
        // surface curvature, the same quantity; the uncorrected curvature fails it.
        // Scatter below 1% on this smooth surface (5% for the cubic spline, whose 2h
        // support sees about two rings).
        for (scheme, kernel, h, r, scatter) in [
            (Scheme::Kgf, Kernel::QuinticSpline, 2.0, 22.6, 0.01),
            (Scheme::Kgf, Kernel::QuinticSpline, 1.3, 22.6, 0.01),
            (Scheme::Fpm, Kernel::QuinticSpline, 2.0, 22.6, 0.01),
            (Scheme::Kgf, Kernel::QuinticSpline, 2.0, 45.0, 0.01),
            (Scheme::Kgf, Kernel::CubicSpline, 1.3, 22.6, 0.06),
        ] {
            let (m, sc) = disc_curvature(scheme, kernel, h, r);
            assert!(
                (m - 1.0).abs() < 0.02,
                "{scheme} {kernel} h = {h}Δx, R = {r}Δx: κR = {m}"
            );
            assert!(
                sc < scatter,
                "{scheme} {kernel} h = {h}Δx, R = {r}Δx: scatter {sc}"
            );
        }
    }

    #[test]
    fn csf_force_on_a_ringed_disc_is_the_laplace_jump() {
        // With κ carried to the interface and the delta normalised where it is sampled,
        // the CSF force across the band must hold the Laplace jump: Δp = ∫ f_r dr = σ/R,
        // summed as each particle's radial force spread over its ring. Measured within
        // 0.2% (kgf, quintic, h = 1.3Δx and 2Δx, R = 22.6Δx and 45Δx; 1.1% with the
        // delta |∇c|/S of the flat lattice); the tolerance 2% is under the
        // issue's 5% for the square drop's interior pressure, which this balance sets.
        for (h, r) in [(2.0, 22.6), (1.3, 22.6), (2.0, 45.0)] {
            let kernel = Kernel::QuinticSpline;
            let x = ringed_disc(r);
            let np = x.len();
            let (_, _, acc) = at_rest(&x, kernel, h, Scheme::Kgf, Some(1.0));
            let vol = vec![1.0; np];
            let dp: f64 = (0..np)
                .map(|i| {
                    -acc[i].dot(&x[i].normalize()) * vol[i]
                        / (2.0 * std::f64::consts::PI * x[i].norm())
                })
                .sum();
            assert!(
                (dp * r - 1.0).abs() < 0.02,
                "h = {h}Δx, R = {r}Δx: Δp R/σ = {}",
                dp * r
            );
        }
    }

    #[test]
    fn the_delta_integrates_to_one_across_a_surface_stretched_or_compressed_along_it() {
        // A flat free surface whose lattice is stretched (or compressed) along the
        // surface by a factor s, the particles' volumes unchanged: what a drop's surface
        // looks like where it has just been stretched and the layer below has not yet
        // risen. The smoothed delta of the force must integrate across the surface per
        // unit length to what it does on the unstretched lattice (so that the force per
        // unit length is σκ however the surface is sampled). |∇c|/S alone gives 1/s² of
        // it (fewer particles per length, each seeing fewer neighbours); the normalised
        // delta |∇c| L_flat/(L_i S) must give 1. Measured: within 0.5% for s = 0.85 to
        // 1.25 (the 1D window's sum over the stretched lattice is not exactly 1/s); 1.5%
        // tolerance, against the 36–60% by which |∇c|/S is off here. (On the unstretched
        // lattice both integrate to 0.98–0.99, not 1: the band leaves out the rows where
        // |∇c| h < BAND.)
        for kernel in [Kernel::QuinticSpline, Kernel::CubicSpline] {
            for h in [1.3, 2.0] {
                let window = flat_window(kernel, h, 1.0);
                let big_s = flat_surface_integral(kernel, h, 1.0);
                let mut unstretched = None;
                for stretch in [1.0, 0.85, 1.25] {
                    let mut x = Vec::new();
                    for a in -40i32..=40 {
                        for b in 0..14 {
                            x.push(Vector2::new(a as f64 * stretch, -(b as f64 + 0.5)));
                        }
                    }
                    let rest = Rest::new(&x, kernel, h);
                    let f = rest.fields(&x);
                    let (grad_c, _) = surface_of(&f);
                    // the band: |∇c| h ≥ BAND
                    let mut local = vec![u32::MAX; x.len()];
                    let mut members = Vec::new();
                    for (i, g) in grad_c.iter().enumerate() {
                        if g.norm() * h >= BAND {
                            local[i] = members.len() as u32;
                            members.push(i);
                        }
                    }
                    // the members' surface measure along the flat surface (n̂ = +y), over
                    // the band members in each one's list
                    let band = |j: &u32| local[*j as usize] != u32::MAX;
                    let sample: Vec<f64> = members
                        .iter()
                        .map(|&i| {
                            let js = f.neighbours.of(i).iter().filter(|j| band(j));
                            let js = js.map(|&j| (j as usize, grad_c[j as usize].norm()));
                            sample(&f, i, Vector2::y(), js)
                        })
                        .collect();
                    // the column at the centre, top surface only (the strip's bottom is a
                    // surface too): Σ_b V δ_b per length `stretch` of surface
                    let (mut normalised, mut plain) = (0.0, 0.0);
                    for (k, &i) in members.iter().enumerate() {
                        if x[i].x.abs() < 1e-9 && x[i].y > -7.0 {
                            normalised += window * grad_c[i].norm() / sample[k] / stretch;
                            plain += grad_c[i].norm() / big_s / stretch;
                        }
                    }
                    let at = format!("{kernel}, h = {h}Δx, stretch {stretch}");
                    let (n1, p1) = *unstretched.get_or_insert((normalised, plain));
                    assert!(
                        (normalised / n1 - 1.0).abs() < 0.015,
                        "{at}: {normalised}/{n1}"
                    );
                    // and without the normalisation it is off by about 1/s²
                    if stretch != 1.0 {
                        let off = plain / p1 * stretch * stretch - 1.0;
                        assert!(off.abs() < 0.1, "{at}: {plain}/{p1}");
                    }
                }
            }
        }
    }

    #[test]
    fn colour_depth_table_inverts() {
        for k in [Kernel::CubicSpline, Kernel::QuinticSpline] {
            let t = flat_surface_colour(k, 1.3, 1.0);
            // the surface row's colour summed here over the lattice's half-plane (unit
            // spacing, V = 1: the rows at 0, 1, 2, … spacings below it): measured 0.7632
            // (cubic) and 0.7151 (quintic), more than the ½ of the interface itself, the
            // surface row being half a spacing inside; only the sum's order differs (1e-12).
            // The bulk row sees the whole lattice: Σ W ≈ 1 to the lattice's error.
            let lattice = |rows: std::ops::Range<i32>| -> f64 {
                let mut c = 0.0;
                for a in -8i32..=8 {
                    for b in rows.clone() {
                        c += k.w(((a * a + b * b) as f64).sqrt(), 1.3, 2);
                    }
                }
                c
            };
            let (surface, bulk) = (lattice(0..9), lattice(-8..9));
            assert!(
                (t[0].1 - surface).abs() < 1e-12,
                "{k}: {:?} vs {surface}",
                t[0]
            );
            assert!(surface > 0.7 && surface < 0.77, "{k}: {surface}");
            let last = t[t.len() - 1].1;
            assert!((last - bulk).abs() < 1e-12, "{k}: {last} vs {bulk}");
            assert!(
                (bulk - 1.0).abs() < 1e-4,
                "{k}: the lattice sums W to {bulk}"
            );
            assert!(t.windows(2).all(|w| w[1].1 >= w[0].1 - 1e-12));
            // every row maps back to its own depth
            for &(d, c) in &t[..t.len() - 1] {
                if t.iter().filter(|r| r.1 == c).count() == 1 {
                    assert!((depth_of_colour(&t, c) - d).abs() < 1e-9, "{k}: {d}");
                }
            }
            assert_eq!(depth_of_colour(&t, 0.0), 0.0);
        }
    }

    #[test]
    fn flat_surface_integral_is_order_one_half_and_kernel_independent_in_the_limit() {
        // S = Σ_rows |∂c/∂y| Δx, summed here from the kernel's gradient over the
        // half-plane lattice (unit spacing): only the sums' order differs (1e-12). The
        // colour falls from ≈1 to ≈½ across the sampled side, so S is ½ to within each
        // kernel's lattice error. Measured at h = 1.3Δx: 0.5053 (cubic), 0.5003 (quintic),
        // 0.4992 (Gaussian), 0.4870 (Wendland C2); at h = 2Δx all within 8.2e-4 of ½.
        // The bounds sit just outside the worst of each (0.013 and 8.2e-4).
        for k in Kernel::ALL {
            let by_hand = |h: f64| -> f64 {
                let mut s = 0.0;
                for row in 0..12i32 {
                    let mut gy = 0.0;
                    for a in -12i32..=12 {
                        for b in 0..24i32 {
                            let (dx, dy) = (-a as f64, (b - row) as f64);
                            let r = (dx * dx + dy * dy).sqrt();
                            if r > 0.0 {
                                gy += k.dw_dr(r, h, 2) * dy / r;
                            }
                        }
                    }
                    s += gy.abs();
                }
                s
            };
            let s13 = flat_surface_integral(k, 1.3, 1.0);
            let s20 = flat_surface_integral(k, 2.0, 1.0);
            assert!((s13 - by_hand(1.3)).abs() < 1e-12, "{k}: {s13}");
            assert!((s20 - by_hand(2.0)).abs() < 1e-12, "{k}: {s20}");
            assert!((s13 - 0.5).abs() < 0.015, "{k}: S = {s13}");
            assert!((s20 - 0.5).abs() < 1e-3, "{k}: S(h=2Δx) = {s20}");
            // scale-free: Δx and h scaled together leave S unchanged
            let s = flat_surface_integral(k, 1.3e-3, 1e-3);
            assert!((s - s13).abs() < 1e-9 * s13.max(1.0) + 1e-12);
        }
    }
}
