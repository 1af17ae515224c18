//! Where two particles are relative to each other: the one place a pair's separation
//! x_i − x_j is formed, for every pair loop, the neighbour search and the schemes, so that
//! a change of the space (a periodic box's minimum image) is a change here.
//!
//! A [`Space`] is open, or periodic along x, y or both with the box's lengths: the
//! separation along a periodic axis is the minimum image, d − L where d > L/2 and d + L
//! where d < −L/2 (positions are kept inside the box, so |d| < L and one image is enough),
//! written as two selects so that every lane width gives the same bits. Along an open axis
//! it is the plain difference: an open space's separations are those of before the hook
//! had a space.

use crate::lanes::Lane;
use nalgebra::{SVector, Vector2};

/// The space the particles live in: open, or periodic along some axes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Space {
    /// Per axis, the periodic box's lower corner and length (None: open).
    pub period: [Option<Period>; 2],
}

/// One periodic axis: the box [low, low + length).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Period {
    /// The box's lower edge, m.
    pub low: f64,
    /// Its length L, m.
    pub length: f64,
}

impl Period {
    /// The minimum image of a separation d along this axis, in lanes.
    #[inline(always)]
    pub fn image<L: Lane>(&self, d: L) -> L {
        let l = d.splat(self.length);
        let half = d.splat(0.5 * self.length);
        d - l.where_positive(d - half) + l.where_positive(-half - d)
    }

    /// x moved into the box [low, low + L) by whole lengths (inside: x itself).
    #[inline]
    pub fn wrap(&self, x: f64) -> f64 {
        let hi = self.low + self.length;
        if x >= self.low && x < hi {
            return x;
        }
        let y = x - ((x - self.low) / self.length).floor() * self.length;
        // the subtraction can round onto an edge
        if y >= hi {
            y - self.length
        } else if y < self.low {
            self.low
        } else {
            y
        }
    }
}

impl Space {
    /// No periodic axis.
    pub const OPEN: Space = Space { period: [None; 2] };

    /// Is any axis periodic?
    #[inline]
    pub fn is_periodic(&self) -> bool {
        self.period.iter().any(Option::is_some)
    }

    /// This space for a particle at `x` whose pairs reach `reach` (its kernel's support):
    /// the open space where it is farther than that from every periodic side. There a
    /// pair across a side is beyond the support by its minimum image too, and its plain
    /// difference is longer still, so the pair contributes nothing either way: the
    /// bulk's pairs skip the image's selects.
    #[inline(always)]
    pub fn around(&self, x: Vector2<f64>, reach: f64) -> &Space {
        let near = |k: usize, v: f64| {
            self.period[k].is_some_and(|p| v - p.low < reach || p.low + p.length - v < reach)
        };
        if near(0, x.x) || near(1, x.y) {
            self
        } else {
            &Space::OPEN
        }
    }

    /// x_i − x_j (the minimum image along the periodic axes), in lanes.
    #[inline(always)]
    pub fn separation<L: Lane>(&self, xi: [L; 2], xj: [L; 2]) -> [L; 2] {
        let mut d = separation(xi, xj);
        for (d, p) in d.iter_mut().zip(&self.period) {
            if let Some(p) = p {
                *d = p.image(*d);
            }
        }
        d
    }

    /// x_i − x_j (the minimum image along the periodic axes).
    #[inline(always)]
    pub fn separation_of(&self, xi: Vector2<f64>, xj: Vector2<f64>) -> Vector2<f64> {
        let [x, y] = self.separation([xi.x, xi.y], [xj.x, xj.y]);
        Vector2::new(x, y)
    }

    /// x_i − x_j in D dimensions (the minimum image along the periodic axes among the
    /// first two): the schemes' clouds, in 1D and 2D.
    #[inline(always)]
    pub fn separation_in<const D: usize>(
        &self,
        xi: &SVector<f64, D>,
        xj: &SVector<f64, D>,
    ) -> SVector<f64, D> {
        let mut d = xi - xj;
        for (k, p) in self.period.iter().enumerate().take(D) {
            if let Some(p) = p {
                d[k] = p.image(d[k]);
            }
        }
        d
    }

    /// x moved into the box along the periodic axes.
    #[inline]
    pub fn wrap(&self, x: Vector2<f64>) -> Vector2<f64> {
        let mut x = x;
        for (k, p) in self.period.iter().enumerate() {
            if let Some(p) = p {
                x[k] = p.wrap(x[k]);
            }
        }
        x
    }
}

impl Space {
    /// The copies of the particles at `x` that lie within `reach` outside the box (each
    /// particle's images across the sides and corners it is within `reach` of), and for
    /// each the index of its particle: what a neighbour search adds to find the pairs
    /// across the sides ([`crate::neighbours::Neighbours::fold_images`]).
    pub fn images(&self, x: &[Vector2<f64>], reach: f64) -> (Vec<Vector2<f64>>, Vec<u32>) {
        let (mut at, mut of) = (Vec::new(), Vec::new());
        // per axis the shifts that bring a copy within reach of the box: 0 always
        let shifts = |k: usize, v: f64| -> [Option<f64>; 3] {
            match self.period[k] {
                None => [Some(0.0), None, None],
                Some(p) => [
                    Some(0.0),
                    (v - p.low < reach).then_some(p.length),
                    (p.low + p.length - v <= reach).then_some(-p.length),
                ],
            }
        };
        for (i, q) in x.iter().enumerate() {
            for sx in shifts(0, q.x).into_iter().flatten() {
                for sy in shifts(1, q.y).into_iter().flatten() {
                    if sx != 0.0 || sy != 0.0 {
                        at.push(Vector2::new(q.x + sx, q.y + sy));
                        of.push(i as u32);
                    }
                }
            }
        }
        (at, of)
    }
}

/// x_i − x_j in an open space, in lanes.
#[inline(always)]
pub fn separation<L: Lane>(xi: [L; 2], xj: [L; 2]) -> [L; 2] {
    [xi[0] - xj[0], xi[1] - xj[1]]
}

/// x_i − x_j in an open space.
#[inline(always)]
pub fn separation_of(xi: Vector2<f64>, xj: Vector2<f64>) -> Vector2<f64> {
    Space::OPEN.separation_of(xi, xj)
}

/// |x|², in lanes.
#[inline(always)]
pub fn norm2<L: Lane>(x: [L; 2]) -> L {
    x[0] * x[0] + x[1] * x[1]
}

/// x_i − x_j in D dimensions in an open space (the schemes' clouds, 1D and 2D).
#[inline(always)]
pub fn separation_in<const D: usize>(
    xi: &SVector<f64, D>,
    xj: &SVector<f64, D>,
) -> SVector<f64, D> {
    xi - xj
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_minimum_image_is_the_nearest_copy() {
        // against a brute force over the copies x_j + kL, k = −1, 0, 1, on a box that does
        // not start at 0; the open axis keeps the plain difference
        let s = Space {
            period: [
                Some(Period {
                    low: -0.3,
                    length: 1.0,
                }),
                None,
            ],
        };
        let pts = [-0.3, -0.29, 0.0, 0.19, 0.2, 0.21, 0.69999];
        for &a in &pts {
            for &b in &pts {
                let d = s.separation_of(Vector2::new(a, a), Vector2::new(b, b));
                let nearest = [-1.0, 0.0, 1.0]
                    .iter()
                    .map(|k| a - (b + k))
                    .min_by(|u: &f64, v: &f64| u.abs().total_cmp(&v.abs()))
                    .unwrap();
                // at exactly half a box both copies are nearest
                assert!(
                    (d.x.abs() - nearest.abs()).abs() < 1e-15,
                    "{a} {b}: {} {nearest}",
                    d.x
                );
                let k = (a - b - d.x) / 1.0;
                assert!((k - k.round()).abs() < 1e-12, "{a} {b}: {}", d.x);
                assert!(d.x.abs() <= 0.5 + 1e-15);
                assert_eq!(d.y, a - b);
            }
        }
        assert_eq!(
            Space::OPEN
                .separation_of(Vector2::new(3.0, 1.0), Vector2::new(-2.0, 0.5))
                .x,
            5.0
        );
    }

    #[test]
    fn wrapping_keeps_a_position_in_the_box() {
        let p = Period {
            low: -0.3,
            length: 1.0,
        };
        for x in [-0.3, -0.31, 0.7, 0.70001, 2.9, -5.4, 0.1, 0.69999999999] {
            let w = p.wrap(x);
            assert!((-0.3..0.7).contains(&w), "{x} -> {w}");
            let k = (x - w) / p.length;
            assert!((k - k.round()).abs() < 1e-9, "{x} -> {w}");
        }
        // inside: untouched, bit for bit
        assert_eq!(p.wrap(0.123456789).to_bits(), 0.123456789f64.to_bits());
    }
}
