//! The trade study: its points as independent jobs (GNU parallel), its convergence orders
//! against theory, and its refusals of bad input.

use sphlab::study::tradeoff::report::Report;
use sphlab::study::tradeoff::{Family, Mode, Row, batch, plan, run_point};
use sphlab::{Kernel, Scheme};
use std::path::Path;
use std::process::Command;

fn sphlab() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sphlab"))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("sphlab-tradeoff-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The selection the batch test runs: a smooth-field case and the dam break (each point
/// a few tenths of a second at the quick study's coarsest levels), two schemes, one kernel.
const SELECT: [&str; 6] = [
    "--case",
    "smooth_2d,dam_break",
    "--scheme",
    "sph,fpm",
    "--kernel",
    "cubic_spline",
];

fn report_of(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("tradeoff.json")).expect("tradeoff.json");
    serde_json::from_str(&text).expect("valid JSON")
}

/// The rows without their measured costs (which differ from run to run), and the orders.
fn accuracy(v: &serde_json::Value) -> (Vec<serde_json::Value>, serde_json::Value) {
    let rows = v["rows"]
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| {
            let mut r = r.clone();
            r.as_object_mut().expect("a row").remove("cost");
            r
        })
        .collect();
    (rows, v["orders"].clone())
}

#[test]
fn points_run_through_gnu_parallel_collect_into_the_table_a_single_run_writes() {
    use sphlab::testing::{Tool, require};
    if !require(
        Tool::GnuParallel,
        "points_run_through_gnu_parallel_collect_into_the_table_a_single_run_writes",
    ) {
        return;
    }
    let single = tmp("single");
    let status = sphlab()
        .args(["tradeoff", "--quick", "-q", "--no-rrd", "--out"])
        .arg(&single)
        .args(SELECT)
        .status()
        .expect("runs");
    assert!(status.success());

    let list = sphlab()
        .args(["tradeoff", "--quick", "--list"])
        .args(SELECT)
        .output()
        .expect("runs");
    assert!(list.status.success());
    let listing = String::from_utf8(list.stdout).expect("utf-8");
    let ids: Vec<&str> = listing
        .lines()
        .map(|l| l.split('\t').next().expect("an id"))
        .collect();
    // 2 schemes × 3 levels × 3 h/Δx (smooth) + 2 × 3 × 2 (dam break) + the dam break's
    // own fpm/cubic at 3 levels with split terms, no δ, no α, shifting, no-slip walls and
    // dynamic walls
    assert_eq!(ids.len(), 18 + 12 + 18, "{listing}");

    let batch = tmp("batch");
    let exe = env!("CARGO_BIN_EXE_sphlab");
    let out = Command::new("parallel")
        .args(["--will-cite", "-j", "2", "--halt", "now,fail=1"])
        .arg(format!(
            "{exe} tradeoff --quick -q --point {{}} --out {}",
            batch.display()
        ))
        .arg(":::")
        .args(&ids)
        .output()
        .expect("parallel runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let status = sphlab()
        .args(["tradeoff", "-q", "--no-rrd", "--collect"])
        .arg(&batch)
        .status()
        .expect("runs");
    assert!(status.success());

    let (a, b) = (report_of(&single), report_of(&batch));
    let ((rows_a, orders_a), (rows_b, orders_b)) = (accuracy(&a), accuracy(&b));
    assert_eq!(rows_a.len(), ids.len());
    assert_eq!(rows_b.len(), ids.len());
    for (ra, rb) in rows_a.iter().zip(&rows_b) {
        assert_eq!(ra, rb, "the rows' errors, steps and statuses");
    }
    assert_eq!(orders_a, orders_b, "the convergence orders");
    // every point ran in its own process, so each knows its peak memory
    for r in b["rows"].as_array().unwrap() {
        let m = r["cost"]["peak_memory_bytes"]
            .as_u64()
            .expect("peak memory");
        assert!(m > 1 << 20, "{m}");
    }
    for name in [
        "tradeoff.md",
        "tradeoff.csv",
        "pareto_dam_break.svg",
        "pareto_smooth_2d.svg",
    ] {
        assert!(batch.join(name).is_file(), "{name}");
    }
    let _ = std::fs::remove_dir_all(&single);
    let _ = std::fs::remove_dir_all(&batch);
}

fn smooth_rows(schemes: &[Scheme], kernels: &[Kernel]) -> Vec<Row> {
    plan(Mode::Quick)
        .iter()
        .filter(|p| {
            p.family == Family::Smooth1d
                && schemes.contains(&p.scheme)
                && kernels.contains(&p.kernel)
        })
        .map(|p| run_point(Mode::Quick, p, 1, false))
        .collect()
}

#[test]
fn measured_orders_on_smooth_fields_match_the_theory_of_each_scheme() {
    // Quinlan, Basa & Lastiwka 2006, at fixed h/Δx on jittered particles: a
    // first-order-consistent scheme (fpm, kgf) reproduces linear fields, so its value
    // error is the O(h²) of the quadratic term — order 2 — wherever it has neighbours;
    // sph's gradient carries the discretisation error ~ (Δx/h)^β / h of the random
    // particle volumes, which at fixed h/Δx grows as 1/h — order −1.
    let rows = smooth_rows(&[Scheme::Sph, Scheme::Fpm, Scheme::Kgf], &Kernel::ALL);
    let report = Report::new(rows);
    let order = |scheme: Scheme, metric: &str| -> Vec<f64> {
        report
            .orders
            .iter()
            .filter(|o| o.scheme == scheme && o.metric == metric && o.against == "spacing")
            .map(|o| o.order)
            .collect()
    };
    for scheme in [Scheme::Fpm, Scheme::Kgf] {
        let v = order(scheme, "value_interior");
        assert_eq!(v.len(), 12, "4 kernels × 3 h/Δx");
        for o in v {
            // measured 1.95–1.98 over N = 20–160 (every kernel and h/Δx); the band
            // leaves room for the jitter's scatter at the coarsest level
            assert!((1.9..2.05).contains(&o), "{scheme} value order {o}");
        }
        for o in order(scheme, "value_boundary") {
            // one-sided supports: the correction still reproduces the linear part, so
            // the error stays O(h²) (measured 1.74–1.95: the coarsest levels have few
            // interior neighbours)
            assert!(o > 1.65, "{scheme} boundary value order {o}");
        }
    }
    for o in order(Scheme::Sph, "grad_interior") {
        // measured −1.27 to −1.15
        assert!((-1.4..-0.9).contains(&o), "sph gradient order {o}");
    }
    for o in order(Scheme::Sph, "value_interior") {
        // the discretisation floor: no convergence (measured −0.13 to 0.38)
        assert!(o.abs() < 0.5, "sph interior value order {o}");
    }
    for o in order(Scheme::Sph, "value_boundary") {
        // f = 1 at the ends and the support cut there: an O(1) error that does not
        // fall with Δx (measured 0.05 to 0.12)
        assert!(o.abs() < 0.25, "sph boundary value order {o}");
    }
}

#[test]
fn bad_input_is_refused_with_the_option_and_what_is_allowed() {
    let out = sphlab()
        .args(["tradeoff", "--quick", "--point", "100000", "--out"])
        .arg(tmp("bad"))
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    let last = plan(Mode::Quick).len() - 1;
    assert!(
        err.contains(&format!(
            "--point 100000: the quick study has points 0 to {last}"
        )),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");

    let empty = tmp("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let out = sphlab()
        .args(["tradeoff", "--collect"])
        .arg(&empty)
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no rows"));

    let rows = empty.join("rows");
    std::fs::create_dir_all(&rows).unwrap();
    std::fs::write(rows.join("3.json"), "{ not a row").unwrap();
    let out = sphlab()
        .args(["tradeoff", "--collect"])
        .arg(&empty)
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("3.json") && err.contains("not a row"), "{err}");

    let out = sphlab()
        .args(["tradeoff", "--case", "dam_brake", "--list"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("dam_break"));
    let _ = std::fs::remove_dir_all(&empty);
}

#[test]
fn rows_of_one_point_run_twice_agree_and_a_missing_row_directory_is_reported() {
    let p = plan(Mode::Quick)
        .into_iter()
        .find(|p| p.family == Family::DamBreak && p.level == 0 && p.scheme == Scheme::Sph)
        .unwrap();
    let a = run_point(Mode::Quick, &p, 1, false);
    let b = run_point(Mode::Quick, &p, 2, false);
    // the engine's results do not depend on the number of threads
    assert_eq!(a.accuracy(), b.accuracy());
    assert_eq!(a.status, "ok", "{:?}", a.message);
    // the front against Martin & Moyce on their clock at Δx = 0.06 m (8 particles across
    // the column): measured 0.089, inside the 0.15 the case's own resolution is held to;
    // a front that lags or leads by a step of the table is off by ≥ 0.3
    let front = a.errors["front"];
    assert!(front < 0.12, "{front}");
    assert!(matches!(
        batch::read_rows(&tmp("none")),
        Err(batch::BatchError::NoRows { .. })
    ));
}
