//! The panel's worker: a [`Session`] on a thread of its own, and what it shares with the
//! UI. The UI sends [`Command`]s and reads [`Shared`]; it never waits for a step. The
//! session tells the UI where it is through [`PanelMonitor`] (a frame of the fields the
//! view shows, at most at the display's rate) and hands its output frames' metrics and
//! events to [`PanelSink`] (the plots).

use crate::case::{LateReference, SeriesMap};
use crate::fields::FieldSet;
use crate::frame::Frame;
use crate::scene::Scene;
use crate::session::{
    Command, Monitor, Report, Session, SessionOptions, Status, Summary, View, ViewRequest,
};
use crate::settings::Settings;
use crate::sink::{Event, EventKind, RunInfo, Sink, SinkError};
use std::sync::mpsc::Sender;
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Wakes the UI (egui's `request_repaint`, from any thread).
pub type Waker = Arc<dyn Fn() + Send + Sync>;

/// What the worker publishes and the UI reads.
#[derive(Default)]
pub struct Shared {
    /// The latest view and its report.
    pub view: Option<(View, Report)>,
    /// Counts the views published.
    pub views: u64,
    /// The run's description (its plots), renewed at a reset.
    pub run: Option<RunInfo>,
    /// The series of the run so far (every output frame's metrics).
    pub series: SeriesMap,
    /// Every event of the session.
    pub events: Vec<Event>,
    /// The reference lines the run has made known.
    pub late: Vec<LateReference>,
    /// How the session ended (the summary, or the error that ended it).
    pub ended: Option<Result<Summary, String>>,
}

impl Shared {
    /// A run begins (or begins again at a reset): its description, no series yet.
    fn renew(&mut self, run: RunInfo) {
        self.run = Some(run);
        self.series.clear();
        self.late.clear();
    }
}

/// The shared state, locked (neither the UI nor the worker panics while holding it).
fn lock(shared: &Mutex<Shared>) -> std::sync::MutexGuard<'_, Shared> {
    shared
        .lock()
        .expect("nothing panics holding the shared state")
}

/// What the UI asks of the monitor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wish {
    /// The fields and the picked particle.
    pub request: ViewRequest,
    /// Take this many steps per view (None: as fast as the simulation goes, a view at
    /// most every `interval`).
    pub pace: Option<u32>,
    /// The least wall time between two views while running.
    pub interval: Duration,
}

impl Default for Wish {
    fn default() -> Self {
        Wish {
            request: ViewRequest {
                fields: FieldSet::NONE,
                pick: None,
            },
            pace: None,
            interval: Duration::from_millis(16),
        }
    }
}

/// The UI's side of the pacing handshake: the view it last drew.
#[derive(Default)]
struct Drawn {
    seq: u64,
}

/// Tells the UI where the session is (see the module docs).
struct PanelMonitor {
    shared: Arc<Mutex<Shared>>,
    wish: Arc<Mutex<Wish>>,
    drawn: Arc<(Mutex<Drawn>, Condvar)>,
    wake: Waker,
    last: Option<Instant>,
    last_status: Option<(u32, Status)>,
    steps: u32,
}

impl Monitor for PanelMonitor {
    fn wants(&mut self, report: &Report) -> Option<ViewRequest> {
        let wish = *self
            .wish
            .lock()
            .expect("the UI does not panic holding the wish");
        self.steps += 1;
        let changed = self.last_status.as_ref() != Some(&(report.run, report.status.clone()));
        let due = match (report.status == Status::Running, wish.pace) {
            // paused, at the end or diverged: every command may change what is shown
            (false, _) => true,
            (true, Some(n)) => self.steps >= n.max(1),
            (true, None) => self.last.is_none_or(|t| t.elapsed() >= wish.interval),
        };
        (due || changed).then_some(wish.request)
    }

    fn show(&mut self, view: View, report: &Report) {
        let seq = {
            let mut s = lock(&self.shared);
            s.views += 1;
            s.view = Some((view, report.clone()));
            s.views
        };
        self.last = Some(Instant::now());
        self.last_status = Some((report.run, report.status.clone()));
        self.steps = 0;
        (self.wake)();
        let paced = self.wish.lock().map(|w| w.pace.is_some()).unwrap_or(false);
        if paced && report.status == Status::Running {
            // N steps per drawn frame: wait until the UI has drawn this view (a hidden
            // window draws nothing: give up after 200 ms and step on)
            let (lock, cvar) = &*self.drawn;
            let drawn = lock
                .lock()
                .expect("the UI does not panic holding the count");
            let _ = cvar.wait_timeout_while(drawn, Duration::from_millis(200), |d| d.seq < seq);
        }
    }
}

/// Hands the session's output frames, events and references to the UI.
struct PanelSink {
    shared: Arc<Mutex<Shared>>,
    wake: Waker,
}

impl Sink for PanelSink {
    fn fields(&self) -> FieldSet {
        // the view's fields come through the monitor; the plots need the metrics only
        FieldSet::NONE
    }

    fn begin(&mut self, run: &RunInfo) -> Result<(), SinkError> {
        lock(&self.shared).renew(run.clone());
        Ok(())
    }

    fn frame(&mut self, frame: &Frame) -> Result<(), SinkError> {
        let mut s = lock(&self.shared);
        for (name, v) in frame.metrics.iter() {
            s.series
                .entry(name.to_string())
                .or_default()
                .push(frame.time, v);
        }
        Ok(())
    }

    fn event(&mut self, e: &Event) -> Result<(), SinkError> {
        {
            let mut s = lock(&self.shared);
            if let EventKind::Reset(info) = &e.kind {
                s.renew((**info).clone());
            }
            s.events.push(e.clone());
        }
        (self.wake)();
        Ok(())
    }

    fn reference(&mut self, r: &LateReference) -> Result<(), SinkError> {
        let mut s = lock(&self.shared);
        s.late.push(r.clone());
        Ok(())
    }
}

/// A session running on its own thread for the panel.
pub struct Worker {
    /// Commands to the session.
    pub tx: Sender<Command>,
    /// What it publishes.
    pub shared: Arc<Mutex<Shared>>,
    /// What the UI asks of it.
    pub wish: Arc<Mutex<Wish>>,
    drawn: Arc<(Mutex<Drawn>, Condvar)>,
    handle: Option<JoinHandle<()>>,
}

impl Worker {
    /// Start a session of `scene` with `settings` (and `extra` sinks, e.g. a recording)
    /// on a new thread, paused or running.
    pub fn start(
        scene: &Scene,
        settings: Settings,
        extra: Vec<Box<dyn Sink>>,
        paused: bool,
        wake: Waker,
    ) -> Worker {
        let (tx, rx) = std::sync::mpsc::channel();
        if paused {
            let _ = tx.send(Command::Pause);
        }
        let shared = Arc::new(Mutex::new(Shared::default()));
        let wish = Arc::new(Mutex::new(Wish::default()));
        let drawn = Arc::new((Mutex::new(Drawn::default()), Condvar::new()));
        let opts = SessionOptions {
            progress: false,
            every: 1,
            hold: true,
        };
        let mut session = Session::new(scene, settings, opts)
            .with_commands(rx)
            .with_sink(Box::new(PanelSink {
                shared: shared.clone(),
                wake: wake.clone(),
            }))
            .with_monitor(Box::new(PanelMonitor {
                shared: shared.clone(),
                wish: wish.clone(),
                drawn: drawn.clone(),
                wake: wake.clone(),
                last: None,
                last_status: None,
                steps: 0,
            }));
        for s in extra {
            session = session.with_sink(s);
        }
        let out = shared.clone();
        let handle = std::thread::Builder::new()
            .name("sphlab-session".into())
            .spawn(move || {
                let ended = session.run().map_err(|e| e.to_string());
                lock(&out).ended = Some(ended);
                wake();
            })
            .expect("a thread can be started");
        Worker {
            tx,
            shared,
            wish,
            drawn,
            handle: Some(handle),
        }
    }

    /// What the worker published, locked.
    pub fn state(&self) -> std::sync::MutexGuard<'_, Shared> {
        lock(&self.shared)
    }

    /// Send a command (a session that has ended takes none: ignored).
    pub fn send(&self, c: Command) {
        let _ = self.tx.send(c);
    }

    /// The UI has drawn the view numbered `seq` (see [`Wish::pace`]).
    pub fn drawn(&self, seq: u64) {
        let (lock, cvar) = &*self.drawn;
        if let Ok(mut d) = lock.lock() {
            d.seq = d.seq.max(seq);
            cvar.notify_all();
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        let _ = self.tx.send(Command::Stop);
        self.drawn(u64::MAX);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
