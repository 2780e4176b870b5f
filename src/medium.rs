//! Homogeneous media between interfaces: Henyey-Greenstein phase function and unbiased
//! chromatic free-flight sampling.
//!
//! Free flight with RGB sigma_t: the distance is drawn from one channel chosen with probability
//! proportional to the path throughput, and the weight divides by the *mixture* density over
//! all channels (one-sample MIS over channels), so every channel stays unbiased even when it
//! was not the one sampled.

use glam::Vec3;
use std::f32::consts::PI;

use crate::Rgb;

/// One homogeneous slab of a gap, in depth units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slab {
    pub thickness: f32,
    pub sigma_t: Rgb,
    pub albedo: Rgb,
    pub g: f32,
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
    pub fn transmittance(&self, dist: f32) -> Rgb {
        attenuation(self.sigma_t * dist)
    }

    /// Samples a free flight over `len` with channel probabilities proportional to `beta`.
    pub fn fly(&self, len: f32, beta: Rgb, u: [f32; 2]) -> Flight {
        if !self.scatters {
            return Flight::Pass {
                weight: self.transmittance(len),
            };
        }
        let s = self.sigma_t;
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
            let tr = self.transmittance(t);
            let pdf = (p * s * tr).element_sum();
            Flight::Scatter {
                t,
                weight: safe_div(self.albedo * s * tr, pdf),
            }
        } else {
            let tr = self.transmittance(len);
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
