//! The trade study's page: the Pareto figure of a case (error against cost, log-log, one
//! colour per scheme, the front as a line), hover a point for its settings, the front
//! as a table and the case's convergence orders beside it. It reads the `tradeoff.json`
//! a `sphlab tradeoff` run wrote, or runs the quick study itself in the background.

use crate::colour::scheme_colour;
use crate::scheme::Scheme;
use crate::study::tradeoff::report::{Report, fmt_dx};
use crate::study::tradeoff::{Family, Row};
use eframe::egui::{self, Color32};
use egui_plot::{HoverPosition, Legend, Line, PlotPoints, Points};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};

/// The rows of a `tradeoff.json` (the orders and fronts are recomputed from them).
#[derive(serde::Deserialize)]
struct Saved {
    rows: Vec<Row>,
}

/// The page's state.
pub struct TradeoffUi {
    /// The file the results are read from.
    pub path: String,
    /// The results read (None: not yet), or why they could not be.
    pub report: Option<Result<Report, String>>,
    /// The case shown.
    pub family: Family,
    /// The metric shown (an index into [`Family::pareto_metrics`]).
    pub metric: usize,
    /// A quick study running in the background, and where it writes.
    running: Option<(Child, PathBuf)>,
}

impl Default for TradeoffUi {
    fn default() -> Self {
        let full = "out/tradeoff/tradeoff.json";
        let quick = "out/tradeoff_quick/tradeoff.json";
        let path = if !std::path::Path::new(full).exists() && std::path::Path::new(quick).exists() {
            quick
        } else {
            full
        };
        TradeoffUi {
            path: path.into(),
            report: None,
            family: Family::DamBreak,
            metric: 0,
            running: None,
        }
    }
}

/// Read a study's results from its `tradeoff.json`.
pub fn load(path: &str) -> Result<Report, String> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        format!(
            "{path}: {e} — run `sphlab tradeoff --quick` (a few minutes) or press \"Run the quick study\""
        )
    })?;
    let saved: Saved = serde_json::from_str(&text)
        .map_err(|e| format!("{path}: not the tradeoff.json of `sphlab tradeoff` ({e})"))?;
    if saved.rows.is_empty() {
        return Err(format!("{path}: holds no points"));
    }
    Ok(Report::new(saved.rows))
}

fn colour(scheme: Scheme) -> Color32 {
    let c = scheme_colour(scheme);
    Color32::from_rgb(c[0], c[1], c[2])
}

fn decade(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 {
        format!("1e{}", v.round() as i64)
    } else {
        format!("{:.2e}", 10f64.powf(v))
    }
}

impl TradeoffUi {
    /// Draw the page.
    pub fn show(&mut self, ui: &mut egui::Ui) {
        self.poll();
        if self.report.is_none() {
            self.report = Some(load(&self.path));
        }
        ui.horizontal_wrapped(|ui| {
            let label = ui.label("results:");
            let edit = ui
                .add(egui::TextEdit::singleline(&mut self.path).desired_width(320.0))
                .labelled_by(label.id);
            if ui.button("Load").clicked()
                || (edit.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter)))
            {
                self.report = Some(load(&self.path));
            }
            ui.separator();
            match &self.running {
                Some(_) => {
                    ui.spinner();
                    ui.label("the quick study is running (a few minutes)…");
                }
                None => {
                    if ui
                        .button("Run the quick study")
                        .on_hover_text("sphlab tradeoff --quick, in the background; its results open here when it ends")
                        .clicked()
                    {
                        self.start_quick();
                    }
                }
            }
        });
        let report = match &self.report {
            Some(Ok(r)) => r.clone(),
            Some(Err(e)) => {
                ui.colored_label(Color32::from_rgb(0xff, 0x70, 0x60), e.clone());
                return;
            }
            None => return,
        };
        let families: Vec<Family> = Family::ALL
            .into_iter()
            .filter(|f| report.base(*f).next().is_some())
            .collect();
        if !families.contains(&self.family) {
            self.family = families[0];
        }
        ui.horizontal_wrapped(|ui| {
            for f in &families {
                ui.selectable_value(&mut self.family, *f, f.name());
            }
            ui.separator();
            let metrics = self.family.pareto_metrics();
            self.metric = self.metric.min(metrics.len() - 1);
            for (k, m) in metrics.iter().enumerate() {
                ui.selectable_value(&mut self.metric, k, *m);
            }
            ui.separator();
            ui.label(format!(
                "{} study, {} points",
                report.mode.name(),
                report.rows.len()
            ));
        });
        let report = &report;
        let metric = self.family.pareto_metrics()[self.metric];
        egui::Panel::right("tradeoff side")
            .resizable(true)
            .default_size(430.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.side(ui, report, metric));
            });
        egui::CentralPanel::default().show(ui, |ui| self.figure(ui, report, metric));
    }

    fn figure(&self, ui: &mut egui::Ui, report: &Report, metric: &str) {
        let rows: Vec<&Row> = report.base(self.family).collect();
        // per scheme, the points in log10 and their labels, in the same order
        let series: Vec<(Scheme, Vec<[f64; 2]>, Vec<String>)> = Scheme::ALL
            .iter()
            .map(|s| {
                let mut pts = Vec::new();
                let mut labels = Vec::new();
                for r in rows.iter().filter(|r| r.point.scheme == *s) {
                    if let (Some(c), Some(e)) = (r.pareto_cost(), r.pareto_error(metric))
                        && c > 0.0
                        && e > 0.0
                    {
                        pts.push([c.log10(), e.log10()]);
                        labels.push(format!(
                            "{} {} h = {}Δx, Δx = {}\ncost {c:.3e}, error {e:.3e}",
                            s.name(),
                            r.point.kernel.name(),
                            r.point.h_factor,
                            fmt_dx(r.point.spacing)
                        ));
                    }
                }
                (*s, pts, labels)
            })
            .collect();
        let front: Vec<[f64; 2]> = report
            .fronts
            .get(&format!("{}/{metric}", self.family.name()))
            .map(|f| {
                f.iter()
                    .filter(|p| p.error > 0.0)
                    .map(|p| [p.cost.log10(), p.error.log10()])
                    .collect()
            })
            .unwrap_or_default();
        let lookup = series.clone();
        egui_plot::Plot::new(format!("pareto {} {metric}", self.family.name()))
            .legend(Legend::default())
            .x_axis_label(self.family.cost_label())
            .y_axis_label(format!("{metric} error"))
            .x_axis_formatter(|m, _| decade(m.value))
            .y_axis_formatter(|m, _| decade(m.value))
            .label_formatter(move |pos| match pos {
                HoverPosition::NearDataPoint {
                    plot_name, index, ..
                } => lookup
                    .iter()
                    .find(|s| s.0.name() == *plot_name)
                    .and_then(|s| s.2.get(*index).cloned()),
                HoverPosition::Elsewhere { position } => Some(format!(
                    "cost {:.2e}, error {:.2e}",
                    10f64.powf(position.x),
                    10f64.powf(position.y)
                )),
            })
            .show(ui, |pu| {
                if front.len() > 1 {
                    pu.line(
                        Line::new("Pareto front", PlotPoints::from(front.clone()))
                            .color(Color32::from_gray(220))
                            .allow_hover(false),
                    );
                }
                for (s, pts, _) in &series {
                    if !pts.is_empty() {
                        pu.points(
                            Points::new(s.name(), PlotPoints::from(pts.clone()))
                                .radius(4.0)
                                .color(colour(*s)),
                        );
                    }
                }
            });
    }

    fn side(&self, ui: &mut egui::Ui, report: &Report, metric: &str) {
        ui.heading("Pareto front");
        ui.label("each point is more accurate than every cheaper one");
        let key = format!("{}/{metric}", self.family.name());
        egui::Grid::new("front").striped(true).show(ui, |ui| {
            for h in ["cost", "error", "scheme", "kernel", "h/Δx", "Δx"] {
                ui.strong(h);
            }
            ui.end_row();
            for p in report.fronts.get(&key).into_iter().flatten() {
                let Some(r) = report.rows.iter().find(|r| r.point.id == p.id) else {
                    continue;
                };
                ui.label(format!("{:.2e}", p.cost));
                ui.label(format!("{:.2e}", p.error));
                ui.colored_label(colour(r.point.scheme), r.point.scheme.name());
                ui.label(r.point.kernel.name());
                ui.label(r.point.h_factor.to_string());
                ui.label(fmt_dx(r.point.spacing));
                ui.end_row();
            }
        });
        ui.separator();
        ui.heading("Convergence orders");
        ui.label("slope of ln error against ln Δx at fixed h/Δx");
        let metrics: Vec<&str> = self.family.metrics().iter().map(|m| m.0).collect();
        egui::Grid::new("orders").striped(true).show(ui, |ui| {
            ui.strong("scheme");
            ui.strong("kernel");
            ui.strong("h/Δx");
            for m in &metrics {
                ui.strong(*m);
            }
            ui.end_row();
            for r in report.order_rows(self.family) {
                ui.colored_label(colour(r.scheme), r.scheme.name());
                ui.label(r.kernel.name());
                ui.label(r.h_factor.to_string());
                for o in r.orders {
                    ui.label(o.map(|o| format!("{o:.2}")).unwrap_or("—".into()));
                }
                ui.end_row();
            }
        });
        let failed: Vec<&Row> = report
            .base(self.family)
            .filter(|r| r.status != "ok")
            .collect();
        if !failed.is_empty() {
            ui.separator();
            ui.heading(format!("Did not complete ({})", failed.len()));
            for r in failed {
                ui.label(format!(
                    "{} {} h = {}Δx, Δx = {}: {}",
                    r.point.scheme,
                    r.point.kernel,
                    r.point.h_factor,
                    fmt_dx(r.point.spacing),
                    r.message.clone().unwrap_or_else(|| r.status.clone())
                ));
            }
        }
    }

    fn start_quick(&mut self) {
        let exe = match std::env::current_exe() {
            Ok(e) => e,
            Err(e) => {
                self.report = Some(Err(format!("cannot find the sphlab executable: {e}")));
                return;
            }
        };
        let out = PathBuf::from("out/tradeoff_quick");
        match Command::new(exe)
            .args(["tradeoff", "--quick", "-q", "--out"])
            .arg(&out)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
        {
            Ok(child) => self.running = Some((child, out)),
            Err(e) => self.report = Some(Err(format!("cannot start the quick study: {e}"))),
        }
    }

    /// When the background study has ended, open its results (or show why it failed).
    fn poll(&mut self) {
        let Some((child, out)) = &mut self.running else {
            return;
        };
        match child.try_wait() {
            Ok(None) => {}
            Ok(Some(status)) => {
                let path = out.join("tradeoff.json").display().to_string();
                self.report = Some(if status.success() {
                    self.path = path.clone();
                    load(&path)
                } else {
                    let mut err = String::new();
                    if let Some(mut e) = child.stderr.take() {
                        use std::io::Read as _;
                        let _ = e.read_to_string(&mut err);
                    }
                    Err(format!(
                        "the quick study failed ({status}): {}",
                        err.lines().last().unwrap_or("")
                    ))
                });
                self.running = None;
            }
            Err(e) => {
                self.report = Some(Err(format!("the quick study: {e}")));
                self.running = None;
            }
        }
    }

    /// True while a background study runs (the panel keeps repainting to notice its end).
    pub fn busy(&self) -> bool {
        self.running.is_some()
    }
}

impl Drop for TradeoffUi {
    /// A study started from the panel ends with it (its finished points stay on disk).
    fn drop(&mut self) {
        if let Some((child, _)) = &mut self.running {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}
