//! One full step of the dam break at Δx = 0.01 m (5,000 fluid + 2,432 wall particles) per
//! scheme, after 50 warm-up steps so the column is moving, over the case's 1.7 s. Throughput in fluid
//! particle-steps per second. Each scheme is benched with the case's settings (the Verlet
//! integrator at CFL 0.8) and with the predictor-corrector integrator at CFL 0.4 (the
//! largest step it runs the case with): a Verlet step costs one continuity pass more but
//! covers twice the time.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use sphlab::settings::Change;
use sphlab::{Integrator, Scene, Scheme, Simulation};

fn bench(c: &mut Criterion) {
    let scene = Scene::builtin("dam_break").expect("built-in case");
    let pc = [
        Change::Integrator(Integrator::PredictorCorrector),
        Change::Cfl(0.4),
    ];
    let mut g = c.benchmark_group("dam_break_step_dx0.01");
    for scheme in [Scheme::Sph, Scheme::Fpm, Scheme::Kgf] {
        for (changes, label) in [(&[][..], ""), (&pc[..], "_predictor_corrector_cfl0.4")] {
            let mut all = vec![Change::Scheme(scheme)];
            all.extend_from_slice(changes);
            let mut sim = Simulation::of(&scene, &all).expect("valid");
            for _ in 0..50 {
                sim.step()
                    .expect("the dam break does not diverge in 50 steps");
            }
            g.throughput(Throughput::Elements(sim.fluid_particles() as u64));
            // a fast machine steps past the case's end time within the bench: the state
            // starts over from the warmed-up one there (once in ~8,000 steps)
            let (start, end) = (sim.clone(), scene.file.time.end);
            let name = format!("{}{label}", scheme.name());
            g.bench_function(BenchmarkId::from_parameter(name), |b| {
                b.iter(|| {
                    if sim.time() >= end {
                        sim = start.clone();
                    }
                    sim.step().expect("stable")
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
