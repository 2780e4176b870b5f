//! The model for one incident direction: its lobes' mixture evaluated, given a density and
//! sampled (section *Evaluation, sampling, density* of the module doc).

use arrayvec::ArrayVec;
use glam::Vec3;
use std::f32::consts::PI;

use super::adding::{adding, shape, Pass};
use super::avg;
use super::components::{components, Comp, Comps};
use super::lobes::{flip, folded_pdf, lobe_ggx, lobe_value};
use super::tables::GL8;
use crate::interface::cosine_hemisphere;
use crate::microfacet::reflect;
use crate::stack::{Stack, MAX};
use crate::Rgb;

/// The model for one incident direction (upper side of the walked stack).
pub(super) struct Model {
    pass: Pass,
    comps: Comps,
    /// The light direction in the walked orientation (upper hemisphere).
    wi: Vec3,
    /// Virtual incident direction of the transmission lobe (upper hemisphere).
    wt: Vec3,
    /// Normalisation of the diffuse exit shapes (reflection, transmission).
    q_r: Rgb,
    q_t: Rgb,
    /// Reverse components (for the transmission diffuse shape).
    comps_rev: Comps,
    /// Lobe selection probabilities: reflection lobes, transmission, diffuse R, diffuse T.
    probs: ArrayVec<f32, { MAX + 3 }>,
}

impl Model {
    pub(super) fn new(stack: &Stack, wi: Vec3, flipped: bool) -> Model {
        // The propagation direction in the stack frame (for SGGX slabs).
        let dir = if flipped {
            wi * Vec3::new(-1.0, -1.0, 1.0)
        } else {
            -wi
        };
        let comps = components(stack, flipped, dir);
        let mu = wi.z.clamp(1e-4, 1.0);
        let pass = adding(&comps, mu);
        let comps_rev = if pass.diffuse_t != Rgb::ZERO {
            components(stack, !flipped, dir)
        } else {
            Comps::new()
        };
        let q = |comps: &[Comp]| {
            let mut s = Rgb::ZERO;
            for (mu, w) in GL8 {
                s += shape(comps, mu) * (2.0 * mu * w);
            }
            s
        };
        let q_r = if pass.diffuse_r != Rgb::ZERO {
            q(&comps)
        } else {
            Rgb::ZERO
        };
        let q_t = if pass.diffuse_t != Rgb::ZERO {
            q(&comps_rev)
        } else {
            Rgb::ZERO
        };
        let st = (1.0 - pass.trans_mu * pass.trans_mu).max(0.0).sqrt();
        let sxy = (wi.x * wi.x + wi.y * wi.y).sqrt();
        let wt = if sxy > 1e-7 {
            Vec3::new(wi.x / sxy * st, wi.y / sxy * st, pass.trans_mu)
        } else {
            Vec3::new(st, 0.0, pass.trans_mu)
        }
        .normalize_or(Vec3::Z);
        let mut probs = ArrayVec::new();
        let pos = |e: Rgb| {
            let a = avg(e);
            if a.is_finite() && a > 0.0 {
                a
            } else {
                0.0
            }
        };
        for l in &pass.lobes {
            probs.push(pos(l.energy));
        }
        probs.push(pos(pass.trans.energy));
        probs.push(if q_r != Rgb::ZERO {
            pos(pass.diffuse_r)
        } else {
            0.0
        });
        probs.push(if q_t != Rgb::ZERO {
            pos(pass.diffuse_t)
        } else {
            0.0
        });
        let sum: f32 = probs.iter().sum();
        if sum > 0.0 {
            probs.iter_mut().for_each(|p| *p /= sum);
        }
        Model {
            pass,
            comps,
            wi: Vec3::new(wi.x, wi.y, mu).normalize_or(Vec3::Z),
            wt,
            q_r,
            q_t,
            comps_rev,
            probs,
        }
    }

    /// f |cos wo| (walked orientation).
    pub(super) fn eval_cos(&self, wo: Vec3) -> Rgb {
        let mut f = Rgb::ZERO;
        if wo.z > 0.0 {
            for l in &self.pass.lobes {
                f += l.energy * lobe_value(l, self.wi, wo);
            }
            if self.q_r != Rgb::ZERO {
                let s = shape(&self.comps, wo.z);
                f += self.pass.diffuse_r * safe_div(s, self.q_r) * (wo.z / PI);
            }
        } else if wo.z < 0.0 {
            let w = flip(wo);
            if self.pass.trans.energy != Rgb::ZERO {
                f += self.pass.trans.energy * lobe_value(&self.pass.trans, self.wt, w);
            }
            if self.q_t != Rgb::ZERO {
                let s = shape(&self.comps_rev, w.z);
                f += self.pass.diffuse_t * safe_div(s, self.q_t) * (w.z / PI);
            }
        }
        f
    }

    pub(super) fn pdf(&self, wo: Vec3) -> f32 {
        let n = self.pass.lobes.len();
        let mut p = 0.0;
        if wo.z > 0.0 {
            for (l, &pr) in self.pass.lobes.iter().zip(&self.probs) {
                if pr > 0.0 {
                    p += pr * folded_pdf(l.alpha, self.wi, wo);
                }
            }
            p += self.probs[n + 1] * wo.z / PI;
        } else if wo.z < 0.0 {
            let w = flip(wo);
            if self.probs[n] > 0.0 {
                p += self.probs[n] * folded_pdf(self.pass.trans.alpha, self.wt, w);
            }
            p += self.probs[n + 2] * w.z / PI;
        }
        p
    }

    pub(super) fn sample(&self, u: [f32; 3]) -> Option<Vec3> {
        let n = self.pass.lobes.len();
        let mut acc = 0.0;
        let mut pick = None;
        for (i, &p) in self.probs.iter().enumerate() {
            if p > 0.0 {
                acc += p;
                pick = Some(i);
                if u[2] < acc {
                    break;
                }
            }
        }
        let i = pick?;
        let ggx_dir = |alpha: f32, v: Vec3| {
            let ggx = lobe_ggx(alpha);
            let h = ggx.sample_visible(v, [u[0], u[1]]);
            let w = reflect(v, h);
            Vec3::new(w.x, w.y, w.z.abs())
        };
        let wo = if i < n {
            ggx_dir(self.pass.lobes[i].alpha, self.wi)
        } else if i == n {
            flip(ggx_dir(self.pass.trans.alpha, self.wt))
        } else if i == n + 1 {
            cosine_hemisphere([u[0], u[1]])
        } else {
            flip(cosine_hemisphere([u[0], u[1]]))
        };
        let wo = wo.normalize_or_zero();
        (wo.z != 0.0 && wo.is_finite()).then_some(wo)
    }
}

#[inline]
fn safe_div(a: Rgb, b: Rgb) -> Rgb {
    Rgb::select(b.cmpgt(Rgb::ZERO), a / b, Rgb::ZERO)
}
