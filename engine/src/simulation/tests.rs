use super::state::slot_of_id;
use super::*;
use crate::kernel::Kernel;
use crate::neighbours::Neighbours;
use crate::physics::eos::Tait;
use crate::scene::Scene;
use crate::scheme::Scheme;
use crate::settings::Change;

/// The built-in dam break at Δx = 0.04 m, with the case's scheme or `scheme`.
fn coarse_dam_break(scheme: Option<Scheme>) -> Simulation {
    let scene = Scene::builtin("dam_break").expect("built-in case");
    let mut changes = vec![Change::Spacing(0.04)];
    changes.extend(scheme.map(Change::Scheme));
    Simulation::of(&scene, &changes).expect("valid")
}

/// The fluid slot nearest `at`.
fn nearest(sim: &Simulation, at: Vector2<f64>) -> usize {
    (0..sim.state.d.n_fluid)
        .min_by(|&a, &b| {
            let d = |i: usize| (sim.state.d.x[i] - at).norm();
            d(a).total_cmp(&d(b))
        })
        .expect("fluid")
}

#[test]
fn the_energy_budget_is_the_potential_and_surface_energy_the_scene_could_release() {
    // Dam break: the column (0.5 m × 1 m of water, ρ0 = 1000) has its centre of mass
    // 0.5 m above the floor, and the lowest wall particles sit below the floor by the
    // wall's thickness: M g (0.5 m + depth of the lowest wall particle).
    let sim = coarse_dam_break(None);
    let low = sim.state.d.x[sim.state.d.n_fluid..]
        .iter()
        .map(|p| p.y)
        .fold(f64::INFINITY, f64::min);
    let mass: f64 = sim.state.d.mass[..sim.state.d.n_fluid].iter().sum();
    let ycm = sim.state.d.x[..sim.state.d.n_fluid]
        .iter()
        .zip(&sim.state.d.mass)
        .map(|(p, m)| p.y * m)
        .sum::<f64>()
        / mass;
    let expect = mass * 9.81 * (ycm - low);
    assert!(
        (sim.energy_budget() / expect - 1.0).abs() < 1e-9,
        "{} {expect}",
        sim.energy_budget()
    );
    assert!((ycm - 0.5).abs() < 0.01 && (mass / 500.0 - 1.0).abs() < 0.01);
    let drop_at = |name: &str| {
        let scene = Scene::builtin(name).expect("built-in case");
        Simulation::of(&scene, &[Change::Spacing(1e-4)]).expect("valid")
    };
    // Square drop (side 1 mm, σ = 0.072, no walls, no gravity): σ (4 mm − the
    // perimeter of a disc of the square's area compressed by the density limit).
    let sim = drop_at("square_droplet");
    let least = 2.0 * (std::f64::consts::PI * 1e-6 / (1.0 + DENSITY_LIMIT)).sqrt();
    let expect = 0.072 * (4e-3 - least);
    assert!(
        (sim.energy_budget() / expect - 1.0).abs() < 1e-9,
        "{}",
        sim.energy_budget()
    );
    // Oscillating drop: the perturbed circle's perimeter, integrated numerically, is
    // 2πR (1 + ε²n²/4 + O(ε⁴)) for r = R(1 + ε cos nθ), its area πR²(1 + ε²/2) (the
    // O(ε⁴) term is 0.1% of the budget here).
    let sim = drop_at("oscillating_droplet");
    let (r, e) = (0.5642e-3, 0.05);
    let pi = std::f64::consts::PI;
    let area = pi * r * r * (1.0 + 0.5 * e * e);
    let expect =
        0.072 * (2.0 * pi * r * (1.0 + e * e) - 2.0 * (pi * area / (1.0 + DENSITY_LIMIT)).sqrt());
    assert!(
        (sim.energy_budget() / expect - 1.0).abs() < 3e-3,
        "{} {expect}",
        sim.energy_budget()
    );
}

#[test]
fn a_fluid_gaining_more_energy_than_it_could_release_diverges() {
    // The oscillating drop, set moving at 1 m/s as a whole (well below c0 = 3.9 m/s,
    // no particle compressed): its kinetic energy, ½ M v² = 5e-4 J/m, is 22 times the
    // 2.3e-5 J/m its shape could release. Nothing in the state fails a particle test,
    // so only the energy check can stop it, naming the fastest particle.
    let scene = Scene::builtin("oscillating_droplet").expect("built-in case");
    let mut sim = Simulation::of(&scene, &[]).expect("valid");
    let nf = sim.state.d.n_fluid;
    for v in &mut sim.state.d.v[..nf] {
        *v = Vector2::new(1.0, 0.0);
    }
    let e = sim.step().expect_err("kinetic energy far over budget");
    let msg = e.to_string();
    assert_eq!(e.field, "speed");
    assert!(
        msg.contains("kinetic energy") && msg.contains("J/m"),
        "{msg}"
    );
    assert!((e.value - 1.0).abs() < 0.05, "{msg}");
    // and at rest the same drop steps on
    let mut sim = Simulation::of(&scene, &[]).expect("valid");
    for _ in 0..20 {
        sim.step().expect("a drop at rest is within its budget");
    }
}

/// Kinetic plus Tait internal energy of the fluid, J/m: Σ m (½|v|² + e(ρ)) with
/// e(ρ) = ∫ p/ρ² dρ from ρ0 = (B/ρ0)[(ρ/ρ0)^(γ−1)/(γ−1) + ρ0/ρ − γ/(γ−1)].
fn acoustic_energy(sim: &Simulation) -> f64 {
    let eos = sim.model.eos;
    let (b, g, r0) = (eos.b(), Tait::GAMMA, eos.rho0);
    let nf = sim.state.d.n_fluid;
    (0..nf)
        .map(|i| {
            let r = sim.state.d.rho[i];
            let e = b / r0 * ((r / r0).powf(g - 1.0) / (g - 1.0) + r0 / r - g / (g - 1.0));
            sim.state.d.mass[i] * (0.5 * sim.state.d.v[i].norm_squared() + e)
        })
        .sum()
}

#[test]
fn verlet_keeps_the_acoustic_energy_that_predictor_corrector_amplifies() {
    // A free 0.2 m square of fluid (400 particles, no walls, no gravity) set moving
    // with random velocities of up to 0.1 m/s (c0 = 10 m/s) and nothing to dissipate
    // (no viscosity of either kind, no density diffusion): every acoustic mode is
    // excited, and the kinetic plus internal energy is what the semi-discrete
    // equations keep. Störmer–Verlet's energy error stays bounded, of order (ω dt)²
    // (measured over 0.2 s: −0.2% at CFL 0.4, +1.4% at CFL 0.8); the predictor–
    // corrector's grows by a factor 1 + O((ω dt)⁴) per step (measured: ×1.11 at CFL
    // 0.2, ×30 at 0.4, diverged within 17 steps at 0.8).
    let text = r#"
name = "acoustic"
[[fluid]]
shape = "rectangle"
min = [0.0, 0.0]
max = [0.2, 0.2]
[material]
density = 1000.0
sound_speed = 10.0
[physics]
artificial_viscosity = 0.0
density_diffusion = 0.0
[method]
scheme = "sph"
spacing = 0.01
[time]
end = 0.2
cfl = CFL
integrator = "INT"
[output]
frame_interval = 0.01
"#;
    let run = |integrator: &str, cfl: f64| -> Option<f64> {
        let t = text
            .replace("CFL", &cfl.to_string())
            .replace("INT", integrator);
        let scene = Scene::parse(&t, crate::scene::Source::Builtin("acoustic")).unwrap();
        let mut sim = Simulation::of(&scene, &[]).expect("valid");
        let nf = sim.state.d.n_fluid;
        let mut rng = crate::rng::SplitMix64::new(3);
        for v in &mut sim.state.d.v[..nf] {
            *v = Vector2::new(rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1));
        }
        sim.evaluate();
        let e0 = acoustic_energy(&sim);
        while sim.time() < 0.2 {
            sim.step().ok()?;
        }
        Some(acoustic_energy(&sim) / e0)
    };
    // Verlet within 1% at CFL 0.4 and 3% at 0.8 (measured −0.2% and +1.4%): a bounded
    // error; a growing one (the predictor-corrector's) passes these within tens of steps
    let v4 = run("verlet", 0.4).expect("verlet at CFL 0.4 is stable");
    assert!((v4 - 1.0).abs() < 0.01, "verlet, CFL 0.4: E/E0 = {v4}");
    let v8 = run("verlet", 0.8).expect("verlet at CFL 0.8 is stable");
    assert!((v8 - 1.0).abs() < 0.03, "verlet, CFL 0.8: E/E0 = {v8}");
    // the same test sees the predictor–corrector's growth
    let pc = run("predictor_corrector", 0.4).unwrap_or(f64::INFINITY);
    assert!(pc > 2.0, "predictor-corrector, CFL 0.4: E/E0 = {pc}");
}

#[test]
fn a_failure_names_tension_compression_or_a_separated_particle() {
    // One particle in the middle of the resting dam-break column (a full support of
    // neighbours) given 0.7ρ0, then 1.3ρ0: both are outside the weakly-compressible
    // range, and the cause must say which way.
    let scene = Scene::builtin("dam_break").expect("built-in case");
    let mut sim = Simulation::of(&scene, &[Change::Spacing(0.04)]).expect("valid");
    let nf = sim.state.d.n_fluid;
    let k = nearest(&sim, Vector2::new(0.25, 0.5));
    sim.check().expect("the column at rest passes");
    for (factor, word) in [(0.7, "tension"), (1.3, "compression")] {
        sim.state.d.rho[k] = factor * 1000.0;
        let e = sim.check().expect_err("outside the density range");
        assert_eq!((e.field, e.particle), ("density", sim.state.id[k] as usize));
        assert!(e.cause.contains(word), "{factor}: {}", e.cause);
    }
    sim.state.d.rho[k] = 1000.0;
    // faster than sound: in the bulk, c0 is named; a corner particle (too few
    // neighbours for the density test) at half ρ0 is named as separated, in tension
    let c0 = sim.model.eos.c0;
    let corner = (0..nf)
        .min_by_key(|&i| sim.ws.nb.of(i).len())
        .expect("fluid");
    assert!(sim.ws.nb.of(corner).len() < sim.bulk_neighbours());
    for (i, rho, word) in [(k, 1000.0, "sound speed"), (corner, 500.0, "separated")] {
        sim.state.d.rho[i] = rho;
        sim.state.d.v[i] = Vector2::new(2.0 * c0, 0.0);
        let e = sim.check().expect_err("faster than sound");
        assert_eq!((e.field, e.particle), ("speed", sim.state.id[i] as usize));
        assert!(e.cause.contains(word), "{}", e.cause);
        sim.state.d.rho[i] = 1000.0;
        sim.state.d.v[i] = Vector2::zeros();
    }
}

#[test]
fn particles_over_a_wall_top_are_not_counted_as_through_the_wall() {
    // The tank (3.0 m × 1.5 m) is open at the top: spray that flies over a side
    // wall lands outside it without any leak. Particle 0 flies over the right wall
    // and falls beside it (overtopped); particle 1 appears beside the wall below its
    // top, as a leak through the wall would (escaped); particle 2 flies over the top
    // and falls back into the tank, then goes through the wall (escaped: the flag
    // clears once back inside).
    let mut sim = coarse_dam_break(None);
    let slot = slot_of_id(&sim.state.id);
    let put = |sim: &mut Simulation, id: usize, x: f64, y: f64| {
        sim.state.d.x[slot[id]] = Vector2::new(x, y);
        sim.track_tank();
    };
    put(&mut sim, 0, 2.9, 1.6);
    put(&mut sim, 0, 3.1, 1.6);
    put(&mut sim, 0, 3.1, 1.0);
    put(&mut sim, 1, 3.1, 1.0);
    put(&mut sim, 2, 3.1, 1.6);
    put(&mut sim, 2, 2.9, 1.0);
    put(&mut sim, 2, 3.1, 1.0);
    let m = sim.metrics(&slot_of_id(&sim.state.id));
    assert_eq!(
        (m.get("overtopped"), m.get("escaped")),
        (Some(1.0), Some(2.0))
    );
}

#[test]
fn verlet_lists_always_hold_every_pair_within_the_support() {
    // The lists are rebuilt only when a pair's separation may have shrunk by more than
    // the skin since the last search (the smaller of the two largest displacements
    // added and the diagonal of the displacements' box); between rebuilds every fluid
    // pair closer than the
    // kernel's support must still be listed (a missing pair silently drops a force).
    // Coarse dam break through the collapse and the surge (fast, uneven motion),
    // checked against a brute-force search after every step; the kernel is switched
    // once to the wider quintic spline mid-run.
    let mut sim = coarse_dam_break(Some(Scheme::Sph));
    let mut rebuilds = 0;
    let mut last = Neighbours::default();
    for step in 0..600 {
        if step == 300 {
            sim.apply(Change::Kernel(Kernel::QuinticSpline))
                .expect("live");
        }
        sim.step().expect("the coarse dam break is stable");
        if sim.ws.nb != last {
            rebuilds += 1;
            last = sim.ws.nb.clone();
        }
        let support = sim.settings.kernel.support(sim.settings.h());
        let nf = sim.state.d.n_fluid;
        for i in 0..nf {
            let listed = sim.ws.nb.of(i);
            for j in 0..sim.state.d.x.len() {
                if j != i && (sim.state.d.x[i] - sim.state.d.x[j]).norm() < support {
                    assert!(
                        listed.contains(&(j as u32)),
                        "step {step}: pair ({i}, {j}) within the support but not listed"
                    );
                }
            }
        }
    }
    // the skin does save searches (and the test saw several rebuilds)
    assert!(
        rebuilds > 5 && rebuilds < 600,
        "{rebuilds} rebuilds in 600 steps"
    );
    assert!(sim.time() > 0.1, "t = {}", sim.time());
}

#[test]
fn spray_that_fell_beyond_the_walls_reach_is_frozen_and_leaks_are_not() {
    // Particle 0 flies over the right wall and falls beyond the reach of its wall
    // particles: it leaves the flow, frozen where it is, still counted overtopped.
    // Particle 1 appears equally far out without having passed over a wall (as a
    // leak would): it stays in the flow and counts as escaped. Particle 2 went over
    // the top but is still beside the wall, within its reach: not frozen yet.
    let mut sim = coarse_dam_break(None);
    let slot = slot_of_id(&sim.state.id);
    let put = |sim: &mut Simulation, id: usize, x: f64, y: f64| {
        sim.state.d.x[slot[id]] = Vector2::new(x, y);
        sim.state.d.v[slot[id]] = Vector2::new(1.0, -2.0);
        sim.track_tank();
    };
    put(&mut sim, 0, 2.9, 1.6);
    put(&mut sim, 0, 3.1, 1.6);
    put(&mut sim, 0, 3.6, 0.5);
    put(&mut sim, 1, 3.6, 0.3);
    put(&mut sim, 2, 3.05, 1.6);
    put(&mut sim, 2, 3.05, 1.2);
    let tank = sim.book.tank.as_ref().expect("a tank");
    assert!(tank.has_left(0) && !tank.has_left(1) && !tank.has_left(2));
    assert_eq!(tank.left(), 1);
    let m = sim.metrics(&slot_of_id(&sim.state.id));
    assert_eq!(
        (m.get("overtopped"), m.get("escaped")),
        (Some(2.0), Some(1.0))
    );
    // (the positions set by hand need a new neighbour search)
    sim.ws.built_at.clear();
    sim.evaluate();
    sim.step().expect("one step");
    let slot = slot_of_id(&sim.state.id);
    assert_eq!(sim.state.d.x[slot[0]], Vector2::new(3.6, 0.5));
    assert_eq!(sim.state.d.v[slot[0]], Vector2::zeros());
    assert_ne!(
        sim.state.d.x[slot[1]],
        Vector2::new(3.6, 0.3),
        "a leak keeps moving"
    );
    assert_ne!(
        sim.state.d.x[slot[2]],
        Vector2::new(3.05, 1.2),
        "spray within reach moves"
    );
}

#[test]
fn a_small_cluster_in_flight_flies_ballistically() {
    // Three particles taken out of the column, put in mid-air far from the fluid and
    // the walls, flying apart with a 10% density deficit (a tension of −30 kPa): a
    // spray cluster, so it moves as one body at its centre-of-mass velocity v0
    // (here (0, 0.2) m/s) and gravity alone accelerates it — leapfrog integrates a
    // constant acceleration exactly, so each particle follows x0 + v0 t + ½ g t² to
    // rounding — and its density is held at ρ0. Left to SPH the tension would pull
    // the particles together; free of each other they would fly apart.
    let mut sim = coarse_dam_break(None);
    let rho0 = sim.model.eos.rho0;
    let g = sim.model.gravity.expect("gravity");
    let slot = slot_of_id(&sim.state.id);
    let start: Vec<(Vector2<f64>, Vector2<f64>)> = (0..3)
        .map(|k| {
            let k = k as f64;
            (
                Vector2::new(1.5 + 0.04 * k, 1.0),
                Vector2::new(0.5 * (k - 1.0), 0.2),
            )
        })
        .collect();
    for (id, &(x, v)) in start.iter().enumerate() {
        sim.state.d.x[slot[id]] = x;
        sim.state.d.v[slot[id]] = v;
        sim.state.d.rho[slot[id]] = 0.9 * rho0;
    }
    sim.ws.built_at.clear();
    sim.evaluate();
    for _ in 0..40 {
        sim.step().expect("a step");
    }
    let (t, slot) = (sim.state.time, slot_of_id(&sim.state.id));
    assert_eq!(sim.ws.spray.members().len(), 3);
    // (the particles' masses differ a little: they came from different depths)
    let m: Vec<f64> = (0..3).map(|id| sim.state.d.mass[slot[id]]).collect();
    let v0 = (0..3).map(|id| start[id].1 * m[id]).sum::<Vector2<f64>>() / m.iter().sum::<f64>();
    assert!((v0 - Vector2::new(0.0, 0.2)).norm() < 1e-3);
    for (id, &(x0, _)) in start.iter().enumerate() {
        let k = slot[id];
        assert!(sim.ws.spray.is_spray(k));
        let want = x0 + v0 * t + g * (0.5 * t * t);
        assert!(
            (sim.state.d.x[k] - want).norm() < 1e-12,
            "particle {id} at {:?}, ballistic {want:?}",
            sim.state.d.x[k]
        );
        assert!((sim.state.d.v[k] - (v0 + g * t)).norm() < 1e-12);
        assert_eq!(sim.state.d.rho[k], rho0);
    }
}

#[test]
fn term_accelerations_add_up_to_the_engines_and_leave_it_untouched() {
    // Every term the scene models appears once, their sum is the acceleration the
    // fused sweep gives at the same state (to rounding: the split passes add in
    // another order), and the probe leaves the run as it was. Checked on the dam
    // break (walls, gravity; sph's symmetric pressure and fpm's corrected one) and
    // on the coarse oscillating drop (kgf, surface tension, no gravity).
    let drop = Simulation::of(
        &Scene::builtin("oscillating_droplet").expect("built-in case"),
        &[Change::Spacing(5e-5)],
    )
    .expect("valid");
    let cases = [
        (
            coarse_dam_break(Some(Scheme::Sph)),
            vec!["pressure", "viscosity", "gravity"],
        ),
        (
            coarse_dam_break(None),
            vec!["viscosity", "pressure", "gravity"],
        ),
        (drop, vec!["viscosity", "pressure", "surface_tension"]),
    ];
    for (mut sim, names) in cases {
        for _ in 0..5 {
            sim.step().expect("a few steps do not diverge");
        }
        let before = sim.state.rates.acc.clone();
        let terms = sim.term_accelerations();
        assert_eq!(
            sim.state.rates.acc, before,
            "the probe must not change the run"
        );
        // the fused evaluation at the same state (the step's own used its predicted
        // velocity)
        let mut fused = sim.clone();
        fused.evaluate();
        let acc = fused.state.rates.acc;
        let got: Vec<&str> = terms.iter().map(|(n, _)| *n).collect();
        assert_eq!(got, names);
        let scale = acc.iter().map(|a| a.norm()).fold(0.0, f64::max);
        for (i, a) in acc.iter().enumerate() {
            let sum: Vector2<f64> = terms.iter().map(|(_, t)| t[i]).sum();
            assert!(
                (sum - a).norm() <= 1e-9 * scale,
                "particle {i}: {sum} vs {a}"
            );
        }
    }
}

#[test]
fn a_picked_particles_neighbours_are_the_particles_of_the_frame_within_its_support() {
    // The panel draws a picked particle's neighbours at their places in a frame (fluid
    // by id, walls by index): after a spatial sort has permuted the state (every 100
    // steps), they must be exactly the frame's particles within the support.
    let mut sim = coarse_dam_break(Some(Scheme::Fpm));
    for _ in 0..150 {
        sim.step().expect("the coarse dam break is stable");
    }
    let frame = sim.frame(crate::fields::FieldSet::NONE, false);
    let support = sim.settings.kernel.support(sim.settings.h());
    for id in [0u32, 7, 100, (frame.len() - 1) as u32] {
        let (mut fluid, mut walls) = sim.neighbours_of_particle(id);
        fluid.sort_unstable();
        walls.sort_unstable();
        let at = frame.position[id as usize];
        let near = |xs: &[nalgebra::Vector2<f64>]| -> Vec<u32> {
            (0..xs.len() as u32)
                .filter(|&j| (xs[j as usize] - at).norm() < support)
                .collect()
        };
        assert_eq!(fluid, near(&frame.position), "fluid neighbours of {id}");
        assert_eq!(walls, near(&frame.walls), "wall neighbours of {id}");
    }
}

#[test]
fn the_walls_split_in_two_give_what_one_piece_gives() {
    // The wall update splits the wall particles in two where their work is halved
    // and fills each part on its own thread: each part must land at its own wall
    // particles. The dam break at its own Δx (5,000 fluid particles) after a step, on
    // two threads against one, bit for bit, with walls beside the fluid (p > 0) on both
    // sides of the split.
    let scene = Scene::builtin("dam_break").expect("built-in case");
    let mut sim = Simulation::of(&scene, &[]).expect("valid");
    sim.step().expect("one step");
    let mut on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a pool");
        let (eos, gravity) = (sim.model.eos, sim.model.gravity);
        let nf = sim.state.d.n_fluid;
        // the walls' entries cleared first: each run must write every one of them
        for a in [
            &mut sim.state.d.p,
            &mut sim.state.d.rho,
            &mut sim.state.d.mass,
        ] {
            a[nf..].fill(f64::NAN);
        }
        let (f, out) = sim.state.d.wall_update(
            sim.settings.kernel,
            &sim.ws.nb,
            sim.settings.backend(),
            sim.space,
        );
        let mid = pool.install(|| {
            let mid = crate::physics::walls::split(&f);
            crate::physics::walls::update(&f, &eos, gravity, out);
            mid
        });
        let d = &sim.state.d;
        let walls: Vec<_> = (nf..d.x.len())
            .map(|w| (d.p[w], d.rho[w], d.mass[w]))
            .collect();
        (mid, walls)
    };
    let ((none, one), (mid, two)) = (on(1), on(2));
    assert_eq!(none, None);
    let mid = mid.expect("enough work to split") - sim.state.d.n_fluid;
    let pressed = |w: &[(f64, f64, f64)]| w.iter().filter(|(p, _, _)| *p > 0.0).count();
    let (a, b) = one.split_at(mid);
    assert!(
        pressed(a) > 0 && pressed(b) > 0,
        "{} {}",
        pressed(a),
        pressed(b)
    );
    // every entry written, the mass ρ V
    let d = &sim.state.d;
    for (k, &(p, rho, mass)) in one.iter().enumerate() {
        let w = d.n_fluid + k;
        assert!(p >= 0.0 && rho > 0.0, "wall {w}: p {p}, ρ {rho}");
        assert_eq!(mass.to_bits(), (rho * d.volume[w]).to_bits(), "wall {w}");
    }
    let bits = |w: &[(f64, f64, f64)]| {
        w.iter()
            .map(|(p, r, m)| (p.to_bits(), r.to_bits(), m.to_bits()))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&one), bits(&two));
}

#[test]
fn the_selection_four_at_a_time_gives_one_at_a_times_bits() {
    // fpm's and kgf's corrected pressure: particles solved four at a time (AVX2) must
    // get what one at a time gives, each its own, with the symmetric particles between
    // them and a last group of fewer than four. The dam break at its own Δx after a few
    // steps (the table holds the last force sweep's sums), every third particle taken
    // as symmetric.
    if !crate::testing::require_lanes("the_selection_four_at_a_time_gives_one_at_a_times_bits") {
        return;
    }
    for scheme in [Scheme::Fpm, Scheme::Kgf] {
        let scene = Scene::builtin("dam_break").expect("built-in case");
        let mut sim = Simulation::of(&scene, &[Change::Scheme(scheme)]).expect("valid");
        for _ in 0..5 {
            sim.step().expect("a few steps");
        }
        let nf = sim.state.d.n_fluid;
        let f = sim.state.d.fields(
            sim.settings.kernel,
            &sim.ws.nb,
            sim.settings.backend(),
            sim.space,
        );
        let approx = sim.settings.approximation();
        let symmetric: Vec<bool> = (0..nf).map(|i| i % 3 == 0).collect();
        let sums = crate::physics::pairs::TableSums(&sim.ws.table);
        let run = |wide: bool| {
            let backend = if wide {
                crate::lanes::Backend::best()
            } else {
                crate::lanes::Backend::Plain
            };
            let mut acc = vec![nalgebra::Vector2::zeros(); nf];
            let fallbacks = crate::physics::pressure::select(
                &f,
                &sim.ws.packed,
                &approx,
                &symmetric,
                &sums,
                &mut acc,
                backend,
            );
            let bits: Vec<_> = acc.iter().map(|a| (a.x.to_bits(), a.y.to_bits())).collect();
            (fallbacks, bits)
        };
        let (one, four) = (run(false), run(true));
        // the corrected particles' accelerations are there (not all zero)
        assert!(one.1.iter().filter(|&&(x, y)| x != 0 || y != 0).count() > nf / 2);
        assert_eq!(one, four, "{scheme:?}");
    }
}

#[test]
fn the_steps_fused_end_gives_the_limits_the_state_gives() {
    // Without split terms the Verlet step ends in one loop over the particles that also
    // finds the next step's largest speed and acceleration (`Simulation::verlet`). The
    // time step each next step takes is the one the limits give from the state itself,
    // bit for bit (the acoustic limit moves in its last digits as the column starts to
    // fall), on one thread and on two (5,000 particles: the loop in two halves).
    let scene = Scene::builtin("dam_break").expect("built-in case");
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a pool");
        pool.install(|| {
            let mut sim = Simulation::of(&scene, &[]).expect("valid");
            let mut seen = std::collections::BTreeSet::new();
            for _ in 0..30 {
                let fresh = sim.time_step();
                let info = sim.step().expect("a step");
                assert_eq!(
                    (info.dt.to_bits(), info.limit),
                    (fresh.dt.to_bits(), fresh.limit),
                    "{threads} threads, step {}",
                    sim.state.step
                );
                assert!(sim.ws.maxima.is_some(), "the step's end kept its maxima");
                seen.insert(info.dt.to_bits());
            }
            assert!(seen.len() > 1, "the time step changed over the steps");
        });
    }
}

#[test]
fn spray_that_falls_beyond_the_walls_reach_in_a_step_is_frozen_by_it() {
    // The step's fused end records the tank's changes (`Tank::change`) and applies
    // them: particle 0, put over the right wall's top and stepped, is over the top;
    // put beyond the walls' reach below it and stepped again, it has left the flow and
    // that step froze it (no velocity) and checked the state after the freeze.
    let mut sim = coarse_dam_break(None);
    let put = |sim: &mut Simulation, x: f64, y: f64| {
        let k = slot_of_id(&sim.state.id)[0];
        sim.state.d.x[k] = Vector2::new(x, y);
        sim.state.d.v[k] = Vector2::new(1.0, -2.0);
        // the state changed by hand: evaluated afresh, as a change of settings would
        sim.evaluate();
        sim.step().expect("a step");
        k
    };
    put(&mut sim, 3.1, 1.6);
    let tank = sim.book.tank.as_ref().expect("a tank");
    assert!(!tank.has_left(0) && tank.left() == 0);
    let k = put(&mut sim, 3.6, 0.5);
    let tank = sim.book.tank.as_ref().expect("a tank");
    assert!(tank.has_left(0) && tank.left() == 1);
    assert_eq!(sim.state.d.v[k], Vector2::zeros());
    assert!(
        sim.ws.maxima.is_none(),
        "the freeze changed what the maxima read"
    );
}

#[test]
fn a_step_that_sends_a_particle_past_the_sound_speed_stops_naming_it() {
    // The step's fused end runs the checks' tests on each particle as it kicks it: a
    // particle in the bulk set moving at twice c0 stops the step, named with its speed,
    // as the check of the state names it; without it the same state steps on.
    let mut sim = coarse_dam_break(None);
    let c0 = sim.model.eos.c0;
    let k = nearest(&sim, Vector2::new(0.25, 0.5));
    let mut fast = sim.clone();
    fast.state.d.v[k] = Vector2::new(2.0 * c0, 0.0);
    fast.evaluate();
    let e = fast.step().expect_err("faster than sound");
    assert_eq!((e.field, e.particle), ("speed", fast.state.id[k] as usize));
    assert!(e.value > c0 && e.step == 1, "{e}");
    sim.step().expect("at rest it steps on");
}

#[test]
fn the_steps_energy_check_sums_the_whole_fluids_kinetic_energy() {
    // The step's fused end sums the kinetic energy as it kicks (in the check's two
    // halves): the oscillating drop set moving as a whole with 1.1 times the kinetic
    // energy the check allows diverges at the first step, with 0.9 times it steps on
    // (one step moves its speed by far less than 5%).
    let scene = Scene::builtin("oscillating_droplet").expect("built-in case");
    for (factor, diverges) in [(1.1, true), (0.9, false)] {
        let mut sim = Simulation::of(&scene, &[]).expect("valid");
        let nf = sim.state.d.n_fluid;
        let m: f64 = sim.state.d.mass[..nf].iter().sum();
        let allowed = ENERGY_FACTOR * sim.energy_budget();
        let speed = (2.0 * factor * allowed / m).sqrt();
        for v in &mut sim.state.d.v[..nf] {
            *v = Vector2::new(speed, 0.0);
        }
        sim.evaluate();
        let r = sim.step();
        assert_eq!(r.is_err(), diverges, "{factor}: {r:?}");
    }
}

#[test]
fn released_scratch_changes_no_step() {
    // A recording's session releases the step's scratch memory before each frame
    // (`Simulation::release_scratch`): the packed particles among it, whose walls'
    // entries a step packs again only when they were released. Ten steps with the
    // scratch released before each are the same, bit for bit, as ten without.
    for scheme in [Scheme::Sph, Scheme::Fpm] {
        let mut kept = coarse_dam_break(Some(scheme));
        let mut released = kept.clone();
        for _ in 0..10 {
            kept.step().expect("a step");
            released.release_scratch();
            released.step().expect("a step");
        }
        let bits = |s: &Simulation| -> Vec<u64> {
            let d = &s.state.d;
            let nf = d.n_fluid;
            let xv = d.x[..nf].iter().chain(&d.v[..nf]).flat_map(|p| [p.x, p.y]);
            xv.chain(d.rho[..nf].iter().copied())
                .map(f64::to_bits)
                .collect()
        };
        assert!(bits(&kept) == bits(&released), "{scheme}");
    }
}
