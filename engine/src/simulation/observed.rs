//! The simulation seen by its case ([`crate::case::Observed`]).

use super::Simulation;
use crate::case;
use crate::scene::Scene;

/// A simulation as a case's view of a run (what the session hands its case).
impl case::Observed for Simulation {
    fn time(&self) -> f64 {
        Simulation::time(self)
    }
    fn spacing(&self) -> f64 {
        self.settings().spacing
    }
    fn fluid(&self) -> crate::frame::FluidView<'_> {
        Simulation::fluid(self)
    }
    fn scene(&self) -> &Scene {
        Simulation::scene(self)
    }
    fn walls(&self) -> (&[nalgebra::Vector2<f64>], &[f64]) {
        (Simulation::walls(self).as_slice(), self.wall_pressures())
    }
    fn term_accelerations(&self) -> Vec<(&'static str, Vec<nalgebra::Vector2<f64>>)> {
        Simulation::term_accelerations(self)
    }
}
