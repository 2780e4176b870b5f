//! The MIS density of the Monte Carlo estimators' `sample`: a fast deterministic mixture.
//!
//! It is a mixture of closed-form lobes, each a normalised density on the whole sphere, so the
//! mixture integrates to exactly 1 and no random numbers are needed (deterministic, hence
//! trivially independent of the eval/sample paths, as MIS requires):
//! * the top interface's own reflection lobe (exact visible-normal density), weighted by its
//!   Fresnel reflectance at the macro normal;
//! * for the light that enters: a glossy lobe around the mirror direction with the base's
//!   roughness widened by every interface it crosses twice, and a cosine lobe for what the
//!   media and diffuse bases scatter (never below 5%, so the density is positive wherever the
//!   BSDF can be);
//! * for stacks that transmit: the same two lobes mirrored below the surface, weighted by a
//!   crude estimate of the transmitted fraction.
//!
//! For opaque stacks the mass below the horizon is folded back up.
//!
//! It models the shape of the exit distribution, not its details; it is exact for a
//! single interface (handled by the closed form before we get here).

use glam::Vec3;
use std::f32::consts::PI;

use crate::fresnel;
use crate::interface::Kind;
use crate::microfacet::Ggx;
use crate::stack::Stack;

/// Density of reflecting `wi` about a visible normal of `ggx`: a normalised density over the
/// sphere of `wo`.
fn reflection_lobe(ggx: &Ggx, wi: Vec3, wo: Vec3) -> f32 {
    let h = wi + wo;
    if h.length_squared() < 1e-12 {
        return 0.0;
    }
    // Only normals in the upper hemisphere reflect `wi` to `wo`.
    let h = h.normalize();
    let wh = wi.dot(h);
    if h.z <= 0.0 || wh <= 0.0 {
        return 0.0;
    }
    ggx.d_visible(wi, h) / (4.0 * wh)
}

fn cosine_lobe(wo: Vec3, upper: bool) -> f32 {
    if (wo.z > 0.0) == upper {
        wo.z.abs() / PI
    } else {
        0.0
    }
}

/// The mixture's density of `sample(wi)` at `wo`, with `wi` above the surface (the caller
/// mirrors the stack's frame for light from below: `from_above` false, where the top's lobe
/// keeps its Fresnel weight since the sampler enters through the bottom). For an opaque stack the lobes' mass below
/// the horizon is folded back up (the density of "mirror a sample that went below"), so the
/// density integrates to 1 over the upper hemisphere, where all samples lie.
pub fn mixture_pdf(stack: &Stack, wi: Vec3, wo: Vec3, from_above: bool) -> f32 {
    let m = Mixture::new(stack, wi, from_above);
    if stack.transmissive() {
        return m.density(wi, wo);
    }
    if wo.z <= 0.0 {
        return 0.0;
    }
    m.density(wi, wo) + m.density(wi, Vec3::new(wo.x, wo.y, -wo.z))
}

/// The mixture's weights and lobes for one `wi`.
struct Mixture {
    /// Weight and roughness of the top interface's reflection lobe.
    w_top: f32,
    top: Ggx,
    /// Share of the glossy lobe (vs the cosine lobe) in what enters.
    glossy: f32,
    ggx: Ggx,
    /// Share of what enters that leaves through the bottom.
    t: f32,
}

impl Mixture {
    fn new(stack: &Stack, wi: Vec3, from_above: bool) -> Mixture {
        let n = stack.n();
        let top_exposed = stack.gaps[0].count == 0 && n > 0 && !stack.interfaces[0].smooth;
        let (w_top, top) = if top_exposed {
            let it = &stack.interfaces[0];
            let f = match it.kind {
                Kind::Dielectric => fresnel::dielectric(wi.z.abs(), it.eta_below / it.eta_above),
                _ => 1.0,
            };
            // The sampler's own choice at the top for light from above (`sample_entry`).
            let f = if from_above && !it.stochastic() {
                crate::interface::entry_reflection(f, stack.entry_albedo())
            } else {
                f
            };
            (f, it.ggx)
        } else {
            (0.0, Ggx::new(1.0, 1.0))
        };
        // Roughness seen by the light that enters and comes back, and how much is scattered.
        let mut eta = stack.exterior_ior;
        let mut alpha2 = 0.0f32;
        let mut clear = 1.0f32; // probability of no scattering in media
        let mut transmit = 1.0f32;
        let mut base_diffuse = 0.0;
        for (j, it) in stack.interfaces.iter().enumerate() {
            let a2 = if it.smooth {
                0.0
            } else {
                it.ggx.ax * it.ggx.ay
            };
            let gap = &stack.gaps[j];
            if gap.count > 0 {
                let albedo = stack.slabs_of(j)[0].albedo;
                let tau_s = (gap.tau * albedo).max_element();
                let tau_t = gap.tau.max_element();
                clear *= (-2.0 * tau_s).exp();
                transmit *= (-2.0 * (tau_t - tau_s).max(0.0)).exp().max(0.05);
            }
            match it.kind {
                Kind::Dielectric => {
                    alpha2 += if j == 0 { 0.5 * a2 } else { a2 };
                    transmit *= 1.0 - fresnel::dielectric(1.0, it.eta_below / eta.max(1e-3));
                    eta = it.eta_below;
                }
                Kind::Conductor { .. } => {
                    alpha2 += 4.0 * a2;
                    transmit = 0.0;
                }
                Kind::Diffuse { .. } => {
                    base_diffuse = 1.0;
                    transmit = 0.0;
                }
            }
        }
        let a = alpha2.sqrt().clamp(1e-3, 1.0);
        Mixture {
            w_top,
            top,
            glossy: ((1.0 - base_diffuse) * clear).clamp(0.0, 0.95),
            ggx: Ggx::new(a, a),
            t: if stack.transmissive() {
                transmit.clamp(0.05, 0.95)
            } else {
                0.0
            },
        }
    }

    /// The mixture, a normalised density over the whole sphere.
    fn density(&self, wi: Vec3, wo: Vec3) -> f32 {
        let lobe = |w: Vec3, upper: bool| {
            self.glossy * reflection_lobe(&self.ggx, wi, w)
                + (1.0 - self.glossy) * cosine_lobe(wo, upper)
        };
        let mut inner = (1.0 - self.t) * lobe(wo, true);
        if self.t > 0.0 {
            inner += self.t * lobe(Vec3::new(wo.x, wo.y, -wo.z), false);
        }
        let top = if self.w_top > 0.0 {
            self.w_top * reflection_lobe(&self.top, wi, wo)
        } else {
            0.0
        };
        top + (1.0 - self.w_top) * inner
    }
}
