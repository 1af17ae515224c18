//! # sphlab
//!
//! An explorer for smoothed particle hydrodynamics (SPH) and the schemes that repair its
//! consistency: traditional SPH, DSPH (normalised, with the support split at
//! discontinuities), FPM-SPH (finite particle method) and KGF-SPH (kernel-gradient-free),
//! with the cubic spline, quintic spline, Gaussian and Wendland C2 kernels.
//!
//! - [`kernel`]: smoothing kernels W, ∂W/∂r and their normalisation in 1–3 dimensions;
//! - [`scheme`]: the four approximation schemes, their fallback chain and per-particle
//!   consistency error;
//! - [`neighbours`]: the parallel cell-grid neighbour search;
//! - [`study`]: the paper's 1D consistency study, as a library function.

#![warn(missing_docs)]

pub mod kernel;
pub mod linalg;
pub mod neighbours;
pub mod plot;
pub mod rng;
pub mod scheme;
pub mod study;

pub use kernel::Kernel;
pub use neighbours::Neighbours;
pub use scheme::{Approx, Approximation, Cloud, Consistency, Interface, Scheme};
