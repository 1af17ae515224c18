//! The stepping engine against theory and experiment, at spacings that fit CI.
//! (The default-spacing numbers come from `sphlab run` and are reported in the README.)

use sphlab::scene::{Scene, Source};
use sphlab::session::{Session, SessionOptions, Summary};
use sphlab::settings::{Change, Settings};
use sphlab::simulation::Limit;
use sphlab::{Field, FieldSet, Kernel, Scheme, Simulation};

fn scene(text: &str) -> Scene {
    sphlab::load::text(text, Source::Builtin("test")).expect("valid test scene")
}

/// A 0.4 m × 0.4 m water column at rest in a tank of the same width.
fn column(scheme: &str) -> Scene {
    scene(&format!(
        r#"
name = "column"
[[fluid]]
shape = "rectangle"
min = [0.0, 0.0]
max = [0.4, 0.4]
[walls]
min = [0.0, 0.0]
max = [0.4, 0.8]
[material]
density = 1000.0
viscosity = 0.001
[physics]
gravity = [0.0, -9.81]
[method]
scheme = "{scheme}"
spacing = 0.02
[time]
end = 0.5
[output]
frame_interval = 0.05
"#
    ))
}

#[test]
fn a_resting_column_stays_hydrostatic() {
    // Theory: p = ρ0 g (H − y), v = 0. The start is hydrostatic, the walls extrapolate
    // the hydrostatic pressure (Adami et al. 2012) and fpm reproduces a linear pressure
    // exactly, so what remains is the weak compressibility and the wall sampling.
    // Tolerances: spurious speeds below 2% of √(gH) = 1.98 m/s (WCSPH columns settle to
    // ~1% with α = 0.01); pressure within 3% of ρ0 g H RMS over the particles (the
    // particle layer spacing Δx/H = 5% bounds the discrete error of the surface position).
    for scheme in ["sph", "fpm"] {
        let s = column(scheme);
        let mut sim = Simulation::of(&s, &[]).unwrap();
        while sim.time() < 0.5 {
            sim.step().expect("a resting column does not diverge");
        }
        let f = sim.frame(FieldSet::of(&[Field::Pressure]), false);
        let rho_g_h = 1000.0 * 9.81 * 0.4;
        let vmax = f.velocity.iter().map(|v| v.norm()).fold(0.0, f64::max);
        assert!(
            vmax < 0.02 * (9.81f64 * 0.4).sqrt(),
            "{scheme}: spurious speed {vmax}"
        );
        let rms = (f
            .position
            .iter()
            .zip(f.field(Field::Pressure).unwrap())
            .map(|(x, p)| (p - 1000.0 * 9.81 * (0.4 - x.y)).powi(2))
            .sum::<f64>()
            / f.len() as f64)
            .sqrt();
        assert!(
            rms < 0.03 * rho_g_h,
            "{scheme}: hydrostatic RMS error {rms} Pa"
        );
        assert_eq!(f.metrics.get("escaped"), Some(0.0));
    }
}

#[test]
fn dam_break_at_coarse_spacing() {
    // Δx = 0.04 m: 300 particles, 0.6 s (the front table ends at 0.53 s). On Martin &
    // Moyce's own clock (T = 1.19 where the front reaches Z = 1.44) the front is within
    // the session issue's 0.15 even this coarse (measured max |ΔZ| 0.115 sph, 0.124 fpm;
    // 0.118 and 0.107 at the case's 0.01 m). Counted from the release it leads by a near-
    // constant time: max |ΔZ| measured 0.318 (sph) and 0.308 (fpm); the band [0.28, 0.35]
    // is a regression bound, which any change of the front's speed by 0.03 in Z moves
    // out of. The residual height is a bulk quantity resolved even here: within the
    // issue's 0.05 of Martin & Moyce (measured 0.020, 0.025). The fluid volume Σ m/ρ
    // changes only by the weak compressibility (Mach 0.1: density within ~1%; measured
    // at most 0.24%), and no particle crosses a wall.
    for scheme in [Scheme::Sph, Scheme::Fpm] {
        let (_, sum) = run_case(
            "dam_break",
            &[
                Change::Spacing(0.04),
                Change::Scheme(scheme),
                Change::End(0.6),
            ],
        );
        let v = &sum.validation;
        assert_eq!(v["escaped_max"], 0.0, "{scheme}: {v:?}");
        assert_eq!(v["front_anchored_points"], 14.0, "{scheme}: {v:?}");
        assert!(v["front_anchored_max_dz"] <= 0.15, "{scheme}: {v:?}");
        let unshifted = v["front_max_dz"];
        assert!((0.28..=0.35).contains(&unshifted), "{scheme}: {v:?}");
        assert!(v["height_max_dh"] <= 0.05, "{scheme}: {v:?}");
        assert!(v["height_points"] >= 5.0);
        assert!(v["volume_max_relative_change"] <= 0.003, "{scheme}: {v:?}");
        // only the terms a dam break needs were built
        assert!(sum.term_seconds.contains_key("gravity") && sum.term_seconds.contains_key("walls"));
        assert!(!sum.term_seconds.contains_key("surface_tension"));
    }
}

#[test]
fn the_dam_break_runs_to_its_end_with_every_wall_model() {
    // Δx = 0.02 m (1,250 particles) to t = 1.7 s with each wall model: no particle through
    // a wall, and the front on Martin & Moyce's clock within the issue's 0.15 with Adami's
    // walls (measured 0.101 free-slip, 0.101 no-slip: the viscous wall force is small at
    // μ = 1e-3 Pa·s). Dynamic boundary particles give 0.163 here (0.124 at the case's
    // 0.01 m); their bound is a regression bound just above it.
    use sphlab::physics::walls::WallModel;
    for (model, front) in [
        (WallModel::FreeSlip, 0.15),
        (WallModel::NoSlip, 0.15),
        (WallModel::Dynamic, 0.18),
    ] {
        let sum = dam_break_to_its_end(&[Change::Spacing(0.02), Change::Walls(model)]);
        let v = &sum.validation;
        assert_eq!(v["front_anchored_points"], 14.0, "{model}: {v:?}");
        assert!(v["front_anchored_max_dz"] <= front, "{model}: {v:?}");
    }
}

/// Run the built-in case `name` with `changes` to its end time without a divergence;
/// returns the session and the summary.
fn run_case(name: &str, changes: &[Change]) -> (Session, Summary) {
    let s = Scene::builtin(name).unwrap();
    let settings = Settings::new(&s, changes).unwrap();
    let mut session = Session::new(&s, settings, SessionOptions::default());
    let sum = session.run().unwrap();
    assert!(
        session.divergence().is_none(),
        "{name}: {:?}",
        session.divergence()
    );
    (session, sum)
}

/// Run the built-in dam break with `changes` to its end time: no divergence, no particle
/// through a wall. Returns the summary.
fn dam_break_to_its_end(changes: &[Change]) -> Summary {
    let (session, sum) = run_case("dam_break", changes);
    let t = session.simulation().time();
    assert!(t >= 1.7 * (1.0 - 1e-9), "t = {t}");
    let v = &sum.validation;
    assert_eq!(v["escaped_max"], 0.0, "{v:?}");
    sum
}

#[test]
fn the_default_dam_break_runs_to_its_end_with_sph() {
    // The case as shipped (Δx = 0.01 m, the Verlet integrator at CFL 0.8, 1.7 s) with the
    // cheapest scheme, about 15–25 s on 2 cores: late in the run spray can fly over the
    // right wall, and a cluster of two or three particles falling outside once held
    // enough tension to reach the sound speed at t = 1.686 s (the engine now takes spray
    // that fell beyond the walls' reach out of the flow). The run must end without a
    // divergence, with no particle through a wall, the mass unchanged and the residual
    // height within the issue's 0.05 of Martin & Moyce (measured 0.019).
    let sum = dam_break_to_its_end(&[Change::Scheme(Scheme::Sph)]);
    let v = &sum.validation;
    assert!(v["height_max_dh"] <= 0.05, "{v:?}");
    // The front's speed against the experiment. Unshifted, the simulated front leads
    // Martin & Moyce by a near-constant time (max ΔZ 0.47, above the issue's 0.25: the
    // one target missed; the lead grows as Δx is refined, to ΔT ≈ 0.27 at 0.0035 m, see
    // the README). With the time origin fitted, every one of the 15 points must be within
    // the issue's 0.25 (measured 0.083), and the fitted origin must lie before the first
    // observation (T = 0.41): by then the experiment's front had already moved.
    assert_eq!(v["front_points"], 15.0, "{v:?}");
    assert!(v["front_shifted_max_dz"] <= 0.25, "{v:?}");
    assert!(v["front_shift_t"] < 0.41, "{v:?}");
    // On Martin & Moyce's own clock — they set every run's clock to read T = 1.19 at
    // Z = 1.44, not being able to see the release — the front is within the session
    // issue's 0.15 at every other point of the table (measured 0.118, RMS 0.076; the
    // simulated clock reads T = 0.890 there). Unshifted (counted from the release), max
    // |ΔZ| is measured 0.467: the band [0.44, 0.49] is a regression bound that any change
    // of the front's speed by 0.02 in Z leaves.
    assert_eq!(v["front_anchored_points"], 14.0, "{v:?}");
    assert!(v["front_anchored_max_dz"] <= 0.15, "{v:?}");
    assert!((0.44..=0.49).contains(&v["front_max_dz"]), "{v:?}");
    // the fluid volume Σ m/ρ changes only by the weak compressibility (measured at
    // most 0.24%)
    assert!(v["volume_max_relative_change"] <= 0.003, "{v:?}");
}

#[test]
fn the_fpm_dam_break_at_a_coarser_spacing_runs_to_its_end() {
    // The case with its own scheme at Δx = 0.015 m (2,211 particles, about 8–12 s on 2
    // cores). Before spray clusters flew on their own (physics::spray) this run stopped
    // at t = 1.692 s: three particles in flight above the surge held a tension of
    // −280 kPa and orbited each other until one reached the sound speed. The run must
    // end without a divergence, no particle through a wall, the mass unchanged, and
    // spray must have flown (`spray_max`).
    let sum = dam_break_to_its_end(&[Change::Spacing(0.015)]);
    let v = &sum.validation;
    assert!(v["spray_max"] > 0.0, "no spray flew: {v:?}");
}

#[test]
fn oscillating_droplet_has_lambs_period_and_decay() {
    // The case as shipped (Δx = R/22.6, 1,600 particles, 20 ms: about 12 s on 2 cores).
    // Lamb's 2D mode-2 period 2π/ω, ω² = n(n²−1)σ/(ρR³), is 4.055 ms; the issue's
    // tolerance is 5%. The SPH period is long and converges slowly (measured: +6.8% at
    // R/11, +5.3% at R/16, +4.2% here), so a coarser CI test could not hold the issue's
    // bound.
    let (_, sum) = run_case("oscillating_droplet", &[]);
    let v = &sum.validation;
    assert!(v["half_periods"] >= 8.0, "{v:?}");
    assert!(v["period_relative_error"].abs() <= 0.05, "{v:?}");
    // The amplitude must decay at Lamb's viscous rate 2n(n−1)ν/R² = 12.55 1/s within
    // the issue's 25%. Measured +18.9% (14.9 1/s from the extrema over 20 ms; the force
    // split below sums to 12.5). Before the surface-tension delta was normalised where
    // it is sampled (physics::surface_tension) the drop did not decay at all: +0.40 1/s.
    assert!(v["decay_relative_error"].abs() <= 0.25, "{v:?}");
    // without forcing, kinetic + surface energy does not grow: the perimeter estimate of
    // the surface polygon is good to ~0.5% at this resolution
    assert!(v["energy_relative_growth"] <= 0.005, "{v:?}");
    // The decay split by force term (each term's modal acceleration fitted against the
    // mode's amplitude and rate). The viscous term alone must dissipate the mode at
    // Lamb's rate within the issue's 25%: the flow is nearly irrotational, so this is
    // the surface stress the Monaghan–Cleary sum supplies where the kernel is truncated
    // (measured −13%).
    let viscous = v["decay_rate_viscosity"] / v["decay_rate_theory"] - 1.0;
    assert!(viscous.abs() <= 0.25, "{viscous} {v:?}");
    // Surface tension is a force set by the shape alone: over a cycle it must do no net
    // work on the mode, so its share of the decay rate must be small beside Lamb's rate —
    // at most a quarter of it (3.1 1/s), the issue's tolerance on the decay. Measured
    // +0.64 1/s; with the flat lattice's delta |∇c|/S it was −15.1 1/s.
    let st = v["decay_rate_surface_tension"] / v["decay_rate_theory"];
    assert!(st.abs() <= 0.25, "{st} {v:?}");
    // The terms' stiffnesses must give back the period the amplitude shows: a check
    // that every force term is in the split and the projection's normalisation (the
    // modal mass Σ m r²/R² of the compressed, deformed drop against the disc's) is
    // right. 3% allows for the period's resolution from the crossings at 0.1 ms frames
    // and the 2% between the modal mass and the disc's.
    let closure = v["period_from_forces"] / v["period"] - 1.0;
    assert!(closure.abs() <= 0.03, "{closure} {v:?}");
    assert!(
        !sum.term_seconds.contains_key("gravity")
            && sum.term_seconds.contains_key("surface_tension")
    );
    // the Laplace compression within 0.02% (measured −0.832% against −0.833%); momentum
    // drift measured 0.10% of M √(σ/(ρR')): bound 0.2%
    laplace_compression_and_momentum(&sum, 2e-4, 0.002);
}

#[test]
fn the_elliptical_drop_follows_the_exact_ellipse() {
    // Monaghan's (1994) drop as shipped (Δx = 1/40, 5,027 particles, sph, 1,427 steps:
    // about 1 s on 2 cores). The exact semi-major axis at t = 0.0076 s is 1.9445
    // (validation::ellipse, itself tested against Monaghan's table); the issue's
    // tolerance is 1%. Measured from the second moments: −4e-6 at the end and at most
    // 2.2e-4 over the run, so 1e-4 and 5e-4 hold that (an error in the initial pressure
    // of 1% moves it by ~1e-3); the farthest particle's reach + Δx/2, Monaghan's own
    // measure, +0.15% (bound 0.3%, the half-spacing it carries is 0.64%).
    let (_, sum) = run_case("elliptical_drop", &[]);
    let v = &sum.validation;
    assert!((v["semi_major_exact_end"] - 1.9445).abs() < 1e-3, "{v:?}");
    assert!(v["semi_major_end_relative_error"].abs() < 1e-4, "{v:?}");
    assert!(v["semi_major_max_relative_error"] < 5e-4, "{v:?}");
    assert!(
        v["semi_major_extent_end_relative_error"].abs() < 3e-3,
        "{v:?}"
    );
    // free, with symmetric pair forces: momentum stays (measured 0 to print precision)
    assert!(v["momentum_drift"] < 1e-6, "{v:?}");
    // fpm's corrected gradient without a free-surface correction of its own: measured
    // −0.13% at the end (dsph −0.23%, kgf −0.16%), bound 0.2%
    let (_, sum) = run_case("elliptical_drop", &[Change::Scheme(Scheme::Fpm)]);
    let e = sum.validation["semi_major_end_relative_error"];
    assert!(e.abs() < 2e-3, "{e}");
}

#[test]
fn the_drop_in_a_central_field_swings_with_the_exact_period() {
    // The central drop as shipped (Ω = 1 1/s, σ0 = 0.5 1/s, Δx = 0.05, 1,257 particles,
    // three periods: 12,522 steps, about 3 s on 2 cores). The exact period (the ODE's
    // 4.5674 s) and the measured one come from the same crossings: measured +1.0e-4
    // against the issue's 1%, bound 1e-3. The semi-axis along x stays within 3.0% of
    // the exact one over the run (bound 4%); the kinetic + potential energy, kept by the
    // exact flow, falls by 3.7% over the three periods (δ-SPH's dissipation: Antuono et
    // al. 2015 report the same kind of decay), bound 5%, and it must not grow.
    let (_, sum) = run_case("central_drop", &[]);
    let v = &sum.validation;
    assert!((v["period_exact"] - 4.5674).abs() < 1e-3, "{v:?}");
    assert!(v["period_relative_error"].abs() < 1e-3, "{v:?}");
    assert!(v["semi_axis_x_max_relative_error"] < 0.04, "{v:?}");
    let de = v["energy_relative_change"];
    assert!((-0.05..0.0).contains(&de), "{v:?}");
    assert!(
        sum.term_seconds.contains_key("central"),
        "{:?}",
        sum.term_seconds
    );
}

#[test]
fn the_hydrostatic_tank_holds_its_pressure_and_its_surface() {
    // Water at rest (2 m × 1 m, Δx = 0.025 m, 3,200 particles, 2 s: about 1 s with sph,
    // 2 s with fpm on 2 cores), over the last half second. The floor's first wall layer
    // (centres Δx/2 below the floor) against ρ0 g (H + Δx/2): measured +0.70% with sph,
    // +0.22% with fpm, against the issue's 2%; bounds 1% and 0.4%. The fluid's pressure
    // error (L1 / ρ0 g H): measured 0.47% with sph, 0.068% with fpm (its gradient is
    // exact for a linear pressure): bounds 0.6% and 0.1%. The surface stays at H within
    // 0.06% (sph; bound 0.1%), and the kinetic energy left is 3e-5 of M g H (sph; bound
    // 1e-4), 2.4e-8 with fpm (bound 1e-7).
    let (_, sum) = run_case("hydrostatic_tank", &[]);
    let v = &sum.validation;
    assert!(v["floor_pressure_relative_error"].abs() < 0.01, "{v:?}");
    assert!(v["pressure_l1_error"] < 0.006, "{v:?}");
    assert!(v["surface_height_relative_error"].abs() < 1e-3, "{v:?}");
    assert!(v["spurious_kinetic_energy"] < 1e-4, "{v:?}");
    assert_eq!(v["escaped_max"], 0.0, "{v:?}");
    let (_, sum) = run_case("hydrostatic_tank", &[Change::Scheme(Scheme::Fpm)]);
    let v = &sum.validation;
    assert!(v["floor_pressure_relative_error"].abs() < 0.004, "{v:?}");
    assert!(v["pressure_l1_error"] < 0.001, "{v:?}");
    assert!(v["spurious_kinetic_energy"] < 1e-7, "{v:?}");
}

/// A free drop's fluid volume and momentum. The drop starts at ρ0 (p = 0) and its
/// interior settles at the Laplace pressure σ/R, which the Tait equation's slope c0² at
/// ρ0 turns into a compression: ΔV/V = −σ/(R ρ0 c0²) (−0.833% for the oscillating drop,
/// c0 = 3.91 m/s; −0.128% for the square drop, c0 = 10 m/s). The volume at the end must
/// be that within `volume` of the initial volume (measured: −0.832% and −0.129%). The
/// drop is free (no walls, no gravity), so its momentum changes only where the forces are
/// not pairwise antisymmetric — the corrected pressure gradient in the bulk (kgf) and the
/// CSF surface force; the largest drift over the run must stay below `momentum` of the
/// momentum of the drop moving as a whole at its Laplace speed.
fn laplace_compression_and_momentum(sum: &Summary, volume: f64, momentum: f64) {
    let scene = Scene::builtin(&sum.case).unwrap();
    let (r, c0) = (scene.equivalent_radius(), scene.sound_speed());
    let sigma = scene.file.physics.surface_tension.unwrap();
    let theory = -sigma / (r * scene.file.material.density * c0 * c0);
    let v = &sum.validation;
    let dv = v["volume_relative_change"];
    assert!(
        (dv - theory).abs() <= volume,
        "ΔV/V {dv} against {theory}: {v:?}"
    );
    assert!(v["momentum_drift"] <= momentum, "{v:?}");
}

#[test]
fn square_droplet_relaxes_to_a_round_drop_at_the_laplace_pressure() {
    // The case as shipped (Δx = 1 mm/40, h = 2Δx, 1,600 particles, 60 ms, the Verlet
    // integrator at CFL 0.8: about 40–60 s on 2 cores, the longest test; no coarser
    // spacing holds the issue's bounds).
    // Once the square has relaxed (the mode-4 ripple decays as exp(−2n(n−1)νt/R²), 1/e in
    // 13 ms; the case runs 4.6 of those), over the last quarter of the run: the mean
    // curvature of the surface particles within the issue's 2% of 1/R = 1772.5 1/m
    // (measured −0.13%, scatter 2.4%), the interior pressure within 5% of σ/R = 127.6 Pa
    // (measured +1.5%), and the drop round, its mode-4 amplitude below 1% of R at the
    // end and as an RMS over the last quarter (measured 0.05% and 0.27%).
    let (_, sum) = run_case("square_droplet", &[]);
    let v = &sum.validation;
    assert!(v["curvature_relative_error"].abs() <= 0.02, "{v:?}");
    assert!(v["pressure_relative_error"].abs() <= 0.05, "{v:?}");
    assert!(v["mode4_over_radius"] < 0.01, "{v:?}");
    assert!(v["mode4_tail_rms_over_radius"] < 0.01, "{v:?}");
    // without forcing, kinetic + surface energy does not grow (perimeter estimate ~0.5%)
    assert!(v["energy_relative_growth"] <= 0.005, "{v:?}");
    // the Laplace compression within 0.02% (measured −0.129% against −0.128%); the kgf
    // bulk gradient drifts the momentum (measured 2.75% of M √(σ/(ρR'))): bound 4%
    laplace_compression_and_momentum(&sum, 2e-4, 0.04);
}

#[test]
fn divergence_names_particle_field_time_and_cause() {
    let mut s = Scene::builtin("dam_break").unwrap();
    s.file.time.fixed_dt = Some(0.01);
    let mut sim = Simulation::of(&s, &[Change::Spacing(0.05)]).unwrap();
    let mut err = None;
    for _ in 0..200 {
        if let Err(e) = sim.step() {
            err = Some(e);
            break;
        }
    }
    let e = err.expect("a 10 ms step is ~30× the acoustic limit: it must diverge");
    let msg = e.to_string();
    assert!(
        msg.contains(&format!("fluid particle {}", e.particle)),
        "{msg}"
    );
    assert!(msg.contains(e.field) && msg.contains("t = "), "{msg}");
    assert!(
        msg.contains("time.fixed_dt") && msg.contains("acoustic"),
        "{msg}"
    );
}

#[test]
fn scheme_and_kernel_switch_while_running() {
    let s = Scene::builtin("dam_break").unwrap();
    let mut sim =
        Simulation::of(&s, &[Change::Spacing(0.05), Change::Scheme(Scheme::Sph)]).unwrap();
    for _ in 0..20 {
        sim.step().unwrap();
    }
    let f = sim.frame(FieldSet::ALL, false);
    let (surface, first) = (
        f.flags(Field::FreeSurface).unwrap(),
        f.field(Field::FirstError).unwrap(),
    );
    let interior = (0..f.len())
        .filter(|&i| !surface[i])
        .map(|i| first[i])
        .fold(0.0, f64::max);
    assert!(
        interior > 1e-3,
        "sph is not first-order consistent: {interior}"
    );
    sim.apply(Change::Scheme(Scheme::Fpm)).unwrap();
    sim.apply(Change::Kernel(Kernel::QuinticSpline)).unwrap();
    for _ in 0..20 {
        sim.step().unwrap();
    }
    let f = sim.frame(FieldSet::ALL, false);
    assert_eq!(f.approximation.scheme, Scheme::Fpm);
    assert_eq!(f.approximation.kernel, Kernel::QuinticSpline);
    // fpm is exactly first-order consistent wherever it did not fall back
    let (fallback, first, zeroth) = (
        f.flags(Field::Fallback).unwrap(),
        f.field(Field::FirstError).unwrap(),
        f.field(Field::ZerothError).unwrap(),
    );
    for i in 0..f.len() {
        if !fallback[i] {
            assert!(first[i] < 1e-9 && zeroth[i] < 1e-9, "particle {i}");
        }
    }
    assert!(sim.time_step().limit == Limit::Acoustic || sim.time_step().limit == Limit::BodyForce);
}

#[test]
fn after_a_live_switch_the_forces_are_a_fresh_simulations() {
    // The coarse dam break stepped 40 times with the case's fpm and cubic spline, then
    // switched live to kgf with the quintic spline (and, a second time, to sph with the
    // Gaussian, α = 0.05, h = 1.5Δx): the accelerations and density rates the running
    // simulation re-evaluated at the switch must be those of a simulation built afresh
    // with the new settings from the same state (its own neighbour search). Rounding only
    // (1e-9 of the largest): the lists hold the pairs in another order. Without the
    // re-evaluation the old scheme's forces would differ by their whole size.
    let s = Scene::builtin("dam_break").unwrap();
    let mut sim = Simulation::of(&s, &[Change::Spacing(0.04)]).unwrap();
    for _ in 0..40 {
        sim.step().unwrap();
    }
    let switches: [&[Change]; 2] = [
        &[
            Change::Scheme(Scheme::Kgf),
            Change::Kernel(Kernel::QuinticSpline),
        ],
        &[
            Change::Scheme(Scheme::Sph),
            Change::Kernel(Kernel::Gaussian),
            Change::ArtificialViscosity(0.05),
            Change::HFactor(1.5),
        ],
    ];
    for changes in switches {
        let (before, _) = sim.rates();
        let before = before.to_vec();
        for &c in changes {
            sim.apply(c).unwrap();
        }
        let fresh =
            Simulation::from_snapshot(sim.shared_scene(), sim.settings().clone(), &sim.snapshot())
                .unwrap();
        let ((a, d), (b, e)) = (sim.rates(), fresh.rates());
        let scale = b.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let dscale = e.iter().map(|v| v.abs()).fold(0.0, f64::max);
        let moved = a
            .iter()
            .zip(&before)
            .map(|(x, y)| (x - y).norm())
            .fold(0.0, f64::max);
        assert!(moved > 1e-3 * scale, "{changes:?} changed no force");
        for i in 0..a.len() {
            assert!(
                (a[i] - b[i]).norm() <= 1e-9 * scale,
                "{changes:?}: particle {i}"
            );
            assert!(
                (d[i] - e[i]).abs() <= 1e-9 * dscale,
                "{changes:?}: particle {i}"
            );
        }
        for _ in 0..20 {
            sim.step().expect("steps on after the switch");
        }
    }
}

#[test]
fn fused_and_split_pair_sweeps_agree() {
    // The pairwise terms share one sweep by default; --split-terms runs them one by one
    // for per-term timing. Both must compute the same forces: after a step from the
    // same state the velocities and densities agree to rounding (1e-12 relative; a
    // missing or doubled term would differ by its whole size, ≳ 1e-3 here). For the
    // corrected schemes the fused sweep also sums the pressure's moments pair by pair,
    // against the generic scheme code of the split pass.
    let s = Scene::builtin("dam_break").unwrap();
    for scheme in [Scheme::Sph, Scheme::Dsph, Scheme::Fpm, Scheme::Kgf] {
        let over = [Change::Spacing(0.04), Change::Scheme(scheme)];
        let mut fused = Simulation::of(&s, &over).unwrap();
        let mut split = Simulation::of(&s, &over).unwrap();
        split.apply(Change::SplitTerms(true)).unwrap();
        for _ in 0..3 {
            fused.step().unwrap();
            split.step().unwrap();
        }
        let (ts, tf) = (split.term_times().seconds(), fused.term_times().seconds());
        assert!(ts.contains_key("viscosity") && !ts.keys().any(|k| k.contains('+')));
        assert!(tf.keys().any(|k| k.contains('+')) && !tf.contains_key("viscosity"));
        let (a, b) = (
            fused.frame(FieldSet::of(&[Field::Density]), false),
            split.frame(FieldSet::of(&[Field::Density]), false),
        );
        let (da, db) = (
            a.field(Field::Density).unwrap(),
            b.field(Field::Density).unwrap(),
        );
        let vscale = a.velocity.iter().map(|v| v.norm()).fold(0.0, f64::max);
        assert!(vscale > 0.0);
        for i in 0..a.len() {
            assert!(
                (a.velocity[i] - b.velocity[i]).norm() <= 1e-12 * vscale,
                "{scheme}: particle {i} velocity {} vs {}",
                a.velocity[i],
                b.velocity[i]
            );
            assert!(
                (da[i] - db[i]).abs() <= 1e-12 * da[i],
                "{scheme}: particle {i} density"
            );
        }
    }
}

#[test]
fn frames_keep_particle_identity_across_spatial_sorts() {
    // The engine re-sorts its particle slots by cell every SORT_INTERVAL steps; frames
    // must still list particle i as the same particle. Across steps a particle moves
    // by at most |v|max Δt (KDK: Δt times its mid-step speed), whereas a slot mix-up
    // would move "particle i" by up to the column's size.
    let s = Scene::builtin("dam_break").unwrap();
    let mut sim = Simulation::of(&s, &[Change::Spacing(0.04)]).unwrap();
    let interval = sphlab::simulation::SORT_INTERVAL as usize;
    // let the column move first, so that a sort actually reorders
    for _ in 0..(3 * interval - 2) {
        sim.step().unwrap();
    }
    let mut before = sim.frame(FieldSet::NONE, false);
    for _ in 0..4 {
        let info = sim.step().unwrap();
        let after = sim.frame(FieldSet::NONE, false);
        let vmax = before
            .velocity
            .iter()
            .chain(&after.velocity)
            .map(|v| v.norm())
            .fold(0.0, f64::max);
        for i in 0..after.len() {
            let moved = (after.position[i] - before.position[i]).norm();
            assert!(
                moved <= 1.5 * vmax * info.dt + 1e-12,
                "particle {i} jumped {moved} m in one step (|v|max Δt = {})",
                vmax * info.dt
            );
        }
        before = after;
    }
}

#[test]
fn freeing_the_step_scratch_between_steps_changes_nothing() {
    // Before each frame the session frees what a step fills in full before it reads it
    // (the pair table and its sums, the packed particles, the corrected sweep's sums):
    // the next step allocates them again. A run that frees them after every step must
    // end bit for bit where a run that keeps them ends, for every scheme and both
    // integrators; an array a step reads before it writes would change the state (or
    // panic on its length) if it were freed.
    use sphlab::scene::Integrator;
    let s = Scene::builtin("dam_break").unwrap();
    for scheme in [Scheme::Sph, Scheme::Dsph, Scheme::Fpm, Scheme::Kgf] {
        for integrator in [Integrator::Verlet, Integrator::PredictorCorrector] {
            let over = [
                Change::Spacing(0.04),
                Change::Scheme(scheme),
                Change::Integrator(integrator),
            ];
            let mut kept = Simulation::of(&s, &over).unwrap();
            let mut freed = Simulation::of(&s, &over).unwrap();
            for _ in 0..20 {
                kept.step().unwrap();
                freed.step().unwrap();
                freed.release_scratch();
            }
            let fields = FieldSet::of(&[Field::Density, Field::Pressure]);
            let (a, b) = (kept.frame(fields, false), freed.frame(fields, false));
            assert!(a.velocity.iter().any(|v| v.norm() > 0.0));
            assert_eq!(a.position, b.position, "{scheme} {integrator:?}");
            assert_eq!(a.velocity, b.velocity, "{scheme} {integrator:?}");
            assert_eq!(a.fields, b.fields, "{scheme} {integrator:?}");
        }
    }
}

#[test]
fn a_live_switch_to_the_predictor_corrector_steps_on_from_the_current_rates() {
    // The Verlet integrator's force sweep sums no continuity (its own continuity pass
    // gives the density rate), but the predictor–corrector's first step reads the last
    // evaluation's rate: the switch must evaluate the rates at the current state. The
    // step after the switch must equal that of a simulation whose rates were evaluated
    // again at the same state (a kernel "change" to the same kernel forces that), bit
    // for bit; with the stale rate the densities differ at the first step.
    use sphlab::scene::Integrator;
    let s = Scene::builtin("dam_break").unwrap();
    for scheme in [Scheme::Sph, Scheme::Fpm] {
        let over = [Change::Spacing(0.04), Change::Scheme(scheme)];
        let mut a = Simulation::of(&s, &over).unwrap();
        let mut b = Simulation::of(&s, &over).unwrap();
        for _ in 0..10 {
            a.step().unwrap();
            b.step().unwrap();
        }
        let pc = Change::Integrator(Integrator::PredictorCorrector);
        a.apply(pc).unwrap();
        b.apply(pc).unwrap();
        let kernel = b.settings().kernel;
        b.apply(Change::Kernel(kernel)).unwrap();
        a.step().unwrap();
        b.step().unwrap();
        let fields = FieldSet::of(&[Field::Density]);
        let (fa, fb) = (a.frame(fields, false), b.frame(fields, false));
        assert_eq!(fa.fields, fb.fields, "{scheme}");
        assert_eq!(fa.velocity, fb.velocity, "{scheme}");
    }
}

/// Every report a session makes, and the views it is shown (a monitor that asks for a
/// frame at every pause, with the pressure); and a script it drives the session by, as a
/// user at the panel would: at a pause at (run, step), the next stage's commands are sent.
/// The monitor is called on the session's own thread, so the script's timing is the
/// session's, whatever the machine is doing.
#[derive(Clone, Default)]
struct Watch {
    reports: std::sync::Arc<std::sync::Mutex<Vec<sphlab::session::Report>>>,
    views: std::sync::Arc<std::sync::Mutex<Vec<sphlab::session::View>>>,
    script: Vec<((u32, u64), Vec<sphlab::session::Command>)>,
    stage: usize,
    tx: Option<std::sync::mpsc::Sender<sphlab::session::Command>>,
}

impl sphlab::session::Monitor for Watch {
    fn wants(&mut self, r: &sphlab::session::Report) -> Option<sphlab::session::ViewRequest> {
        self.reports.lock().unwrap().push(r.clone());
        let paused = r.status == sphlab::session::Status::Paused;
        if let (true, Some(tx), Some((at, commands))) =
            (paused, &self.tx, self.script.get(self.stage))
            && *at == (r.run, r.step)
        {
            for c in commands {
                tx.send(c.clone()).unwrap();
            }
            self.stage += 1;
        }
        paused.then_some(sphlab::session::ViewRequest {
            fields: FieldSet::of(&[Field::Pressure]),
            pick: None,
        })
    }
    fn show(&mut self, view: sphlab::session::View, _: &sphlab::session::Report) {
        self.views.lock().unwrap().push(view);
    }
}

#[test]
fn live_changes_take_effect_when_they_say_and_a_refusal_says_why() {
    use sphlab::session::Command;
    use sphlab::simulation::Applied;
    // (1) CFL: the acoustic limit cfl·h/(c0 + |v|max) scales with it, at the same state
    let scene = Scene::builtin("dam_break").unwrap();
    let mut sim = Simulation::of(&scene, &[Change::Spacing(0.05)]).unwrap();
    for _ in 0..10 {
        sim.step().unwrap();
    }
    let cfl0 = sim.settings().cfl;
    assert_eq!(cfl0, 0.8, "the case's CFL");
    let before = sim.time_step();
    assert_eq!(before.limit, Limit::Acoustic);
    assert_eq!(sim.apply(Change::Cfl(0.5)).unwrap(), Applied::Live);
    let after = sim.time_step();
    assert_eq!(after.limit, Limit::Acoustic);
    let ratio = after.dt / before.dt;
    assert!((ratio - 0.5 / 0.8).abs() < 1e-15, "dt × {ratio}");
    assert_eq!(sim.step().unwrap().dt, after.dt, "the next step takes it");

    // (2) a session driven as the panel drives it, the next commands sent at each pause
    // (the Watch's script): a spacing (a new layout: at the
    // reset), a refused CFL, five steps; a comparison whose second simulation runs at CFL
    // 0.2, five lockstep steps; the reset with the new spacing, three steps, the end
    let settings = Settings::new(&scene, &[Change::Spacing(0.05)]).unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    tx.send(Command::Pause).unwrap();
    let watch = Watch {
        script: vec![
            (
                (1, 0),
                vec![
                    Command::Apply(Change::Spacing(0.04)),
                    Command::Apply(Change::Cfl(1.5)),
                    Command::Step(5),
                ],
            ),
            (
                (1, 5),
                vec![Command::Compare(vec![Change::Cfl(0.2)]), Command::Step(5)],
            ),
            ((1, 10), vec![Command::Reset, Command::Step(3)]),
            ((2, 3), vec![Command::Stop]),
        ],
        tx: Some(tx),
        ..Watch::default()
    };
    let mut session = Session::new(&scene, settings, SessionOptions::default())
        .with_commands(rx)
        .with_monitor(Box::new(watch.clone()));
    session.run().unwrap();
    let events: Vec<(String, u64)> = session
        .events()
        .iter()
        .map(|e| (e.text.clone(), e.step))
        .collect();
    let find = |s: &str| {
        events
            .iter()
            .find(|(t, _)| t.contains(s))
            .unwrap_or_else(|| panic!("no event {s:?} in {events:?}"))
    };
    // the spacing waits for the reset, and says so
    let (pending, at) = find("spacing = 0.04 at the next reset");
    assert_eq!(*at, 0, "{pending}");
    // the refusal is an event with what is allowed
    let (refused, _) = find("refused");
    assert!(
        refused.contains("CFL") && refused.contains("(0, 1]"),
        "{refused}"
    );
    let reports = watch.reports.lock().unwrap().clone();
    let at_step = |run: u32, step: u64| {
        reports
            .iter()
            .rfind(|r| {
                r.run == run && r.step == step && r.status == sphlab::session::Status::Paused
            })
            .unwrap_or_else(|| panic!("no pause at run {run}, step {step}"))
            .clone()
    };
    let r = at_step(1, 5);
    assert_eq!(r.settings.spacing, 0.05, "not before the reset");
    assert_eq!(r.pending, vec![Change::Spacing(0.04)]);
    assert_eq!(r.settings.cfl, 0.8, "the refused CFL changed nothing");
    // lockstep: each step the smaller of the two steps, the second simulation's at CFL 0.2
    let views = watch.views.lock().unwrap().clone();
    let v = views
        .iter()
        .rfind(|v| v.twin.is_some() && v.frame.step == 10)
        .expect("a view of the comparison at step 10");
    let twin = v.twin.as_ref().unwrap();
    assert_eq!((v.frame.step, v.frame.time), (twin.step, twin.time));
    assert_eq!(twin.limit, Limit::Acoustic);
    assert_eq!(v.frame.limit, Limit::Lockstep);
    assert_eq!(v.frame.dt, twin.dt);
    // CFL 0.2 against the first simulation's 0.8 (at step 5): a quarter of its step, to
    // the change of c0 + |v|max over five steps
    let q = twin.dt / r.dt;
    assert!((q - 0.25).abs() < 0.01, "lockstep dt / own dt = {q}");
    // after the reset: the new spacing, nothing pending, a new layout
    let r2 = at_step(2, 3);
    assert_eq!(r2.settings.spacing, 0.04);
    assert!(r2.pending.is_empty() && r2.compare.is_none());
    let sim = session.simulation();
    assert_eq!(sim.steps(), 3);
    let (n5, n4) = (
        Simulation::of(&scene, &[Change::Spacing(0.05)])
            .unwrap()
            .fluid_particles(),
        sim.fluid_particles(),
    );
    assert!(n4 > n5, "{n4} particles at Δx = 0.04 m, {n5} at 0.05 m");
}

#[test]
fn the_taylor_green_vortex_decays_at_its_exact_rate() {
    // The vortex as shipped (Re = 100, 50², sph, the regular lattice) over its first
    // 0.1 s (170 steps, particles crossing every side): the L1 speed error over the mean
    // exact speed measured 0.31% (bound 0.5%), the velocity's 0.47% (bound 0.7%), the
    // pressure's (each side's mean removed, over the largest exact pressure) 5.3% (bound
    // 7%), and the largest speed's decay rate 3.9% slower than b = −8π²/Re (bound 6%).
    // Later the regular lattice fails at the flow's stagnation points (docs/validation.md:
    // 80% speed error at t = 1 s; the corrected schemes diverge by 0.34 s).
    let s = Scene::builtin("taylor_green").unwrap();
    let settings = Settings::new(&s, &[Change::End(0.1)]).unwrap();
    let mut session = Session::new(&s, settings, SessionOptions::default());
    let sum = session.run().unwrap();
    let v = &sum.validation;
    assert!((v["decay_rate_exact"] + 8.0 * std::f64::consts::PI.powi(2) / 100.0).abs() < 1e-12);
    assert!(v["speed_l1_error_end"] < 0.005, "{v:?}");
    assert!(v["velocity_l1_error_end"] < 0.007, "{v:?}");
    assert!(v["pressure_l1_error_end"] < 0.07, "{v:?}");
    assert!(v["decay_rate_relative_error"].abs() < 0.06, "{v:?}");
    // On the jittered lattice (±10% of Δx, seeded) plain SPH runs the whole second: the
    // speed error measured 13.6% at t = 1 s (bound 16%), the decay 17.9% fast (bound 22%)
    let text = sphlab::scene::BUILTIN
        .iter()
        .find(|b| b.0 == "taylor_green")
        .unwrap()
        .1
        .replace("# perturb = 0.1", "perturb = 0.1");
    let jittered = scene(&text);
    let settings = Settings::new(&jittered, &[]).unwrap();
    let mut session = Session::new(&jittered, settings, SessionOptions::default());
    let sum = session.run().unwrap();
    assert!(session.divergence().is_none());
    let v = &sum.validation;
    assert!(v["speed_l1_error_end"] < 0.16, "{v:?}");
    assert!(
        (0.0..0.22).contains(&v["decay_rate_relative_error"]),
        "{v:?}"
    );
}

#[test]
fn the_periodic_vortex_starts_with_the_exact_accelerations() {
    // At t = 0 the Taylor–Green vortex's acceleration is −∇p/ρ + ν∇²u = −∇p/ρ + b u
    // exactly. The engine's (the start's lattice, its images across the box's sides in
    // the search, minimum-image separations) must match it: within 3% of the largest
    // (measured 2.5% with sph and with fpm: the kernel's smoothing of the pressure's
    // wavelength L/2 over h = 1.3Δx, the same inside as at the sides). And the vortex is
    // the same shifted by half a box along both axes, so a particle at a side must have
    // the acceleration of its twin half a box away in the middle, to round-off: a pair
    // missed or doubled across a side, or an image's wrong sign, breaks that.
    let s = Scene::builtin("taylor_green").unwrap();
    let dx = s.file.method.spacing;
    for scheme in [Scheme::Sph, Scheme::Fpm] {
        let sim = Simulation::of(&s, &[Change::Scheme(scheme)]).unwrap();
        let f = sim.fluid();
        let (acc, _) = sim.rates();
        let k = 2.0 * std::f64::consts::PI;
        let b = -2.0 * 0.01 * k * k;
        let (mut worst, mut scale) = (0.0f64, 0.0f64);
        let cell = |x: f64| ((x / dx) - 0.5).round() as i64;
        let n = (1.0 / dx).round() as i64;
        let slot: std::collections::HashMap<(i64, i64), usize> = (0..f.x.len())
            .map(|i| ((cell(f.x[i].x), cell(f.x[i].y)), i))
            .collect();
        let mut twins = 0;
        for i in 0..f.x.len() {
            let (x, y) = (f.x[i].x, f.x[i].y);
            let u = [
                -(k * x).cos() * (k * y).sin(),
                (k * x).sin() * (k * y).cos(),
            ];
            // ∇p with p = −ρ(cos 2kx + cos 2ky)/4
            let gp = [0.5 * k * (2.0 * k * x).sin(), 0.5 * k * (2.0 * k * y).sin()];
            let exact = [-gp[0] / f.rho[i] + b * u[0], -gp[1] / f.rho[i] + b * u[1]];
            worst = worst.max((acc[i].x - exact[0]).hypot(acc[i].y - exact[1]));
            scale = scale.max(exact[0].hypot(exact[1]));
            let (a, c) = (cell(x), cell(y));
            if a < 3 || c < 3 {
                let twin = slot[&((a + n / 2) % n, (c + n / 2) % n)];
                let d = (acc[i] - acc[twin]).norm();
                assert!(
                    d < 1e-9 * scale,
                    "{scheme:?}: ({x}, {y}) differs by {d} from its twin"
                );
                twins += 1;
            }
        }
        assert!(twins > 200);
        assert!(worst < 0.03 * scale, "{scheme:?}: {worst} of {scale}");
    }
}

#[test]
fn the_velocity_error_field_is_the_velocity_against_the_exact_flow() {
    // The field `velocity_error` (|v − v_exact| per particle, from the case's exact
    // velocity) must be 0 at the vortex's start (to round-off: the start is the exact
    // flow) and, averaged over the particles and divided by the mean exact speed, the
    // case's own `velocity_l1_error` (computed apart, from the fluid's arrays) after a
    // run; NaN in a case without an exact solution.
    let s = Scene::builtin("taylor_green").unwrap();
    let case = sphlab::case::for_scene(&s);
    let exact = Some(case.as_ref());
    let mut sim = Simulation::of(&s, &[]).unwrap();
    let fields = FieldSet::of(&[Field::VelocityError]);
    let f = sim.frame_with(fields, false, exact);
    let e = f.field(Field::VelocityError).unwrap();
    assert!(
        e.iter().all(|v| *v < 1e-12),
        "{:?}",
        e.iter().cloned().fold(0.0, f64::max)
    );
    while sim.time() < 0.05 {
        sim.step().unwrap();
    }
    let f = sim.frame_with(fields, false, exact);
    let e = f.field(Field::VelocityError).unwrap();
    let t = sim.time();
    let mean_exact = f
        .position
        .iter()
        .map(|x| case.exact_velocity(*x, t).unwrap().norm())
        .sum::<f64>()
        / f.len() as f64;
    let field = e.iter().sum::<f64>() / f.len() as f64 / mean_exact;
    let mut m = sphlab::frame::Metrics::default();
    let mut measured = sphlab::case::for_scene(&s);
    measured.measure(&sim, &mut m);
    let l1 = m.get("velocity_l1_error").unwrap();
    assert!(l1 > 1e-4, "the run moved off the exact flow: {l1}");
    assert!((field - l1).abs() < 1e-12 * l1.max(1.0), "{field} {l1}");
    let d = Scene::builtin("dam_break").unwrap();
    let dam = sphlab::case::for_scene(&d);
    let mut sim = Simulation::of(&d, &[Change::Spacing(0.05)]).unwrap();
    let f = sim.frame_with(fields, false, Some(dam.as_ref()));
    assert!(
        f.field(Field::VelocityError)
            .unwrap()
            .iter()
            .all(|v| v.is_nan())
    );
}

/// The dam break with `scheme` stepped to t = 0.1 s (its default spacing, 5,000
/// particles: the column has begun to fall, its surface band and its wall layers are
/// where the issue says the applied operator is least consistent).
fn dam_break_at(scheme: Scheme, until: f64) -> Simulation {
    let scene = Scene::builtin("dam_break").unwrap();
    let mut sim = Simulation::of(&scene, &[Change::Scheme(scheme)]).unwrap();
    while sim.time() < until {
        sim.step().expect("the dam break does not diverge");
    }
    sim
}

/// Per fluid particle: (operator code, pressure_gradient_error, free-surface flag).
fn applied_fields(sim: &mut Simulation) -> Vec<(f64, f64, bool)> {
    let fields = FieldSet::of(&[
        Field::PressureOperator,
        Field::PressureGradientError,
        Field::FreeSurface,
    ]);
    let f = sim.frame(fields, false);
    let (op, e, fs) = (
        f.field(Field::PressureOperator).unwrap(),
        f.field(Field::PressureGradientError).unwrap(),
        f.field(Field::FreeSurface).unwrap(),
    );
    (0..op.len()).map(|k| (op[k], e[k], fs[k] == 1.0)).collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn the_applied_pressure_operator_is_exact_where_corrected_and_not_in_the_band() {
    // fpm's step takes its corrected gradient in the bulk and the symmetric SPH form in
    // the surface band and beside the walls (physics::pressure): on a constant and a
    // linear pressure the corrected one is exact to round-off, the symmetric one is not.
    let mut fpm = dam_break_at(Scheme::Fpm, 0.1);
    let rows = applied_fields(&mut fpm);
    let corrected: Vec<f64> = rows.iter().filter(|r| r.0 == 0.0).map(|r| r.1).collect();
    let symmetric: Vec<f64> = rows.iter().filter(|r| r.0 == 1.0).map(|r| r.1).collect();
    let surface: Vec<f64> = rows.iter().filter(|r| r.2).map(|r| r.1).collect();
    let max = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
    let min = |v: &[f64]| v.iter().cloned().fold(f64::INFINITY, f64::min);
    // measured at t = 0.1 s: 4,256 of 5,000 corrected, their largest error 2.5e-14
    // (round-off; the bound is the issue's); the 744 symmetric ones' median 0.136, the
    // free-surface ones' smallest 0.40
    assert!(
        corrected.len() * 10 > rows.len() * 7,
        "{} corrected",
        corrected.len()
    );
    assert!(max(&corrected) <= 1e-10, "corrected: {:e}", max(&corrected));
    assert!(
        median(symmetric.clone()) >= 0.05,
        "symmetric median {:e}",
        median(symmetric)
    );
    assert!(min(&surface) >= 0.2, "fpm surface {:e}", min(&surface));
    assert!(
        rows.iter().all(|r| r.0 != 2.0),
        "no fallback in the dam break"
    );
    // sph: the symmetric form everywhere; order one at the surface, small but not
    // round-off in the (jittered, moving) interior. Measured: surface smallest 0.37,
    // median 1.17; interior smallest 2.1e-3, median 1.41e-2
    let mut sph = dam_break_at(Scheme::Sph, 0.1);
    let rows = applied_fields(&mut sph);
    assert!(rows.iter().all(|r| r.0 == 1.0));
    let surface: Vec<f64> = rows.iter().filter(|r| r.2).map(|r| r.1).collect();
    let interior: Vec<f64> = rows.iter().filter(|r| !r.2).map(|r| r.1).collect();
    assert!(
        min(&surface) >= 0.2 && median(surface.clone()) >= 0.6,
        "sph surface"
    );
    let m = median(interior.clone());
    assert!((5e-3..5e-2).contains(&m), "sph interior median {m:e}");
    assert!(
        min(&interior) >= 5e-4,
        "sph interior smallest {:e}",
        min(&interior)
    );
}

#[test]
fn the_applied_operator_is_the_steps_own_pressure_term() {
    // The fields run the step's pressure operator with its own choice per particle: on
    // the state's own pressure it gives the step's pressure acceleration (the split
    // sweep's "pressure" term, the same per-particle code; relative 1e-12 for the
    // difference of the term's before and after sums).
    for scheme in [Scheme::Fpm, Scheme::Sph] {
        let sim = dam_break_at(scheme, 0.05);
        let f = sim.fluid();
        let p: Vec<f64> = f.p.iter().chain(sim.wall_pressures()).copied().collect();
        let applied = sim.pressure_operator_on(&p);
        let terms = sim.term_accelerations();
        let Some((_, step)) = terms.iter().find(|(n, _)| *n == "pressure") else {
            panic!(
                "{scheme}: no pressure term in {:?}",
                terms.iter().map(|t| t.0).collect::<Vec<_>>()
            );
        };
        let scale = step.iter().map(|a| a.norm()).fold(0.0, f64::max);
        for (k, (a, _)) in applied.iter().enumerate() {
            assert!(
                (a - step[k]).norm() <= 1e-12 * scale,
                "{scheme}: particle {k}: {a:?} against the step's {:?}",
                step[k]
            );
        }
    }
}

#[test]
fn each_applied_field_follows_its_own_operator() {
    // The continuity term's divergence is the plain SPH difference form for every scheme
    // (physics::continuity); the pressure operator is the scheme's. Switching the scheme
    // from fpm to sph at one state changes the pressure operator only: pressure_gradient_
    // error moves (in fpm's corrected bulk from round-off to SPH's error), divergence_error
    // stays the same bit for bit.
    let fields = FieldSet::of(&[
        Field::PressureOperator,
        Field::PressureGradientError,
        Field::DivergenceError,
        Field::FreeSurface,
    ]);
    let mut sim = dam_break_at(Scheme::Fpm, 0.1);
    let before = sim.frame(fields, false);
    sim.apply(Change::Scheme(Scheme::Sph)).unwrap();
    let after = sim.frame(fields, false);
    let get = |f: &sphlab::Frame, field| f.field(field).unwrap().to_vec();
    let (op, pge0, pge1) = (
        get(&before, Field::PressureOperator),
        get(&before, Field::PressureGradientError),
        get(&after, Field::PressureGradientError),
    );
    let bits = |v: Vec<f64>| v.into_iter().map(f64::to_bits).collect::<Vec<_>>();
    assert_eq!(
        bits(get(&before, Field::DivergenceError)),
        bits(get(&after, Field::DivergenceError)),
        "the divergence's error moved with the pressure operator"
    );
    let moved: Vec<f64> = (0..op.len())
        .filter(|&k| op[k] == 0.0)
        .map(|k| pge1[k] / pge0[k].max(1e-300))
        .collect();
    // measured: the corrected bulk's errors grow from round-off to SPH's, by a median
    // factor of 5.2e12
    let m = median(moved);
    assert!(
        m > 1e10,
        "the pressure operator's error moved by only {m:e}"
    );
    // the divergence's own error, measured at t = 0.1 s: at the free surface at least
    // 0.40 (the missing neighbours), in the interior median 1.1e-2
    let (dv, fs) = (
        get(&before, Field::DivergenceError),
        get(&before, Field::FreeSurface),
    );
    let surface: Vec<f64> = (0..dv.len())
        .filter(|&k| fs[k] == 1.0)
        .map(|k| dv[k])
        .collect();
    let interior: Vec<f64> = (0..dv.len())
        .filter(|&k| fs[k] == 0.0)
        .map(|k| dv[k])
        .collect();
    assert!(
        surface.iter().all(|&e| e >= 0.3),
        "divergence at the surface"
    );
    let m = median(interior);
    assert!(
        (5e-3..3e-2).contains(&m),
        "divergence interior median {m:e}"
    );
}

#[test]
fn on_the_initial_lattice_the_applied_errors_are_the_lattice_sums() {
    // At t = 0 the dam break's column is a square lattice (Δx = 0.01 m, h = 1.3Δx, cubic
    // spline, volumes Δx²): deep inside it every particle's full support is the same
    // lattice, and the applied operators' errors are lattice sums that a few lines here
    // compute independently of the engine, from the kernel's W′(r) alone:
    // - the continuity term's ∇·v of v = A(x − x_i): −Σ V (A x_ij)·x_ij W′/r, against tr A;
    // - the viscous term (Monaghan–Cleary, K = 8, η² = 0.01h²) on v = ((y − y_i)², (x − x_i)²):
    //   Σ V 8 (v_ij·x_ij)/(r² + η²) x_ij W′/r, against ∇²v = (2, 2).
    // (Measured by the engine: 1.308e-2 and 1.367e-1, the same at every deep particle.)
    let scene = Scene::builtin("dam_break").unwrap();
    let mut sim = Simulation::of(&scene, &[]).unwrap();
    let (dx, h) = (0.01, 0.013);
    let kernel = Kernel::CubicSpline;
    let (mut div, mut lap) = (0.0, nalgebra::Vector2::zeros());
    let a = nalgebra::Matrix2::new(0.6, 0.3, -0.2, 0.4);
    for i in -4i32..=4 {
        for j in -4i32..=4 {
            let xij = -nalgebra::Vector2::new(f64::from(i) * dx, f64::from(j) * dx);
            let r = xij.norm();
            if r == 0.0 || r >= kernel.support(h) {
                continue;
            }
            let gw = kernel.dw_dr(r, h, 2) / r;
            div -= dx * dx * (a * xij).dot(&xij) * gw;
            // v_ij = v_i − v_j with v_i = 0 and x_j − x_i = −x_ij
            let vij = -nalgebra::Vector2::new(xij.y * xij.y, xij.x * xij.x);
            lap += xij * (dx * dx * 8.0 * vij.dot(&xij) / (r * r + 0.01 * h * h) * gw);
        }
    }
    let div_error = (div - a.trace()).abs() / a.norm();
    let two = nalgebra::Vector2::new(2.0, 2.0);
    let lap_error = (lap - two).norm() / two.norm();
    let fields = FieldSet::of(&[Field::DivergenceError, Field::LaplacianError]);
    let f = sim.frame(fields, false);
    let (dv, lp) = (
        f.field(Field::DivergenceError).unwrap(),
        f.field(Field::LaplacianError).unwrap(),
    );
    let mut deep = 0;
    for k in 0..f.position.len() {
        let x = f.position[k];
        // at least a support from the column's sides, its top and the floor's walls
        if (0.05..0.45).contains(&x.x) && (0.05..0.9).contains(&x.y) {
            deep += 1;
            // the same sums to rounding: measured within 2.1e-12 relative
            assert!(
                (dv[k] - div_error).abs() <= 1e-10 * div_error,
                "{} against {div_error}",
                dv[k]
            );
            assert!(
                (lp[k] - lap_error).abs() <= 1e-10 * lap_error,
                "{} against {lap_error}",
                lp[k]
            );
        }
    }
    assert!(deep > 1000, "{deep} deep particles");
}

#[test]
fn the_walls_pressure_error_is_the_tanks_wall_metric_particle_by_particle() {
    // The field `pressure_error` at the wall particles is |p_w − ρ0 g (H − y)|, p_w the
    // pressure Adami's wall model extrapolated from the fluid. Averaged over the wall
    // particles the tank's `wall_pressure_l1_error` averages (the first two layers beside
    // and under the column) and divided by ρ0 g H, it must be that metric, computed apart
    // from the simulation's wall arrays; the walls' `pressure` field must be the wall
    // model's pressures, bit for bit; dry wall particles (no fluid within their support)
    // are NaN in both, and the fluid's own `pressure_error` averages to
    // `pressure_l1_error`.
    let s = Scene::builtin("hydrostatic_tank").unwrap();
    let case = sphlab::case::for_scene(&s);
    let mut sim = Simulation::of(&s, &[]).unwrap();
    while sim.time() < 0.3 {
        sim.step().unwrap();
    }
    let fields = FieldSet::of(&[Field::Pressure, Field::PressureError]);
    let f = sim.frame_with(fields, false, Some(case.as_ref()));
    let pressure = f.wall_field(Field::Pressure).unwrap();
    assert_eq!(pressure.len(), f.walls.len());
    let error = f.wall_field(Field::PressureError).unwrap();
    // the wall model's pressures where the fluid sees the wall, NaN (with the error)
    // where it does not
    assert!(
        pressure
            .iter()
            .zip(sim.wall_pressures())
            .zip(error)
            .all(|((a, b), e)| a.to_bits() == b.to_bits() || (a.is_nan() && e.is_nan()))
    );
    assert!(pressure.iter().filter(|p| p.is_finite()).count() > 100);
    let (rho, g, top) = (1000.0, 9.81, 1.0);
    let (d, lo, hi, bottom) = (0.025, 0.0, 2.0, 0.0);
    // the metric's wall particles: below the surface, within 2Δx of the column
    let near: Vec<(_, f64)> = f
        .walls
        .iter()
        .zip(error)
        .filter(|(x, _)| {
            let (dx, dy) = ((lo - x.x).max(x.x - hi).max(0.0), (bottom - x.y).max(0.0));
            x.y < top && dx.hypot(dy) < 2.0 * d
        })
        .map(|(x, e)| (x, *e))
        .collect();
    let nan: Vec<_> = near.iter().filter(|(_, e)| e.is_nan()).collect();
    assert!(nan.is_empty(), "wet wall particles are NaN: {nan:?}");
    let near: Vec<f64> = near.into_iter().map(|(_, e)| e).collect();
    let field = near.iter().sum::<f64>() / near.len() as f64 / (rho * g * top);
    let mut m = sphlab::frame::Metrics::default();
    let mut measured = sphlab::case::for_scene(&s);
    measured.measure(&sim, &mut m);
    let metric = m.get("wall_pressure_l1_error").unwrap();
    assert!((field - metric).abs() < 1e-12, "{field} {metric}");
    // measured at t = 0.3 s: 0.0084 of ρ0 g H (the density noise of the fluid the walls
    // extrapolate; the start is exact). The bound above it excludes the metric's earlier
    // selection, which took in the two corners' diagonal particles the fluid does not
    // see (left at p = 0, each an error of ρ0 g H): 0.0147 with them
    assert!(metric > 0.005 && metric < 0.012, "{metric}");
    let mut dry = f
        .walls
        .iter()
        .zip(error)
        .filter(|(x, _)| x.y < -0.06 && (x.x < -0.06 || x.x > 2.06));
    assert!(dry.clone().count() > 0 && dry.all(|(_, e)| e.is_nan()));
    let fluid = f.field(Field::PressureError).unwrap();
    let l1 = fluid.iter().sum::<f64>() / f.len() as f64 / (rho * g * top);
    let want = m.get("pressure_l1_error").unwrap();
    assert!((l1 - want).abs() < 1e-12, "{l1} {want}");
}

#[test]
fn the_channel_flows_follow_their_series_solutions_with_no_slip_walls() {
    // Morris, Fox & Zhu (1997): the start-up of plane Poiseuille (a body force between
    // plates at rest) and Couette (the top plate sliding) flows, against their sine-series
    // solutions, at the cases' resolution (40 spacings across the channel), with Adami's
    // no-slip walls. Measured: Poiseuille's steady profile 0.62% off (L2 over u_max), its
    // start-up 0.06–0.41% at Morris's four times, the wall shear stress from the profile's
    // quadratic fit 0.68% off; Couette 0.0098% steady, 0.09–0.15% in the start-up, its
    // shear stress 6e-6 off. The bounds sit just above each.
    let (_, p) = run_case("poiseuille", &[]);
    let v = &p.validation;
    assert!(v["profile_l2_error_end"] < 0.0075, "{v:?}");
    for k in 1..=4 {
        assert!(v[&format!("profile_l2_error_t{k}")] < 0.005, "{v:?}");
    }
    assert!(v["wall_shear_stress_relative_error"].abs() < 0.009, "{v:?}");
    let (_, c) = run_case("couette", &[]);
    let v = &c.validation;
    assert!(v["profile_l2_error_end"] < 2e-4, "{v:?}");
    for k in 1..=4 {
        assert!(v[&format!("profile_l2_error_t{k}")] < 0.002, "{v:?}");
    }
    assert!(v["wall_shear_stress_relative_error"].abs() < 1e-4, "{v:?}");
    // free-slip walls hold nothing back: the Poiseuille flow accelerates as a plug
    // (u = F t, 8 u_max by t = 1 s: measured 7.4) and the Couette plate drags nothing
    // (the fluid stays at rest: the error is 1/√3 of U, measured 0.577)
    let free = [Change::Walls(sphlab::physics::walls::WallModel::FreeSlip)];
    let (_, p) = run_case("poiseuille", &free);
    assert!(
        p.validation["profile_l2_error_end"] > 5.0,
        "{:?}",
        p.validation
    );
    let (_, c) = run_case("couette", &free);
    let e = c.validation["profile_l2_error_end"];
    assert!((e - 1.0 / 3f64.sqrt()).abs() < 0.01, "{e}");
    // dynamic boundary particles are seen by the viscous term at their own velocity, 0:
    // the no-slip line moves into the walls and the channel flows as if wider (measured
    // 7.0% too fast a profile, against Adami's walls' 0.62%)
    let dynamic = [Change::Walls(sphlab::physics::walls::WallModel::Dynamic)];
    let (_, p) = run_case("poiseuille", &dynamic);
    let e = p.validation["profile_l2_error_end"];
    assert!(e > 0.05 && e < 0.09, "{e}");
}

#[test]
fn particle_shifting_lifts_the_vortexs_plateau() {
    // The Taylor–Green vortex on its regular 50² lattice with plain SPH: the particles
    // line up along the stagnation streamlines and clump, and by t = 1 s the velocity is
    // 83% off (L1 over the mean exact speed) and the largest speed decays 2.7 times too
    // fast (measured). Shifting them along the concentration gradient after each step
    // (δ⁺-SPH's form) keeps them spread: measured 5.8% and a decay rate 5.9% off.
    let (_, off) = run_case("taylor_green", &[]);
    let (_, on) = run_case("taylor_green", &[Change::Shifting(true)]);
    let (a, b) = (&off.validation, &on.validation);
    assert!(a["velocity_l1_error_end"] > 0.6, "{a:?}");
    assert!(b["velocity_l1_error_end"] < 0.07, "{b:?}");
    assert!(b["decay_rate_relative_error"].abs() < 0.07, "{b:?}");
}

#[test]
fn every_wall_model_holds_the_resting_tank() {
    // The hydrostatic tank with each wall model to its end (2 s): nothing leaks, the
    // surface stays at H, and the floor's first wall layer carries the hydrostatic
    // pressure to within what each model gives (measured, settled over the last half
    // second: +0.70% with Adami's extrapolation, free- or no-slip alike; −2.56% with
    // dynamic boundary particles, whose pressure is their own density's, not the fluid's
    // extrapolated). The fluid's lowest row stays 0.55Δx above the floor with Adami's
    // walls and 0.57Δx with dynamic ones (the lattice's first row starts at 0.5Δx).
    use sphlab::physics::walls::WallModel;
    for (model, floor, gap) in [
        (WallModel::FreeSlip, (0.005, 0.009), (0.54, 0.56)),
        (WallModel::NoSlip, (0.005, 0.009), (0.54, 0.56)),
        (WallModel::Dynamic, (-0.035, -0.018), (0.56, 0.58)),
    ] {
        let (_, sum) = run_case("hydrostatic_tank", &[Change::Walls(model)]);
        let v = &sum.validation;
        assert_eq!(v["escaped_max"], 0.0, "{model}: {v:?}");
        assert!(
            v["surface_height_relative_error"].abs() < 1e-3,
            "{model}: {v:?}"
        );
        let e = v["floor_pressure_relative_error"];
        assert!(e > floor.0 && e < floor.1, "{model}: {e}");
        let g = v["floor_gap"];
        assert!(g > gap.0 && g < gap.1, "{model}: {g}");
    }
}

#[test]
fn no_slip_walls_are_part_of_the_applied_viscous_operator() {
    // `laplacian_error` runs the step's viscous operator: with no-slip walls their pass
    // is part of it, so beside the plates the field differs from the free-slip walls'
    // (where the walls take no part), and away from them (beyond the support) it is the
    // same bit for bit; across the periodic sides it is NaN. At the start, on the lattice.
    use sphlab::physics::walls::WallModel;
    let s = Scene::builtin("poiseuille").unwrap();
    let field = FieldSet::of(&[Field::LaplacianError]);
    let mut no = Simulation::of(&s, &[]).unwrap();
    let mut free = Simulation::of(&s, &[Change::Walls(WallModel::FreeSlip)]).unwrap();
    let (a, b) = (no.frame(field, false), free.frame(field, false));
    let (ea, eb) = (
        a.field(Field::LaplacianError).unwrap(),
        b.field(Field::LaplacianError).unwrap(),
    );
    let (dx, l) = (2.5e-5, 1.0e-3);
    let reach = 3.0 * 1.3 * dx;
    let (mut near, mut far) = (Vec::new(), 0);
    for (k, x) in a.position.iter().enumerate() {
        if ea[k].is_nan() {
            assert!(eb[k].is_nan());
            continue;
        }
        // the nearest wall particle lies Δx/2 beyond the plate
        let wall = x.y.min(l - x.y) + 0.5 * dx;
        if wall >= reach {
            assert_eq!(ea[k].to_bits(), eb[k].to_bits(), "{x:?}");
            far += 1;
        } else {
            near.push((wall / dx, ea[k], eb[k]));
        }
    }
    assert!(far > 100 && !near.is_empty());
    assert!(near.iter().all(|(_, a, b)| a != b), "{near:?}");
    // measured in the first layer: 0.367–0.370 with the no-slip walls' pass, 0.411
    // without it (the walls missing from the sum); 7.3e-3 beyond the walls' reach
    let first: Vec<_> = near.iter().filter(|(y, _, _)| *y < 1.1).collect();
    assert!(
        first
            .iter()
            .all(|(_, a, b)| *a > 0.3 && *a < 0.38 && *b > 0.40 && *b < 0.42)
    );
}
