//! Validation metrics: the simulated series against experiment and theory.
//!
//! - dam break against Martin & Moyce (1952), n² = 2 (`assets/reference/`);
//! - a static drop against the Young–Laplace law (κ = 1/R, Δp = σ/R);
//! - an oscillating drop against Lamb's (1932) small-amplitude theory in 2D:
//!   ω² = n(n² − 1)σ/(ρR³), amplitude decay rate 2n(n − 1)ν/R².

use std::collections::BTreeMap;

/// A time series in SI units.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Series {
    /// Times, s.
    pub t: Vec<f64>,
    /// Values.
    pub value: Vec<f64>,
}

impl Series {
    /// Append a point.
    pub fn push(&mut self, t: f64, v: f64) {
        self.t.push(t);
        self.value.push(v);
    }

    /// Linear interpolation at t (None outside the series' range).
    pub fn at(&self, t: f64) -> Option<f64> {
        let k = self.t.partition_point(|&s| s < t);
        if k == 0 {
            return (self.t.first() == Some(&t)).then(|| self.value[0]);
        }
        if k >= self.t.len() {
            return None;
        }
        let (t0, t1) = (self.t[k - 1], self.t[k]);
        let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        Some(self.value[k - 1] * (1.0 - w) + self.value[k] * w)
    }
}

/// Martin & Moyce's tables: (T, Z) of the surge front and (τ, H) of the residual height.
pub struct MartinMoyce {
    /// Front: T = t√(2g/a), Z = x/a.
    pub front: Vec<(f64, f64)>,
    /// Height: τ = t√(g/a), H = y/(n²a).
    pub height: Vec<(f64, f64)>,
}

fn parse_table(text: &str) -> Vec<(f64, f64)> {
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .skip(1)
        .filter_map(|l| {
            let mut it = l.split(',').map(|v| v.trim().parse::<f64>());
            match (it.next(), it.next()) {
                (Some(Ok(a)), Some(Ok(b))) => Some((a, b)),
                _ => None,
            }
        })
        .collect()
}

impl MartinMoyce {
    /// The n² = 2 tables shipped in `assets/reference/`.
    pub fn n2() -> Self {
        MartinMoyce {
            front: parse_table(include_str!(
                "../../assets/reference/martin_moyce_1952_front_n2.csv"
            )),
            height: parse_table(include_str!(
                "../../assets/reference/martin_moyce_1952_height_n2.csv"
            )),
        }
    }
}

/// Deviation statistics of a simulated curve from reference points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Deviation {
    /// max |sim − ref| over the compared points.
    pub max: f64,
    /// RMS of sim − ref.
    pub rms: f64,
    /// Points compared (those inside the simulated time range).
    pub points: usize,
}

fn deviation(points: &[(f64, f64)], sim: impl Fn(f64) -> Option<f64>) -> Deviation {
    let d: Vec<f64> = points
        .iter()
        .filter_map(|&(t, v)| sim(t).map(|s| s - v))
        .collect();
    let n = d.len();
    Deviation {
        max: d.iter().map(|x| x.abs()).fold(0.0, f64::max),
        rms: if n > 0 {
            (d.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt()
        } else {
            f64::NAN
        },
        points: n,
    }
}

/// Compare the dam-break series with Martin & Moyce. `a` is the column width, `height`
/// its initial height (n²a), `g` gravity.
pub fn dam_break(
    front_x: &Series,
    column_height: &Series,
    a: f64,
    height: f64,
    g: f64,
) -> (Deviation, Deviation) {
    let mm = MartinMoyce::n2();
    let tf = (2.0 * g / a).sqrt();
    let th = (g / a).sqrt();
    let front = deviation(&mm.front, |t_nd| front_x.at(t_nd / tf).map(|x| x / a));
    let h = deviation(&mm.height, |tau| {
        column_height.at(tau / th).map(|y| y / height)
    });
    (front, h)
}

/// The front compared after a time shift: the simulated front at T − ΔT against the
/// experiment at T, with the ΔT ∈ [0, 1] (steps of 0.005) that minimises the max |ΔZ|.
/// Martin & Moyce's clock does not start at the release (see [`MARTIN_MOYCE_ANCHOR`]),
/// so numerical fronts lead the table by a near-constant ΔT; the fitted shift is a
/// diagnostic of that offset beside the unshifted and the anchored comparisons.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShiftedFront {
    /// The best shift ΔT (nondimensional, T = t√(2g/a)).
    pub shift: f64,
    /// Deviations after the shift.
    pub deviation: Deviation,
}

/// The best time shift of the dam-break front (see [`ShiftedFront`]).
pub fn dam_break_front_shift(front_x: &Series, a: f64, g: f64) -> ShiftedFront {
    let mm = MartinMoyce::n2();
    let tf = (2.0 * g / a).sqrt();
    let mut best: Option<ShiftedFront> = None;
    for k in 0..=200 {
        let shift = 0.005 * k as f64;
        let d = deviation(&mm.front, |t_nd| {
            let t = (t_nd - shift) / tf;
            if t < 0.0 {
                Some(1.0)
            } else {
                front_x.at(t).map(|x| x / a)
            }
        });
        if best.is_none_or(|b| d.max < b.deviation.max) {
            best = Some(ShiftedFront {
                shift,
                deviation: d,
            });
        }
    }
    best.expect("at least one shift")
}

/// Martin & Moyce's clock: they could not record the instant the column was let go, so
/// every run's clock was set to read T = 1.19 at Z = 1.44 (their Table 2; the third row
/// of the front table).
pub const MARTIN_MOYCE_ANCHOR: (f64, f64) = (1.19, 1.44);

/// The front compared on Martin & Moyce's own clock (see [`MARTIN_MOYCE_ANCHOR`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnchoredFront {
    /// The simulated time at which the front first reached Z = 1.44, s.
    pub t_anchor: f64,
    /// That time as T = t√(2g/a): the simulated clock there (the experiment's reads 1.19).
    pub t_nd: f64,
    /// Deviations at the table's other points, the simulated front at
    /// t_anchor + (T − 1.19)/√(2g/a) (Z = 1 before the release).
    pub deviation: Deviation,
}

/// When the front series first reaches `z` (x/a), interpolated between frames.
pub fn front_reaches(front_x: &Series, a: f64, z: f64) -> Option<f64> {
    let k = front_x.value.iter().position(|&x| x / a >= z)?;
    if k == 0 {
        return Some(front_x.t[0]);
    }
    let (t0, t1) = (front_x.t[k - 1], front_x.t[k]);
    let (z0, z1) = (front_x.value[k - 1] / a, front_x.value[k] / a);
    let w = if z1 > z0 { (z - z0) / (z1 - z0) } else { 1.0 };
    Some(t0 + w * (t1 - t0))
}

/// The front on Martin & Moyce's clock (None until the simulated front reaches
/// Z = 1.44).
pub fn dam_break_front_anchored(front_x: &Series, a: f64, g: f64) -> Option<AnchoredFront> {
    let (t_mm, z_mm) = MARTIN_MOYCE_ANCHOR;
    let tf = (2.0 * g / a).sqrt();
    let t_anchor = front_reaches(front_x, a, z_mm)?;
    let mm = MartinMoyce::n2();
    let others: Vec<(f64, f64)> = mm
        .front
        .iter()
        .copied()
        .filter(|&(t, z)| (t, z) != MARTIN_MOYCE_ANCHOR)
        .collect();
    let deviation = deviation(&others, |t_nd| {
        let t = t_anchor + (t_nd - t_mm) / tf;
        if t < 0.0 {
            Some(1.0)
        } else {
            front_x.at(t).map(|x| x / a)
        }
    });
    Some(AnchoredFront {
        t_anchor,
        t_nd: t_anchor * tf,
        deviation,
    })
}

/// The dam-break validation metrics: `front_max_dz`, `front_rms_dz`, `front_points`,
/// `height_max_dh`, `height_rms_dh`, `height_points`; with a shifted comparison
/// `front_shift_t`, `front_shifted_max_dz`, `front_shifted_rms_dz`; on Martin & Moyce's
/// clock `front_anchor_t` (the simulated T at Z = 1.44), `front_anchored_max_dz`,
/// `front_anchored_rms_dz`, `front_anchored_points`.
pub fn dam_break_metrics(
    front: Deviation,
    height: Deviation,
    shifted: Option<ShiftedFront>,
    anchored: Option<AnchoredFront>,
    out: &mut BTreeMap<String, f64>,
) {
    if let Some(a) = anchored {
        out.insert("front_anchor_t".into(), a.t_nd);
        out.insert("front_anchored_max_dz".into(), a.deviation.max);
        out.insert("front_anchored_rms_dz".into(), a.deviation.rms);
        out.insert("front_anchored_points".into(), a.deviation.points as f64);
    }
    if let Some(s) = shifted {
        out.insert("front_shift_t".into(), s.shift);
        out.insert("front_shifted_max_dz".into(), s.deviation.max);
        out.insert("front_shifted_rms_dz".into(), s.deviation.rms);
    }
    out.insert("front_max_dz".into(), front.max);
    out.insert("front_rms_dz".into(), front.rms);
    out.insert("front_points".into(), front.points as f64);
    out.insert("height_max_dh".into(), height.max);
    out.insert("height_rms_dh".into(), height.rms);
    out.insert("height_points".into(), height.points as f64);
}

/// Root mean square of the finite values of a series from `t_from` on (NaN if none).
pub fn tail_rms(s: &Series, t_from: f64) -> f64 {
    let v: Vec<f64> = tail(s, t_from).iter().map(|v| v * v).collect();
    if v.is_empty() {
        f64::NAN
    } else {
        (v.iter().sum::<f64>() / v.len() as f64).sqrt()
    }
}

/// Mean of a series over t ≥ t_from.
pub fn tail_mean(s: &Series, t_from: f64) -> f64 {
    crate::diagnostics::mean_std(&tail(s, t_from)).0
}

/// The finite values of a series from `t_from` on.
fn tail(s: &Series, t_from: f64) -> Vec<f64> {
    s.t.iter()
        .zip(&s.value)
        .filter(|(t, v)| **t >= t_from && v.is_finite())
        .map(|(_, v)| *v)
        .collect()
}

/// Oscillation of a signal: the period from its mean-crossings and the decay rate from
/// a least-squares fit of ln|extremum| against time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Oscillation {
    /// Period, s (NaN with fewer than two crossings).
    pub period: f64,
    /// Amplitude decay rate, 1/s (NaN with fewer than two extrema).
    pub decay_rate: f64,
    /// Half-periods measured.
    pub half_periods: usize,
}

/// Analyse a signal oscillating about `mean` (crossings interpolated linearly; extrema
/// refined by a parabola through the three samples around each).
pub fn oscillation(s: &Series, mean: f64) -> Oscillation {
    let v: Vec<f64> = s.value.iter().map(|x| x - mean).collect();
    let t = &s.t;
    let mut crossings = Vec::new();
    for k in 1..v.len() {
        // a sample exactly at the mean counts with the side it leaves towards
        if (v[k - 1] > 0.0) != (v[k] > 0.0) {
            let w = v[k - 1] / (v[k - 1] - v[k]);
            crossings.push(t[k - 1] + w * (t[k] - t[k - 1]));
        }
    }
    let half_periods = crossings.len().saturating_sub(1);
    let period = if half_periods >= 1 {
        2.0 * (crossings[crossings.len() - 1] - crossings[0]) / half_periods as f64
    } else {
        f64::NAN
    };
    // extrema between successive crossings
    let mut ext = Vec::new();
    for w in crossings.windows(2) {
        let (a, b) = (w[0], w[1]);
        let idx: Vec<usize> = (0..v.len()).filter(|&k| t[k] > a && t[k] < b).collect();
        if let Some(&k) = idx
            .iter()
            .max_by(|&&i, &&j| v[i].abs().total_cmp(&v[j].abs()))
        {
            let (mut tk, mut vk) = (t[k], v[k].abs());
            if k > 0 && k + 1 < v.len() {
                let (y0, y1, y2) = (v[k - 1].abs(), v[k].abs(), v[k + 1].abs());
                let den = y0 - 2.0 * y1 + y2;
                if den < 0.0 {
                    let off = 0.5 * (y0 - y2) / den;
                    if off.abs() <= 1.0 {
                        let dt = t[k + 1] - t[k];
                        tk += off * dt;
                        vk = y1 - 0.25 * (y0 - y2) * off;
                    }
                }
            }
            ext.push((tk, vk.ln()));
        }
    }
    let decay_rate = if ext.len() >= 2 {
        let n = ext.len() as f64;
        let mt = ext.iter().map(|e| e.0).sum::<f64>() / n;
        let ml = ext.iter().map(|e| e.1).sum::<f64>() / n;
        let sxy: f64 = ext.iter().map(|e| (e.0 - mt) * (e.1 - ml)).sum();
        let sxx: f64 = ext.iter().map(|e| (e.0 - mt) * (e.0 - mt)).sum();
        -sxy / sxx
    } else {
        f64::NAN
    };
    Oscillation {
        period,
        decay_rate,
        half_periods,
    }
}

/// How one force term drives a mode: its modal acceleration fitted as q = −k a − c ȧ + b
/// over the frames (least squares; ȧ by central differences of a).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModalFit {
    /// The term's stiffness k, 1/s²: its share of ω².
    pub stiffness: f64,
    /// The term's damping c, 1/s: its share of the amplitude decay rate is c/2
    /// (negative: the term feeds the mode).
    pub damping: f64,
}

/// Fit a term's modal acceleration `q` against the mode's amplitude `a` (at a's frames;
/// q interpolated where its frames differ). For a mode ä = −Σ k a − Σ c ȧ the amplitude
/// decays at Σ c/2 and oscillates at ω² = Σ k − (Σ c/2)². None with fewer than five
/// frames or a degenerate fit (no motion).
pub fn modal_fit(a: &Series, q: &Series) -> Option<ModalFit> {
    let n = a.t.len();
    if n < 5 {
        return None;
    }
    // normal equations of q = α a + β ȧ + b over the interior frames
    let mut m = [[0.0f64; 3]; 3];
    let mut r = [0.0f64; 3];
    for k in 1..n - 1 {
        let rate = (a.value[k + 1] - a.value[k - 1]) / (a.t[k + 1] - a.t[k - 1]);
        let row = [a.value[k], rate, 1.0];
        let Some(qk) = q.at(a.t[k]) else { continue };
        if row.iter().chain([&qk]).any(|v| !v.is_finite()) {
            continue;
        }
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += row[i] * row[j];
            }
            r[i] += row[i] * qk;
        }
    }
    let m = nalgebra::Matrix3::from_fn(|i, j| m[i][j]);
    let x = m.lu().solve(&nalgebra::Vector3::from(r))?;
    (x.iter().all(|v| v.is_finite())).then(|| ModalFit {
        stiffness: -x[0],
        damping: -x[1],
    })
}

/// Lamb's 2D capillary frequency ω for mode n.
pub fn capillary_omega(n: f64, sigma: f64, rho: f64, r: f64) -> f64 {
    (n * (n * n - 1.0) * sigma / (rho * r * r * r)).sqrt()
}

/// The 2D viscous amplitude decay rate of mode n, 2n(n − 1)ν/R².
pub fn capillary_decay(n: f64, nu: f64, r: f64) -> f64 {
    2.0 * n * (n - 1.0) * nu / (r * r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_tables_load() {
        let mm = MartinMoyce::n2();
        assert_eq!(mm.front.len(), 15);
        assert_eq!(mm.height.len(), 17);
        assert_eq!(mm.front[0], (0.41, 1.11));
        assert_eq!(mm.height[16], (7.40, 0.06));
    }

    #[test]
    fn modal_fit_recovers_a_known_oscillators_terms() {
        // a = e^{−γt} cos ωt solves ä = −(ω² + γ²) a − 2γ ȧ: split between a "spring"
        // term q1 = −(ω² + γ²) a − 2γ_1 ȧ and a "feed" q2 = −2γ_2 ȧ + 3 (γ_1 + γ_2 = γ,
        // γ_2 < 0; the constant must land in b), sampled like a run's frames.
        let (w, g1, g2) = (1500.0f64, 20.0f64, -8.0f64);
        let g = g1 + g2;
        let (mut a, mut q1, mut q2) = (Series::default(), Series::default(), Series::default());
        for k in 0..200 {
            let t = k as f64 * 1e-4;
            let e = (-g * t).exp();
            let (x, v) = (
                e * (w * t).cos(),
                -e * (g * (w * t).cos() + w * (w * t).sin()),
            );
            a.push(t, x);
            q1.push(t, -(w * w + g * g) * x - 2.0 * g1 * v);
            q2.push(t, -2.0 * g2 * v + 3.0);
        }
        let f1 = modal_fit(&a, &q1).unwrap();
        let f2 = modal_fit(&a, &q2).unwrap();
        // central differences at ωΔt = 0.15 bias ȧ by (ωΔt)²/6 ≈ 0.4% (sin x / x)
        assert!(
            (f1.stiffness / (w * w + g * g) - 1.0).abs() < 0.01,
            "{f1:?}"
        );
        assert!(
            (f1.damping / 2.0 - g1).abs() < 0.01 * g1.abs() + 0.2,
            "{f1:?}"
        );
        assert!(
            (f2.damping / 2.0 - g2).abs() < 0.01 * g2.abs() + 0.2,
            "{f2:?}"
        );
        assert!(f2.stiffness.abs() < 0.001 * w * w, "{f2:?}");
    }

    #[test]
    fn oscillation_of_a_known_damped_cosine() {
        let (omega, lambda) = (2.0 * std::f64::consts::PI / 4e-3, 12.0);
        let mut s = Series::default();
        for k in 0..400 {
            let t = k as f64 * 5e-5;
            s.push(t, 0.3 + 0.01 * (-lambda * t).exp() * (omega * t).cos());
        }
        let o = oscillation(&s, 0.3);
        assert!((o.period / 4e-3 - 1.0).abs() < 2e-3, "{o:?}");
        assert!((o.decay_rate / lambda - 1.0).abs() < 0.02, "{o:?}");
    }

    #[test]
    fn front_shift_recovers_a_known_delay() {
        // a "simulation" that is the experiment's own front, 0.2 earlier in T (so the
        // experiment lags it by ΔT = 0.2), densely sampled: the shift search must find
        // 0.2 and leave only the interpolation error of the piecewise-linear table
        let (a, g) = (0.5, 9.81);
        let tf = (2.0_f64 * g / a).sqrt();
        let mm = MartinMoyce::n2();
        let reference = |t_nd: f64| {
            let k = mm
                .front
                .partition_point(|p| p.0 < t_nd)
                .clamp(1, mm.front.len() - 1);
            let ((t0, z0), (t1, z1)) = (mm.front[k - 1], mm.front[k]);
            z0 + (z1 - z0) * (t_nd - t0) / (t1 - t0)
        };
        let mut s = Series::default();
        for k in 0..=4000 {
            let t_nd = 0.21 + k as f64 * 1e-3;
            s.push(t_nd / tf, a * reference(t_nd + 0.2));
        }
        let sh = dam_break_front_shift(&s, a, g);
        assert!((sh.shift - 0.2).abs() < 1e-9, "{sh:?}");
        assert!(sh.deviation.max < 1e-9, "{sh:?}");
        // unshifted, the same curve leads by the table's slope × 0.2 (≥ 0.02 everywhere)
        let (front, _) = dam_break(&s, &s, a, 1.0, g);
        assert!(front.max > 0.2, "{front:?}");
    }

    /// Martin & Moyce's front Z(T), the table's points joined by straight lines (and the
    /// first and last segments extended).
    fn table_front(t_nd: f64) -> f64 {
        let mm = MartinMoyce::n2();
        let k = mm
            .front
            .partition_point(|p| p.0 < t_nd)
            .clamp(1, mm.front.len() - 1);
        let ((t0, z0), (t1, z1)) = (mm.front[k - 1], mm.front[k]);
        z0 + (z1 - z0) * (t_nd - t0) / (t1 - t0)
    }

    #[test]
    fn the_anchored_front_of_a_known_curve() {
        // A "simulation" whose front is the experiment's own, on a clock 0.29 early: it
        // reaches Z = 1.44 at T = 0.90 where the experiment's clock reads 1.19. Anchored
        // there, every other table point must come back exactly (interpolation between
        // samples 1e-3 apart of a piecewise-linear curve: rounding), and the simulated
        // anchor must read 0.90. Then the same front with Z raised by 0.05 from T = 1.0 on
        // (after the anchor): the anchored comparison must report a max |ΔZ| of 0.05, at
        // the 12 of its 14 points that fall after T = 1.0 on the simulated clock.
        let (a, g) = (0.5, 9.81);
        let tf = (2.0_f64 * g / a).sqrt();
        let shift = 0.29;
        let mut s = Series::default();
        let mut raised = Series::default();
        for k in 0..=5000 {
            let t_nd = k as f64 * 1e-3;
            let z = table_front(t_nd + shift).max(1.0);
            s.push(t_nd / tf, a * z);
            let up = if t_nd >= 1.0 { 0.05 } else { 0.0 };
            raised.push(t_nd / tf, a * (z + up));
        }
        let f = dam_break_front_anchored(&s, a, g).expect("the front reaches Z = 1.44");
        assert!((f.t_nd - (1.19 - shift)).abs() < 1e-9, "{f:?}");
        assert_eq!(f.deviation.points, 14);
        assert!(f.deviation.max < 1e-9, "{f:?}");
        let r = dam_break_front_anchored(&raised, a, g).unwrap();
        assert!((r.t_nd - f.t_nd).abs() < 1e-12, "{r:?}");
        assert!((r.deviation.max - 0.05).abs() < 1e-9, "{r:?}");
        let rms = 0.05 * (12.0f64 / 14.0).sqrt();
        assert!((r.deviation.rms - rms).abs() < 1e-9, "{r:?}");
        // the clock from the release sees the 0.29 lead: ΔZ of the table's slope × 0.29
        let (unanchored, _) = dam_break(&s, &s, a, 1.0, g);
        assert!(unanchored.max > 0.3, "{unanchored:?}");
        // a front that never reaches 1.44 has no anchor
        let mut slow = Series::default();
        slow.push(0.0, a);
        slow.push(1.0, 1.4 * a);
        assert!(dam_break_front_anchored(&slow, a, g).is_none());
    }

    #[test]
    fn the_residual_height_of_a_known_curve() {
        // The experiment's own H(τ), densely sampled, then lowered by 0.02 after τ = 2.1:
        // max |ΔH| 0 and then 0.02, over the table's 17 points.
        let (a, g, height) = (0.5f64, 9.81f64, 1.0);
        let th = (g / a).sqrt();
        let mm = MartinMoyce::n2();
        let table = |tau: f64| {
            let k = mm
                .height
                .partition_point(|p| p.0 < tau)
                .clamp(1, mm.height.len() - 1);
            let ((t0, h0), (t1, h1)) = (mm.height[k - 1], mm.height[k]);
            h0 + (h1 - h0) * (tau - t0) / (t1 - t0)
        };
        let (mut exact, mut low) = (Series::default(), Series::default());
        for k in 0..=8000 {
            let tau = k as f64 * 1e-3;
            exact.push(tau / th, height * table(tau));
            let down = if tau > 2.1 { 0.02 } else { 0.0 };
            low.push(tau / th, height * (table(tau) - down));
        }
        let (_, h) = dam_break(&exact, &exact, a, height, g);
        assert_eq!(h.points, 17);
        assert!(h.max < 1e-9, "{h:?}");
        let (_, h) = dam_break(&exact, &low, a, height, g);
        assert!((h.max - 0.02).abs() < 1e-9, "{h:?}");
        // the points after τ = 2.1 are off by 0.02, those before not at all
        let after = mm.height.iter().filter(|p| p.0 > 2.1).count() as f64;
        assert!((h.rms - 0.02 * (after / 17.0).sqrt()).abs() < 1e-9, "{h:?}");
    }

    #[test]
    fn interpolation_and_deviation() {
        let mut s = Series::default();
        s.push(0.0, 1.0);
        s.push(1.0, 3.0);
        assert_eq!(s.at(0.5), Some(2.0));
        assert_eq!(s.at(0.0), Some(1.0));
        assert_eq!(s.at(1.5), None);
        let d = deviation(&[(0.5, 2.5), (0.25, 1.5), (2.0, 0.0)], |t| s.at(t));
        assert_eq!(d.points, 2);
        assert!((d.max - 0.5).abs() < 1e-12);
        // Lamb's mode-2 period for the oscillating-drop case is about 4.05 ms
        let w = capillary_omega(2.0, 0.072, 1000.0, 0.5642e-3);
        assert!((2.0 * std::f64::consts::PI / w - 4.05e-3).abs() < 0.01e-3);
        assert!((1.0 / capillary_decay(4.0, 1e-6, 0.5642e-3) - 13.3e-3).abs() < 0.1e-3);
    }
}

/// A drop in a linear flow u = A x, v = −A y (about its centre): an ellipse of semi-axes
/// a (along x) and b = R²/a (area πR² kept), in a central well of Ω² (0: a free drop).
/// Euler's equations with the pressure p = p0 (1 − x²/a² − y²/b²), zero at the surface,
/// give Ȧ + A² + Ω² = 2p0/(ρa²) and −Ȧ + A² + Ω² = 2p0/(ρb²); eliminating p0,
/// ȧ = A a and Ȧ = (A² + Ω²)(b² − a²)/(a² + b²) (Monaghan 1994 without the well;
/// derived in docs/validation.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ellipse {
    /// Time, s.
    pub t: f64,
    /// The semi-axis along x, m.
    pub a: f64,
    /// The semi-axis along y, m.
    pub b: f64,
    /// The strain rate A = ȧ/a, 1/s.
    pub rate: f64,
}

/// The exact ellipse from a circle of radius `r` with strain rate `rate0` (A(0); the
/// elliptical drop's u = −σ0 x is A(0) = −σ0) in a well of `omega2`, sampled every `dt`
/// to `end` (classical fourth-order Runge–Kutta at dt/`substeps`).
pub fn ellipse(
    r: f64,
    rate0: f64,
    omega2: f64,
    end: f64,
    dt: f64,
    substeps: usize,
) -> Vec<Ellipse> {
    let start = Ellipse {
        t: 0.0,
        a: r,
        b: r,
        rate: rate0,
    };
    ellipse_between(start, r, omega2, end, dt, substeps)
}

/// [`ellipse`] from the ellipse `start` (of area πr²) for `span` seconds more.
pub fn ellipse_between(
    start: Ellipse,
    r: f64,
    omega2: f64,
    span: f64,
    dt: f64,
    substeps: usize,
) -> Vec<Ellipse> {
    let r2 = r * r;
    let f = |a: f64, k: f64| {
        let b = r2 / a;
        (k * a, (k * k + omega2) * (b * b - a * a) / (a * a + b * b))
    };
    let (mut a, mut k) = (start.a, start.rate);
    let h = dt / substeps as f64;
    let mut out = vec![start];
    let n = (span / dt - 1e-9).ceil().max(0.0) as usize;
    for step in 1..=n {
        for _ in 0..substeps {
            let (a1, k1) = f(a, k);
            let (a2, k2) = f(a + 0.5 * h * a1, k + 0.5 * h * k1);
            let (a3, k3) = f(a + 0.5 * h * a2, k + 0.5 * h * k2);
            let (a4, k4) = f(a + h * a3, k + h * k3);
            a += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
            k += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        out.push(Ellipse {
            t: start.t + step as f64 * dt,
            a,
            b: r2 / a,
            rate: k,
        });
    }
    out
}

/// The period of a periodic signal: the mean time between its successive upward
/// crossings of the level halfway between its least and its largest value (crossings
/// interpolated linearly). NaN with fewer than two such crossings.
pub fn period(s: &Series) -> f64 {
    let lo = s.value.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = s.value.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let level = 0.5 * (lo + hi);
    let mut up = Vec::new();
    for k in 1..s.value.len() {
        let (v0, v1) = (s.value[k - 1] - level, s.value[k] - level);
        if v0 < 0.0 && v1 >= 0.0 {
            up.push(s.t[k - 1] + v0 / (v0 - v1) * (s.t[k] - s.t[k - 1]));
        }
    }
    if up.len() < 2 {
        return f64::NAN;
    }
    (up[up.len() - 1] - up[0]) / (up.len() - 1) as f64
}

#[cfg(test)]
mod ellipse_tests {
    use super::*;

    #[test]
    fn the_free_ellipse_reaches_monaghans_semi_axis() {
        // Monaghan (1994): from the unit circle with σ0 = 100 1/s the semi-major axis is
        // 1.9445 at t = 0.0076 s (his table, four digits)
        let e = ellipse(1.0, -100.0, 0.0, 0.0076, 0.0076 / 100.0, 100);
        let last = e.last().unwrap();
        assert!((last.t - 0.0076).abs() < 1e-15);
        assert!((last.b - 1.9445).abs() < 1e-4, "{last:?}");
        assert!((last.a * last.b - 1.0).abs() < 1e-15);
    }

    #[test]
    fn the_drop_in_a_well_swings_between_the_circle_and_an_ellipse() {
        // The flow's kinetic and potential energy, ½ρ ∫(A² + Ω²)(x² + y²) dA =
        // ρπab(A² + Ω²)(a² + b²)/8, is kept by the ODE (its derivative is 2A times
        // Ȧ(a² + b²) − (A² + Ω²)(b² − a²) = 0). At a turning point A = 0, so with Ω = 1,
        // σ0 = 0.5 and ab = 1: a² + 1/a² = (0.25 + 1)·2 = 2.5, a = 1/√2 or √2.
        let e = ellipse(1.0, -0.5, 1.0, 20.0, 1e-3, 4);
        let lo = e.iter().map(|e| e.a).fold(f64::INFINITY, f64::min);
        let hi = e.iter().map(|e| e.a).fold(0.0, f64::max);
        assert!((lo - 0.5f64.sqrt()).abs() < 1e-6, "{lo}");
        assert!((hi - 2f64.sqrt()).abs() < 1e-6, "{hi}");
        let s = Series {
            t: e.iter().map(|e| e.t).collect(),
            value: e.iter().map(|e| e.a).collect(),
        };
        // and the period from the crossings equals the time between the two minima
        // found by the ODE's own sign changes of A
        let p = period(&s);
        let turns: Vec<f64> = e
            .windows(2)
            .filter(|w| w[0].rate < 0.0 && w[1].rate >= 0.0)
            .map(|w| w[1].t)
            .collect();
        let by_turns = (turns[turns.len() - 1] - turns[0]) / (turns.len() - 1) as f64;
        assert!((p - by_turns).abs() < 2e-3, "{p} {by_turns}");
    }
}
