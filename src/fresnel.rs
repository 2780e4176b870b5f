//! Fresnel reflectance of dielectric and conductor interfaces (unpolarised light).

use crate::Rgb;

/// Dielectric Fresnel reflectance for a cosine `cos_i` (> 0) on the incident side and `eta` =
/// IOR of the transmitted side / IOR of the incident side. 1 under total internal reflection.
#[inline]
pub fn dielectric(cos_i: f32, eta: f32) -> f32 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    let rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    0.5 * (rs * rs + rp * rp)
}

/// Hemispherical reflectance of a dielectric interface for diffuse light arriving from the
/// side of lower IOR (`eta` = the other side's IOR over this side's, > 1) reversed: light inside
/// a medium of relative IOR `eta`, most of it turned back by total internal reflection. The
/// polynomial fit of Egan and Hilgeman (1973) as used by Jensen et al. 2001 (0.6 at 1.5); for
/// `eta <= 1` the normal-incidence reflectance. A crude estimate, for choosing strategies.
pub fn diffuse_internal(eta: f32) -> f32 {
    if eta <= 1.0 {
        return dielectric(1.0, eta);
    }
    (-1.440 / (eta * eta) + 0.710 / eta + 0.668 + 0.0636 * eta).clamp(0.0, 1.0)
}

/// Conductor Fresnel reflectance for complex relative IOR `eta + i k` (per channel).
#[inline]
pub fn conductor(cos_i: f32, eta: Rgb, k: Rgb) -> Rgb {
    let c = cos_i.clamp(0.0, 1.0);
    Rgb::new(
        conductor1(c, eta.x, k.x),
        conductor1(c, eta.y, k.y),
        conductor1(c, eta.z, k.z),
    )
}

fn conductor1(c: f32, eta: f32, k: f32) -> f32 {
    let c2 = c * c;
    let s2 = 1.0 - c2;
    let t0 = eta * eta - k * k - s2;
    let a2b2 = (t0 * t0 + 4.0 * eta * eta * k * k).sqrt();
    let a = (0.5 * (a2b2 + t0)).max(0.0).sqrt();
    let t1 = a2b2 + c2;
    let t2 = 2.0 * c * a;
    let rs = (t1 - t2) / (t1 + t2);
    let t3 = c2 * a2b2 + s2 * s2;
    let t4 = t2 * s2;
    let rp = rs * (t3 - t4) / (t3 + t4);
    (0.5 * (rp + rs)).clamp(0.0, 1.0)
}
