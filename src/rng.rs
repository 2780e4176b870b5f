//! The per-call random number generator: PCG32 seeded from the call's `seed`, so every call is
//! deterministic and independent of threads and call order.

use rand_core::Rng;
use rand_pcg::Pcg32;

/// SplitMix64 finaliser: decorrelates nearby seeds (0, 1, 2, ...) before they seed PCG.
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

pub struct Sampler(Pcg32);

impl Sampler {
    pub fn new(seed: u64) -> Self {
        let s = mix64(seed);
        Sampler(Pcg32::new(s, mix64(s ^ 0x5851_F42D_4C95_7F2D)))
    }

    /// Uniform in [0, 1).
    #[inline]
    pub fn uniform(&mut self) -> f32 {
        (self.0.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }

    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        (u64::from(self.0.next_u32()) << 32) | u64::from(self.0.next_u32())
    }

    #[inline]
    pub fn next2(&mut self) -> [f32; 2] {
        [self.uniform(), self.uniform()]
    }

    #[inline]
    pub fn next3(&mut self) -> [f32; 3] {
        [self.uniform(), self.uniform(), self.uniform()]
    }
}
