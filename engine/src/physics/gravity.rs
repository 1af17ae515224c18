//! A uniform body force: a_i += g. Built only when the scene gives `physics.gravity`.

use nalgebra::Vector2;

/// Add g to every fluid acceleration.
pub fn apply(g: Vector2<f64>, acc: &mut [Vector2<f64>]) {
    for a in acc {
        *a += g;
    }
}
