//! Sinks: where frames go. The core never depends on a sink; a session hands each frame
//! to every sink it was given, with a plain description of the run ([`RunInfo`]) at the
//! start and every [`Event`] as it happens. Sinks are `Send`: a session runs on whatever
//! thread drives it.

/// A CSV file per frame: one row per particle, the registry's fields as columns.
pub mod csv;
/// The rerun sink: `.rrd` files and live viewers.
pub mod rerun;

use crate::case::{LateReference, Plot};
use crate::fields::FieldSet;
use crate::frame::Frame;
use crate::settings::{Change, Settings};
use crate::simulation::Simulation;
use nalgebra::Vector2;
use std::sync::Arc;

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

/// A plain description of a run (no borrow of the engine): what a sink needs to lay
/// out its output.
#[derive(Clone, Debug)]
pub struct RunInfo {
    /// Case name.
    pub name: String,
    /// A line about the case.
    pub description: String,
    /// The settings the run started with.
    pub settings: Settings,
    /// Smoothing length h, m.
    pub h: f64,
    /// Artificial sound speed c0, m/s.
    pub c0: f64,
    /// The physics terms built.
    pub terms: Vec<&'static str>,
    /// Fluid particles.
    pub fluid_particles: usize,
    /// Wall particle positions (static).
    pub walls: Arc<Vec<Vector2<f64>>>,
    /// A periodic box's lower-left and upper-right corners (None: none).
    pub domain: Option<[Vector2<f64>; 2]>,
    /// The case's time series and their references.
    pub plots: Vec<Plot>,
    /// Which run of the session this is (1, then one more per reset).
    pub run: u32,
}

impl RunInfo {
    /// The description of `sim`'s run with these plots.
    pub fn of(sim: &Simulation, plots: Vec<Plot>, run: u32) -> RunInfo {
        let scene = sim.scene();
        RunInfo {
            name: scene.file.name.clone(),
            description: scene.file.description.clone(),
            settings: sim.settings().clone(),
            h: sim.settings().h(),
            c0: sim.model().eos.c0,
            terms: sim.model().term_names(),
            fluid_particles: sim.fluid_particles(),
            walls: sim.walls().clone(),
            domain: scene
                .file
                .domain
                .as_ref()
                .map(|d| [Vector2::from(d.min), Vector2::from(d.max)]),
            plots,
            run,
        }
    }
}

/// Something that happened during a run.
#[derive(Clone, Debug)]
pub struct Event {
    /// Steps taken when it happened.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// What kind.
    pub kind: EventKind,
    /// In words.
    pub text: String,
}

/// What kind of [`Event`].
#[derive(Clone, Debug)]
pub enum EventKind {
    /// A setting changed, from the next step on.
    Change(Change),
    /// A setting will change at the next reset.
    Pending(Change),
    /// A change was refused (the text says why).
    Refused,
    /// The session started again from t = 0 (with this description).
    Reset(Box<RunInfo>),
    /// The run diverged (the text is the message).
    Divergence,
    /// A comparison began, ended, or its second simulation diverged.
    Compare,
}

/// Receives the frames of a run.
pub trait Sink: Send {
    /// The fields the sink shows (a frame is built with the union of all sinks').
    fn fields(&self) -> FieldSet {
        FieldSet::RECORDED
    }
    /// Once, before the first frame: static data (walls, parameters, the plots).
    fn begin(&mut self, _run: &RunInfo) -> Result<(), SinkError> {
        Ok(())
    }
    /// Every frame.
    fn frame(&mut self, frame: &Frame) -> Result<(), SinkError>;
    /// Something happened (a live change, a reset, a divergence).
    fn event(&mut self, _event: &Event) -> Result<(), SinkError> {
        Ok(())
    }
    /// A reference line the run has made known (see [`crate::case::Case::late_references`]).
    fn reference(&mut self, _r: &LateReference) -> Result<(), SinkError> {
        Ok(())
    }
    /// Once, at the end, however the run ended; must leave its output complete.
    fn finish(&mut self, _ending: &Ending) -> Result<(), SinkError> {
        Ok(())
    }
    /// A line for the user about what the sink wrote (after the end), if any.
    fn note(&self) -> Option<String> {
        None
    }
}
