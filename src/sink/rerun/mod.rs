//! The rerun sink: a run as a rerun recording — an `.rrd` file, a live viewer, or both.
//!
//! [`RerunSink`] writes what a [`Frame`] holds so that a run can be replayed and inspected
//! in the rerun viewer (`rerun OUT.rrd`):
//!
//! | entity | what | when |
//! | --- | --- | --- |
//! | `info` | markdown: case, scheme, kernel, Δx, h, c0, physics terms, integrator, colouring | static |
//! | `fluid` | a transform that flips y (rerun's 2D views draw y downwards) | static |
//! | `fluid/walls` | wall particles, points of radius Δx/2: grey, or coloured on the fluid's map by the colour field where a wall model computes it (`pressure`, `density`, `speed`, `pressure_error`), with those fields per wall particle | static positions / every frame |
//! | `errors/scheme`, `errors/applied` | with the applied operators' errors recorded (`--applied-errors`): the fluid particles coloured by the scheme's `first_error` and by the applied `pressure_gradient_error`, on one log10 map (`plots/error_range/{min,max}`), in two views side by side (with grey walls, `errors/walls`) | every frame |
//! | `fluid/domain` | a periodic box's sides, a grey rectangle | static |
//! | `fluid/particles` | fluid particles, radius Δx/2, coloured by one field through a viridis-like map; per particle the fields of the registry ([`crate::fields::FIELDS`], SI units; all but the applied operators' errors unless `--applied-errors` asks for them) — click a particle to see them | every frame |
//! | `events` | text log: every applied, pending or refused change of a setting (scheme, kernel, CFL, …) with its step, resets, the divergence, how the run ended | at the step |
//! | `plots/colour_range/{min,max}` | the field values mapped to the two ends of the colour map | every frame |
//! | `plots/{kinetic_energy,fluid_volume,fallbacks,spray}/simulation`, `plots/steps_per_second` | time series (`spray`: fluid particles flying in spray clusters) | every frame |
//! | `plots/surge_front/{simulation,martin_moyce,martin_moyce_from_release}` | dam break: Z = x/a; Martin & Moyce's points on their own clock (T = 1.19 where the simulated front reaches Z = 1.44, logged once it has) and counted from the release, t = T/√(2g/a) | every frame / once |
//! | `plots/residual_height/{simulation,martin_moyce}` | dam break: H = y/(n²a), reference at t = τ/√(g/a) | every frame / once |
//! | `plots/surface_curvature/{simulation,young_laplace}` | droplets: mean surface curvature and 1/R | every frame |
//! | `plots/interior_pressure/{simulation,laplace}` | droplets: interior pressure and σ/R | every frame |
//! | `plots/shape_modes/{mode2,mode4}` | droplets: mode-2 amplitude (mass quadrupole) and mode-4 amplitude (surface radius), % of R | every frame |
//! | `plots/mode2_work/{pressure,viscosity,surface_tension,…}` | oscillating drop: the work each force term has done on mode 2 since t = 0, nJ/m (viscosity's falls steadily; a conservative restoring force's returns to 0 at every turning point of the motion) | every frame |
//!
//! Every plot is declared by the case ([`crate::case::Plot`]); after a reset the next
//! run's simulated lines are logged beside the first's as `…/simulation_run2` and so on.
//!
//! Timelines: `step` (sequence: steps taken) and `sim_time` (duration: simulated seconds).
//! rerun's wall-clock `log_time` timeline is switched off so that the data of a recording
//! depends only on the run (the recording id, its start-time property, the blueprint's ids
//! and the `steps_per_second` plot still differ between two recordings of the same run).
//! A blueprint lays out the viewer: the particles large, the events and info below them,
//! each simulated curve in one plot with its reference.
//!
//! The studies' recordings (the 1D consistency study, the trade study) are written by
//! [`crate::study::record`] with this module's [`open`], [`close`] and blueprint.

mod recording;

pub use recording::RerunSink;

use crate::sink::SinkError;
use rerun::blueprint::{Blueprint, BlueprintActivation, ContainerLike, TimePanel};
use rerun::external::re_uri::ProxyUri;
use rerun::sink::{FileSink, GrpcSink, LogSink};
use rerun::{RecordingStream, RecordingStreamBuilder, Transform3D};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The sequence timeline: steps taken.
pub const STEP_TIMELINE: &str = "step";
/// The duration timeline: simulated time, s.
pub const SIM_TIME_TIMELINE: &str = "sim_time";
/// The application id recordings are filed under in the viewer.
pub const APPLICATION_ID: &str = "sphlab";
/// The URL of a viewer on this machine's default port, e.g. for `--connect`.
pub const DEFAULT_CONNECT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";
/// The entity of the fluid particles.
pub const PARTICLES: &str = "fluid/particles";
/// The entity of the wall particles.
pub const WALLS: &str = "fluid/walls";
/// The parent of the two error views' particles (y flipped like `fluid`).
pub const ERRORS: &str = "errors";
/// The fluid particles coloured by the scheme's first-order error (`first_error`), when
/// the applied operators' errors are recorded.
pub const SCHEME_ERROR: &str = "errors/scheme";
/// The fluid particles coloured by the applied pressure operator's error
/// (`pressure_gradient_error`), beside [`SCHEME_ERROR`] on one map.
pub const APPLIED_ERROR: &str = "errors/applied";
/// The entity of a periodic box's sides.
pub const DOMAIN: &str = "fluid/domain";
/// The entity of the text events.
pub const EVENTS: &str = "events";

/// The viewer executable `--spawn` starts.
const VIEWER: &str = "rerun";
/// How long `finish` waits for a live viewer to take the last data.
const FLUSH_TIMEOUT: Duration = Duration::from_secs(30);

/// What went wrong opening or writing a recording. Each message is one line.
#[derive(Debug, thiserror::Error)]
pub enum RerunError {
    /// The `.rrd` file cannot be created.
    #[error("cannot create {path}: {reason}")]
    Save {
        /// The path asked for.
        path: PathBuf,
        /// Why not.
        reason: String,
    },
    /// The URL is not a rerun gRPC proxy URL.
    #[error("'{url}' is not a rerun gRPC proxy URL like {DEFAULT_CONNECT_URL}: {reason}")]
    Url {
        /// The URL given.
        url: String,
        /// Why not.
        reason: String,
    },
    /// Nothing listens at the URL.
    #[error(
        "no rerun viewer or server is listening at {url}; start one with `rerun`, or use --spawn"
    )]
    Unreachable {
        /// The URL given.
        url: String,
    },
    /// `rerun` is not on PATH.
    #[error(
        "the rerun viewer executable `{VIEWER}` is not on PATH; `pip install rerun-sdk==0.36.3` provides it"
    )]
    ViewerNotFound,
    /// The viewer was found but could not be started.
    #[error("cannot start the rerun viewer: {0}")]
    Spawn(String),
    /// Nowhere to record to: no file, no viewer, no URL.
    #[error("nothing to record to: give a file to save, --spawn or --connect")]
    NoTarget,
    /// The recording stream failed (building, flushing).
    #[error("recording failed: {0}")]
    Stream(String),
}

impl RerunError {
    /// The command-line option the error belongs to (`--save`, `--connect`, `--spawn`), so
    /// the CLI can prefix its one-line message.
    pub fn option(&self) -> &'static str {
        match self {
            RerunError::Save { .. } => "--save",
            RerunError::Url { .. } | RerunError::Unreachable { .. } => "--connect",
            RerunError::ViewerNotFound | RerunError::Spawn(_) => "--spawn",
            RerunError::NoTarget | RerunError::Stream(_) => "rerun",
        }
    }
}

impl From<RerunError> for SinkError {
    fn from(e: RerunError) -> Self {
        SinkError {
            sink: "rerun",
            message: e.to_string(),
        }
    }
}

/// Where a recording goes. Any combination; at least one.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Target {
    /// Write an `.rrd` file here.
    pub save: Option<PathBuf>,
    /// Start a viewer (`rerun` on PATH) and stream to it.
    pub spawn: bool,
    /// Stream to a running viewer or server at this gRPC proxy URL
    /// (`rerun+http://HOST:PORT/proxy`).
    pub connect: Option<String>,
}

/// Open a recording stream to `target` named `name`, with the wall-clock `log_time`
/// timeline off. Fails before anything is logged if a file cannot be created, a URL does
/// not parse, or `--spawn` finds no viewer.
pub fn open(target: &Target, name: &str) -> Result<RecordingStream, RerunError> {
    let mut sinks: Vec<Box<dyn LogSink>> = Vec::new();
    if let Some(url) = &target.connect {
        let uri = parse_url(url)?;
        if !listening(&uri) {
            return Err(RerunError::Unreachable { url: url.clone() });
        }
        sinks.push(Box::new(GrpcSink::new(uri)));
    }
    if target.spawn {
        sinks.push(Box::new(spawn_viewer()?));
    }
    if let Some(path) = &target.save {
        let file = FileSink::new(path).map_err(|e| RerunError::Save {
            path: path.clone(),
            reason: io_reason(&e),
        })?;
        sinks.push(Box::new(file));
    }
    if sinks.is_empty() {
        return Err(RerunError::NoTarget);
    }
    let rec = RecordingStreamBuilder::new(APPLICATION_ID)
        .recording_name(name)
        .set_sinks(sinks)
        .map_err(|e| RerunError::Stream(e.to_string()))?;
    // Reproducible data: the only timelines are the ones the sink sets.
    rec.set_log_time_enabled(false);
    rec.set_log_tick_enabled(false);
    Ok(rec)
}

/// Flush everything and close the stream's sinks, so that a file gets its footer and is
/// complete. Safe to call more than once.
pub fn close(rec: &RecordingStream) -> Result<(), RerunError> {
    let flushed = rec.flush_with_timeout(FLUSH_TIMEOUT);
    // dropping the sinks finishes the file (footer) even if a live viewer did not answer
    rec.disconnect();
    flushed.map_err(|e| RerunError::Stream(e.to_string()))
}

fn parse_url(url: &str) -> Result<ProxyUri, RerunError> {
    url.parse::<ProxyUri>().map_err(|e| RerunError::Url {
        url: url.to_string(),
        reason: e.to_string(),
    })
}

/// True when something accepts TCP connections at the URL's host and port (within 2 s):
/// a URL nobody listens at fails at once instead of after the run.
fn listening(uri: &ProxyUri) -> bool {
    use std::net::ToSocketAddrs;
    let host = uri.origin.format_host();
    let host = host.trim_start_matches('[').trim_end_matches(']');
    (host, uri.origin.port)
        .to_socket_addrs()
        .is_ok_and(|mut addrs| {
            addrs.any(|a| std::net::TcpStream::connect_timeout(&a, Duration::from_secs(2)).is_ok())
        })
}

/// The innermost cause of a file-sink error (the OS message), on one line.
fn io_reason(e: &dyn std::error::Error) -> String {
    let mut cause = e;
    while let Some(next) = cause.source() {
        cause = next;
    }
    cause.to_string().replace('\n', " ")
}

/// True when an executable called `name` is in one of PATH's directories.
fn on_path(name: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|paths| {
        std::env::split_paths(&paths).any(|dir| {
            let p = dir.join(name);
            p.is_file() && is_executable(&p)
        })
    })
}

#[cfg(unix)]
fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    p.metadata()
        .is_ok_and(|m| m.permissions().mode() & 0o111 != 0)
}

#[cfg(not(unix))]
fn is_executable(_p: &Path) -> bool {
    true
}

/// Start `rerun` (or reuse a viewer already listening on the default port) and return a
/// gRPC sink to it.
fn spawn_viewer() -> Result<GrpcSink, RerunError> {
    if !on_path(VIEWER) {
        return Err(RerunError::ViewerNotFound);
    }
    let opts = rerun::SpawnOptions {
        wait_for_bind: true,
        ..Default::default()
    };
    let info = rerun::spawn(&opts).map_err(|e| match e {
        rerun::SpawnError::ExecutableNotFoundInPath { .. } => RerunError::ViewerNotFound,
        e => RerunError::Spawn(e.to_string().replace('\n', " ")),
    })?;
    let uri = parse_url(&format!("rerun+http://127.0.0.1:{}/proxy", info.port))?;
    if !listening(&uri) {
        return Err(RerunError::Spawn(format!(
            "the viewer did not start listening on port {}; it needs a display (see its messages above)",
            info.port
        )));
    }
    Ok(GrpcSink::new(uri))
}

/// rerun's 2D views draw y downwards; this transform on the parent entity (`fluid`,
/// `consistency`) flips the picture so that y points up, while the logged positions stay
/// the physical ones.
pub(crate) fn y_up() -> Transform3D {
    Transform3D::from_scale([1.0, -1.0, 1.0])
}

/// Send `root` as the recording's active blueprint, with `timeline` selected if given.
pub fn send_blueprint(
    rec: &RecordingStream,
    root: impl Into<ContainerLike>,
    timeline: Option<&str>,
) -> Result<(), rerun::RecordingStreamError> {
    let mut bp = Blueprint::new(root).with_auto_views(false);
    if let Some(t) = timeline {
        bp = bp.with_time_panel(TimePanel::new().with_timeline(t));
    }
    bp.send(rec, BlueprintActivation::default())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_targets_are_one_line_errors() {
        let e = open(&Target::default(), "x").err().unwrap();
        assert!(matches!(e, RerunError::NoTarget));
        let e = open(
            &Target {
                connect: Some("not a url".into()),
                ..Default::default()
            },
            "x",
        )
        .err()
        .unwrap();
        assert_eq!(e.option(), "--connect");
        assert!(!e.to_string().contains('\n'), "{e}");
        let e = open(
            &Target {
                save: Some("/nonexistent-dir/x.rrd".into()),
                ..Default::default()
            },
            "x",
        )
        .err()
        .unwrap();
        assert_eq!(e.option(), "--save");
        assert!(
            e.to_string()
                .starts_with("cannot create /nonexistent-dir/x.rrd"),
            "{e}"
        );
        assert!(!e.to_string().contains('\n'), "{e}");
    }
}
