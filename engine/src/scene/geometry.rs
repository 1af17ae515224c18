//! Particles from shapes: fluid on a square lattice or on concentric rings, and the
//! tank's boundary particles.

use super::{FluidShape, Scene, Side};
use nalgebra::Vector2;
use std::f64::consts::PI;

/// Initial particles of a scene: fluid positions with their areas, and wall positions.
#[derive(Clone, Debug, Default)]
pub struct Layout {
    /// Fluid positions.
    pub fluid: Vec<Vector2<f64>>,
    /// Fluid particle areas (Δx² on a lattice; ring elements on discs).
    pub area: Vec<f64>,
    /// Boundary particles (fixed).
    pub walls: Vec<Vector2<f64>>,
    /// Their prescribed velocities (zero but on a moving side).
    pub wall_velocity: Vec<Vector2<f64>>,
    /// Layers of boundary particles (0 without walls).
    pub layers: usize,
}

/// Wall layers: enough for the widest support any kernel may be switched to (3h).
pub fn wall_layers(h_factor: f64) -> usize {
    (3.0 * h_factor).ceil() as usize
}

impl Scene {
    /// Build the initial particle layout.
    pub fn layout(&self, dx: f64, h_factor: f64) -> Layout {
        let mut out = Layout::default();
        for shape in &self.file.fluid {
            match shape {
                FluidShape::Rectangle {
                    min,
                    max,
                    perturb,
                    seed,
                } => {
                    let nx = ((max[0] - min[0]) / dx).round() as usize;
                    let ny = ((max[1] - min[1]) / dx).round() as usize;
                    let (ddx, ddy) = ((max[0] - min[0]) / nx as f64, (max[1] - min[1]) / ny as f64);
                    let mut rng = crate::rng::SplitMix64::new(*seed);
                    let space = self.space();
                    for a in 0..nx {
                        for b in 0..ny {
                            let mut p = Vector2::new(
                                min[0] + (a as f64 + 0.5) * ddx,
                                min[1] + (b as f64 + 0.5) * ddy,
                            );
                            if *perturb > 0.0 {
                                // the jitter, kept in a periodic box
                                let mut shift = || rng.uniform(-perturb, *perturb);
                                p += Vector2::new(shift() * ddx, shift() * ddy);
                                p = space.wrap(p);
                            }
                            out.fluid.push(p);
                            out.area.push(ddx * ddy);
                        }
                    }
                }
                FluidShape::Circle {
                    centre,
                    radius,
                    amplitude,
                    mode,
                } => {
                    // rings of width dr at radii (k + ½)dr, each with round(2πr/dx) particles;
                    // a perturbed disc maps r → r(1 + a cos nθ), whose area element scales
                    // by (1 + a cos nθ)²
                    let c = Vector2::from(*centre);
                    let rings = (radius / dx).round().max(1.0) as usize;
                    let dr = radius / rings as f64;
                    for k in 0..rings {
                        let r = (k as f64 + 0.5) * dr;
                        let m = ((2.0 * PI * r / dx).round() as usize).max(1);
                        let ring_area = 2.0 * PI * r * dr / m as f64;
                        let phase = if k % 2 == 0 { 0.0 } else { 0.5 };
                        for q in 0..m {
                            let th = 2.0 * PI * (q as f64 + phase) / m as f64;
                            let s = 1.0 + amplitude * (*mode as f64 * th).cos();
                            out.fluid
                                .push(c + Vector2::new(th.cos(), th.sin()) * (r * s));
                            out.area.push(ring_area * s * s);
                        }
                    }
                }
            }
        }
        if let Some(w) = &self.file.walls {
            let layers = wall_layers(h_factor);
            out.layers = layers;
            let nx = ((w.max[0] - w.min[0]) / dx).round() as usize;
            let ny = ((w.max[1] - w.min[1]) / dx).round() as usize;
            let ddx = (w.max[0] - w.min[0]) / nx as f64;
            let ddy = (w.max[1] - w.min[1]) / ny as f64;
            let x0 = w.min[0];
            let y0 = w.min[1];
            let l = layers as i64;
            let (nx, ny) = (nx as i64, ny as i64);
            // along a periodic axis the walls run the box's length and no further (their
            // images continue them); elsewhere they reach `layers` past the box's
            // corners, so that a support at the box's ends is filled
            let periodic = self.space().period.map(|p| p.is_some());
            let columns = if periodic[0] { 0..nx } else { -l..nx + l };
            let rows = (if w.has(Side::Bottom) { -l } else { 0 })..(if w.has(Side::Top) {
                ny + l
            } else {
                ny
            });
            for a in columns {
                for b in rows.clone() {
                    // the sides a particle outside the box lies beyond, across first
                    let beyond = [
                        (b < 0, Side::Bottom),
                        (b >= ny, Side::Top),
                        (a < 0, Side::Left),
                        (a >= nx, Side::Right),
                    ];
                    let Some(side) = beyond
                        .into_iter()
                        .filter(|(out, _)| *out)
                        .map(|(_, s)| s)
                        .find(|s| w.has(*s))
                    else {
                        continue;
                    };
                    let p = Vector2::new(x0 + (a as f64 + 0.5) * ddx, y0 + (b as f64 + 0.5) * ddy);
                    out.walls.push(p);
                    out.wall_velocity.push(w.velocity_of(side));
                }
            }
        }
        out
    }
}
