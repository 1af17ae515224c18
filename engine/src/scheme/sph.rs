//! Traditional SPH (Gingold & Monaghan 1977; Lucy 1977), the paper's eqs. (3)–(4):
//!
//! ```text
//! ⟨f⟩_i   = Σ_j f_j W_ij V_j
//! ⟨∇f⟩_i  = Σ_j f_j ∇ᵢW_ij V_j
//! ```
//!
//! Nothing is inverted, so sph never fails and is the end of every fallback chain. It is
//! zeroth-order consistent only where the support is full and the particles regular
//! (Σ W V = 1, Σ ∇W V = 0): at a free boundary or a cut support ⟨1⟩ ≈ ½ in 1D.
//! This is the plain form used for field approximation; the engine's pressure force
//! uses its symmetric conservative variant.

use super::{Moments, Solved};

/// Read value and h-scaled gradient straight off the right-hand sides.
#[inline]
pub(crate) fn solve<const F: usize>(mo: &Moments<F>) -> Solved<F> {
    Solved { u: mo.b, cond: 1.0 }
}
