//! Minimal SVG line and scatter charts, so studies and validations can write pictures
//! with no plotting dependency. A [`Figure`] holds panels side by side; each [`Panel`]
//! holds series drawn as lines, markers or both, with automatic "nice" axis ticks, on
//! linear or logarithmic axes.

use std::fmt::Write as _;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// A polyline through the points (NaN breaks the line).
    Line,
    /// A dashed polyline.
    Dashed,
    /// Markers only.
    Markers,
    /// Polyline and markers.
    LineMarkers,
}

/// One data series.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// x values.
    pub x: Vec<f64>,
    /// y values (NaN: a gap).
    pub y: Vec<f64>,
    /// CSS colour.
    pub colour: String,
    /// How it is drawn.
    pub style: Style,
}

/// One chart: axes, labels and series.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Series, drawn in order.
    pub series: Vec<Series>,
    /// Logarithmic x axis (values ≤ 0 are not drawn).
    pub log_x: bool,
    /// Logarithmic y axis (values ≤ 0 are not drawn).
    pub log_y: bool,
}

/// Panels laid out in a row, with an overall title.
#[derive(Clone, Debug, Default)]
pub struct Figure {
    /// Title above all panels.
    pub title: String,
    /// The panels, left to right.
    pub panels: Vec<Panel>,
}

/// A colour-blind-safe palette (Okabe & Ito 2008), for series in order.
pub const PALETTE: [&str; 8] = [
    "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442", "#000000",
];

const PW: f64 = 460.0;
const PH: f64 = 330.0;
const ML: f64 = 62.0;
const MR: f64 = 16.0;
const MT: f64 = 76.0;
const MB: f64 = 50.0;

/// "Nice" tick positions covering [lo, hi], about `n` of them.
pub fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let start = (lo / step).ceil() as i64;
    let end = (hi / step).floor() as i64;
    (start..=end).map(|k| k as f64 * step).collect()
}

fn fmt_tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e4).contains(&a) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    }
}

/// Tick positions (in plot coordinates) and labels for an axis spanning [lo, hi]: on a
/// log axis (lo, hi are log10 values) the decades inside, or, when fewer than two decades
/// fall inside, nice values of the data mapped to their logarithms.
fn axis_ticks(lo: f64, hi: f64, log: bool) -> Vec<(f64, String)> {
    if !log {
        return nice_ticks(lo, hi, 6)
            .into_iter()
            .map(|t| (t, fmt_tick(t)))
            .collect();
    }
    let decades: Vec<i32> = (lo.ceil() as i32..=hi.floor() as i32).collect();
    if decades.len() >= 2 {
        // at most about eight labels: every k-th decade
        let k = decades.len().div_ceil(8);
        return decades
            .into_iter()
            .filter(|d| d.rem_euclid(k as i32) == 0)
            .map(|d| (d as f64, format!("1e{d}")))
            .collect();
    }
    nice_ticks(10f64.powf(lo), 10f64.powf(hi), 5)
        .into_iter()
        .filter(|v| *v > 0.0)
        .map(|v| (v.log10(), fmt_tick(v)))
        .collect()
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

impl Panel {
    /// A data point in plot coordinates (log10 on a log axis); `None` when it cannot be
    /// drawn (not finite, or ≤ 0 on a log axis).
    fn map(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let t = |v: f64, log: bool| {
            if log {
                (v > 0.0).then(|| v.log10())
            } else {
                Some(v)
            }
        };
        let (x, y) = (t(x, self.log_x)?, t(y, self.log_y)?);
        (x.is_finite() && y.is_finite()).then_some((x, y))
    }

    fn range(&self) -> ((f64, f64), (f64, f64)) {
        let mut xr = (f64::INFINITY, f64::NEG_INFINITY);
        let mut yr = (f64::INFINITY, f64::NEG_INFINITY);
        for s in &self.series {
            for (&x, &y) in s.x.iter().zip(&s.y) {
                if let Some((x, y)) = self.map(x, y) {
                    xr = (xr.0.min(x), xr.1.max(x));
                    yr = (yr.0.min(y), yr.1.max(y));
                }
            }
        }
        let pad = |r: (f64, f64)| {
            if !r.0.is_finite() {
                (0.0, 1.0)
            } else if r.1 - r.0 < 1e-12 * (1.0 + r.0.abs()) {
                (r.0 - 0.5, r.1 + 0.5)
            } else {
                let p = 0.06 * (r.1 - r.0);
                (r.0 - p, r.1 + p)
            }
        };
        (pad(xr), pad(yr))
    }

    fn draw(&self, out: &mut String, ox: f64, oy: f64) {
        let ((x0, x1), (y0, y1)) = self.range();
        let w = PW - ML - MR;
        let h = PH - MT - MB;
        let sx = |x: f64| ox + ML + (x - x0) / (x1 - x0) * w;
        let sy = |y: f64| oy + MT + (1.0 - (y - y0) / (y1 - y0)) * h;
        let _ = writeln!(
            out,
            r##"<rect x="{:.1}" y="{:.1}" width="{w:.1}" height="{h:.1}" fill="white" stroke="#444"/>"##,
            ox + ML,
            oy + MT
        );
        for (t, label) in axis_ticks(x0, x1, self.log_x) {
            let px = sx(t);
            let _ = writeln!(
                out,
                r##"<line x1="{px:.1}" y1="{:.1}" x2="{px:.1}" y2="{:.1}" stroke="#ddd"/><text x="{px:.1}" y="{:.1}" text-anchor="middle" font-size="11">{}</text>"##,
                oy + MT,
                oy + MT + h,
                oy + MT + h + 15.0,
                label
            );
        }
        for (t, label) in axis_ticks(y0, y1, self.log_y) {
            let py = sy(t);
            let _ = writeln!(
                out,
                r##"<line x1="{:.1}" y1="{py:.1}" x2="{:.1}" y2="{py:.1}" stroke="#ddd"/><text x="{:.1}" y="{:.1}" text-anchor="end" font-size="11">{}</text>"##,
                ox + ML,
                ox + ML + w,
                ox + ML - 5.0,
                py + 4.0,
                label
            );
        }
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="13" font-weight="bold">{}</text>"#,
            ox + ML + w / 2.0,
            oy + 16.0,
            esc(&self.title)
        );
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="12">{}</text>"#,
            ox + ML + w / 2.0,
            oy + PH - 12.0,
            esc(&self.x_label)
        );
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="12" transform="rotate(-90 {:.1} {:.1})">{}</text>"#,
            ox + 16.0,
            oy + MT + h / 2.0,
            ox + 16.0,
            oy + MT + h / 2.0,
            esc(&self.y_label)
        );
        let _ = writeln!(
            out,
            r#"<clipPath id="c{ox:.0}_{oy:.0}"><rect x="{:.1}" y="{:.1}" width="{w:.1}" height="{h:.1}"/></clipPath><g clip-path="url(#c{ox:.0}_{oy:.0})">"#,
            ox + ML,
            oy + MT
        );
        let mut markers = 0usize;
        for s in &self.series {
            if matches!(s.style, Style::Line | Style::Dashed | Style::LineMarkers) {
                let mut d = String::new();
                let mut pen = false;
                for (&x, &y) in s.x.iter().zip(&s.y) {
                    if let Some((x, y)) = self.map(x, y) {
                        let _ = write!(
                            d,
                            "{}{:.2},{:.2} ",
                            if pen { "L" } else { "M" },
                            sx(x),
                            sy(y)
                        );
                        pen = true;
                    } else {
                        pen = false;
                    }
                }
                let dash = if s.style == Style::Dashed {
                    r#" stroke-dasharray="6,4""#
                } else {
                    ""
                };
                let _ = writeln!(
                    out,
                    r#"<path d="{d}" fill="none" stroke="{}" stroke-width="1.6"{dash}/>"#,
                    s.colour
                );
            }
            if matches!(s.style, Style::Markers | Style::LineMarkers) {
                // each marker series a size larger, so coinciding series stay visible
                let radius = 2.6 + 1.3 * markers as f64;
                markers += 1;
                for (&x, &y) in s.x.iter().zip(&s.y) {
                    if let Some((x, y)) = self.map(x, y) {
                        let _ = writeln!(
                            out,
                            r#"<circle cx="{:.2}" cy="{:.2}" r="{radius:.1}" fill="none" stroke="{}" stroke-width="1.4"/>"#,
                            sx(x),
                            sy(y),
                            s.colour
                        );
                    }
                }
            }
        }
        let _ = writeln!(out, "</g>");
        // legend: rows of three between the title and the plot area
        for (k, s) in self.series.iter().enumerate() {
            let lx = ox + ML + 4.0 + (k % 3) as f64 * (w / 3.0);
            let ly = oy + 34.0 + (k / 3) as f64 * 14.0;
            let _ = writeln!(
                out,
                r#"<line x1="{lx:.1}" y1="{ly:.1}" x2="{:.1}" y2="{ly:.1}" stroke="{}" stroke-width="2"/><text x="{:.1}" y="{:.1}" font-size="11">{}</text>"#,
                lx + 16.0,
                s.colour,
                lx + 20.0,
                ly + 4.0,
                esc(&s.label)
            );
        }
    }
}

impl Figure {
    /// The figure as an SVG document.
    pub fn to_svg(&self) -> String {
        let width = PW * self.panels.len().max(1) as f64;
        let height = PH + 30.0;
        let mut out = String::new();
        let _ = writeln!(
            out,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif">"#
        );
        let _ = writeln!(
            out,
            r#"<rect width="100%" height="100%" fill="white"/><text x="{:.1}" y="20" text-anchor="middle" font-size="14" font-weight="bold">{}</text>"#,
            width / 2.0,
            esc(&self.title)
        );
        for (k, p) in self.panels.iter().enumerate() {
            p.draw(&mut out, k as f64 * PW, 30.0);
        }
        out.push_str("</svg>\n");
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_nice_and_cover() {
        let t = nice_ticks(0.0, 1.0, 5);
        let want = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0];
        assert_eq!(t.len(), want.len(), "{t:?}");
        for (a, b) in t.iter().zip(want) {
            assert!((a - b).abs() < 1e-12, "{t:?}");
        }
        let t = nice_ticks(-3.7, 12.2, 6);
        assert!(t.first().unwrap() >= &-3.7 && t.last().unwrap() <= &12.2);
        assert!(t.len() >= 3 && t.len() <= 10, "{t:?}");
        assert_eq!(nice_ticks(1.0, 1.0, 5), vec![1.0]);
    }

    #[test]
    fn svg_is_well_formed_and_escaped() {
        let fig = Figure {
            title: "a < b & c".into(),
            panels: vec![Panel {
                title: "p".into(),
                x_label: "x".into(),
                y_label: "f".into(),
                series: vec![Series {
                    label: "s".into(),
                    x: vec![0.0, 0.5, f64::NAN, 1.0],
                    y: vec![1.0, 2.0, 3.0, f64::INFINITY],
                    colour: PALETTE[0].into(),
                    style: Style::LineMarkers,
                }],
                ..Default::default()
            }],
        };
        let s = fig.to_svg();
        assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>"));
        assert!(s.contains("a &lt; b &amp; c"));
        assert_eq!(s.matches("<circle").count(), 2);
        assert!(!s.contains("NaN") && !s.contains("inf"));
    }

    #[test]
    fn log_axes_place_decades_and_drop_non_positive_values() {
        let panel = Panel {
            series: vec![Series {
                label: "s".into(),
                x: vec![1e-3, 1e-2, 1e-1, 0.0, 1.0],
                y: vec![1e-6, 1e-4, 1e-2, 1.0, -1.0],
                colour: PALETTE[0].into(),
                style: Style::Markers,
            }],
            log_x: true,
            log_y: true,
            ..Default::default()
        };
        // the points on a log-log line lie on a straight line in plot coordinates
        let p: Vec<_> = (0..3)
            .map(|k| {
                panel
                    .map(panel.series[0].x[k], panel.series[0].y[k])
                    .unwrap()
            })
            .collect();
        let slope = |a: (f64, f64), b: (f64, f64)| (b.1 - a.1) / (b.0 - a.0);
        assert!((slope(p[0], p[1]) - 2.0).abs() < 1e-12);
        assert!((slope(p[1], p[2]) - 2.0).abs() < 1e-12);
        assert_eq!(panel.map(0.0, 1.0), None);
        assert_eq!(panel.map(1.0, -1.0), None);
        let ticks = axis_ticks(-6.2, -1.9, true);
        let labels: Vec<&str> = ticks.iter().map(|t| t.1.as_str()).collect();
        assert_eq!(labels, ["1e-6", "1e-5", "1e-4", "1e-3", "1e-2"]);
        let fig = Figure {
            title: "log".into(),
            panels: vec![panel],
        };
        let s = fig.to_svg();
        assert_eq!(
            s.matches("<circle").count(),
            3,
            "the two non-positive points are left out"
        );
    }
}
