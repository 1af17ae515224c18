//! The command line as a user meets it: exit codes and messages.

use std::process::Command;

fn sphlab(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_sphlab"))
        .args(args)
        .current_dir(std::env::temp_dir())
        .output()
        .expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn consistency_runs_and_writes_the_csv() {
    let csv = std::env::temp_dir().join(format!("sphlab-cli-{}.csv", std::process::id()));
    let (code, out, err) = sphlab(&["consistency", "--no-plots", "--csv", csv.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("C0 on uniform particles, h = 1Δx"));
    assert!(out.contains("fpm            C0: exact"), "{out}");
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().count(), 1 + 1280);
    std::fs::remove_file(csv).unwrap();
}

#[test]
fn bad_input_is_one_clear_line_and_exit_code_2() {
    let cases: &[(&[&str], &str)] = &[
        (&["--h-factor", "0"], "--h-factor"),
        (&["--h-factor", "1.0,nan"], "--h-factor"),
        (&["--h-factor", "inf"], "--h-factor"),
        (&["--ratio", "-1"], "--ratio"),
        (&["--ratio", "abc"], "--ratio"),
        (&["--particles", "1"], "--particles"),
        (&["--jitter", "1"], "--jitter"),
        (&["--jitter", "-0.1"], "--jitter"),
        (&["--discontinuity", "2"], "--discontinuity"),
        (&["--scheme", "fmp"], "--scheme"),
        (&["--kernel", "spline"], "--kernel"),
        (&["--first-width", "0"], "--first-width"),
        (&["--split", "maybe"], "--split"),
    ];
    for (args, option) in cases {
        let mut a = vec!["consistency", "--no-plots"];
        a.extend_from_slice(args);
        let (code, _, err) = sphlab(&a);
        assert_eq!(code, 2, "{args:?}: {err}");
        let first = err.lines().next().unwrap_or("");
        assert!(
            first.starts_with("error:") && first.contains(option),
            "{args:?}: {err}"
        );
        assert!(
            !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
            "{err}"
        );
    }
    // a run's overrides are checked by the same function as the case file's fields and
    // the panel's controls: one line naming the flag and what is allowed
    let run: &[(&[&str], &str)] = &[
        (
            &["--spacing", "-0.01"],
            "error: --spacing: -0.01 is not allowed; it must be a positive, finite number",
        ),
        (&["--spacing", "0.6"], "error: --spacing: the rectangle"),
        (
            &["--cfl", "2"],
            "error: --cfl: 2 is not allowed; a stability factor must be in (0, 1]",
        ),
        (
            &["--h-factor", "5"],
            "error: --h-factor: 5 is not allowed; use 0.8 to 3",
        ),
        (
            &["--alpha", "-1"],
            "error: --alpha: -1 is not allowed; it must be a finite number ≥ 0",
        ),
        (
            &["--surface-tension", "on"],
            "error: --surface-tension: the case has no physics.surface_tension",
        ),
        (&["--until", "0"], "error: --until: 0 is not allowed"),
    ];
    for (args, message) in run {
        let mut a = vec!["run", "dam_break", "--no-record", "-q"];
        a.extend_from_slice(args);
        let (code, _, err) = sphlab(&a);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.starts_with(message), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    }
    // the allowed values are named
    let (_, _, err) = sphlab(&["consistency", "--kernel", "spline"]);
    assert!(
        err.contains("cubic_spline") && err.contains("wendland_c2"),
        "{err}"
    );
    // an unwritable output is a clear error too
    let (code, _, err) = sphlab(&[
        "consistency",
        "--no-plots",
        "--csv",
        "/nonexistent-dir/x.csv",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.starts_with("error: --csv: cannot create /nonexistent-dir/x.csv"),
        "{err}"
    );
}

#[test]
fn run_writes_the_documented_summary_json() {
    let dir = std::env::temp_dir().join(format!("sphlab-run-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("s.json");
    let (code, out, err) = sphlab(&[
        "run",
        "dam_break",
        "--spacing",
        "0.05",
        "--until",
        "0.1",
        "--no-record",
        "-q",
        "--summary",
        json.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("time per term:") && out.contains("validation:"),
        "{out}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for key in [
        "particles",
        "steps",
        "wall_seconds",
        "particle_steps_per_second",
        "term_seconds",
        "series",
        "validation",
    ] {
        assert!(v.get(key).is_some(), "summary lacks {key}");
    }
    for s in ["front_x", "column_height", "kinetic_energy"] {
        let t = v["series"][s]["t"].as_array().unwrap();
        assert_eq!(t.len(), v["series"][s]["value"].as_array().unwrap().len());
        assert!(t.len() >= 10, "{s}: {} frames", t.len());
    }
    assert!(v["term_seconds"]["pressure"].as_f64().unwrap() > 0.0);
    // the case's integrator, and its continuity pass timed as a term of its own
    assert_eq!(v["integrator"], "verlet");
    assert!(v["term_seconds"]["continuity_half_step"].as_f64().unwrap() > 0.0);
    assert_eq!(
        v["series"]["front_x"]["value"][0].as_f64().unwrap(),
        0.5,
        "the front starts at the column"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_case_files_are_one_clear_line_and_exit_code_2() {
    let dir = std::env::temp_dir().join(format!("sphlab-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/cases/dam_break.toml"))
            .unwrap();
    let cases = [
        (
            good.replace("spacing = 0.01", "spacing = -0.01"),
            "field `method.spacing`",
        ),
        (good.replace("scheme = \"fpm\"", "scheme = \"fmp\""), "fmp"),
        (good.replace("cfl = 0.8", "cfl = 2.0"), "field `time.cfl`"),
        (
            good.replace("cfl = 0.8", "cfl = 0.8\nintegrator = \"leapfrog\""),
            "`leapfrog`, expected `verlet` or `predictor_corrector`",
        ),
        (
            good.replace("[material]", "[material]\ncolour = 1"),
            "colour",
        ),
    ];
    for (k, (text, needle)) in cases.iter().enumerate() {
        assert_ne!(text, &good, "the edit for {needle} must change the case");
        let path = dir.join(format!("bad{k}.toml"));
        std::fs::write(&path, text).unwrap();
        for cmd in ["run", "check"] {
            let (code, _, err) = sphlab(
                &[cmd, path.to_str().unwrap(), "--no-record"][..if cmd == "run" { 3 } else { 2 }],
            );
            assert_eq!(code, 2, "{cmd} {needle}: {err}");
            let first = err.lines().next().unwrap_or("");
            assert!(
                first.starts_with("error: ")
                    && first.contains(path.to_str().unwrap())
                    && first.contains(needle),
                "{err}"
            );
            assert!(!err.contains("panicked"), "{err}");
        }
    }
    let missing: [&[&str]; 2] = [
        &["run", "/no/such/case.toml", "--no-record"],
        &["check", "/no/such/case.toml"],
    ];
    // the error lists every built-in case by name
    let builtins: Vec<&str> = sphlab::scene::BUILTIN.iter().map(|b| b.0).collect();
    assert!(builtins.len() >= 6 && builtins.contains(&"hydrostatic_tank"));
    for args in missing {
        let (code, _, err) = sphlab(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            err.contains("/no/such/case.toml: no such case file")
                && err.contains(&builtins.join(", ")),
            "{args:?}: {err}"
        );
    }
    // a built-in case by name, as `run` takes it
    let (code, out, _) = sphlab(&["check", "oscillating_droplet"]);
    assert_eq!(code, 0);
    assert!(out.contains("viscosity (monaghan_cleary)"), "{out}");
    let (code, out, _) = sphlab(&[
        "check",
        concat!(env!("CARGO_MANIFEST_DIR"), "/cases/square_droplet.toml"),
    ]);
    assert_eq!(code, 0);
    assert!(
        out.contains("surface_tension") && !out.contains("gravity"),
        "{out}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_diverging_run_exits_1_with_its_message_and_says_diverged_in_the_json() {
    // The dam break with a fixed step ~30× above its acoustic limit: it must stop with
    // the divergence message (particle, field, time, cause) on stderr, exit code 1, and a
    // summary whose ending is "diverged" with the same message.
    let dir = std::env::temp_dir().join(format!("sphlab-diverge-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/cases/dam_break.toml"))
            .unwrap();
    let case = dir.join("diverge.toml");
    std::fs::write(&case, good.replace("[time]", "[time]\nfixed_dt = 1.0e-2")).unwrap();
    let json = dir.join("s.json");
    let (code, out, err) = sphlab(&[
        "run",
        case.to_str().unwrap(),
        "--spacing",
        "0.05",
        "--no-record",
        "-q",
        "--summary",
        json.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{out}\n{err}");
    let first = err.lines().next().unwrap_or("");
    assert!(
        first.starts_with("error: diverged at t = ")
            && first.contains("fluid particle")
            && first.contains("time.fixed_dt"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["ending"], "diverged");
    let message = v["divergence"].as_str().unwrap();
    assert!(first.ends_with(message), "{first} vs {message}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn the_panel_says_in_one_line_when_there_is_no_display() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sphlab"))
        .args(["gui", "--spacing", "0.05"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .expect("the binary runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.starts_with("error: no display")
            && err.contains("sphlab run")
            && err.contains("xvfb-run"),
        "{err}"
    );
    // a bad case or override is refused before any window is opened
    let (code, _, err) = sphlab(&["gui", "/no/such/case.toml"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no such case file"), "{err}");
    let (code, _, err) = sphlab(&["gui", "--spacing", "-1"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.starts_with("error: --spacing: -1 is not allowed"),
        "{err}"
    );
}

#[test]
fn the_panel_opens_a_real_window_under_a_virtual_display() {
    // The real window (eframe, OpenGL through Mesa's software rasteriser) under Xvfb, the
    // default dam break (Δx = 0.01 m: it runs far longer than the test, where a coarse one
    // would reach its end time before the measurement starts) running in it for 6 s: it
    // must draw frames while the simulation steps, and close cleanly. Needs xvfb-run
    // (.ci/run installs it): a failure under CI without it, a skip said so elsewhere.
    use sphlab::testing::{Tool, require};
    if !require(
        Tool::XvfbRun,
        "the_panel_opens_a_real_window_under_a_virtual_display",
    ) {
        return;
    }
    let out = std::process::Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1600x1000x24"])
        .arg(env!("CARGO_BIN_EXE_sphlab"))
        .args(["gui", "--quit-after", "6"])
        .output()
        .expect("xvfb-run runs");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert_eq!(out.status.code(), Some(0), "{stdout}\n{stderr}");
    let line = stdout
        .lines()
        .find(|l| l.starts_with("panel: "))
        .unwrap_or_else(|| panic!("no measurement line: {stdout}\n{stderr}"));
    // "panel: N frames in S s (…), median frame interval M ms; simulation K steps/s"
    let number_after = |key: &str| -> f64 {
        let rest = &line[line.find(key).expect(key) + key.len()..];
        rest.split_whitespace().next().unwrap().parse().unwrap()
    };
    assert!(number_after("panel: ") >= 5.0, "{line}");
    assert!(number_after("simulation ") > 0.0, "{line}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn a_reader_that_goes_away_is_no_panic() {
    // `sphlab check cases/*.toml | head -1`: the pipe closes after the first line; the
    // lines after it go nowhere. Before, println! panicked with a backtrace (exit 101).
    // The read end is closed before the program writes (it is dropped right after the
    // spawn, while the program still parses its cases), so every write meets the closed
    // pipe.
    use std::process::Stdio;
    let cases: Vec<_> = std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/cases"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert!(cases.len() >= 2);
    let mut child = Command::new(env!("CARGO_BIN_EXE_sphlab"))
        .arg("check")
        .args(&cases)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn every_case_file_is_a_builtin_and_passes_check() {
    // The files in cases/ are the built-in cases (README: "the same files as in cases/"):
    // the set of file names must equal the set of built-in names, and `sphlab check` must
    // accept each file as a user would pass it (exit 0, "ok", the particles and limits it
    // derives). A case added to one place and not the other, or a file that no longer
    // loads, fails here.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let mut names: Vec<String> = sphlab::scene::BUILTIN
        .iter()
        .map(|(n, _)| n.to_string())
        .collect();
    names.sort();
    assert_eq!(files, names, "cases/*.toml against the built-in names");
    for name in &files {
        let path = dir.join(format!("{name}.toml"));
        let (code, out, err) = sphlab(&["check", path.to_str().unwrap()]);
        assert_eq!(code, 0, "{name}: {err}");
        assert!(out.contains(": ok — "), "{name}: {out}");
        assert!(
            out.contains("fluid +") && out.contains("time-step limits"),
            "{name}: {out}"
        );
        // and the built-in of that name is the file's case
        let (code, builtin, err) = sphlab(&["check", name]);
        assert_eq!(code, 0, "{name}: {err}");
        let tail = |s: &str| s.split_once(": ok").map(|(_, t)| t.to_string());
        assert_eq!(
            tail(&builtin),
            tail(&out),
            "{name}: built-in and file differ"
        );
    }
}

#[test]
fn run_writes_every_recorded_frame_as_a_csv() {
    // `sphlab run --csv DIR`: one file per recorded frame (t = 0, 0.01, 0.02 s here), the
    // documented columns, one row per fluid particle in id order, numbers that read back.
    // Checked against what they must be independently of the CSV code: the first frame is
    // the case's layout at rest — the column's lattice (cell centres (k + ½)Δx), zero
    // velocity, the hydrostatic pressure ρ0 g (H − y) the run starts from; the last frame's
    // kinetic energy Σ ½ m |v|² (m = the starting density × Δx²) matches the engine's own
    // kinetic-energy series in the summary.
    let dir = std::env::temp_dir().join(format!("sphlab-cli-csv-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let json = dir.join("summary.json");
    std::fs::create_dir_all(&dir).unwrap();
    let (code, _, err) = sphlab(&[
        "run",
        "dam_break",
        "--spacing",
        "0.05",
        "--until",
        "0.02",
        "--frame-interval",
        "0.01",
        "-q",
        "--no-record",
        "--csv",
        dir.join("frames").to_str().unwrap(),
        "--summary",
        json.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let mut files: Vec<_> = std::fs::read_dir(dir.join("frames"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "frame_000000.csv",
            "frame_000000_walls.csv",
            "frame_000001.csv",
            "frame_000001_walls.csv",
            "frame_000002.csv",
            "frame_000002_walls.csv",
            "frames.csv"
        ]
    );
    let walls: Vec<_> = files.iter().skip(1).step_by(2).cloned().collect();
    let mut files: Vec<_> = files.into_iter().step_by(2).collect();
    let names: Vec<_> = names.into_iter().step_by(2).collect();
    // the index: each frame's file, step and simulated time, a frame at t = 0 and then the
    // first step at or past each 0.01 s (the steps are ~1 ms here)
    let index = std::fs::read_to_string(files.pop().unwrap()).unwrap();
    let mut lines = index.lines();
    assert_eq!(lines.next(), Some("frame,file,step,time,dt"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 3);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[0], k.to_string());
        assert_eq!(r[1], names[k]);
        let (t, dt): (f64, f64) = (r[3].parse().unwrap(), r[4].parse().unwrap());
        let due = 0.01 * k as f64;
        assert!(t >= due - 1e-12 && t < due + dt.max(1e-12) + 1e-12, "{r:?}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let n = summary["particles"].as_u64().unwrap() as usize;
    let read = |p: &std::path::Path| -> (Vec<String>, Vec<Vec<f64>>) {
        let text = std::fs::read_to_string(p).unwrap();
        let mut lines = text.lines();
        let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
        let rows = lines
            .map(|l| {
                l.split(',')
                    .map(|v| {
                        if v.is_empty() {
                            f64::NAN
                        } else {
                            v.parse().unwrap()
                        }
                    })
                    .collect()
            })
            .collect();
        (header, rows)
    };
    let (header, first) = read(&files[0]);
    let mut want = vec!["id", "x", "y", "vx", "vy"];
    want.extend(sphlab::fields::FIELDS.iter().map(|f| f.name));
    assert_eq!(header, want);
    assert_eq!(first.len(), n);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (dx, rho0, g, top) = (0.05, 1000.0, 9.81, 1.0);
    for (k, r) in first.iter().enumerate() {
        assert_eq!(r.len(), header.len());
        assert_eq!(r[0], k as f64, "id order");
        for c in [r[1], r[2]] {
            let cells = c / dx - 0.5;
            assert!(
                (cells - cells.round()).abs() < 1e-9,
                "row {k}: {c} is no cell centre"
            );
        }
        assert_eq!((r[3], r[4]), (0.0, 0.0), "row {k}: at rest");
        let p = r[col("pressure")];
        let hydro = rho0 * g * (top - r[2]);
        assert!(
            (p - hydro).abs() < 1e-6 * rho0 * g * top,
            "row {k}: p {p} vs {hydro}"
        );
    }
    // the walls' file: a row per wall particle with the values the wall model computes;
    // at the start the floor under the column extrapolates the hydrostatic pressure
    // (Adami et al. 2012) to the floor's first layer, ρ0 g (H + Δx/2)
    let (header, wall_rows) = read(&walls[0]);
    assert_eq!(
        header,
        [
            "wall",
            "x",
            "y",
            "pressure",
            "density",
            "speed",
            "pressure_error"
        ]
    );
    let under: Vec<&Vec<f64>> = wall_rows
        .iter()
        .filter(|r| (r[2] + 0.5 * dx).abs() < 1e-9 && r[1] > 0.15 && r[1] < 0.35)
        .collect();
    assert!(!under.is_empty());
    for r in under {
        let hydro = rho0 * g * (top + 0.5 * dx);
        // measured 2.4e-4 above it: the fluid's densities, from the exact pressure
        // through the inverse equation of state, are not the constant ρ0 the
        // extrapolation's hydrostatic term would need to be exact
        assert!((r[3] / hydro - 1.0).abs() < 1e-3, "{r:?} vs {hydro}");
        assert_eq!(r[5], 0.0, "the tank's walls are at rest");
        assert!(r[6].is_nan(), "the dam break has no exact pressure");
    }
    let (_, last) = read(&files[2]);
    assert_eq!(last.len(), n);
    // each particle's mass is its starting density's share of its cell: ρ(t = 0) Δx²
    let rho = col("density");
    let ke: f64 = first
        .iter()
        .zip(&last)
        .map(|(a, r)| 0.5 * a[rho] * dx * dx * (r[3] * r[3] + r[4] * r[4]))
        .sum();
    let series = &summary["series"]["kinetic_energy"]["value"];
    let engine = series.as_array().unwrap().last().unwrap().as_f64().unwrap();
    assert!(engine > 0.0);
    // measured equal to the last bit: the CSV prints each number in full (shortest
    // round-trip), so only the order of the sums' additions can differ
    assert!(
        (ke / engine - 1.0).abs() < 1e-12,
        "CSV {ke} J/m vs engine {engine} J/m"
    );
    // the columns are what they say (a kinetic energy cannot tell vx from vy): the column
    // collapses to the right and down, so the momentum is +x and −y, and the positions
    // moved by what the velocities say — the mean displacement over 0.02 s lies between
    // 0 and 0.02 s × the last mean velocity (each particle accelerates from rest; measured
    // 0.77 of it in x, 0.38 in y)
    let (mut px, mut py) = (0.0, 0.0);
    let (mut dx_mean, mut dy_mean) = (0.0, 0.0);
    for (a, b) in first.iter().zip(&last) {
        assert_eq!(a[0], b[0], "id order");
        px += b[3];
        py += b[4];
        dx_mean += (b[1] - a[1]) / n as f64;
        dy_mean += (b[2] - a[2]) / n as f64;
    }
    let (vx_mean, vy_mean) = (px / n as f64, py / n as f64);
    assert!(
        vx_mean > 0.0 && vy_mean < 0.0,
        "mean v ({vx_mean}, {vy_mean})"
    );
    for (d, v, axis) in [(dx_mean, vx_mean, "x"), (dy_mean, vy_mean, "y")] {
        let r = d / (0.02 * v);
        assert!(
            r > 0.0 && r < 1.0,
            "{axis}: displaced {d} m at mean v {v} m/s"
        );
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn the_backend_is_chosen_by_simd_and_shown_in_the_summary() {
    // `--simd off` runs the plain path; `on` (the default) the CPU's fastest; the summary
    // says which, and the thread count; both give the same bits (tests/engine.rs), so the
    // same kinetic energy here
    let dir = std::env::temp_dir().join(format!("sphlab-cli-simd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut energies = Vec::new();
    for (flag, want) in [
        ("off", "plain"),
        ("on", sphlab::lanes::Backend::best().name()),
    ] {
        let json = dir.join(format!("{flag}.json"));
        let (code, out, err) = sphlab(&[
            "run",
            "dam_break",
            "--spacing",
            "0.1",
            "--until",
            "0.01",
            "--no-record",
            "--simd",
            flag,
            "--summary",
            json.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{err}");
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        assert_eq!(s["backend"], want, "--simd {flag}");
        assert!(s["threads"].as_u64().unwrap() >= 1);
        assert!(
            out.contains(&format!("{want} lanes")),
            "--simd {flag}: {out}"
        );
        energies.push(s["series"]["kinetic_energy"]["value"].clone());
    }
    assert_eq!(energies[0], energies[1]);
    let (code, _, err) = sphlab(&["run", "dam_break", "--simd", "maybe"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("--simd") && err.contains("on") && err.contains("off"),
        "{err}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn the_applied_operators_errors_are_written_when_asked() {
    // `--csv` leaves the applied operators' error columns empty unless `--applied-errors`
    // asks for them (their test passes cost a sixth of a recorded run), and a colour field
    // is written whichever it is.
    let dir = std::env::temp_dir().join(format!("sphlab-cli-applied-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let column = |args: &[&str], name: &str| -> Vec<String> {
        let out = dir.join(args.join("_").replace('-', ""));
        let mut all = vec!["run", "dam_break", "--spacing", "0.05", "--until", "0.01"];
        all.extend(["-q", "--no-record", "--csv", out.to_str().unwrap()]);
        all.extend(args);
        let (code, _, err) = sphlab(&all);
        assert_eq!(code, 0, "{err}");
        let text = std::fs::read_to_string(out.join("frame_000001.csv")).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let k = header.iter().position(|h| *h == name).unwrap();
        lines
            .map(|l| l.split(',').nth(k).unwrap().to_string())
            .collect()
    };
    let plain = column(&[], "pressure_gradient_error");
    assert!(plain.iter().all(|v| v.is_empty()), "{:?}", &plain[..3]);
    let asked = column(&["--applied-errors"], "pressure_gradient_error");
    let values: Vec<f64> = asked.iter().map(|v| v.parse().unwrap()).collect();
    assert!(values.iter().all(|v| v.is_finite() && *v >= 0.0));
    // the case's fpm: its corrected bulk at round-off (measured ≤ 3.6e-15), its band and
    // wall layers of order one (measured up to 1.26)
    assert!(values.iter().any(|v| *v < 1e-13), "{values:?}");
    assert!(values.iter().any(|v| *v > 0.5), "{values:?}");
    let coloured = column(&["--colour", "divergence_error"], "divergence_error");
    assert!(coloured.iter().all(|v| v.parse::<f64>().is_ok()));
    let _ = std::fs::remove_dir_all(&dir);
}
