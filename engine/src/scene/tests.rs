use super::*;

/// A case file's text as a driver reads it (its own fields, its settings and its case
/// checked: see `crate::load`).
fn parse(text: &str) -> Result<Scene, SceneError> {
    crate::load::text(text, Source::Builtin("test"))
}

const MINIMAL: &str = r#"
name = "t"
[[fluid]]
shape = "rectangle"
min = [0.0, 0.0]
max = [0.1, 0.1]
[material]
density = 1000.0
[method]
spacing = 0.01
[time]
end = 0.1
[output]
frame_interval = 0.01
"#;

#[test]
fn builtin_cases_load_and_derive_what_they_should() {
    let d = Scene::builtin("dam_break").unwrap();
    assert_eq!(d.file.method.scheme, Scheme::Fpm);
    // c0 = 10 √(2 g H), H = 1 m
    assert!((d.sound_speed() - 10.0 * (2.0f64 * 9.81).sqrt()).abs() < 1e-9);
    let lay = d.layout(0.01, 1.3);
    assert_eq!(lay.fluid.len(), 50 * 100);
    assert!(!lay.walls.is_empty());
    let s = Scene::builtin("square_droplet").unwrap();
    assert_eq!(s.file.method.scheme, Scheme::Kgf);
    assert!(s.file.physics.gravity.is_none());
    assert!((s.equivalent_radius() - 0.5642e-3).abs() < 1e-7);
    // the square gives c0 explicitly (its corners are sharper than any derived radius)
    assert_eq!(s.sound_speed(), 10.0);
    let mut derived = s.clone();
    derived.file.material.sound_speed = None;
    // derived: Laplace speed √(σ/(ρR)) with R = half the side, times 10
    assert!((derived.sound_speed() - 10.0 * (0.072f64 / (1000.0 * 0.5e-3)).sqrt()).abs() < 1e-9);
    let o = Scene::builtin("oscillating_droplet").unwrap();
    // R bounded by the perturbation's curvature: R0/(1 + n²a) = R0/1.2
    let r = 0.5642e-3 / 1.2;
    assert!((o.sound_speed() - 10.0 * (0.072f64 / (1000.0 * r)).sqrt()).abs() < 1e-9);
    let lay = o.layout(o.file.method.spacing, 1.3);
    let area: f64 = lay.area.iter().sum();
    let r = 0.5642e-3;
    // ring layout reproduces the perturbed disc's area πR²(1 + a²/2) to rounding
    assert!((area / (std::f64::consts::PI * r * r * (1.0 + 0.05 * 0.05 / 2.0)) - 1.0).abs() < 1e-9);
}

#[test]
fn minimal_scene_models_nothing_it_did_not_ask_for() {
    let s = parse(MINIMAL).unwrap();
    assert!(s.file.physics.gravity.is_none() && s.file.physics.surface_tension.is_none());
    assert!(s.file.walls.is_none());
}

#[test]
fn errors_name_the_field_and_the_allowed_range() {
    let cases = [
        (
            MINIMAL.replace("spacing = 0.01", "spacing = -0.01"),
            "method.spacing",
        ),
        (
            MINIMAL.replace("spacing = 0.01", "spacing = nan"),
            "method.spacing",
        ),
        (MINIMAL.replace("end = 0.1", "end = 0.0"), "time.end"),
        (MINIMAL.replace("[time]", "[time]\ncfl = 1.5"), "time.cfl"),
        (
            MINIMAL.replace("[method]", "[method]\nh_factor = 10.0"),
            "method.h_factor",
        ),
        (
            MINIMAL.replace("density = 1000.0", "density = inf"),
            "material.density",
        ),
        (
            MINIMAL.replace("max = [0.1, 0.1]", "max = [0.001, 0.1]"),
            "fluid[0].max",
        ),
        (
            MINIMAL.replace("spacing = 0.01", "spacing = 1e-7"),
            "method.spacing",
        ),
        (
            format!("{MINIMAL}\n[physics]\nsurface_tension = -1.0\n"),
            "physics.surface_tension",
        ),
    ];
    for (text, field) in cases {
        let e = parse(&text).unwrap_err().to_string();
        assert!(
            e.contains(&format!("`{field}`")) && e.starts_with("built-in case test: "),
            "{e}"
        );
    }
    // unknown fields and names are parse errors that name them
    let e = parse(&MINIMAL.replace("[method]", "[method]\nschem = \"fpm\""))
        .unwrap_err()
        .to_string();
    assert!(e.contains("schem"), "{e}");
    let e = parse(&MINIMAL.replace("[method]", "[method]\nscheme = \"fmp\""))
        .unwrap_err()
        .to_string();
    assert!(e.contains("fmp") && e.contains("kgf"), "{e}");
    let e = parse(&MINIMAL.replace("[method]", "[method]\nkernel = 2"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("kernel"), "{e}");
    let e = parse("name = ").unwrap_err().to_string();
    assert!(e.contains("line 1"), "{e}");
    // a fluid outside the tank
    let t = format!("{MINIMAL}\n[walls]\nmin = [0.05, 0.0]\nmax = [1.0, 1.0]\n");
    assert!(parse(&t).unwrap_err().to_string().contains("`walls`"));
    let e = Scene::load(std::path::Path::new("/no/such/case.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("/no/such/case.toml: cannot read"), "{e}");
}

#[test]
fn a_periodic_box_is_checked_where_it_is_written() {
    // the vortex's file with one thing wrong at a time: each error names its field
    let base = crate::scene::BUILTIN
        .iter()
        .find(|b| b.0 == "taylor_green")
        .unwrap()
        .1;
    let bad = |from: &str, to: &str, field: &str| {
        assert!(base.contains(from), "{from}");
        let text = base.replace(from, to);
        let e = crate::load::text(&text, Source::Builtin("test"))
            .unwrap_err()
            .to_string();
        assert!(e.contains(field), "{to}: {e}");
    };
    bad(
        "periodic = [true, true]",
        "periodic = [false, false]",
        "domain.periodic",
    );
    bad(
        "max = [1.0, 1.0]\nperiodic",
        "max = [0.8, 1.0]\nperiodic",
        "domain",
    );
    bad("spacing = 0.02", "spacing = 0.07", "domain.max");
    bad(
        "spacing = 0.02",
        "spacing = 0.03",
        "whole number of spacings",
    );
    bad(
        "[[fluid]]\nshape = \"rectangle\"\nmin = [0.0, 0.0]\nmax = [1.0, 1.0]",
        "[[fluid]]\nshape = \"rectangle\"\nmin = [0.0, 0.0]\nmax = [0.5, 1.0]",
        "fluid",
    );
    bad("speed = 1.0", "speed = -1.0", "initial.speed");
    // the commented jitter, switched on, is a valid case
    let text = base.replace("# perturb = 0.1", "perturb = 0.1");
    assert!(crate::load::text(&text, Source::Builtin("test")).is_ok());
    let text = base.replace("# perturb = 0.1", "perturb = 0.6");
    let e = crate::load::text(&text, Source::Builtin("test"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("fluid[0].perturb"), "{e}");
}

#[test]
fn a_channel_is_checked_field_by_field() {
    // the built-in Couette channel, spoilt one field at a time: each error names the
    // field and says what is allowed
    let base = include_str!("../../../cases/couette.toml");
    assert!(crate::load::text(base, Source::Builtin("test")).is_ok());
    let bad = |from: &str, to: &str, words: &[&str]| {
        assert!(base.contains(from), "{from}");
        let text = base.replace(from, to);
        let e = crate::load::text(&text, Source::Builtin("test"))
            .unwrap_err()
            .to_string();
        for w in words {
            assert!(e.contains(w), "{to}: {e}");
        }
    };
    // walls across the periodic axis
    bad(
        "sides = [\"bottom\", \"top\"]",
        "sides = [\"bottom\", \"top\", \"left\"]",
        &["walls.sides", "periodic along x"],
    );
    // walls longer than the box along it
    bad(
        "[walls]\nmin = [0.0, 0.0]",
        "[walls]\nmin = [-1.0e-4, 0.0]",
        &["walls", "run the box's length"],
    );
    // a plate moving across itself, or a side without a wall moving
    bad(
        "velocity = [2.5e-5, 0.0]",
        "velocity = [2.5e-5, 1.0e-6]",
        &["walls.moving[0].velocity", "slides along itself"],
    );
    bad(
        "side = \"top\"",
        "side = \"left\"",
        &["walls.moving[0]", "no wall"],
    );
    bad("model = \"no_slip\"", "model = \"sticky\"", &["model"]);
}
