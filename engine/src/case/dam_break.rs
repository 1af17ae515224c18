//! The collapse of a water column (Martin & Moyce 1952, n² = 2): the surge front along
//! the floor and the residual height at the left wall, against their tables
//! (`assets/reference/`). Their clock reads T = 1.19 at Z = 1.44 by convention (they could
//! not record the release), so the front is compared on that clock
//! ([`crate::validation::dam_break_front_anchored`]) beside the clock from the release and
//! the fitted shift.

use super::{Case, LateReference, Line, LineValue, Observed, Plot, SeriesMap};
use crate::diagnostics;
use crate::frame::Metrics;
use crate::scene::{FluidShape, Scene};
use crate::validation::{self, MARTIN_MOYCE_ANCHOR, MartinMoyce};
use std::collections::BTreeMap;

/// The dam break's column and tank.
pub struct DamBreak {
    /// Column width a, m.
    a: f64,
    /// Column height n²a, m.
    height: f64,
    /// |g|, m/s².
    g: f64,
    /// The tank's floor and left wall (inner faces), m.
    floor: f64,
    left: f64,
    /// The anchored reference has been handed out.
    anchored: bool,
}

impl DamBreak {
    /// The case of a scene: its first fluid block is the column, in a tank, under
    /// gravity.
    pub fn build(scene: &Scene) -> Result<Box<dyn Case>, String> {
        let f = &scene.file;
        let (Some(g), Some(w)) = (f.physics.gravity, &f.walls) else {
            return Err("dam_break needs physics.gravity and [walls]".into());
        };
        let Some(FluidShape::Rectangle { min, max, .. }) = f.fluid.first() else {
            return Err("dam_break needs the first [[fluid]] to be the rectangular column".into());
        };
        Ok(Box::new(DamBreak {
            a: max[0] - min[0],
            height: max[1] - min[1],
            g: nalgebra::Vector2::from(g).norm(),
            floor: w.min[1],
            left: w.min[0],
            anchored: false,
        }))
    }

    /// T = t√(2g/a) per second.
    fn front_clock(&self) -> f64 {
        (2.0 * self.g / self.a).sqrt()
    }
}

impl Case for DamBreak {
    fn measure(&mut self, sim: &dyn Observed, m: &mut Metrics) {
        let (x, dx) = (sim.fluid().x, sim.spacing());
        m.set("front_x", diagnostics::front(x, self.floor, dx) - self.left);
        m.set(
            "column_height",
            diagnostics::column_height(x, self.left, dx) - self.floor,
        );
    }

    fn plots(&self, _sim: &dyn Observed) -> Vec<Plot> {
        let mm = MartinMoyce::n2();
        let (tf, th) = (self.front_clock(), (self.g / self.a).sqrt());
        let front: Vec<(f64, f64)> = mm.front.iter().map(|&(t, z)| (t / tf, z)).collect();
        let height: Vec<(f64, f64)> = mm.height.iter().map(|&(t, h)| (t / th, h)).collect();
        vec![
            Plot {
                id: "surge_front".into(),
                title: "surge front Z = x/a".into(),
                lines: vec![
                    Line::metric(
                        "simulation",
                        "surge front Z = x/a (simulation)",
                        "front_x",
                        1.0 / self.a,
                    ),
                    Line::reference(
                        "martin_moyce_from_release",
                        "Martin & Moyce 1952, n² = 2, with T counted from the release (t = T/√(2g/a))",
                        LineValue::Points(front),
                    ),
                ],
            },
            Plot {
                id: "residual_height".into(),
                title: "residual height H = y/(n²a)".into(),
                lines: vec![
                    Line::metric(
                        "simulation",
                        "residual height H = y/(n²a) (simulation)",
                        "column_height",
                        1.0 / self.height,
                    ),
                    Line::reference(
                        "martin_moyce",
                        "Martin & Moyce 1952, n² = 2 (at t = τ/√(g/a))",
                        LineValue::Points(height),
                    ),
                ],
            },
        ]
    }

    fn late_references(&mut self, series: &SeriesMap) -> Vec<LateReference> {
        if self.anchored {
            return Vec::new();
        }
        let Some(t_anchor) = series
            .get("front_x")
            .and_then(|s| validation::front_reaches(s, self.a, MARTIN_MOYCE_ANCHOR.1))
        else {
            return Vec::new();
        };
        self.anchored = true;
        let tf = self.front_clock();
        let points = MartinMoyce::n2()
            .front
            .iter()
            .map(|&(t, z)| (t_anchor + (t - MARTIN_MOYCE_ANCHOR.0) / tf, z))
            .collect();
        vec![LateReference {
            plot: "surge_front".into(),
            line: Line::reference(
                "martin_moyce",
                "Martin & Moyce 1952, n² = 2, on their clock (T = 1.19 where Z = 1.44)",
                LineValue::Points(points),
            ),
        }]
    }

    fn validate(&self, series: &SeriesMap, _end: f64, out: &mut BTreeMap<String, f64>) {
        let get = |n: &str| series.get(n).cloned().unwrap_or_default();
        let front = get("front_x");
        let (fr, h) =
            validation::dam_break(&front, &get("column_height"), self.a, self.height, self.g);
        let shifted = validation::dam_break_front_shift(&front, self.a, self.g);
        let anchored = validation::dam_break_front_anchored(&front, self.a, self.g);
        validation::dam_break_metrics(fr, h, Some(shifted), anchored, out);
    }
}
