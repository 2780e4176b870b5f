//! Homogeneous media between interfaces: the phase function (Henyey-Greenstein, or SGGX
//! microflakes with direction-dependent extinction, `crate::sggx`) and unbiased chromatic
//! free-flight sampling.
//!
//! Every direction-dependent quantity of a slab goes through its methods: `sigma_t_along`
//! (extinction of light travelling along a direction), `transmittance`, `fly`, `phase` and
//! `sample_phase`. For a Henyey-Greenstein slab they are the direction-independent formulas
//! (bit for bit what they were before SGGX); the estimators need not know which kind a slab is.
//!
//! Free flight with RGB sigma_t: the distance is drawn from one channel chosen with probability
//! proportional to the path throughput, and the weight divides by the *mixture* density over
//! all channels (one-sample MIS over channels), so every channel stays unbiased even when it
//! was not the one sampled.

use glam::Vec3;
use std::f32::consts::PI;

use crate::sggx::Sggx;
use crate::Rgb;

/// The phase function of a slab.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    /// Henyey-Greenstein with asymmetry `g`; the extinction is `sigma_t` in every direction.
    Hg(f32),
    /// SGGX specular microflakes; the extinction along `w` is `sigma_t * sigma(w)`.
    Sggx(Sggx),
}

/// One homogeneous slab of a gap, in depth units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slab {
    pub thickness: f32,
    /// Extinction (for SGGX: along the direction of largest projected area).
    pub sigma_t: Rgb,
    pub albedo: Rgb,
    pub phase: Phase,
    /// False for a purely absorbing slab (albedo 0): it only attenuates.
    pub scatters: bool,
}

/// Henyey-Greenstein density for the cosine between propagation directions.
#[inline]
pub fn hg(cos: f32, g: f32) -> f32 {
    let d = 1.0 + g * g - 2.0 * g * cos;
    (1.0 - g * g) / (4.0 * PI * d * d.sqrt().max(1e-20))
}

/// Phase function value for light arriving from `a` (pointing back to where it came from) and
/// leaving along `b`.
#[inline]
pub fn phase(a: Vec3, b: Vec3, g: f32) -> f32 {
    hg(-a.dot(b), g)
}

/// Samples an outgoing direction around the propagation direction `dir` (exact HG sampling,
/// so the weight is 1).
pub fn sample_hg(dir: Vec3, g: f32, u: [f32; 2]) -> Vec3 {
    let cos = if g.abs() < 1e-3 {
        1.0 - 2.0 * u[0]
    } else {
        let s = (1.0 - g * g) / (1.0 + g - 2.0 * g * u[0]);
        ((1.0 + g * g - s * s) / (2.0 * g)).clamp(-1.0, 1.0)
    };
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    let phi = 2.0 * PI * u[1];
    let f = crate::frame::Frame::around(dir);
    f.from_local(Vec3::new(sin * phi.cos(), sin * phi.sin(), cos))
        .normalize()
}

/// `exp(-tau)` per channel, with one exponential when the channels are equal (grey media, the
/// common case).
#[inline]
pub fn attenuation(tau: Rgb) -> Rgb {
    if tau.x == tau.y && tau.x == tau.z {
        Rgb::splat((-tau.x).exp())
    } else {
        (-tau).exp()
    }
}

/// Outcome of a free flight over a segment of length `len` (distance along the ray).
pub enum Flight {
    /// Collision at distance `t`; `weight` = sigma_s T(t) / p(t) per channel.
    Scatter { t: f32, weight: Rgb },
    /// No collision; `weight` = T(len) / P(no collision) per channel.
    Pass { weight: Rgb },
}

impl Slab {
    /// Whether the extinction depends on the direction (an SGGX slab).
    #[inline(always)]
    pub fn is_anisotropic(&self) -> bool {
        matches!(self.phase, Phase::Sggx(_))
    }

    /// `sigma_t(w) / sigma_t`: the projected area of the flakes along `w`, 1 for
    /// Henyey-Greenstein.
    #[inline(always)]
    pub fn extinction_scale(&self, w: Vec3) -> f32 {
        match &self.phase {
            Phase::Hg(_) => 1.0,
            Phase::Sggx(d) => d.sigma(w),
        }
    }

    /// Extinction of light travelling along `dir` (either sense).
    #[inline(always)]
    pub fn sigma_t_along(&self, dir: Vec3) -> Rgb {
        match &self.phase {
            Phase::Hg(_) => self.sigma_t,
            Phase::Sggx(d) => self.sigma_t * d.sigma(dir),
        }
    }

    /// Phase function for light arriving from `a` (pointing back to where it came from) and
    /// leaving along `b`, normalised over `b`.
    #[inline(always)]
    pub fn phase(&self, a: Vec3, b: Vec3) -> f32 {
        match &self.phase {
            Phase::Hg(g) => phase(a, b, *g),
            Phase::Sggx(d) => d.phase(a, b),
        }
    }

    /// Samples the direction after a collision of light propagating along `dir`, exactly by
    /// the phase function (weight 1).
    #[inline(always)]
    pub fn sample_phase(&self, dir: Vec3, u: [f32; 2]) -> Vec3 {
        match &self.phase {
            Phase::Hg(g) => sample_hg(dir, *g, u),
            Phase::Sggx(d) => d.sample(dir, u),
        }
    }

    /// Mean cosine of the scattering angle of light propagating along `dir`: `g` for
    /// Henyey-Greenstein (whatever the direction).
    pub fn mean_cosine(&self, dir: Vec3) -> f32 {
        match &self.phase {
            Phase::Hg(g) => *g,
            Phase::Sggx(d) => d.mean_cosine(dir),
        }
    }

    /// Transmittance over a distance `dist` travelled along `dir`.
    #[inline]
    pub fn transmittance(&self, dist: f32, dir: Vec3) -> Rgb {
        attenuation(self.sigma_t_along(dir) * dist)
    }

    /// Samples a free flight over the distance `len` along `dir`, with channel probabilities
    /// proportional to `beta`.
    #[inline]
    pub fn fly(&self, len: f32, beta: Rgb, dir: Vec3, u: [f32; 2]) -> Flight {
        if !self.scatters {
            return Flight::Pass {
                weight: self.transmittance(len, dir),
            };
        }
        // The projected area scales every channel alike: grey stays grey.
        let s = self.sigma_t_along(dir);
        if s.x == s.y && s.x == s.z {
            // Grey extinction: the channel choice does not matter and the weights are exact
            // (albedo on a collision, 1 when passing), no exponential needed.
            let t = if s.x > 0.0 {
                -(1.0 - u[1]).ln() / s.x
            } else {
                f32::INFINITY
            };
            return if t < len {
                Flight::Scatter {
                    t,
                    weight: self.albedo,
                }
            } else {
                Flight::Pass { weight: Rgb::ONE }
            };
        }
        let b = beta.abs();
        let sum = b.x + b.y + b.z;
        let p = if sum > 0.0 {
            b / sum
        } else {
            Rgb::splat(1.0 / 3.0)
        };
        let c = if u[0] < p.x {
            s.x
        } else if u[0] < p.x + p.y {
            s.y
        } else {
            s.z
        };
        let t = if c > 0.0 {
            -(1.0 - u[1]).ln() / c
        } else {
            f32::INFINITY
        };
        if t < len {
            let tr = attenuation(s * t);
            let pdf = (p * s * tr).element_sum();
            Flight::Scatter {
                t,
                weight: safe_div(self.albedo * s * tr, pdf),
            }
        } else {
            let tr = attenuation(s * len);
            Flight::Pass {
                weight: safe_div(tr, (p * tr).element_sum()),
            }
        }
    }
}

/// `v / d`, or 0 where the density underflowed (the event then has probability 0 in exact
/// arithmetic, so dropping it keeps the estimator unbiased).
#[inline]
fn safe_div(v: Rgb, d: f32) -> Rgb {
    if d > 0.0 {
        v / d
    } else {
        Rgb::ZERO
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Sampler;
    use crate::sggx;

    fn slab(phase: Phase, sigma_t: Rgb) -> Slab {
        Slab {
            thickness: 1.0,
            sigma_t,
            albedo: Rgb::new(0.9, 0.5, 0.2),
            phase,
            scatters: true,
        }
    }

    #[test]
    fn henyey_greenstein_slabs_are_the_direction_free_formulas() {
        let s = slab(Phase::Hg(0.4), Rgb::new(1.0, 2.0, 3.0));
        let (a, b) = (
            Vec3::new(0.3, 0.2, 0.93).normalize(),
            Vec3::new(-0.5, 0.1, 0.86),
        );
        let b = b.normalize();
        assert_eq!(s.phase(a, b), phase(a, b, 0.4));
        assert_eq!(
            s.sample_phase(-a, [0.3, 0.7]),
            sample_hg(-a, 0.4, [0.3, 0.7])
        );
        assert_eq!(s.sigma_t_along(a), s.sigma_t);
        assert_eq!(s.transmittance(0.7, a), attenuation(s.sigma_t * 0.7));
        assert!(!s.is_anisotropic());
    }

    /// Chromatic free flight along a direction: the pass weight averages to the transmittance
    /// exp(-sigma_t sigma(w) len), the collision weight to albedo (1 - transmittance).
    #[test]
    fn sggx_free_flight_uses_the_extinction_along_the_direction() {
        let d = sggx::Sggx::new(&sggx::fibre(Vec3::X, 0.2));
        let s = slab(Phase::Sggx(d), Rgb::new(0.5, 1.0, 2.0));
        assert!(s.is_anisotropic());
        let mut rng = Sampler::new(11);
        for w in [Vec3::X, Vec3::Z, Vec3::new(0.7, 0.2, -0.68).normalize()] {
            let len = 0.8;
            let t = (-s.sigma_t * d.sigma(w) * len).exp();
            assert!((s.transmittance(len, w) - t).abs().max_element() < 1e-6);
            let n = 200_000;
            // Sums and sums of squares of the pass and collision weights.
            let mut acc = [Rgb::ZERO; 4];
            for _ in 0..n {
                let (p, c) = match s.fly(len, Rgb::ONE, w, rng.next2()) {
                    Flight::Pass { weight } => (weight, Rgb::ZERO),
                    Flight::Scatter { t, weight } => {
                        assert!(t < len);
                        (Rgb::ZERO, weight)
                    }
                };
                acc[0] += p;
                acc[1] += p * p;
                acc[2] += c;
                acc[3] += c * c;
            }
            let k = 1.0 / n as f32;
            let se = |s: Rgb, s2: Rgb| ((s2 * k - s * s * k * k) * k).max(Rgb::ZERO).sqrt();
            let want = s.albedo * (Rgb::ONE - t);
            let (pass, coll) = (acc[0] * k, acc[2] * k);
            let (se_p, se_c) = (se(acc[0], acc[1]), se(acc[2], acc[3]));
            for c in 0..3 {
                assert!(
                    (pass[c] - t[c]).abs() < 4.5 * se_p[c],
                    "{w}: pass {pass} vs {t}"
                );
                assert!(
                    (coll[c] - want[c]).abs() < 4.5 * se_c[c],
                    "{w}: collided {coll} vs {want}"
                );
            }
        }
    }
}
