//! The exponential of an RGB triple in one pass (`exp3`): chromatic transmittances are most of
//! the exponentials a path evaluates, and three calls into libm cost more than one pass over
//! the three lanes (measured with callgrind: 4-7% of the instructions of a path through a
//! chromatic slab, the coffee machine's 6.7%, for the default estimator and the random walk
//! alike). Cody-Waite range reduction to |r| <= ln 2 / 2 and a degree-6 polynomial for
//! e^r (the published coefficients of Cephes' `expf`, a minimax fit), then an exact scale by
//! 2^n built from its exponent bits.

use crate::Rgb;

/// Largest argument range handled in the fast pass: 2^n stays a normal float and the result
/// below `f32::MAX`. Arguments outside it (and NaN) go to libm lane by lane.
const LO: f32 = -87.0;
const HI: f32 = 88.0;

/// `e^x` per channel, within 2 ulp of the correctly rounded value (`tests::matches_f64_exp`);
/// exactly 1 at 0, 0 at -inf, NaN for NaN.
#[inline]
pub fn exp3(x: Rgb) -> Rgb {
    if !(x.cmpge(Rgb::splat(LO)).all() && x.cmple(Rgb::splat(HI)).all()) {
        return x.exp();
    }
    pass(x)
}

/// The fast pass over `[LO, HI]`, in SSE2's four lanes (the fourth unused): x86-64 always has
/// them, and glam's `Vec3A` is one.
#[cfg(target_arch = "x86_64")]
#[inline]
fn pass(x: Rgb) -> Rgb {
    use core::arch::x86_64::{
        __m128, _mm_add_epi32, _mm_castsi128_ps, _mm_cvtps_epi32, _mm_set1_epi32, _mm_slli_epi32,
    };
    use glam::Vec3A;
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    // ln 2 split so that `n * LN2_HI` is exact for the n of [LO, HI] (few mantissa bits).
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    const { assert!(LN2_HI == 355.0 / 512.0) };
    // 1.5 * 2^23: adding and subtracting it rounds to the nearest integer (|x| < 2^22).
    const ROUND: f32 = 12_582_912.0;
    let x = Vec3A::from(x);
    let n = (x * LOG2E + Vec3A::splat(ROUND)) - Vec3A::splat(ROUND);
    let r = x - n * LN2_HI - n * LN2_LO;
    // e^r = 1 + r + r^2 P(r).
    let mut p = Vec3A::splat(1.987_569_1e-4);
    p = p * r + Vec3A::splat(1.398_199_9e-3);
    p = p * r + Vec3A::splat(8.333_452e-3);
    p = p * r + Vec3A::splat(4.166_579_6e-2);
    p = p * r + Vec3A::splat(1.666_666_5e-1);
    p = p * r + Vec3A::splat(0.5);
    let y = p * r * r + r + Vec3A::ONE;
    // 2^n from its biased exponent: n is an integer in [-126, 127] over [LO, HI], so the
    // conversion is exact.
    let n: __m128 = n.into();
    // SAFETY: SSE2 is part of the x86-64 baseline, so these intrinsics are always available.
    let scale = unsafe {
        _mm_castsi128_ps(_mm_slli_epi32(
            _mm_add_epi32(_mm_cvtps_epi32(n), _mm_set1_epi32(127)),
            23,
        ))
    };
    (y * Vec3A::from(scale)).into()
}

/// Elsewhere libm, lane by lane.
#[cfg(not(target_arch = "x86_64"))]
#[inline]
fn pass(x: Rgb) -> Rgb {
    x.exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Relative error against f64's exponential, in units of f32's epsilon.
    fn ulps(x: f32, y: f32) -> f64 {
        let e = f64::from(x).exp();
        ((f64::from(y) - e) / e).abs() / f64::from(f32::EPSILON)
    }

    #[test]
    fn matches_f64_exp() {
        let mut worst = 0.0f64;
        let n = 200_000;
        for i in 0..=n {
            let x = LO + (HI - LO) * i as f32 / n as f32;
            let v = exp3(Rgb::new(x, -x.abs() * 0.5, x * 0.25));
            worst = worst
                .max(ulps(x, v.x))
                .max(ulps(-x.abs() * 0.5, v.y))
                .max(ulps(x * 0.25, v.z));
        }
        // Small arguments, where attenuation mostly lives.
        for i in 0..=n {
            let x = -(i as f32) * 1e-5;
            worst = worst.max(ulps(x, exp3(Rgb::splat(x)).x));
        }
        assert!(worst <= 2.0, "worst error {worst} ulp");
    }

    #[test]
    fn special_values() {
        assert_eq!(exp3(Rgb::ZERO), Rgb::ONE);
        let v = exp3(Rgb::new(f32::NEG_INFINITY, -100.0, 0.0));
        assert_eq!(v, Rgb::new(0.0, (-100.0f32).exp(), 1.0));
        assert!(exp3(Rgb::new(f32::NAN, 0.0, 0.0)).x.is_nan());
        assert_eq!(exp3(Rgb::new(100.0, 0.0, 0.0)).x, f32::INFINITY);
    }
}
