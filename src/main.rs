//! The `sphlab` command line: thin; it parses arguments and calls the library.

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use sphlab::study::consistency::{self, ConsistencyConfig, Distribution, Function, SplitChoice};
use sphlab::run::{self, RunOptions};
use sphlab::{Kernel, Overrides, Scene, SceneError, Scheme, Simulation};
use std::sync::atomic::AtomicBool;
use std::path::PathBuf;
use std::process::ExitCode;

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
        /// Case files (TOML).
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// The paper's 1D consistency study: every scheme × kernel × function × distribution × h.
    #[command(allow_negative_numbers = true)]
    Consistency(ConsistencyArgs),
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
    /// Support split at the jump: paper (off for sph, on for the rest), on, off or both.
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
}

#[derive(Args)]
struct RunArgs {
    /// Case file (TOML), or the name of a built-in case (dam_break, square_droplet,
    /// oscillating_droplet). Default: dam_break.
    #[arg(default_value = "dam_break")]
    case: String,
    /// Stop at this simulated time, s, instead of the case's end time.
    #[arg(long, value_name = "T", value_parser = parse_positive)]
    until: Option<f64>,
    /// Particle spacing Δx, m (overrides the case).
    #[arg(long, value_name = "DX", value_parser = parse_positive)]
    spacing: Option<f64>,
    /// Scheme (sph, dsph, fpm, kgf; overrides the case).
    #[arg(long, value_enum)]
    scheme: Option<Scheme>,
    /// Kernel (overrides the case).
    #[arg(long, value_enum)]
    kernel: Option<Kernel>,
    /// Write the summary as JSON to this file.
    #[arg(long, value_name = "FILE.json")]
    summary: Option<PathBuf>,
    /// Compute the surface curvature as a diagnostic even where the case needs none.
    #[arg(long)]
    curvature: bool,
    /// No progress line.
    #[arg(long, short)]
    quiet: bool,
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
    print!("{}", report.table());
    print!("{}", report.findings());
    if let Some(path) = &a.csv {
        let file = std::fs::File::create(path)
            .with_context(|| format!("--csv: cannot create {}", path.display()))?;
        let mut w = std::io::BufWriter::new(file);
        report
            .write_csv(&mut w)
            .and_then(|_| std::io::Write::flush(&mut w))
            .with_context(|| format!("--csv: cannot write {}", path.display()))?;
        println!("\nwrote {}", path.display());
    }
    if !a.no_plots {
        let paths = report
            .write_plots(&a.plots)
            .with_context(|| format!("--plots: cannot write figures into {}", a.plots.display()))?;
        println!("wrote {} figures into {}", paths.len(), a.plots.display());
    }
    Ok(())
}

/// A case by path, or by built-in name when no such file exists.
fn load_case(case: &str) -> Result<Scene, SceneError> {
    let path = std::path::Path::new(case);
    if !path.exists()
        && let Some(s) = Scene::builtin(case)
    {
        return Ok(s);
    }
    Scene::load(path)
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

fn run_case(a: RunArgs) -> Result<(), Failure> {
    let scene = load_case(&a.case)?;
    if let Some(dx) = a.spacing {
        // re-validate with the new spacing (particle count, geometry)
        let mut s = scene.clone();
        s.file.method.spacing = dx;
        s.validate().context("--spacing")?;
    }
    let over = Overrides {
        spacing: a.spacing,
        scheme: a.scheme,
        kernel: a.kernel,
    };
    let mut sim = Simulation::new(&scene, over);
    sim.set_curvature_diagnostic(a.curvature);
    let opts = RunOptions {
        until: a.until,
        progress: !a.quiet,
        every: 1,
    };
    let stop = AtomicBool::new(false);
    let (summary, divergence) = run::run(&mut sim, &opts, &mut [], &stop).map_err(|e| Failure::Run(e.into()))?;
    print!("{}", summary.report());
    if let Some(path) = &a.summary {
        let json = serde_json::to_string_pretty(&summary).map_err(|e| Failure::Run(e.into()))?;
        std::fs::write(path, json).with_context(|| format!("--summary: cannot write {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    if let Some(d) = divergence {
        return Err(Failure::Run(anyhow::anyhow!(d)));
    }
    Ok(())
}

fn check(files: Vec<PathBuf>) -> anyhow::Result<()> {
    for f in files {
        let scene = Scene::load(&f)?;
        let sim = Simulation::new(&scene, Overrides::default());
        let m = sim.model();
        println!("{}: ok — {}", f.display(), scene.file.description);
        println!(
            "  {} fluid + {} wall particles, Δx = {} m, h = {:.4e} m, c0 = {:.4e} m/s",
            sim.fluid_particles(),
            sim.walls().len(),
            scene.file.method.spacing,
            scene.h(),
            m.eos.c0
        );
        println!(
            "  {} with {}; terms: {}",
            sim.approximation().scheme,
            sim.approximation().kernel,
            m.term_names().join(", ")
        );
        let lim: Vec<String> = sim.limits().iter().map(|(l, v)| format!("{l} {v:.3e} s")).collect();
        println!("  time-step limits: {}", lim.join(", "));
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Consistency(a) => run_consistency(a).map_err(Failure::Input),
        Command::Run(a) => run_case(a),
        Command::Check { files } => check(files).map_err(Failure::Input),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
        Err(Failure::Run(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
