//! Scalar diagnostics of a particle state: the dam break's surge front and residual
//! height, and a droplet's surface curvature, interior pressure, perimeter and shape
//! modes. (Per-particle consistency lives in [`crate::scheme::Approximation::consistency`].)

use nalgebra::Vector2;

/// The end of the contiguous run of sorted values starting at the first one: the walk
/// stops at the first gap wider than 2.5 spacings (so spray ahead of the fluid, or a
/// droplet above it, is not counted).
fn contiguous_end(mut v: Vec<f64>, dx: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    let Some(&first) = v.first() else {
        return f64::NAN;
    };
    let mut end = first;
    for &y in &v[1..] {
        if y - end > 2.5 * dx {
            break;
        }
        end = y;
    }
    end
}

/// The surge front: the leading edge of the fluid along the floor — the contiguous run
/// of particles within four spacings of the floor, walked from the wall — plus
/// half a spacing (particles sit at the centres of their cells, so the fluid edge is
/// Δx/2 beyond). `floor_y` is the tank's floor.
pub fn front(x: &[Vector2<f64>], floor_y: f64, dx: f64) -> f64 {
    let v: Vec<f64> = x
        .iter()
        .filter(|p| p.y < floor_y + 4.0 * dx)
        .map(|p| p.x)
        .collect();
    contiguous_end(v, dx) + 0.5 * dx
}

/// The residual column height at the left wall: the top of the contiguous column of
/// particles within two spacings of the wall, walked up from the floor, plus half a
/// spacing.
pub fn column_height(x: &[Vector2<f64>], wall_x: f64, dx: f64) -> f64 {
    let v: Vec<f64> = x
        .iter()
        .filter(|p| p.x < wall_x + 2.0 * dx)
        .map(|p| p.y)
        .collect();
    contiguous_end(v, dx) + 0.5 * dx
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
    /// (1/π)∫ r cos 2θ dθ over the surface particles: the signed mode-2 amplitude, m.
    pub mode2_cos: f64,
    /// |(1/π)∫ r e^{−4iθ} dθ|: the mode-4 amplitude, m.
    pub mode4: f64,
    /// The mode-2 amplitude from the mass distribution: Q/R with the quadrupole
    /// Q = Σ m ((x − c)ₓ² − (x − c)ᵧ²)/Σ m, m (signed; = εR for r = R(1 + ε cos 2θ) to
    /// first order in ε). Every particle enters, not only the flagged surface, so it does
    /// not jump when a particle joins or leaves the surface set.
    pub mode2_quadrupole: f64,
}

/// The centre of mass Σ m x / Σ m.
pub fn centre_of_mass(x: &[Vector2<f64>], mass: &[f64]) -> Vector2<f64> {
    let mt: f64 = mass.iter().sum();
    x.iter()
        .zip(mass)
        .fold(Vector2::zeros(), |c, (x, m)| c + x * *m)
        / mt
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
    let centre = centre_of_mass(x, mass);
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
    let quadrupole = x
        .iter()
        .zip(mass)
        .map(|(x, m)| {
            let d = x - centre;
            m * (d.x * d.x - d.y * d.y)
        })
        .sum::<f64>()
        / mt;
    let mut polar: Vec<(f64, f64)> = (0..x.len())
        .filter(|&i| surface[i])
        .map(|i| {
            let d = x[i] - centre;
            (d.y.atan2(d.x), d.norm())
        })
        .collect();
    polar.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mean_radius = polar.iter().map(|q| q.1).sum::<f64>() / (polar.len().max(1) as f64);
    // Fourier coefficients (1/π)∫ r(θ) e^{−ikθ} dθ by the trapezoid rule over the sorted
    // angles: the surface particles are not evenly spaced in θ, so each is weighted by
    // the angle it spans
    let m = polar.len();
    let span = |k: usize| {
        if m < 3 {
            return 2.0 * std::f64::consts::PI / m.max(1) as f64;
        }
        let prev = polar[(k + m - 1) % m].0;
        let next = polar[(k + 1) % m].0;
        let d = (next - prev).rem_euclid(2.0 * std::f64::consts::PI);
        0.5 * d
    };
    let mode = |k: f64| {
        let (c, s) = polar
            .iter()
            .enumerate()
            .fold((0.0, 0.0), |(c, s), (q, (th, r))| {
                let w = span(q);
                (c + w * r * (k * th).cos(), s + w * r * (k * th).sin())
            });
        (c / std::f64::consts::PI, s / std::f64::consts::PI)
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
        mode2_quadrupole: quadrupole / radius,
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
        // perimeter of r = R(1 + Σ ε_n cos nθ): 2πR(1 + Σ (n² − 1) ε_n²/4 + O(ε⁴)) = 1.009 × 2πR;
        // 0.5% covers the O(ε⁴) terms and the 720-gon
        let want = 2.0 * PI * r0 * (1.0 + 3.0 * 0.01 / 4.0 + 15.0 * 0.0004 / 4.0);
        assert!(
            (d.perimeter / want - 1.0).abs() < 0.005,
            "{} vs {want}",
            d.perimeter
        );
    }

    #[test]
    fn mass_quadrupole_measures_the_mode_2_amplitude() {
        // A uniform fine lattice filling r < R(1 + ε cos 2θ): Q/R = εR(1 + O(ε)) — the
        // next term is (3/2)ε² R (from r⁴ = R⁴(1 + 4ε cos + 6ε² cos² …)), 7.5% of εR at
        // ε = 0.05; the lattice adds O(Δx/R) = 0.5%. Tolerance 10%; a missing 1/R or
        // factor 2 fails by 50% or more.
        let (r0, eps, dx) = (1.0, 0.05, 0.005);
        let mut x = Vec::new();
        let n = (1.2 * r0 / dx) as i64;
        for a in -n..=n {
            for b in -n..=n {
                let p = Vector2::new(a as f64 * dx, b as f64 * dx);
                let th = p.y.atan2(p.x);
                if p.norm() < r0 * (1.0 + eps * (2.0 * th).cos()) {
                    x.push(p + Vector2::new(0.3, 0.7));
                }
            }
        }
        let m = vec![1.0; x.len()];
        let none = vec![false; x.len()];
        let d = droplet(&x, &m, &m, &none, &m, r0);
        let got = d.mode2_quadrupole / (eps * r0);
        assert!((got - 1.0).abs() < 0.1, "{got}");
    }

    #[test]
    fn front_and_height_ignore_spray() {
        // a column of particles along the wall and a sheet along the floor to x = 0.7,
        // plus a droplet far ahead and one high above the column
        let dx = 0.01;
        let mut x: Vec<Vector2<f64>> = (0..100)
            .map(|k| Vector2::new(0.005, 0.005 + k as f64 * dx))
            .collect();
        x.extend((0..70).map(|k| Vector2::new(0.005 + k as f64 * dx, 0.005)));
        x.push(Vector2::new(1.5, 0.005));
        x.push(Vector2::new(0.005, 1.6));
        assert!(
            (front(&x, 0.0, dx) - 0.70).abs() < 1e-12,
            "{}",
            front(&x, 0.0, dx)
        );
        assert!((column_height(&x, 0.0, dx) - 1.0).abs() < 1e-12);
    }
}
