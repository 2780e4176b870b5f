//! The fast, approximate, deterministic density of `sample` used for MIS.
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
//! It approximates the shape of the exit distribution, not its details; it is exact for a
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

/// Approximate density of `sample(wi)` at `wo`, with `wi` above the surface (the caller
/// mirrors the stack's frame for light from below). For an opaque stack the lobes' mass below
/// the horizon is folded back up (the density of "mirror a sample that went below"), so the
/// density integrates to 1 over the upper hemisphere, where all samples lie.
pub fn approximate_pdf(stack: &Stack, wi: Vec3, wo: Vec3) -> f32 {
    if stack.transmissive() {
        return mixture(stack, wi, wo);
    }
    if wo.z <= 0.0 {
        return 0.0;
    }
    mixture(stack, wi, wo) + mixture(stack, wi, Vec3::new(wo.x, wo.y, -wo.z))
}

/// The mixture of lobes, a normalised density over the whole sphere.
fn mixture(stack: &Stack, wi: Vec3, wo: Vec3) -> f32 {
    let n = stack.n();
    let top_exposed = stack.gaps[0].count == 0 && n > 0 && !stack.interfaces[0].smooth;
    let mut eta = stack.exterior_ior;
    // Top reflection.
    let (w_top, p_top) = if top_exposed {
        let it = &stack.interfaces[0];
        let f = match it.kind {
            Kind::Dielectric => fresnel::dielectric(wi.z.abs(), it.eta_below / it.eta_above),
            _ => 1.0,
        };
        (f, reflection_lobe(&it.ggx, wi, wo))
    } else {
        (0.0, 0.0)
    };
    // Roughness seen by the light that enters and comes back, and how much is scattered.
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
        let tau_s = (stack.gaps[j].tau
            * stack.slabs_of(j).first().map_or(Vec3::ZERO, |s| s.albedo))
        .max_element();
        let tau_t = stack.gaps[j].tau.max_element();
        clear *= (-2.0 * tau_s).exp();
        transmit *= (-2.0 * (tau_t - tau_s).max(0.0)).exp().max(0.05);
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
    let glossy = ((1.0 - base_diffuse) * clear).clamp(0.0, 0.95);
    let t = if stack.transmissive() {
        transmit.clamp(0.05, 0.95)
    } else {
        0.0
    };
    let ggx = Ggx::new(
        alpha2.sqrt().clamp(1e-3, 1.0),
        alpha2.sqrt().clamp(1e-3, 1.0),
    );
    let inner_up = glossy * reflection_lobe(&ggx, wi, wo) + (1.0 - glossy) * cosine_lobe(wo, true);
    let mirrored = Vec3::new(wo.x, wo.y, -wo.z);
    let inner_down =
        glossy * reflection_lobe(&ggx, wi, mirrored) + (1.0 - glossy) * cosine_lobe(wo, false);
    let inner = (1.0 - t) * inner_up + t * inner_down;
    w_top * p_top + (1.0 - w_top) * inner
}
