//! From rows to results: the tables (markdown, CSV, JSON), the measured convergence
//! orders, the Pareto fronts and figures, the per-term costs and what switching an
//! optional term off saves and costs.

use super::{Family, Mode, Row, Variant};
use crate::plot::{Figure, PALETTE, Panel, Series, Style};
use crate::scheme::Scheme;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A measured convergence order: the least-squares slope of ln(error) against ln(Δx) at
/// fixed h/Δx (`against = "spacing"`), along the case's sequence with h/Δx growing as Δx
/// shrinks (`"spacing_growing_h"`, [`super::Grid::growing`]), or against ln(h/Δx) at
/// fixed Δx (`"h_factor"`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Order {
    /// Case.
    pub family: Family,
    /// Scheme.
    pub scheme: Scheme,
    /// Kernel.
    pub kernel: crate::kernel::Kernel,
    /// `spacing` or `h_factor`.
    pub against: &'static str,
    /// The fixed h/Δx (against spacing), γ of the growing sequence, or Δx (against h/Δx).
    pub fixed: f64,
    /// The metric.
    pub metric: String,
    /// The slope.
    pub order: f64,
    /// Points in the fit.
    pub points: usize,
    /// Against Δx: the slopes between successive resolutions, coarsest first (where an
    /// order falls to ~0 the error has reached a floor: a plateau).
    pub local: Vec<f64>,
}

/// The slopes between successive points of (ln x, ln y), in the order given.
fn local_slopes(pts: &[(f64, f64)]) -> Vec<f64> {
    pts.windows(2)
        .map(|w| (w[1].1 - w[0].1) / (w[1].0 - w[0].0))
        .collect()
}

/// One row of a case's table of orders ([`Report::order_rows`]).
#[derive(Clone, Debug, PartialEq)]
pub struct OrderRow {
    /// Scheme.
    pub scheme: Scheme,
    /// Kernel.
    pub kernel: crate::kernel::Kernel,
    /// The fixed h/Δx.
    pub h_factor: f64,
    /// The order of each of [`Family::metrics`], in that order.
    pub orders: Vec<Option<f64>>,
}

/// One point of a Pareto front: no other point of its case is both cheaper and more
/// accurate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrontPoint {
    /// Point number.
    pub id: usize,
    /// Cost ([`Family::cost_label`]).
    pub cost: f64,
    /// Error.
    pub error: f64,
}

/// The study's results.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// Mode.
    pub mode: Mode,
    /// Every row, by point number.
    pub rows: Vec<Row>,
    /// Convergence orders.
    pub orders: Vec<Order>,
    /// Pareto fronts per case and metric (`family/metric`), cheapest first.
    pub fronts: BTreeMap<String, Vec<FrontPoint>>,
}

/// Least-squares slope of y against x; None with fewer than two distinct x.
pub fn slope(pts: &[(f64, f64)]) -> Option<f64> {
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return None;
    }
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// The non-dominated (cost, error) points, cheapest first: each is more accurate than
/// every cheaper one.
pub fn front(points: &[(usize, f64, f64)]) -> Vec<FrontPoint> {
    let mut p: Vec<&(usize, f64, f64)> = points
        .iter()
        .filter(|p| p.1.is_finite() && p.2.is_finite() && p.1 > 0.0 && p.2 >= 0.0)
        .collect();
    p.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.2.total_cmp(&b.2)));
    let mut out: Vec<FrontPoint> = Vec::new();
    for &&(id, cost, error) in &p {
        if out.last().is_none_or(|l| error < l.error) {
            out.push(FrontPoint { id, cost, error });
        }
    }
    out
}

/// Δx as a table shows it: four significant digits, trailing zeros dropped (1/30 mm is
/// 0.00003333, not its seventeen digits; the CSV and JSON keep every digit).
pub fn fmt_dx(v: f64) -> String {
    if v <= 0.0 || !v.is_finite() {
        return v.to_string();
    }
    let decimals = (3 - v.log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn fmt_e(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else {
        format!("{v:.2e}")
    }
}

fn fmt_s(v: f64) -> String {
    if v >= 100.0 {
        format!("{v:.0}")
    } else if v >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.2e}")
    }
}

impl Report {
    /// The results of these rows (of one mode).
    pub fn new(mut rows: Vec<Row>) -> Report {
        rows.sort_by_key(|r| r.point.id);
        let mode = rows.first().map(|r| r.mode).unwrap_or(Mode::Full);
        let mut r = Report {
            mode,
            rows,
            orders: vec![],
            fronts: BTreeMap::new(),
        };
        r.orders = r.compute_orders();
        for family in Family::ALL {
            for metric in family.pareto_metrics() {
                let pts: Vec<(usize, f64, f64)> = r
                    .base(family)
                    .filter_map(|row| {
                        Some((row.point.id, row.pareto_cost()?, row.pareto_error(metric)?))
                    })
                    .collect();
                if !pts.is_empty() {
                    r.fronts
                        .insert(format!("{}/{metric}", family.name()), front(&pts));
                }
            }
        }
        r
    }

    /// The rows of a case with its own physics.
    pub fn base(&self, family: Family) -> impl Iterator<Item = &Row> {
        self.rows
            .iter()
            .filter(move |r| r.point.family == family && r.point.variant == Variant::Base)
    }

    fn row(&self, id: usize) -> Option<&Row> {
        self.rows.iter().find(|r| r.point.id == id)
    }

    fn compute_orders(&self) -> Vec<Order> {
        let mut out = Vec::new();
        for family in Family::ALL {
            let rows: Vec<&Row> = self.base(family).filter(|r| r.status == "ok").collect();
            let mut combos: Vec<(Scheme, crate::kernel::Kernel)> = Vec::new();
            for r in &rows {
                if !combos.contains(&(r.point.scheme, r.point.kernel)) {
                    combos.push((r.point.scheme, r.point.kernel));
                }
            }
            for (scheme, kernel) in combos {
                let mine: Vec<&&Row> = rows
                    .iter()
                    .filter(|r| r.point.scheme == scheme && r.point.kernel == kernel)
                    .collect();
                let hs: BTreeSet<u64> = mine.iter().map(|r| r.point.h_factor.to_bits()).collect();
                let levels: BTreeSet<usize> = mine.iter().map(|r| r.point.level).collect();
                for (metric, _) in family.metrics() {
                    // an order against Δx from fewer than three resolutions (the others
                    // diverged) is not an order: two points always lie on a line
                    let fit = |pts: Vec<(f64, f64)>, least: usize| {
                        let mut pts: Vec<(f64, f64)> = pts
                            .into_iter()
                            .filter(|p| p.1 > 0.0 && p.1.is_finite())
                            .map(|(x, y)| (x.ln(), y.ln()))
                            .collect();
                        if pts.len() < least {
                            return None;
                        }
                        // coarsest first
                        pts.sort_by(|a, b| b.0.total_cmp(&a.0));
                        slope(&pts).map(|s| (s, pts.len(), local_slopes(&pts)))
                    };
                    for &hb in &hs {
                        let pts = mine
                            .iter()
                            .filter(|r| r.point.h_factor.to_bits() == hb)
                            .filter_map(|r| Some((r.point.spacing, *r.errors.get(*metric)?)))
                            .collect();
                        if let Some((order, points, local)) = fit(pts, 3) {
                            out.push(Order {
                                family,
                                scheme,
                                kernel,
                                against: "spacing",
                                fixed: f64::from_bits(hb),
                                metric: metric.to_string(),
                                order,
                                points,
                                local,
                            });
                        }
                    }
                    // along the sequence with h/Δx growing as Δx shrinks
                    let g = super::grid(family, self.mode);
                    if let Some(gamma) = g.growing {
                        let pts = mine
                            .iter()
                            .filter(|r| Some(r.point.h_factor) == g.growing_h(r.point.level))
                            .filter_map(|r| Some((r.point.spacing, *r.errors.get(*metric)?)))
                            .collect();
                        if let Some((order, points, local)) = fit(pts, 3) {
                            out.push(Order {
                                family,
                                scheme,
                                kernel,
                                against: "spacing_growing_h",
                                fixed: gamma,
                                metric: metric.to_string(),
                                order,
                                points,
                                local,
                            });
                        }
                    }
                    // against h/Δx at the finest level
                    if let Some(&finest) = levels.iter().max() {
                        let at: Vec<&&&Row> =
                            mine.iter().filter(|r| r.point.level == finest).collect();
                        let pts = at
                            .iter()
                            .filter_map(|r| Some((r.point.h_factor, *r.errors.get(*metric)?)))
                            .collect();
                        if let (Some((order, points, _)), Some(r0)) = (fit(pts, 2), at.first()) {
                            out.push(Order {
                                family,
                                scheme,
                                kernel,
                                against: "h_factor",
                                fixed: r0.point.spacing,
                                metric: metric.to_string(),
                                order,
                                points,
                                local: Vec::new(),
                            });
                        }
                    }
                }
            }
        }
        out
    }

    /// The orders against Δx of a case as a table: one row per (scheme, kernel, h/Δx) in
    /// the study's order, with the order of each of the case's metrics (None: fewer than
    /// three resolutions completed).
    pub fn order_rows(&self, family: Family) -> Vec<OrderRow> {
        let mut rows: Vec<OrderRow> = Vec::new();
        for o in self
            .orders
            .iter()
            .filter(|o| o.family == family && o.against == "spacing")
        {
            let k = family
                .metrics()
                .iter()
                .position(|m| m.0 == o.metric)
                .expect("an order of one of the case's metrics");
            let row = match rows.iter_mut().find(|r| {
                (r.scheme, r.kernel, r.h_factor.to_bits())
                    == (o.scheme, o.kernel, o.fixed.to_bits())
            }) {
                Some(r) => r,
                None => {
                    rows.push(OrderRow {
                        scheme: o.scheme,
                        kernel: o.kernel,
                        h_factor: o.fixed,
                        orders: vec![None; family.metrics().len()],
                    });
                    rows.last_mut().expect("just pushed")
                }
            };
            row.orders[k] = Some(o.order);
        }
        rows
    }

    /// The metric columns present in the rows, in the cases' order.
    fn metric_columns(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        for f in Family::ALL {
            for (m, _) in f.metrics() {
                if !v.contains(m) {
                    v.push(*m);
                }
            }
        }
        v
    }

    fn term_columns(&self) -> Vec<String> {
        let set: BTreeSet<&String> = self
            .rows
            .iter()
            .flat_map(|r| r.cost.term_seconds.keys())
            .collect();
        set.into_iter().cloned().collect()
    }

    /// One line per point: its settings, status, cost, errors and seconds per term.
    pub fn csv(&self) -> String {
        let metrics = self.metric_columns();
        let terms = self.term_columns();
        let mut s = String::from(
            "id,case,scheme,kernel,level,spacing,h_factor,variant,status,particles,steps,\
             simulated_seconds,wall_seconds,seconds_per_step,seconds_per_simulated_second,\
             particle_steps_per_second,peak_memory_bytes,threads,fallbacks",
        );
        for m in &metrics {
            let _ = write!(s, ",{m}");
        }
        for t in &terms {
            let _ = write!(s, ",term_seconds:{t}");
        }
        s.push('\n');
        let opt = |v: Option<f64>| v.map(|v| format!("{v:e}")).unwrap_or_default();
        for r in &self.rows {
            let p = &r.point;
            let c = &r.cost;
            let _ = write!(
                s,
                "{},{},{},{},{},{:e},{},{},{},{},{},{:e},{:e},{:e},{},{:e},{},{},{}",
                p.id,
                p.family.name(),
                p.scheme.name(),
                p.kernel.name(),
                p.level,
                p.spacing,
                p.h_factor,
                p.variant.name(),
                r.status,
                r.particles,
                r.steps,
                r.simulated_seconds,
                c.wall_seconds,
                c.seconds_per_step,
                opt(c.seconds_per_simulated_second),
                c.particle_steps_per_second,
                c.peak_memory_bytes
                    .map(|b| b.to_string())
                    .unwrap_or_default(),
                c.threads,
                r.fallbacks.map(|f| f.to_string()).unwrap_or_default(),
            );
            for m in &metrics {
                let _ = write!(s, ",{}", opt(r.errors.get(*m).copied()));
            }
            for t in &terms {
                let _ = write!(s, ",{}", opt(c.term_seconds.get(t).copied()));
            }
            s.push('\n');
        }
        s
    }

    /// The results as JSON: the rows, the orders and the fronts.
    pub fn json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a report serialises")
    }

    fn label(r: &Row) -> String {
        let p = &r.point;
        format!(
            "{} {} h={}Δx Δx={}",
            p.scheme.name(),
            p.kernel.name(),
            p.h_factor,
            fmt_dx(p.spacing)
        )
    }

    /// The Pareto figure of a case: per metric, error against cost, one colour per
    /// scheme, the front as a dashed line.
    pub fn pareto_figure(&self, family: Family) -> Option<Figure> {
        let rows: Vec<&Row> = self.base(family).collect();
        if rows.is_empty() {
            return None;
        }
        let mut panels = Vec::new();
        for metric in family.pareto_metrics() {
            let mut series = Vec::new();
            for (k, scheme) in Scheme::ALL.iter().enumerate() {
                let (x, y): (Vec<f64>, Vec<f64>) = rows
                    .iter()
                    .filter(|r| r.point.scheme == *scheme)
                    .filter_map(|r| Some((r.pareto_cost()?, r.pareto_error(metric)?)))
                    .unzip();
                if !x.is_empty() {
                    series.push(Series {
                        label: scheme.name().into(),
                        x,
                        y,
                        colour: PALETTE[k].into(),
                        style: Style::Markers,
                    });
                }
            }
            if let Some(f) = self.fronts.get(&format!("{}/{metric}", family.name())) {
                series.push(Series {
                    label: "Pareto front".into(),
                    x: f.iter().map(|p| p.cost).collect(),
                    y: f.iter().map(|p| p.error).collect(),
                    colour: "#000000".into(),
                    style: Style::Dashed,
                });
            }
            panels.push(Panel {
                title: format!("{}: {metric} error", family.name()),
                x_label: family.cost_label().into(),
                y_label: format!("{metric} error"),
                series,
                log_x: true,
                log_y: true,
            });
        }
        Some(Figure {
            title: format!(
                "{} — error against cost, every scheme × kernel × Δx × h/Δx ({} study)",
                family.name(),
                self.mode.name()
            ),
            panels,
        })
    }

    /// The markdown report.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let n_ok = self.rows.iter().filter(|r| r.status == "ok").count();
        let _ = writeln!(
            s,
            "# Speed–accuracy trade study ({} mode)\n\n{} points ({} ok, {} diverged, {} refused). \
             Costs are on one core per point (points run side by side); errors are \
             deterministic. Reproduce: `sphlab tradeoff{}`.\n",
            self.mode.name(),
            self.rows.len(),
            n_ok,
            self.rows.iter().filter(|r| r.status == "diverged").count(),
            self.rows.iter().filter(|r| r.status == "refused").count(),
            if self.mode == Mode::Quick {
                " --quick"
            } else {
                ""
            }
        );
        self.write_fronts(&mut s);
        self.write_orders(&mut s);
        self.write_vortex(&mut s);
        self.write_terms(&mut s);
        self.write_variants(&mut s);
        self.write_failures(&mut s);
        self.write_rows(&mut s);
        s
    }

    fn write_fronts(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "## Pareto fronts: the cheapest point for each level of error\n\n\
             Every point of a front is more accurate than every cheaper point of its case.\n"
        );
        for family in Family::ALL {
            for metric in family.pareto_metrics() {
                let Some(f) = self.fronts.get(&format!("{}/{metric}", family.name())) else {
                    continue;
                };
                let _ = writeln!(
                    s,
                    "### {} — {metric}\n\n| cost ({}) | error | scheme | kernel | h/Δx | Δx |\n|---|---|---|---|---|---|",
                    family.name(),
                    family.cost_label()
                );
                for p in f {
                    if let Some(r) = self.row(p.id) {
                        let _ = writeln!(
                            s,
                            "| {} | {} | {} | {} | {} | {} |",
                            fmt_s(p.cost),
                            fmt_e(p.error),
                            r.point.scheme,
                            r.point.kernel,
                            r.point.h_factor,
                            fmt_dx(r.point.spacing)
                        );
                    }
                }
                s.push('\n');
            }
        }
    }

    fn write_orders(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "## Convergence orders\n\nSlope of ln(error) against ln(Δx) at fixed h/Δx (an \
             order p means error ∝ Δx^p; ~0: a floor that does not fall with Δx; < 0: \
             growing), over every level where the error was measured (at least three; — where fewer runs \
             completed).\n"
        );
        for family in Family::ALL {
            let rows = self.order_rows(family);
            if rows.is_empty() {
                continue;
            }
            let metrics: Vec<&str> = family.metrics().iter().map(|m| m.0).collect();
            let _ = write!(s, "### {}\n\n| scheme | kernel | h/Δx |", family.name());
            for m in &metrics {
                let _ = write!(s, " {m} |");
            }
            let _ = write!(s, "\n|---|---|---|");
            for _ in &metrics {
                s.push_str("---|");
            }
            s.push('\n');
            for r in rows {
                let _ = write!(s, "| {} | {} | {} |", r.scheme, r.kernel, r.h_factor);
                for o in r.orders {
                    let _ = write!(
                        s,
                        " {} |",
                        o.map(|o| format!("{o:.2}")).unwrap_or_else(|| "—".into())
                    );
                }
                s.push('\n');
            }
            s.push('\n');
        }
        self.write_growing_orders(s);
        let _ = writeln!(
            s,
            "### Against h/Δx at the finest Δx\n\nSlope of ln(error) against ln(h/Δx) (> 0: a \
             wider support costs accuracy; < 0: it buys accuracy).\n\n| case | scheme | kernel | Δx | metric | order |\n|---|---|---|---|---|---|"
        );
        for o in self.orders.iter().filter(|o| o.against == "h_factor") {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {:.2} |",
                o.family.name(),
                o.scheme,
                o.kernel,
                fmt_dx(o.fixed),
                o.metric,
                o.order
            );
        }
        s.push('\n');
    }

    /// The orders along the growing-h/Δx sequences, beside each scheme's best order at a
    /// fixed h/Δx, with the slopes between successive resolutions: where a slope falls to
    /// ~0 the error has reached its floor (the plateau plain SPH is expected to reach at
    /// fixed h/Δx, Quinlan et al. 2006).
    fn write_growing_orders(&self, s: &mut String) {
        let growing: Vec<&Order> = self
            .orders
            .iter()
            .filter(|o| o.against == "spacing_growing_h")
            .collect();
        if growing.is_empty() {
            return;
        }
        let _ = writeln!(
            s,
            "### With h/Δx growing as Δx shrinks\n\nh/Δx = h0 (Δx0/Δx)^γ from h0 = 1.3 at the coarsest \
             level. The order along that sequence, the orders at fixed h/Δx, and the slopes \
             between successive resolutions (coarsest first) of the growing sequence and of \
             the fixed h/Δx = 1.3 one: a slope near 0 is a plateau.\n\n| case | scheme | kernel | metric | γ | order, growing | order at h/Δx = 1.3 | 1.6 | slopes, growing | slopes, 1.3 |\n|---|---|---|---|---|---|---|---|---|---|"
        );
        let fmt = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.2}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        for o in growing {
            let fixed = |h: f64| {
                self.orders.iter().find(|f| {
                    f.against == "spacing"
                        && f.family == o.family
                        && f.scheme == o.scheme
                        && f.kernel == o.kernel
                        && f.metric == o.metric
                        && f.fixed == h
                })
            };
            let order = |h: f64| fixed(h).map_or("—".into(), |f| format!("{:.2}", f.order));
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {:.2} | {:.2} | {} | {} | {} | {} |",
                o.family.name(),
                o.scheme,
                o.kernel,
                o.metric,
                o.fixed,
                o.order,
                order(1.3),
                order(1.6),
                fmt(&o.local),
                fixed(1.3).map_or("—".into(), |f| fmt(&f.local)),
            );
        }
        s.push('\n');
    }

    /// The vortex per scheme and kernel: the L1 speed error at 100² (at the study's end
    /// time) for every h/Δx run there, the order of the speed error from 50² on at each
    /// fixed h/Δx and along the growing one (a least-squares slope over the levels run;
    /// "diverged" where the run at 100² did not end), regular lattice and jittered.
    fn write_vortex(&self, s: &mut String) {
        let families = [Family::TaylorGreen, Family::TaylorGreenJittered];
        if !self.rows.iter().any(|r| families.contains(&r.point.family)) {
            return;
        }
        let _ = writeln!(
            s,
            "## The Taylor–Green vortex at 100²

The L1 speed error over the mean exact speed at \
             100² (the study's end time: 1 s, quick 0.5 s), and the order of that error from 50² \
             on (— with fewer than two of those levels completed).\n\n| lattice | scheme | kernel | h/Δx | speed error at 100² | order from 50² |\n|---|---|---|---|---|---|"
        );
        for family in families {
            let g = super::grid(family, self.mode);
            let Some(level) = g
                .spacings
                .iter()
                .position(|dx| (dx * 100.0 - 1.0).abs() < 1e-9)
            else {
                continue;
            };
            let base: Vec<&Row> = self.base(family).collect();
            let mut keys: Vec<(Scheme, crate::kernel::Kernel, u64)> = Vec::new();
            for r in base.iter().filter(|r| r.point.level == level) {
                let k = (r.point.scheme, r.point.kernel, r.point.h_factor.to_bits());
                if !keys.contains(&k) {
                    keys.push(k);
                }
            }
            for (scheme, kernel, hb) in keys {
                let h = f64::from_bits(hb);
                let growing = g.growing_h(level) == Some(h) && !g.h_factors.contains(&h);
                // the points of this h/Δx's sequence from 50² (level 1) on
                let seq: Vec<(f64, f64)> = base
                    .iter()
                    .filter(|r| r.point.scheme == scheme && r.point.kernel == kernel)
                    .filter(|r| r.point.level >= 1)
                    .filter(|r| {
                        if growing {
                            g.growing_h(r.point.level) == Some(r.point.h_factor)
                        } else {
                            r.point.h_factor == h
                        }
                    })
                    .filter_map(|r| Some((r.point.spacing, *r.errors.get("speed")?)))
                    .filter(|p| p.1 > 0.0)
                    .map(|(x, y)| (x.ln(), y.ln()))
                    .collect();
                let at = base.iter().find(|r| {
                    r.point.level == level
                        && r.point.scheme == scheme
                        && r.point.kernel == kernel
                        && r.point.h_factor == h
                });
                let error = at.and_then(|r| r.errors.get("speed")).map_or_else(
                    || at.map_or("—".into(), |r| r.status.clone()),
                    |e| format!("{e:.3}"),
                );
                let order = slope(&seq).map_or("—".into(), |o| format!("{o:.2}"));
                let _ = writeln!(
                    s,
                    "| {} | {scheme} | {kernel} | {}{} | {error} | {order} |",
                    if family == Family::TaylorGreen {
                        "regular"
                    } else {
                        "jittered"
                    },
                    h,
                    if growing { " (growing)" } else { "" },
                );
            }
        }
        s.push('\n');
    }

    fn write_terms(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "## What each term costs\n\nThe case's own scheme, kernel and h/Δx with the pairwise \
             terms evaluated one by one (`--split-terms`, which is itself slower than the \
             default shared sweep): microseconds per step per term, and its share of the step.\n"
        );
        for family in Family::ALL.into_iter().filter(|f| f.simulated()) {
            let rows: Vec<&Row> = self
                .rows
                .iter()
                .filter(|r| {
                    r.point.family == family
                        && r.point.variant == Variant::SplitTerms
                        && r.status == "ok"
                })
                .collect();
            if rows.is_empty() {
                continue;
            }
            let terms: BTreeSet<&String> = rows
                .iter()
                .flat_map(|r| r.cost.term_seconds.keys())
                .collect();
            let _ = write!(
                s,
                "### {} ({} {})\n\n| term |",
                family.name(),
                rows[0].point.scheme,
                rows[0].point.kernel
            );
            for r in &rows {
                let _ = write!(
                    s,
                    " Δx = {} ({} particles) |",
                    fmt_dx(r.point.spacing),
                    r.particles
                );
            }
            let _ = write!(s, "\n|---|");
            for _ in &rows {
                s.push_str("---|");
            }
            s.push('\n');
            for t in terms {
                let _ = write!(s, "| {t} |");
                for r in &rows {
                    let v = r.cost.term_seconds.get(t).copied().unwrap_or(0.0);
                    let total: f64 = r.cost.term_seconds.values().sum();
                    let _ = write!(
                        s,
                        " {:.1} µs ({:.0}%) |",
                        1e6 * v / r.steps.max(1) as f64,
                        100.0 * v / total.max(1e-300)
                    );
                }
                s.push('\n');
            }
            s.push('\n');
        }
    }

    fn write_variants(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "## Switching an optional term or model\n\nThe case's own scheme, kernel and h/Δx; \
             cost is wall seconds per simulated second, the variant against the case as it is \
             (< 1: the variant saves time); the errors as the case is → with the variant \
             (a term off: `density_diffusion` is δ off; `shifting` on; `no_slip_walls`, \
             `dynamic_walls` the other wall models). Where the variant's term is timed on its \
             own, its share of the step, the case → the variant (— where the step has no \
             such pass).\n"
        );
        let _ = writeln!(
            s,
            "| case | variant | Δx | cost variant/case | steps variant/case | its term's share | errors (case → variant) |\n|---|---|---|---|---|---|---|"
        );
        let share = |row: &Row, term: &str| {
            let total: f64 = row.cost.term_seconds.values().sum();
            match row.cost.term_seconds.get(term) {
                Some(t) if total > 0.0 => format!("{:.0}%", 100.0 * t / total),
                _ => "—".into(),
            }
        };
        for r in self
            .rows
            .iter()
            .filter(|r| !matches!(r.point.variant, Variant::Base | Variant::SplitTerms))
        {
            let p = &r.point;
            let Some(base) = self.rows.iter().find(|b| {
                b.point.family == p.family
                    && b.point.variant == Variant::Base
                    && b.point.scheme == p.scheme
                    && b.point.kernel == p.kernel
                    && b.point.level == p.level
                    && b.point.h_factor == p.h_factor
            }) else {
                continue;
            };
            let ratio = match (
                r.cost.seconds_per_simulated_second,
                base.cost.seconds_per_simulated_second,
            ) {
                (Some(a), Some(b)) if r.status == "ok" => format!("{:.2}", a / b),
                _ => "—".into(),
            };
            let errors: Vec<String> = p
                .family
                .metrics()
                .iter()
                .map(|(m, _)| {
                    let e = |row: &Row| {
                        row.errors.get(*m).map(|v| fmt_e(*v)).unwrap_or_else(|| {
                            if row.status == "ok" {
                                "not measurable".into()
                            } else {
                                row.status.clone()
                            }
                        })
                    };
                    format!("{m} {} → {}", e(base), e(r))
                })
                .collect();
            let term = match p.variant.term() {
                Some(t) if r.status == "ok" => {
                    format!("`{t}` {} → {}", share(base, t), share(r, t))
                }
                _ => "—".into(),
            };
            let _ = writeln!(
                s,
                "| {} | {} | {} | {ratio} | {:.2} | {term} | {} |",
                p.family.name(),
                p.variant.label(),
                fmt_dx(p.spacing),
                r.steps as f64 / base.steps.max(1) as f64,
                errors.join("; ")
            );
        }
        s.push('\n');
    }

    fn write_failures(&self, s: &mut String) {
        let bad: Vec<&Row> = self.rows.iter().filter(|r| r.status != "ok").collect();
        let _ = writeln!(
            s,
            "## Where a scheme breaks\n\n{} of {} points did not complete.\n",
            bad.len(),
            self.rows.len()
        );
        if bad.is_empty() {
            return;
        }
        let _ = writeln!(
            s,
            "| point | case | settings | status | message |\n|---|---|---|---|---|"
        );
        for r in bad {
            let _ = writeln!(
                s,
                "| {} | {} | {} {} | {} | {} |",
                r.point.id,
                r.point.family.name(),
                Self::label(r),
                r.point.variant.name(),
                r.status,
                r.message
                    .clone()
                    .unwrap_or_default()
                    .replace('|', "/")
                    .replace('\n', " ")
            );
        }
        s.push('\n');
    }

    fn write_rows(&self, s: &mut String) {
        let _ = writeln!(s, "## Every point\n");
        for family in Family::ALL {
            let rows: Vec<&Row> = self.base(family).collect();
            if rows.is_empty() {
                continue;
            }
            let metrics: Vec<&str> = family.metrics().iter().map(|m| m.0).collect();
            let cost = if family.simulated() {
                "s per simulated s"
            } else {
                "s per pass"
            };
            let _ = write!(
                s,
                "### {}\n\n| scheme | kernel | h/Δx | Δx | particles | {cost} | particle-steps/s | peak MB |",
                family.name()
            );
            for m in &metrics {
                let _ = write!(s, " {m} |");
            }
            let _ = write!(s, "\n|---|---|---|---|---|---|---|---|");
            for _ in &metrics {
                s.push_str("---|");
            }
            s.push('\n');
            for r in rows {
                let c = &r.cost;
                let _ = write!(
                    s,
                    "| {} | {} | {} | {} | {} | {} | {:.2e} | {} |",
                    r.point.scheme,
                    r.point.kernel,
                    r.point.h_factor,
                    fmt_dx(r.point.spacing),
                    r.particles,
                    r.pareto_cost().map(fmt_s).unwrap_or_else(|| "—".into()),
                    c.particle_steps_per_second,
                    c.peak_memory_bytes
                        .map(|b| format!("{:.1}", b as f64 / 1048576.0))
                        .unwrap_or_else(|| "—".into())
                );
                for m in &metrics {
                    let v = r.errors.get(*m).map(|v| fmt_e(*v)).unwrap_or_else(|| {
                        if r.status == "ok" {
                            "—".into()
                        } else {
                            r.status.clone()
                        }
                    });
                    let _ = write!(s, " {v} |");
                }
                s.push('\n');
            }
            s.push('\n');
        }
    }

    /// Write tradeoff.md, tradeoff.csv, tradeoff.json and pareto_CASE.svg into `dir`;
    /// returns the paths.
    pub fn write(&self, dir: &Path) -> std::io::Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir)?;
        let mut out = Vec::new();
        for (name, text) in [
            ("tradeoff.md", self.markdown()),
            ("tradeoff.csv", self.csv()),
            ("tradeoff.json", self.json()),
        ] {
            let p = dir.join(name);
            std::fs::write(&p, text)?;
            out.push(p);
        }
        for family in Family::ALL {
            if let Some(fig) = self.pareto_figure(family) {
                let p = dir.join(format!("pareto_{}.svg", family.name()));
                std::fs::write(&p, fig.to_svg())?;
                out.push(p);
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spacing_is_shown_to_four_significant_digits() {
        for (dx, shown) in [
            (1e-3 / 30.0, "0.00003333"),
            (5e-5, "0.00005"),
            (2.5e-5, "0.000025"),
            (1.0 / 14.14, "0.07072"),
            (0.06, "0.06"),
            (0.0354, "0.0354"),
            (1.0, "1"),
            (1250.0, "1250"),
        ] {
            assert_eq!(fmt_dx(dx), shown, "{dx}");
        }
    }

    #[test]
    fn the_slope_of_a_power_law_is_its_exponent() {
        let pts: Vec<(f64, f64)> = [0.1f64, 0.05, 0.025]
            .iter()
            .map(|&x| (x.ln(), (3.0 * x * x).ln()))
            .collect();
        assert!((slope(&pts).unwrap() - 2.0).abs() < 1e-12);
        assert_eq!(slope(&pts[..1]), None);
    }

    #[test]
    fn the_front_keeps_only_points_no_cheaper_point_beats() {
        let pts = [
            (0, 1.0, 0.5),
            (1, 2.0, 0.6), // dominated by 0
            (2, 3.0, 0.1),
            (3, 0.5, 0.9),
            (4, 4.0, 0.1), // as accurate as 2, dearer
            (5, 5.0, f64::NAN),
        ];
        let f: Vec<usize> = front(&pts).iter().map(|p| p.id).collect();
        assert_eq!(f, [3, 0, 2]);
    }

    /// A row of point `p` that ran and measured `metric` = `e`, at one second per step
    /// and per simulated second.
    fn synthetic(mode: Mode, p: &super::super::Point, metric: &str, e: f64) -> Row {
        Row {
            mode,
            point: *p,
            status: "ok".into(),
            message: None,
            particles: 1,
            steps: 1,
            simulated_seconds: 1.0,
            errors: [(metric.to_string(), e)].into(),
            fallbacks: None,
            cost: super::super::Cost {
                seconds_per_step: 1.0,
                seconds_per_simulated_second: Some(1.0),
                ..Default::default()
            },
        }
    }

    #[test]
    fn the_orders_of_the_growing_sequence_come_from_its_own_points() {
        // synthetic rows of the quick elliptical drop: at fixed h/Δx the error falls as
        // Δx² and then stops (a floor at the finest level), along the growing sequence as
        // Δx¹ all the way: each order must be the sequence's own (a point of the other
        // sequence in the fit moves it), the local slopes show the floor
        use super::super::{Point, grid};
        let mode = Mode::Quick;
        let plan = super::super::plan(mode);
        let g = grid(Family::EllipticalDrop, mode);
        let rows: Vec<Row> = plan
            .iter()
            .filter(|p| {
                p.family == Family::EllipticalDrop
                    && p.scheme == Scheme::Sph
                    && p.kernel == crate::kernel::Kernel::CubicSpline
                    && p.variant == Variant::Base
            })
            .map(|p: &Point| {
                // the two sequences share the coarsest point (h/Δx = 1.3): e = Δx0 there
                let dx0 = g.spacings[0];
                let e = if g.growing_h(p.level) == Some(p.h_factor) {
                    p.spacing
                } else {
                    p.spacing.max(g.spacings[2]).powi(2) / dx0
                };
                synthetic(mode, p, "semi_major", e)
            })
            .collect();
        let r = Report::new(rows);
        let find = |against: &str, fixed: f64| {
            r.orders
                .iter()
                .find(|o| o.against == against && o.fixed == fixed && o.metric == "semi_major")
                .unwrap_or_else(|| panic!("{against} {fixed}: {:?}", r.orders))
        };
        let grown = find("spacing_growing_h", 0.5);
        assert_eq!(grown.points, 4);
        assert!((grown.order - 1.0).abs() < 1e-12, "{grown:?}");
        let fixed = find("spacing", 1.3);
        assert!(
            fixed.local.iter().take(2).all(|s| (s - 2.0).abs() < 1e-12),
            "{fixed:?}"
        );
        assert!(fixed.local[2].abs() < 1e-12, "{fixed:?}");
        let md = r.markdown();
        assert!(md.contains("With h/Δx growing as Δx shrinks"), "{md}");
    }

    #[test]
    fn the_vortex_table_gives_the_error_at_100_squared_and_its_order() {
        // synthetic quick rows of the vortex, sph only, speed error = Δx^p with p = 1.5 at
        // every fixed h/Δx and 1 along the growing sequence: the table must print each
        // error at 100² and the orders 1.50 and 1.00 from 50² on
        use super::super::grid;
        let mode = Mode::Quick;
        let g = grid(Family::TaylorGreen, mode);
        let rows: Vec<Row> = super::super::plan(mode)
            .iter()
            .filter(|p| {
                p.family == Family::TaylorGreen
                    && p.scheme == Scheme::Sph
                    && p.kernel == crate::kernel::Kernel::QuinticSpline
                    && p.variant == Variant::Base
            })
            .map(|p| {
                let grows = !g.h_factors.contains(&p.h_factor);
                let e = p.spacing.powf(if grows { 1.0 } else { 1.5 });
                synthetic(mode, p, "speed", e)
            })
            .collect();
        let md = Report::new(rows).markdown();
        assert!(
            md.contains("| regular | sph | quintic_spline | 1.3 | 0.001 | 1.50 |"),
            "{md}"
        );
        assert!(
            md.contains("| regular | sph | quintic_spline | 2.06 (growing) | 0.010 | 1.00 |"),
            "{md}"
        );
    }
}
