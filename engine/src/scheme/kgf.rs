//! Kernel-gradient-free SPH (Huang, Lei, Liu & Zhang 2015), the paper's KGF-SPH,
//! eqs. (16)–(17). As FPM, but with the test functions W_ij and (x_j − x_i) W_ij, so no
//! kernel gradient is needed and the moment matrix is symmetric:
//!
//! ```text
//! ⎡ Σ W_ij V_j               Σ (x_j − x_i)ᵀ W_ij V_j             ⎤ ⎡ f_i  ⎤   ⎡ Σ f_j W_ij V_j             ⎤
//! ⎣ Σ (x_j − x_i) W_ij V_j   Σ (x_j − x_i)(x_j − x_i)ᵀ W_ij V_j ⎦ ⎣ ∇f_i ⎦ = ⎣ Σ f_j (x_j − x_i) W_ij V_j ⎦
//! ```
//!
//! It is a weighted least-squares fit of a linear function with weights W_ij V_j, so it
//! reproduces linear fields exactly wherever the matrix is invertible, and it works with
//! any kernel, even one whose gradient is poor. Falls back to dsph (built with ∇W tests)
//! when the matrix is singular or its condition number is above the limit.

use super::{Moments, Solved, solve_system};

/// Solve the ξW-tested (symmetric) moment system.
#[inline]
pub(crate) fn solve<const F: usize>(mo: &Moments<F>, cond_limit: f64) -> Option<Solved<F>> {
    solve_system(mo, cond_limit)
}
