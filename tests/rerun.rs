//! The rerun sink end to end: runs written to `.rrd` files and read back with rerun's own
//! decoder — a normal run, a diverging run, a run stopped by SIGINT — and the CLI's
//! recording options. Coarse spacing (Δx = 0.05 m) keeps each run to a second or so.

use rerun::external::arrow::array::{Array, BooleanArray, Float64Array};
use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};
use rerun::{ComponentIdentifier, StoreKind, TimelineName};
use sphlab::colour::Colouring;
use sphlab::session::{
    Command as SessionCommand, Monitor, Report, Session, SessionOptions, Status, Summary, View,
    ViewRequest,
};
use sphlab::settings::{Change, Settings};
use sphlab::sink::EventKind;
use sphlab::sink::rerun::{APPLIED_ERROR, PARTICLES, RerunSink, SCHEME_ERROR, Target, WALLS};
use sphlab::sink::{Sink, SinkError};
use sphlab::{Field, FieldSet, Frame, Scene};
use sphlab::{Kernel, Scheme};
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A fresh scratch directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sphlab-rerun-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Every chunk of the recording (not of its blueprint) in the file, or the first decoding
/// error (a truncated file fails here). Also checks that the file carries a blueprint.
fn read_chunks(path: &Path) -> Result<Vec<Chunk>, String> {
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let mut chunks = Vec::new();
    let mut blueprint = false;
    for msg in DecoderApp::decode_lazy(BufReader::new(file)) {
        match msg.map_err(|e| e.to_string())? {
            LogMsg::ArrowMsg(store, arrow) if store.kind() == StoreKind::Recording => {
                chunks.push(Chunk::from_arrow_msg(&arrow).map_err(|e| e.to_string())?)
            }
            LogMsg::ArrowMsg(..) => blueprint = true,
            LogMsg::SetStoreInfo(_) | LogMsg::BlueprintActivationCommand(_) => {}
        }
    }
    if !blueprint {
        return Err(format!("{} has no blueprint", path.display()));
    }
    Ok(chunks)
}

/// One logged row of `fluid/particles`: the positions and colours of `Points2D`, and
/// every field column (flags as 0 and 1).
#[derive(Debug)]
struct Row {
    step: i64,
    sim_time_ns: i64,
    positions: Vec<[f32; 2]>,
    colours: Vec<u32>,
    fields: Vec<(Field, Vec<f64>)>,
}

impl Row {
    fn field(&self, f: Field) -> Option<&[f64]> {
        self.fields
            .iter()
            .find(|(g, _)| *g == f)
            .map(|(_, v)| &v[..])
    }
}

/// The temporal rows of `fluid/particles`, ordered by step.
fn particle_rows(chunks: &[Chunk]) -> Vec<Row> {
    rows_of(chunks, PARTICLES)
}

/// The temporal rows of a points entity, ordered by step (no positions where a row only
/// updates the colours and fields of static positions, no colours where it has none).
fn rows_of(chunks: &[Chunk], entity: &str) -> Vec<Row> {
    use rerun::external::arrow::array::{FixedSizeListArray, Float32Array, UInt32Array};
    let mut rows = Vec::new();
    let positions = ComponentIdentifier::from("Points2D:positions");
    let colors = ComponentIdentifier::from("Points2D:colors");
    for c in chunks
        .iter()
        .filter(|c| c.entity_path().to_string() == format!("/{entity}") && !c.is_static())
    {
        let step = c.timelines()[&TimelineName::from_static_str("step")].times_raw();
        let time = c.timelines()[&TimelineName::from_static_str("sim_time")].times_raw();
        let pos = c.components().get_array(positions);
        let col = c.components().get_array(colors);
        for i in 0..c.num_rows() {
            let xy = pos.map_or_else(Vec::new, |pos| {
                let p = pos.value(i);
                let p = p
                    .as_any()
                    .downcast_ref::<FixedSizeListArray>()
                    .expect("[f32; 2] positions");
                p.values()
                    .as_any()
                    .downcast_ref::<Float32Array>()
                    .expect("f32 coordinates")
                    .values()
                    .to_vec()
            });
            let colours = col.map_or_else(Vec::new, |col| {
                let colours = col.value(i);
                colours
                    .as_any()
                    .downcast_ref::<UInt32Array>()
                    .expect("u32 RGBA colours")
                    .values()
                    .to_vec()
            });
            let mut fields = Vec::new();
            for field in Field::ALL {
                let Some(a) = c
                    .components()
                    .get_array(ComponentIdentifier::from(field.name()))
                else {
                    continue;
                };
                let v = a.value(i);
                let values = if let Some(b) = v.as_any().downcast_ref::<BooleanArray>() {
                    b.iter()
                        .map(|b| if b.unwrap() { 1.0 } else { 0.0 })
                        .collect()
                } else {
                    v.as_any()
                        .downcast_ref::<Float64Array>()
                        .expect("an f64 field")
                        .values()
                        .to_vec()
                };
                fields.push((field, values));
            }
            rows.push(Row {
                step: step[i],
                sim_time_ns: time[i],
                positions: xy.chunks(2).map(|q| [q[0], q[1]]).collect(),
                colours,
                fields,
            });
        }
    }
    rows.sort_by_key(|r| r.step);
    rows
}

fn entities(chunks: &[Chunk]) -> Vec<String> {
    let mut e: Vec<String> = chunks.iter().map(|c| c.entity_path().to_string()).collect();
    e.sort();
    e.dedup();
    e
}

/// The texts logged at `events`.
fn events(chunks: &[Chunk]) -> Vec<String> {
    let text = ComponentIdentifier::from("TextLog:text");
    let mut out = Vec::new();
    for c in chunks
        .iter()
        .filter(|c| c.entity_path().to_string() == "/events")
    {
        let a = c.components().get_array(text).expect("text");
        for i in 0..c.num_rows() {
            let v = a.value(i);
            let s = v
                .as_any()
                .downcast_ref::<rerun::external::arrow::array::StringArray>()
                .expect("utf8");
            out.extend(s.iter().flatten().map(str::to_string));
        }
    }
    out
}

/// `rerun rrd verify FILE` with the rerun CLI (it checks every chunk against the schema):
/// under CI a missing CLI fails the test, elsewhere it is a skip said so
/// ([`sphlab::testing::require`]). The Rust read-back runs regardless.
fn verify_with_cli(path: &Path) {
    use sphlab::testing::{Tool, require};
    if !require(
        Tool::RerunCli,
        &format!("`rerun rrd verify {}`", path.display()),
    ) {
        return;
    }
    let out = Command::new("rerun")
        .args(["rrd", "verify"])
        .arg(path)
        .output()
        .expect("the rerun CLI runs");
    assert!(
        out.status.success(),
        "rerun rrd verify {}: {}{}",
        path.display(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Keeps what the engine handed to the sinks, to compare with what the file holds.
#[derive(Clone, Default)]
struct Collect {
    frames: Arc<Mutex<Vec<Frame>>>,
}

impl Sink for Collect {
    fn frame(&mut self, frame: &Frame) -> Result<(), SinkError> {
        self.frames.lock().unwrap().push(frame.clone());
        Ok(())
    }
}

/// A session of the built-in case `name` with `changes`, to `until`.
fn session(name: &str, changes: &[Change], until: f64) -> Session {
    let scene = Scene::builtin(name).expect("built-in case");
    let mut all = changes.to_vec();
    all.push(Change::End(until));
    let settings = Settings::new(&scene, &all).unwrap();
    Session::new(&scene, settings, SessionOptions::default())
}

/// Run `session` recording to `path`: the frames handed to the sinks, the summary and
/// the session (its recording is finished and complete).
fn record(session: Session, path: &Path) -> (Vec<Frame>, Summary, Session) {
    record_with(session, path, Colouring::default(), FieldSet::NONE)
}

/// [`record`] coloured by `colouring`, recording `fields` besides the default ones.
fn record_with(
    session: Session,
    path: &Path,
    colouring: Colouring,
    fields: FieldSet,
) -> (Vec<Frame>, Summary, Session) {
    let target = Target {
        save: Some(path.to_path_buf()),
        ..Default::default()
    };
    let rec = RerunSink::new(&target, "test", colouring)
        .unwrap()
        .with_fields(fields);
    let collect = Collect::default();
    let mut session = session
        .with_sink(Box::new(rec))
        .with_sink(Box::new(collect.clone()));
    let summary = session.run().unwrap();
    let frames = collect.frames.lock().unwrap().clone();
    (frames, summary, session)
}

#[test]
fn a_short_run_reads_back_with_the_engines_values() {
    let dir = scratch("short");
    let path = dir.join("short.rrd");
    let (frames, summary, mut session) =
        record(session("dam_break", &[Change::Spacing(0.05)], 0.05), &path);
    assert!(session.divergence().is_none());
    assert_eq!(summary.ending, "completed");
    // t = 0, 0.01, …, 0.05
    assert_eq!(frames.len(), 6);

    let chunks = read_chunks(&path).unwrap();
    let e = entities(&chunks);
    for want in [
        "/info",
        "/fluid/walls",
        "/fluid/particles",
        "/events",
        "/plots/kinetic_energy/simulation",
        "/plots/fluid_volume/simulation",
        "/plots/fallbacks/simulation",
        "/plots/spray/simulation",
        "/plots/steps_per_second",
        "/plots/colour_range/min",
        "/plots/colour_range/max",
        "/plots/surge_front/simulation",
        "/plots/surge_front/martin_moyce_from_release",
        "/plots/residual_height/simulation",
        "/plots/residual_height/martin_moyce",
    ] {
        assert!(e.iter().any(|x| x == want), "{want} missing from {e:?}");
    }
    // no droplet plots on a dam break
    assert!(
        !e.iter().any(|x| x.starts_with("/plots/surface_curvature")),
        "{e:?}"
    );
    // only the sink's own timelines: no wall-clock log_time
    for c in &chunks {
        for t in c.timelines().keys() {
            assert!(
                t.as_str() == "step" || t.as_str() == "sim_time",
                "timeline {t} on {}",
                c.entity_path()
            );
        }
    }

    let rows = particle_rows(&chunks);
    assert_eq!(
        rows.len(),
        frames.len(),
        "one row per frame handed to the sinks"
    );
    for (row, f) in rows.iter().zip(&frames) {
        assert_eq!(row.step, f.step as i64);
        assert_eq!(row.sim_time_ns, (f.time * 1e9).round() as i64);
        // positions as the f32 pairs rerun stores, bit for bit
        assert_eq!(row.positions.len(), f.len());
        for (a, b) in row.positions.iter().zip(&f.position) {
            assert_eq!(
                a.map(f32::to_bits),
                [b.x as f32, b.y as f32].map(f32::to_bits),
                "a position differs from the frame's"
            );
        }
        // every field the frame carries (the sink asks for every one but the applied
        // operators' errors, which it records only when asked), bit for bit, flags as
        // booleans
        let recorded = sphlab::FieldSet::RECORDED.iter().count();
        assert!(recorded < Field::ALL.len());
        assert_eq!(row.fields.len(), recorded, "{:?}", row.fields);
        for (field, want) in &f.fields {
            let got = row
                .field(*field)
                .unwrap_or_else(|| panic!("{field} not logged"));
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            if field.info().scale == sphlab::fields::Scale::Flag {
                let flags: Vec<f64> = want
                    .iter()
                    .map(|&x| f64::from(u8::from(x != 0.0)))
                    .collect();
                assert_eq!(got, &flags[..], "{field}");
            } else {
                assert_eq!(bits(got), bits(want), "{field}");
            }
        }
        // the colours: viridis over the frame's pressure range (the default colouring),
        // the fluid's and the walls' (one map for both), worked out here from the frame's
        // values
        let p = f.field(Field::Pressure).unwrap();
        let (lo, hi) = p
            .iter()
            .chain(f.wall_field(Field::Pressure).unwrap())
            .filter(|p| p.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        assert!(hi > lo);
        assert_eq!(row.colours.len(), p.len(), "one colour per particle");
        for (c, &v) in row.colours.iter().zip(p) {
            let [r, g, b] = sphlab::colour::viridis((v - lo) / (hi - lo));
            let rgba = u32::from_be_bytes([r, g, b, 255]);
            assert_eq!(*c, rgba, "the colour of pressure {v} in [{lo}, {hi}]");
        }
    }
    // and the last one is the engine's current state
    let now = session
        .simulation_mut()
        .frame(FieldSet::of(&[Field::Pressure]), false);
    let pressure = now.field(Field::Pressure).unwrap();
    assert_eq!(
        rows.last().unwrap().field(Field::Pressure).unwrap(),
        pressure
    );
    assert!(
        pressure.iter().any(|&p| p != 0.0),
        "a trivial pressure field proves nothing"
    );
    // the colour range plotted is the pressure's
    let lo = scalars(&chunks, "/plots/colour_range/min");
    let hi = scalars(&chunks, "/plots/colour_range/max");
    assert_eq!(lo.len(), frames.len());
    for ((f, lo), hi) in frames.iter().zip(&lo).zip(&hi) {
        let p = f.field(Field::Pressure).unwrap();
        let all = || {
            p.iter()
                .chain(f.wall_field(Field::Pressure).unwrap())
                .copied()
                .filter(|p| p.is_finite())
        };
        assert_eq!(*lo, all().fold(f64::INFINITY, f64::min));
        assert_eq!(*hi, all().fold(f64::NEG_INFINITY, f64::max));
    }

    assert!(events(&chunks).iter().any(|t| t == "run completed"));
    verify_with_cli(&path);
    std::fs::remove_dir_all(dir).unwrap();
}

/// The values logged at a `Scalars` entity, in order.
fn scalars(chunks: &[Chunk], entity: &str) -> Vec<f64> {
    let id = ComponentIdentifier::from("Scalars:scalars");
    let mut out = Vec::new();
    for c in chunks
        .iter()
        .filter(|c| c.entity_path().to_string() == entity && !c.is_static())
    {
        let Some(a) = c.components().get_array(id) else {
            continue;
        };
        for i in 0..c.num_rows() {
            let v = a.value(i);
            let v = v
                .as_any()
                .downcast_ref::<Float64Array>()
                .expect("f64 scalars");
            out.extend(v.values().iter().copied());
        }
    }
    out
}

#[test]
fn a_droplet_recording_has_the_young_laplace_references() {
    let dir = scratch("droplet");
    let path = dir.join("drop.rrd");
    let (frames, _, session) = record(
        session("square_droplet", &[Change::Spacing(1e-4)], 2e-3),
        &path,
    );
    assert!(session.divergence().is_none());
    let chunks = read_chunks(&path).unwrap();
    let e = entities(&chunks);
    assert!(
        !e.iter()
            .any(|x| x.starts_with("/plots/surge_front") || x == "/fluid/walls"),
        "{e:?}"
    );
    let n = frames.len();
    // the 1 mm square's circle of the same area: R = 1 mm/√π = 0.564 19 mm, so the
    // Young–Laplace curvature 1/R = 1,772.45 1/m and the Laplace pressure σ/R =
    // 0.072 N/m × 1,772.45 1/m = 127.62 Pa, worked out by hand
    let kappa0 = scalars(&chunks, "/plots/surface_curvature/young_laplace");
    let p0 = scalars(&chunks, "/plots/interior_pressure/laplace");
    assert_eq!((kappa0.len(), p0.len()), (n, n));
    for (k, p) in kappa0.iter().zip(&p0) {
        assert!((k - 1772.45).abs() < 0.01, "1/R = {k}");
        assert!((p - 127.62).abs() < 0.01, "σ/R = {p}");
    }
    let kappa: Vec<f64> = frames
        .iter()
        .map(|f| f.metrics.get("mean_surface_curvature").unwrap())
        .collect();
    assert_eq!(
        scalars(&chunks, "/plots/surface_curvature/simulation"),
        kappa
    );
    verify_with_cli(&path);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn an_oscillating_drop_records_the_work_of_each_force_on_its_mode() {
    // The sink integrates each term's power into mode 2 (modal mass × modal acceleration
    // × modal rate, trapezoid rule between frames): the file must hold exactly that
    // integral of the frames the engine handed out, for every term the drop models, and
    // viscosity must have taken energy out (it dissipates; the mode moves from the
    // first step on).
    let dir = scratch("mode-work");
    let path = dir.join("drop.rrd");
    let (frames, _, session) = record(
        session("oscillating_droplet", &[Change::Spacing(5e-5)], 1e-3),
        &path,
    );
    assert!(session.divergence().is_none());
    let chunks = read_chunks(&path).unwrap();
    for term in ["viscosity", "pressure", "surface_tension"] {
        let power = |k: usize| {
            let m = &frames[k].metrics;
            let get = |n: &str| m.get(n).unwrap_or_else(|| panic!("{n} missing"));
            get("mode2_modal_mass") * get(&format!("mode2_forcing_{term}")) * get("mode2_rate")
        };
        let mut work = vec![0.0];
        for k in 1..frames.len() {
            let (t0, t1) = (frames[k - 1].time, frames[k].time);
            work.push(work.last().unwrap() + 0.5 * (power(k - 1) + power(k)) * (t1 - t0));
        }
        let got = scalars(&chunks, &format!("/plots/mode2_work/{term}"));
        assert_eq!(got.len(), work.len(), "{term}");
        let scale = work.iter().map(|w| w.abs()).fold(0.0, f64::max);
        assert!(scale > 0.0, "{term}");
        for (g, w) in got.iter().zip(&work) {
            assert!(
                (g - 1e9 * w).abs() <= 1e-9 * 1e9 * scale,
                "{term}: {g} vs {}",
                1e9 * w
            );
        }
        if term == "viscosity" {
            assert!(
                *work.last().unwrap() < 0.0,
                "viscosity fed the mode: {work:?}"
            );
        }
    }
    verify_with_cli(&path);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_diverging_run_leaves_every_frame_up_to_the_divergence() {
    let dir = scratch("diverge");
    // the dam break with a fixed step ~30× above its acoustic limit
    let mut text = String::from(include_str!("../cases/dam_break.toml"));
    text = text.replace("[time]", "[time]\nfixed_dt = 1.0e-2");
    let case = dir.join("diverge.toml");
    std::fs::write(&case, text).unwrap();
    let scene = sphlab::load::file(&case).unwrap();
    assert_eq!(scene.file.time.fixed_dt, Some(1.0e-2));
    let settings = Settings::new(&scene, &[Change::Spacing(0.05), Change::End(1.0)]).unwrap();
    let path = dir.join("diverge.rrd");
    let (frames, summary, session) = record(
        Session::new(&scene, settings, SessionOptions::default()),
        &path,
    );
    let d = session
        .divergence()
        .expect("fixed_dt = 1e-2 diverges")
        .clone();
    assert_eq!(summary.ending, "diverged");

    let chunks = read_chunks(&path).unwrap();
    let rows = particle_rows(&chunks);
    assert!(rows.len() >= 2, "{rows:?}");
    assert_eq!(rows.len(), frames.len());
    let steps: Vec<i64> = rows.iter().map(|r| r.step).collect();
    let expected: Vec<i64> = frames.iter().map(|f| f.step as i64).collect();
    assert_eq!(steps, expected);
    // the frame of the diverged state itself is the last one
    assert_eq!(*steps.last().unwrap(), d.step as i64);
    let ev = events(&chunks);
    assert!(ev.iter().any(|t| *t == d.to_string()), "{ev:?}");
    assert!(
        ev.iter().any(|t| t.starts_with("run ended: diverged")),
        "{ev:?}"
    );
    verify_with_cli(&path);
    std::fs::remove_dir_all(dir).unwrap();
}

fn sphlab(dir: &Path, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_sphlab"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn sigint_ends_the_run_cleanly_with_a_complete_file() {
    let dir = scratch("sigint");
    let path = dir.join("long.rrd");
    // Δx = 0.02 m to t = 1.7 s: far longer than the test waits
    let mut child = Command::new(env!("CARGO_BIN_EXE_sphlab"))
        .args(["run", "dam_break", "--spacing", "0.02", "-q", "--save"])
        .arg(&path)
        .current_dir(&dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    // wait until frames reach the file (a partly written file decodes up to its tail)
    loop {
        let frames = std::fs::File::open(&path)
            .map(|f| {
                DecoderApp::decode_lazy(BufReader::new(f))
                    .map_while(Result::ok)
                    .filter_map(|m| match m {
                        LogMsg::ArrowMsg(s, a) if s.kind() == StoreKind::Recording => {
                            Chunk::from_arrow_msg(&a).ok()
                        }
                        _ => None,
                    })
                    .filter(|c| c.entity_path().to_string() == "/fluid/particles")
                    .map(|c| c.num_rows())
                    .sum::<usize>()
            })
            .unwrap_or(0);
        if frames >= 2 {
            break;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it was interrupted"
        );
        // a guard against a hung run, not a measure of speed
        assert!(
            start.elapsed() < Duration::from_secs(1200),
            "no frames in the file after 20 minutes"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stdout}\n{stderr}");
    assert!(stdout.contains("interrupted"), "{stdout}");
    assert!(
        stdout.contains(&format!("wrote {}", path.display())),
        "{stdout}"
    );

    let chunks = read_chunks(&path).expect("the interrupted file is complete");
    let rows = particle_rows(&chunks);
    assert!(rows.len() >= 2);
    // the frames are consecutive output frames, evenly spaced in simulated time: frame k
    // is the state after the first step that reached k × 0.01 s (the case's interval), so
    // it lies within one time step (≤ 0.8 h/c0 = 4.7e-4 s here) after k × 0.01 s, however
    // fast the machine stepped and wherever the interrupt fell
    assert!(rows.windows(2).all(|w| w[1].step > w[0].step));
    for (k, r) in rows.iter().enumerate() {
        let t = r.sim_time_ns as f64 * 1e-9;
        let due = k as f64 * 0.01;
        assert!(
            t >= due * (1.0 - 1e-9) - 1e-9 && t <= due + 5e-4,
            "frame {k} at t = {t} s, due at {due} s"
        );
    }
    assert!(events(&chunks).iter().any(|t| t == "run interrupted"));
    verify_with_cli(&path);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn the_cli_records_by_default_and_rejects_bad_targets_in_one_line() {
    let dir = scratch("cli");
    // no recording option: out/<case>.rrd, and the path is printed
    let (code, out, err) = sphlab(
        &dir,
        &[
            "run",
            "dam_break",
            "--spacing",
            "0.05",
            "--until",
            "0.02",
            "-q",
        ],
    );
    assert_eq!(code, 0, "{err}");
    let default = dir.join("out").join("dam_break.rrd");
    assert!(out.contains("wrote out/dam_break.rrd (3 frames"), "{out}");
    assert_eq!(particle_rows(&read_chunks(&default).unwrap()).len(), 3);
    // --every 2 hands frames 0 and 2 of t = 0, 0.01, …, 0.04 to the sink
    let every = dir.join("every.rrd");
    let (code, out, err) = sphlab(
        &dir,
        &[
            "run",
            "dam_break",
            "--spacing",
            "0.05",
            "--until",
            "0.04",
            "-q",
            "--every",
            "2",
            "--save",
            "every.rrd",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("(3 frames"), "{out}");
    assert_eq!(particle_rows(&read_chunks(&every).unwrap()).len(), 3);
    // --no-record writes nothing
    let (code, out, err) = sphlab(
        &dir,
        &[
            "run",
            "dam_break",
            "--spacing",
            "0.05",
            "--until",
            "0.01",
            "-q",
            "--no-record",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert!(!out.contains("wrote"), "{out}");

    let bad: &[(&[&str], &str)] = &[
        (
            &["--save", "/nonexistent-dir/x.rrd"],
            "error: --save: cannot create /nonexistent-dir/x.rrd",
        ),
        (
            &["--connect", "rerun+http://127.0.0.1:1/proxy"],
            "error: --connect: no rerun viewer or server is listening at rerun+http://127.0.0.1:1/proxy",
        ),
        (
            &["--connect", "not-a-url"],
            "error: --connect: 'not-a-url' is not a rerun gRPC proxy URL",
        ),
        (&["--every", "0"], "error:"),
        (&["--no-record", "--save", "x.rrd"], "error:"),
        (&["--colour", "temperature"], "error:"),
        (&["--colour-range", "3,1"], "error:"),
    ];
    for (args, message) in bad {
        let mut a = vec![
            "run",
            "dam_break",
            "--spacing",
            "0.05",
            "--until",
            "0.01",
            "-q",
        ];
        a.extend_from_slice(args);
        let (code, _, err) = sphlab(&dir, &a);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.starts_with(message), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    // --spawn without the viewer on PATH says how to get it, in one line
    let out = Command::new(env!("CARGO_BIN_EXE_sphlab"))
        .args([
            "run",
            "dam_break",
            "--spacing",
            "0.05",
            "--until",
            "0.01",
            "-q",
            "--spawn",
        ])
        .current_dir(&dir)
        .env("PATH", "")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("error: --spawn:") && err.contains("pip install rerun-sdk==0.36.3"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");

    // the consistency study as a recording
    let (code, out, err) = sphlab(
        &dir,
        &[
            "consistency",
            "--no-plots",
            "--kernel",
            "cubic_spline",
            "--save",
            "c.rrd",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("wrote c.rrd"), "{out}");
    let chunks = read_chunks(&dir.join("c.rrd")).unwrap();
    let e = entities(&chunks);
    for want in [
        "/consistency/table",
        "/consistency/c0/uniform/h1/cubic_spline/f/exact",
        "/consistency/c0/uniform/h1/cubic_spline/f/sph",
        "/consistency/c1/nonuniform/h1.2/cubic_spline/df/fpm",
        "/consistency/c1/nonuniform/h1.2/cubic_spline/df/exact",
    ] {
        assert!(e.iter().any(|x| x == want), "{want} missing from {e:?}");
    }
    // 2 functions × 2 distributions × 2 h × 1 kernel × {f, df} × (4 schemes + exact)
    let curves = e.iter().filter(|x| {
        x.starts_with("/consistency/c")
            && ["exact", "sph", "dsph", "fpm", "kgf"]
                .iter()
                .any(|s| x.ends_with(&format!("/{s}")))
    });
    assert_eq!(curves.count(), 80, "{e:?}");
    verify_with_cli(&dir.join("c.rrd"));
    std::fs::remove_dir_all(dir).unwrap();
}

/// Reports every pause (and the end) of a session to the test driving it.
struct Pauses(std::sync::mpsc::Sender<Report>);

impl Monitor for Pauses {
    fn wants(&mut self, r: &Report) -> Option<ViewRequest> {
        if r.status != Status::Running {
            let _ = self.0.send(r.clone());
        }
        None
    }
    fn show(&mut self, _view: View, _report: &Report) {}
}

/// Keeps the frames handed to it with the run they belong to.
#[derive(Clone, Default)]
struct Runs {
    frames: Arc<Mutex<Vec<(u32, Frame)>>>,
    run: u32,
}

impl Sink for Runs {
    fn begin(&mut self, run: &sphlab::sink::RunInfo) -> Result<(), SinkError> {
        self.run = run.run;
        Ok(())
    }
    fn frame(&mut self, frame: &Frame) -> Result<(), SinkError> {
        self.frames.lock().unwrap().push((self.run, frame.clone()));
        Ok(())
    }
    fn event(&mut self, e: &sphlab::sink::Event) -> Result<(), SinkError> {
        if let EventKind::Reset(info) = &e.kind {
            self.run = info.run;
        }
        Ok(())
    }
}

#[test]
fn a_session_driven_from_another_thread_pauses_steps_switches_and_resets() {
    // The coarse dam break on a worker thread, driven by commands from this one: paused
    // from the start, ten steps, then scheme kgf, kernel quintic, CFL 0.5 and α = 0.05
    // mid-run, twenty steps more; the case's settings back, a reset (the session stays
    // paused), ten steps of the second run, then on to the end time and a stop.
    let dir = scratch("session");
    let path = dir.join("session.rrd");
    let scene = Scene::builtin("dam_break").unwrap();
    let first = [
        Change::Spacing(0.05),
        Change::FrameInterval(2e-3),
        Change::End(0.1),
    ];
    let settings = Settings::new(&scene, &first).unwrap();
    let case = settings.clone();
    let (tx, rx) = std::sync::mpsc::channel();
    let (rtx, reports) = std::sync::mpsc::channel();
    tx.send(SessionCommand::Pause).unwrap();
    let runs = Runs::default();
    let target = Target {
        save: Some(path.clone()),
        ..Default::default()
    };
    let session = Session::new(
        &scene,
        settings,
        SessionOptions {
            hold: true,
            ..Default::default()
        },
    )
    .with_sink(Box::new(
        RerunSink::new(&target, "session", Colouring::default()).unwrap(),
    ))
    .with_sink(Box::new(runs.clone()))
    .with_commands(rx)
    .with_monitor(Box::new(Pauses(rtx)));
    let worker = std::thread::spawn(move || {
        let mut session = session;
        let summary = session.run().unwrap();
        (session, summary)
    });
    // the worker's reports, until one that `done` accepts (a stuck session fails here)
    let wait = |done: &dyn Fn(&Report) -> bool| loop {
        let r = reports
            .recv_timeout(Duration::from_secs(600))
            .expect("the session reports its pauses");
        if done(&r) {
            return r;
        }
    };
    let paused_at = |run: u32, step: u64| {
        move |r: &Report| r.status == Status::Paused && r.run == run && r.step == step
    };
    wait(&paused_at(1, 0));
    tx.send(SessionCommand::Step(10)).unwrap();
    wait(&paused_at(1, 10));
    let switch = [
        Change::Scheme(Scheme::Kgf),
        Change::Kernel(Kernel::QuinticSpline),
        Change::Cfl(0.5),
        Change::ArtificialViscosity(0.05),
    ];
    for c in switch {
        tx.send(SessionCommand::Apply(c)).unwrap();
    }
    tx.send(SessionCommand::Step(20)).unwrap();
    let r = wait(&paused_at(1, 30));
    assert_eq!(
        (r.settings.scheme, r.settings.kernel, r.settings.cfl),
        (Scheme::Kgf, Kernel::QuinticSpline, 0.5)
    );
    assert_eq!(r.settings.artificial_viscosity, 0.05);
    for c in case.changes_from(&r.settings) {
        tx.send(SessionCommand::Apply(c)).unwrap();
    }
    tx.send(SessionCommand::Reset).unwrap();
    let r = wait(&paused_at(2, 0));
    assert_eq!(r.settings, case);
    tx.send(SessionCommand::Step(10)).unwrap();
    wait(&paused_at(2, 10));
    tx.send(SessionCommand::Resume).unwrap();
    let r = wait(&|r: &Report| r.status == Status::AtEnd);
    assert!(r.time >= 0.1 * (1.0 - 1e-9) && r.run == 2);
    tx.send(SessionCommand::Stop).unwrap();
    let (session, summary) = worker.join().expect("the worker ends");
    assert_eq!(summary.ending, "completed");
    assert!(session.divergence().is_none());

    let frames = runs.frames.lock().unwrap().clone();
    let of_run = |run: u32| -> Vec<&Frame> {
        frames
            .iter()
            .filter(|(r, _)| *r == run)
            .map(|(_, f)| f)
            .collect()
    };
    let (one, two) = (of_run(1), of_run(2));
    // after the switch the run stepped on with kgf and the quintic kernel, finite
    let switched: Vec<&&Frame> = one.iter().filter(|f| f.step > 10).collect();
    assert!(
        switched.len() >= 3,
        "{} frames after the switch",
        switched.len()
    );
    for f in &switched {
        assert_eq!(
            (f.approximation.scheme, f.approximation.kernel),
            (Scheme::Kgf, Kernel::QuinticSpline)
        );
        let p = f.field(Field::Pressure).unwrap();
        assert!(
            p.iter()
                .chain(f.position.iter().flat_map(|x| x.iter()))
                .all(|v| v.is_finite())
        );
    }
    // the reset reproduces the first run's frames, bit for bit, up to the switch
    let before: Vec<&&Frame> = one.iter().filter(|f| f.step <= 10).collect();
    assert!(
        before.len() >= 3,
        "{} frames before the switch",
        before.len()
    );
    for f in before {
        let g = two
            .iter()
            .find(|g| g.step == f.step)
            .unwrap_or_else(|| panic!("run 2 has no frame at step {}", f.step));
        assert_eq!(f.time.to_bits(), g.time.to_bits());
        assert_eq!(f.position, g.position, "step {}", f.step);
        assert_eq!(f.field(Field::Pressure), g.field(Field::Pressure));
    }
    // the second run went on to the end with the case's settings
    assert!(two.last().unwrap().time >= 0.1 * (1.0 - 1e-9));
    // every change is an event in the recording, at the step it applied
    let ev = events(&read_chunks(&path).unwrap());
    for want in [
        "scheme = kgf",
        "kernel = quintic_spline",
        "cfl = 0.5",
        "artificial_viscosity = 0.05",
        "scheme = fpm",
        "reset: run 2 from t = 0",
    ] {
        assert!(ev.iter().any(|e| e == want), "{want} missing from {ev:?}");
    }
    assert!(
        summary
            .events
            .iter()
            .any(|e| e.starts_with("step 10, ") && e.ends_with("scheme = kgf")),
        "{:?}",
        summary.events
    );
    verify_with_cli(&path);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn the_trade_study_recording_holds_every_point_at_its_logarithms_and_the_report() {
    use sphlab::study::tradeoff::report::Report;
    use sphlab::study::tradeoff::{Family, Mode, plan, run_point};
    let dir = scratch("tradeoff");
    let rows: Vec<_> = plan(Mode::Quick)
        .iter()
        .filter(|p| p.family == Family::Smooth2d && p.kernel == Kernel::CubicSpline && p.level < 2)
        .map(|p| run_point(Mode::Quick, p, 1, false))
        .collect();
    let report = Report::new(rows);
    let path = dir.join("tradeoff.rrd");
    sphlab::study::record::save_tradeoff(
        &report,
        &Target {
            save: Some(path.clone()),
            ..Target::default()
        },
    )
    .unwrap();
    let chunks = read_chunks(&path).unwrap();
    let e = entities(&chunks);
    for want in [
        "/tradeoff/report",
        "/tradeoff/smooth_2d/value/sph",
        "/tradeoff/smooth_2d/value/fpm",
        "/tradeoff/smooth_2d/grad/front",
    ] {
        assert!(e.iter().any(|x| x == want), "{want} not in {e:?}");
    }
    // the fpm points sit at (log10 cost, log10 error) of their rows
    let id = ComponentIdentifier::from("Points2D:positions");
    let logged: Vec<[f32; 2]> = chunks
        .iter()
        .filter(|c| c.entity_path().to_string() == "/tradeoff/smooth_2d/value/fpm")
        .filter_map(|c| c.components().get_array(id))
        .flat_map(|a| {
            (0..a.len())
                .flat_map(|i| {
                    let row = a.value(i);
                    let list = row
                        .as_any()
                        .downcast_ref::<rerun::external::arrow::array::FixedSizeListArray>()
                        .expect("positions are fixed-size lists")
                        .clone();
                    let v = list
                        .values()
                        .as_any()
                        .downcast_ref::<rerun::external::arrow::array::Float32Array>()
                        .expect("f32 positions")
                        .values()
                        .to_vec();
                    v.chunks(2).map(|p| [p[0], p[1]]).collect::<Vec<_>>()
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let want: Vec<[f32; 2]> = report
        .base(Family::Smooth2d)
        .filter(|r| r.point.scheme == Scheme::Fpm)
        .map(|r| {
            [
                r.pareto_cost().unwrap().log10() as f32,
                r.pareto_error("value").unwrap().log10() as f32,
            ]
        })
        .collect();
    assert_eq!(logged, want);
    verify_with_cli(&path);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn the_walls_carry_their_own_values_and_the_error_views_their_own_fields() {
    let dir = scratch("walls");
    // the tank coloured by pressure: the walls' positions once, their values each frame
    let path = dir.join("tank.rrd");
    let by = |f| Colouring { by: f, range: None };
    let tank = session("hydrostatic_tank", &[Change::Spacing(0.05)], 0.2);
    let (frames, _, _) = record_with(tank, &path, by(Field::Pressure), FieldSet::NONE);
    let chunks = read_chunks(&path).unwrap();
    verify_with_cli(&path);
    let fixed: Vec<&Chunk> = chunks
        .iter()
        .filter(|c| c.entity_path().to_string() == format!("/{WALLS}") && c.is_static())
        .collect();
    let colors = ComponentIdentifier::from("Points2D:colors");
    // a static colour would hide every frame's
    assert!(
        !fixed.is_empty()
            && fixed
                .iter()
                .all(|c| c.components().get_array(colors).is_none())
    );
    let walls = rows_of(&chunks, WALLS);
    assert_eq!(walls.len(), frames.len());
    for (row, f) in walls.iter().zip(&frames) {
        assert_eq!(row.step, f.step as i64);
        let want = f.wall_field(Field::Pressure).unwrap();
        let got = row.field(Field::Pressure).unwrap();
        assert_eq!(got.len(), f.walls.len());
        assert!(
            got.iter()
                .zip(want)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
        assert_eq!(row.colours.len(), f.walls.len());
    }
    // under the column the walls hold the hydrostatic pressure, at its surface none: two
    // ends of the map, two colours; the wall particles no fluid sees are grey
    let last = walls.last().unwrap();
    let f = frames.last().unwrap();
    let [r, g, b] = sphlab::colour::GREY;
    let grey = u32::from_be_bytes([r, g, b, 255]);
    let p = f.wall_field(Field::Pressure).unwrap();
    assert!(p.iter().any(|p| p.is_nan()));
    assert!((0..p.len()).all(|k| p[k].is_nan() == (last.colours[k] == grey)));
    let colour_at = |p: f64| {
        let k = f
            .wall_field(Field::Pressure)
            .unwrap()
            .iter()
            .position(|&q| (q - p).abs() < 0.3 * p.abs().max(100.0))
            .unwrap();
        last.colours[k]
    };
    assert_ne!(colour_at(0.0), colour_at(9810.0));

    // fpm with the applied errors: the scheme's error and the applied operator's, each
    // particle where the frame has it, differing in the band where fpm's step falls back
    let path = dir.join("fpm.rrd");
    let dam = session(
        "dam_break",
        &[Change::Spacing(0.05), Change::Scheme(Scheme::Fpm)],
        0.1,
    );
    let (frames, _, _) = record_with(dam, &path, by(Field::Pressure), FieldSet::APPLIED);
    let chunks = read_chunks(&path).unwrap();
    let (scheme, applied) = (
        rows_of(&chunks, SCHEME_ERROR),
        rows_of(&chunks, APPLIED_ERROR),
    );
    assert_eq!(scheme.len(), frames.len());
    assert_eq!(applied.len(), frames.len());
    for ((s, a), f) in scheme.iter().zip(&applied).zip(&frames) {
        let xy: Vec<[f32; 2]> = f
            .position
            .iter()
            .map(|p| [p.x as f32, p.y as f32])
            .collect();
        assert_eq!(s.positions, xy);
        assert_eq!(a.positions, xy);
        let pge = f.field(Field::PressureGradientError).unwrap();
        let band: Vec<usize> = (0..f.len()).filter(|&k| pge[k] > 1e-2).collect();
        assert!(!band.is_empty());
        assert!(band.iter().all(|&k| s.colours[k] != a.colours[k]));
        // the corrected interior: both at round-off, colours of the map's bottom decade
        let bottom = s.colours[(0..f.len()).find(|&k| pge[k] < 1e-12).unwrap()];
        assert!(band.iter().all(|&k| a.colours[k] != bottom));
    }
}

#[test]
fn a_wall_model_switch_is_an_event_of_the_recording() {
    // the Couette channel switched to free-slip walls while it runs: the recording's
    // events hold the switch at its step, and the frames after it go on
    let dir = scratch("walls-switch");
    let path = dir.join("couette.rrd");
    let (tx, rx) = std::sync::mpsc::channel();
    tx.send(SessionCommand::Apply(Change::Walls(
        sphlab::physics::walls::WallModel::FreeSlip,
    )))
    .unwrap();
    let s = session("couette", &[], 0.05).with_commands(rx);
    let (frames, _, session) = record(s, &path);
    assert!(session.divergence().is_none());
    assert_eq!(
        session.settings().walls,
        sphlab::physics::walls::WallModel::FreeSlip
    );
    let chunks = read_chunks(&path).unwrap();
    assert!(
        events(&chunks).iter().any(|t| t == "walls = free_slip"),
        "{:?}",
        events(&chunks)
    );
    assert!(frames.len() > 2);
    verify_with_cli(&path);
    std::fs::remove_dir_all(dir).unwrap();
}
