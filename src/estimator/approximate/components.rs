//! The components of the stack (interfaces and medium slabs), in the order light from the
//! incident side meets them.

use arrayvec::ArrayVec;
use glam::Vec3;

use crate::interface::Kind;
use crate::stack::{Stack, MAX};
use crate::Rgb;

#[derive(Clone, Copy, Debug)]
pub(super) enum Comp {
    /// `eta` = IOR beyond / IOR on the incident side.
    Dielectric {
        alpha: f32,
        eta: f32,
    },
    Conductor {
        alpha: f32,
        eta: Rgb,
        k: Rgb,
    },
    Diffuse {
        albedo: Rgb,
    },
    Slab {
        tau: Rgb,
        albedo: Rgb,
        g: f32,
    },
}

impl Comp {
    /// Whether it turns directional light into diffuse light.
    pub(super) fn makes_diffuse(&self) -> bool {
        match *self {
            Comp::Diffuse { albedo } => albedo != Rgb::ZERO,
            Comp::Slab { albedo, .. } => albedo != Rgb::ZERO,
            _ => false,
        }
    }
}

pub(super) type Comps = ArrayVec<Comp, { 2 * MAX + 1 }>;

/// The components met walking the stack (`flipped`: bottom to top). SGGX slabs become
/// Henyey-Greenstein slabs with the extinction and the mean scattering cosine of light
/// propagating along `dir` (the incident direction in the stack frame, not refracted).
pub(super) fn components(stack: &Stack, flipped: bool, dir: Vec3) -> Comps {
    let mut out = Comps::new();
    let push_gap = |out: &mut Comps, g: usize| {
        let slabs = stack.slabs_of(g);
        let mut add = |s: &crate::medium::Slab| {
            let tau = s.sigma_t_along(dir) * s.thickness;
            if tau != Rgb::ZERO {
                out.push(Comp::Slab {
                    tau,
                    albedo: s.albedo,
                    g: s.mean_cosine(dir),
                });
            }
        };
        if flipped {
            slabs.iter().rev().for_each(&mut add);
        } else {
            slabs.iter().for_each(&mut add);
        }
    };
    let interface = |out: &mut Comps, i: usize| {
        let it = &stack.interfaces[i];
        let alpha = if it.smooth {
            0.0
        } else {
            (it.ggx.ax * it.ggx.ay).sqrt()
        };
        let c = match it.kind {
            Kind::Dielectric => {
                let eta = if flipped {
                    it.eta_above / it.eta_below
                } else {
                    it.eta_below / it.eta_above
                };
                Comp::Dielectric { alpha, eta }
            }
            Kind::Conductor { eta, k } => Comp::Conductor { alpha, eta, k },
            Kind::Diffuse { albedo } => Comp::Diffuse { albedo },
        };
        out.push(c);
    };
    let n = stack.n();
    if !flipped {
        for g in 0..n {
            push_gap(&mut out, g);
            interface(&mut out, g);
        }
        if stack.transmissive() && stack.gaps.len() > n {
            push_gap(&mut out, n);
        }
    } else {
        if stack.gaps.len() > n {
            push_gap(&mut out, n);
        }
        for g in (0..n).rev() {
            interface(&mut out, g);
            push_gap(&mut out, g);
        }
    }
    out
}
