//! Wider vector instructions where the CPU has them, with the same results.
//!
//! The batched pair passes are loops of straight-line arithmetic that the compiler
//! vectorises: for the baseline x86-64 target two f64 lanes (SSE2), with AVX2 four. Each
//! such pass has a twin compiled with AVX2 enabled (`#[target_feature]` on a function
//! into which the pass, `#[inline(always)]`, is inlined), and the caller calls the twin
//! when the CPU has AVX2 ([`avx2`]: checked at run time by the standard library, which
//! caches the answer) and the pass as built otherwise. Only the instruction width
//! changes: every operation is the same IEEE operation on the same operands in the same
//! order (sums are not reassociated, no fused multiply-add is enabled), so the results
//! are identical bit for bit (the pair module's tests compare the passes against the
//! reference passes, and the shipped cases' numbers are unchanged).

/// Does this CPU have AVX2?
#[inline(always)]
pub fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
