//! A tiny seeded generator (SplitMix64, Steele, Lea & Flood 2014) so that jittered
//! particle sets are reproducible from a seed without a random-number dependency.

/// SplitMix64: 64-bit state, passes BigCrush, one multiply-xorshift chain per draw.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform on [0, 1), 53 bits.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform on [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_published_sequence() {
        // the first five outputs for seed 1234567, as the published reference
        // implementation gives them (the Rosetta Code task "Pseudo-random
        // numbers/Splitmix64", from Vigna's C code)
        let mut r = SplitMix64::new(1234567);
        let want: [u64; 5] = [
            6457827717110365317,
            3203168211198807973,
            9817491932198370423,
            4593380528125082431,
            16408922859458223821,
        ];
        for w in want {
            assert_eq!(r.next_u64(), w);
        }
        // unit() keeps the top 53 bits: the first draw of that seed is
        // 6457827717110365317 >> 11 = 3153236189995295 over 2^53
        let u = SplitMix64::new(1234567).unit();
        assert_eq!(u, 3153236189995295.0 / 9007199254740992.0);
        // mean of 1e5 uniforms: σ = 1/√(12·1e5) ≈ 9e-4, so 5e-3 is > 5σ
        let mut r = SplitMix64::new(1);
        let m: f64 = (0..100_000).map(|_| r.unit()).sum::<f64>() / 1e5;
        assert!((m - 0.5).abs() < 5e-3, "{m}");
    }
}
