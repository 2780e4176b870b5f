//! The per-call random number generator: PCG32 seeded from the call's `seed`, so every call is
//! deterministic and independent of threads and call order. A caller may supply the first few
//! uniform numbers itself (`layered_sample_ex`: stratified or QMC numbers for the walk's first
//! decisions); they are served before the seeded stream, so no estimator needs to know.

use rand_core::Rng;
use rand_pcg::Pcg32;

/// SplitMix64 finaliser: decorrelates nearby seeds (0, 1, 2, ...) before they seed PCG.
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// How many caller-supplied numbers a `Sampler` can serve first.
const MAX_PREFIX: usize = 3;

pub struct Sampler {
    pcg: Pcg32,
    /// Caller-supplied uniforms, served in order (`next..len`) before the PCG stream.
    prefix: [f32; MAX_PREFIX],
    next: u8,
    len: u8,
}

impl Sampler {
    pub fn new(seed: u64) -> Self {
        let s = mix64(seed);
        Sampler {
            pcg: Pcg32::new(s, mix64(s ^ 0x5851_F42D_4C95_7F2D)),
            prefix: [0.0; MAX_PREFIX],
            next: 0,
            len: 0,
        }
    }

    /// A sampler whose first `uniform()` calls return `prefix` (each in [0, 1)), then the
    /// stream of `new(seed)`, so the numbers after the prefix do not depend on it.
    pub fn with_prefix(seed: u64, prefix: [f32; MAX_PREFIX]) -> Self {
        Sampler {
            prefix,
            len: MAX_PREFIX as u8,
            ..Self::new(seed)
        }
    }

    /// Uniform in [0, 1).
    #[inline]
    pub fn uniform(&mut self) -> f32 {
        if self.next < self.len {
            let u = self.prefix[self.next as usize];
            self.next += 1;
            return u;
        }
        (self.pcg.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }

    /// 64 random bits, always from the seeded stream (they seed sub-streams, not decisions).
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        (u64::from(self.pcg.next_u32()) << 32) | u64::from(self.pcg.next_u32())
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefix_comes_first_then_the_seeded_stream() {
        let mut plain = Sampler::new(42);
        let mut pre = Sampler::with_prefix(42, [0.25, 0.5, 0.75]);
        assert_eq!(pre.next3(), [0.25, 0.5, 0.75]);
        for _ in 0..8 {
            assert_eq!(pre.uniform().to_bits(), plain.uniform().to_bits());
        }
    }
}
