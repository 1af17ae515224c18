//! The session: the one stepping loop every driver shares.
//!
//! A [`Session`] owns one [`Simulation`], the scene's [`Case`] and the sinks. It steps
//! the simulation to the end time, hands a frame to every sink at each frame interval,
//! records the time series the summary and the validation use, and drains [`Command`]s
//! between steps: the CLI's `run` is a session whose only command is the Stop that
//! Ctrl-C sends; the live panel sends every kind from its thread. Every applied change
//! is an [`Event`] to every sink (step, time, what changed), so a recording shows when a
//! scheme was switched.
//!
//! ```no_run
//! use sphlab::session::{Command, Session, SessionOptions};
//! use sphlab::settings::{Change, Settings};
//! use sphlab::{Scene, Scheme};
//! let scene = Scene::builtin("dam_break").unwrap();
//! let settings = Settings::new(&scene, &[Change::Spacing(0.04)]).unwrap();
//! let (tx, rx) = std::sync::mpsc::channel();
//! let mut session = Session::new(&scene, settings, SessionOptions::default()).with_commands(rx);
//! tx.send(Command::Apply(Change::Scheme(Scheme::Kgf))).unwrap();
//! let summary = session.run().unwrap();
//! println!("{}", summary.report());
//! ```

mod progress;
mod summary;

pub use summary::Summary;

use crate::case::{self, Case, SeriesMap};
use crate::fields::FieldSet;
use crate::physics::TermTimes;
use crate::scene::Scene;
use crate::settings::{Change, Key, Settings};
use crate::simulation::{Applied, Divergence, Simulation};
use crate::sink::{Ending, Event, EventKind, RunInfo, Sink, SinkError};
use progress::Progress;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, TryRecvError};
use std::time::{Duration, Instant};

/// What a driver asks of a running session. Commands are drained between steps.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Change a setting (see [`Settings`]): a live one from the next step on, a rebuild
    /// one at the next reset.
    Apply(Change),
    /// Stop stepping until [`Command::Resume`] or [`Command::Step`].
    Pause,
    /// Step on.
    Resume,
    /// Take this many steps, then pause.
    Step(u64),
    /// Start again from t = 0 with the current settings (and those waiting for a reset);
    /// a paused session stays paused.
    Reset,
    /// End the run: the sinks are finished, the summary made.
    Stop,
    /// Fork the current state into a second simulation with these changes (another
    /// scheme or kernel, say): from the next step on both step in lockstep, each step the
    /// smaller of their two time steps, and a [`Monitor`] is shown both. A second
    /// `Compare` forks again; a reset ends the comparison.
    Compare(Vec<Change>),
    /// Drop the second simulation.
    EndCompare,
    /// Ask the monitor again what it wants (its wish changed: another field, a picked
    /// particle): a paused session hands it a new view; a running one does at its next.
    Refresh,
}

/// How a session runs.
#[derive(Clone, Debug, Default)]
pub struct SessionOptions {
    /// Show a progress line on stderr.
    pub progress: bool,
    /// Hand every N-th frame to the sinks (the series use every frame; 0 counts as 1).
    pub every: u32,
    /// At the end time or a divergence, pause and wait for commands (a reset, a later end
    /// time, a stop) instead of ending: for interactive drivers.
    pub hold: bool,
}

/// Where a session stands.
#[derive(Clone, Debug, PartialEq)]
pub enum Status {
    /// Stepping.
    Running,
    /// Waiting for a command.
    Paused,
    /// Stopped at a divergence (a reset goes on).
    Diverged(String),
    /// At the end time (a later end time or a reset goes on).
    AtEnd,
}

/// Where a session is, as a [`Monitor`] is told after every step and command.
#[derive(Clone, Debug)]
pub struct Report {
    /// Which run of the session (1, then one more per reset).
    pub run: u32,
    /// Steps taken.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// The last time step, s, and the limit that set it.
    pub dt: f64,
    /// The limit that set the last time step.
    pub limit: crate::simulation::Limit,
    /// Stepping, paused, at the end or diverged.
    pub status: Status,
    /// The settings the simulation runs with.
    pub settings: Settings,
    /// Changes accepted for the next reset.
    pub pending: Vec<Change>,
    /// The second simulation's settings and divergence, when comparing.
    pub compare: Option<(Settings, Option<String>)>,
}

/// What a [`Monitor`] asks for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewRequest {
    /// The fields of the frames.
    pub fields: FieldSet,
    /// A particle id whose neighbours to list.
    pub pick: Option<u32>,
}

/// What a [`Monitor`] is shown.
#[derive(Clone, Debug)]
pub struct View {
    /// The simulation's frame (with the engine's metrics; the case's are in the frames
    /// the sinks get).
    pub frame: crate::frame::Frame,
    /// The second simulation's frame, when comparing.
    pub twin: Option<crate::frame::Frame>,
    /// The picked particle's neighbours within the support: fluid ids and wall indices.
    pub neighbours: Option<(Vec<u32>, Vec<u32>)>,
}

/// What [`Session::drain`] found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Drained {
    /// Step on.
    Go,
    /// The session must wait for a command (returned only when it may not wait).
    Wait,
    /// The run is over.
    Over,
}

/// The second simulation of a comparison.
struct Twin {
    sim: Simulation,
    diverged: Option<String>,
}

/// A live observer of a session (a panel): told where the session is after every step
/// and every command, and handed a frame whenever it asks for one.
pub trait Monitor: Send {
    /// What it wants to be shown now (None: nothing now). Asked often: be cheap.
    fn wants(&mut self, report: &Report) -> Option<ViewRequest>;
    /// What it asked for.
    fn show(&mut self, view: View, report: &Report);
}

/// The one stepping loop (see the module docs).
pub struct Session {
    scene: Arc<Scene>,
    /// What the next reset builds: the running settings and any waiting for a reset.
    settings: Settings,
    sim: Simulation,
    case: Box<dyn Case>,
    sinks: Vec<Box<dyn Sink>>,
    commands: Option<Receiver<Command>>,
    opts: SessionOptions,
    series: SeriesMap,
    /// The time the next frame is due, s.
    next_frame: f64,
    frame_no: u64,
    status: Status,
    /// Steps left before a pause ([`Command::Step`]).
    budget: Option<u64>,
    stopped: bool,
    divergence: Option<Divergence>,
    events: Vec<Event>,
    times: TermTimes,
    runs: u32,
    /// When the run's wall clock started, and how long it waited for commands since.
    started: Instant,
    waited: Duration,
    monitor: Option<Box<dyn Monitor>>,
    twin: Option<Twin>,
}

/// Fluid particles from which a frame frees the step's scratch first
/// ([`Simulation::release_scratch`]). The scratch is ~0.2 KB a particle: at 200,000
/// particles freeing it lowered a recorded run's peak by 43 MB (docs/speed.md, Memory);
/// at the default dam break's 5,000 it is ~2 MB, and freeing it at every frame cost
/// 7,000 page faults per 0.2 s simulated (12,531 faults a run against 5,506).
const RELEASE_FROM: usize = 50_000;

// the live panel runs sessions on a worker thread
const _: () = {
    const fn send<T: Send>() {}
    send::<Session>();
};

impl Session {
    /// A session of `scene` with `settings`, no sinks, no commands.
    pub fn new(scene: &Scene, settings: Settings, opts: SessionOptions) -> Session {
        let scene = Arc::new(scene.clone());
        let sim = Simulation::build(scene.clone(), settings.clone());
        Session {
            case: case::for_scene(&scene),
            next_frame: settings.frame_interval,
            scene,
            settings,
            sim,
            sinks: Vec::new(),
            commands: None,
            opts,
            series: SeriesMap::new(),
            frame_no: 0,
            status: Status::Running,
            budget: None,
            stopped: false,
            divergence: None,
            events: Vec::new(),
            times: TermTimes::default(),
            runs: 1,
            started: Instant::now(),
            waited: Duration::ZERO,
            monitor: None,
            twin: None,
        }
    }

    /// The session with a live observer.
    pub fn with_monitor(mut self, monitor: Box<dyn Monitor>) -> Session {
        self.monitor = Some(monitor);
        self
    }

    /// Where the session is.
    pub fn report(&self) -> Report {
        let last = self.sim.last_step();
        Report {
            run: self.runs,
            step: self.sim.steps(),
            time: self.sim.time(),
            dt: last.dt,
            limit: last.limit,
            status: self.status.clone(),
            settings: self.sim.settings().clone(),
            pending: self.settings.changes_from(self.sim.settings()),
            compare: self
                .twin
                .as_ref()
                .map(|t| (t.sim.settings().clone(), t.diverged.clone())),
        }
    }

    /// Tell the monitor where the session is, and hand it a frame if it wants one.
    fn notify(&mut self) {
        let Some(mut m) = self.monitor.take() else {
            return;
        };
        let report = self.report();
        if let Some(r) = m.wants(&report) {
            // the engine's metrics only: the case measures the frames of the series
            let case = Some(self.case.as_ref());
            let view = View {
                frame: self.sim.frame_with(r.fields, false, case),
                twin: self
                    .twin
                    .as_mut()
                    .map(|t| t.sim.frame_with(r.fields, false, case)),
                neighbours: r.pick.map(|id| self.sim.neighbours_of_particle(id)),
            };
            m.show(view, &report);
        }
        self.monitor = Some(m);
    }

    /// The session with a sink added.
    pub fn with_sink(mut self, sink: Box<dyn Sink>) -> Session {
        self.sinks.push(sink);
        self
    }

    /// The session taking commands from `rx`.
    pub fn with_commands(mut self, rx: Receiver<Command>) -> Session {
        self.commands = Some(rx);
        self
    }

    /// The simulation.
    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    /// The simulation, to look at its state between runs (a frame, a probe).
    pub fn simulation_mut(&mut self) -> &mut Simulation {
        &mut self.sim
    }

    /// The settings the next reset builds (the running ones and those waiting for it).
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The series recorded so far.
    pub fn series(&self) -> &SeriesMap {
        &self.series
    }

    /// The divergence that stopped the run, if one did.
    pub fn divergence(&self) -> Option<&Divergence> {
        self.divergence.as_ref()
    }

    /// The events so far (applied changes, resets, the divergence).
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// What the sinks say they wrote (after the run).
    pub fn notes(&self) -> Vec<String> {
        self.sinks.iter().filter_map(|s| s.note()).collect()
    }

    /// Where the session stands.
    pub fn status(&self) -> &Status {
        &self.status
    }

    /// The plain description of the run the sinks are given.
    pub fn run_info(&self) -> RunInfo {
        let mut plots = self.case.plots(&self.sim);
        plots.extend(case::common_plots());
        RunInfo::of(&self.sim, plots, self.runs)
    }

    /// Run until the end time, a divergence or a stop (with [`SessionOptions::hold`],
    /// until a stop), then finish every sink and return the summary.
    pub fn run(&mut self) -> Result<Summary, SinkError> {
        let info = self.run_info();
        for s in self.sinks.iter_mut() {
            s.begin(&info)?;
        }
        self.emit(true)?;
        self.started = Instant::now();
        self.waited = Duration::ZERO;
        let mut progress = Progress::new(self.opts.progress, self.settings.end);
        self.notify();
        while self.drain(true)? == Drained::Go {
            // the steps on a thread of the pool, until the session is over or must wait
            // for a command (which it waits for outside the pool, so that no pool thread
            // sits blocked): the step's parallel loops then start from a worker, and the
            // hand-over to the pool is made once per stretch of steps instead of once
            // per step (measured: context switches on two threads to t = 0.2 s 2,518 ->
            // 1,027, the dam break 2% faster)
            let drained = rayon::scope(|_| {
                loop {
                    self.step()?;
                    self.notify();
                    progress.update(&self.sim, self.started, self.sim.settings().end);
                    match self.drain(false)? {
                        Drained::Go => {}
                        other => return Ok::<_, SinkError>(other),
                    }
                }
            })?;
            if drained == Drained::Over {
                break;
            }
        }
        progress.done();
        let wall = (self.started.elapsed() - self.waited).as_secs_f64();
        let ending = self.ending();
        // every sink is finished, whatever another one reported; the first error is kept
        let mut sink_error = None;
        for s in self.sinks.iter_mut() {
            if let Err(e) = s.finish(&ending) {
                sink_error.get_or_insert(e);
            }
        }
        if let Some(e) = sink_error {
            return Err(e);
        }
        Ok(Summary::of(self, wall, &ending))
    }

    /// How the run ended.
    fn ending(&self) -> Ending {
        match (&self.divergence, self.sim.time() >= self.end_time()) {
            (Some(d), _) => Ending::Diverged(d.to_string()),
            (None, true) => Ending::Completed,
            (None, false) => Ending::Interrupted,
        }
    }

    /// The end time, with the rounding of a sum of steps allowed for.
    fn end_time(&self) -> f64 {
        self.sim.settings().end * (1.0 - 1e-12)
    }

    /// Take the commands that arrived: waiting for one while paused (and, with
    /// [`SessionOptions::hold`], at the end time or a divergence) if `may_wait`, else
    /// returning [`Drained::Wait`] there. [`Drained::Over`] when the run is over:
    /// stopped, or at its end or diverged with nothing to wait for.
    fn drain(&mut self, may_wait: bool) -> Result<Drained, SinkError> {
        loop {
            if self.status == Status::Running && self.sim.time() >= self.end_time() {
                self.status = Status::AtEnd;
            }
            let block = match self.status {
                Status::Running => false,
                Status::Paused => true,
                Status::AtEnd | Status::Diverged(_) => self.opts.hold,
            };
            if self.stopped || (!block && self.status != Status::Running) {
                return Ok(Drained::Over);
            }
            if block && !may_wait {
                return Ok(Drained::Wait);
            }
            if block {
                self.notify();
            }
            let Some(rx) = &self.commands else {
                return Ok(if block { Drained::Over } else { Drained::Go });
            };
            let command = if block {
                let waiting = Instant::now();
                let c = rx.recv();
                self.waited += waiting.elapsed();
                match c {
                    Ok(c) => c,
                    // the driver is gone: nothing can resume the run
                    Err(_) => return Ok(Drained::Over),
                }
            } else {
                match rx.try_recv() {
                    Ok(c) => c,
                    Err(TryRecvError::Empty) => return Ok(Drained::Go),
                    Err(TryRecvError::Disconnected) => {
                        self.commands = None;
                        return Ok(Drained::Go);
                    }
                }
            };
            self.command(command)?;
        }
    }

    /// Carry out one command.
    fn command(&mut self, command: Command) -> Result<(), SinkError> {
        let resumable = matches!(self.status, Status::Running | Status::Paused);
        match command {
            Command::Apply(change) => self.apply(change)?,
            Command::Pause if resumable => self.status = Status::Paused,
            Command::Resume if resumable => {
                self.status = Status::Running;
                self.budget = None;
            }
            Command::Step(n) if resumable && n > 0 => {
                self.status = Status::Running;
                self.budget = Some(n);
            }
            Command::Pause | Command::Resume | Command::Step(_) => {}
            Command::Reset => {
                self.reset()?;
                self.started = Instant::now();
                self.waited = Duration::ZERO;
            }
            Command::Stop => self.stopped = true,
            // a blocked session notifies the monitor after every command
            Command::Refresh => {}
            Command::Compare(changes) => self.compare(&changes)?,
            Command::EndCompare => {
                if self.twin.take().is_some() {
                    self.event(EventKind::Compare, "comparison ended".into())?;
                }
            }
        }
        Ok(())
    }

    /// Fork the current state into a second simulation with `changes`.
    fn compare(&mut self, changes: &[Change]) -> Result<(), SinkError> {
        let mut sim = self.sim.clone();
        let mut applied = Vec::new();
        for &c in changes {
            match sim.apply(c) {
                Ok(Applied::Live) => applied.push(c.to_string()),
                Ok(Applied::AtReset(why)) => {
                    return self.event(
                        EventKind::Refused,
                        format!("refused to compare with {c}: {why}"),
                    );
                }
                Err(e) => {
                    return self.event(EventKind::Refused, format!("refused to compare: {e}"));
                }
            }
        }
        self.twin = Some(Twin {
            sim,
            diverged: None,
        });
        let text = format!("comparison: forked with {}", applied.join(", "));
        self.event(EventKind::Compare, text)
    }

    /// Apply a change to the simulation (or keep it for the next reset) and tell the sinks.
    fn apply(&mut self, change: Change) -> Result<(), SinkError> {
        let interval = self.sim.settings().frame_interval;
        let (kind, text) = match self.sim.apply(change) {
            Ok(Applied::Live) => {
                self.settings
                    .set(&self.scene, change)
                    .expect("the simulation accepted it");
                if let Change::FrameInterval(dt) = change {
                    // the next frame one new interval after the last one was due
                    self.next_frame += dt - interval;
                }
                if change.key() == Key::End && self.status == Status::AtEnd {
                    self.status = Status::Paused;
                }
                (EventKind::Change(change), format!("{change}"))
            }
            Ok(Applied::AtReset(reason)) => {
                self.settings
                    .set(&self.scene, change)
                    .expect("the simulation accepted it");
                (
                    EventKind::Pending(change),
                    format!("{change} at the next reset ({reason})"),
                )
            }
            Err(e) => (EventKind::Refused, format!("refused: {e}")),
        };
        self.event(kind, text)
    }

    /// Build the simulation anew from the settings, clear the series, tell the sinks.
    fn reset(&mut self) -> Result<(), SinkError> {
        self.sim = Simulation::build(self.scene.clone(), self.settings.clone());
        self.case = case::for_scene(&self.scene);
        self.series.clear();
        self.next_frame = self.settings.frame_interval;
        self.frame_no = 0;
        // a paused session stays paused, showing the new start
        if self.status != Status::Paused {
            self.status = Status::Running;
        }
        self.budget = None;
        self.divergence = None;
        self.twin = None;
        self.runs += 1;
        let info = self.run_info();
        let text = format!("reset: run {} from t = 0", self.runs);
        self.event(EventKind::Reset(Box::new(info)), text)?;
        self.emit(true)
    }

    /// One step (in lockstep with a second simulation when comparing), the frame when one
    /// is due, and the budget of a [`Command::Step`].
    fn step(&mut self) -> Result<(), SinkError> {
        let live = self.twin.as_ref().filter(|t| t.diverged.is_none());
        let dt = live.map(|t| self.sim.time_step().dt.min(t.sim.time_step().dt));
        if let (Some(t), Some(_)) = (&mut self.twin, dt)
            && let Err(d) = t.sim.step_with(dt)
        {
            let text = format!("comparison: the second simulation {d}");
            t.diverged = Some(text.clone());
            self.event(EventKind::Compare, text)?;
        }
        match self.sim.step_with(dt) {
            Ok(_) => {}
            Err(d) => {
                self.emit(true)?;
                let text = d.to_string();
                self.divergence = Some(d);
                self.status = Status::Diverged(text.clone());
                return self.event(EventKind::Divergence, text);
            }
        }
        if self.sim.time() >= self.next_frame * (1.0 - 1e-9) {
            self.emit(false)?;
            self.next_frame += self.sim.settings().frame_interval;
        }
        if let Some(b) = &mut self.budget {
            *b -= 1;
            if *b == 0 {
                self.budget = None;
                self.status = Status::Paused;
            }
        }
        Ok(())
    }

    /// Log an event to every sink.
    fn event(&mut self, kind: EventKind, text: String) -> Result<(), SinkError> {
        let e = Event {
            step: self.sim.steps(),
            time: self.sim.time(),
            kind,
            text,
        };
        for s in self.sinks.iter_mut() {
            s.event(&e)?;
        }
        self.events.push(e);
        Ok(())
    }

    /// A frame: the case's metrics, the series, the sinks (every `every`-th frame, or
    /// `force`d), and any reference the series have made known.
    fn emit(&mut self, force: bool) -> Result<(), SinkError> {
        let fields = self
            .sinks
            .iter()
            .fold(FieldSet::NONE, |s, k| s.union(k.fields()));
        // the step's scratch goes before the frame's copies of the fields come; not
        // when no sink takes fields (no such copies: the step's own peak is the run's)
        // nor for a small scene (see RELEASE_FROM), where the next step would only
        // fault the same memory in again
        if fields != FieldSet::NONE && self.sim.fluid_particles() >= RELEASE_FROM {
            self.sim.release_scratch();
        }
        let case = self.case.as_ref();
        let mut f = self
            .sim
            .frame_with(fields, case.needs_surface(), Some(case));
        let (sim, case) = (&self.sim, &mut self.case);
        self.times
            .time("diagnostics", || case.measure(sim, &mut f.metrics));
        for (name, v) in f.metrics.iter() {
            self.series
                .entry(name.to_string())
                .or_default()
                .push(f.time, v);
        }
        let every = self.opts.every.max(1) as u64;
        if force || self.frame_no.is_multiple_of(every) {
            let sinks = &mut self.sinks;
            self.times
                .time("sinks", || sinks.iter_mut().try_for_each(|s| s.frame(&f)))?;
        }
        self.frame_no += 1;
        for r in self.case.late_references(&self.series) {
            for s in self.sinks.iter_mut() {
                s.reference(&r)?;
            }
        }
        Ok(())
    }
}
