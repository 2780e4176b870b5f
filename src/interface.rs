//! One interface of the stack: rough dielectric, rough conductor or Lambertian diffuse, with an
//! optional normal-mapped micro-frame.
//!
//! Conventions (all directions in the stack frame, z up, pointing *away* from the interface):
//! light arrives from `a` and leaves along `b`. `eval` returns the projected BSDF
//! `fc(a -> b) = f(a -> b) |cos b|` with f the radiance BSDF of Walter et al. 2007 (the eta^2 of
//! the side of `b` in the transmission numerator), so a light-tracing step that samples `b`
//! given `a` has weight `fc / pdf`. With a normal map the cosine is taken in the micro-frame,
//! and a direction whose side differs between the stack frame and the micro-frame is
//! blocked (the BSDF is 0 there), which keeps eval, sample and pdf consistent.

use glam::Vec3;
use std::f32::consts::PI;

use crate::frame::Frame;
use crate::fresnel;
use crate::microfacet::{reflect, refract, Ggx};
use crate::Rgb;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// Transmissive; IORs are `eta_above` / `eta_below`.
    Dielectric,
    /// Opaque; `eta`, `k` relative to the IOR above.
    Conductor { eta: Rgb, k: Rgb },
    /// Opaque Lambertian.
    Diffuse { albedo: Rgb },
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interface {
    pub kind: Kind,
    pub ggx: Ggx,
    /// Exactly smooth (alpha = 0): the BSDF is a sum of delta lobes; `eval` and `pdf` return
    /// 0 (the non-delta part) and sampling is deterministic up to the Fresnel choice. A null
    /// interface is a smooth dielectric between equal IORs (no reflection, no refraction).
    pub smooth: bool,
    pub frame: Option<Frame>,
    pub eta_above: f32,
    pub eta_below: f32,
}

/// A sampled direction: `weight = fc / pdf`. Delta lobes have `pdf = inf` and `weight` the
/// lobe's energy over its selection probability.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scatter {
    pub dir: Vec3,
    pub weight: Rgb,
    pub pdf: f32,
}

impl Scatter {
    #[inline]
    pub fn is_delta(&self) -> bool {
        self.pdf == f32::INFINITY
    }
}

/// One step of the next-event chain: `dir` is the sampled direction on the far side,
/// `ratio = fc(dir -> u) / pdf` the reverse projected BSDF over the density, `pdf` the density
/// (infinite for a smooth interface).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChainStep {
    pub dir: Vec3,
    pub ratio: Rgb,
    pub pdf: f32,
}

#[inline]
fn same_side(w: Vec3, l: Vec3) -> bool {
    w.z * l.z > 0.0
}

impl Interface {
    pub fn is_opaque(&self) -> bool {
        !matches!(self.kind, Kind::Dielectric)
    }

    #[inline]
    fn local(&self, w: Vec3) -> Vec3 {
        match &self.frame {
            Some(f) => f.to_local(w),
            None => w,
        }
    }

    #[inline]
    fn world(&self, w: Vec3) -> Vec3 {
        match &self.frame {
            Some(f) => f.from_local(w),
            None => w,
        }
    }

    /// IORs on the side of `w` and on the other side (local frame).
    #[inline]
    fn etas(&self, w: Vec3) -> (f32, f32) {
        if w.z > 0.0 {
            (self.eta_above, self.eta_below)
        } else {
            (self.eta_below, self.eta_above)
        }
    }

    /// Both directions in the micro-frame, or None when a side differs between the frames.
    #[inline]
    fn local_pair(&self, a: Vec3, b: Vec3) -> Option<(Vec3, Vec3)> {
        let (la, lb) = (self.local(a), self.local(b));
        (same_side(a, la) && same_side(b, lb)).then_some((la, lb))
    }

    /// Projected BSDF fc(a -> b) = f(a -> b) |cos b| (non-delta part).
    pub fn eval(&self, a: Vec3, b: Vec3) -> Rgb {
        if self.smooth {
            return Rgb::ZERO;
        }
        let Some((a, b)) = self.local_pair(a, b) else {
            return Rgb::ZERO;
        };
        let f = match self.kind {
            Kind::Dielectric => Rgb::splat(self.dielectric_f(a, b)),
            Kind::Conductor { eta, k } => {
                if a.z <= 0.0 || b.z <= 0.0 {
                    return Rgb::ZERO;
                }
                let h = (a + b).normalize();
                let g = self.ggx.d(h) * self.ggx.g2(a, b) / (4.0 * a.z * b.z);
                fresnel::conductor(a.dot(h), eta, k) * g
            }
            Kind::Diffuse { albedo } => {
                if a.z <= 0.0 || b.z <= 0.0 {
                    return Rgb::ZERO;
                }
                albedo / PI
            }
        };
        f * b.z.abs()
    }

    fn dielectric_f(&self, a: Vec3, b: Vec3) -> f32 {
        let (eta_a, eta_b) = self.etas(a);
        let (az, bz) = (a.z.abs(), b.z.abs());
        if az == 0.0 || bz == 0.0 {
            return 0.0;
        }
        if a.z * b.z > 0.0 {
            let mut h = (a + b).normalize();
            if h.z < 0.0 {
                h = -h;
            }
            let (ah, bh) = (a.dot(h), b.dot(h));
            if ah * a.z <= 0.0 || bh * b.z <= 0.0 {
                return 0.0;
            }
            let f = fresnel::dielectric(ah.abs(), eta_b / eta_a);
            f * self.ggx.d(h) * self.ggx.g2(a, b) / (4.0 * az * bz)
        } else {
            let Some(h) = transmission_half(a, b, eta_a, eta_b) else {
                return 0.0;
            };
            let (ah, bh) = (a.dot(h), b.dot(h));
            if ah * a.z <= 0.0 || bh * b.z <= 0.0 {
                return 0.0;
            }
            let denom = eta_a * ah + eta_b * bh;
            let f = fresnel::dielectric(ah.abs(), eta_b / eta_a);
            eta_b * eta_b * (1.0 - f) * self.ggx.d(h) * self.ggx.g2(a, b) * (ah * bh).abs()
                / (az * bz * denom * denom)
        }
    }

    /// Density of `sample(a, .)` producing `b` (solid angle; non-delta part).
    pub fn pdf(&self, a: Vec3, b: Vec3) -> f32 {
        if self.smooth {
            return 0.0;
        }
        let Some((a, b)) = self.local_pair(a, b) else {
            return 0.0;
        };
        match self.kind {
            Kind::Dielectric => {
                let (eta_a, eta_b) = self.etas(a);
                if a.z * b.z > 0.0 {
                    let mut h = (a + b).normalize();
                    if h.z < 0.0 {
                        h = -h;
                    }
                    let ah = a.dot(h);
                    if ah * a.z <= 0.0 || b.dot(h) * b.z <= 0.0 {
                        return 0.0;
                    }
                    let f = fresnel::dielectric(ah.abs(), eta_b / eta_a);
                    self.ggx.d_visible(a, h) / (4.0 * ah.abs()) * f
                } else {
                    let Some((p, f)) = self.transmission_pdf_local(a, b) else {
                        return 0.0;
                    };
                    p * (1.0 - f)
                }
            }
            Kind::Conductor { .. } => {
                if a.z <= 0.0 || b.z <= 0.0 {
                    return 0.0;
                }
                let h = (a + b).normalize();
                self.ggx.d_visible(a, h) / (4.0 * a.dot(h))
            }
            Kind::Diffuse { .. } => {
                if a.z <= 0.0 || b.z <= 0.0 {
                    0.0
                } else {
                    b.z / PI
                }
            }
        }
    }

    /// (density of the refracted direction `b` given a visible normal sampled from `a`,
    /// Fresnel reflectance at that normal), local frame.
    fn transmission_pdf_local(&self, a: Vec3, b: Vec3) -> Option<(f32, f32)> {
        let (eta_a, eta_b) = self.etas(a);
        let h = transmission_half(a, b, eta_a, eta_b)?;
        let (ah, bh) = (a.dot(h), b.dot(h));
        if ah * a.z <= 0.0 || bh * b.z <= 0.0 {
            return None;
        }
        let denom = eta_a * ah + eta_b * bh;
        let jac = eta_b * eta_b * bh.abs() / (denom * denom);
        Some((
            self.ggx.d_visible(a, h) * jac,
            fresnel::dielectric(ah.abs(), eta_b / eta_a),
        ))
    }

    /// Samples `b` given light arriving from `a` (`u`: three uniforms).
    pub fn sample(&self, a: Vec3, u: [f32; 3]) -> Option<Scatter> {
        let la = self.local(a);
        if !same_side(a, la) {
            return None;
        }
        if self.smooth {
            return self.sample_smooth(la, u[2], false);
        }
        let (lb, weight, pdf) = match self.kind {
            Kind::Dielectric => {
                let (eta_a, eta_b) = self.etas(la);
                let h = self.ggx.sample_visible(la, [u[0], u[1]]);
                let ah = la.dot(h);
                let f = fresnel::dielectric(ah.abs(), eta_b / eta_a);
                // Shared by pdf and weight: Lambda(a) and the visible-normal density.
                let lam_a = self.ggx.lambda(la);
                let vis = ah.abs() * self.ggx.d(h) / ((1.0 + lam_a) * la.z.abs());
                let (lb, pdf) = if u[2] < f {
                    let lb = reflect(la, h);
                    if lb.z * la.z <= 0.0 {
                        return None;
                    }
                    (lb, vis / (4.0 * ah.abs()) * f)
                } else {
                    let (lb, jac) = refract_through(la, h, eta_a, eta_b)?;
                    (lb, vis * jac * (1.0 - f))
                };
                let g2_over_g1 = (1.0 + lam_a) / (1.0 + lam_a + self.ggx.lambda(lb));
                (lb, Rgb::splat(g2_over_g1), pdf)
            }
            Kind::Conductor { eta, k } => {
                if la.z <= 0.0 {
                    return None;
                }
                let h = self.ggx.sample_visible(la, [u[0], u[1]]);
                let lb = reflect(la, h);
                if lb.z <= 0.0 {
                    return None;
                }
                let ah = la.dot(h);
                let w = fresnel::conductor(ah, eta, k) * (self.ggx.g2(la, lb) / self.ggx.g1(la));
                (lb, w, self.ggx.d_visible(la, h) / (4.0 * ah))
            }
            Kind::Diffuse { albedo } => {
                if la.z <= 0.0 {
                    return None;
                }
                let lb = cosine_hemisphere([u[0], u[1]]);
                (lb, albedo, lb.z / PI)
            }
        };
        let b = self.world(lb);
        if !same_side(b, lb) || !(pdf > 0.0) {
            return None;
        }
        Some(Scatter {
            dir: b,
            weight,
            pdf,
        })
    }

    /// Samples a transmitted direction only (dielectrics): `weight = fc / pdf` where `pdf` is the
    /// density of this forced-transmission sampler (no 1 - F selection probability).
    pub fn sample_transmission(&self, a: Vec3, u: [f32; 2]) -> Option<Scatter> {
        if self.is_opaque() {
            return None;
        }
        let la = self.local(a);
        if !same_side(a, la) {
            return None;
        }
        if self.smooth {
            return self.sample_smooth(la, 1.0, true);
        }
        let (eta_a, eta_b) = self.etas(la);
        let h = self.ggx.sample_visible(la, u);
        let ah = la.dot(h);
        let f = fresnel::dielectric(ah.abs(), eta_b / eta_a);
        let (lb, jac) = refract_through(la, h, eta_a, eta_b)?;
        let lam_a = self.ggx.lambda(la);
        let pdf = ah.abs() * self.ggx.d(h) / ((1.0 + lam_a) * la.z.abs()) * jac;
        let b = self.world(lb);
        if !same_side(b, lb) || !(pdf > 0.0) {
            return None;
        }
        let w = (1.0 - f) * (1.0 + lam_a) / (1.0 + lam_a + self.ggx.lambda(lb));
        Some(Scatter {
            dir: b,
            weight: Rgb::splat(w),
            pdf,
        })
    }

    /// Samples a reflected direction only: `weight = fc / pdf` where `pdf` is the density of
    /// this forced-reflection sampler (a dielectric's weight carries F instead of choosing by
    /// it; opaque interfaces only reflect, so for them this is `sample`).
    pub fn sample_reflection(&self, a: Vec3, u: [f32; 2]) -> Option<Scatter> {
        if self.is_opaque() {
            return self.sample(a, [u[0], u[1], 0.0]);
        }
        let la = self.local(a);
        if !same_side(a, la) {
            return None;
        }
        let (eta_a, eta_b) = self.etas(la);
        let (lb, weight, pdf) = if self.smooth {
            let f = fresnel::dielectric(la.z.abs(), eta_b / eta_a);
            (Vec3::new(-la.x, -la.y, la.z), f, f32::INFINITY)
        } else {
            let h = self.ggx.sample_visible(la, u);
            let lb = reflect(la, h);
            if lb.z * la.z <= 0.0 {
                return None;
            }
            let f = fresnel::dielectric(la.dot(h).abs(), eta_b / eta_a);
            let lam_a = self.ggx.lambda(la);
            // The visible-normal density over the reflection Jacobian 4 |a.h|.
            let pdf = self.ggx.d(h) / (4.0 * (1.0 + lam_a) * la.z.abs());
            let g2_over_g1 = (1.0 + lam_a) / (1.0 + lam_a + self.ggx.lambda(lb));
            (lb, f * g2_over_g1, pdf)
        };
        let b = self.world(lb);
        if !same_side(b, lb) || !(pdf > 0.0) || weight == 0.0 {
            return None;
        }
        Some(Scatter {
            dir: b,
            weight: Rgb::splat(weight),
            pdf,
        })
    }

    /// Density of `sample_reflection(a, .)` producing `b` (0 for smooth interfaces).
    pub fn pdf_reflection(&self, a: Vec3, b: Vec3) -> f32 {
        if self.is_opaque() || self.smooth {
            return self.pdf(a, b);
        }
        match self.local_pair(a, b) {
            Some((la, lb)) if la.z * lb.z > 0.0 => {
                let mut h = (la + lb).normalize();
                if h.z < 0.0 {
                    h = -h;
                }
                let ah = la.dot(h);
                if ah * la.z <= 0.0 || lb.dot(h) * lb.z <= 0.0 {
                    return 0.0;
                }
                self.ggx.d_visible(la, h) / (4.0 * ah.abs())
            }
            _ => 0.0,
        }
    }

    /// The delta lobes (local `la`): reflection with probability F (`forced_t`: never, and the
    /// weight carries 1 - F instead).
    fn sample_smooth(&self, la: Vec3, u: f32, forced_t: bool) -> Option<Scatter> {
        let mirror = Vec3::new(-la.x, -la.y, la.z);
        let (lb, weight) = match self.kind {
            Kind::Dielectric => {
                let (eta_a, eta_b) = self.etas(la);
                let f = fresnel::dielectric(la.z.abs(), eta_b / eta_a);
                if forced_t {
                    (refract(la, Vec3::Z, eta_b / eta_a)?, Rgb::splat(1.0 - f))
                } else if u < f {
                    (mirror, Rgb::ONE)
                } else {
                    (refract(la, Vec3::Z, eta_b / eta_a)?, Rgb::ONE)
                }
            }
            Kind::Conductor { eta, k } if la.z > 0.0 && !forced_t => {
                (mirror, fresnel::conductor(la.z, eta, k))
            }
            _ => return None,
        };
        let b = self.world(lb);
        (same_side(b, lb) && lb.z != 0.0).then_some(Scatter {
            dir: b,
            weight,
            pdf: f32::INFINITY,
        })
    }

    /// A step of the next-event chain: given the direction `u` light leaves along (pointing away
    /// on its side), samples where it came from on the other side by refracting `u`.
    pub fn chain_step(&self, u: Vec3, r: [f32; 2]) -> Option<ChainStep> {
        let s = self.sample_transmission(u, r)?;
        if !s.is_delta() {
            return Some(ChainStep {
                dir: s.dir,
                ratio: self.eval(s.dir, u) / s.pdf,
                pdf: s.pdf,
            });
        }
        // Smooth: fc(b -> u) / p = (1 - F) (eta_u / eta_b)^2 |cos u| / |cos b| (micro-frame).
        let (lu, lb) = (self.local(u), self.local(s.dir));
        let (eta_u, eta_b) = self.etas(lu);
        let k = (eta_u / eta_b).powi(2) * lu.z.abs() / lb.z.abs();
        Some(ChainStep {
            dir: s.dir,
            ratio: s.weight * k,
            pdf: f32::INFINITY,
        })
    }

    /// Density of `sample_transmission(a, .)` producing `b` (0 for smooth interfaces).
    pub fn pdf_transmission(&self, a: Vec3, b: Vec3) -> f32 {
        if self.is_opaque() || self.smooth {
            return 0.0;
        }
        match self.local_pair(a, b) {
            Some((la, lb)) if la.z * lb.z < 0.0 => {
                self.transmission_pdf_local(la, lb).map_or(0.0, |(p, _)| p)
            }
            _ => 0.0,
        }
    }
}

/// Refracts `a` through the sampled microfacet `h` (IORs `eta_a` on `a`'s side, `eta_b`
/// beyond): the direction on the other side and the Jacobian |dh/db|, or None under total
/// internal reflection or when the result is back-facing (where eval is 0).
#[inline]
fn refract_through(a: Vec3, h: Vec3, eta_a: f32, eta_b: f32) -> Option<(Vec3, f32)> {
    let b = refract(a, h, eta_b / eta_a)?;
    let (ah, bh) = (a.dot(h), b.dot(h));
    if b.z * a.z >= 0.0 || ah * a.z <= 0.0 || bh * b.z <= 0.0 {
        return None;
    }
    let denom = eta_a * ah + eta_b * bh;
    Some((b, eta_b * eta_b * bh.abs() / (denom * denom)))
}

/// Generalised half vector of a refraction pair, in the upper hemisphere.
#[inline]
fn transmission_half(a: Vec3, b: Vec3, eta_a: f32, eta_b: f32) -> Option<Vec3> {
    let h = eta_a * a + eta_b * b;
    let len2 = h.length_squared();
    if !(len2 > 1e-12) {
        return None;
    }
    let h = h / len2.sqrt();
    Some(if h.z < 0.0 { -h } else { h })
}

/// Cosine-weighted direction in the upper hemisphere (concentric disk mapping).
pub fn cosine_hemisphere(u: [f32; 2]) -> Vec3 {
    let (x, y) = (2.0 * u[0] - 1.0, 2.0 * u[1] - 1.0);
    let (r, phi) = if x == 0.0 && y == 0.0 {
        (0.0, 0.0)
    } else if x.abs() > y.abs() {
        (x, PI / 4.0 * (y / x))
    } else {
        (y, PI / 2.0 - PI / 4.0 * (x / y))
    };
    let (dx, dy) = (r * phi.cos(), r * phi.sin());
    Vec3::new(dx, dy, (1.0 - dx * dx - dy * dy).max(0.0).sqrt())
}
