//! The `sphlab` command line: thin; it parses arguments and calls the library.

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use sphlab::colour::Colouring;
use sphlab::session::{Command as SessionCommand, Session, SessionOptions};
use sphlab::settings::{Change, Settings};
use sphlab::sink::csv::CsvSink;
use sphlab::sink::rerun::{self as rr, RerunError, RerunSink, Target};
use sphlab::study::consistency::{self, ConsistencyConfig, Distribution, Function, SplitChoice};
use sphlab::study::tradeoff::{self, Family, Mode, batch, report::Report};
use sphlab::{Field, FieldSet, Integrator, Kernel, Scene, Scheme, Simulation};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Sender;

/// The command's output on stdout (`println!`'s arguments; [`put!`] without the line
/// end). A reader that has gone — a closed pipe, as in `sphlab check cases/*.toml |
/// head -1` — is not the program's failure: what nobody reads is dropped and the
/// command goes on and exits as it would (`println!` panics there). Any other write
/// error is said once on stderr.
macro_rules! say {
    ($($t:tt)*) => { write_out(&mut std::io::stdout(), format_args!("{}\n", format_args!($($t)*))) };
}

/// [`say!`] without the line end.
macro_rules! put {
    ($($t:tt)*) => { write_out(&mut std::io::stdout(), format_args!($($t)*)) };
}

/// [`say!`] for stderr (messages and errors).
macro_rules! say_err {
    ($($t:tt)*) => { write_out(&mut std::io::stderr(), format_args!("{}\n", format_args!($($t)*))) };
}

/// Write to stdout or stderr; a closed pipe is ignored, another error said once on
/// stderr (see [`say!`]).
fn write_out(w: &mut impl std::io::Write, args: std::fmt::Arguments<'_>) {
    static SAID: AtomicBool = AtomicBool::new(false);
    if let Err(e) = w.write_fmt(args).and_then(|_| w.flush())
        && e.kind() != std::io::ErrorKind::BrokenPipe
        && !SAID.swap(true, Ordering::Relaxed)
    {
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), "error: cannot write the output: {e}");
    }
}

#[derive(Parser)]
#[command(
    name = "sphlab",
    version,
    about = "Explore SPH and the schemes that repair its consistency"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a case headless (default: the built-in dam break), with progress and a summary.
    #[command(allow_negative_numbers = true)]
    Run(RunArgs),
    /// Load and validate a case file without running it; print what it derives.
    Check {
        /// Case files (TOML), or names of built-in cases (dam_break, square_droplet,
        /// oscillating_droplet).
        #[arg(required = true)]
        files: Vec<String>,
    },
    /// The paper's 1D consistency study: every scheme × kernel × function × distribution × h.
    #[command(allow_negative_numbers = true)]
    Consistency(ConsistencyArgs),
    /// Open the live explorer panel: a case running, switched live between schemes and
    /// kernels, its consistency errors per particle, its plots, a comparison of two
    /// schemes side by side, and the 1D study.
    #[command(allow_negative_numbers = true)]
    Gui(GuiArgs),
    /// The speed–accuracy trade study: every scheme × kernel at several resolutions and
    /// h/Δx on smooth fields, the drops, the dam break and the exact moving cases; error against cost, convergence
    /// orders, the cost of each term. Every point is an independent job (--list, --point,
    /// --collect) for a batch system.
    Tradeoff(TradeoffArgs),
}

#[derive(Args)]
struct TradeoffArgs {
    /// The quick study: coarser resolutions and shorter runs (a few minutes on 2 cores).
    #[arg(long)]
    quick: bool,
    /// Output directory (default: out/tradeoff, or out/tradeoff_quick with --quick). A
    /// whole run replaces the rows under DIR/rows; --point K adds its own.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print the (selected) points, one line each — number, case, scheme, kernel, level,
    /// Δx, h/Δx, variant, tab-separated — and exit.
    #[arg(long, conflicts_with_all = ["point", "collect"])]
    list: bool,
    /// Run point K only and write its row to DIR/rows/K.json (one job of a batch).
    #[arg(long, value_name = "K", conflicts_with = "collect")]
    point: Option<usize>,
    /// Merge the rows under DIR (DIR/rows/*.json) into the tables, figures and recording,
    /// written to DIR.
    #[arg(long, value_name = "DIR")]
    collect: Option<PathBuf>,
    /// Only these cases, comma-separated (smooth_1d, smooth_2d, square_droplet,
    /// oscillating_droplet, dam_break, elliptical_drop, central_drop, hydrostatic_tank,
    /// taylor_green, taylor_green_jittered, poiseuille, couette) or all.
    #[arg(long = "case", value_name = "LIST", default_value = "all", value_parser = parse_families)]
    cases: Names<Family>,
    /// Only these schemes, comma-separated, or all.
    #[arg(long, value_name = "LIST", default_value = "all", value_parser = parse_schemes)]
    scheme: Names<Scheme>,
    /// Only these kernels, comma-separated, or all.
    #[arg(long, value_name = "LIST", default_value = "all", value_parser = parse_kernels)]
    kernel: Names<Kernel>,
    /// Points run at once (default: the number of cores).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1024))]
    jobs: Option<u32>,
    /// Threads each point runs on (default 1, so that points side by side measure the
    /// cost per core).
    #[arg(long, value_name = "T", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1024))]
    threads: u32,
    /// Write no recording (DIR/tradeoff.rrd).
    #[arg(long = "no-rrd")]
    no_rrd: bool,
    /// No progress line.
    #[arg(long, short)]
    quiet: bool,
}

/// The spacing, scheme and kernel a run or the panel starts with, over the case's.
#[derive(Args)]
struct CaseChoice {
    /// Particle spacing Δx, m (overrides the case).
    #[arg(long, value_name = "DX")]
    spacing: Option<f64>,
    /// Scheme (sph, dsph, fpm, kgf; overrides the case).
    #[arg(long, value_enum)]
    scheme: Option<Scheme>,
    /// Kernel (overrides the case).
    #[arg(long, value_enum)]
    kernel: Option<Kernel>,
}

impl CaseChoice {
    fn changes(&self) -> Vec<Change> {
        let mut c = Vec::new();
        c.extend(self.spacing.map(Change::Spacing));
        c.extend(self.scheme.map(Change::Scheme));
        c.extend(self.kernel.map(Change::Kernel));
        c
    }
}

#[derive(Args)]
struct GuiArgs {
    /// Case file (TOML), or the name of a built-in case. Default: dam_break.
    case: Option<String>,
    #[command(flatten)]
    choice: CaseChoice,
    /// Start paused.
    #[arg(long)]
    paused: bool,
    /// Open on the 1D consistency study.
    #[arg(long)]
    study: bool,
    /// Open on the trade study's results (out/tradeoff/tradeoff.json, or the quick
    /// study's).
    #[arg(long, conflicts_with = "study")]
    tradeoff: bool,
    /// Also record the run to this rerun file (the panel's switches appear as events).
    #[arg(long, value_name = "OUT.rrd")]
    save: Option<PathBuf>,
    /// Also stream the run to a rerun viewer it starts.
    #[arg(long)]
    spawn: bool,
    /// Close the window after T seconds and print the frame rate and the simulation's
    /// steps per second (for scripted runs).
    #[arg(long = "quit-after", value_name = "T")]
    quit_after: Option<f64>,
    /// The most views of the running simulation per second (1 to 120; default 20): each
    /// view is a frame the worker builds and the window draws, time the simulation shares.
    #[arg(long = "views-per-second", value_name = "N", value_parser = parse_views)]
    views_per_second: Option<f32>,
}

#[derive(Args)]
struct ConsistencyArgs {
    /// Number of particles (≥ 2).
    #[arg(long, default_value_t = 10, value_parser = parse_particles)]
    particles: usize,
    /// h/Δx factors, comma-separated, each positive and finite.
    #[arg(long = "h-factor", value_name = "LIST", default_value = "1.0,1.2", value_parser = parse_positive_list)]
    h_factor: PositiveList,
    /// Cell-width ratio of the non-uniform distribution (positive, finite).
    #[arg(long, value_name = "R", default_value_t = consistency::PAPER_RATIO, value_parser = parse_positive)]
    ratio: f64,
    /// First cell width of the non-uniform distribution. Default: the paper's 0.0628 with
    /// 10 particles and ratio 1.1, otherwise the width that makes the cells fill [0, 1].
    #[arg(long = "first-width", value_name = "W", value_parser = parse_positive)]
    first_width: Option<f64>,
    /// Random displacement of each particle, a fraction of its cell width in [0, 1).
    #[arg(long, value_name = "FRACTION", default_value_t = 0.0, value_parser = parse_jitter)]
    jitter: f64,
    /// Seed of the jitter.
    #[arg(long, value_name = "S", default_value_t = 0)]
    seed: u64,
    /// Position of the jump, strictly inside (0, 1).
    #[arg(long, value_name = "X", default_value_t = 0.5, value_parser = parse_discontinuity)]
    discontinuity: f64,
    /// How supports treat the jump: paper (split off for sph and dsph, on for fpm and kgf:
    /// what the paper's figures show), on, off, both (off and on), jump (Liu, Liu & Lam's
    /// jump term on the whole support, labelled +jump) or all (off, on and jump).
    #[arg(long, value_enum, default_value_t = SplitChoice::Paper)]
    split: SplitChoice,
    /// Schemes, comma-separated (sph, dsph, fpm, kgf) or all.
    #[arg(long, value_name = "LIST", default_value = "all", value_parser = parse_schemes)]
    scheme: Names<Scheme>,
    /// Kernels, comma-separated (cubic_spline, quintic_spline, gaussian, wendland_c2) or all.
    #[arg(long, value_name = "LIST", default_value = "all", value_parser = parse_kernels)]
    kernel: Names<Kernel>,
    /// Functions, comma-separated (c0, c1) or all.
    #[arg(long, value_name = "LIST", default_value = "all", value_parser = parse_functions)]
    function: Names<Function>,
    /// Distributions, comma-separated (uniform, nonuniform) or all.
    #[arg(long, value_name = "LIST", default_value = "all", value_parser = parse_distributions)]
    distribution: Names<Distribution>,
    /// Write one row per particle per case to this CSV file.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Directory for the SVG figures (f and f′ per scheme against the exact curve).
    #[arg(long, value_name = "DIR", default_value = "out/consistency")]
    plots: PathBuf,
    /// Write no figures.
    #[arg(long = "no-plots")]
    no_plots: bool,
    /// Also record the figures as a rerun recording (view with `rerun OUT.rrd`).
    #[arg(long, value_name = "OUT.rrd")]
    save: Option<PathBuf>,
}

#[derive(Args)]
struct RunArgs {
    /// Case file (TOML), or the name of a built-in case (dam_break, square_droplet,
    /// oscillating_droplet). Default: dam_break.
    #[arg(default_value = "dam_break")]
    case: String,
    /// Stop at this simulated time, s, instead of the case's end time.
    #[arg(long, value_name = "T")]
    until: Option<f64>,
    #[command(flatten)]
    choice: CaseChoice,
    /// Time integrator (overrides the case's time.integrator).
    #[arg(long, value_enum)]
    integrator: Option<Integrator>,
    /// h/Δx (overrides the case's method.h_factor; 0.8 to 3).
    #[arg(long = "h-factor", value_name = "F")]
    h_factor: Option<f64>,
    /// Acoustic CFL factor (overrides the case's time.cfl; in (0, 1]).
    #[arg(long, value_name = "C")]
    cfl: Option<f64>,
    /// Artificial-viscosity α (overrides physics.artificial_viscosity; 0 switches it off).
    #[arg(long, value_name = "A")]
    alpha: Option<f64>,
    /// δ-SPH δ (overrides physics.density_diffusion; 0 switches it off).
    #[arg(long, value_name = "D")]
    delta: Option<f64>,
    /// Switch the case's surface tension off (or on).
    #[arg(long = "surface-tension", value_name = "on|off", value_parser = parse_on_off)]
    surface_tension: Option<bool>,
    /// What the walls do to the viscous term (overrides walls.model).
    #[arg(long, value_enum)]
    walls: Option<sphlab::physics::walls::WallModel>,
    /// Particle shifting after each step, on or off (overrides physics.shifting).
    #[arg(long, value_name = "on|off", value_parser = parse_on_off)]
    shifting: Option<bool>,
    /// Simulated time between frames, s (overrides output.frame_interval).
    #[arg(long = "frame-interval", value_name = "T")]
    frame_interval: Option<f64>,
    /// The pair passes on the CPU's vector instructions (on, the default: the fastest the
    /// CPU has) or on the plain path (off); the same results bit for bit. The summary
    /// names the one used.
    #[arg(long, value_name = "on|off", value_parser = parse_on_off)]
    simd: Option<bool>,
    /// Write the summary as JSON to this file.
    #[arg(long, value_name = "FILE.json")]
    summary: Option<PathBuf>,
    /// Compute the surface curvature as a diagnostic even where the case needs none.
    #[arg(long)]
    curvature: bool,
    /// Evaluate the pairwise terms (continuity, pressure, viscosity, free surface) in
    /// separate passes, so the time per term is measured one by one (slower: by default
    /// they share one sweep over the pairs and are timed together).
    #[arg(long)]
    split_terms: bool,
    /// No progress line.
    #[arg(long, short)]
    quiet: bool,
    /// Record the run to this rerun file. Without --save, --spawn or --connect the run is
    /// recorded to out/<case>.rrd.
    #[arg(long, value_name = "OUT.rrd")]
    save: Option<PathBuf>,
    /// Start a rerun viewer (`rerun` on PATH) and stream the run to it live.
    #[arg(long)]
    spawn: bool,
    /// Stream the run live to a rerun viewer or server at this gRPC URL, e.g.
    /// rerun+http://127.0.0.1:9876/proxy.
    #[arg(long, value_name = "URL")]
    connect: Option<String>,
    /// Record nothing.
    #[arg(long = "no-record", conflicts_with_all = ["save", "spawn", "connect"])]
    no_record: bool,
    /// Hand every N-th frame to the recording (the summary still uses every frame).
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    every: u32,
    /// Also write every recorded frame as a CSV file (one row per particle, every field but
    /// the applied operators' errors unless --applied-errors) into this directory.
    #[arg(long, value_name = "DIR")]
    csv: Option<PathBuf>,
    /// The field that colours the particles in the recording.
    #[arg(long, value_enum, alias = "color", default_value_t = Field::Pressure)]
    colour: Field,
    /// Fixed colour range MIN,MAX in the field's units (default: each frame's min..max).
    #[arg(long = "colour-range", alias = "color-range", value_name = "MIN,MAX", value_parser = parse_range)]
    colour_range: Option<(f64, f64)>,
    /// Also record the errors of the operators the step applied (pressure_operator,
    /// pressure_gradient_error, divergence_error, laplacian_error): a few passes of each
    /// term per frame, about a sixth of a recorded dam break's run (the colour field is
    /// recorded whichever it is).
    #[arg(long = "applied-errors")]
    applied_errors: bool,
}

#[derive(Clone, Debug)]
struct Names<T>(Vec<T>);

#[derive(Clone, Debug)]
struct PositiveList(Vec<f64>);

fn parse_positive(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(_) => Err("must be a positive, finite number".into()),
        Err(_) => Err("must be a number (positive and finite)".into()),
    }
}

fn parse_positive_list(s: &str) -> Result<PositiveList, String> {
    let v: Result<Vec<f64>, String> = s
        .split(',')
        .map(|p| parse_positive(p).map_err(|e| format!("'{}' {e}", p.trim())))
        .collect();
    let v = v?;
    if v.is_empty() {
        return Err("give at least one value".into());
    }
    Ok(PositiveList(v))
}

fn parse_on_off(s: &str) -> Result<bool, String> {
    match s.trim() {
        "on" | "true" => Ok(true),
        "off" | "false" => Ok(false),
        _ => Err("must be on or off".into()),
    }
}

fn parse_range(s: &str) -> Result<(f64, f64), String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| "must be two numbers MIN,MAX".to_string())?;
    match v[..] {
        [lo, hi] if lo.is_finite() && hi.is_finite() && lo < hi => Ok((lo, hi)),
        _ => Err("must be two finite numbers MIN,MAX with MIN < MAX".into()),
    }
}

fn parse_particles(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if (2..=1_000_000).contains(&n) => Ok(n),
        _ => Err("must be a whole number from 2 to 1000000".into()),
    }
}

fn parse_jitter(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && (0.0..1.0).contains(&v) => Ok(v),
        _ => Err("must be a fraction of the cell width in [0, 1)".into()),
    }
}

fn parse_views(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if (1.0..=120.0).contains(&v) => Ok(v),
        _ => Err("must be a number of views per second from 1 to 120".into()),
    }
}

fn parse_discontinuity(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v < 1.0 => Ok(v),
        _ => Err("must be a number strictly inside (0, 1)".into()),
    }
}

fn parse_names<T: Copy>(
    s: &str,
    all: &[T],
    name: impl Fn(T) -> &'static str,
) -> Result<Names<T>, String> {
    if s.trim() == "all" {
        return Ok(Names(all.to_vec()));
    }
    let mut out = Vec::new();
    for p in s.split(',').map(str::trim) {
        match all.iter().find(|t| name(**t) == p) {
            Some(t) => out.push(*t),
            None => {
                let allowed: Vec<&str> = all.iter().map(|t| name(*t)).collect();
                return Err(format!(
                    "unknown name '{p}'; allowed: {}, or all",
                    allowed.join(", ")
                ));
            }
        }
    }
    Ok(Names(out))
}

fn parse_schemes(s: &str) -> Result<Names<Scheme>, String> {
    parse_names(s, &Scheme::ALL, Scheme::name)
}
fn parse_kernels(s: &str) -> Result<Names<Kernel>, String> {
    parse_names(s, &Kernel::ALL, Kernel::name)
}
fn parse_families(s: &str) -> Result<Names<Family>, String> {
    parse_names(s, &Family::ALL, Family::name)
}
fn parse_functions(s: &str) -> Result<Names<Function>, String> {
    parse_names(s, &Function::ALL, Function::name)
}
fn parse_distributions(s: &str) -> Result<Names<Distribution>, String> {
    parse_names(s, &Distribution::ALL, Distribution::name)
}

/// An error the user can fix: printed as one line, exit code 2.
fn run_consistency(a: ConsistencyArgs) -> anyhow::Result<()> {
    let paper_grid = a.particles == 10 && a.ratio == consistency::PAPER_RATIO;
    let config = ConsistencyConfig {
        particles: a.particles,
        h_factors: a.h_factor.0,
        ratio: a.ratio,
        first_width: a
            .first_width
            .or(paper_grid.then_some(consistency::PAPER_FIRST_WIDTH)),
        jitter: a.jitter,
        seed: a.seed,
        discontinuity: a.discontinuity,
        split: a.split,
        schemes: a.scheme.0,
        kernels: a.kernel.0,
        functions: a.function.0,
        distributions: a.distribution.0,
    };
    let report = consistency::run(&config)?;
    put!("{}", report.table());
    put!("{}", report.findings());
    if let Some(path) = &a.csv {
        let file = std::fs::File::create(path)
            .with_context(|| format!("--csv: cannot create {}", path.display()))?;
        let mut w = std::io::BufWriter::new(file);
        report
            .write_csv(&mut w)
            .and_then(|_| std::io::Write::flush(&mut w))
            .with_context(|| format!("--csv: cannot write {}", path.display()))?;
        say!("\nwrote {}", path.display());
    }
    if !a.no_plots {
        let paths = report
            .write_plots(&a.plots)
            .with_context(|| format!("--plots: cannot write figures into {}", a.plots.display()))?;
        say!("wrote {} figures into {}", paths.len(), a.plots.display());
    }
    if let Some(path) = a.save {
        let target = Target {
            save: Some(path.clone()),
            ..Default::default()
        };
        sphlab::study::record::save_consistency(&report, &target).map_err(rerun_input)?;
        say!(
            "wrote {} (view with: rerun {})",
            path.display(),
            path.display()
        );
    }
    Ok(())
}

/// A recording that cannot be opened is the user's input: name the option.
fn rerun_input(e: RerunError) -> anyhow::Error {
    anyhow::anyhow!("{}: {e}", e.option())
}

/// A case by path, or by built-in name when no such file exists.
fn load_case(case: &str) -> anyhow::Result<Scene> {
    let path = std::path::Path::new(case);
    if !path.exists() {
        if let Some(s) = sphlab::load::builtin(case) {
            return Ok(s);
        }
        let names: Vec<&str> = sphlab::scene::BUILTIN.iter().map(|(n, _)| *n).collect();
        anyhow::bail!(
            "{case}: no such case file, and not a built-in case (the built-in cases are {})",
            names.join(", ")
        );
    }
    Ok(sphlab::load::file(path)?)
}

/// How a run that did not fail ended.
enum Outcome {
    Done,
    /// Stopped by Ctrl-C: exit code 130, as a shell reports SIGINT.
    Interrupted,
}

/// Errors that are the user's input (exit 2) or a run that failed (exit 1).
enum Failure {
    Input(anyhow::Error),
    Run(anyhow::Error),
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure::Input(e.into())
    }
}

/// Where the run is recorded (None: --no-record): the default is `out/<case>.rrd`.
fn record_target(a: &RunArgs, case: &str) -> Result<Option<Target>, Failure> {
    if a.no_record {
        return Ok(None);
    }
    let mut target = Target {
        save: a.save.clone(),
        spawn: a.spawn,
        connect: a.connect.clone(),
    };
    if target == Target::default() {
        let dir = PathBuf::from("out");
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("--save: cannot create the directory {}", dir.display()))?;
        target.save = Some(dir.join(format!("{case}.rrd")));
    }
    Ok(Some(target))
}

/// Ctrl-C asks the session to stop (it ends the run cleanly, the recording complete); a
/// second Ctrl-C exits at once.
fn stop_on_interrupt(tx: Sender<SessionCommand>) -> Result<Arc<AtomicBool>, Failure> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        let _ = tx.send(SessionCommand::Stop);
    })
    .map_err(|e| Failure::Run(anyhow::anyhow!("cannot install the Ctrl-C handler: {e}")))?;
    Ok(stop)
}

/// The settings the command line overrides, in the order of `sphlab run --help`.
fn overrides(a: &RunArgs) -> Vec<Change> {
    let mut c = a.choice.changes();
    let push = |c: &mut Vec<Change>, v: Option<Change>| c.extend(v);
    push(&mut c, a.integrator.map(Change::Integrator));
    push(&mut c, a.h_factor.map(Change::HFactor));
    push(&mut c, a.cfl.map(Change::Cfl));
    push(&mut c, a.alpha.map(Change::ArtificialViscosity));
    push(&mut c, a.delta.map(Change::DensityDiffusion));
    push(&mut c, a.surface_tension.map(Change::SurfaceTension));
    push(&mut c, a.walls.map(Change::Walls));
    push(&mut c, a.shifting.map(Change::Shifting));
    push(&mut c, a.frame_interval.map(Change::FrameInterval));
    push(&mut c, a.until.map(Change::End));
    push(&mut c, a.simd.map(Change::Simd));
    c.push(Change::Curvature(a.curvature));
    c.push(Change::SplitTerms(a.split_terms));
    c
}

fn run_case(a: RunArgs) -> Result<Outcome, Failure> {
    let scene = load_case(&a.case)?;
    let settings = Settings::new(&scene, &overrides(&a))
        .map_err(|e| Failure::Input(anyhow::anyhow!(e.for_cli())))?;
    let opts = SessionOptions {
        progress: !a.quiet,
        every: a.every,
        hold: false,
    };
    let target = record_target(&a, &scene.file.name)?;
    let mut session = Session::new(&scene, settings, opts);
    // the colour field always, the applied operators' errors when asked
    let extra = if a.applied_errors {
        FieldSet::APPLIED
    } else {
        FieldSet::NONE
    }
    .with(a.colour);
    if let Some(t) = &target {
        let colouring = Colouring {
            by: a.colour,
            range: a.colour_range,
        };
        let rec = RerunSink::new(t, &scene.file.name, colouring).map_err(rerun_input)?;
        session = session.with_sink(Box::new(rec.with_fields(extra)));
    }
    if let Some(dir) = &a.csv {
        let csv = CsvSink::new(dir.clone())
            .map_err(|e| Failure::Input(anyhow::anyhow!("--csv: {}", e.message)))?;
        session = session.with_sink(Box::new(csv.with_fields(extra)));
    }
    let (tx, rx) = std::sync::mpsc::channel();
    let stop = stop_on_interrupt(tx)?;
    let mut session = session.with_commands(rx);
    let summary = session.run().map_err(|e| Failure::Run(e.into()))?;
    put!("{}", summary.report());
    for note in session.notes() {
        say!("{note}");
    }
    if let Some(path) = &a.summary {
        let json = serde_json::to_string_pretty(&summary).map_err(|e| Failure::Run(e.into()))?;
        std::fs::write(path, json)
            .with_context(|| format!("--summary: cannot write {}", path.display()))?;
        say!("wrote {}", path.display());
    }
    if let Some(d) = session.divergence() {
        return Err(Failure::Run(anyhow::anyhow!(d.clone())));
    }
    if stop.load(Ordering::SeqCst) {
        return Ok(Outcome::Interrupted);
    }
    Ok(Outcome::Done)
}

/// `sphlab tradeoff`: list, run one point, collect, or run the whole (selected) study.
fn run_tradeoff(a: TradeoffArgs) -> Result<Outcome, Failure> {
    let mode = if a.quick { Mode::Quick } else { Mode::Full };
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from(if a.quick {
            "out/tradeoff_quick"
        } else {
            "out/tradeoff"
        })
    });
    let filter = batch::Filter {
        families: Some(a.cases.0.clone()),
        schemes: Some(a.scheme.0.clone()),
        kernels: Some(a.kernel.0.clone()),
    };
    let input = |e: batch::BatchError| Failure::Input(anyhow::anyhow!(e));
    if a.list {
        for p in batch::select(mode, &filter) {
            say!("{}", p.line());
        }
        return Ok(Outcome::Done);
    }
    if let Some(k) = a.point {
        let (row, path) = batch::run_and_write(mode, k, a.threads as usize, &out).map_err(input)?;
        if !a.quiet {
            say!("{}\t{}\t{}", row.point.line(), row.status, path.display());
        }
        return Ok(Outcome::Done);
    }
    let (rows, dir) = if let Some(dir) = &a.collect {
        (batch::read_rows(dir).map_err(input)?, dir.clone())
    } else {
        let points = batch::select(mode, &filter);
        if points.is_empty() {
            return Err(Failure::Input(anyhow::anyhow!(
                "--case/--scheme/--kernel: no point of the {} study matches",
                mode.name()
            )));
        }
        // a whole run starts from no rows: stale rows of another selection would mix in
        let rows_dir = out.join("rows");
        if let Ok(entries) = std::fs::read_dir(&rows_dir) {
            for e in entries.flatten() {
                if e.path().extension().is_some_and(|x| x == "json") {
                    std::fs::remove_file(e.path())
                        .with_context(|| format!("cannot remove {}", e.path().display()))?;
                }
            }
        }
        let exe = std::env::current_exe().context("cannot find the sphlab executable")?;
        let jobs = a.jobs.map(|j| j as usize).unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        });
        if !a.quiet {
            say_err!(
                "tradeoff: {} points of the {} study, {jobs} at a time, {} thread(s) each, into {}",
                points.len(),
                mode.name(),
                a.threads,
                out.display()
            );
        }
        let started = std::time::Instant::now();
        let rows = batch::run_children(
            &exe,
            mode,
            &points,
            &out,
            jobs,
            a.threads as usize,
            !a.quiet,
        )
        .map_err(|e| Failure::Run(anyhow::anyhow!(e)))?;
        if !a.quiet {
            say_err!(
                "tradeoff: {} points in {:.1} s",
                rows.len(),
                started.elapsed().as_secs_f64()
            );
        }
        (rows, out.clone())
    };
    let planned = tradeoff::plan(rows[0].mode).len();
    let report = Report::new(rows);
    let mut written = report
        .write(&dir)
        .with_context(|| format!("cannot write the results into {}", dir.display()))
        .map_err(Failure::Run)?;
    if !a.no_rrd {
        let path = dir.join("tradeoff.rrd");
        let target = Target {
            save: Some(path.clone()),
            ..Target::default()
        };
        sphlab::study::record::save_tradeoff(&report, &target).map_err(rerun_input)?;
        written.push(path);
    }
    let diverged = report.rows.iter().filter(|r| r.status != "ok").count();
    say!(
        "{} of the {} study's {planned} points ({diverged} did not complete)",
        report.rows.len(),
        report.mode.name()
    );
    for p in written {
        say!("wrote {}", p.display());
    }
    Ok(Outcome::Done)
}

fn check(files: Vec<String>) -> anyhow::Result<()> {
    for f in files {
        let scene = load_case(&f)?;
        let sim = Simulation::new(&scene, Settings::of_scene(&scene));
        let m = sim.model();
        say!("{f}: ok — {}", scene.file.description);
        say!(
            "  {} fluid + {} wall particles, Δx = {} m, h = {:.4e} m, c0 = {:.4e} m/s",
            sim.fluid_particles(),
            sim.walls().len(),
            sim.settings().spacing,
            sim.settings().h(),
            m.eos.c0
        );
        if let Some(d) = &scene.file.domain {
            let axes: Vec<&str> = ["x", "y"]
                .into_iter()
                .zip(d.periodic)
                .filter_map(|(a, p)| p.then_some(a))
                .collect();
            say!(
                "  periodic box {:?}–{:?}, periodic along {}",
                d.min,
                d.max,
                axes.join(" and ")
            );
        }
        if let Some(flow) = &scene.file.initial {
            say!("  starts from {}", flow.describe());
        }
        say!(
            "  {} with {}; terms: {}",
            sim.approximation().scheme,
            sim.approximation().kernel,
            m.term_names().join(", ")
        );
        let lim: Vec<String> = sim
            .limits()
            .iter()
            .map(|(l, v)| format!("{l} {v:.3e} s"))
            .collect();
        say!(
            "  time-step limits: {}; {} integrator",
            lim.join(", "),
            sim.settings().integrator
        );
    }
    Ok(())
}

fn run_gui(a: GuiArgs) -> anyhow::Result<()> {
    let changes = a.choice.changes();
    let case = a.case.unwrap_or_else(|| "dam_break".into());
    // the case and the overrides are checked before the window opens: a bad one is one
    // line, exit 2 (once the panel runs, it shows errors in the window)
    let scene = load_case(&case)?;
    Settings::new(&scene, &changes).map_err(|e| anyhow::anyhow!(e.for_cli()))?;
    let record = (a.save.is_some() || a.spawn).then(|| Target {
        save: a.save.clone(),
        spawn: a.spawn,
        connect: None,
    });
    if let Some(t) = &record {
        // open once here so that a bad path or a missing viewer is one line, exit 2
        rr::open(t, &scene.file.name)
            .map(|r| rr::close(&r))
            .map_err(rerun_input)?
            .map_err(rerun_input)?;
    }
    sphlab::gui::run(sphlab::gui::Start {
        case: Some(case),
        changes,
        paused: a.paused,
        record,
        study: a.study,
        tradeoff: a.tradeoff,
        quit_after: a.quit_after,
        views_per_second: a.views_per_second,
    })?;
    Ok(())
}

/// Keep glibc's mmap threshold at its default, 128 KiB: blocks above it get their own
/// mapping and go back to the system when freed. Left alone, glibc raises the threshold
/// (up to 32 MiB) each time such a block is freed, after which the engine's large arrays
/// (the neighbour lists at each rebuild, the recording's frames) come from the heap
/// arenas, whose freed space the process keeps. Measured on the dam break at 195,625
/// fluid particles (fpm, recording to 0.004 s): peak resident memory 243–253 MB left
/// alone, 205 MB fixed, run time the same within the noise (9.3–10.5 s against
/// 10.7–11.4 s).
fn fix_mmap_threshold() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt takes two integers and only sets a parameter of the allocator (under
    // its own lock); no memory is passed or handed back, and setting it at any time is
    // allowed (glibc's manual), here before any other thread exists
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 * 1024);
    }
}

fn main() -> ExitCode {
    fix_mmap_threshold();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Consistency(a) => run_consistency(a)
            .map(|_| Outcome::Done)
            .map_err(Failure::Input),
        Command::Run(a) => run_case(a),
        Command::Check { files } => check(files).map(|_| Outcome::Done).map_err(Failure::Input),
        Command::Gui(a) => run_gui(a).map(|_| Outcome::Done).map_err(Failure::Input),
        Command::Tradeoff(a) => run_tradeoff(a),
    };
    match result {
        Ok(Outcome::Done) => ExitCode::SUCCESS,
        Ok(Outcome::Interrupted) => ExitCode::from(130),
        Err(Failure::Input(e)) => {
            say_err!("error: {e:#}");
            ExitCode::from(2)
        }
        Err(Failure::Run(e)) => {
            say_err!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
