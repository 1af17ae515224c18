//! The particle view: the particles as one mesh of textured quads coloured by a field,
//! the walls as grey squares, a colour bar; pan, zoom, hover and pick. In a comparison
//! the two simulations side by side on one colour range, and their difference.

use super::Asked;
use super::controls::{field_label, format_value, support};
use crate::colour::{Colouring, GREY, viridis};
use crate::fields::Field;
use crate::frame::Frame;
use crate::session::{Report, View};
use eframe::egui::{self, Color32, Mesh, Pos2, Rect, Sense, Shape, Stroke, pos2, vec2};
use nalgebra::Vector2;

/// Where the view looks: the world point at its centre and pixels per metre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// World point at the centre of the view, m.
    pub centre: Vector2<f64>,
    /// Pixels per metre (0: not fitted yet).
    pub scale: f64,
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            centre: Vector2::zeros(),
            scale: 0.0,
        }
    }
}

impl Camera {
    /// The screen point of a world point in a view drawn in `rect`.
    pub fn to_screen(self, rect: Rect, p: Vector2<f64>) -> Pos2 {
        let c = rect.center();
        pos2(
            c.x + ((p.x - self.centre.x) * self.scale) as f32,
            c.y - ((p.y - self.centre.y) * self.scale) as f32,
        )
    }

    fn to_world(self, rect: Rect, s: Pos2) -> Vector2<f64> {
        let c = rect.center();
        Vector2::new(
            self.centre.x + (s.x - c.x) as f64 / self.scale,
            self.centre.y - (s.y - c.y) as f64 / self.scale,
        )
    }

    /// Fit the points into the rect with a margin.
    fn fit(&mut self, rect: Rect, points: impl Iterator<Item = Vector2<f64>>) {
        let (mut lo, mut hi) = (
            Vector2::repeat(f64::INFINITY),
            Vector2::repeat(f64::NEG_INFINITY),
        );
        for p in points.filter(|p| p.x.is_finite() && p.y.is_finite()) {
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
        if !(lo.x < hi.x || lo.y < hi.y) {
            return;
        }
        let size = (hi - lo).map(|v| v.max(1e-12));
        self.centre = (lo + hi) * 0.5;
        self.scale = 0.92 * (rect.width() as f64 / size.x).min(rect.height() as f64 / size.y);
    }
}

/// The view's state between frames.
#[derive(Default)]
pub struct ViewState {
    /// Pan and zoom.
    pub camera: Camera,
    /// The picked particle id.
    pub picked: Option<u32>,
    /// The picked wall particle (an index into the frame's walls; they never move).
    pub picked_wall: Option<u32>,
    /// The colour range last drawn (in the field's own values).
    pub last_range: Option<(f64, f64)>,
    /// Where the (first) view was drawn.
    pub rect: Option<Rect>,
    /// In a comparison, the difference pane's values last drawn (see [`difference`]).
    pub last_difference: Option<Vec<f64>>,
    dot: Option<egui::TextureHandle>,
    /// The view size the camera was last fitted to, while the user has not panned or
    /// zoomed since (a resized view is fitted again).
    fitted: Option<egui::Vec2>,
}

/// What the particle view shows: the latest view and report, the colouring, whether a
/// comparison shows its difference.
pub struct Shown<'a> {
    /// The latest view and report (none yet: the view says it is starting).
    pub latest: Option<&'a (View, Report)>,
    /// How the particles are coloured.
    pub colouring: Colouring,
    /// In a comparison, show the difference of the field as a third pane.
    pub show_difference: bool,
}

/// Draw the view (or the two of a comparison, and their difference) with its pan, zoom
/// and pick in `state`; returns what the user asked (a pick changes the fields the view
/// needs).
pub fn show(ui: &mut egui::Ui, shown: Shown<'_>, state: &mut ViewState) -> Vec<Asked> {
    let mut asked = Vec::new();
    let mut st = Parts {
        colouring: shown.colouring,
        view: state,
        asked: &mut asked,
    };
    draw(&mut st, ui, shown.latest, shown.show_difference);
    asked
}

/// The view's drawing state and what it asks, for its helpers.
struct Parts<'a> {
    colouring: Colouring,
    view: &'a mut ViewState,
    asked: &'a mut Vec<Asked>,
}

fn draw(
    st: &mut Parts<'_>,
    ui: &mut egui::Ui,
    latest: Option<&(View, Report)>,
    show_difference: bool,
) {
    let Some((view, report)) = latest.cloned() else {
        ui.centered_and_justified(|ui| ui.label("starting the simulation..."));
        return;
    };
    let c = st.colouring;
    let a = values(&view.frame, c);
    let b = view.twin.as_ref().map(|t| values(t, c));
    // one colour range for both simulations
    let mut all = a.clone();
    if let Some(b) = &b {
        all.extend_from_slice(b);
    }
    // and the walls', where a wall model computes the field
    for f in std::iter::once(&view.frame).chain(&view.twin) {
        if let Some(w) = f.wall_field(c.by) {
            all.extend(c.mapped(w));
        }
    }
    let ends = c.ends(&all);
    st.view.last_range = ends.map(|(lo, hi)| match c.by.info().scale {
        crate::fields::Scale::Log => (10f64.powf(lo), 10f64.powf(hi)),
        _ => (lo, hi),
    });
    let radius = 0.5 * view.frame.spacing;
    let support = support(&report.settings);
    let first = Pane {
        title: format!("{} + {}", report.settings.scheme, report.settings.kernel),
        frame: &view.frame,
        values: a.clone(),
        walls: view.frame.wall_field(c.by).map(|v| c.mapped(v)),
        ends,
        diverging: false,
        radius,
        support,
    };
    let mut panes = vec![first];
    st.view.last_difference = None;
    if let (Some(t), Some(b)) = (&view.twin, &b) {
        let (s, _) = report
            .compare
            .clone()
            .expect("a twin comes with its settings");
        panes.push(Pane {
            title: format!("{} + {}", s.scheme, s.kernel),
            frame: t,
            values: b.clone(),
            walls: t.wall_field(c.by).map(|v| c.mapped(v)),
            ..panes[0].clone()
        });
        if show_difference {
            let log = c.by.info().scale == crate::fields::Scale::Log;
            let d = difference(&a, b, log);
            let m = d
                .iter()
                .filter(|v| v.is_finite())
                .fold(0.0f64, |m, v| m.max(v.abs()))
                .max(1e-300);
            let of = match log {
                true => format!("log10 {} (decades)", c.by.name()),
                false => c.by.name().to_string(),
            };
            st.view.last_difference = Some(d.clone());
            panes.push(Pane {
                title: format!("{} - {}: {of}", report.settings.scheme, s.scheme),
                values: d,
                walls: None,
                ends: Some((-m, m)),
                diverging: true,
                ..panes[0].clone()
            });
        }
    }
    let n = panes.len();
    st.view.rect = None;
    let avail = ui.available_size();
    let width = (avail.x - 8.0 * (n as f32 - 1.0)) / n as f32;
    ui.horizontal(|ui| {
        for p in &panes {
            let (rect, response) =
                ui.allocate_exact_size(vec2(width, avail.y), Sense::click_and_drag());
            st.view.rect.get_or_insert(rect);
            pane(st, ui, rect, &response, p, &view);
        }
    });
}

/// The difference pane's values, particle by particle: the first simulation's mapped
/// values (`a`: the field, or its log10 for a logarithmic field, see
/// [`Colouring::mapped`]) less the second's. A logarithmic field's difference is in
/// decades above round-off: both sides are floored at [`crate::colour::LOG_FLOOR`] first,
/// so an exact scheme's 0 does not count 300 decades. A value that is not a number on
/// either side stays one (the pane draws it grey, as [`Colouring::mapped`] does).
pub fn difference(a: &[f64], b: &[f64], log: bool) -> Vec<f64> {
    let floor = |v: f64| {
        if log && !v.is_nan() {
            v.max(crate::colour::LOG_FLOOR)
        } else {
            v
        }
    };
    a.iter()
        .zip(b)
        .map(|(x, y)| floor(*x) - floor(*y))
        .collect()
}

/// One particle view: what it shows and how.
#[derive(Clone)]
struct Pane<'a> {
    title: String,
    frame: &'a Frame,
    /// The mapped values of the colouring's field, one per particle.
    values: Vec<f64>,
    /// Its mapped values at the wall particles, where a wall model computes the field
    /// (None: the walls are grey).
    walls: Option<Vec<f64>>,
    /// The colour map's ends (None: no finite value).
    ends: Option<(f64, f64)>,
    /// A signed difference (blue–white–red) instead of viridis.
    diverging: bool,
    /// A particle's radius and the kernel's support radius, m.
    radius: f64,
    support: f64,
}

/// The mapped values of the colouring's field (NaN where the frame lacks it).
fn values(f: &Frame, c: Colouring) -> Vec<f64> {
    match f.field(c.by) {
        Some(v) => c.mapped(v),
        None => vec![f64::NAN; f.len()],
    }
}

/// Blue–white–red for a signed difference in [−1, 1].
fn diverging(t: f64) -> [u8; 3] {
    if !t.is_finite() {
        return GREY;
    }
    let t = t.clamp(-1.0, 1.0);
    let (a, b) = if t < 0.0 {
        ([0x3b, 0x4c, 0xc0], -t)
    } else {
        ([0xb4, 0x04, 0x26], t)
    };
    std::array::from_fn(|k| (0xdd as f64 + (a[k] as f64 - 0xdd as f64) * b).round() as u8)
}

fn pane(
    st: &mut Parts<'_>,
    ui: &mut egui::Ui,
    rect: Rect,
    response: &egui::Response,
    p: &Pane<'_>,
    view: &crate::session::View,
) {
    let Pane {
        ref title,
        frame,
        ref values,
        walls: ref wall_values,
        ends,
        diverging: diverging_map,
        radius,
        support,
    } = *p;
    let cam = &mut st.view.camera;
    // while the user has not moved the camera, fit again when the view is resized or, in
    // a scene without walls (a free drop overshooting its first shape), when a particle
    // leaves it; a tank stays framed by its walls whatever flies over them (below)
    let refit = st.view.fitted.is_some_and(|size| {
        size != rect.size()
            || (frame.walls.is_empty()
                && frame.domain.is_none()
                && frame.position.iter().any(|p| {
                    p.x.is_finite() && p.y.is_finite() && !rect.contains(cam.to_screen(rect, *p))
                }))
    });
    if cam.scale == 0.0 || refit {
        st.view.fitted = Some(rect.size());
        // a periodic box is framed by its sides, a tank by its walls, a free drop by its
        // particles
        if let Some([lo, hi]) = frame.domain {
            cam.fit(rect, [lo, hi].into_iter());
        } else {
            let framing = if frame.walls.is_empty() {
                &frame.position
            } else {
                &frame.walls
            };
            cam.fit(rect, framing.iter().copied());
        }
    }
    if navigate(cam, ui, rect, response) {
        st.view.fitted = None;
    }
    let cam = st.view.camera;
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 0.0, Color32::from_gray(18));
    // walls: squares, one mesh, grey unless the field has wall values (then on the
    // fluid's map)
    let half = (radius * cam.scale).max(0.75) as f32;
    let (lo, hi) = ends.unwrap_or((0.0, 1.0));
    let span = if hi > lo { hi - lo } else { 1.0 };
    let mut walls = Mesh::default();
    for (k, w) in frame.walls.iter().enumerate() {
        let s = cam.to_screen(rect, *w);
        if rect.expand(half).contains(s) {
            let colour = match wall_values.as_ref().map(|v| v[k]) {
                Some(v) if v.is_finite() => {
                    let [r, g, b] = viridis((v - lo) / span);
                    Color32::from_rgb(r, g, b)
                }
                _ => Color32::from_gray(95),
            };
            walls.add_colored_rect(
                Rect::from_center_size(s, vec2(1.8 * half, 1.8 * half)),
                colour,
            );
        }
    }
    painter.add(Shape::mesh(walls));
    // a periodic box: its sides, where the particles leave and come back
    if let Some([lo, hi]) = frame.domain {
        let (a, b) = (cam.to_screen(rect, lo), cam.to_screen(rect, hi));
        painter.rect_stroke(
            Rect::from_two_pos(a, b),
            0.0,
            Stroke::new(1.0, Color32::from_gray(120)),
            egui::StrokeKind::Middle,
        );
    }
    // particles: one mesh of textured quads
    let tex = dot(&mut st.view.dot, ui.ctx()).id();
    let (lo, hi) = ends.unwrap_or((0.0, 1.0));
    let span = if hi > lo { hi - lo } else { 1.0 };
    let mut mesh = Mesh::with_texture(tex);
    mesh.reserve_vertices(4 * frame.len());
    let uv = Rect::from_min_max(pos2(0.0, 0.0), pos2(1.0, 1.0));
    let r = half.max(1.5);
    for (p, &v) in frame.position.iter().zip(values) {
        let s = cam.to_screen(rect, *p);
        if !rect.expand(r).contains(s) {
            continue;
        }
        let [cr, cg, cb] = if diverging_map {
            diverging(v / hi.max(1e-300))
        } else if v.is_finite() {
            viridis((v - lo) / span)
        } else {
            GREY
        };
        mesh.add_rect_with_uv(
            Rect::from_center_size(s, vec2(2.0 * r, 2.0 * r)),
            uv,
            Color32::from_rgb(cr, cg, cb),
        );
    }
    painter.add(Shape::mesh(mesh));
    picked_overlay(st, &painter, rect, frame, view, support, r);
    hover_and_pick(st, ui, rect, response, frame, r);
    colour_bar(&painter, rect, lo, hi, diverging_map, st.colouring);
    painter.text(
        rect.left_top() + vec2(8.0, 6.0),
        egui::Align2::LEFT_TOP,
        format!("{title}   t = {:.5} s", frame.time),
        egui::FontId::proportional(14.0),
        Color32::from_gray(230),
    );
}

/// Drag to pan, wheel or pinch to zoom about the pointer (true: the camera moved);
/// double-click to fit again.
fn navigate(cam: &mut Camera, ui: &egui::Ui, rect: Rect, response: &egui::Response) -> bool {
    let mut moved = false;
    if response.dragged() {
        let d = response.drag_delta();
        cam.centre.x -= d.x as f64 / cam.scale;
        cam.centre.y += d.y as f64 / cam.scale;
        moved = d != egui::Vec2::ZERO;
    }
    if response.double_clicked() {
        cam.scale = 0.0;
        return false;
    }
    if let Some(p) = response.hover_pos() {
        let (scroll, zoom) = ui.input(|i| (i.smooth_scroll_delta.y, i.zoom_delta()));
        let factor = zoom as f64 * (scroll as f64 * 0.0025).exp();
        if (factor - 1.0).abs() > 1e-6 {
            let before = cam.to_world(rect, p);
            cam.scale *= factor;
            let after = cam.to_world(rect, p);
            cam.centre += before - after;
            moved = true;
        }
    }
    moved
}

/// The dot texture: a soft-edged disc.
fn dot<'a>(
    slot: &'a mut Option<egui::TextureHandle>,
    ctx: &egui::Context,
) -> &'a egui::TextureHandle {
    slot.get_or_insert_with(|| {
        let n = 32;
        let mut img = egui::ColorImage::filled([n, n], Color32::TRANSPARENT);
        for y in 0..n {
            for x in 0..n {
                let d = (x as f32 + 0.5 - n as f32 / 2.0).hypot(y as f32 + 0.5 - n as f32 / 2.0)
                    / (n as f32 / 2.0);
                let a = ((1.0 - d) * n as f32 / 2.0).clamp(0.0, 1.0);
                img[(x, y)] = Color32::from_white_alpha((a * 255.0) as u8);
            }
        }
        ctx.load_texture("particle", img, egui::TextureOptions::LINEAR)
    })
}

/// The picked particle: its support circle, a ring on it and a white dot in each neighbour.
fn picked_overlay(
    st: &Parts<'_>,
    painter: &egui::Painter,
    rect: Rect,
    frame: &Frame,
    view: &crate::session::View,
    support: f64,
    r: f32,
) {
    let cam = st.view.camera;
    let gold = Color32::from_rgb(0xf0, 0xa0, 0x30);
    if let Some(w) = st
        .view
        .picked_wall
        .and_then(|k| frame.walls.get(k as usize))
    {
        // a wall particle: the support its wall model sums the fluid over
        let s = cam.to_screen(rect, *w);
        painter.circle_stroke(s, (support * cam.scale) as f32, Stroke::new(2.0, gold));
        painter.circle_stroke(s, r + 2.5, Stroke::new(2.5, gold));
    }
    let Some(id) = st.view.picked else { return };
    let Some(p) = frame.position.get(id as usize) else {
        return;
    };
    let s = cam.to_screen(rect, *p);
    if let Some((fluid, walls)) = &view.neighbours {
        // a white dot in each neighbour (rings as large as the particles would overlap)
        let dot = (0.4 * r).max(1.5);
        for &j in fluid {
            if let Some(q) = frame.position.get(j as usize) {
                painter.circle_filled(cam.to_screen(rect, *q), dot, Color32::WHITE);
            }
        }
        for &w in walls {
            if let Some(q) = frame.walls.get(w as usize) {
                painter.circle_filled(cam.to_screen(rect, *q), dot, Color32::WHITE);
            }
        }
    }
    painter.circle_stroke(s, (support * cam.scale) as f32, Stroke::new(2.0, gold));
    painter.circle_stroke(s, r + 2.5, Stroke::new(2.5, gold));
}

/// The particle nearest the pointer within its radius (and a few pixels), if any.
fn nearest(cam: Camera, rect: Rect, frame: &Frame, at: Pos2, r: f32) -> Option<usize> {
    nearest_of(cam, rect, &frame.position, at, r)
}

/// The point of `points` under `at` (within r + 3 px), if any.
fn nearest_of(cam: Camera, rect: Rect, points: &[Vector2<f64>], at: Pos2, r: f32) -> Option<usize> {
    let reach = (r + 3.0).powi(2);
    points
        .iter()
        .map(|p| cam.to_screen(rect, *p).distance_sq(at))
        .enumerate()
        .filter(|(_, d)| *d <= reach)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

/// Hovering shows a particle's values; a click picks it, a fluid particle before a wall
/// particle under the pointer (or unpicks, off any particle).
fn hover_and_pick(
    st: &mut Parts<'_>,
    _ui: &egui::Ui,
    rect: Rect,
    response: &egui::Response,
    frame: &Frame,
    r: f32,
) {
    let cam = st.view.camera;
    if let Some(at) = response.hover_pos() {
        // a fluid particle first; a wall particle shows what its wall model computed
        // (NaN where no fluid sees it)
        if let Some(i) = nearest(cam, rect, frame, at, r) {
            hover_values(response, &format!("particle {i}"), &frame.fields, i);
        } else if let Some(k) = nearest_of(cam, rect, &frame.walls, at, r) {
            hover_values(
                response,
                &format!("wall particle {k}"),
                &frame.wall_fields,
                k,
            );
        }
    }
    if response.clicked() {
        let at = response.interact_pointer_pos();
        let fluid = at.and_then(|at| nearest(cam, rect, frame, at, r));
        let wall = at
            .filter(|_| fluid.is_none())
            .and_then(|at| nearest_of(cam, rect, &frame.walls, at, r));
        st.view.picked = fluid.map(|i| i as u32);
        st.view.picked_wall = wall.map(|k| k as u32);
        st.asked.push(Asked::Wish);
    }
}

/// The hover's list at the pointer: a title, then each field's value at entry `k`.
fn hover_values(response: &egui::Response, title: &str, fields: &[(Field, Vec<f64>)], k: usize) {
    response.clone().on_hover_ui_at_pointer(|ui| {
        ui.label(title);
        for (field, v) in fields {
            ui.label(format!(
                "{}: {}",
                field_label(*field),
                format_value(*field, v[k])
            ));
        }
    });
}

/// A vertical colour bar at the right of the view with its ends and unit.
fn colour_bar(painter: &egui::Painter, rect: Rect, lo: f64, hi: f64, div: bool, c: Colouring) {
    let bar = Rect::from_min_size(
        pos2(rect.right() - 26.0, rect.top() + 40.0),
        vec2(14.0, (rect.height() - 80.0).max(40.0)),
    );
    let mut mesh = Mesh::default();
    let steps = 32;
    for k in 0..steps {
        let t = (k as f64 + 0.5) / steps as f64;
        let [r, g, b] = if div {
            diverging(2.0 * t - 1.0)
        } else {
            viridis(t)
        };
        let y1 = bar.bottom() - bar.height() * k as f32 / steps as f32;
        let y0 = bar.bottom() - bar.height() * (k + 1) as f32 / steps as f32;
        mesh.add_colored_rect(
            Rect::from_min_max(pos2(bar.left(), y0), pos2(bar.right(), y1)),
            Color32::from_rgb(r, g, b),
        );
    }
    painter.add(Shape::mesh(mesh));
    let text = |v: f64| {
        if c.by.info().scale == crate::fields::Scale::Log && !div {
            format!("1e{v:.1}")
        } else {
            format!("{v:.3e}")
        }
    };
    let font = egui::FontId::proportional(12.0);
    let white = Color32::from_gray(220);
    painter.text(
        bar.center_top() - vec2(0.0, 4.0),
        egui::Align2::RIGHT_BOTTOM,
        text(hi),
        font.clone(),
        white,
    );
    painter.text(
        bar.center_bottom() + vec2(0.0, 4.0),
        egui::Align2::RIGHT_TOP,
        text(lo),
        font.clone(),
        white,
    );
    let unit = if div {
        "difference".to_string()
    } else {
        format!("{} ({})", c.by.name(), c.unit())
    };
    painter.text(
        bar.left_center() - vec2(6.0, 0.0),
        egui::Align2::RIGHT_CENTER,
        unit,
        font,
        white,
    );
}
