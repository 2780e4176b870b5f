//! Multiple scattering on a GGX microsurface (the random walk of Heitz, Hanika, d'Eon and
//! Dachsbacher 2016, "Multiple-scattering microfacet BSDFs with the Smith model").
//!
//! The Smith microsurface is treated as a volume: a ray at height `h` meets the surface with a
//! rate set by Smith's Lambda of its direction, and each hit scatters by the BSDF of one
//! microfacet whose normal is drawn from the visible normals. With a uniform height
//! distribution the height enters only through `c = C1(h)` in (0, 1] (1 at the top), so the walk
//! keeps `c` instead of `h`: going up along `w` from `c` it escapes with probability
//! `c^Lambda(w)`; going down it always hits again, at `c * u^(1 / (1 + Lambda(w)))`.
//! Next-event scores are taken at a hit drawn given that there is one and weighted by the
//! probability of a hit, which keeps them bounded (see `multiple`).
//! Light below a dielectric's microsurface walks the same surface seen upside down: every
//! vector and the height are flipped (`c -> 1 - c`), so one set of formulas serves both sides.
//!
//! Units follow `interface.rs`: everything is the projected BSDF `fc(a -> b) = f |cos b|`,
//! which for this walk is the density of leaving along `b` (a white furnace integrates to 1).
//! The single-scattering term is known in closed form (`single_masking`); the walk estimates
//! the rest, orders 2 and up, by next-event estimation towards `b` at every hit after the first.

use std::cell::Cell;

use glam::Vec3;
use std::f32::consts::PI;

use crate::fresnel;
use crate::microfacet::{reflect, refract, Ggx};
use crate::thin_film::{self, Film};
use crate::Rgb;

/// Hits per walk beyond which the walk stops. Conductors end by Russian roulette long before;
/// a non-absorbing dielectric walk escapes with a probability bounded away from 0 per hit, so
/// the energy past this cap is far below f32 precision.
const MAX_ORDER: u32 = 4096;

/// What one microfacet does (a thin film makes its reflectance RGB).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Facet {
    /// Mirror with complex IOR `eta + i k` relative to `eta_above` (light only above).
    Conductor {
        eta: Rgb,
        k: Rgb,
        eta_above: f32,
        film: Option<Film>,
    },
    /// Reflects and refracts between `eta_above` and `eta_below`.
    Dielectric {
        eta_above: f32,
        eta_below: f32,
        film: Option<Film>,
    },
}

/// The walks' random numbers: a SplitMix64 stream per thread, so that the estimators call
/// `eval`, `sample` and `pdf` as for any other interface and a resolved stack stays shareable
/// between threads (the batch calls). Each call seeds it (`Stack::seed`) from its own seed
/// before it shades, and runs on one thread, so results do not depend on threads or order.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WalkRng;

thread_local! {
    static WALK: Cell<u64> = const { Cell::new(0) };
}

impl WalkRng {
    /// Restarts this thread's stream.
    pub fn seed(seed: u64) {
        WALK.with(|c| c.set(seed));
    }

    /// Uniform in [0, 1).
    #[inline]
    pub fn uniform(&self) -> f32 {
        WALK.with(|c| {
            let s = c.get().wrapping_add(0x9E37_79B9_7F4A_7C15);
            c.set(s);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 40) as f32 * (1.0 / 16_777_216.0)
        })
    }
}

/// The next hit along `w` from `c` (side frame): `(probability of a hit, height of the hit
/// drawn given that there is one)`, or None when there can be none.
#[inline]
fn next_hit(ggx: &Ggx, w: Vec3, c: f64, u: f32) -> Option<(f64, f64)> {
    if w.z == 0.0 || !(c > 0.0) {
        return None;
    }
    let lam = ggx.lambda(w) as f64;
    let u = u as f64;
    if w.z > 0.0 {
        // P(no hit up to c') = (c / c')^Lambda; hit (c' < 1) with probability 1 - c^Lambda.
        let p = -(lam * c.ln()).exp_m1();
        if !(p > 0.0) {
            return None;
        }
        // Given a hit, (c / c')^Lambda = 1 - u p.
        let c1 = c * (-(-u * p).ln_1p() / lam).exp();
        Some((p, c1.min(1.0)))
    } else {
        Some((1.0, c * (1.0 - u).powf(1.0 / (1.0 + lam))))
    }
}

/// Visible normal (upper hemisphere) seen from `wi`, which may point below the horizon: the
/// spherical-cap construction holds for any incident direction, only the cap shrinks.
#[inline]
fn sample_visible_any(ggx: &Ggx, wi: Vec3, u: [f32; 2]) -> Option<Vec3> {
    let wh = Vec3::new(wi.x * ggx.ax, wi.y * ggx.ay, wi.z).normalize();
    let phi = 2.0 * PI * u[0];
    let z = (1.0 - u[1]) * (1.0 + wh.z) - wh.z;
    let s = (1.0 - z * z).max(0.0).sqrt();
    let c = Vec3::new(s * phi.cos(), s * phi.sin(), z) + wh;
    let h = Vec3::new(c.x * ggx.ax, c.y * ggx.ay, c.z.max(0.0));
    let len = h.length();
    (len > 0.0 && h.z > 0.0).then(|| h / len)
}

/// Projected area of the microsurface's front-facing normals seen from `w`, relative to the
/// macro surface: `int <w, m>+ D(m) dm`.
#[inline]
fn visible_area(ggx: &Ggx, w: Vec3) -> f32 {
    w.z.abs() * ggx.lambda(w) + w.z.max(0.0)
}

impl Facet {
    /// Reflectance at a facet for light on side `above` at `cos` (> 0) to it.
    #[inline]
    fn fresnel(&self, cos: f32, above: bool) -> Rgb {
        match *self {
            Facet::Conductor {
                eta,
                k,
                eta_above,
                film,
            } => match film {
                Some(f) => thin_film::conductor(&f, cos, eta_above, eta, k),
                None => fresnel::conductor(cos, eta, k),
            },
            Facet::Dielectric {
                eta_above,
                eta_below,
                film,
            } => match film {
                Some(f) => thin_film::dielectric(&f, cos, above, eta_above, eta_below),
                None => {
                    let (ei, eo) = self.etas(above);
                    Rgb::splat(fresnel::dielectric(cos, eo / ei))
                }
            },
        }
    }

    /// IORs on the walk's side and on the other side.
    #[inline]
    fn etas(&self, above: bool) -> (f32, f32) {
        match *self {
            Facet::Dielectric {
                eta_above,
                eta_below,
                ..
            } => {
                if above {
                    (eta_above, eta_below)
                } else {
                    (eta_below, eta_above)
                }
            }
            Facet::Conductor { .. } => (1.0, 1.0),
        }
    }

    /// The walk's next-event term at a hit at flipped height `c` on side `above`: light
    /// arrived from `wi` and leaves for `b` (both in the side's flipped frame), times the
    /// probability that `b` escapes from that height.
    fn next_event(&self, ggx: &Ggx, wi: Vec3, b: Vec3, c: f64, above: bool) -> Rgb {
        let area = visible_area(ggx, wi);
        if !(area > 0.0) || b.z == 0.0 {
            return Rgb::ZERO;
        }
        let lam_b = ggx.lambda(b) as f64;
        if b.z > 0.0 {
            let h = (wi + b).normalize();
            if !(h.z > 0.0) {
                return Rgb::ZERO;
            }
            let cos = wi.dot(h);
            if !(cos > 0.0) {
                return Rgb::ZERO;
            }
            let f = self.fresnel(cos, above);
            // D_wi(h) / (4 <wi, h>) = D(h) / (4 area).
            let phase = ggx.d(h) / (4.0 * area);
            f * phase * c.powf(lam_b) as f32
        } else {
            let Facet::Dielectric { .. } = self else {
                return Rgb::ZERO;
            };
            let (ei, eo) = self.etas(above);
            let mut h = -(ei * wi + eo * b);
            let len = h.length();
            if !(len > 1e-12) {
                return Rgb::ZERO;
            }
            h /= len;
            if h.z < 0.0 {
                h = -h;
            }
            let (ih, bh) = (wi.dot(h), b.dot(h));
            if !(ih > 0.0) || !(bh < 0.0) {
                return Rgb::ZERO;
            }
            let f = self.fresnel(ih, above);
            let denom = ei * ih + eo * bh;
            let phase = ih * ggx.d(h) / area * eo * eo * (-bh) / (denom * denom);
            // Escape from the other side: flipped again.
            (Rgb::ONE - f) * (phase * (1.0 - c).max(0.0).powf(lam_b) as f32)
        }
    }

    /// Unbiased estimate of the multiple-scattering part (scattering orders 2 and up) of
    /// `fc(a -> b)` on this microsurface; `a`, `b` in the interface's local frame, pointing away.
    pub fn multiple(&self, ggx: &Ggx, a: Vec3, b: Vec3, rng: &WalkRng) -> Rgb {
        if a.z == 0.0 || b.z == 0.0 {
            return Rgb::ZERO;
        }
        if matches!(self, Facet::Conductor { .. }) && (a.z < 0.0 || b.z < 0.0) {
            return Rgb::ZERO;
        }
        let mut above = a.z > 0.0;
        // Travel direction and height in the frame of the side the walk is on.
        let mut w = -a * if above { 1.0 } else { -1.0 };
        let mut c = 1.0f64;
        let mut beta = Rgb::ONE;
        let mut sum = Rgb::ZERO;
        for order in 1..=MAX_ORDER {
            let Some((p_hit, c1)) = next_hit(ggx, w, c, rng.uniform()) else {
                break;
            };
            let wi = -w;
            let s = if above { 1.0 } else { -1.0 };
            if order >= 2 {
                // Scored at the hit drawn given a hit, weighted by the hit's probability (its
                // expectation over hit or escape): a ray leaving almost straight up rarely hits,
                // and its phase function, ~1 / Lambda, would otherwise make rare huge scores.
                let e = self.next_event(ggx, wi, b * s, c1, above);
                sum += beta * e * p_hit as f32;
            }
            if p_hit < 1.0 && !((rng.uniform() as f64) < p_hit) {
                break;
            }
            c = c1;
            let Some(m) = sample_visible_any(ggx, wi, [rng.uniform(), rng.uniform()]) else {
                break;
            };
            let cos = wi.dot(m);
            if !(cos > 0.0) {
                break;
            }
            match *self {
                Facet::Conductor { .. } => {
                    w = reflect(wi, m);
                    beta *= self.fresnel(cos, true);
                    // Russian roulette: each hit can only lose energy.
                    let q = beta.max_element();
                    if q < 0.5 {
                        if !(rng.uniform() < q) {
                            break;
                        }
                        beta /= q;
                    }
                }
                Facet::Dielectric { .. } => {
                    let (ei, eo) = self.etas(above);
                    // Reflect with the channels' mean reflectance; the throughput keeps the
                    // colour (1 without a film).
                    let fr = self.fresnel(cos, above);
                    let f = (fr.x + fr.y + fr.z) / 3.0;
                    if rng.uniform() < f {
                        if fr != Rgb::splat(f) {
                            beta *= fr / f;
                        }
                        w = reflect(wi, m);
                    } else {
                        if fr != Rgb::splat(f) {
                            beta *= (Rgb::ONE - fr) / (1.0 - f);
                        }
                        let Some(t) = refract(wi, m, eo / ei) else {
                            break;
                        };
                        // Onto the other side: flip the frame and the height.
                        w = -t;
                        c = 1.0 - c;
                        above = !above;
                    }
                }
            }
        }
        sum
    }

    /// Samples the whole walk from `a` (local frame): the direction light leaves along and
    /// the throughput (1 for a dielectric, the product of Fresnel terms for a conductor), or
    /// None when the walk is absorbed (Russian roulette) or stopped. The exit direction's
    /// density is `fc / throughput`, known only through `multiple`: callers that need a density
    /// use the mixture of `interface.rs` instead.
    pub fn sample(&self, ggx: &Ggx, a: Vec3, rng: &WalkRng) -> Option<(Vec3, Rgb)> {
        if a.z == 0.0 || (matches!(self, Facet::Conductor { .. }) && a.z < 0.0) {
            return None;
        }
        let mut above = a.z > 0.0;
        let mut w = -a * if above { 1.0 } else { -1.0 };
        let mut c = 1.0f64;
        let mut beta = Rgb::ONE;
        for _ in 0..MAX_ORDER {
            let Some((p_hit, c1)) = next_hit(ggx, w, c, rng.uniform()) else {
                return self.leave(w, above, beta);
            };
            if p_hit < 1.0 && !((rng.uniform() as f64) < p_hit) {
                return self.leave(w, above, beta);
            }
            c = c1;
            let wi = -w;
            let m = sample_visible_any(ggx, wi, [rng.uniform(), rng.uniform()])?;
            let cos = wi.dot(m);
            if !(cos > 0.0) {
                return None;
            }
            match *self {
                Facet::Conductor { .. } => {
                    w = reflect(wi, m);
                    beta *= self.fresnel(cos, true);
                    let q = beta.max_element();
                    if q < 0.5 {
                        if !(rng.uniform() < q) {
                            return None;
                        }
                        beta /= q;
                    }
                }
                Facet::Dielectric { .. } => {
                    let (ei, eo) = self.etas(above);
                    // Reflect with the channels' mean reflectance; the throughput keeps the
                    // colour (1 without a film).
                    let fr = self.fresnel(cos, above);
                    let f = (fr.x + fr.y + fr.z) / 3.0;
                    if rng.uniform() < f {
                        if fr != Rgb::splat(f) {
                            beta *= fr / f;
                        }
                        w = reflect(wi, m);
                    } else {
                        if fr != Rgb::splat(f) {
                            beta *= (Rgb::ONE - fr) / (1.0 - f);
                        }
                        w = -refract(wi, m, eo / ei)?;
                        c = 1.0 - c;
                        above = !above;
                    }
                }
            }
        }
        None
    }

    /// The escaped direction in the interface's frame (it escaped upwards in its side frame).
    #[inline]
    fn leave(&self, w: Vec3, above: bool, beta: Rgb) -> Option<(Vec3, Rgb)> {
        if !(w.z > 0.0) {
            return None;
        }
        Some((if above { w } else { -w }, beta))
    }

    /// Closed-form masking of single scattering on this walk's microsurface: height-correlated
    /// `1 / (1 + L(a) + L(b))` for reflection, and for transmission the Beta function
    /// `B(1 + L(a), 1 + L(b))` (light meets the surface at height c with density
    /// `(1 + L(a)) c^L(a)` and leaves the other side with probability `(1 - c)^L(b)`).
    pub fn single_masking(ggx: &Ggx, a: Vec3, b: Vec3) -> f32 {
        let (la, lb) = (ggx.lambda(a) as f64, ggx.lambda(b) as f64);
        if a.z * b.z > 0.0 {
            (1.0 / (1.0 + la + lb)) as f32
        } else if la.is_finite() && lb.is_finite() {
            (ln_gamma(1.0 + la) + ln_gamma(1.0 + lb) - ln_gamma(2.0 + la + lb)).exp() as f32
        } else {
            0.0
        }
    }
}

/// ln Gamma(x) for x >= 1: the recurrence up to x >= 8, then Stirling's series (error < 1e-10).
fn ln_gamma(mut x: f64) -> f64 {
    let mut shift = 0.0;
    while x < 8.0 {
        shift -= x.ln();
        x += 1.0;
    }
    let inv = 1.0 / x;
    let inv2 = inv * inv;
    let series = inv * (1.0 / 12.0 - inv2 * (1.0 / 360.0 - inv2 * (1.0 / 1260.0 - inv2 / 1680.0)));
    shift + (x - 0.5) * x.ln() - x + 0.5 * (2.0 * std::f64::consts::PI).ln() + series
}

/// Share of the mixture sampler given to the multiple-scattering lobe, from `a` (local frame):
/// about the energy single scattering misses (it grows with roughness and towards grazing),
/// kept within [0.02, 0.6] so that both lobes always have support. A density choice only:
/// any value in (0, 1) keeps sampling exact.
pub fn lobe_share(ggx: &Ggx, a: Vec3) -> f32 {
    let alpha = (ggx.ax * ggx.ay).sqrt();
    let lam = ggx.lambda(a);
    let grazing = if lam.is_finite() {
        lam / (1.0 + lam)
    } else {
        1.0
    };
    (alpha * (0.3 + 0.4 * grazing)).clamp(0.02, 0.6)
}

/// Probability that the multiple-scattering lobe of a dielectric samples the side of `a`.
pub fn lobe_reflect(a: Vec3, eta: f32) -> f32 {
    fresnel::dielectric(a.z.abs(), eta).clamp(0.2, 0.8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_gamma_matches_factorials() {
        let mut f = 1.0f64;
        for n in 1..20 {
            // Gamma(n) = (n - 1)!
            assert!((ln_gamma(n as f64) - f.ln()).abs() < 1e-9, "n = {n}");
            f *= n as f64;
        }
        // Gamma(1.5) = sqrt(pi) / 2.
        let g = (std::f64::consts::PI.sqrt() / 2.0).ln();
        assert!((ln_gamma(1.5) - g).abs() < 1e-9);
    }

    #[test]
    fn beta_masking_is_one_at_normal_incidence_and_symmetric() {
        let ggx = Ggx::new(0.7, 0.4);
        let (a, b) = (Vec3::Z, -Vec3::Z);
        assert!((Facet::single_masking(&ggx, a, b) - 1.0).abs() < 1e-6);
        let a = Vec3::new(0.6, 0.2, 0.77).normalize();
        let b = Vec3::new(-0.3, 0.5, -0.4).normalize();
        let (x, y) = (
            Facet::single_masking(&ggx, a, b),
            Facet::single_masking(&ggx, b, a),
        );
        assert!((x - y).abs() < 1e-6 && x > 0.0 && x < 1.0);
    }
}
