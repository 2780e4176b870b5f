//! The material-independent tables of the model (section *Tables* of the module doc): the
//! dielectric FGD, its hemispherical average and spread, the white GGX albedo, built at first
//! use; and the conductor FGD integrated at run time.

use arrayvec::ArrayVec;
use glam::Vec3;
use std::sync::OnceLock;

use crate::fresnel;
use crate::microfacet::{reflect, Ggx};
use crate::Rgb;

const NM: usize = 28; // cosine
const NA: usize = 16; // roughness
const NE: usize = 28; // log IOR ratio
const LN_ETA_MAX: f32 = 2.079_441_5; // ln 8
const QN: usize = 6; // visible-normal points in azimuth for the table (twice that in height)

struct Tables {
    /// FGD[(e * NA + a) * NM + m].
    fgd: Vec<f32>,
    /// Cosine-weighted hemispherical average of FGD over the cosine, [e * NA + a].
    avg: Vec<f32>,
    /// Mean Fresnel of the reflected directions' own cosine, F(|cos wo|), over a GGX lobe
    /// (the transmittance a spread lobe meets at a smooth interface), laid out as `fgd`.
    spread: Vec<f32>,
    /// White GGX directional albedo E(cos, alpha), [a * NM + m].
    white: Vec<f32>,
}

static TABLES: OnceLock<Tables> = OnceLock::new();

#[inline]
fn mu_node(m: usize) -> f32 {
    (m as f32 / (NM - 1) as f32).max(1e-3)
}

#[inline]
fn eta_node(e: usize) -> f32 {
    (LN_ETA_MAX * (2.0 * e as f32 / (NE - 1) as f32 - 1.0)).exp()
}

/// The visible normals of a (cos, alpha) pair with their masking weights G2 / G1 (0 when the
/// reflected direction is below the horizon): calls `f(cos(wi, h), weight)` for each of `n x n`
/// stratified points.
#[inline]
fn visible_normals(mu: f32, alpha: f32, n: usize, mut f: impl FnMut(f32, f32, f32)) {
    let wi = Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
    if alpha <= 0.0 {
        f(mu, 1.0, mu);
        return;
    }
    let ggx = Ggx::new(alpha, alpha);
    let lam = ggx.lambda(wi);
    let nz = 2 * n;
    for i in 0..n {
        for j in 0..nz {
            let u = [(i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / nz as f32];
            let h = ggx.sample_visible(wi, u);
            let wo = reflect(wi, h);
            let w = if wo.z > 0.0 {
                (1.0 + lam) / (1.0 + lam + ggx.lambda(wo))
            } else {
                0.0
            };
            f(wi.dot(h).max(0.0), w / (n * nz) as f32, wo.z.abs());
        }
    }
}

fn build_tables() -> Tables {
    let mut fgd = vec![0.0f32; NE * NA * NM];
    let mut spread = vec![0.0f32; NE * NA * NM];
    let mut white = vec![0.0f32; NA * NM];
    let mut cos_w: ArrayVec<(f32, f32, f32), { 2 * QN * QN }> = ArrayVec::new();
    for a in 0..NA {
        let alpha = a as f32 / (NA - 1) as f32;
        for m in 0..NM {
            cos_w.clear();
            visible_normals(mu_node(m), alpha, QN, |c, w, z| cos_w.push((c, w, z)));
            white[a * NM + m] = cos_w
                .iter()
                .map(|&(_, w, _)| w)
                .sum::<f32>()
                .clamp(0.0, 1.0);
            for e in 0..NE {
                let eta = eta_node(e);
                let s: f32 = cos_w
                    .iter()
                    .map(|&(c, w, _)| fresnel::dielectric(c, eta) * w)
                    .sum();
                fgd[(e * NA + a) * NM + m] = s.clamp(0.0, 1.0);
                let k = cos_w.len() as f32;
                let v: f32 = cos_w
                    .iter()
                    .map(|&(_, _, z)| fresnel::dielectric(z, eta))
                    .sum();
                spread[(e * NA + a) * NM + m] = (v / k).clamp(0.0, 1.0);
            }
        }
    }
    // Hemispherical average: integral of 2 mu FGD(mu) dmu, trapezoid over the nodes.
    let mut avg = vec![0.0f32; NE * NA];
    for e in 0..NE {
        for a in 0..NA {
            let row = &fgd[(e * NA + a) * NM..(e * NA + a + 1) * NM];
            let h = 1.0 / (NM - 1) as f32;
            let mut s = 0.0;
            for m in 0..NM - 1 {
                let (m0, m1) = (m as f32 * h, (m + 1) as f32 * h);
                s += 0.5 * h * (2.0 * m0 * row[m] + 2.0 * m1 * row[m + 1]);
            }
            avg[e * NA + a] = s.clamp(0.0, 1.0);
        }
    }
    Tables {
        fgd,
        avg,
        spread,
        white,
    }
}

#[inline]
fn tables() -> &'static Tables {
    TABLES.get_or_init(build_tables)
}

/// Linear interpolation coordinate: (index, fraction) of `x` in 0..n-1.
#[inline]
fn coord(x: f32, n: usize) -> (usize, f32) {
    let x = if x.is_finite() {
        x.clamp(0.0, (n - 1) as f32)
    } else {
        0.0
    };
    let i = (x as usize).min(n - 2);
    (i, x - i as f32)
}

#[inline]
fn eta_coord(eta: f32) -> (usize, f32) {
    let l = eta.max(1e-30).ln().clamp(-LN_ETA_MAX, LN_ETA_MAX);
    coord((l / LN_ETA_MAX + 1.0) * 0.5 * (NE - 1) as f32, NE)
}

/// Dielectric FGD: directional albedo of a GGX dielectric reflection with Fresnel.
pub(super) fn fgd_dielectric(mu: f32, alpha: f32, eta: f32) -> f32 {
    lookup3(&tables().fgd, mu, alpha, eta)
}

/// Smooth-interface reflectance averaged over a GGX lobe of roughness `alpha` around the
/// mirror direction of `mu` (Belcour's TIR term).
pub(super) fn fresnel_spread(mu: f32, alpha: f32, eta: f32) -> f32 {
    lookup3(&tables().spread, mu, alpha, eta)
}

/// White GGX directional albedo.
pub(super) fn white_albedo(mu: f32, alpha: f32) -> f32 {
    let t = tables();
    let (m, fm) = coord(mu * (NM - 1) as f32, NM);
    let (a, fa) = coord(alpha * (NA - 1) as f32, NA);
    let at = |a: usize, m: usize| t.white[a * NM + m];
    let lerp = |x: f32, y: f32, f: f32| x + (y - x) * f;
    lerp(
        lerp(at(a, m), at(a, m + 1), fm),
        lerp(at(a + 1, m), at(a + 1, m + 1), fm),
        fa,
    )
    .clamp(0.0, 1.0)
}

fn lookup3(t: &[f32], mu: f32, alpha: f32, eta: f32) -> f32 {
    let (m, fm) = coord(mu * (NM - 1) as f32, NM);
    let (a, fa) = coord(alpha * (NA - 1) as f32, NA);
    let (e, fe) = eta_coord(eta);
    let at = |e: usize, a: usize, m: usize| t[(e * NA + a) * NM + m];
    let lerp = |x: f32, y: f32, f: f32| x + (y - x) * f;
    let plane = |e: usize| {
        lerp(
            lerp(at(e, a, m), at(e, a, m + 1), fm),
            lerp(at(e, a + 1, m), at(e, a + 1, m + 1), fm),
            fa,
        )
    };
    lerp(plane(e), plane(e + 1), fe).clamp(0.0, 1.0)
}

/// Hemispherical (cosine-weighted) average of the dielectric FGD.
pub(super) fn fgd_dielectric_avg(alpha: f32, eta: f32) -> f32 {
    let t = tables();
    let (a, fa) = coord(alpha * (NA - 1) as f32, NA);
    let (e, fe) = eta_coord(eta);
    let at = |e: usize, a: usize| t.avg[e * NA + a];
    let lerp = |x: f32, y: f32, f: f32| x + (y - x) * f;
    lerp(
        lerp(at(e, a), at(e, a + 1), fa),
        lerp(at(e + 1, a), at(e + 1, a + 1), fa),
        fe,
    )
    .clamp(0.0, 1.0)
}

/// Conductor FGD (RGB), integrated at run time over 4x4 visible normals.
pub(super) fn fgd_conductor(mu: f32, alpha: f32, eta: Rgb, k: Rgb) -> Rgb {
    let mut s = Rgb::ZERO;
    visible_normals(mu.max(1e-3), alpha, 3, |c, w, _| {
        s += fresnel::conductor(c, eta, k) * w;
    });
    s.clamp(Rgb::ZERO, Rgb::ONE)
}

/// Gauss-Legendre nodes and weights on [0, 1].
const GL4: [(f32, f32); 4] = [
    (0.069_431_84, 0.173_927_42),
    (0.330_009_5, 0.326_072_58),
    (0.669_990_5, 0.326_072_58),
    (0.930_568_16, 0.173_927_42),
];
pub(super) const GL8: [(f32, f32); 8] = [
    (0.019_855_072, 0.050_614_27),
    (0.101_666_76, 0.111_190_52),
    (0.237_233_8, 0.156_853_32),
    (0.408_282_68, 0.181_341_89),
    (0.591_717_3, 0.181_341_89),
    (0.762_766_2, 0.156_853_32),
    (0.898_333_2, 0.111_190_52),
    (0.980_144_9, 0.050_614_27),
];

pub(super) fn fgd_conductor_avg(alpha: f32, eta: Rgb, k: Rgb) -> Rgb {
    let mut s = Rgb::ZERO;
    for (mu, w) in GL4 {
        s += fgd_conductor(mu, alpha, eta, k) * (2.0 * mu * w);
    }
    s.clamp(Rgb::ZERO, Rgb::ONE)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_are_sane() {
        let t = std::time::Instant::now();
        let _ = tables();
        eprintln!("tables: {:?}", t.elapsed());
        // Smooth: exact Fresnel.
        let f = fgd_dielectric(1.0, 0.0, 1.5);
        assert!((f - 0.04).abs() < 1e-3, "{f}");
        // Diffuse internal reflectance of glass from inside: about 0.6.
        let r = fgd_dielectric_avg(0.0, 1.0 / 1.5);
        assert!((r - 0.596).abs() < 0.02, "{r}");
        let r = fgd_dielectric_avg(0.0, 1.5);
        assert!((r - 0.092).abs() < 0.01, "{r}");
    }
}
