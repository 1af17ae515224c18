//! The trade study as a recording: per case and metric, every point at (log₁₀ cost,
//! log₁₀ error) in its scheme's colour, labelled with its kernel, h/Δx and Δx, the Pareto
//! front as a line, and the markdown report as a document.

use crate::colour::{GREY, scheme_colour};
use crate::scheme::Scheme;
use crate::sink::rerun::{RerunError, Target, close, open, send_blueprint};
use crate::study::tradeoff::Family;
use crate::study::tradeoff::report::{Report, fmt_dx};
use rerun::blueprint::{ContainerLike, Grid, Spatial2DView, Tabs, TextDocumentView};
use rerun::{
    AsComponents, Color, LineStrips2D, Points2D, RecordingStream, TextDocument, Transform3D,
};

fn rgb(c: [u8; 3]) -> Color {
    Color::from_rgb(c[0], c[1], c[2])
}

/// Record the study (all static) to an open stream.
///
/// - `tradeoff/<case>/<metric>/<scheme>`: the points, x = log₁₀ cost, y = log₁₀ error
///   (the parent flips y so that errors grow upwards), labelled;
/// - `tradeoff/<case>/<metric>/front`: the Pareto front;
/// - `tradeoff/<case>/<metric>/axes`: the decades of both axes, labelled;
/// - `tradeoff/report`: the markdown report.
pub fn record_tradeoff(rec: &RecordingStream, report: &Report) -> Result<(), RerunError> {
    let err = |e: rerun::RecordingStreamError| RerunError::Stream(e.to_string());
    rec.log_static(
        "tradeoff/report",
        &TextDocument::from_markdown(report.markdown()),
    )
    .map_err(err)?;
    let dot = rerun::components::Radius::new_ui_points(4.0);
    let line = rerun::components::Radius::new_ui_points(1.0);
    let thin = rerun::components::Radius::new_ui_points(0.5);
    let mut views: Vec<(String, Vec<ContainerLike>)> = Vec::new();
    for family in Family::ALL {
        let rows: Vec<_> = report.base(family).collect();
        if rows.is_empty() {
            continue;
        }
        let mut tab = Vec::new();
        for metric in family.pareto_metrics() {
            let parent = format!("tradeoff/{}/{metric}", family.name());
            rec.log_static(parent.as_str(), &Transform3D::from_scale([1.0, -1.0, 1.0]))
                .map_err(err)?;
            let mut all = Vec::new();
            for scheme in Scheme::ALL.iter() {
                let pts: Vec<([f32; 2], String)> = rows
                    .iter()
                    .filter(|r| r.point.scheme == *scheme)
                    .filter_map(|r| {
                        let (c, e) = (r.pareto_cost()?, r.pareto_error(metric)?);
                        (c > 0.0 && e > 0.0).then(|| {
                            (
                                [c.log10() as f32, e.log10() as f32],
                                format!(
                                    "{} {} h={}Δx Δx={}: cost {c:.3e}, error {e:.3e}",
                                    scheme.name(),
                                    r.point.kernel.name(),
                                    r.point.h_factor,
                                    fmt_dx(r.point.spacing)
                                ),
                            )
                        })
                    })
                    .collect();
                if pts.is_empty() {
                    continue;
                }
                all.extend(pts.iter().map(|p| p.0));
                rec.log_static(
                    format!("{parent}/{}", scheme.name()),
                    &Points2D::new(pts.iter().map(|p| p.0))
                        .with_radii([dot])
                        .with_colors([rgb(scheme_colour(*scheme))])
                        .with_labels(pts.iter().map(|p| p.1.clone()))
                        .with_show_labels(false),
                )
                .map_err(err)?;
            }
            if let Some(f) = report.fronts.get(&format!("{}/{metric}", family.name())) {
                let strip: Vec<[f32; 2]> = f
                    .iter()
                    .filter(|p| p.error > 0.0)
                    .map(|p| [p.cost.log10() as f32, p.error.log10() as f32])
                    .collect();
                rec.log_static(
                    format!("{parent}/front"),
                    &LineStrips2D::new([strip])
                        .with_radii([line])
                        .with_colors([Color::from_rgb(0xff, 0xff, 0xff)])
                        .with_labels(["Pareto front"]),
                )
                .map_err(err)?;
            }
            if !all.is_empty() {
                let lo = |a: usize| {
                    all.iter()
                        .map(|p| p[a])
                        .fold(f32::INFINITY, f32::min)
                        .floor()
                };
                let hi = |a: usize| {
                    all.iter()
                        .map(|p| p[a])
                        .fold(f32::NEG_INFINITY, f32::max)
                        .ceil()
                };
                let (x0, x1, y0, y1) = (lo(0), hi(0), lo(1), hi(1));
                let mut ticks = Vec::new();
                let mut labels = Vec::new();
                // the corner carries both labels (two labels at one point overlap)
                ticks.push([x0, y0]);
                labels.push(format!("cost 1e{x0}, error 1e{y0}"));
                let mut d = x0 + 1.0;
                while d <= x1 {
                    ticks.push([d, y0]);
                    labels.push(format!("cost 1e{d}"));
                    d += 1.0;
                }
                let mut d = y0 + 1.0;
                while d <= y1 {
                    ticks.push([x0, d]);
                    labels.push(format!("error 1e{d}"));
                    d += 1.0;
                }
                rec.log_static(
                    format!("{parent}/axes"),
                    &[
                        &LineStrips2D::new([[[x0, y0], [x1, y0]], [[x0, y0], [x0, y1]]])
                            .with_radii([thin])
                            .with_colors([rgb(GREY)]) as &dyn AsComponents,
                        &Points2D::new(ticks)
                            .with_radii([thin])
                            .with_colors([rgb(GREY)])
                            .with_labels(labels)
                            .with_show_labels(true),
                    ],
                )
                .map_err(err)?;
            }
            tab.push(
                Spatial2DView::new(format!("{}: {metric} error against cost", family.name()))
                    .with_origin("/")
                    .with_contents([format!("+ {parent}/**")])
                    .into(),
            );
        }
        views.push((family.name().to_string(), tab));
    }
    let table: ContainerLike = TextDocumentView::new("report")
        .with_origin("/tradeoff/report")
        .into();
    let tabs = views
        .into_iter()
        .map(|(name, v)| Grid::new(v).with_grid_columns(2).with_name(name).into());
    send_blueprint(rec, Tabs::new(tabs.chain(std::iter::once(table))), None).map_err(err)
}

/// Record the study to `target` and close the stream so the file is complete.
pub fn save_tradeoff(report: &Report, target: &Target) -> Result<(), RerunError> {
    let rec = open(target, "tradeoff")?;
    let logged = record_tradeoff(&rec, report);
    let closed = close(&rec);
    logged.and(closed)
}
