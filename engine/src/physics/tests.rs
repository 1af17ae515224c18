//! The pairwise terms against their continuum operators on a square lattice (Δx = 1),
//! away from any surface: what each formula must reproduce before it is used in a flow.

use super::pairs::{Pair, Particle, for_pairs, packed_of};
use super::{Fields, Particles, continuity, free_surface, pressure, viscosity};
use crate::kernel::Kernel;
use crate::neighbours::Neighbours;
use nalgebra::Vector2;

/// A (2n+1)² lattice block centred on the origin, with velocity, density and pressure
/// fields given as functions of position; returns the state and the centre's index.
struct Block {
    d: Particles,
    nb: Neighbours,
    kernel: Kernel,
}

impl Block {
    fn new(
        kernel: Kernel,
        h: f64,
        n: i64,
        v: impl Fn(Vector2<f64>) -> Vector2<f64>,
        rho: impl Fn(Vector2<f64>) -> f64,
    ) -> Self {
        let mut x = Vec::new();
        for a in -n..=n {
            for b in -n..=n {
                x.push(Vector2::new(a as f64, b as f64));
            }
        }
        let np = x.len();
        let rho: Vec<f64> = x.iter().map(|&p| rho(p)).collect();
        let d = Particles {
            n_fluid: np,
            v: x.iter().map(|&p| v(p)).collect(),
            p: vec![0.0; np],
            mass: rho.clone(),
            volume: vec![1.0; np],
            hs: vec![h; np],
            rho,
            x,
        };
        let nb = Neighbours::search(&d.x, &vec![kernel.support(h); np]);
        Block { d, nb, kernel }
    }

    fn fields(&self) -> Fields<'_> {
        self.d.fields(
            self.kernel,
            &self.nb,
            crate::lanes::Backend::best(),
            crate::space::Space::OPEN,
        )
    }

    fn centre(&self) -> usize {
        self.d.x.len() / 2
    }
}

/// Sum `term` over the pairs of particle i.
fn sum_pairs<T: Default + std::ops::AddAssign>(
    f: &Fields<'_>,
    packed: &[Particle],
    i: usize,
    term: impl Fn(&Particle, &Pair) -> T,
) -> T {
    let mut s = T::default();
    for_pairs(f, packed, i, |p| s += term(&packed[i], p));
    s
}

/// ∇·r at the centre of a lattice block: the trace of the lattice's first moment
/// M = Σ_j V_j (x_j − x_i) ⊗ ∇ᵢW_ij, which the square lattice's symmetry makes (∇·r/2) I.
/// It is 2 in the continuum; its lattice error (1.05% for the cubic spline at h = 1.3Δx)
/// is the kernel's, not a term's, so first-derivative terms are checked against it exactly.
fn lattice_moment(b: &Block) -> f64 {
    let f = b.fields();
    let packed = packed_of(&f);
    let mut s = free_surface::Sums::default();
    for_pairs(&f, &packed, b.centre(), |p| s.add(p));
    s.div_r
}

#[test]
fn laminar_viscosity_is_nu_laplacian_plus_the_forms_divergence_term() {
    // For a fluid of uniform density the Morris form is ν∇²v (Morris, Fox & Zhu 1997) and
    // the Monaghan–Cleary form with K = 2(d+2) is ν∇²v + 2ν∇(∇·v) (Español & Revenga
    // 2003). Both: exactly 0 for a linear field (lattice symmetry), ν(2, 0) for the
    // divergence-free v = (y², 0) and −νk²v for the shear wave v = (sin(ky + φ), 0);
    // v = (x², 0) has ∇·v = 2x, so Morris gives ν(2, 0) and Monaghan–Cleary ν(6, 0).
    // The quadratics have no smoothing error, only the lattice quadrature and the
    // η² = 0.01h² regularisation, which weighs most for the kernels peaked at small r
    // (measured, Morris: cubic −0.02%, quintic −0.7%, Wendland C2 −1.5% at h = 2Δx; the
    // Wendland kernel at h = 1.3Δx is off by −3.7%, so it is tested at 2Δx); the wave
    // adds the smoothing error O((kh)²) (k = 0.1: cubic −0.15%, quintic −0.9%, Wendland
    // −1.8%). Tolerance 2%: what the regularisation alone may cost; an operator off by
    // one of the usual factors (2, d, ρ, or Cleary's K = 4.96 for 8) fails by 30% or more.
    use viscosity::Form;
    let mu = 1e-3;
    let nu = mu; // ρ = 1
    let k = 0.1;
    for form in [Form::Morris, Form::MonaghanCleary] {
        let grad_div = if form == Form::Morris { 0.0 } else { 2.0 };
        // Monaghan–Cleary sums a fourth moment of the neighbour offsets, which a square
        // lattice makes isotropic only for a wide kernel: at h = 1.3Δx its shear case is
        // off by −13.7% (cubic) and −6.5% (quintic), at 2Δx by −3.6% and −1.9%; it is
        // tested at h = 3Δx, where that has decayed below the regularisation's share
        let configs: &[(Kernel, f64)] = match form {
            Form::Morris => &[
                (Kernel::CubicSpline, 1.3),
                (Kernel::QuinticSpline, 1.3),
                (Kernel::WendlandC2, 2.0),
            ],
            Form::MonaghanCleary => &[
                (Kernel::CubicSpline, 3.0),
                (Kernel::QuinticSpline, 3.0),
                (Kernel::WendlandC2, 3.0),
            ],
        };
        // at h = 3Δx the wave's smoothing error O((kh)²), kh = 0.3, adds about 1% to
        // the regularisation's ≤ 2% (measured: −1.2…−2.6% for the three kernels)
        let tol = if form == Form::Morris { 0.02 } else { 0.03 };
        for &(kernel, h) in configs {
            let params = viscosity::Params::new(Some(mu), form, None, 10.0).unwrap();
            type Field = Box<dyn Fn(Vector2<f64>) -> Vector2<f64>>;
            let cases: [(Field, Vector2<f64>); 4] = [
                (
                    Box::new(|x| Vector2::new(0.3 * x.y + 0.1 * x.x, -0.2 * x.x)),
                    Vector2::zeros(),
                ),
                (
                    Box::new(|x| Vector2::new(x.y * x.y, 0.0)),
                    Vector2::new(2.0 * nu, 0.0),
                ),
                (
                    Box::new(|x| Vector2::new(x.x * x.x, 0.0)),
                    Vector2::new((2.0 + 2.0 * grad_div) * nu, 0.0),
                ),
                (
                    Box::new(move |x| Vector2::new((k * x.y + 0.4).sin(), 0.0)),
                    Vector2::new(-k * k * nu * 0.4f64.sin(), 0.0),
                ),
            ];
            for (c, (field, want)) in cases.iter().enumerate() {
                let b = Block::new(kernel, h, 10, field, |_| 1.0);
                let f = b.fields();
                let packed = packed_of(&f);
                let i = b.centre();
                let pw = viscosity::Pairwise::new(&params, &packed[i], f.h[i]);
                let got: Vector2<f64> = sum_pairs(&f, &packed, i, |me, p| pw.pair(me, p));
                if want.norm() == 0.0 {
                    assert!(
                        got.norm() < 1e-12 * nu,
                        "{form:?} {kernel}, case {c}: {got}"
                    );
                } else {
                    assert!(
                        (got - want).norm() < tol * want.norm(),
                        "{form:?} {kernel}, case {c}: {got} vs {want}"
                    );
                }
            }
        }
    }
}

#[test]
fn artificial_viscosity_acts_only_on_approaching_pairs() {
    // One pair, i at the origin and j at (0.8, 0), ρ = 1000, V = 1, h = 1.3, α = 0.1,
    // c0 = 10: approaching at u = 0.1 m/s, i is pushed back by exactly
    // m_j Π_ij |∇W| with Π_ij = α c0 h u r/(r² + 0.01h²)/ρ̄ (Monaghan 1992); receding,
    // it feels nothing; a rigid motion of both, nothing.
    let kernel = Kernel::CubicSpline;
    let (h, r, rho, alpha, c0, u) = (1.3, 0.8, 1000.0, 0.1, 10.0, 0.1);
    let params = viscosity::Params::new(None, viscosity::Form::default(), Some(alpha), c0).unwrap();
    let force = |vi: Vector2<f64>, vj: Vector2<f64>| {
        let x = vec![Vector2::zeros(), Vector2::new(r, 0.0)];
        let v = vec![vi, vj];
        let (rhos, p, mass, vol, hs) = (
            vec![rho; 2],
            vec![0.0; 2],
            vec![rho; 2],
            vec![1.0; 2],
            vec![h; 2],
        );
        let nb = Neighbours::search(&x, &[kernel.support(h); 2]);
        let f = Fields {
            x: &x,
            v: &v,
            rho: &rhos,
            p: &p,
            mass: &mass,
            volume: &vol,
            h: &hs,
            n_fluid: 2,
            neighbours: &nb,
            kernel,
            backend: crate::lanes::Backend::best(),
            space: crate::space::Space::OPEN,
        };
        let packed = packed_of(&f);
        let pw = viscosity::Pairwise::new(&params, &packed[0], h);
        sum_pairs(&f, &packed, 0, |me, p| pw.pair(me, p))
    };
    let grad = kernel.dw_dr(r, h, 2).abs();
    let pi = alpha * c0 * h * u * r / (r * r + 0.01 * h * h) / rho;
    let want = -rho * pi * grad; // along −x, away from j
    let a = force(Vector2::new(u, 0.0), Vector2::zeros());
    assert!(
        (a.x - want).abs() < 1e-12 * want.abs() && a.y == 0.0,
        "{a} vs {want}"
    );
    assert_eq!(
        force(Vector2::new(-u, 0.0), Vector2::zeros()),
        Vector2::zeros()
    );
    assert_eq!(
        force(Vector2::new(0.3, -0.2), Vector2::new(0.3, -0.2)),
        Vector2::zeros()
    );
}

#[test]
fn continuity_is_minus_rho_div_v_and_diffusion_spares_hydrostatic_density() {
    // dρ/dt = −ρ∇·v: for v = (a x, b y) exactly −ρ(a + b)·(∇·r/2), the lattice moment
    // (see [`lattice_moment`]; 1e-9 covers rounding). δ-SPH: zero, to rounding, for the
    // hydrostatic density ρ0(1 + g·x/c0²) it is corrected for; negative at a density
    // maximum, which it must smooth.
    let kernel = Kernel::CubicSpline;
    let (c0, rho0) = (10.0, 1000.0);
    let g = Vector2::new(0.0, -9.81);
    let params = continuity::Params::new(Some(0.1), c0, rho0, g);
    let run = |v: &dyn Fn(Vector2<f64>) -> Vector2<f64>, rho: &dyn Fn(Vector2<f64>) -> f64| {
        let b = Block::new(kernel, 1.3, 6, v, rho);
        let m = lattice_moment(&b);
        let f = b.fields();
        let packed = packed_of(&f);
        let i = b.centre();
        let mut r = continuity::Rate::default();
        for_pairs(&f, &packed, i, |p| r.add(&params, &packed[i], p));
        (r.value(&params, packed[i].rho, f.h[i]), packed[i].rho, m)
    };
    let (d, rho, m) = run(&|x| Vector2::new(0.02 * x.x, -0.05 * x.y), &|_| rho0);
    let want = -rho * (0.02 - 0.05) * m / 2.0;
    assert!((d - want).abs() < 1e-9 * want.abs(), "{d} vs {want}");
    assert!((m / 2.0 - 1.0).abs() < 0.02, "lattice moment {m}");
    let (d, _, _) = run(&|_| Vector2::zeros(), &|x| {
        rho0 * (1.0 + g.dot(&x) / (c0 * c0))
    });
    assert!(d.abs() < 1e-9, "hydrostatic: {d}");
    let (d, _, _) = run(&|_| Vector2::zeros(), &|x| {
        rho0 * (1.0 + 0.01 * (-x.norm_squared() / 4.0).exp())
    });
    assert!(d < -1e-3, "a density maximum must be smoothed: {d}");
}

#[test]
fn symmetric_pressure_force_is_minus_grad_p_over_rho() {
    // Σ m_j (p_i/ρ_i² + p_j/ρ_j²)∇ᵢW_ij = ∇p/ρ in the bulk for a linear pressure: with
    // the lattice moment exactly a = −(∇·r/2)∇p/ρ, whatever the background pressure
    // (Σ V_j ∇W = 0 by symmetry). 1e-9 covers the rounding of the 5e4 Pa background.
    let kernel = Kernel::CubicSpline;
    let mut b = Block::new(kernel, 1.3, 6, |_| Vector2::zeros(), |_| 1000.0);
    let m = lattice_moment(&b);
    let grad = Vector2::new(300.0, -9810.0);
    b.d.p = b.d.x.iter().map(|x| 5e4 + grad.dot(x)).collect();
    let f = b.fields();
    let packed = packed_of(&f);
    let i = b.centre();
    let s = pressure::Symmetric::new(&packed[i]);
    let a: Vector2<f64> = -sum_pairs(&f, &packed, i, |_, p| s.pair(p));
    let want = -grad / 1000.0 * (m / 2.0);
    assert!((a - want).norm() < 1e-9 * want.norm(), "{a} vs {want}");
}

#[test]
fn free_surface_detection_flags_the_edge_not_the_bulk() {
    // ∇·r = 2 in the bulk, ≈ 1 on a straight edge, less at a corner: with the 1.5
    // threshold the outermost layer of a lattice block is flagged and everything at
    // least one support inside is not; the colour gradient vanishes in the bulk and
    // points inward on the edge.
    for kernel in [Kernel::CubicSpline, Kernel::QuinticSpline] {
        let b = Block::new(kernel, 1.3, 8, |_| Vector2::zeros(), |_| 1.0);
        let f = b.fields();
        let np = b.d.x.len();
        let (mut gc, mut dr, mut sf) = (vec![Vector2::zeros(); np], vec![0.0; np], vec![false; np]);
        free_surface::detect(&f, &mut gc, &mut dr, &mut sf);
        let support = kernel.support(1.3);
        for i in 0..np {
            let x = b.d.x[i];
            let edge = x.x.abs().max(x.y.abs());
            if edge == 8.0 {
                assert!(
                    sf[i],
                    "{kernel}: edge particle {x} not flagged (∇·r = {})",
                    dr[i]
                );
                assert!(
                    gc[i].dot(&x) < 0.0,
                    "{kernel}: colour gradient at {x} not inward"
                );
            }
            if edge <= 8.0 - support {
                assert!(!sf[i], "{kernel}: bulk particle {x} flagged");
                // 2 up to the lattice moment's error (1.05% for the cubic spline at
                // h = 1.3Δx), far above the 1.5 threshold
                assert!(
                    (dr[i] - 2.0).abs() < 0.05,
                    "{kernel}: ∇·r = {} at {x}",
                    dr[i]
                );
                assert!(
                    gc[i].norm() < 1e-12,
                    "{kernel}: colour gradient {} at {x}",
                    gc[i]
                );
            }
        }
    }
}

#[test]
fn surface_band_does_not_depend_on_the_lists_skin() {
    // The band is the flagged particles and every fluid particle within κh + 0.3h of
    // one, whatever reach the lists have beyond that (the engine's Verlet skin): the
    // same set with lists of κh + 0.45h and κh + 1.5h, and equal to a brute-force count
    // over all pairs; on one thread and on two (a block of 1,681 particles, which the
    // band's halves split: each marks its surface particles' band, the marks joined).
    let (kernel, h) = (Kernel::CubicSpline, 1.3);
    let mut b = Block::new(kernel, h, 20, |_| Vector2::zeros(), |_| 1.0);
    let np = b.d.x.len();
    let (mut gc, mut dr, mut sf) = (vec![Vector2::zeros(); np], vec![0.0; np], vec![false; np]);
    free_surface::detect(&b.fields(), &mut gc, &mut dr, &mut sf);
    let reach = kernel.support(h) + free_surface::BAND_REACH * h;
    let want: Vec<bool> = (0..np)
        .map(|i| sf[i] || (0..np).any(|j| sf[j] && (b.d.x[i] - b.d.x[j]).norm() < reach))
        .collect();
    let mut bands = Vec::new();
    for skin in [0.45, 1.5] {
        let r = kernel.support(h) + skin * h;
        b.nb = Neighbours::search(&b.d.x, &vec![r; np]);
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("a pool");
            bands.push(pool.install(|| free_surface::near_surface(&b.fields(), &sf)));
        }
    }
    // the band is more than the flagged layer and less than the block
    let n = want.iter().filter(|&&w| w).count();
    assert!(
        n > sf.iter().filter(|&&s| s).count() && n < np,
        "{n} of {np}"
    );
    assert!(np > crate::par::PARTICLES_PER_TASK, "{np}: split in halves");
    for band in &bands {
        assert_eq!(band, &want);
    }
}
