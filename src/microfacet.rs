//! Anisotropic GGX (Trowbridge-Reitz) microfacets in the local frame of an interface
//! (z = macro normal): distribution, Smith masking (height-correlated G2) and sampling of the
//! distribution of visible normals (spherical-cap method of Dupuy and Benyoub 2023).

use glam::Vec3;
use std::f32::consts::PI;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ggx {
    pub ax: f32,
    pub ay: f32,
}

impl Ggx {
    pub fn new(ax: f32, ay: f32) -> Self {
        Ggx { ax, ay }
    }

    /// D(h) for a normal `h` in the upper hemisphere.
    #[inline]
    pub fn d(&self, h: Vec3) -> f32 {
        if h.z <= 0.0 {
            return 0.0;
        }
        let e = (h.x / self.ax).powi(2) + (h.y / self.ay).powi(2) + h.z * h.z;
        1.0 / (PI * self.ax * self.ay * e * e)
    }

    /// Smith's auxiliary function; depends only on the direction's slope, not its side.
    #[inline]
    pub fn lambda(&self, w: Vec3) -> f32 {
        let z2 = w.z * w.z;
        if z2 == 0.0 {
            return f32::INFINITY;
        }
        let a2 = (self.ax * w.x).powi(2) + (self.ay * w.y).powi(2);
        0.5 * ((1.0 + a2 / z2).sqrt() - 1.0)
    }

    #[inline]
    pub fn g1(&self, w: Vec3) -> f32 {
        1.0 / (1.0 + self.lambda(w))
    }

    /// Height-correlated masking-shadowing.
    #[inline]
    pub fn g2(&self, a: Vec3, b: Vec3) -> f32 {
        1.0 / (1.0 + self.lambda(a) + self.lambda(b))
    }

    /// Density of visible normals seen from `w` (either hemisphere; the side of `w` is used).
    #[inline]
    pub fn d_visible(&self, w: Vec3, h: Vec3) -> f32 {
        let wz = w.z.abs();
        let cos = (w.dot(h) * w.z.signum()).max(0.0);
        if wz == 0.0 {
            return 0.0;
        }
        self.g1(w) * cos * self.d(h) / wz
    }

    /// Samples a visible normal (upper hemisphere) as seen from `w`; the side of `w` is mirrored
    /// to the upper hemisphere first.
    #[inline]
    pub fn sample_visible(&self, w: Vec3, u: [f32; 2]) -> Vec3 {
        let w = if w.z < 0.0 { -w } else { w };
        let wh = Vec3::new(w.x * self.ax, w.y * self.ay, w.z).normalize();
        let phi = 2.0 * PI * u[0];
        let z = (1.0 - u[1]) * (1.0 + wh.z) - wh.z;
        let s = (1.0 - z * z).max(0.0).sqrt();
        let c = Vec3::new(s * phi.cos(), s * phi.sin(), z) + wh;
        let h = Vec3::new(c.x * self.ax, c.y * self.ay, c.z.max(0.0));
        let len = h.length();
        if len > 0.0 {
            h / len
        } else {
            Vec3::Z
        }
    }
}

/// Mirror reflection of `w` about `h`.
#[inline]
pub fn reflect(w: Vec3, h: Vec3) -> Vec3 {
    2.0 * w.dot(h) * h - w
}

/// Refraction of `w` (pointing away on its side) through the microfacet `h`, with `eta` =
/// IOR on the far side / IOR on `w`'s side. Returns the direction pointing away on the far side,
/// or None under total internal reflection.
#[inline]
pub fn refract(w: Vec3, h: Vec3, eta: f32) -> Option<Vec3> {
    let (h, cos_i) = if w.dot(h) < 0.0 {
        (-h, -w.dot(h))
    } else {
        (h, w.dot(h))
    };
    let sin2_t = (1.0 - cos_i * cos_i).max(0.0) / (eta * eta);
    if sin2_t >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    Some((-w / eta + (cos_i / eta - cos_t) * h).normalize())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Sampler;
    use crate::test_util::{check, seed, Mean};
    use std::f64::consts::PI as PI64;

    /// Isotropic and anisotropic roughness, rough and smooth-ish, either axis the wider.
    const ROUGHNESS: [(f32, f32); 4] = [(0.15, 0.15), (0.6, 0.6), (0.1, 0.4), (0.5, 0.12)];

    /// A unit direction from its polar and azimuthal angles in degrees.
    fn dir(theta: f32, phi: f32) -> Vec3 {
        let (t, p) = (theta.to_radians(), phi.to_radians());
        Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
    }

    /// Views: normal, oblique off both axes, grazing.
    fn views() -> [Vec3; 3] {
        [Vec3::Z, dir(45.0, 30.0), dir(75.0, -110.0)]
    }

    // An independent proposal over normals, written from the GGX slope distribution rather
    // than from `Ggx::d`: slopes of the stretched unit distribution P22(s) = 1 / (pi (1 +
    // |s|^2)^2) (radius r^2 = u / (1 - u) inverts its CDF), mixed with a uniform hemisphere so
    // the weights stay bounded in the tails.
    const SLOPE_SHARE: f64 = 0.8;

    fn proposal_sample(g: &Ggx, u: [f32; 3]) -> Vec3 {
        if f64::from(u[2]) >= SLOPE_SHARE {
            let z = 1.0 - u[0];
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = 2.0 * PI * u[1];
            return Vec3::new(r * phi.cos(), r * phi.sin(), z);
        }
        let r = (u[1] / (1.0 - u[1])).sqrt();
        let phi = 2.0 * PI * u[0];
        Vec3::new(-g.ax * r * phi.cos(), -g.ay * r * phi.sin(), 1.0).normalize()
    }

    /// Density of `proposal_sample` in solid angle: P22 of the normal's slope over cos^3.
    fn proposal_pdf(g: &Ggx, m: Vec3) -> f64 {
        let (ax, ay) = (f64::from(g.ax), f64::from(g.ay));
        let (x, y, z) = (f64::from(m.x), f64::from(m.y), f64::from(m.z));
        if z <= 0.0 {
            return 0.0;
        }
        let (sx, sy) = (x / z / ax, y / z / ay);
        let p22 = 1.0 / (PI64 * ax * ay * (1.0 + sx * sx + sy * sy).powi(2));
        SLOPE_SHARE * p22 / (z * z * z) + (1.0 - SLOPE_SHARE) / (2.0 * PI64)
    }

    /// The projected areas: D integrates to 1 against cos(m), and the visible normals' density
    /// D_wi(m) = G1(wi) max(0, wi.m) D(m) / cos(wi) integrates to 1, for each view. MC over the
    /// independent proposal; each check detects a 1% bias (se <= 0.22%, measured).
    #[test]
    fn distribution_and_visible_normals_are_normalised() {
        for (i, &(ax, ay)) in ROUGHNESS.iter().enumerate() {
            let g = Ggx::new(ax, ay);
            let mut rng = Sampler::new(seed(100 + i as u64));
            let mut d_cos = Mean::default();
            let mut visible = [Mean::default(); 3];
            for _ in 0..400_000 {
                let m = proposal_sample(&g, rng.next3());
                let p = proposal_pdf(&g, m);
                d_cos.add(f64::from(g.d(m) * m.z) / p);
                for (acc, wi) in visible.iter_mut().zip(views()) {
                    acc.add(f64::from(g.d_visible(wi, m)) / p);
                }
            }
            check(&format!("D cos, alpha ({ax}, {ay})"), &d_cos, 1.0, 0.0);
            for (acc, wi) in visible.iter().zip(views()) {
                check(&format!("D_wi, alpha ({ax}, {ay}), wi {wi}"), acc, 1.0, 0.0);
            }
        }
    }

    /// `sample_visible` draws from `d_visible`: for normals m drawn by it, the mean of
    /// t(m) / D_wi(m) is 1 for any normalised density t on the same support; t = the visible
    /// normals of the same view with one axis 1.5x wider or narrower (the ratio varies by up to
    /// ~3x over the lobe, so a sampler that draws another shape, e.g. with its stretch axes
    /// swapped, moves it). Each check detects a 1% bias. The sampled normals lie in the upper
    /// hemisphere and face the view.
    #[test]
    fn sampled_visible_normals_follow_their_density() {
        for (i, &(ax, ay)) in ROUGHNESS.iter().enumerate() {
            let g = Ggx::new(ax, ay);
            let others = [
                Ggx::new(ax * 1.5, ay),
                Ggx::new(ax / 1.5, ay),
                Ggx::new(ax, ay * 1.5),
                Ggx::new(ax, ay / 1.5),
            ];
            for (j, wi) in views().into_iter().enumerate() {
                let mut rng = Sampler::new(seed(200 + 10 * i as u64 + j as u64));
                let mut ratio = [Mean::default(); 4];
                for _ in 0..100_000 {
                    let m = g.sample_visible(wi, rng.next2());
                    assert!(m.z >= 0.0 && wi.dot(m) >= -1e-6, "{m} for {wi}");
                    let p = f64::from(g.d_visible(wi, m));
                    for (acc, t) in ratio.iter_mut().zip(&others) {
                        acc.add(f64::from(t.d_visible(wi, m)) / p);
                    }
                }
                for (acc, t) in ratio.iter().zip(&others) {
                    let what = format!(
                        "D'_wi / D_wi, alpha ({ax}, {ay}) -> ({}, {}), wi {wi}",
                        t.ax, t.ay
                    );
                    check(&what, acc, 1.0, 0.0);
                }
            }
        }
    }

    /// Seen from below, the visible normals are those of the mirrored view (same density).
    #[test]
    fn views_from_below_mirror_those_from_above() {
        let g = Ggx::new(0.3, 0.1);
        let wi = dir(50.0, 20.0);
        let m = g.sample_visible(wi, [0.3, 0.6]);
        assert_eq!(g.sample_visible(-wi, [0.3, 0.6]), m);
        assert_eq!(g.d_visible(-wi, m), g.d_visible(wi, m));
    }
}
