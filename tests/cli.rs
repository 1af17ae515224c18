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
