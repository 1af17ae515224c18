use super::*;
use crate::neighbours::Neighbours;
use crate::rng::SplitMix64;
use nalgebra::Vector2;

/// A jittered square patch of n×n particles with spacing dx, free on every side.
fn patch(n: usize, dx: f64, jitter: f64, seed: u64) -> Vec<Vector2<f64>> {
    let mut rng = SplitMix64::new(seed);
    let mut x = Vec::with_capacity(n * n);
    for a in 0..n {
        for b in 0..n {
            let jx = rng.uniform(-jitter, jitter) * dx;
            let jy = rng.uniform(-jitter, jitter) * dx;
            x.push(Vector2::new(
                (a as f64 + 0.5) * dx + jx,
                (b as f64 + 0.5) * dx + jy,
            ));
        }
    }
    x
}

struct Setup<const D: usize> {
    x: Vec<SVector<f64, D>>,
    v: Vec<f64>,
    h: Vec<f64>,
    nb: Neighbours,
}

impl<const D: usize> Setup<D> {
    fn new(x: Vec<SVector<f64, D>>, vol: f64, h: f64, kernel: Kernel) -> Self {
        let n = x.len();
        let r = vec![kernel.support(h); n];
        let nb = Neighbours::search(&x, &r);
        Setup {
            x,
            v: vec![vol; n],
            h: vec![h; n],
            nb,
        }
    }
    fn cloud<'a>(&'a self, interfaces: &'a [Interface<D>]) -> Cloud<'a, D> {
        Cloud {
            x: &self.x,
            volume: &self.v,
            h: &self.h,
            neighbours: &self.nb,
            interfaces,
            space: crate::space::Space::OPEN,
        }
    }
}

#[test]
fn corrected_schemes_reproduce_linear_fields_on_a_free_jittered_patch_2d() {
    // Exact reproduction means rounding only: sums of O(30) terms of O(1) in a
    // well-conditioned (cond ≤ 1e3) system, so 1e-10 absolute on O(1) data is ~1e5 ε
    // of margin but 1e8 below the error sph makes.
    let dx = 0.05;
    for kernel in Kernel::ALL {
        let s = Setup::new(patch(20, dx, 0.3, 11), dx * dx, 1.3 * dx, kernel);
        let c = s.cloud(&[]);
        let f: Vec<f64> = s.x.iter().map(|p| 0.7 + 2.0 * p.x - 3.0 * p.y).collect();
        for scheme in [Scheme::Fpm, Scheme::Kgf] {
            let a = Approximation::new(scheme, kernel);
            for (i, r) in a.approximate_all(&c, &f).iter().enumerate() {
                assert_eq!(r.used, scheme, "{scheme} {kernel}: particle {i} fell back");
                assert!(
                    (r.value - f[i]).abs() < 1e-10,
                    "{scheme} {kernel} value at {i}: {}",
                    r.value - f[i]
                );
                assert!(
                    (r.grad - Vector2::new(2.0, -3.0)).norm() < 1e-10,
                    "{scheme} {kernel} grad at {i}: {:?}",
                    r.grad
                );
                let cons = a.consistency(&c, &Probe::of(&c), i);
                assert!(cons.max_error() < 1e-10, "{scheme} {kernel}: {cons:?}");
                assert!(
                    cons.cond < 1e3,
                    "{scheme} {kernel}: cond {} at {i}",
                    cons.cond
                );
            }
        }
        // sph: badly wrong at the free edges (half support: value ≈ ½f, gradient ~ f/h)
        let a = Approximation::new(Scheme::Sph, kernel);
        let worst = a
            .approximate_all(&c, &f)
            .iter()
            .enumerate()
            .map(|(i, r)| (r.value - f[i]).abs())
            .fold(0.0, f64::max);
        assert!(worst > 0.2, "{kernel}: sph edge error only {worst}");
    }
}

#[test]
fn dsph_is_zeroth_order_exact_and_sph_is_only_in_the_interior() {
    let dx = 0.05;
    let kernel = Kernel::CubicSpline;
    let s = Setup::new(patch(16, dx, 0.0, 0), dx * dx, 1.3 * dx, kernel);
    let c = s.cloud(&[]);
    let one = vec![1.0; s.x.len()];
    let d = Approximation::new(Scheme::Dsph, kernel);
    for i in 0..s.x.len() {
        let r = d.approximate(&c, i, &one);
        assert!((r.value - 1.0).abs() < 1e-13);
        assert!(r.grad.norm() < 1e-12);
    }
    // sph on a regular lattice in the interior: Σ W V = 1 up to the lattice sum error of
    // the cubic spline at h = 1.3Δx (measured ≈ 3e-3; 1e-2 would flag a wrong α).
    let sp = Approximation::new(Scheme::Sph, kernel);
    let centre = 8 * 16 + 8;
    let r = sp.approximate(&c, centre, &one);
    assert!((r.value - 1.0).abs() < 1e-2, "{}", r.value);
    assert!(r.grad.norm() < 1e-10, "lattice symmetry");
}

#[test]
fn one_dimensional_reproduction_with_split() {
    // 30 uneven particles on [0, 1], a jump at 0.5; fpm and kgf with split reproduce the
    // piecewise-linear field on each side exactly.
    let mut rng = SplitMix64::new(5);
    let n = 30;
    let x: Vec<SVector<f64, 1>> = (0..n)
        .map(|k| SVector::from([(k as f64 + 0.5 + rng.uniform(-0.3, 0.3)) / n as f64]))
        .collect();
    let iface = [Interface::through(
        SVector::from([0.5]),
        SVector::from([1.0]),
    )];
    for kernel in Kernel::ALL {
        let s = Setup::new(x.clone(), 1.0 / n as f64, 1.2 / n as f64, kernel);
        let c = s.cloud(&iface);
        let f: Vec<f64> =
            s.x.iter()
                .map(|p| if p.x < 0.5 { p.x } else { 2.0 * p.x + 1.0 })
                .collect();
        for scheme in [Scheme::Fpm, Scheme::Kgf] {
            let a = Approximation::new(scheme, kernel);
            for i in 0..n {
                let r = a.approximate(&c, i, &f);
                let slope = if s.x[i].x < 0.5 { 1.0 } else { 2.0 };
                assert!(
                    (r.value - f[i]).abs() < 1e-10 && (r.grad.x - slope).abs() < 1e-10,
                    "{scheme} {kernel} at x={}: {r:?}",
                    s.x[i].x
                );
            }
            // without the split the jump leaks in
            let r = a.with_split(false).approximate(&c, n / 2, &f);
            assert!((r.value - f[n / 2]).abs() > 1e-3);
        }
    }
}

#[test]
fn degenerate_stencils_fall_back_without_nan() {
    let kernel = Kernel::CubicSpline;
    // (a) an isolated particle beside a patch; (b) all particles on one line in 2D
    let mut x = patch(6, 0.1, 0.0, 0);
    x.push(Vector2::new(5.0, 5.0));
    let s = Setup::new(x, 0.01, 0.13, kernel);
    let c = s.cloud(&[]);
    let f: Vec<f64> = s.x.iter().map(|p| 1.0 + p.x).collect();
    let iso = s.x.len() - 1;
    for scheme in [Scheme::Fpm, Scheme::Kgf, Scheme::Dsph] {
        let r = Approximation::new(scheme, kernel).approximate(&c, iso, &f);
        assert_eq!(r.used, Scheme::Sph, "{scheme}: isolated particle");
        assert!(r.value.is_finite() && r.grad.norm().is_finite());
        let k = Approximation::new(scheme, kernel).consistency(&c, &Probe::of(&c), iso);
        assert_eq!(k.used, Scheme::Sph);
        assert!(k.max_error().is_finite());
    }
    let line: Vec<Vector2<f64>> = (0..20).map(|k| Vector2::new(k as f64 * 0.1, 0.3)).collect();
    let s = Setup::new(line, 0.01, 0.13, kernel);
    let c = s.cloud(&[]);
    let f: Vec<f64> = s.x.iter().map(|p| 1.0 + p.x).collect();
    for scheme in [Scheme::Fpm, Scheme::Kgf] {
        for i in 0..20 {
            let r = Approximation::new(scheme, kernel).approximate(&c, i, &f);
            // the 3×3 matrix is singular (no y-extent): dsph also fails (its y
            // normaliser is 0), so sph is used, and the values stay bounded
            assert_eq!(r.used, Scheme::Sph, "{scheme} at {i}");
            assert!(r.value.abs() < 10.0 && r.grad.norm() < 1e3);
        }
    }
}

#[test]
fn near_degenerate_stencils_are_judged_by_a_scale_free_condition_number() {
    // The same almost-collinear stencil at two length scales 1e6 apart gives the same
    // condition number, and crosses the limit at the same flattening.
    let kernel = Kernel::WendlandC2;
    for scale in [1e-3, 1e3] {
        for (eps, falls) in [(0.3, false), (1e-5, true)] {
            let mut x = Vec::new();
            for a in 0..7 {
                for b in 0..3 {
                    x.push(Vector2::new(a as f64 * scale, b as f64 * eps * scale));
                }
            }
            let s = Setup::new(x, scale * scale * eps, 1.5 * scale, kernel);
            let c = s.cloud(&[]);
            let k = Approximation::new(Scheme::Fpm, kernel).consistency(&c, &Probe::of(&c), 10);
            assert_eq!(
                k.used != Scheme::Fpm,
                falls,
                "scale {scale} eps {eps}: {k:?}"
            );
        }
    }
}

#[test]
fn names_round_trip() {
    for s in Scheme::ALL {
        assert_eq!(Scheme::from_name(s.name()), Some(s));
    }
    assert_eq!(Scheme::from_name("fmp"), None);
}

#[test]
fn pair_moments_from_both_ends_equal_the_gathered_moments() {
    // The engine's pair sweep sums each pair once and adds it to both particles
    // (PairMoments); the 1D study, the consistency probe and the fallback gather per
    // particle (moments). Same sums in another order: they agree to rounding (1e-13
    // relative to the largest entry, sums of ~30 O(1) terms), and a sign or volume
    // slip would be O(1). Variable volumes and a field with a linear and a quadratic
    // part, so every entry and both volumes matter.
    let dx = 0.05;
    let mut rng = SplitMix64::new(5);
    for kernel in Kernel::ALL {
        let mut s = Setup::new(patch(14, dx, 0.3, 3), dx * dx, 1.3 * dx, kernel);
        for v in s.v.iter_mut() {
            *v *= rng.uniform(0.8, 1.2);
        }
        let fld: Vec<f64> =
            s.x.iter()
                .map(|p| 3.0 + p.x - 2.0 * p.y + p.x * p.y)
                .collect();
        let c = s.cloud(&[]);
        let n = s.x.len();
        let h = s.h[0];
        let sigma = kernel.sigma(h, 2);
        let w0 = sigma * kernel.shape(0.0, 2).0;
        for tests in [Tests::Gradient, Tests::Position] {
            let mut pm = vec![PairMoments::default(); n];
            for i in 0..n {
                for &j in s.nb.of(i) {
                    let j = j as usize;
                    if j <= i {
                        continue;
                    }
                    let xi = (s.x[j] - s.x[i]) / h;
                    let q = xi.norm();
                    let (f, df) = kernel.shape(q, 2);
                    let w = sigma * f;
                    let t = match tests {
                        Tests::Gradient => -sigma * df / q,
                        Tests::Position => w,
                    };
                    let (a, b) = pm.split_at_mut(j);
                    a[i].pair_both(&mut b[0], xi, w, t, fld[i], fld[j], s.v[i], s.v[j]);
                }
            }
            for i in 0..n {
                let want = moments::<2, 1>(&c, kernel, false, tests, true, i, [&fld]);
                let got = pm[i].finish(h, w0, s.v[i], fld[i]);
                let scale = (0..3)
                    .flat_map(|r| (0..3).map(move |k| (r, k)))
                    .map(|(r, k)| want.m.a[r][k].abs())
                    .chain(want.b[0][..3].iter().map(|b| b.abs()))
                    .fold(0.0, f64::max);
                for r in 0..3 {
                    for k in 0..3 {
                        let d = (got.m.a[r][k] - want.m.a[r][k]).abs();
                        assert!(d <= 1e-13 * scale, "{kernel:?} {tests:?} i={i} M[{r}][{k}]");
                    }
                    let d = (got.b[0][r] - want.b[0][r]).abs();
                    assert!(d <= 1e-13 * scale, "{kernel:?} {tests:?} i={i} b[{r}]");
                }
            }
        }
    }
}

#[test]
fn straight_line_3x3_solve_gives_the_general_solves_bits() {
    // The engine's fpm/kgf pressure solve (PairMoments::gradient_fpm_kgf) must give
    // what the general path (finish, approximate_moments: SmallMat's inverse, condition
    // and product) gives, bit for bit, and fall back where it falls back: moment sums
    // of well-posed stencils (a dominant diagonal), of ill-conditioned ones (nearly
    // dependent rows, condition above the limit), singular ones (det = 0) and
    // non-finite ones.
    let mut rng = SplitMix64::new(7);
    // solved per kind of sums
    let mut solved = [0; 4];
    // each case's inputs and its straight-line result per scheme's condition limit
    let mut cases = Vec::new();
    for case in 0..4000 {
        let mut a: [f64; 11] = std::array::from_fn(|_| rng.uniform(-1.0, 1.0));
        match case % 4 {
            // m00, low0, low2 dominant
            0 => {
                a[0] += 3.0;
                a[6] += 2.0;
                a[8] += 2.0;
            }
            // the third row (col.y, low1, low2) nearly the second (col.x, low0, low1)
            // times 1 + 1e-9: cond far above 1e6
            1 => {
                let e = 1.0 + 1e-9;
                (a[5], a[7]) = (a[4] * e, a[6] * e);
                a[8] = a[7] * e;
            }
            // exactly singular: col and low rows proportional
            2 => {
                (a[4], a[6], a[7]) = (0.0, 1.0, 2.0);
                (a[5], a[8]) = (0.0, 4.0);
            }
            _ => a[rng.next_u64() as usize % 11] = f64::INFINITY,
        }
        let m = PairMoments::from_array(a);
        let (h, w0, vi, fi) = (
            rng.uniform(0.5, 2.0),
            rng.uniform(0.0, 1.0),
            rng.uniform(0.1, 1.0),
            rng.uniform(-1e3, 1e3),
        );
        for scheme in [Scheme::Fpm, Scheme::Kgf] {
            let approx = Approximation::new(scheme, Kernel::CubicSpline);
            let general = approx
                .approximate_moments(&m.finish(h, w0, vi, fi), fi)
                .map(|r| (r.grad.x.to_bits(), r.grad.y.to_bits()));
            let straight = m
                .gradient_fpm_kgf(h, w0, vi, fi, approx.cond_limit)
                .map(|g| (g.x.to_bits(), g.y.to_bits()));
            assert_eq!(straight, general, "case {case} {scheme:?}: {a:?}");
            solved[case % 4] += usize::from(general.is_some());
            cases.push((case % 4, m, [h, w0, vi, fi], approx.cond_limit, straight));
        }
    }
    // the same solve a group of lanes at a time on every backend, lane by lane: in groups
    // of mixed kinds (lanes it accepts beside lanes it refuses), then in groups of one
    // kind
    /// A case's kind, sums, inputs, condition limit and the scalar path's result.
    type Case = (usize, PairMoments, [f64; 4], f64, Option<(u64, u64)>);
    struct Group<'a>(&'a [Case]);
    impl crate::lanes::Pass for Group<'_> {
        type Output = Vec<Option<(u64, u64)>>;
        fn run<I: crate::lanes::Isa>(self, isa: I) -> Self::Output {
            let mut out = Vec::new();
            for g in self.0.chunks_exact(I::WIDTH) {
                let inputs: [Vec<f64>; 4] =
                    std::array::from_fn(|k| g.iter().map(|c| c.2[k]).collect());
                let m: Vec<PairMoments> = g.iter().map(|c| c.1).collect();
                // one condition limit per call, as the engine's: fpm's and kgf's are equal
                assert!(g.iter().all(|c| c.3 == g[0].3));
                let inputs = [
                    &inputs[0][..],
                    &inputs[1][..],
                    &inputs[2][..],
                    &inputs[3][..],
                ];
                let r = PairMoments::gradient_fpm_kgf_group(isa, &m, inputs, g[0].3);
                out.extend(
                    r.iter()
                        .take(I::WIDTH)
                        .map(|g| g.map(|g| (g.x.to_bits(), g.y.to_bits()))),
                );
            }
            out
        }
    }
    let mut by_kind = cases.clone();
    by_kind.sort_by_key(|c| c.0);
    let wide =
        crate::testing::require_lanes("straight_line_3x3_solve_gives_the_general_solves_bits");
    let best = crate::lanes::Backend::best();
    for backend in [crate::lanes::Backend::Plain, best] {
        if backend == best && !wide {
            continue;
        }
        for group in [&cases, &by_kind] {
            let got = backend.run(Group(group));
            assert_eq!(got.len(), group.len());
            for (c, g) in group.iter().zip(got) {
                assert_eq!(g, c.4, "{backend}: kind {} {:?}", c.0, c.1);
            }
        }
    }
    // each kind took the path it was built for (of 2,000 each): the dominant sums all
    // solve, the nearly dependent and the singular ones none (the condition test, the
    // zero determinant), the non-finite ones only where the infinity is in the
    // right-hand side (3 of the 11 sums: 572 here) and not in the matrix
    assert_eq!(solved[..3], [2000, 0, 0], "{solved:?}");
    assert!((400..800).contains(&solved[3]), "{solved:?}");
}

#[test]
fn consistency_is_what_the_scheme_makes_of_real_test_fields() {
    // The consistency errors against sums formed here by brute force from the kernel
    // (W, ∇W over every particle within the support, no neighbour lists): sph's ⟨1⟩ =
    // Σ W V and, for the linear field x − x_i, Σ (x_j − x_i) W V and Σ (x_j − x_i) ⊗ ∇W V;
    // dsph's value normalised by Σ W V and its gradient Σ (f_j − f_i) ∇W V by the diagonal
    // of Σ (x_j − x_i) ⊗ ∇W V. Rounding only (sums of ~30 terms of O(1): 1e-12). fpm and kgf
    // on the same jittered patch: rounding where they solve, a linear field being exact.
    // A right-hand side summed with another weight than the matrix (W·V·(1 + 1e-3) in
    // the value row, say) moves every one of these by its size; feeding the matrix's own
    // columns, as a check once did, would not see it.
    let dx = 0.05;
    let kernel = Kernel::QuinticSpline;
    let h = 1.2 * dx;
    let s = Setup::new(patch(12, dx, 0.25, 5), dx * dx, h, kernel);
    let c = s.cloud(&[]);
    let probe = Probe::of(&c);
    let n = s.x.len();
    for i in [0, n / 2 + 6, n - 1] {
        let (mut m0, mut g) = (0.0, nalgebra::Matrix2::<f64>::zeros());
        let mut grad1 = Vector2::zeros();
        let mut first = Vector2::zeros();
        for j in 0..n {
            let d = s.x[j] - s.x[i];
            let (w, gw) = kernel.w_grad(-d, h);
            m0 += w * s.v[j];
            grad1 += gw * s.v[j];
            g += d * gw.transpose() * s.v[j];
            first += d * w * s.v[j];
        }
        let sph = Approximation::new(Scheme::Sph, kernel).consistency(&c, &probe, i);
        let want_zeroth = (m0 - 1.0)
            .abs()
            .max((h * grad1.x).abs())
            .max((h * grad1.y).abs());
        // the linear field x − x_i: ⟨x_β − x_iβ⟩ = Σ (x_j − x_i)_β W V, its gradient
        // ⟨∂_α (x_β − x_iβ)⟩ = Σ (x_j − x_i)_β ∂_α W V (the probe's fields are measured
        // the cloud's middle, which the linear field's value and gradient do not depend on)
        let dv = first;
        let gr = g.transpose();
        let want_value = dv.x.abs().max(dv.y.abs()) / h;
        let want_grad = (gr - nalgebra::Matrix2::identity()).abs().max();
        assert!(
            (sph.zeroth - want_zeroth).abs() < 1e-12,
            "{sph:?} {want_zeroth}"
        );
        assert!(
            (sph.first_value - want_value).abs() < 1e-12,
            "{sph:?} {want_value}"
        );
        assert!(
            (sph.first_grad - want_grad).abs() < 1e-12,
            "{sph:?} {want_grad}"
        );
        // sph is not consistent on a free, jittered patch: the check must say so
        assert!(sph.zeroth > 1e-3 && sph.first_grad > 1e-3, "{sph:?}");
        // dsph: ⟨1⟩ = 1 exactly (Σ W V / Σ W V), ⟨∂_α x_β⟩ = Σ x_jβ ∂_α W V / G_αα
        let dsph = Approximation::new(Scheme::Dsph, kernel).consistency(&c, &probe, i);
        // Σ (x_jβ − x_iβ) ∂_α W V / Σ (x_j − x_i)_α ∂_α W V, entry (α, β)
        let norm = nalgebra::Matrix2::from_fn(|a, b| g[(b, a)] / g[(a, a)]);
        let want = (norm - nalgebra::Matrix2::identity()).abs().max();
        assert!(dsph.zeroth < 1e-12, "{dsph:?}");
        // ⟨ξ_β⟩ − ξ_iβ = Σ (x_j − x_i)_β W V / Σ W V
        let want_value = (first / m0).abs().max() / h;
        assert!(
            (dsph.first_value - want_value).abs() < 1e-12,
            "{dsph:?} {want_value}"
        );
        if i == 0 {
            assert!(
                want_value > 1e-3,
                "a free corner's value error: {want_value}"
            );
        }
        assert!((dsph.first_grad - want).abs() < 1e-12, "{dsph:?} {want}");
        for scheme in [Scheme::Fpm, Scheme::Kgf] {
            let k = Approximation::new(scheme, kernel).consistency(&c, &probe, i);
            assert_eq!(k.used, scheme);
            // a corner's condition number is the worst (≈ 1e2 here): 1e-12 is ~5,000 ε
            assert!(k.max_error() < 1e-12, "{scheme} at {i}: {k:?}");
        }
    }
}
