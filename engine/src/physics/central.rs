//! A central body force, a_i += −Ω² (x_i − c): a harmonic well (the `central_drop`:
//! Monaghan & Rafiee 2013, Antuono et al. 2015). Built only when the scene gives
//! `physics.central`. Its potential energy is ½ Ω² |x − c|² per unit mass.

use nalgebra::Vector2;

/// The well: its centre and Ω².
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Central {
    /// The centre c, m.
    pub centre: Vector2<f64>,
    /// Ω², 1/s².
    pub omega2: f64,
}

impl Central {
    /// The acceleration at x.
    #[inline]
    pub fn at(&self, x: Vector2<f64>) -> Vector2<f64> {
        (x - self.centre) * -self.omega2
    }

    /// The potential energy of a mass m at x, J/m.
    pub fn potential(&self, x: Vector2<f64>, m: f64) -> f64 {
        0.5 * m * self.omega2 * (x - self.centre).norm_squared()
    }
}

/// Add the well's acceleration to every fluid particle's.
pub fn apply(c: Central, x: &[Vector2<f64>], acc: &mut [Vector2<f64>]) {
    for (a, x) in acc.iter_mut().zip(x) {
        *a += c.at(*x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_force_is_minus_the_gradient_of_the_potential() {
        // a central difference of the potential against the force, at points off the axes
        let c = Central {
            centre: Vector2::new(0.3, -0.2),
            omega2: 2.25,
        };
        for x in [Vector2::new(1.0, 0.5), Vector2::new(-0.7, 2.0)] {
            let e = 1e-6;
            let grad = Vector2::new(
                c.potential(x + Vector2::x() * e, 1.0) - c.potential(x - Vector2::x() * e, 1.0),
                c.potential(x + Vector2::y() * e, 1.0) - c.potential(x - Vector2::y() * e, 1.0),
            ) / (2.0 * e);
            assert!((c.at(x) + grad).norm() < 1e-8, "{:?} {:?}", c.at(x), grad);
        }
    }
}
