//! The panel's application: the case it runs, the worker, and the frame's layout.

use super::study::StudyUi;
use super::tradeoff::TradeoffUi;
use super::view::ViewState;
use super::worker::{Shared, Waker, Worker};
use crate::colour::Colouring;
use crate::fields::{Field, FieldSet};
use crate::kernel::Kernel;
use crate::scene::{BUILTIN, Scene};
use crate::scheme::Scheme;
use crate::session::{Command, Report, Status, View, ViewRequest};
use crate::settings::{Change, Settings};
use crate::sink::Sink;
use crate::sink::rerun::{RerunSink, Target};
use eframe::egui;
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// How the panel starts.
#[derive(Clone, Debug, Default)]
pub struct Start {
    /// A built-in case's name or a case file (default: the dam break).
    pub case: Option<String>,
    /// Changes to the case's settings (e.g. a coarser spacing).
    pub changes: Vec<Change>,
    /// Start paused.
    pub paused: bool,
    /// Record the run to rerun as well.
    pub record: Option<Target>,
    /// Open on the 1D study.
    pub study: bool,
    /// Open on the trade study's results.
    pub tradeoff: bool,
    /// Close the window after this many seconds and print what was measured (the UI's
    /// frame times, the simulation's steps per second): for scripted runs.
    pub quit_after: Option<f64>,
    /// The most views of the running simulation per second (default 20).
    pub views_per_second: Option<f32>,
}

/// One UI frame as `quit_after` measures it.
struct Sample {
    /// When it was drawn.
    at: Instant,
    /// The interval since the frame before, ms.
    dt: f32,
    /// The step and run of the view it showed.
    step: Option<(u64, u32)>,
}

/// Which page the panel shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tab {
    /// The 2D simulation.
    Simulation,
    /// The paper's 1D consistency study.
    Study,
    /// The speed–accuracy trade study's results.
    Tradeoff,
}

/// The panel (see the module docs of [`crate::gui`]).
pub struct App {
    ctx: egui::Context,
    /// The page shown.
    pub tab: Tab,
    /// The case running (its name or file).
    pub case: String,
    file_input: String,
    /// The loaded scene.
    pub scene: Option<Scene>,
    /// An error to show (a bad case file, a recording that cannot be opened).
    pub error: Option<String>,
    record: Option<Target>,
    /// The session's worker.
    pub worker: Option<Worker>,
    /// The latest view and report.
    pub latest: Option<(View, Report)>,
    seq: u64,
    /// How the particles are coloured.
    pub colouring: Colouring,
    /// The view's pan, zoom and pick.
    pub view: ViewState,
    /// Steps per drawn frame (0: as fast as the simulation runs).
    pub pace: u32,
    /// The most views per second while running.
    pub view_rate: f32,
    /// The second simulation's scheme and kernel for a comparison.
    pub compare_with: (Scheme, Kernel),
    /// In a comparison, show the difference of the field as a third view.
    pub show_difference: bool,
    frame_ms: VecDeque<f32>,
    rate: VecDeque<(Instant, u64, u32)>,
    /// The 1D study page.
    pub study: StudyUi,
    /// The trade study page.
    pub tradeoff: TradeoffUi,
    quit_after: Option<f64>,
    started: Instant,
    /// What `quit_after` measures, per UI frame.
    log: Vec<Sample>,
}

impl App {
    /// The panel, its worker started on `start`'s case.
    pub fn new(ctx: egui::Context, start: Start) -> App {
        let mut app = App {
            ctx,
            tab: if start.tradeoff {
                Tab::Tradeoff
            } else if start.study {
                Tab::Study
            } else {
                Tab::Simulation
            },
            case: start.case.clone().unwrap_or_else(|| "dam_break".into()),
            file_input: String::new(),
            scene: None,
            error: None,
            record: start.record.clone(),
            worker: None,
            latest: None,
            seq: 0,
            colouring: Colouring::default(),
            view: ViewState::default(),
            pace: 0,
            view_rate: start.views_per_second.unwrap_or(20.0).clamp(1.0, 120.0),
            compare_with: (Scheme::Sph, Kernel::CubicSpline),
            show_difference: true,
            frame_ms: VecDeque::new(),
            rate: VecDeque::new(),
            study: StudyUi::default(),
            tradeoff: TradeoffUi::default(),
            quit_after: start.quit_after,
            started: Instant::now(),
            log: Vec::new(),
        };
        let case = app.case.clone();
        app.open(&case, &start.changes, start.paused);
        app
    }

    /// Load `case` (a built-in name or a file) and start a session of it; on an error the
    /// running session goes on and the error is shown.
    pub fn open(&mut self, case: &str, changes: &[Change], paused: bool) {
        let scene = match load(case) {
            Ok(s) => s,
            Err(e) => {
                self.error = Some(e);
                return;
            }
        };
        let settings = match Settings::new(&scene, changes) {
            Ok(s) => s,
            Err(e) => {
                self.error = Some(format!("{case}: {e}"));
                return;
            }
        };
        let mut extra: Vec<Box<dyn Sink>> = Vec::new();
        if let Some(t) = &self.record {
            match RerunSink::new(t, &scene.file.name, self.colouring) {
                Ok(r) => extra.push(Box::new(r)),
                Err(e) => self.error = Some(format!("{}: {e}", e.option())),
            }
        }
        // the old session ends (its recording is finished) before the new one starts
        self.worker = None;
        let ctx = self.ctx.clone();
        let wake: Waker = std::sync::Arc::new(move || ctx.request_repaint());
        self.worker = Some(Worker::start(&scene, settings, extra, paused, wake));
        self.case = case.to_string();
        self.scene = Some(scene);
        self.latest = None;
        self.seq = 0;
        self.view = ViewState::default();
        if !matches!(&self.error, Some(e) if e.starts_with("--")) {
            self.error = None;
        }
        self.push_wish();
    }

    /// Send a command to the session.
    pub fn send(&self, c: Command) {
        if let Some(w) = &self.worker {
            w.send(c);
        }
    }

    /// Tell the worker what the view needs: the colour field (and the cheap fields the
    /// hover shows), every field for a picked particle, the pace.
    pub fn push_wish(&self) {
        let Some(w) = &self.worker else { return };
        let mut fields = FieldSet::of(&[
            Field::Pressure,
            Field::Density,
            Field::Speed,
            Field::FreeSurface,
            Field::Spray,
        ])
        .with(self.colouring.by);
        if self.view.picked.is_some() {
            fields = FieldSet::ALL;
        } else if self.view.picked_wall.is_some() {
            // every field a wall particle has
            for f in Field::ALL.into_iter().filter(|f| f.info().wall.is_some()) {
                fields = fields.with(f);
            }
        }
        let mut wish = w
            .wish
            .lock()
            .expect("the worker does not panic holding the wish");
        wish.request = ViewRequest {
            fields,
            pick: self.view.picked,
        };
        wish.pace = (self.pace > 0).then_some(self.pace);
        wish.interval = Duration::from_secs_f32(1.0 / self.view_rate.max(1.0));
        drop(wish);
        // a paused session shows the new wish at once
        w.send(Command::Refresh);
    }

    /// Copy what the worker published since the last frame.
    fn take_latest(&mut self) {
        let Some(w) = &self.worker else { return };
        let mut s = w.state();
        if s.views != self.seq {
            self.seq = s.views;
            self.latest = s.view.take();
            if let Some((_, r)) = &self.latest {
                self.rate.push_back((Instant::now(), r.step, r.run));
                while self.rate.len() > 30 {
                    self.rate.pop_front();
                }
            }
        }
        drop(s);
        w.drawn(self.seq);
    }

    /// The shared state, to read.
    pub fn shared(&self) -> Option<std::sync::MutexGuard<'_, Shared>> {
        self.worker.as_ref().map(|w| w.state())
    }

    /// Simulation steps per wall second over the last views.
    pub fn steps_per_second(&self) -> Option<f64> {
        let (a, b) = (self.rate.front()?, self.rate.back()?);
        let dt = b.0.duration_since(a.0).as_secs_f64();
        (a.2 == b.2 && dt > 0.2 && b.1 > a.1).then(|| (b.1 - a.1) as f64 / dt)
    }

    /// The UI's frame time, ms (a moving median).
    pub fn frame_time(&self) -> f32 {
        let mut v: Vec<f32> = self.frame_ms.iter().copied().collect();
        v.sort_by(f32::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    }

    fn shortcuts(&mut self, ctx: &egui::Context) {
        if ctx.text_edit_focused() || self.tab != Tab::Simulation {
            return;
        }
        let (space, right, r) = ctx.input(|i| {
            (
                i.key_pressed(egui::Key::Space),
                i.key_pressed(egui::Key::ArrowRight),
                i.key_pressed(egui::Key::R),
            )
        });
        if space {
            self.toggle_pause();
        }
        if right {
            self.send(Command::Step(1));
        }
        if r {
            self.send(Command::Reset);
        }
    }

    /// Pause a running session, resume a paused one.
    pub fn toggle_pause(&self) {
        let running = self
            .latest
            .as_ref()
            .is_none_or(|(_, r)| r.status == Status::Running);
        self.send(if running {
            Command::Pause
        } else {
            Command::Resume
        });
    }

    fn top_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            ui.selectable_value(&mut self.tab, Tab::Simulation, "Simulation");
            ui.selectable_value(&mut self.tab, Tab::Study, "1D study");
            ui.selectable_value(&mut self.tab, Tab::Tradeoff, "Trade study");
            ui.separator();
            if self.tab == Tab::Simulation {
                self.case_picker(ui);
                ui.separator();
                self.run_buttons(ui);
            }
        });
        // where the run is, on a row of its own so that the rows above keep their height
        // as the numbers change (the view below does not move)
        if self.tab == Tab::Simulation {
            ui.horizontal(|ui| self.run_status(ui));
        }
        if let Some(e) = self.error.clone() {
            ui.horizontal(|ui| {
                ui.colored_label(egui::Color32::from_rgb(0xff, 0x70, 0x60), e);
                if ui.small_button("dismiss").clicked() {
                    self.error = None;
                }
            });
        }
    }

    fn case_picker(&mut self, ui: &mut egui::Ui) {
        let mut chosen = None;
        egui::ComboBox::from_label("case")
            .selected_text(self.case.as_str())
            .show_ui(ui, |ui| {
                for (name, _) in BUILTIN {
                    if ui.selectable_label(self.case == name, name).clicked() {
                        chosen = Some(name.to_string());
                    }
                }
            });
        let label = ui.label("case file:");
        let edit = ui
            .add(egui::TextEdit::singleline(&mut self.file_input).desired_width(160.0))
            .labelled_by(label.id);
        let enter = edit.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
        if (ui.button("Open").clicked() || enter) && !self.file_input.trim().is_empty() {
            chosen = Some(self.file_input.trim().to_string());
        }
        if let Some(c) = chosen {
            self.open(&c, &[], false);
        }
    }

    fn run_buttons(&mut self, ui: &mut egui::Ui) {
        let status = self.latest.as_ref().map(|(_, r)| r.status.clone());
        let running = matches!(status, None | Some(Status::Running));
        if ui
            .button(if running {
                "Pause (Space)"
            } else {
                "Resume (Space)"
            })
            .clicked()
        {
            self.toggle_pause();
        }
        if ui.button("Step (Right)").clicked() {
            self.send(Command::Step(1));
        }
        if ui.button("Reset (R)").clicked() {
            self.send(Command::Reset);
        }
        let label = ui.label("steps per frame");
        let before = self.pace;
        ui.add(egui::DragValue::new(&mut self.pace).range(0..=1000))
            .labelled_by(label.id)
            .on_hover_text("0: as fast as the simulation runs");
        if self.pace != before {
            self.push_wish();
        }
    }

    fn run_status(&self, ui: &mut egui::Ui) {
        if let Some((v, r)) = &self.latest {
            ui.label(format!(
                "t = {:.5} s   step {}   dt = {:.3e} s ({})",
                r.time, r.step, r.dt, r.limit
            ));
            if let Some(sps) = self.steps_per_second() {
                ui.label(format!("{sps:.0} steps/s"));
            }
            ui.label(format!("{} particles", v.frame.len()));
        }
        let ms = self.frame_time();
        ui.label(format!(
            "frame {ms:.1} ms ({:.0} fps)",
            1000.0 / ms.max(0.1)
        ));
    }

    fn status_line(&mut self, ui: &mut egui::Ui) {
        let Some((_, r)) = &self.latest else { return };
        let text = match &r.status {
            Status::Diverged(d) => Some(d.clone()),
            _ => None,
        };
        if let Some(d) = text {
            ui.horizontal_wrapped(|ui| {
                ui.colored_label(egui::Color32::from_rgb(0xff, 0x70, 0x60), d);
                if ui.button("Reset").clicked() {
                    self.send(Command::Reset);
                }
            });
        }
        if let Some((_, Some(d))) = &r.compare {
            ui.colored_label(egui::Color32::from_rgb(0xff, 0xa0, 0x60), d);
        }
        if r.status == Status::AtEnd {
            ui.label("at the end time: raise the end time and resume, or reset");
        }
    }

    fn simulation_page(&mut self, ui: &mut egui::Ui) {
        egui::Panel::left("controls")
            .resizable(true)
            .default_size(290.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    let asked = super::controls::Controls {
                        latest: self.latest.as_ref(),
                        scene: self.scene.as_ref(),
                        colouring: &mut self.colouring,
                        view_rate: &mut self.view_rate,
                        compare_with: &mut self.compare_with,
                        show_difference: &mut self.show_difference,
                        picked: &mut self.view.picked,
                        picked_wall: &mut self.view.picked_wall,
                        last_range: self.view.last_range,
                    }
                    .show(ui);
                    self.carry_out(asked);
                });
            });
        egui::Panel::bottom("plots")
            .resizable(true)
            .default_size(330.0)
            .show(ui, |ui| {
                super::plots::show(ui, self.shared());
                // the panel keeps the height it was given, whatever it shows (a panel
                // shrinks to what it holds)
                let rest = ui.available_size().max(egui::Vec2::ZERO);
                ui.allocate_space(rest);
            });
        egui::CentralPanel::default().show(ui, |ui| {
            self.status_line(ui);
            let shown = super::view::Shown {
                latest: self.latest.as_ref(),
                colouring: self.colouring,
                show_difference: self.show_difference,
            };
            let asked = super::view::show(ui, shown, &mut self.view);
            self.carry_out(asked);
        });
    }

    /// What the widgets asked, carried out in order.
    pub fn carry_out(&self, asked: Vec<super::Asked>) {
        for a in asked {
            match a {
                super::Asked::Command(c) => self.send(c),
                super::Asked::Wish => self.push_wish(),
            }
        }
    }

    /// Where a world point is drawn in the (first) particle view, if it was drawn.
    pub fn screen_of(&self, p: nalgebra::Vector2<f64>) -> Option<egui::Pos2> {
        self.view.rect.map(|r| self.view.camera.to_screen(r, p))
    }
}

/// A case by name or by file, as one line of error.
fn load(case: &str) -> Result<Scene, String> {
    let path = std::path::Path::new(case);
    if !path.exists()
        && let Some(s) = crate::load::builtin(case)
    {
        return Ok(s);
    }
    if !path.exists() {
        let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
        return Err(format!(
            "{case}: no such case file, and not a built-in case (the built-in cases are {})",
            names.join(", ")
        ));
    }
    crate::load::file(path).map_err(|e| e.to_string())
}

impl App {
    /// With `quit_after`, after a 2 s warm-up: print the frames drawn, their median
    /// interval and the simulation's steps per second, and close the window.
    fn measure(&mut self, ctx: &egui::Context, dt: f32) {
        let Some(q) = self.quit_after else { return };
        let step = self.latest.as_ref().map(|(_, r)| (r.step, r.run));
        let now = Instant::now();
        if now.duration_since(self.started).as_secs_f64() > 2.0 {
            self.log.push(Sample { at: now, dt, step });
        }
        // keep drawing while measuring: the worker wakes the UI, this keeps it awake
        ctx.request_repaint_after(Duration::from_millis(100));
        if now.duration_since(self.started).as_secs_f64() < q {
            return;
        }
        let mut dts: Vec<f32> = self.log.iter().map(|l| l.dt).collect();
        dts.sort_by(f32::total_cmp);
        let median = dts.get(dts.len() / 2).copied().unwrap_or(f32::NAN);
        let span = match (self.log.first(), self.log.last()) {
            (Some(a), Some(b)) => b.at.duration_since(a.at).as_secs_f64(),
            _ => 0.0,
        };
        let steps = match (
            self.log.first().and_then(|l| l.step),
            self.log.last().and_then(|l| l.step),
        ) {
            (Some((a, ra)), Some((b, rb))) if ra == rb && span > 0.0 => (b - a) as f64 / span,
            _ => f64::NAN,
        };
        println!(
            "panel: {} frames in {span:.1} s ({:.1} per s), median frame interval {median:.1} ms; simulation {steps:.0} steps/s",
            self.log.len(),
            self.log.len() as f64 / span.max(1e-9)
        );
        self.quit_after = None;
        ctx.send_viewport_cmd(egui::ViewportCommand::Close);
    }
}

impl eframe::App for App {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let dt = ui.input(|i| i.unstable_dt) * 1000.0;
        self.frame_ms.push_back(dt);
        while self.frame_ms.len() > 60 {
            self.frame_ms.pop_front();
        }
        let ctx = ui.ctx().clone();
        self.measure(&ctx, dt);
        self.take_latest();
        self.shortcuts(&ctx);
        egui::Panel::top("top").show(ui, |ui| self.top_bar(ui));
        match self.tab {
            Tab::Simulation => self.simulation_page(ui),
            Tab::Study => {
                egui::CentralPanel::default().show(ui, |ui| self.study.show(ui));
            }
            Tab::Tradeoff => {
                egui::CentralPanel::default().show(ui, |ui| self.tradeoff.show(ui));
                if self.tradeoff.busy() {
                    // notice the background study's end without an input event
                    ctx.request_repaint_after(Duration::from_millis(500));
                }
            }
        }
    }
}
