//! [`RerunSink`]: a run as a rerun recording (see the module docs of
//! [`crate::sink::rerun`] for what it logs where).

use super::{
    APPLIED_ERROR, DOMAIN, ERRORS, PARTICLES, RerunError, SCHEME_ERROR, SIM_TIME_TIMELINE,
    STEP_TIMELINE, Target, WALLS, close, open, send_blueprint, y_up,
};
use crate::case::{LateReference, Line, LineValue, Plot};
use crate::colour::{Colouring, GREY, REFERENCE, VIRIDIS};
use crate::fields::{FIELDS, Field, FieldSet, Scale};
use crate::frame::Frame;
use crate::sink::{Ending, Event, EventKind, RunInfo, Sink, SinkError};
use rerun::blueprint::{
    ContainerLike, Grid, Horizontal, Spatial2DView, Tabs, TextDocumentView, TextLogView,
    TimeSeriesView, Vertical,
};
use rerun::external::arrow::array::{ArrayRef, BooleanArray, Float64Array};
use rerun::{
    AnyValues, AsComponents, Boxes2D, Color, Points2D, RecordingStream, Scalars, SeriesLines,
    SeriesPoints, TextDocument, TextLog, TimeColumn,
};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

/// A [`Sink`] that records a run with rerun.
pub struct RerunSink {
    rec: RecordingStream,
    colouring: Colouring,
    /// The fields recorded besides the colour field ([`FieldSet::RECORDED`] unless more
    /// were asked for).
    fields: FieldSet,
    radius: f32,
    plots: Vec<Plot>,
    /// Which run of the session (the lines of later runs get a suffix of their own).
    run: u32,
    last: Option<(u64, f64, Instant)>,
    frames: u64,
    save: Option<PathBuf>,
    closed: bool,
}

fn stream_error(e: impl std::fmt::Display) -> SinkError {
    RerunError::Stream(e.to_string()).into()
}

fn rgb(c: [u8; 3]) -> Color {
    Color::from_rgb(c[0], c[1], c[2])
}

/// Per-point components of fields by their names (flags as booleans), for a click on a
/// point to show.
fn components(fields: &[(Field, Vec<f64>)]) -> AnyValues {
    let mut extras = AnyValues::default();
    for (field, v) in fields {
        let array: ArrayRef = match field.info().scale {
            Scale::Flag => Arc::new(BooleanArray::from(
                v.iter().map(|&x| x != 0.0).collect::<Vec<_>>(),
            )),
            // straight into Arrow's buffer: no copy of the field on the way (at 200,000
            // particles each copy is 1.6 MB more at the frame's peak)
            _ => Arc::new(Float64Array::from_iter_values(v.iter().copied())),
        };
        extras = extras.with_component_from_data(field.name(), array);
    }
    extras
}

impl RerunSink {
    /// Open a recording to `target` (see [`open`]) named `name`.
    pub fn new(target: &Target, name: &str, colouring: Colouring) -> Result<Self, RerunError> {
        let mut s = Self::from_stream(open(target, name)?, colouring);
        s.save = target.save.clone();
        Ok(s)
    }

    /// A sink on a stream the caller opened (e.g. a memory sink in a test). The caller
    /// should switch off the `log_time` timeline if it wants reproducible data.
    pub fn from_stream(rec: RecordingStream, colouring: Colouring) -> Self {
        RerunSink {
            rec,
            colouring,
            fields: FieldSet::RECORDED,
            radius: 0.0,
            plots: Vec::new(),
            run: 1,
            last: None,
            frames: 0,
            save: None,
            closed: false,
        }
    }

    /// Record these fields too (the applied operators' errors: `--applied-errors`).
    pub fn with_fields(mut self, fields: FieldSet) -> Self {
        self.fields = self.fields.union(fields);
        self
    }

    /// Are the scheme's first-order error and the applied pressure operator's recorded
    /// (then two views show them side by side, [`SCHEME_ERROR`] and [`APPLIED_ERROR`])?
    fn errors_side_by_side(&self) -> bool {
        let f = self.fields();
        f.contains(Field::FirstError) && f.contains(Field::PressureGradientError)
    }

    /// The particles coloured by the scheme's first-order error and by the applied
    /// pressure operator's, on one logarithmic map (its ends at `plots/error_range`).
    fn log_errors(&self, f: &Frame) -> Result<(), SinkError> {
        let (Some(scheme), Some(applied)) = (
            f.field(Field::FirstError),
            f.field(Field::PressureGradientError),
        ) else {
            return Ok(());
        };
        let map = Colouring {
            by: Field::FirstError,
            range: None,
        };
        let ends = map.ends(&map.mapped(&[scheme, applied].concat()));
        let xy: Vec<[f32; 2]> = f
            .position
            .iter()
            .map(|p| [p.x as f32, p.y as f32])
            .collect();
        for (entity, v) in [(SCHEME_ERROR, scheme), (APPLIED_ERROR, applied)] {
            let points = Points2D::new(xy.iter().copied())
                .with_radii([self.radius])
                .with_colors(map.colours_on(v, ends).into_iter().map(rgb));
            self.rec.log(entity, &points).map_err(stream_error)?;
        }
        if let Some((lo, hi)) = ends {
            self.scalar("plots/error_range/min", lo)?;
            self.scalar("plots/error_range/max", hi)?;
        }
        Ok(())
    }

    /// The underlying stream.
    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    /// Frames logged so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    fn set_time(&self, step: u64, time: f64) {
        self.rec.set_time_sequence(STEP_TIMELINE, step as i64);
        self.rec.set_duration_secs(SIM_TIME_TIMELINE, time);
    }

    fn scalar(&self, entity: &str, v: f64) -> Result<(), SinkError> {
        self.rec
            .log(entity, &Scalars::single(v))
            .map_err(stream_error)
    }

    fn line_style(&self, entity: &str, name: &str, colour: [u8; 3]) -> Result<(), SinkError> {
        self.rec
            .log_static(
                entity,
                &SeriesLines::new()
                    .with_names([name])
                    .with_colors([rgb(colour)]),
            )
            .map_err(stream_error)
    }

    /// The entity of a plot's line; a later run's simulated lines get `_run{n}`.
    fn entity(&self, plot: &Plot, line: &Line) -> String {
        if self.run > 1 && !line.reference {
            format!("plots/{}/{}_run{}", plot.id, line.id, self.run)
        } else {
            format!("plots/{}/{}", plot.id, line.id)
        }
    }

    /// Reference points: static, drawn as markers on the simulated time axis.
    fn reference_points(
        &self,
        entity: &str,
        name: &str,
        points: &[(f64, f64)],
    ) -> Result<(), SinkError> {
        self.rec
            .log_static(
                entity,
                &SeriesPoints::new()
                    .with_names([name])
                    .with_colors([rgb(REFERENCE)])
                    .with_markers([rerun::components::MarkerShape::Circle])
                    .with_marker_sizes([3.0]),
            )
            .map_err(stream_error)?;
        let (t, v): (Vec<f64>, Vec<f64>) = points.iter().copied().unzip();
        let columns = Scalars::new(v)
            .columns_of_unit_batches()
            .map_err(stream_error)?;
        self.rec
            .send_columns(
                entity,
                [TimeColumn::new_duration_secs(SIM_TIME_TIMELINE, t)],
                columns,
            )
            .map_err(stream_error)
    }

    /// Style the plots' lines and log their static references.
    fn style_plots(&self) -> Result<(), SinkError> {
        for plot in &self.plots {
            for (k, line) in plot.lines.iter().enumerate() {
                let entity = self.entity(plot, line);
                let label = if self.run > 1 && !line.reference {
                    format!("{} (run {})", line.label, self.run)
                } else {
                    line.label.clone()
                };
                match &line.value {
                    LineValue::Points(p) => self.reference_points(&entity, &line.label, p)?,
                    LineValue::Constant(_) => self.line_style(&entity, &line.label, REFERENCE)?,
                    LineValue::Metric { .. } => {
                        let colour = VIRIDIS[(3 + 3 * k + 2 * (self.run as usize - 1)) % 9];
                        self.line_style(&entity, &label, colour)?
                    }
                }
            }
        }
        Ok(())
    }

    fn info(&self, run: &RunInfo) -> String {
        let s = &run.settings;
        let c = self.colouring;
        let range = match c.range {
            Some((lo, hi)) => format!("fixed [{lo}, {hi}]"),
            None => "each frame's min..max (see plots/colour_range)".into(),
        };
        format!(
            "# {name}\n\n{desc}\n\n\
             | | |\n|---|---|\n\
             | scheme | {scheme} (split {split}) |\n\
             | kernel | {kernel} |\n\
             | spacing Δx | {dx} m |\n\
             | smoothing length h | {h:.4e} m ({hf} Δx) |\n\
             | sound speed c0 | {c0:.4e} m/s |\n\
             | physics terms | {terms} |\n\
             | fluid / wall particles | {nf} / {nw} |\n\
             | end time | {end} s, frames every {every} s |\n\
             | time integration | {integrator}, acoustic CFL {cfl} |\n\
             | vector lanes | {backend} |\n\
             | colour | {by} ({unit}) through viridis, range {range}; grey = not finite |\n\n\
             Timelines: `step` (steps taken), `sim_time` (simulated s). Click a particle in \
             `fluid/particles` for its {fields}. Live changes of scheme, kernel or any setting \
             are in `events`.\n",
            name = run.name,
            desc = run.description,
            scheme = s.scheme,
            split = if s.split { "on" } else { "off" },
            kernel = s.kernel,
            dx = s.spacing,
            h = run.h,
            hf = s.h_factor,
            c0 = run.c0,
            terms = run.terms.join(", "),
            nf = run.fluid_particles,
            nw = run.walls.len(),
            end = s.end,
            every = s.frame_interval,
            integrator = s.integrator,
            cfl = s.cfl,
            backend = s.backend(),
            by = c.by.name(),
            unit = c.unit(),
            fields = FIELDS.iter().map(|f| f.name).collect::<Vec<_>>().join(", "),
        )
    }

    /// The layout: the particles large on the left with the events and the info below,
    /// the time series in a grid on the right (each simulated curve with its reference).
    fn blueprint(&self) -> Horizontal {
        let series = |name: &str, origin: &str| -> ContainerLike {
            TimeSeriesView::new(name).with_origin(origin).into()
        };
        let mut plots: Vec<ContainerLike> = self
            .plots
            .iter()
            .map(|p| series(&p.title, &format!("/plots/{}", p.id)))
            .collect();
        plots.push(series("steps per second", "/plots/steps_per_second"));
        plots.push(series(
            &format!("colour range: {}", self.colouring.by.name()),
            "/plots/colour_range",
        ));
        let fluid = Spatial2DView::new(format!("fluid, coloured by {}", self.colouring.by.name()))
            .with_origin("/")
            .with_contents(["+ /fluid/**"]);
        let text = Tabs::new([
            TextLogView::new("events").with_origin("/events").into(),
            TextDocumentView::new("info").with_origin("/info").into(),
        ]);
        let mut left: Vec<ContainerLike> = vec![fluid.into()];
        let mut shares = vec![3.0];
        if self.errors_side_by_side() {
            // the scheme's consistency beside what the step applied, on one map
            let errors = |name: &str, entity: &str| -> ContainerLike {
                Spatial2DView::new(name)
                    .with_origin("/")
                    .with_contents([format!("+ /{entity}"), format!("+ /{ERRORS}/walls")])
                    .into()
            };
            left.push(
                Horizontal::new([
                    errors("the scheme's approximation: first_error", SCHEME_ERROR),
                    errors(
                        "the applied pressure gradient: pressure_gradient_error",
                        APPLIED_ERROR,
                    ),
                ])
                .into(),
            );
            shares.push(2.0);
            plots.push(series(
                "colour range of the two error views (log10)",
                "/plots/error_range",
            ));
        }
        left.push(text.into());
        shares.push(1.0);
        Horizontal::new([
            Vertical::new(left).with_row_shares(shares).into(),
            Grid::new(plots).with_grid_columns(2).into(),
        ])
        .with_column_shares([3.0, 2.0])
    }

    fn log_particles(&self, f: &Frame) -> Result<(), SinkError> {
        let c = self.colouring;
        let values = f.field(c.by).unwrap_or_default();
        // one map for the fluid and the walls that have the colour field's values
        let (colours, ends) = match f.wall_field(c.by) {
            Some(w) => {
                let ends = c.ends(&c.mapped(&[values, w].concat()));
                (c.colours_on(values, ends), ends)
            }
            None => c.colours(values),
        };
        let points = Points2D::new(f.position.iter().map(|p| [p.x as f32, p.y as f32]))
            .with_radii([self.radius])
            .with_colors(colours.into_iter().map(rgb));
        self.rec
            .log(
                PARTICLES,
                &[&points as &dyn AsComponents, &components(&f.fields)],
            )
            .map_err(stream_error)?;
        if !f.wall_fields.is_empty() {
            // the walls' own values at this frame, their positions static (see `begin`);
            // coloured on the fluid's map when the colour field has wall values
            let mut walls = Points2D::update_fields();
            if let Some(v) = f.wall_field(c.by) {
                walls = walls.with_colors(c.colours_on(v, ends).into_iter().map(rgb));
            }
            self.rec
                .log(
                    WALLS,
                    &[&walls as &dyn AsComponents, &components(&f.wall_fields)],
                )
                .map_err(stream_error)?;
        }
        if let Some((lo, hi)) = ends {
            self.scalar("plots/colour_range/min", lo)?;
            self.scalar("plots/colour_range/max", hi)?;
        }
        Ok(())
    }

    /// Every plot's simulated and constant lines at this frame.
    fn log_plots(&self, f: &Frame) -> Result<(), SinkError> {
        for plot in &self.plots {
            for line in &plot.lines {
                let v = match &line.value {
                    LineValue::Metric { name, scale } => f.metrics.get(name).map(|v| v * scale),
                    LineValue::Constant(v) => Some(*v),
                    LineValue::Points(_) => None,
                };
                if let Some(v) = v {
                    self.scalar(&self.entity(plot, line), v)?;
                }
            }
        }
        Ok(())
    }
}

impl Sink for RerunSink {
    fn fields(&self) -> FieldSet {
        self.fields.with(self.colouring.by)
    }

    fn begin(&mut self, run: &RunInfo) -> Result<(), SinkError> {
        self.radius = (0.5 * run.settings.spacing) as f32;
        self.plots = run.plots.clone();
        self.run = run.run;
        self.rec
            .log_static("info", &TextDocument::from_markdown(self.info(run)))
            .map_err(stream_error)?;
        if !run.walls.is_empty() && self.errors_side_by_side() {
            // the error views' walls: grey, whatever colours the fluid view's
            let walls = Points2D::new(run.walls.iter().map(|p| [p.x as f32, p.y as f32]))
                .with_radii([self.radius])
                .with_colors([rgb(GREY)]);
            self.rec
                .log_static(format!("{ERRORS}/walls"), &walls)
                .map_err(stream_error)?;
        }
        if !run.walls.is_empty() {
            let walls = Points2D::new(run.walls.iter().map(|p| [p.x as f32, p.y as f32]))
                .with_radii([self.radius]);
            // grey for good, unless the colour field has wall values: then each frame
            // colours them (a static colour would hide the frames')
            let walls = if self.colouring.by.info().wall.is_some() {
                walls
            } else {
                walls.with_colors([rgb(GREY)])
            };
            self.rec.log_static(WALLS, &walls).map_err(stream_error)?;
        }
        if let Some([lo, hi]) = run.domain {
            // the periodic box's sides, where the particles leave and come back
            let centre = (lo + hi) * 0.5;
            let size = hi - lo;
            self.rec
                .log_static(
                    DOMAIN,
                    &Boxes2D::from_centers_and_sizes(
                        [[centre.x as f32, centre.y as f32]],
                        [[size.x as f32, size.y as f32]],
                    )
                    .with_colors([rgb(GREY)]),
                )
                .map_err(stream_error)?;
        }
        self.style_plots()?;
        self.line_style(
            "plots/steps_per_second",
            "steps per wall second",
            VIRIDIS[2],
        )?;
        let (unit, by) = (self.colouring.unit(), self.colouring.by.name());
        self.line_style(
            "plots/colour_range/min",
            &format!("{by} at colour 0 ({unit})"),
            VIRIDIS[0],
        )?;
        self.line_style(
            "plots/colour_range/max",
            &format!("{by} at colour 1 ({unit})"),
            VIRIDIS[8],
        )?;
        self.rec
            .log_static("fluid", &y_up())
            .map_err(stream_error)?;
        if self.errors_side_by_side() {
            self.rec.log_static(ERRORS, &y_up()).map_err(stream_error)?;
            self.line_style(
                "plots/error_range/min",
                "error at colour 0 (log10)",
                VIRIDIS[0],
            )?;
            self.line_style(
                "plots/error_range/max",
                "error at colour 1 (log10)",
                VIRIDIS[8],
            )?;
        }
        send_blueprint(&self.rec, self.blueprint(), Some(SIM_TIME_TIMELINE)).map_err(stream_error)
    }

    fn frame(&mut self, f: &Frame) -> Result<(), SinkError> {
        self.set_time(f.step, f.time);
        self.log_particles(f)?;
        self.log_errors(f)?;
        self.log_plots(f)?;
        let now = Instant::now();
        if let Some((step, _, then)) = self.last {
            let wall = now.duration_since(then).as_secs_f64();
            if f.step > step && wall > 0.0 {
                self.scalar("plots/steps_per_second", (f.step - step) as f64 / wall)?;
            }
        }
        self.last = Some((f.step, f.time, now));
        self.frames += 1;
        Ok(())
    }

    fn event(&mut self, e: &Event) -> Result<(), SinkError> {
        self.set_time(e.step, e.time);
        let level = match e.kind {
            EventKind::Divergence => rerun::TextLogLevel::ERROR,
            EventKind::Refused => rerun::TextLogLevel::WARN,
            _ => rerun::TextLogLevel::INFO,
        };
        self.rec
            .log(
                super::EVENTS,
                &TextLog::new(e.text.as_str()).with_level(level),
            )
            .map_err(stream_error)?;
        if let EventKind::Reset(info) = &e.kind {
            self.run = info.run;
            self.last = None;
            self.style_plots()?;
        }
        Ok(())
    }

    fn reference(&mut self, r: &LateReference) -> Result<(), SinkError> {
        let Some(plot) = self.plots.iter().find(|p| p.id == r.plot) else {
            return Ok(());
        };
        let entity = self.entity(plot, &r.line);
        if let LineValue::Points(p) = &r.line.value {
            self.reference_points(&entity, &r.line.label, p)?;
        }
        Ok(())
    }

    fn finish(&mut self, ending: &Ending) -> Result<(), SinkError> {
        if self.closed {
            return Ok(());
        }
        if let Some((step, time, _)) = self.last {
            self.set_time(step, time);
        }
        let (text, level) = match ending {
            Ending::Completed => ("run completed".to_string(), rerun::TextLogLevel::INFO),
            Ending::Interrupted => ("run interrupted".to_string(), rerun::TextLogLevel::WARN),
            Ending::Diverged(d) => (format!("run ended: {d}"), rerun::TextLogLevel::ERROR),
        };
        let logged = self
            .rec
            .log(super::EVENTS, &TextLog::new(text).with_level(level))
            .map_err(stream_error);
        self.closed = true;
        let closed = close(&self.rec).map_err(SinkError::from);
        logged.and(closed)
    }

    fn note(&self) -> Option<String> {
        let path = self.save.as_ref()?;
        let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        Some(format!(
            "wrote {} ({} frames, {:.1} kB per frame; view with: rerun {})",
            path.display(),
            self.frames,
            bytes as f64 / 1e3 / self.frames.max(1) as f64,
            path.display()
        ))
    }
}

impl Drop for RerunSink {
    fn drop(&mut self) {
        if !self.closed {
            let _ = close(&self.rec);
        }
    }
}
