//! # sphlab
//!
//! An explorer for smoothed particle hydrodynamics (SPH) and the schemes that repair its
//! consistency: traditional SPH, DSPH (normalised, with the support split at
//! discontinuities), FPM-SPH (finite particle method) and KGF-SPH (kernel-gradient-free),
//! with the cubic spline, quintic spline, Gaussian and Wendland C2 kernels.
//!
//! The engine (kernels, schemes, the search, the terms, scenes, the simulation) is the
//! `sphlab-engine` crate in `engine/`, its modules re-exported here under their names:
//!
//! - [`kernel`]: smoothing kernels W, ∂W/∂r and their normalisation in 1–3 dimensions;
//! - [`scheme`]: the four approximation schemes, their fallback chain and per-particle
//!   consistency error;
//! - [`neighbours`]: the parallel cell-grid neighbour search;
//! - [`scene`]: case files, their validation and particle layouts;
//! - [`physics`]: the weakly-compressible SPH terms, one file each;
//! - [`settings`]: every parameter a user may change while a run goes on, in one place;
//! - [`simulation`]: the stepping engine; [`frame`] and [`fields`]: what it hands to views;
//! - [`case`]: what each case measures, plots and is validated against;
//! - [`session`]: the one stepping loop that the CLI, the panel and the studies drive;
//! - [`sink`]: where frames go (rerun recordings, CSV);
//! - [`diagnostics`]: surge front, column height, droplet curvature and shape;
//! - [`study`]: the paper's 1D consistency study, as a library function;
//! - [`testing`]: what the test suite needs of the machine (a missing tool fails under CI).

#![warn(missing_docs)]

pub mod gui;
pub mod plot;
pub mod session;
pub mod sink;
pub mod study;

// the engine's modules, under the names the program and its users have always used
pub use sphlab_engine::{
    case, colour, diagnostics, fields, frame, kernel, lanes, linalg, load, neighbours, par,
    physics, rng, scene, scheme, settings, simulation, space, testing, validation,
};

pub use fields::{Field, FieldSet};
pub use frame::{Frame, Metrics};
pub use kernel::Kernel;
pub use neighbours::Neighbours;
pub use scene::{Integrator, Scene, SceneError};
pub use scheme::{Approx, Approximation, Cloud, Consistency, Interface, Probe, Scheme};
pub use session::{Command, Session, SessionOptions, Summary};
pub use settings::{Change, Settings};
pub use simulation::{Divergence, Simulation};
