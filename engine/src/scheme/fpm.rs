//! Finite particle method (Liu, Xie & Liu 2005; Liu & Liu 2006), the paper's FPM-SPH,
//! eqs. (12)–(15). Expanding f_j = f_i + ∇f_i·(x_j − x_i) + O(h²), multiplying by the test
//! functions W_ij and ∇ᵢW_ij and summing over the neighbours gives the (d+1)×(d+1) system
//!
//! ```text
//! ⎡ Σ W_ij V_j        Σ (x_j − x_i)ᵀ W_ij V_j   ⎤ ⎡ f_i  ⎤   ⎡ Σ f_j W_ij V_j   ⎤
//! ⎣ Σ ∇ᵢW_ij V_j      Σ ∇ᵢW_ij (x_j − x_i)ᵀ V_j ⎦ ⎣ ∇f_i ⎦ = ⎣ Σ f_j ∇ᵢW_ij V_j ⎦
//! ```
//!
//! solved for value and gradient together (here in the dimensionless form of
//! [`crate::scheme`]). It reproduces constant and linear fields exactly wherever the matrix
//! is invertible — at boundaries and, with the split, beside discontinuities. The matrix
//! is not symmetric. Falls back to dsph when it is singular or its condition number is
//! above the limit.

use super::{Moments, Solved, solve_system};

/// Solve the ∇W-tested moment system.
#[inline]
pub(crate) fn solve<const F: usize>(mo: &Moments<F>, cond_limit: f64) -> Option<Solved<F>> {
    solve_system(mo, cond_limit)
}
