//! The output lobes as functions of direction: the folded GGX reflection density and the
//! value of a lobe of unit energy.

use glam::Vec3;

use super::adding::Lobe;
use super::tables::{fgd_dielectric, white_albedo};
use super::{MAX_ALPHA, MIN_LOBE_ALPHA};
use crate::fresnel;
use crate::microfacet::Ggx;

/// Density of reflecting `v` (upper hemisphere) about a visible GGX normal into `w` (any side).
#[inline]
fn reflect_pdf(ggx: &Ggx, v: Vec3, w: Vec3) -> f32 {
    let h = v + w;
    let len2 = h.length_squared();
    if !(len2 > 1e-12) {
        return 0.0;
    }
    let h = h / len2.sqrt();
    if h.z <= 0.0 || v.dot(h) <= 0.0 || v.z <= 0.0 {
        return 0.0;
    }
    ggx.g1(v) * ggx.d(h) / (4.0 * v.z)
}

/// The folded density: reflection into `w` (upper hemisphere) or into its mirror image.
#[inline]
pub(super) fn folded_pdf(alpha: f32, v: Vec3, w: Vec3) -> f32 {
    let ggx = lobe_ggx(alpha);
    let p = reflect_pdf(&ggx, v, w) + reflect_pdf(&ggx, v, Vec3::new(w.x, w.y, -w.z));
    if p.is_finite() {
        p
    } else {
        0.0
    }
}

/// `f |cos w|` of a lobe of unit energy (`w` in the upper hemisphere): the GGX microfacet
/// reflection D G2 / (4 cos v) normalised by its directional albedo, with the Fresnel factor of
/// the half vector for the top interface's own reflection (normalised by FGD), so that the
/// single-interface limit is the exact microfacet BRDF.
#[inline]
pub(super) fn lobe_value(l: &Lobe, v: Vec3, w: Vec3) -> f32 {
    if !(w.z > 0.0) || !(v.z > 0.0) {
        return 0.0;
    }
    let ggx = lobe_ggx(l.alpha);
    let h = (v + w).normalize_or_zero();
    if !(h.z > 0.0) {
        return 0.0;
    }
    let g = ggx.d(h) * ggx.g2(v, w) / (4.0 * v.z);
    let p = if l.eta > 0.0 {
        let norm = fgd_dielectric(v.z, ggx.ax, l.eta);
        if norm > 0.0 {
            g * fresnel::dielectric(v.dot(h), l.eta) / norm
        } else {
            0.0
        }
    } else {
        let norm = white_albedo(v.z, ggx.ax);
        if norm > 0.0 {
            g / norm
        } else {
            0.0
        }
    };
    if p.is_finite() {
        p
    } else {
        0.0
    }
}

#[inline]
pub(super) fn lobe_ggx(alpha: f32) -> Ggx {
    let a = alpha.clamp(MIN_LOBE_ALPHA, MAX_ALPHA);
    Ggx::new(a, a)
}

#[inline]
pub(super) fn flip(w: Vec3) -> Vec3 {
    Vec3::new(w.x, w.y, -w.z)
}
