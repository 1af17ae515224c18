//! Scalar diagnostics of a particle state: the dam break's surge front and residual
//! height, and a droplet's surface curvature, interior pressure, perimeter and shape
//! modes. (Per-particle consistency lives in [`crate::scheme::Approximation::consistency`].)

use nalgebra::Vector2;

/// The surge front: the rightmost fluid particle plus half a spacing (particles sit at
/// the centres of their cells, so the fluid edge is Δx/2 beyond).
pub fn front(x: &[Vector2<f64>], dx: f64) -> f64 {
    x.iter().map(|p| p.x).fold(f64::NEG_INFINITY, f64::max) + 0.5 * dx
}

/// The residual column height at the left wall: the highest particle within two
/// spacings of the wall, plus half a spacing.
pub fn column_height(x: &[Vector2<f64>], wall_x: f64, dx: f64) -> f64 {
    x.iter()
        .filter(|p| p.x < wall_x + 2.0 * dx)
        .map(|p| p.y)
        .fold(f64::NEG_INFINITY, f64::max)
        + 0.5 * dx
}

/// Droplet diagnostics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Droplet {
    /// Centre of mass.
    pub centre: Vector2<f64>,
    /// Mean curvature over free-surface particles where it was computed, 1/m.
    pub mean_curvature: f64,
    /// Standard deviation of that curvature, 1/m.
    pub curvature_std: f64,
    /// Mean pressure within R/2 of the centre, Pa.
    pub interior_pressure: f64,
    /// Perimeter of the polygon through the free-surface particles ordered by angle, m.
    pub perimeter: f64,
    /// Mean distance of the surface particles from the centre, m.
    pub mean_radius: f64,
    /// (2/N) Σ r_k cos 2θ_k over the surface particles: the signed mode-2 amplitude, m.
    pub mode2_cos: f64,
    /// |(2/N) Σ r_k e^{−4iθ_k}|: the mode-4 amplitude, m.
    pub mode4: f64,
}

/// Diagnose a drop. `radius` is its equivalent radius (for the interior region).
pub fn droplet(
    x: &[Vector2<f64>],
    mass: &[f64],
    p: &[f64],
    surface: &[bool],
    curvature: &[f64],
    radius: f64,
) -> Droplet {
    let mt: f64 = mass.iter().sum();
    let centre = x
        .iter()
        .zip(mass)
        .fold(Vector2::zeros(), |c, (x, m)| c + x * *m)
        / mt;
    let ks: Vec<f64> = (0..x.len())
        .filter(|&i| surface[i] && curvature[i].is_finite())
        .map(|i| curvature[i])
        .collect();
    let (mean_curvature, curvature_std) = mean_std(&ks);
    let inner: Vec<f64> = (0..x.len())
        .filter(|&i| (x[i] - centre).norm() < 0.5 * radius)
        .map(|i| p[i])
        .collect();
    let interior_pressure = mean_std(&inner).0;
    let mut polar: Vec<(f64, f64)> = (0..x.len())
        .filter(|&i| surface[i])
        .map(|i| {
            let d = x[i] - centre;
            (d.y.atan2(d.x), d.norm())
        })
        .collect();
    polar.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n = polar.len() as f64;
    let mean_radius = polar.iter().map(|q| q.1).sum::<f64>() / n.max(1.0);
    let mode = |k: f64| {
        let (c, s) = polar.iter().fold((0.0, 0.0), |(c, s), (th, r)| {
            (c + r * (k * th).cos(), s + r * (k * th).sin())
        });
        (2.0 * c / n.max(1.0), 2.0 * s / n.max(1.0))
    };
    let mode2_cos = mode(2.0).0;
    let (c4, s4) = mode(4.0);
    let mut perimeter = 0.0;
    for k in 0..polar.len() {
        let (t1, r1) = polar[k];
        let (t2, r2) = polar[(k + 1) % polar.len()];
        let a = Vector2::new(r1 * t1.cos(), r1 * t1.sin());
        let b = Vector2::new(r2 * t2.cos(), r2 * t2.sin());
        perimeter += (b - a).norm();
    }
    Droplet {
        centre,
        mean_curvature,
        curvature_std,
        interior_pressure,
        perimeter,
        mean_radius,
        mode2_cos,
        mode4: (c4 * c4 + s4 * s4).sqrt(),
    }
}

/// Mean and (population) standard deviation; NaN for an empty slice.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn droplet_modes_and_perimeter_of_a_known_shape() {
        // surface points r = R(1 + 0.1 cos 2θ) + 0.02R cos 4θ, interior empty
        let r0 = 2.0;
        let n = 720;
        let mut x = Vec::new();
        for k in 0..n {
            let th = 2.0 * PI * k as f64 / n as f64;
            let r = r0 * (1.0 + 0.1 * (2.0 * th).cos() + 0.02 * (4.0 * th).cos());
            x.push(Vector2::new(1.0 + r * th.cos(), -3.0 + r * th.sin()));
        }
        let m = vec![1.0; n];
        let p = vec![5.0; n];
        let s = vec![true; n];
        let k = vec![0.5; n];
        let d = droplet(&x, &m, &p, &s, &k, r0);
        assert!((d.centre - Vector2::new(1.0, -3.0)).norm() < 1e-3);
        assert!((d.mode2_cos - 0.2).abs() < 2e-3, "{}", d.mode2_cos);
        assert!((d.mode4 - 0.04).abs() < 2e-3, "{}", d.mode4);
        assert!((d.mean_radius - r0).abs() < 1e-2);
        assert_eq!(d.mean_curvature, 0.5);
        assert_eq!(d.curvature_std, 0.0);
        // perimeter of a near-circle: 2πR(1 + small) — within 1%
        assert!((d.perimeter / (2.0 * PI * r0) - 1.0).abs() < 0.01, "{}", d.perimeter);
    }

    #[test]
    fn front_and_height() {
        let x = vec![Vector2::new(0.005, 0.995), Vector2::new(0.7, 0.005), Vector2::new(0.05, 2.0)];
        assert!((front(&x, 0.01) - 0.705).abs() < 1e-12);
        assert!((column_height(&x, 0.0, 0.01) - 1.0).abs() < 1e-12);
    }
}
