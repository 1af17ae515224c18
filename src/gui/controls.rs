//! The panel's controls: the settings (built from [`KEYS`]), the colouring, the
//! comparison and the picked particle.

use super::Asked;
use crate::colour::Colouring;
use crate::fields::{FIELDS, Field};
use crate::kernel::Kernel;
use crate::scene::Scene;
use crate::scheme::Scheme;
use crate::session::Command;
use crate::session::{Report, View};
use crate::settings::{Applies, Change, KEYS, KeyInfo, Settings, Widget};
use eframe::egui;

/// What the left panel's controls show and change: the latest view and report, the scene,
/// and the panel's own choices (the colouring, the views per second, the comparison, the
/// picked particle).
pub struct Controls<'a> {
    pub latest: Option<&'a (View, Report)>,
    pub scene: Option<&'a Scene>,
    pub colouring: &'a mut Colouring,
    pub view_rate: &'a mut f32,
    pub compare_with: &'a mut (Scheme, Kernel),
    pub show_difference: &'a mut bool,
    pub picked: &'a mut Option<u32>,
    pub picked_wall: &'a mut Option<u32>,
    /// The colour range the view last drew (a fixed range starts from it).
    pub last_range: Option<(f64, f64)>,
}

impl Controls<'_> {
    /// Every control of the left panel; returns what the user asked of the session and
    /// whether the view now needs other fields.
    pub fn show(mut self, ui: &mut egui::Ui) -> Vec<Asked> {
        let mut asked = Vec::new();
        settings(&self, ui, &mut asked);
        ui.separator();
        colouring(&mut self, ui, &mut asked);
        ui.separator();
        compare(&mut self, ui, &mut asked);
        ui.separator();
        picked(&mut self, ui, &mut asked);
        asked
    }
}

/// The settings the session runs with and those waiting for a reset, one control each.
fn settings(app: &Controls<'_>, ui: &mut egui::Ui, asked: &mut Vec<Asked>) {
    ui.heading("settings");
    let Some((_, report)) = app.latest else {
        ui.label("starting...");
        return;
    };
    let Some(scene) = app.scene.cloned() else {
        return;
    };
    let running = report.settings.clone();
    let mut next = running.clone();
    for &c in &report.pending {
        let _ = next.set(&scene, c);
    }
    let mut changes = Vec::new();
    egui::Grid::new("settings")
        .num_columns(2)
        .striped(true)
        .show(ui, |ui| {
            for info in KEYS.iter() {
                let now = next.get(info.key);
                let pending = running.get(info.key) != now;
                let label = if info.unit.is_empty() {
                    info.label.to_string()
                } else {
                    format!("{} ({})", info.label, info.unit)
                };
                let l = ui.label(label).on_hover_text(info.help);
                // a term the case cannot have: surface tension without σ, a wall model
                // without walls
                let enabled = match info.key {
                    crate::settings::Key::SurfaceTension => {
                        scene.file.physics.surface_tension.is_some()
                    }
                    crate::settings::Key::Walls => scene.file.walls.is_some(),
                    _ => true,
                };
                ui.horizontal(|ui| {
                    ui.add_enabled_ui(enabled, |ui| {
                        if let Some(c) = control(ui, info, now, l.id) {
                            changes.push(c);
                        }
                    });
                    if info.applies == Applies::Rebuild || pending {
                        ui.weak(if pending { "at reset" } else { "(reset)" });
                    }
                });
                ui.end_row();
            }
        });
    if !report.pending.is_empty() && ui.button("Reset to apply").clicked() {
        asked.push(Asked::Command(Command::Reset));
    }
    for c in changes {
        asked.push(Asked::Command(Command::Apply(c)));
    }
}

/// One setting's control; the change if the user made one.
fn control(ui: &mut egui::Ui, info: &KeyInfo, now: Change, label: egui::Id) -> Option<Change> {
    match info.widget {
        Widget::Choice(names) => {
            let mut chosen = None;
            let current = now.value_text();
            egui::ComboBox::from_id_salt(info.name)
                .selected_text(current.as_str())
                .show_ui(ui, |ui| {
                    for n in names {
                        if ui.selectable_label(current == *n, *n).clicked() && current != *n {
                            chosen = now.with_name(n);
                        }
                    }
                })
                .response
                .labelled_by(label);
            chosen
        }
        Widget::Toggle => {
            let mut on = now.value_text() == "on";
            let r = ui.checkbox(&mut on, "").labelled_by(label);
            r.changed().then(|| now.with_flag(on)).flatten()
        }
        Widget::Number { min, max, log } => {
            let mut v = now.number().unwrap_or(0.0);
            let r = if max.is_finite() {
                ui.add(egui::Slider::new(&mut v, min..=max).logarithmic(log))
            } else {
                let speed = (v.abs() * 0.01).max(1e-9);
                ui.add(egui::DragValue::new(&mut v).speed(speed).range(min..=max))
            };
            let r = r.labelled_by(label);
            // a drag sends its value when released, not every frame of it
            let done = r.drag_stopped() || (r.changed() && !r.dragged());
            (done && Some(v) != now.number())
                .then(|| now.with_number(v))
                .flatten()
        }
    }
}

/// The field that colours the particles and its range.
fn colouring(app: &mut Controls<'_>, ui: &mut egui::Ui, asked: &mut Vec<Asked>) {
    ui.heading("colour");
    let before = *app.colouring;
    egui::ComboBox::from_label("colour by")
        .selected_text(app.colouring.by.name())
        .show_ui(ui, |ui| {
            for f in &FIELDS {
                ui.selectable_value(&mut app.colouring.by, f.field, f.name)
                    .on_hover_text(f.description);
            }
        });
    let mut fixed = app.colouring.range.is_some();
    ui.checkbox(&mut fixed, "fixed range");
    if fixed {
        let (mut lo, mut hi) = app
            .colouring
            .range
            .unwrap_or(app.last_range.unwrap_or((0.0, 1.0)));
        let speed = ((hi - lo).abs() * 0.01).max(1e-12);
        ui.horizontal(|ui| {
            let l = ui.label("min");
            ui.add(egui::DragValue::new(&mut lo).speed(speed))
                .labelled_by(l.id);
            let l = ui.label("max");
            ui.add(egui::DragValue::new(&mut hi).speed(speed))
                .labelled_by(l.id);
        });
        if hi > lo {
            app.colouring.range = Some((lo, hi));
        }
    } else {
        app.colouring.range = None;
    }
    let label = ui.label("views per second");
    let rate = *app.view_rate;
    ui.add(egui::Slider::new(app.view_rate, 1.0..=120.0))
        .labelled_by(label.id)
        .on_hover_text("how often the simulation hands the panel a view while it runs; more views cost the simulation steps");
    if *app.colouring != before || *app.view_rate != rate {
        asked.push(Asked::Wish);
    }
}

/// Fork the state into a second simulation with another scheme or kernel.
fn compare(app: &mut Controls<'_>, ui: &mut egui::Ui, asked: &mut Vec<Asked>) {
    ui.heading("compare");
    let comparing = app
        .latest
        .and_then(|(_, r)| r.compare.as_ref().map(|(s, _)| s.clone()));
    let (scheme, kernel) = &mut *app.compare_with;
    ui.horizontal(|ui| {
        egui::ComboBox::from_label("with scheme")
            .selected_text(scheme.name())
            .show_ui(ui, |ui| {
                for s in Scheme::ALL {
                    ui.selectable_value(scheme, s, s.name());
                }
            });
    });
    ui.horizontal(|ui| {
        egui::ComboBox::from_label("and kernel")
            .selected_text(kernel.name())
            .show_ui(ui, |ui| {
                for k in Kernel::ALL {
                    ui.selectable_value(kernel, k, k.name());
                }
            });
    });
    let with = vec![Change::Scheme(*scheme), Change::Kernel(*kernel)];
    ui.horizontal(|ui| {
        if ui.button("Fork and compare").clicked() {
            asked.push(Asked::Command(Command::Compare(with)));
        }
        if comparing.is_some() && ui.button("End compare").clicked() {
            asked.push(Asked::Command(Command::EndCompare));
        }
    });
    if let Some(s) = comparing {
        ui.label(format!("comparing with {} + {}", s.scheme, s.kernel));
        ui.checkbox(app.show_difference, "show the difference");
    }
}

/// The picked particle's values.
fn picked(app: &mut Controls<'_>, ui: &mut egui::Ui, asked: &mut Vec<Asked>) {
    ui.heading("picked particle");
    if let Some(k) = *app.picked_wall {
        picked_wall(app, ui, asked, k as usize);
        return;
    }
    let Some(id) = *app.picked else {
        ui.weak("click a particle to pick it (a fluid or a wall particle)");
        return;
    };
    let Some((view, report)) = app.latest else {
        return;
    };
    let f = &view.frame;
    let i = id as usize;
    if i >= f.len() {
        return;
    }
    egui::Grid::new("picked").num_columns(2).show(ui, |ui| {
        ui.label("id");
        ui.label(format!("{id}"));
        ui.end_row();
        ui.label("position (m)");
        ui.label(format!(
            "({:.4e}, {:.4e})",
            f.position[i].x, f.position[i].y
        ));
        ui.end_row();
        ui.label("velocity (m/s)");
        ui.label(format!(
            "({:.3e}, {:.3e})",
            f.velocity[i].x, f.velocity[i].y
        ));
        ui.end_row();
        value_rows(ui, &f.fields, i);
        if let Some((fluid, walls)) = &view.neighbours {
            ui.label("neighbours");
            ui.label(format!("{} fluid, {} wall", fluid.len(), walls.len()));
            ui.end_row();
        }
        support_row(ui, &report.settings);
    });
    if ui.button("Unpick").clicked() {
        *app.picked = None;
        asked.push(Asked::Wish);
    }
}

/// The picked wall particle: what its wall model computed there (NaN where no fluid
/// particle is within its support), and its prescribed velocity's speed.
fn picked_wall(app: &mut Controls<'_>, ui: &mut egui::Ui, asked: &mut Vec<Asked>, k: usize) {
    let Some((view, report)) = app.latest else {
        return;
    };
    let f = &view.frame;
    let Some(x) = f.walls.get(k) else {
        // a reset to another layout: the picked wall particle is gone
        *app.picked_wall = None;
        asked.push(Asked::Wish);
        return;
    };
    egui::Grid::new("picked wall")
        .num_columns(2)
        .show(ui, |ui| {
            ui.label("wall particle");
            ui.label(format!("{k}"));
            ui.end_row();
            ui.label("position (m)");
            ui.label(format!("({:.4e}, {:.4e})", x.x, x.y));
            ui.end_row();
            ui.label("wall model");
            ui.label(report.settings.walls.name());
            ui.end_row();
            value_rows(ui, &f.wall_fields, k);
            support_row(ui, &report.settings);
        });
    if ui.button("Unpick").clicked() {
        *app.picked_wall = None;
        asked.push(Asked::Wish);
    }
}

/// One grid row per field: its name with its unit, its value at entry `k`.
fn value_rows(ui: &mut egui::Ui, fields: &[(Field, Vec<f64>)], k: usize) {
    for (field, v) in fields {
        ui.label(field_label(*field));
        ui.label(format_value(*field, v[k]));
        ui.end_row();
    }
}

/// The grid row of the kernel's support radius.
fn support_row(ui: &mut egui::Ui, s: &Settings) {
    ui.label("support radius (m)");
    ui.label(format!("{:.4e}", support(s)));
    ui.end_row();
}

/// The kernel's support radius κh with these settings, m.
pub fn support(s: &Settings) -> f64 {
    s.kernel.support(s.h())
}

/// A field's name with its unit.
pub fn field_label(f: Field) -> String {
    let i = f.info();
    if i.unit.is_empty() || i.unit == "flag" {
        i.name.to_string()
    } else {
        format!("{} ({})", i.name, i.unit)
    }
}

/// A field's value as text (flags as yes/no, the pressure operator by its name).
pub fn format_value(f: Field, v: f64) -> String {
    if f == Field::PressureOperator
        && let Some(op) = crate::physics::pressure::Operator::of_code(v)
    {
        return op.name().into();
    }
    match f.info().scale {
        crate::fields::Scale::Flag => if v != 0.0 { "yes" } else { "no" }.into(),
        _ if v.is_nan() => "—".into(),
        _ => format!("{v:.4e}"),
    }
}
