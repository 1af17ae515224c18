use super::*;
use crate::neighbours::Neighbours;
use crate::physics::Particles;
use crate::rng::SplitMix64;

/// A jittered lattice block (Δx = 1) with rough velocity, density and pressure fields;
/// the last three columns are wall particles.
fn cloud(h: f64, kernel: Kernel) -> (Particles, Neighbours) {
    let mut rng = SplitMix64::new(7);
    let n = 9i64;
    let mut x = Vec::new();
    for a in -n..=n {
        for b in -n..=n {
            x.push(Vector2::new(
                a as f64 + 0.2 * (rng.unit() - 0.5),
                b as f64 + 0.2 * (rng.unit() - 0.5),
            ));
        }
    }
    let np = x.len();
    let n_fluid = np - 3 * (2 * n as usize + 1);
    let v = (0..np)
        .map(|i| {
            if i < n_fluid {
                Vector2::new(rng.unit() - 0.5, rng.unit() - 0.5)
            } else {
                Vector2::zeros()
            }
        })
        .collect();
    let rho: Vec<f64> = (0..np).map(|_| 1000.0 + 20.0 * rng.unit()).collect();
    let p = rho.iter().map(|r| 50.0 * (r - 1000.0) - 100.0).collect();
    let nb = Neighbours::search(&x, &vec![kernel.support(h) + 0.45 * h; np]);
    let d = Particles {
        n_fluid,
        v,
        mass: rho.clone(),
        volume: vec![1.0; np],
        hs: vec![h; np],
        rho,
        p,
        x,
    };
    (d, nb)
}

/// `body` for every kernel, with the cloud's fields (h = 1.3) and its packed
/// particles.
fn each_cloud(mut body: impl FnMut(Kernel, &Fields<'_>, &[Particle])) {
    for kernel in Kernel::ALL {
        let (d, nb) = cloud(1.3, kernel);
        let f = d.fields(
            kernel,
            &nb,
            crate::lanes::Backend::best(),
            crate::space::Space::OPEN,
        );
        body(kernel, &f, &packed_of(&f));
    }
}

/// A sweep's output arrays for `nf` fluid particles (the moments' only
/// `with_moments`), the density rates starting at `rate0`.
struct Buffers {
    drho: Vec<f64>,
    acc: Vec<Vector2<f64>>,
    grad_c: Vec<Vector2<f64>>,
    div_r: Vec<f64>,
    by_wall: Vec<bool>,
    p_sym: Vec<Vector2<f64>>,
    moments: Vec<PairMoments>,
}

impl Buffers {
    fn new(nf: usize, with_moments: bool, rate0: f64) -> Self {
        let m = if with_moments { nf } else { 0 };
        Buffers {
            drho: vec![rate0; nf],
            acc: vec![Vector2::zeros(); nf],
            grad_c: vec![Vector2::zeros(); nf],
            div_r: vec![0.0; nf],
            by_wall: vec![false; nf],
            p_sym: vec![Vector2::zeros(); m],
            moments: vec![PairMoments::default(); m],
        }
    }

    fn out(&mut self) -> Out<'_> {
        Out {
            drho: &mut self.drho,
            acc: &mut self.acc,
            grad_c: &mut self.grad_c,
            div_r: &mut self.div_r,
            by_wall: &mut self.by_wall,
            p_sym: &mut self.p_sym,
            moments: &mut self.moments,
        }
    }
}

#[test]
fn batched_and_per_pair_fused_passes_agree() {
    // The batched pass (scheme sph's sweep over lanes) against the per-pair fused
    // pass, which calls the terms' own code: every combination of δ-SPH, laminar
    // (either form) and artificial viscosity, every kernel, with walls and with pairs
    // in the lists' skin. Rounding only (1e-12 relative): a wrong sign, factor or
    // missing term differs by its size.
    each_cloud(|kernel, f, packed| {
        let nf = f.n_fluid;
        let forms = [viscosity::Form::MonaghanCleary, viscosity::Form::Morris];
        for (form, (delta, mu, alpha)) in forms.into_iter().flat_map(|form| {
            [
                (Some(0.1), Some(1e-3), Some(0.02)),
                (None, Some(1e-3), None),
                (Some(0.1), None, Some(0.02)),
                (Some(0.1), None, None),
            ]
            .map(|c| (form, c))
        }) {
            let sweep = Sweep {
                continuity: Some(continuity::Params::new(
                    delta,
                    10.0,
                    1000.0,
                    Vector2::new(0.0, -9.81),
                )),
                viscosity: viscosity::Params::new(mu, form, alpha, 10.0),
                pressure: true,
                ..Default::default()
            };
            assert!(sweep.batch().is_some());
            let run = |batched: bool| {
                let mut o = Buffers::new(nf, false, 0.0);
                if batched {
                    sweep.run(f, packed, &mut PairTable::default(), &mut o.out());
                } else {
                    sweep.fused::<false>(f, packed, &mut o.out());
                }
                (o.drho, o.acc)
            };
            let ((d1, a1), (d2, a2)) = (run(true), run(false));
            let ds = d2.iter().map(|v| v.abs()).fold(0.0, f64::max);
            let s = a2.iter().map(|v| v.norm()).fold(0.0, f64::max);
            assert!(ds > 0.0 && s > 0.0);
            for i in 0..nf {
                assert!(
                    (d1[i] - d2[i]).abs() <= 1e-12 * ds,
                    "{kernel} {form:?} {delta:?} {mu:?} {alpha:?}: dρ/dt {} vs {}",
                    d1[i],
                    d2[i]
                );
                assert!(
                    (a1[i] - a2[i]).norm() <= 1e-12 * s,
                    "{kernel} {form:?} {delta:?} {mu:?} {alpha:?}: a {} vs {}",
                    a1[i],
                    a2[i]
                );
            }
        }
    });
}

#[test]
fn batched_continuity_agrees_with_the_gathering_pass() {
    // The Verlet integrator's continuity pass (each pair once, read from the pair
    // table) against the gathering pass of continuity alone (each particle over its
    // own list, the term's own code), every kernel, with and without δ-SPH, with walls
    // and skin pairs. Rounding only: measured at most 5.7e-16 of the largest rate (the
    // sums' order differs), so 1e-14; a missing pair, a wrong sign or a wall counted
    // twice differs by its size (dropping the wall pairs fails it).
    each_cloud(|kernel, f, packed| {
        let nf = f.n_fluid;
        for delta in [Some(0.1), None] {
            let c = continuity::Params::new(delta, 10.0, 1000.0, Vector2::new(0.0, -9.81));
            let mut table = PairTable::default();
            let mut batched = vec![0.0; nf];
            Sweep::continuity(c, f, packed, &mut table, false, &mut batched);
            let (mut gathered, mut acc) = (vec![0.0; nf], vec![Vector2::zeros(); nf]);
            let mut out = Out {
                drho: &mut gathered,
                acc: &mut acc,
                grad_c: &mut [],
                div_r: &mut [],
                by_wall: &mut [],
                p_sym: &mut [],
                moments: &mut [],
            };
            let alone = Sweep {
                continuity: Some(c),
                split: true,
                ..Default::default()
            };
            assert_eq!(alone.run(f, packed, &mut table, &mut out), "gather");
            let scale = gathered.iter().map(|v| v.abs()).fold(0.0, f64::max);
            assert!(scale > 0.0);
            for i in 0..nf {
                assert!(
                    (batched[i] - gathered[i]).abs() <= 1e-14 * scale,
                    "{kernel} {delta:?}: dρ/dt {} vs {}",
                    batched[i],
                    gathered[i]
                );
            }
        }
    });
}

#[test]
fn the_tables_wide_compaction_keeps_the_plain_entries() {
    // The pair table's AVX2 build compacts its candidates four at a time: it must
    // keep the plain build's pairs, in the same order, with the same values bit for
    // bit — with lists of several blocks (h = 4: ~300 neighbours, blocks of BATCH and
    // a remainder), walls among the candidates, and a coincident pair (r = 0, left
    // out). Skipped (passes) on a CPU without AVX2.
    if !crate::testing::require_lanes("the_tables_wide_compaction_keeps_the_plain_entries") {
        return;
    }
    for kernel in Kernel::ALL {
        for h in [1.3, 4.0] {
            let (mut d, _) = cloud(h, kernel);
            d.x[5] = d.x[4];
            let nb = Neighbours::search(&d.x, &vec![kernel.support(h) + 0.45 * h; d.x.len()]);
            let f = d.fields(
                kernel,
                &nb,
                crate::lanes::Backend::best(),
                crate::space::Space::OPEN,
            );
            let longest = (0..f.n_fluid).map(|i| nb.above(i).len()).max().unwrap();
            assert!(
                h < 4.0 || longest > 2 * BATCH,
                "{kernel}: lists of several blocks"
            );
            for values in [false, true] {
                let plain = PairTable::of_plain(&f, values);
                let (fluid, walls) = plain.pairs();
                assert!(
                    fluid > 0 && walls > 0,
                    "{kernel} h = {h}: pairs of both kinds"
                );
                assert!(
                    PairTable::of(&f, values).same_bits(&plain),
                    "{kernel} h = {h}, values {values}"
                );
            }
        }
    }
}

/// A batched pass's sums on one backend's lanes, as bits.
fn on<P: crate::lanes::Pass<Output = ()>>(wide: bool, pass: P) {
    let backend = if wide {
        crate::lanes::Backend::best()
    } else {
        crate::lanes::Backend::Plain
    };
    backend.run(pass)
}

fn lean_bits<const RATE: bool, const MORRIS: bool>(
    wide: bool,
    b: &Batch,
    f: &Fields<'_>,
    packed: &[Particle],
    part: &Part,
) -> Vec<[u64; 4]> {
    let mut acc = vec![];
    let (batch, h) = (b, f.h);
    on(
        wide,
        batched::LeanRange::<RATE, MORRIS> {
            batch,
            h,
            packed,
            part,
            acc: &mut acc,
        },
    );
    acc.iter()
        .map(|a| {
            let (d, g) = a.rate.sums();
            [d, g, a.force.x, a.force.y].map(f64::to_bits)
        })
        .collect()
}

fn corrected_bits<const RATE: bool, const MORRIS: bool>(
    wide: bool,
    b: &Batch,
    gradient_tests: bool,
    f: &Fields<'_>,
    packed: &[Particle],
    part: &Part,
) -> (Vec<[u64; REC]>, Vec<bool>) {
    let (mut rec, mut wall) = (vec![], vec![]);
    let (batch, h) = (b, f.h);
    on(
        wide,
        batched::CorrectedRange::<RATE, MORRIS> {
            batch,
            h,
            gradient_tests,
            packed,
            part,
            rec: &mut rec,
            wall: &mut wall,
        },
    );
    (rec.iter().map(|r| r.0.map(f64::to_bits)).collect(), wall)
}

#[test]
fn wide_twins_give_the_same_bits() {
    // Each batched pass on the vector lanes must give the plain path's results bit
    // for bit: a fused multiply-add, a reassociated sum or a min that treats a NaN
    // otherwise would differ in the last bits. Continuity alone, sph's sweep and the
    // corrected sweep, with and without continuity, both test families, both
    // laminar forms. Skipped (passes) on a CPU without AVX2.
    if !crate::testing::require_lanes("wide_twins_give_the_same_bits") {
        return;
    }
    each_cloud(|kernel, f, packed| {
        let table = PairTable::of(f, true);
        let c = continuity::Params::new(Some(0.1), 10.0, 1000.0, Vector2::new(0.0, -9.81));
        for part in table.parts() {
            let cont = |wide| {
                let mut acc = vec![];
                on(
                    wide,
                    batched::ContinuityRange {
                        c: &c,
                        packed,
                        part,
                        acc: &mut acc,
                    },
                );
                let bits = |r: &continuity::Rate| {
                    let (a, b) = r.sums();
                    [a.to_bits(), b.to_bits()]
                };
                acc.iter().map(bits).collect::<Vec<_>>()
            };
            assert!(cont(true) == cont(false), "{kernel}: continuity");
            for morris in [false, true] {
                let b = Batch {
                    cont: Some(c),
                    mu: 1e-3,
                    alpha_c0: 0.2,
                    morris,
                };
                let b0 = Batch { cont: None, ..b };
                let lean = |wide| match morris {
                    false => (
                        lean_bits::<true, false>(wide, &b, f, packed, part),
                        lean_bits::<false, false>(wide, &b0, f, packed, part),
                    ),
                    true => (
                        lean_bits::<true, true>(wide, &b, f, packed, part),
                        lean_bits::<false, true>(wide, &b0, f, packed, part),
                    ),
                };
                assert!(
                    lean(true) == lean(false),
                    "{kernel}: sph sweep, Morris {morris}"
                );
                for (rate, gradient) in [(true, true), (true, false), (false, true)] {
                    let b = if rate { b } else { b0 };
                    let run = |wide| match (rate, morris) {
                        (true, false) => {
                            corrected_bits::<true, false>(wide, &b, gradient, f, packed, part)
                        }
                        (false, false) => {
                            corrected_bits::<false, false>(wide, &b, gradient, f, packed, part)
                        }
                        (true, true) => {
                            corrected_bits::<true, true>(wide, &b, gradient, f, packed, part)
                        }
                        (false, true) => {
                            corrected_bits::<false, true>(wide, &b, gradient, f, packed, part)
                        }
                    };
                    let (wide, plain) = (run(true), run(false));
                    // every sum is somewhere nonzero (the continuity sums with it)
                    let summed = if rate { REC } else { slot::CONT };
                    for k in 0..summed {
                        assert!(
                            plain.0.iter().any(|r| f64::from_bits(r[k]) != 0.0),
                            "{kernel}: sum {k} zero everywhere"
                        );
                    }
                    assert!(
                        wide == plain,
                        "{kernel}: corrected sweep, continuity {rate}, ∇W tests {gradient}, \
                         Morris {morris}"
                    );
                }
            }
        }
    });
}

#[test]
fn a_batched_sweep_without_continuity_has_the_same_forces_and_leaves_the_rates() {
    // The Verlet integrator's force sweep carries no continuity (its density rate
    // comes from its own continuity pass, which the force sweep would overwrite):
    // sph's and a corrected scheme's batched sweeps must then give the same forces,
    // moments, symmetric pressure and detection bit for bit as with continuity (the
    // viscous factor shares only v_ij·x_ij with it), and leave the rates as they
    // were.
    each_cloud(|kernel, f, packed| {
        let nf = f.n_fluid;
        let cont = continuity::Params::new(Some(0.1), 10.0, 1000.0, Vector2::new(0.0, -9.81));
        for moments in [None, Some(Tests::Gradient), Some(Tests::Position)] {
            let with = Sweep {
                continuity: Some(cont),
                viscosity: viscosity::Params::new(
                    Some(1e-3),
                    viscosity::Form::MonaghanCleary,
                    Some(0.02),
                    10.0,
                ),
                pressure: moments.is_none(),
                moments,
                detect: moments.is_some(),
                ..Default::default()
            };
            let without = Sweep {
                continuity: None,
                ..with
            };
            let run = |sweep: &Sweep| {
                let mut o = Buffers::new(nf, moments.is_some(), 7.0);
                let variant = sweep.run(f, packed, &mut PairTable::default(), &mut o.out());
                (variant, o)
            };
            let ((va, a), (vb, b)) = (run(&with), run(&without));
            let what = format!("{kernel} {moments:?}");
            assert!(va.starts_with("batched") && va == vb, "{what}: {va} {vb}");
            assert!(
                a.drho.iter().any(|&r| r != 7.0),
                "{what}: no rates with continuity"
            );
            assert!(
                b.drho.iter().all(|&r| r == 7.0),
                "{what}: rates written without it"
            );
            assert!(a.acc.iter().any(|v| v.norm() > 0.0), "{what}");
            assert_eq!(a.acc, b.acc, "{what}: forces");
            assert_eq!(
                (&a.grad_c, &a.div_r, &a.by_wall),
                (&b.grad_c, &b.div_r, &b.by_wall),
                "{what}: detection"
            );
            assert_eq!(
                (&a.p_sym, &a.moments),
                (&b.p_sym, &b.moments),
                "{what}: moments"
            );
        }
    });
}

#[test]
fn batched_and_per_pair_corrected_passes_agree() {
    // The corrected schemes' batched pass against the per-pair fused pass with the
    // moments: every kernel, both test-function families (∇W for dsph/fpm, ξW for
    // kgf), with and without detection, δ-SPH and the two viscosities (the laminar one
    // in either form), walls and skin pairs. Rounding only (1e-12 of each output's largest value): a wrong sign,
    // factor or missing term differs by its size.
    let close = |a: f64, b: f64, scale: f64| (a - b).abs() <= 1e-12 * scale;
    each_cloud(|kernel, f, packed| {
        let nf = f.n_fluid;
        let forms = [viscosity::Form::MonaghanCleary, viscosity::Form::Morris];
        for (tests, form) in [Tests::Gradient, Tests::Position]
            .into_iter()
            .flat_map(|t| forms.map(|f| (t, f)))
        {
            for (delta, mu, alpha, detect) in [
                (Some(0.1), Some(1e-3), Some(0.02), true),
                (None, Some(1e-3), None, false),
                (Some(0.1), None, Some(0.02), true),
            ] {
                let sweep = Sweep {
                    continuity: Some(continuity::Params::new(
                        delta,
                        10.0,
                        1000.0,
                        Vector2::new(0.0, -9.81),
                    )),
                    viscosity: viscosity::Params::new(mu, form, alpha, 10.0),
                    moments: Some(tests),
                    detect,
                    ..Default::default()
                };
                assert!(sweep.batch_corrected().is_some());
                type Outputs = (
                    Vec<f64>,
                    Vec<Vector2<f64>>,
                    Vec<Vector2<f64>>,
                    Vec<f64>,
                    Vec<bool>,
                    Vec<Vector2<f64>>,
                    Vec<PairMoments>,
                );
                let run = |batched: bool| -> Outputs {
                    let mut o = Buffers::new(nf, true, 0.0);
                    if batched {
                        sweep.run(f, packed, &mut PairTable::default(), &mut o.out());
                    } else {
                        sweep.fused::<true>(f, packed, &mut o.out());
                    }
                    (
                        o.drho, o.acc, o.grad_c, o.div_r, o.by_wall, o.p_sym, o.moments,
                    )
                };
                let (b, r) = (run(true), run(false));
                let what =
                    format!("{kernel} {tests:?} {form:?} {delta:?} {mu:?} {alpha:?} {detect}");
                let max = |v: &[f64]| v.iter().map(|x| x.abs()).fold(0.0, f64::max);
                let vmax = |v: &[Vector2<f64>]| v.iter().map(|x| x.norm()).fold(0.0, f64::max);
                let (sd, sa, sg, sr, sp) =
                    (max(&r.0), vmax(&r.1), vmax(&r.2), max(&r.3), vmax(&r.5));
                assert!(sd > 0.0 && sa > 0.0 && sp > 0.0, "{what}");
                assert_eq!(sg > 0.0, detect, "{what}");
                let ms: Vec<[f64; 12]> = r.6.iter().map(|m| m.sums()).collect();
                let mscale: Vec<f64> = (0..12)
                    .map(|c| ms.iter().map(|m| m[c].abs()).fold(0.0, f64::max))
                    .collect();
                for (i, want) in ms.iter().enumerate() {
                    assert!(
                        close(b.0[i], r.0[i], sd),
                        "{what}: dρ/dt {} vs {}",
                        b.0[i],
                        r.0[i]
                    );
                    assert!(
                        (b.1[i] - r.1[i]).norm() <= 1e-12 * sa,
                        "{what}: a {} vs {}",
                        b.1[i],
                        r.1[i]
                    );
                    assert!(
                        (b.2[i] - r.2[i]).norm() <= 1e-12 * sg,
                        "{what}: ∇c {} vs {}",
                        b.2[i],
                        r.2[i]
                    );
                    assert!(
                        close(b.3[i], r.3[i], sr),
                        "{what}: ∇·r {} vs {}",
                        b.3[i],
                        r.3[i]
                    );
                    assert_eq!(b.4[i], r.4[i], "{what}: by_wall");
                    assert!(
                        (b.5[i] - r.5[i]).norm() <= 1e-12 * sp,
                        "{what}: p_sym {} vs {}",
                        b.5[i],
                        r.5[i]
                    );
                    let got = b.6[i].sums();
                    for c in 0..12 {
                        assert!(
                            close(got[c], want[c], mscale[c]),
                            "{what}: moment {c} {} vs {}",
                            got[c],
                            want[c]
                        );
                    }
                }
            }
        }
    });
}
