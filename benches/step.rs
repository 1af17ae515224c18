//! One full step of the dam break at Δx = 0.01 m (5,000 fluid + 2,432 wall particles) per
//! scheme, after 50 warm-up steps so the column is moving, over the case's 1.7 s. Throughput in fluid
//! particle-steps per second.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use sphlab::{Overrides, Scene, Scheme, Simulation};

fn bench(c: &mut Criterion) {
    let scene = Scene::builtin("dam_break").expect("built-in case");
    let mut g = c.benchmark_group("dam_break_step_dx0.01");
    for scheme in [Scheme::Sph, Scheme::Fpm, Scheme::Kgf] {
        let mut sim = Simulation::new(
            &scene,
            Overrides {
                scheme: Some(scheme),
                ..Default::default()
            },
        );
        for _ in 0..50 {
            sim.step()
                .expect("the dam break does not diverge in 50 steps");
        }
        g.throughput(Throughput::Elements(sim.fluid_particles() as u64));
        // a fast machine steps past the case's end time within the bench: the state
        // starts over from the warmed-up one there (once in ~16,000 steps)
        let (start, end) = (sim.clone(), scene.file.time.end);
        g.bench_function(BenchmarkId::from_parameter(scheme.name()), |b| {
            b.iter(|| {
                if sim.time() >= end {
                    sim = start.clone();
                }
                sim.step().expect("stable")
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
