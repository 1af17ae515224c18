//! How the cost per particle grows with the number of particles N, from about 1,000 to
//! 200,000 fluid particles:
//!
//! - `dam_break_step/<scheme>/<N>`: one step of the built-in dam break at the spacing
//!   that gives about N fluid particles (the column is 0.5 m × 1.0 m, so N ≈ 0.5/Δx²),
//!   after 20 warm-up steps, with the case's other settings (Verlet, CFL 0.8). Throughput
//!   in fluid particle-steps; the wall particles (a few layers round the tank) come on
//!   top, so their share falls as N grows.
//! - `neighbour_search/<N>`: [`Neighbours::search`] (cell grid and lists) over a square
//!   patch of N jittered particles at the cubic spline's support for h = 1.3Δx — the
//!   engine's neighbour build.
//!
//! A flat curve (constant time per particle-step) is what a cell-list method should give;
//! a rise at large N is the working set leaving the caches. The sizes are not measured in
//! the same phase of the flow: each steps on for as many iterations as the time budget
//! allows (some 3,000 steps at 5,000 particles, into the surge with its faster flow, more
//! neighbour searches and mixing; some 100 at 200,000, the column barely moving), which
//! biases the spread against the small sizes. docs/speed.md compares the sizes over the same
//! simulated interval with the CLI instead (the dam break to t = 0.05 s). Run with
//!
//! ```sh
//! cargo bench --bench scaling -- --warm-up-time 1 --measurement-time 3 --noplot
//! ```
//!
//! (about 2–3 minutes on 2 cores; docs/benchmarks.md has the numbers).

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Vector2;
use sphlab::rng::SplitMix64;
use sphlab::settings::Change;
use sphlab::{Neighbours, Scene, Scheme, Simulation};
use std::hint::black_box;

/// Target fluid particle counts.
const COUNTS: [usize; 5] = [1_000, 5_000, 20_000, 50_000, 200_000];

/// The dam break's spacing for about `n` fluid particles: 0.5 m² / Δx² = n.
fn spacing(n: usize) -> f64 {
    (0.5 / n as f64).sqrt()
}

fn steps(c: &mut Criterion) {
    let scene = Scene::builtin("dam_break").expect("built-in case");
    let mut g = c.benchmark_group("dam_break_step");
    // a step at 200,000 particles takes tens of milliseconds: 10 samples fit in a few s
    g.sample_size(10);
    for scheme in [Scheme::Sph, Scheme::Fpm] {
        for n in COUNTS {
            let changes = [Change::Spacing(spacing(n)), Change::Scheme(scheme)];
            let mut sim = Simulation::of(&scene, &changes).expect("valid spacing");
            for _ in 0..20 {
                sim.step()
                    .expect("the dam break does not diverge in 20 steps");
            }
            let nf = sim.fluid_particles();
            g.throughput(Throughput::Elements(nf as u64));
            let (start, end) = (sim.clone(), scene.file.time.end);
            g.bench_function(BenchmarkId::new(scheme.name(), nf), |b| {
                b.iter(|| {
                    // only the coarsest spacing could reach the end within a bench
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

/// A square patch of about `n` particles at spacing 0.01, each moved by up to ±0.2Δx.
fn patch(n: usize) -> Vec<Vector2<f64>> {
    let side = (n as f64).sqrt().round() as usize;
    let dx = 0.01;
    let mut rng = SplitMix64::new(42);
    let mut x = Vec::with_capacity(side * side);
    for a in 0..side {
        for b in 0..side {
            x.push(Vector2::new(
                (a as f64 + 0.5 + rng.uniform(-0.2, 0.2)) * dx,
                (b as f64 + 0.5 + rng.uniform(-0.2, 0.2)) * dx,
            ));
        }
    }
    x
}

fn neighbours(c: &mut Criterion) {
    let mut g = c.benchmark_group("neighbour_search");
    g.sample_size(10);
    for n in COUNTS {
        let x = patch(n);
        // the cubic spline's support 2h at h = 1.3Δx
        let radius = vec![2.0 * 1.3 * 0.01; x.len()];
        g.throughput(Throughput::Elements(x.len() as u64));
        g.bench_function(BenchmarkId::from_parameter(x.len()), |b| {
            b.iter(|| black_box(Neighbours::search(black_box(&x), &radius)))
        });
    }
    g.finish();
}

criterion_group!(benches, steps, neighbours);
criterion_main!(benches);
