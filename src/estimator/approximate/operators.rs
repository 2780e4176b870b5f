//! Operators: lower-triangular 2x2 matrices over (directional, diffuse) light, RGB entries,
//! and what one component does to light arriving at a mean cosine.

use super::components::Comp;
use super::tables::{fgd_conductor, fgd_conductor_avg, fgd_dielectric, fgd_dielectric_avg};
use super::{avg, roughness, variance};
use crate::Rgb;

/// Clamped sine of a refracted mean direction beyond the critical angle.
const MAX_SIN2_T: f32 = 0.998;

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Op {
    /// directional -> directional
    pub(super) dd: Rgb,
    /// directional -> diffuse
    pub(super) dn: Rgb,
    /// diffuse -> diffuse
    pub(super) nn: Rgb,
}

impl Op {
    pub(super) const ZERO: Op = Op {
        dd: Rgb::ZERO,
        dn: Rgb::ZERO,
        nn: Rgb::ZERO,
    };
    pub(super) const ONE: Op = Op {
        dd: Rgb::ONE,
        dn: Rgb::ZERO,
        nn: Rgb::ONE,
    };

    /// `self` after `b` (b applied first).
    #[inline]
    pub(super) fn after(self, b: Op) -> Op {
        Op {
            dd: self.dd * b.dd,
            dn: self.dn * b.dd + self.nn * b.dn,
            nn: self.nn * b.nn,
        }
    }

    #[inline]
    pub(super) fn add(self, b: Op) -> Op {
        Op {
            dd: self.dd + b.dd,
            dn: self.dn + b.dn,
            nn: self.nn + b.nn,
        }
    }

    /// (1 - self)^-1, the geometric series of inter-reflections.
    #[inline]
    pub(super) fn series(self) -> Op {
        let eps = Rgb::splat(1e-6);
        let a = (Rgb::ONE - self.dd).max(eps);
        let d = (Rgb::ONE - self.nn).max(eps);
        Op {
            dd: Rgb::ONE / a,
            dn: self.dn / (a * d),
            nn: Rgb::ONE / d,
        }
    }
}

/// What one component does to light arriving along a mean cosine `mu` (on the incident side).
pub(super) struct Local {
    pub(super) r12: Op,
    pub(super) t12: Op,
    pub(super) r21: Op,
    pub(super) t21: Op,
    /// Mean cosine beyond.
    pub(super) mu_t: f32,
    /// Spread scaling of a lobe going through it (incident side -> far side).
    pub(super) jd: f32,
    pub(super) s_r: f32,
    pub(super) s_t12: f32,
    pub(super) s_t21: f32,
    /// Whether it reflects directional light into a lobe.
    pub(super) lobe: bool,
}

pub(super) fn local(c: &Comp, mu: f32, s_in: f32) -> Local {
    let mut l = Local {
        r12: Op::ZERO,
        t12: Op::ZERO,
        r21: Op::ZERO,
        t21: Op::ZERO,
        mu_t: mu,
        jd: 1.0,
        s_r: 0.0,
        s_t12: 0.0,
        s_t21: 0.0,
        lobe: false,
    };
    match *c {
        Comp::Dielectric { alpha, eta } => {
            let sin2_t = ((1.0 - mu * mu) / (eta * eta)).min(MAX_SIN2_T);
            let mu_t = (1.0 - sin2_t).max(0.0).sqrt();
            let jd = (mu / (eta * mu_t)).clamp(1e-3, 1e3);
            let s_r = variance(alpha);
            let a_eff = roughness(s_in + s_r);
            let r12 = fgd_dielectric(mu, a_eff, eta);
            let r21 = fgd_dielectric(mu_t, a_eff, 1.0 / eta);
            let rn12 = fgd_dielectric_avg(alpha, eta);
            let rn21 = fgd_dielectric_avg(alpha, 1.0 / eta);
            l.r12 = Op {
                dd: Rgb::splat(r12),
                dn: Rgb::ZERO,
                nn: Rgb::splat(rn12),
            };
            l.t12 = Op {
                dd: Rgb::splat(1.0 - r12),
                dn: Rgb::ZERO,
                nn: Rgb::splat(1.0 - rn12),
            };
            l.r21 = Op {
                dd: Rgb::splat(r21),
                dn: Rgb::ZERO,
                nn: Rgb::splat(rn21),
            };
            l.t21 = Op {
                dd: Rgb::splat(1.0 - r21),
                dn: Rgb::ZERO,
                nn: Rgb::splat(1.0 - rn21),
            };
            l.mu_t = mu_t;
            l.jd = jd;
            l.s_r = s_r;
            l.s_t12 = variance(alpha * 0.5 * (1.0 - jd).abs());
            l.s_t21 = variance(alpha * 0.5 * (1.0 - 1.0 / jd).abs());
            l.lobe = true;
        }
        Comp::Conductor { alpha, eta, k } => {
            let s_r = variance(alpha);
            let a_eff = roughness(s_in + s_r);
            l.r12 = Op {
                dd: fgd_conductor(mu, a_eff, eta, k),
                dn: Rgb::ZERO,
                nn: fgd_conductor_avg(alpha, eta, k),
            };
            l.s_r = s_r;
            l.lobe = true;
        }
        Comp::Diffuse { albedo } => {
            l.r12 = Op {
                dd: Rgb::ZERO,
                dn: albedo,
                nn: albedo,
            };
        }
        Comp::Slab { tau, albedo, g } => {
            let gf = g.clamp(0.0, 0.999);
            let ag = albedo * gf;
            // Similarity relations: the forward fraction g stays in the directional lobe.
            let tau_s = (Rgb::ONE - ag) * tau;
            let alb_s = (albedo * (1.0 - gf) / (Rgb::ONE - ag).max(Rgb::splat(1e-6))).min(Rgb::ONE);
            let mu = mu.max(1e-3);
            let t_u = (-tau / mu).exp();
            let t_f = (-tau_s / mu).exp();
            // Fraction of the transmitted lobe that scattered forward at least once.
            let tf = avg(t_f);
            let frac = if tf > 0.0 {
                ((tf - avg(t_u)) / tf).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let source = alb_s * (Rgb::ONE - t_f);
            let (rs, ts) = two_stream(tau_s, alb_s);
            let op_r = Op {
                dd: Rgb::ZERO,
                dn: source * 0.5 * (Rgb::ONE + rs),
                nn: rs,
            };
            let op_t = Op {
                dd: t_f,
                dn: source * 0.5 * ts,
                nn: ts,
            };
            l.r12 = op_r;
            l.r21 = op_r;
            l.t12 = op_t;
            l.t21 = op_t;
            let s = frac * variance((1.0 - gf).sqrt());
            l.s_t12 = s;
            l.s_t21 = s;
        }
    }
    l
}

/// Diffuse reflectance and transmittance of a slab of optical depth `tau` and isotropic
/// scattering albedo `a` (two-stream / Kubelka-Munk, diffuse path factor 2).
fn two_stream(tau: Rgb, a: Rgb) -> (Rgb, Rgb) {
    let one = |tau: f32, a: f32| -> (f32, f32) {
        if !(tau > 0.0) {
            return (0.0, 1.0);
        }
        let k = 2.0 * (1.0 - a).max(0.0); // absorption per unit depth
        let s = a.max(0.0); // back-scattering per unit depth
        let gamma = (k * (k + 2.0 * s)).sqrt();
        let x = gamma * tau;
        // tanh(x) / gamma, finite as gamma -> 0.
        let th_g = if x < 1e-4 { tau } else { x.tanh() / gamma };
        let sech = if x > 80.0 { 0.0 } else { 1.0 / x.cosh() };
        let den = 1.0 + (k + s) * th_g;
        let r = (s * th_g / den).clamp(0.0, 1.0);
        let t = (sech / den).clamp(0.0, 1.0 - r);
        (r, t)
    };
    let (r0, t0) = one(tau.x, a.x);
    let (r1, t1) = one(tau.y, a.y);
    let (r2, t2) = one(tau.z, a.z);
    (Rgb::new(r0, r1, r2), Rgb::new(t0, t1, t2))
}
