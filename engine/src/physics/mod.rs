//! The physics terms of weakly-compressible SPH, one file each. A [`Model`] holds only
//! the terms a scene asks for; each term is timed separately ([`TermTimes`]).
//!
//! Particles are stored fluid first (indices `0..n_fluid`), then fixed boundary
//! particles. Every term loops over the fluid in parallel and reads the neighbour lists
//! (gather, radius κh, uniform h in the engine).

pub mod central;
pub mod continuity;
pub mod eos;
pub mod free_surface;
pub mod gravity;
pub mod pair_table;
pub mod pairs;
pub mod pressure;
pub mod shifting;
pub mod spray;
pub mod surface_tension;
pub mod viscosity;
pub mod walls;

use crate::kernel::Kernel;
use crate::lanes::Backend;
use crate::neighbours::Neighbours;
use crate::scheme::Cloud;
use crate::space::Space;
use nalgebra::Vector2;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Read-only particle fields as the terms see them.
#[derive(Clone, Copy)]
pub struct Fields<'a> {
    /// Positions (fluid, then walls).
    pub x: &'a [Vector2<f64>],
    /// Velocities (walls: 0).
    pub v: &'a [Vector2<f64>],
    /// Densities (walls: from their extrapolated pressure).
    pub rho: &'a [f64],
    /// Pressures.
    pub p: &'a [f64],
    /// Masses (walls: ρ_w V_w).
    pub mass: &'a [f64],
    /// Volumes m/ρ (walls: Δx²).
    pub volume: &'a [f64],
    /// Smoothing length of every particle (uniform in the engine).
    pub h: &'a [f64],
    /// Number of fluid particles; the rest are walls.
    pub n_fluid: usize,
    /// Neighbour lists of all particles.
    pub neighbours: &'a Neighbours,
    /// The kernel.
    pub kernel: Kernel,
    /// The instructions the vector passes run on.
    pub backend: Backend,
    /// The space: open, or periodic (every pair's separation is [`Space::separation`]'s).
    pub space: Space,
}

impl<'a> Fields<'a> {
    /// Is j a fluid particle?
    #[inline]
    pub fn is_fluid(&self, j: usize) -> bool {
        j < self.n_fluid
    }

    /// The particles as the schemes see them (no interfaces: the engine declares none).
    pub fn cloud(&self) -> Cloud<'a, 2> {
        Cloud {
            x: self.x,
            volume: self.volume,
            h: self.h,
            neighbours: self.neighbours,
            interfaces: &[],
            space: self.space,
        }
    }
}

/// The particle arrays behind [`Fields`], fluid first, then walls.
#[derive(Clone, Default)]
pub(crate) struct Particles {
    /// Fluid particles: slots `0..n_fluid`; walls after them.
    pub n_fluid: usize,
    pub x: Vec<Vector2<f64>>,
    pub v: Vec<Vector2<f64>>,
    pub rho: Vec<f64>,
    pub p: Vec<f64>,
    pub mass: Vec<f64>,
    pub volume: Vec<f64>,
    pub hs: Vec<f64>,
}

impl Particles {
    /// The terms' view of the arrays, with this kernel and these neighbour lists.
    /// The fields as the wall update reads them (the pressures, densities and masses of
    /// the fluid particles only) and the wall particles' entries it writes
    /// ([`walls::update`]).
    pub fn wall_update<'a>(
        &'a mut self,
        kernel: Kernel,
        nb: &'a Neighbours,
        backend: Backend,
        space: Space,
    ) -> (Fields<'a>, walls::Out<'a>) {
        let nf = self.n_fluid;
        let (p, p_w) = self.p.split_at_mut(nf);
        let (rho, rho_w) = self.rho.split_at_mut(nf);
        let (mass, mass_w) = self.mass.split_at_mut(nf);
        let f = Fields {
            x: &self.x,
            v: &self.v,
            rho,
            p,
            mass,
            volume: &self.volume,
            h: &self.hs,
            n_fluid: nf,
            neighbours: nb,
            kernel,
            backend,
            space,
        };
        let out = walls::Out {
            p: p_w,
            rho: rho_w,
            mass: mass_w,
            volume: &self.volume[nf..],
            slip: None,
        };
        (f, out)
    }

    /// The terms' view of the arrays, with this kernel, these neighbour lists, this
    /// backend and this space.
    pub fn fields<'a>(
        &'a self,
        kernel: Kernel,
        nb: &'a Neighbours,
        backend: Backend,
        space: Space,
    ) -> Fields<'a> {
        Fields {
            x: &self.x,
            v: &self.v,
            rho: &self.rho,
            p: &self.p,
            mass: &self.mass,
            volume: &self.volume,
            h: &self.hs,
            n_fluid: self.n_fluid,
            neighbours: nb,
            kernel,
            backend,
            space,
        }
    }
}

/// Wall-clock time spent per term, accumulated over a run.
#[derive(Clone, Debug, Default)]
pub struct TermTimes(BTreeMap<&'static str, Duration>);

impl TermTimes {
    /// Time `f` and add it to `term`.
    pub fn time<T>(&mut self, term: &'static str, f: impl FnOnce() -> T) -> T {
        let t = Instant::now();
        let out = f();
        *self.0.entry(term).or_default() += t.elapsed();
        out
    }

    /// Seconds per term.
    pub fn seconds(&self) -> BTreeMap<String, f64> {
        self.0
            .iter()
            .map(|(k, v)| (k.to_string(), v.as_secs_f64()))
            .collect()
    }

    /// Total seconds.
    pub fn total(&self) -> f64 {
        self.0.values().map(Duration::as_secs_f64).sum()
    }
}

/// The terms a scene needs, with their parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// Equation of state.
    pub eos: eos::Tait,
    /// Gravity, if modelled.
    pub gravity: Option<Vector2<f64>>,
    /// A central force, if modelled.
    pub central: Option<central::Central>,
    /// Dynamic viscosity μ, if > 0.
    pub viscosity: Option<f64>,
    /// The laminar viscous term's form.
    pub viscous_form: viscosity::Form,
    /// Artificial-viscosity α, if > 0.
    pub artificial_viscosity: Option<f64>,
    /// δ-SPH coefficient, if > 0.
    pub density_diffusion: Option<f64>,
    /// Surface-tension coefficient σ, if modelled.
    pub surface_tension: Option<f64>,
    /// Fixed boundary particles present.
    pub walls: bool,
    /// What the walls do to the viscous terms.
    pub wall_model: walls::WallModel,
    /// Free-surface pressure condition for corrected pressure gradients.
    pub free_surface_pressure: bool,
}

impl Model {
    /// Names of the terms built, for logs and summaries.
    pub fn term_names(&self) -> Vec<&'static str> {
        let mut v = vec!["eos", "continuity", "pressure"];
        if self.density_diffusion.is_some() {
            v.push("density_diffusion");
        }
        if self.viscosity.is_some() {
            v.push(match self.viscous_form {
                viscosity::Form::MonaghanCleary => "viscosity (monaghan_cleary)",
                viscosity::Form::Morris => "viscosity (morris)",
            });
        }
        if self.artificial_viscosity.is_some() {
            v.push("artificial_viscosity");
        }
        if self.gravity.is_some() {
            v.push("gravity");
        }
        if self.central.is_some() {
            v.push("central");
        }
        if self.surface_tension.is_some() {
            v.push("surface_tension");
        }
        if self.walls {
            v.push(match self.wall_model {
                walls::WallModel::FreeSlip => "walls (free_slip)",
                walls::WallModel::NoSlip => "walls (no_slip)",
                walls::WallModel::Dynamic => "walls (dynamic)",
            });
        }
        v
    }
}

#[cfg(test)]
mod tests;
