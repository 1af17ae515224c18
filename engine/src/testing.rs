//! What the test suite needs of the machine, said in one place.
//!
//! A test that needs a tool (a program on `PATH`, a CPU feature) asks [`require`] first.
//! Under CI (the environment variable `CI` set to `true` or `1`, as `.ci/run` and every CI
//! service set it) a missing tool **fails** the test with one line naming the tool and how
//! `.ci/run` installs it, so a green CI run has run every test. Elsewhere the test is
//! skipped, and says so in a line written straight to the terminal's standard error: the
//! test harness captures what `eprintln!` prints and shows it only for a failing test, so a
//! skip told that way would pass unseen.

use std::io::Write;

/// Something a test needs of the machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tool {
    /// `xvfb-run` (a virtual X display) with Mesa's software OpenGL: the panel's real
    /// window.
    XvfbRun,
    /// The rerun CLI (`rerun rrd verify`), from the PyPI package `rerun-sdk`.
    RerunCli,
    /// GNU parallel: the trade study's points as independent jobs.
    GnuParallel,
}

impl Tool {
    /// The program's name on `PATH`.
    pub fn program(self) -> &'static str {
        match self {
            Tool::XvfbRun => "xvfb-run",
            Tool::RerunCli => "rerun",
            Tool::GnuParallel => "parallel",
        }
    }

    /// How `.ci/run` installs it (and how a developer can).
    pub fn install(self) -> &'static str {
        match self {
            Tool::XvfbRun => {
                "apt-get install xvfb xauth libgl1 libglx-mesa0 libgl1-mesa-dri (.ci/run does)"
            }
            Tool::RerunCli => {
                "pip install rerun-sdk==0.36.3 into a virtual environment and put its bin/ on \
                 PATH (.ci/run does, in ~/.cache/sphlab/rerun-venv)"
            }
            Tool::GnuParallel => "apt-get install parallel (.ci/run does)",
        }
    }

    /// Is it on `PATH`?
    pub fn found(self) -> bool {
        on_path(self.program())
    }
}

/// Is `program` an executable file in a directory of `PATH`?
pub fn on_path(program: &str) -> bool {
    let Some(path) = std::env::var_os("PATH") else {
        return false;
    };
    std::env::split_paths(&path).any(|dir| {
        let f = dir.join(program);
        f.is_file() && is_executable(&f)
    })
}

#[cfg(unix)]
fn is_executable(f: &std::path::Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    f.metadata()
        .is_ok_and(|m| m.permissions().mode() & 0o111 != 0)
}

#[cfg(not(unix))]
fn is_executable(_: &std::path::Path) -> bool {
    true
}

/// Is this run under CI (`CI` is `true` or `1`)?
pub fn under_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true" || v == "1")
}

/// True when `tool` is there. When it is not: under CI, panics with one line naming it
/// and how `.ci/run` installs it; elsewhere writes that the test `test` is skipped
/// (straight to standard error, past the harness's capture) and returns false.
pub fn require(tool: Tool, test: &str) -> bool {
    if tool.found() {
        return true;
    }
    missing(test, tool.program(), tool.install())
}

/// [`require`] for a need that is not a program: `have` says whether it is met, `what`
/// names it and `how` says what would meet it.
pub fn require_that(have: bool, what: &str, how: &str, test: &str) -> bool {
    have || missing(test, what, how)
}

/// [`require_that`] for a CPU with vector lanes the engine uses (AVX2 on x86-64, NEON on
/// aarch64): the tests that compare the vector passes with the plain ones.
pub fn require_lanes(test: &str) -> bool {
    require_that(
        crate::lanes::Backend::best() != crate::lanes::Backend::Plain,
        "a CPU with vector lanes the engine uses (AVX2 on x86-64, NEON on aarch64)",
        "an x86-64-v3 or an aarch64 machine (CI runs on both); the plain path is tested on \
         any CPU",
        test,
    )
}

fn missing(test: &str, what: &str, how: &str) -> bool {
    let line = verdict(under_ci(), test, what, how);
    // past the harness's capture of print!/eprint!: a skip must be seen
    let _ = writeln!(std::io::stderr().lock(), "{line}");
    false
}

/// What a missing need means: under CI a panic with the line naming it; elsewhere the
/// line that says the test is skipped.
fn verdict(ci: bool, test: &str, what: &str, how: &str) -> String {
    let line = format!("{test} needs {what}, which this machine lacks: {how}");
    if ci {
        panic!("{line}");
    }
    format!("SKIPPED: {line}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_program_is_found_on_path_and_a_missing_one_is_not() {
        // `sh` is on every unix PATH this suite runs on; a name no one installs is not
        assert!(on_path("sh"));
        assert!(!on_path("sphlab-no-such-program-7f3a"));
    }

    #[test]
    fn a_met_need_passes_whatever_ci_says() {
        assert!(require_that(true, "a thing", "how", "this test"));
    }

    #[test]
    fn an_unmet_need_fails_under_ci_with_the_tool_named_and_is_a_skip_elsewhere() {
        let r = std::panic::catch_unwind(|| verdict(true, "t", "sphlab-no-such-tool", "do x"));
        let e = r.expect_err("a missing tool under CI must fail");
        let msg = e.downcast_ref::<String>().cloned().unwrap_or_default();
        assert_eq!(
            msg,
            "t needs sphlab-no-such-tool, which this machine lacks: do x"
        );
        let skip = verdict(false, "t", "sphlab-no-such-tool", "do x");
        assert_eq!(skip, format!("SKIPPED: {msg}"));
    }
}
