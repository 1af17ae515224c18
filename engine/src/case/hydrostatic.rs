//! Water at rest in a tank under gravity (Adami, Hu & Adams 2012): the pressure against
//! p = ρ0 g (H − y) in the fluid and at the wall particles under it, the kinetic energy
//! the discretisation leaves once the column has settled, and the free surface's height.
//!
//! The column starts hydrostatic (ρ from the exact pressure, masses ρ × area, so its rest
//! volume is the rectangle's and its surface stays at H): what moves it is the error of
//! the discrete pressure gradient, the walls' extrapolated pressures and the surface's
//! missing neighbours.

use super::{Case, Line, LineValue, Observed, Plot, SeriesMap};
use crate::frame::Metrics;
use crate::scene::{FluidShape, Scene};
use crate::validation;
use std::collections::BTreeMap;

/// A resting column.
pub struct Hydrostatic {
    /// The column's foot and top, m.
    bottom: f64,
    top: f64,
    /// ρ0 and |g|.
    rho: f64,
    g: f64,
}

impl Hydrostatic {
    /// The case of a scene with gravity along −y, walls and one rectangle of fluid standing
    /// on the tank's floor.
    pub fn build(scene: &Scene) -> Result<Box<dyn Case>, String> {
        let f = &scene.file;
        let (Some(g), Some(w)) = (f.physics.gravity, &f.walls) else {
            return Err("hydrostatic_tank needs physics.gravity and [walls]".into());
        };
        if g[0] != 0.0 || g[1] >= 0.0 {
            return Err(format!(
                "hydrostatic_tank needs gravity along −y, not {g:?}"
            ));
        }
        let [FluidShape::Rectangle { min, max, .. }] = f.fluid.as_slice() else {
            return Err("hydrostatic_tank needs one [[fluid]] rectangle".into());
        };
        if min[1] != w.min[1] {
            return Err("the hydrostatic column must stand on the tank's floor".into());
        }
        Ok(Box::new(Hydrostatic {
            bottom: min[1],
            top: max[1],
            rho: f.material.density,
            g: -g[1],
        }))
    }

    fn exact(&self, y: f64) -> f64 {
        self.rho * self.g * (self.top - y)
    }

    fn height(&self) -> f64 {
        self.top - self.bottom
    }
}

/// The distance from x to the rectangle from `min` to `max` (0 inside).
fn distance(x: nalgebra::Vector2<f64>, min: [f64; 2], max: [f64; 2]) -> f64 {
    let dx = (min[0] - x.x).max(x.x - max[0]).max(0.0);
    let dy = (min[1] - x.y).max(x.y - max[1]).max(0.0);
    dx.hypot(dy)
}

impl Case for Hydrostatic {
    fn measure(&mut self, sim: &dyn Observed, m: &mut Metrics) {
        let f = sim.fluid();
        let dx = sim.spacing();
        let scale = self.rho * self.g * self.height();
        let n = f.x.len() as f64;
        let l1 =
            f.x.iter()
                .zip(f.p)
                .map(|(x, p)| (p - self.exact(x.y)).abs())
                .sum::<f64>()
                / n;
        m.set("pressure_l1_error", l1 / scale);
        // the floor's first layer (centres Δx/2 below it) away from the corners, where the
        // fluid above fills the kernel's support
        let (wx, wp) = sim.walls();
        let (lo, hi) =
            f.x.iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                    (a.min(x.x), b.max(x.x))
                });
        let reach = 3.0 * sim.scene().file.method.h_factor * dx;
        let floor: Vec<(f64, f64)> = wx
            .iter()
            .zip(wp)
            .filter(|(x, _)| {
                x.y < self.bottom && x.y > self.bottom - dx && x.x > lo + reach && x.x < hi - reach
            })
            .map(|(x, p)| (*p, self.exact(x.y)))
            .collect();
        if !floor.is_empty() {
            let k = floor.len() as f64;
            let (p, exact) = floor
                .iter()
                .fold((0.0, 0.0), |(a, b), (p, e)| (a + p, b + e));
            m.set("floor_pressure", p / k);
            m.set("floor_pressure_exact", exact / k);
        }
        // the wall particles of the first two layers below the surface, within 2Δx of
        // the column: every kernel's support (2h ≥ 2.6Δx at the smallest h/Δx of the
        // shipped cases) reaches them from the fluid, which the deeper layers' need not
        // (nor a corner's diagonal neighbour, 2.8Δx from the nearest fluid particle,
        // whose pressure no fluid particle sees: the wall model leaves it at 0)
        let wet: Vec<f64> = wx
            .iter()
            .zip(wp)
            .filter(|(x, _)| {
                x.y < self.top && distance(**x, [lo, self.bottom], [hi, self.top]) < 2.0 * dx
            })
            .map(|(x, p)| (p - self.exact(x.y)).abs())
            .collect();
        if !wet.is_empty() {
            m.set(
                "wall_pressure_l1_error",
                wet.iter().sum::<f64>() / wet.len() as f64 / scale,
            );
        }
        let vmax = f.v.iter().map(|v| v.norm()).fold(0.0, f64::max);
        m.set("spurious_speed", vmax / (self.g * self.height()).sqrt());
        if let Some(k) = m.get("kinetic_energy") {
            let mass: f64 = f.mass.iter().sum();
            m.set(
                "spurious_kinetic_energy",
                k / (mass * self.g * self.height()),
            );
        }
        // the gap between the fluid and the floor: each lattice column's lowest particle
        // (away from the side walls), in spacings above the floor (0.5 at the start: the
        // lattice's first row; a wall model that holds the fluid off the walls shows a
        // larger one)
        let mut lowest: BTreeMap<i64, f64> = BTreeMap::new();
        for x in f.x.iter().filter(|x| x.x > lo + reach && x.x < hi - reach) {
            let c = lowest
                .entry((x.x / dx).floor() as i64)
                .or_insert(f64::INFINITY);
            *c = c.min(x.y);
        }
        if !lowest.is_empty() {
            let gap = lowest.values().sum::<f64>() / lowest.len() as f64 - self.bottom;
            m.set("floor_gap", gap / dx);
        }
        // the surface: each lattice column's highest particle, plus Δx/2
        let mut columns: BTreeMap<i64, f64> = BTreeMap::new();
        for x in f.x {
            let c = columns
                .entry((x.x / dx).floor() as i64)
                .or_insert(f64::NEG_INFINITY);
            *c = c.max(x.y);
        }
        let surface = columns.values().sum::<f64>() / columns.len() as f64 + 0.5 * dx - self.bottom;
        m.set("surface_height", surface);
    }

    fn exact_velocity(
        &self,
        _x: nalgebra::Vector2<f64>,
        _t: f64,
    ) -> Option<nalgebra::Vector2<f64>> {
        // at rest
        Some(nalgebra::Vector2::zeros())
    }

    fn exact_pressure(&self, x: nalgebra::Vector2<f64>, _t: f64) -> Option<f64> {
        // the air above the column is at p = 0, as the clamped wall pressure is
        Some(self.exact(x.y).max(0.0))
    }

    fn plots(&self, _sim: &dyn Observed) -> Vec<Plot> {
        vec![
            Plot {
                id: "floor_pressure".into(),
                title: "pressure at the floor's first wall layer, Pa".into(),
                lines: vec![
                    Line::metric(
                        "simulation",
                        "floor wall particles (Pa)",
                        "floor_pressure",
                        1.0,
                    ),
                    Line::metric(
                        "exact",
                        "ρ0 g (H − y) there (Pa)",
                        "floor_pressure_exact",
                        1.0,
                    ),
                ],
            },
            Plot {
                id: "hydrostatic_error".into(),
                title: "pressure error / ρ0 g H".into(),
                lines: vec![
                    Line::metric("fluid", "fluid, L1", "pressure_l1_error", 1.0),
                    Line::metric("walls", "wall particles, L1", "wall_pressure_l1_error", 1.0),
                ],
            },
            Plot {
                id: "surface_height".into(),
                title: "free-surface height, m".into(),
                lines: vec![
                    Line::metric("simulation", "surface height (m)", "surface_height", 1.0),
                    Line::reference("exact", "H (m)", LineValue::Constant(self.height())),
                ],
            },
        ]
    }

    fn validate(&self, series: &SeriesMap, end: f64, out: &mut BTreeMap<String, f64>) {
        let get = |n: &str| series.get(n).cloned().unwrap_or_default();
        // the settled state: the last quarter of the run
        let from = 0.75 * end;
        let tail = |n: &str| validation::tail_mean(&get(n), from);
        out.insert("pressure_l1_error".into(), tail("pressure_l1_error"));
        out.insert(
            "wall_pressure_l1_error".into(),
            tail("wall_pressure_l1_error"),
        );
        let (p, exact) = (tail("floor_pressure"), tail("floor_pressure_exact"));
        out.insert("floor_pressure".into(), p);
        out.insert("floor_pressure_exact".into(), exact);
        out.insert("floor_pressure_relative_error".into(), p / exact - 1.0);
        out.insert(
            "spurious_kinetic_energy".into(),
            tail("spurious_kinetic_energy"),
        );
        out.insert(
            "spurious_speed_max".into(),
            get("spurious_speed")
                .value
                .iter()
                .copied()
                .fold(0.0, f64::max),
        );
        out.insert("floor_gap".into(), tail("floor_gap"));
        let h = tail("surface_height");
        out.insert("surface_height".into(), h);
        out.insert(
            "surface_height_relative_error".into(),
            h / self.height() - 1.0,
        );
    }
}
