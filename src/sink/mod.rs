//! Sinks: where frames go. The core never depends on a sink; a run hands each frame
//! to every sink it was given.

/// The rerun sink: `.rrd` files and live viewers.
pub mod rerun;

use crate::frame::Frame;
use crate::simulation::Simulation;

/// An error a sink reports (it stops the run cleanly).
#[derive(Debug, thiserror::Error)]
#[error("{sink}: {message}")]
pub struct SinkError {
    /// Which sink.
    pub sink: &'static str,
    /// What went wrong.
    pub message: String,
}

/// How a run ended, as sinks are told at the end.
#[derive(Clone, Debug, PartialEq)]
pub enum Ending {
    /// Reached the end time.
    Completed,
    /// Stopped on request (Ctrl-C, or the GUI).
    Interrupted,
    /// Diverged, with the message.
    Diverged(String),
}

/// Receives the frames of a run.
pub trait Sink {
    /// Once, before the first frame: static data (walls, parameters).
    fn begin(&mut self, _sim: &Simulation) -> Result<(), SinkError> {
        Ok(())
    }
    /// Every frame.
    fn frame(&mut self, frame: &Frame) -> Result<(), SinkError>;
    /// A text event at a step (a live change of scheme, a divergence).
    fn event(&mut self, _step: u64, _time: f64, _text: &str) -> Result<(), SinkError> {
        Ok(())
    }
    /// Once, at the end, however the run ended; must leave its output complete.
    fn finish(&mut self, _ending: &Ending) -> Result<(), SinkError> {
        Ok(())
    }
}
