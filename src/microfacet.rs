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
