//! Tait equation of state for weakly-compressible SPH (Monaghan 1994; Batchelor 1967):
//!
//! ```text
//! p = B [(ρ/ρ0)^γ − 1] + p_b,   B = ρ0 c0² / γ,   γ = 7
//! ```
//!
//! with an optional background pressure p_b (0 unless the scene gives one): a periodic
//! flow's pressure is defined up to a constant, and a positive p_b keeps the symmetric
//! pressure force from pulling particles into clumps where the flow's own pressure is
//! negative (the tensile instability).
//!
//! c0 is the artificial sound speed: ≥ 10× the fastest flow speed keeps density
//! variations near 1% (|Δρ/ρ0| ≈ Ma²).

/// The Tait equation of state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tait {
    /// Rest density ρ0.
    pub rho0: f64,
    /// Sound speed c0.
    pub c0: f64,
    /// Background pressure p_b, Pa.
    pub background: f64,
}

impl Tait {
    /// The exponent γ (water's).
    pub const GAMMA: f64 = 7.0;

    /// The equation of state of rest density `rho0` and sound speed `c0`.
    pub fn new(rho0: f64, c0: f64) -> Self {
        Tait {
            rho0,
            c0,
            background: 0.0,
        }
    }

    /// This equation of state with the background pressure `p_b`.
    pub fn with_background(self, p_b: f64) -> Self {
        Tait {
            background: p_b,
            ..self
        }
    }

    /// B = ρ0 c0²/γ.
    #[inline]
    pub fn b(&self) -> f64 {
        self.rho0 * self.c0 * self.c0 / Self::GAMMA
    }

    /// p(ρ).
    #[inline]
    pub fn pressure(&self, rho: f64) -> f64 {
        let r = rho / self.rho0;
        // (ρ/ρ0)^7 in four multiplications, (r²)²·(r·r²) (the products of `powi(7)`'s
        // expansion). With γ a field and `powf` for other values, LLVM vectorised loops
        // that call this by evaluating both branches for every particle and keeping one:
        // a `pow` call per particle (measured: the two-thread halves' second kick and
        // fluid packing did, the sph step 6.6% more instructions than on one thread;
        // after an unrelated change the one-thread loop did too, its step 4% slower)
        let r2 = r * r;
        let rg = (r2 * r2) * (r * r2);
        self.b() * (rg - 1.0) + self.background
    }

    /// ρ(p), the inverse; pressures below p_b − B (tension beyond the model) give
    /// ρ → 0⁺.
    #[inline]
    pub fn density(&self, p: f64) -> f64 {
        self.rho0
            * (1.0 + (p - self.background) / self.b())
                .max(1e-12)
                .powf(1.0 / Self::GAMMA)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_and_linearisation() {
        let e = Tait::new(1000.0, 40.0);
        for rho in [970.0, 1000.0, 1013.0] {
            assert!((e.density(e.pressure(rho)) - rho).abs() < 1e-9);
        }
        // dp/dρ at ρ0 is c0² (the definition of the sound speed)
        let d = 1e-4;
        let slope = (e.pressure(1000.0 + d) - e.pressure(1000.0 - d)) / (2.0 * d);
        assert!((slope / 1600.0 - 1.0).abs() < 1e-8);
        assert_eq!(e.pressure(1000.0), 0.0);
    }
}
