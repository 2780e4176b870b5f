//! The adding pass: the stack walked top to bottom once for one incident cosine, giving the
//! output lobes' energies and roughnesses.

use arrayvec::ArrayVec;

use super::components::Comp;
use super::operators::{local, Op};
use super::tables::fresnel_spread;
use super::{avg, roughness};
use crate::stack::MAX;
use crate::Rgb;

#[derive(Clone, Copy, Debug)]
pub(super) struct Lobe {
    pub(super) energy: Rgb,
    pub(super) alpha: f32,
    /// For the top interface's own reflection (nothing above it): its IOR ratio, so the lobe
    /// carries the Fresnel factor of the half vector (normalised to keep its energy); else 0.
    pub(super) eta: f32,
}

#[derive(Clone, Debug)]
pub(super) struct Pass {
    /// GGX reflection lobes, one per reflecting interface.
    pub(super) lobes: ArrayVec<Lobe, MAX>,
    /// Diffuse energy out of the incident side.
    pub(super) diffuse_r: Rgb,
    /// Directional transmission out of the far side (energy, roughness, mean cosine there).
    pub(super) trans: Lobe,
    pub(super) trans_mu: f32,
    /// Diffuse energy out of the far side.
    pub(super) diffuse_t: Rgb,
}

/// Directional transmittance from the incident side at cosine `mu` down to the first component
/// that makes diffuse light (the exit shape of the diffuse lobe by reciprocity).
pub(super) fn shape(comps: &[Comp], mu: f32) -> Rgb {
    let (mut mu, mut s_t0i, mut s_ri0) = (mu, 0.0f32, 0.0f32);
    let (mut t0i, mut ri0) = (Rgb::ONE, Rgb::ZERO);
    for c in comps {
        if c.makes_diffuse() {
            break;
        }
        let l = local(c, mu, s_t0i);
        let y = (Rgb::ONE - ri0 * l.r12.dd).max(Rgb::splat(1e-6));
        let m_rr = avg(ri0 * l.r12.dd / y);
        t0i = l.t12.dd * t0i / y;
        let ri0_new = l.r21.dd + l.t12.dd * ri0 * l.t21.dd / y;
        let e = avg(ri0_new);
        s_ri0 = if e > 0.0 {
            (avg(l.r21.dd) * l.s_r
                + avg(ri0_new - l.r21.dd)
                    * (l.jd * (l.s_t21 + s_ri0 + m_rr * (l.s_r + s_ri0)) + l.s_t12))
                / e
        } else {
            0.0
        };
        s_t0i = l.jd * (s_t0i + m_rr * (l.s_r + s_ri0)) + l.s_t12;
        ri0 = ri0_new;
        mu = l.mu_t;
        if t0i == Rgb::ZERO {
            break;
        }
    }
    t0i
}

pub(super) fn adding(comps: &[Comp], mu0: f32) -> Pass {
    let mut out = Pass {
        lobes: ArrayVec::new(),
        diffuse_r: Rgb::ZERO,
        trans: Lobe {
            energy: Rgb::ZERO,
            alpha: 0.0,
            eta: 0.0,
        },
        trans_mu: mu0,
        diffuse_t: Rgb::ZERO,
    };
    let (mut r0i, mut t0i, mut ri0, mut ti0) = (Op::ZERO, Op::ONE, Op::ZERO, Op::ONE);
    // Variances: t0i (down, current space), ri0 (current space), ti0 (up, exterior space), and
    // the spread scale from the current space to the exterior.
    let (mut s_t0i, mut s_ri0, mut s_ti0, mut j0i) = (0.0f32, 0.0f32, 0.0f32, 1.0f32);
    let mut mu = mu0;
    let mut opaque = false;
    // The nearest dielectric above: (its variance, IOR ratio seen from below, the internal
    // reflectance currently accounted for in Ri0 / Ti0).
    let mut above: Option<(f32, f32, f32)> = None;
    for (index, c) in comps.iter().enumerate() {
        let l = local(c, mu, s_t0i);
        // Total internal reflection of the widened lobe this component sends back up (Belcour's
        // TIR correction): the dielectric above, seen with the lobe's spread, transmits less;
        // what it does not transmit is reflected back down.
        if l.lobe {
            if let Some((s_int, eta_up, r_cur)) = above.as_mut() {
                let r_new = fresnel_spread(mu, roughness(*s_int + s_t0i + l.s_r), *eta_up);
                if r_new > *r_cur && *r_cur < 1.0 {
                    let tir = ((1.0 - r_new) / (1.0 - *r_cur)).clamp(0.0, 1.0);
                    ri0.dd = (ri0.dd + ti0.dd * (1.0 - tir)).min(Rgb::ONE);
                    ti0.dd *= tir;
                    *r_cur = r_new;
                }
            }
        }
        let x = l.r12.after(ri0).series(); // (1 - R12 Ri0)^-1
        let y = ri0.after(l.r12).series(); // (1 - Ri0 R12)^-1
        let m_r = ti0.after(x).after(l.r12).after(t0i);
        let m_ri = l.t12.after(y).after(ri0).after(l.t21);
        let m_rr = {
            let p = ri0.dd * l.r12.dd;
            avg(p / (Rgb::ONE - p).max(Rgb::splat(1e-6)))
        };
        if l.lobe && avg(m_r.dd) > 0.0 && !out.lobes.is_full() {
            let v = s_ti0 + j0i * (s_t0i + l.s_r + m_rr * (l.s_r + s_ri0));
            let eta = match c {
                Comp::Dielectric { eta, .. } if index == 0 => *eta,
                _ => 0.0,
            };
            out.lobes.push(Lobe {
                energy: m_r.dd,
                alpha: roughness(v),
                eta,
            });
        }
        r0i = r0i.add(m_r);
        t0i = l.t12.after(y).after(t0i);
        let ri0_new = l.r21.add(m_ri);
        ti0 = ti0.after(x).after(l.t21);
        let e = avg(ri0_new.dd);
        let bounce = m_rr * (l.s_r + s_ri0);
        let s_ri0_new = if e > 0.0 {
            (avg(l.r21.dd) * l.s_r + avg(m_ri.dd) * (l.jd * (l.s_t21 + s_ri0 + bounce) + l.s_t12))
                / e
        } else {
            0.0
        };
        s_ti0 += j0i * (l.s_t21 + bounce);
        s_t0i = l.jd * (s_t0i + bounce) + l.s_t12;
        s_ri0 = s_ri0_new;
        j0i /= l.jd;
        ri0 = ri0_new;
        if let Comp::Dielectric { eta, .. } = c {
            above = Some((l.s_r, 1.0 / eta, avg(l.r21.dd)));
        }
        mu = l.mu_t;
        if matches!(c, Comp::Conductor { .. } | Comp::Diffuse { .. }) {
            opaque = true;
            break;
        }
    }
    out.diffuse_r = r0i.dn;
    if !opaque {
        out.trans = Lobe {
            energy: t0i.dd,
            alpha: roughness(s_t0i),
            eta: 0.0,
        };
        out.trans_mu = mu;
        out.diffuse_t = t0i.dn;
    }
    out
}
