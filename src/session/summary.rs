//! What a run measured: the summary that `--summary FILE.json` writes (stable keys, SI
//! units):
//!
//! ```json
//! { "case": "dam_break", "scheme": "fpm", "kernel": "cubic_spline",
//!   "integrator": "verlet", "spacing": 0.01, "backend": "avx2", "threads": 2,
//!   "particles": 5000, "wall_particles": 2076, "steps": 7918, "end_time": 1.7,
//!   "wall_seconds": 17.2, "particle_steps_per_second": 2.3e6,
//!   "wall_seconds_per_simulated_second": 10.1,
//!   "term_seconds": { "pressure": 1.2, ... },
//!   "sweep_variants": { "batched_corrected": 7919, "batched": 7918 },
//!   "series": { "front_x": { "t": [...], "value": [...] }, ... },
//!   "validation": { "front_anchored_max_dz": 0.11, ... },
//!   "events": ["step 120, t = 0.0412 s: scheme = kgf"],
//!   "ending": "completed", "divergence": null }
//! ```

use super::Session;
use crate::case;
use crate::sink::Ending;
use crate::validation::Series;
use serde::Serialize;
use std::collections::BTreeMap;

/// What a run measured.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Case name.
    pub case: String,
    /// Scheme at the end of the run.
    pub scheme: String,
    /// Kernel at the end of the run.
    pub kernel: String,
    /// Time integrator (`verlet` or `predictor_corrector`).
    pub integrator: String,
    /// Particle spacing, m.
    pub spacing: f64,
    /// The instructions the vector passes ran on (`plain`, `avx2`; see
    /// [`crate::lanes::Backend`]) at the end of the run.
    pub backend: String,
    /// The threads the run's pool had.
    pub threads: usize,
    /// Fluid particles.
    pub particles: usize,
    /// Wall particles.
    pub wall_particles: usize,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time reached, s.
    pub end_time: f64,
    /// Wall-clock seconds of the stepping loop (frames and sinks included).
    pub wall_seconds: f64,
    /// Fluid particles × steps / wall seconds.
    pub particle_steps_per_second: f64,
    /// Wall seconds per simulated second.
    pub wall_seconds_per_simulated_second: f64,
    /// Seconds per physics term (and neighbours, integration, diagnostics, sinks).
    pub term_seconds: BTreeMap<String, f64>,
    /// How many times each variant of the pair sweep ran (see [`crate::physics::pairs`]).
    pub sweep_variants: BTreeMap<String, u64>,
    /// Time series in SI units.
    pub series: BTreeMap<String, Series>,
    /// Validation metrics.
    pub validation: BTreeMap<String, f64>,
    /// `completed`, `interrupted` or `diverged`.
    pub ending: String,
    /// The divergence message, if any.
    pub divergence: Option<String>,
    /// The events of the run: applied and refused changes, resets, the divergence.
    pub events: Vec<String>,
}

impl Summary {
    /// The summary of a session's run that took `wall` seconds and ended so.
    pub(super) fn of(s: &Session, wall: f64, ending: &Ending) -> Summary {
        let sim = &s.sim;
        let mut term_seconds = sim.term_times().seconds();
        for (k, v) in s.times.seconds() {
            *term_seconds.entry(k).or_default() += v;
        }
        let mut validation = BTreeMap::new();
        case::common_validation(&s.scene, &s.series, &mut validation);
        s.case.validate(&s.series, sim.time(), &mut validation);
        let settings = sim.settings();
        Summary {
            case: s.scene.file.name.clone(),
            scheme: settings.scheme.to_string(),
            kernel: settings.kernel.to_string(),
            integrator: settings.integrator.to_string(),
            spacing: settings.spacing,
            backend: sim.backend().to_string(),
            threads: rayon::current_num_threads(),
            particles: sim.fluid_particles(),
            wall_particles: sim.walls().len(),
            steps: sim.steps(),
            end_time: sim.time(),
            wall_seconds: wall,
            particle_steps_per_second: sim.fluid_particles() as f64 * sim.steps() as f64
                / wall.max(1e-12),
            wall_seconds_per_simulated_second: wall / sim.time().max(1e-300),
            term_seconds,
            sweep_variants: sim
                .sweep_variants()
                .iter()
                .map(|(k, v)| (k.to_string(), *v))
                .collect(),
            validation,
            series: s.series.clone(),
            ending: match ending {
                Ending::Completed => "completed",
                Ending::Interrupted => "interrupted",
                Ending::Diverged(_) => "diverged",
            }
            .into(),
            divergence: s.divergence.as_ref().map(|d| d.to_string()),
            events: s
                .events
                .iter()
                .map(|e| format!("step {}, t = {:.6} s: {}", e.step, e.time, e.text))
                .collect(),
        }
    }
    /// The human-readable end-of-run report.
    pub fn report(&self) -> String {
        let mut s = String::new();
        use std::fmt::Write as _;
        let _ = writeln!(
            s,
            "{}: {} with {}, {} integrator, Δx = {} m, {} fluid + {} wall particles; {} lanes, {} thread(s)",
            self.case,
            self.scheme,
            self.kernel,
            self.integrator,
            self.spacing,
            self.particles,
            self.wall_particles,
            self.backend,
            self.threads
        );
        let _ = writeln!(
            s,
            "{} ({}) at t = {:.4} s after {} steps in {:.2} s: {:.3e} particle-steps/s, {:.2} wall-s per simulated s",
            self.ending,
            self.divergence.as_deref().unwrap_or("no divergence"),
            self.end_time,
            self.steps,
            self.wall_seconds,
            self.particle_steps_per_second,
            self.wall_seconds_per_simulated_second
        );
        let total: f64 = self.term_seconds.values().sum();
        let _ = writeln!(s, "time per term:");
        let mut terms: Vec<_> = self.term_seconds.iter().collect();
        terms.sort_by(|a, b| b.1.total_cmp(a.1));
        for (k, v) in terms {
            let _ = writeln!(
                s,
                "  {k:<16} {v:>9.3} s  {:>5.1}%",
                100.0 * v / total.max(1e-12)
            );
        }
        if !self.validation.is_empty() {
            let _ = writeln!(s, "validation:");
            for (k, v) in &self.validation {
                let _ = writeln!(s, "  {k:<28} {v:.6}");
            }
        }
        s
    }
}
