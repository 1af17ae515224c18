//! # sphlab's engine
//!
//! Everything sphlab computes, below the program's session, sinks, studies and panel
//! (the `sphlab` crate, which re-exports these modules under the same names):
//!
//! - [`kernel`]: smoothing kernels W, ∂W/∂r and their normalisation in 1–3 dimensions;
//! - [`scheme`]: the four approximation schemes, their fallback chain and per-particle
//!   consistency error;
//! - [`neighbours`]: the parallel cell-grid neighbour search;
//! - [`lanes`]: one f64 or a vector of them, and the backend a simulation runs on;
//! - [`space`]: where two particles are relative to each other (open or periodic);
//! - [`par`]: the two halves of a loop on threads that do not sleep;
//! - [`physics`]: the weakly-compressible SPH terms, one file each;
//! - [`scene`]: case files, their validation and particle layouts;
//! - [`settings`]: every parameter a user may change while a run goes on, in one place;
//! - [`simulation`]: the stepping engine; [`frame`] and [`fields`]: what it hands to views;
//! - [`case`]: what each case measures, plots and is validated against; [`load`]: a case
//!   read and checked;
//! - [`diagnostics`]: surge front, column height, droplet curvature and shape;
//! - [`validation`]: the reference data and exact solutions the cases are held to;
//! - [`testing`]: what the test suite needs of the machine (a missing tool fails under CI).
//!
//! It depends on no recording or window library: it builds and tests for another CPU
//! (aarch64 in CI) at a fraction of the program's cost.

#![warn(missing_docs)]

pub mod case;
pub mod colour;
pub mod diagnostics;
pub mod fields;
pub mod frame;
pub mod kernel;
pub mod lanes;
pub mod linalg;
pub mod load;
pub mod neighbours;
pub mod par;
pub mod physics;
pub mod rng;
pub mod scene;
pub mod scheme;
pub mod settings;
pub mod simulation;
pub mod space;
pub mod testing;
pub mod validation;

pub use fields::{Field, FieldSet};
pub use frame::{Frame, Metrics};
pub use kernel::Kernel;
pub use neighbours::Neighbours;
pub use scene::{Integrator, Scene, SceneError};
pub use scheme::{Approx, Approximation, Cloud, Consistency, Interface, Probe, Scheme};
pub use settings::{Change, Settings};
pub use simulation::{Divergence, Simulation};
