//! Studies: library functions first, CLI subcommands second.
//!
//! - [`consistency`]: the paper's 1D zeroth- and first-order consistency study.

pub mod consistency;
