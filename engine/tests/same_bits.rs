//! The gate every engine change passes: whole runs give the same bits on every backend
//! (the plain path and the CPU's vector lanes: AVX2 on x86-64, NEON on aarch64) and thread
//! count. In the engine's crate, so that CI runs it for aarch64 too (under qemu-user).

use sphlab_engine::settings::Change;
use sphlab_engine::{Scene, Scheme, Simulation};

/// Every fluid particle's position, velocity, density and pressure as bits, in particle-id
/// order (the engine keeps its slots sorted by cell).
fn state_bits(sim: &Simulation) -> Vec<[u64; 6]> {
    let f = sim.fluid();
    let mut rows: Vec<(u32, [u64; 6])> = (0..f.id.len())
        .map(|k| {
            let (x, v) = (f.x[k], f.v[k]);
            let bits = [x.x, x.y, v.x, v.y, f.rho[k], f.p[k]].map(f64::to_bits);
            (f.id[k], bits)
        })
        .collect();
    rows.sort_unstable_by_key(|r| r.0);
    rows.into_iter().map(|r| r.1).collect()
}

#[test]
fn whole_runs_are_the_same_bits_on_every_backend_and_thread_count() {
    // The gate every engine change passes: the dam break with sph, fpm and kgf (its
    // default spacing, 5,000 particles, 250 steps, with neighbour searches, two spatial
    // sorts (every 100 steps), the corrected schemes' surface band and the walls), the
    // square drop with kgf (surface tension, 1,600 particles, 200 steps) and the vortex
    // (below) are run on one
    // thread and on two, on the plain path and on the CPU's vector lanes, and every
    // particle's position, velocity, density and pressure must be equal bit for bit. A
    // reassociated sum, a fused multiply-add, a lane that differs or a result that depends
    // on which thread summed a pair shows here.
    use sphlab_engine::lanes::Backend;
    let lanes = Backend::of(true);
    sphlab_engine::testing::require_that(
        lanes != Backend::Plain,
        "a CPU with vector lanes the engine uses (AVX2 on x86-64, NEON on aarch64)",
        "the comparison of the plain path with the vector path needs them; the thread \
         counts are compared regardless",
        "whole_runs_are_the_same_bits_on_every_backend_and_thread_count",
    );
    let pool = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .expect("a thread pool")
    };
    let pools = [pool(1), pool(2)];
    // and the periodic vortex (2,500 particles, 250 steps: particles crossing the box's
    // sides, their images in the searches, two sorts) with sph and fpm; the wall models
    // and shifting: the Poiseuille channel (no-slip walls along a periodic side, 960
    // particles), the Couette channel with dynamic boundary particles and its plate
    // sliding, the vortex shifted, and a coarse dam break (1,250 particles) shifted
    // beside its free surface with no-slip walls
    use sphlab_engine::physics::walls::WallModel;
    let runs: [(&str, Scheme, u64, &[Change]); 10] = [
        ("dam_break", Scheme::Sph, 250, &[]),
        ("dam_break", Scheme::Fpm, 250, &[]),
        ("dam_break", Scheme::Kgf, 250, &[]),
        ("square_droplet", Scheme::Kgf, 200, &[]),
        ("taylor_green", Scheme::Sph, 250, &[]),
        ("taylor_green", Scheme::Fpm, 250, &[]),
        ("poiseuille", Scheme::Sph, 300, &[]),
        (
            "couette",
            Scheme::Sph,
            300,
            &[Change::Walls(WallModel::Dynamic)],
        ),
        ("taylor_green", Scheme::Sph, 150, &[Change::Shifting(true)]),
        (
            "dam_break",
            Scheme::Fpm,
            150,
            &[
                Change::Spacing(0.02),
                Change::Shifting(true),
                Change::Walls(WallModel::NoSlip),
            ],
        ),
    ];
    for (case, scheme, steps, extra) in runs {
        let scene = Scene::builtin(case).unwrap();
        let run = |threads: usize, simd: bool| {
            pools[threads - 1].install(|| {
                let mut changes = vec![Change::Scheme(scheme), Change::Simd(simd)];
                changes.extend_from_slice(extra);
                let mut sim = Simulation::of(&scene, &changes).unwrap();
                assert_eq!(sim.backend(), Backend::of(simd));
                let start = state_bits(&sim);
                while sim.steps() < steps {
                    sim.step().expect("a short run does not diverge");
                }
                let end = state_bits(&sim);
                assert_ne!(start, end, "{case} {scheme}: nothing moved");
                end
            })
        };
        let reference = run(1, false);
        for (threads, simd) in [(1, true), (2, false), (2, true)] {
            let got = run(threads, simd);
            assert_eq!(got.len(), reference.len());
            for (id, (a, b)) in got.iter().zip(&reference).enumerate() {
                let names = ["x", "y", "vx", "vy", "density", "pressure"];
                if let Some(k) = (0..6).find(|&k| a[k] != b[k]) {
                    panic!(
                        "{case} {scheme}, {threads} thread(s), simd {simd}: particle {id}'s \
                         {} is {} against {} on one thread, plain path",
                        names[k],
                        f64::from_bits(a[k]),
                        f64::from_bits(b[k])
                    );
                }
            }
        }
    }
}
