//! The progress line of a headless run.

use crate::simulation::Simulation;
use std::io::{IsTerminal, Write};
use std::time::Instant;

/// A one-line progress display on stderr: simulated time, steps/s, ETA.
pub(super) struct Progress {
    on: bool,
    tty: bool,
    end: f64,
    last: Option<Instant>,
    last_decile: i64,
}

impl Progress {
    pub(super) fn new(on: bool, end: f64) -> Self {
        Progress {
            on,
            tty: std::io::stderr().is_terminal(),
            end,
            last: None,
            last_decile: 0,
        }
    }

    pub(super) fn update(&mut self, sim: &Simulation, start: Instant, end: f64) {
        if !self.on {
            return;
        }
        self.end = end;
        let now = Instant::now();
        let frac = (sim.time() / self.end).min(1.0);
        let due = if self.tty {
            self.last
                .is_none_or(|l| now.duration_since(l).as_secs_f64() > 0.2)
        } else {
            let d = (frac * 10.0).floor() as i64;
            if d > self.last_decile {
                self.last_decile = d;
                true
            } else {
                false
            }
        };
        if !due {
            return;
        }
        self.last = Some(now);
        let el = start.elapsed().as_secs_f64();
        let sps = sim.steps() as f64 / el.max(1e-9);
        let eta = if frac > 0.0 {
            el * (1.0 - frac) / frac
        } else {
            f64::NAN
        };
        let width = 30;
        let filled = (frac * width as f64) as usize;
        let line = format!(
            "[{}{}] t = {:.4}/{:.4} s  step {}  {:.0} steps/s  ETA {:.0} s",
            "#".repeat(filled),
            "-".repeat(width - filled),
            sim.time(),
            self.end,
            sim.steps(),
            sps,
            eta
        );
        let mut e = std::io::stderr();
        if self.tty {
            let _ = write!(e, "\r{line}\x1b[K");
        } else {
            let _ = writeln!(e, "{line}");
        }
        let _ = e.flush();
    }

    pub(super) fn done(&self) {
        if self.on && self.tty {
            let _ = writeln!(std::io::stderr());
        }
    }
}
