//! A fast deterministic approximation of the layered BSDF: the statistical adding-doubling of
//! Belcour 2018 ("Efficient Rendering of Layered Materials using an Atomic Decomposition with
//! Statistical Operators", SIGGRAPH 2018), written here from the paper's math, with one
//! extension (a diffuse population, below).
//!
//! # The model
//!
//! For a light direction `wi` the stack is walked top to bottom once. Every component (an
//! interface or a medium slab) is described by its reflection and transmission operators from
//! above and from below, and the operators of the stack above the current depth are combined
//! with the new component by the adding equations (geometric series of inter-reflections):
//!
//! ```text
//! R0i' = R0i + Ti0 (1 - R12 Ri0)^-1 R12 T0i      T0i' = T12 (1 - Ri0 R12)^-1 T0i
//! Ri0' = R21 + T12 (1 - Ri0 R12)^-1 Ri0 T21      Ti0' = Ti0 (1 - R12 Ri0)^-1 T21
//! ```
//!
//! Light comes in two populations, so each operator is a lower-triangular 2x2 matrix of RGB
//! energies (directional -> directional, directional -> diffuse, diffuse -> diffuse):
//!
//! - **Directional** light is Belcour's: a lobe tracked by its energy, its mean direction (the
//!   cosine, refracted by Snell's law at each dielectric, mirrored at reflections) and its
//!   variance. Variances add along a path, are scaled by the refraction Jacobian
//!   `eta1 cos1 / (eta2 cos2)` when a lobe crosses an interface, and map to GGX roughness by
//!   Belcour's `v(a) = a^1.1 / (1 - a^1.1)`. The directional reflectance of an interface is
//!   the GGX directional albedo with Fresnel, FGD(cos, alpha, eta), evaluated with the
//!   roughness of the interface widened by the variance of the light arriving at it (as
//!   Belcour does); a rough transmission adds the variance of
//!   `alpha |1 - J| / 2` (the deflection of a refracted ray by a tilted microfacet). Every
//!   interface that reflects directional light yields one GGX reflection lobe of the output
//!   (its energy is the directional entry of `Ti0 (1 - R12 Ri0)^-1 R12 T0i`); what is
//!   transmitted through the bottom of a transmissive stack is one GGX lobe around the
//!   refracted mean direction.
//! - **Diffuse** light (which Belcour does not model; he has no diffuse bases and keeps only
//!   forward single scattering in media) is light whose direction has been randomised: what a
//!   Lambertian base reflects and what media scatter out of the forward peak. It is propagated
//!   with hemispherically averaged operators (cosine-weighted averages of FGD, so a dielectric
//!   seen from its dense side reflects diffuse light strongly, total internal reflection
//!   included) and leaves the stack as one diffuse lobe per side, whose energy comes from the
//!   adding equations at `wi` and whose shape in `wo` is the directional transmittance of the
//!   stack from `wo` down to the first component that makes diffuse light (reciprocity),
//!   normalised to that energy.
//!
//! Components:
//!
//! - **Dielectric**: IOR ratio below/above, isotropic roughness `sqrt(ax ay)` (anisotropy is
//!   not modelled). Beyond the critical angle the mean refracted direction is clamped to a
//!   cosine of about 0.045 (a rough interface still transmits a little there).
//! - **Conductor**: complex Fresnel (`crate::fresnel::conductor`) integrated over the visible
//!   normals at run time (a fixed 4x4 point set), as it depends on two RGB parameters.
//! - **Lambertian base**: turns all directional light into diffuse light (albedo), and
//!   reflects diffuse light with its albedo.
//! - **Medium slab**: Belcour's medium operator, i.e. transmittance along the mean direction,
//!   `exp(-tau / cos)`, plus the forward-scattered light kept in the directional lobe with a
//!   variance from the Henyey-Greenstein `g`. The forward part is taken by the similarity
//!   relation (a fraction `g` of each scattering event, for `g > 0`, continues forward, which
//!   scales the optical depth by `1 - albedo g` and the albedo to `albedo (1 - g) / (1 - albedo
//!   g)`); its variance is that of a GGX lobe of roughness `sqrt(1 - g)`, weighted by the
//!   fraction of the transmitted energy that was scattered. The rest of the collided energy
//!   becomes diffuse light: the first scattering (scaled albedo times collided energy) sends
//!   half up and half into the slab, and diffuse light is reflected and transmitted by the
//!   two-stream (Kubelka-Munk) solution for the scaled slab.
//! - **SGGX (microflake) slabs**: direction-dependent extinction is not modelled through the
//!   walk; each SGGX slab becomes a Henyey-Greenstein slab with the extinction along the
//!   incident direction `wi` (in the stack frame, not refracted) and `g` the mean scattering
//!   cosine of the SGGX phase function for light propagating along it (a deterministic 8x8
//!   quadrature). Anisotropic lobe shapes (e.g. the sheen of fibres) are not reproduced.
//! - **Smooth interfaces** (alpha 0) have zero variance; lobes are given at least roughness
//!   `MIN_LOBE_ALPHA` (1e-3), i.e. they are very narrow, non-delta GGX lobes, so `sample` never
//!   reports a delta lobe and eval, sample and pdf stay consistent.
//! - **Normal maps** are ignored (Belcour's operators are for flat layers): micro-frames of the
//!   resolved stack are not used.
//!
//! Light from below a transmissive stack is handled by walking the stack bottom to top (the
//! flipped stack).
//!
//! # Evaluation, sampling, density
//!
//! Each GGX lobe `k` of energy `c_k` and roughness `a_k` for an incident direction `v` (the
//! light direction for reflection; for transmission, the mirror image of the mean refracted
//! direction, with `wo` mirrored to the upper side) is defined through its *sampling* density:
//! `f_k |cos wo| = c_k p_k(wo)`, where `p_k` is the density of reflecting `v` about a GGX
//! visible normal, with the part of it that falls below the horizon folded back above
//! (mirrored in z). So `p_k` integrates to exactly 1, `sample` draws a lobe with probability
//! proportional to its mean energy and a direction from it, `pdf` is the exact mixture density
//! and the weight eval |cos| / pdf is exact relative to eval. The diffuse lobes are sampled
//! cosine-weighted. The model is not reciprocal (as Belcour's), and it is a deterministic
//! approximation: energy-conserving, but biased.
//!
//! # Known limitations (measured against the unidirectional estimator, tests/approximate.rs)
//!
//! Albedo is 5-8% high for a coated diffuse base and up to ~16% high for a coated rough
//! conductor at oblique incidence (light trapped by total internal reflection under a rough
//! coat is only partly captured by the statistical TIR term). Stacks with scattering media
//! between interfaces are 18-60% too bright: the diffuse population's slab operators
//! overestimate what escapes. Off-specular f can be off by tens of percent in those stacks.
//!
//! # Tables
//!
//! FGD(cos, alpha, eta) for dielectrics (including total internal reflection for eta < 1) and
//! its cosine-weighted hemispherical average are material-independent and computed by the
//! library at first use (`std::sync::OnceLock`, numerical integration over 8x8 visible-normal
//! points per entry, a few milliseconds in an optimised build), immutable afterwards. The IOR
//! ratio axis covers 1/8..8 (values outside are clamped). Nothing is precomputed per material;
//! the hot calls allocate nothing.
//!
//! # Files
//!
//! `approximate/`: `tables.rs` (FGD tables), `components.rs` (the stack as components),
//! `operators.rs` (the 2x2 operators of one component), `adding.rs` (the adding pass),
//! `lobes.rs` (lobes in directions), `model.rs` (the model of one incident direction); this
//! file: the variance mapping and the eval, sample and pdf entry points.

mod adding;
mod components;
mod lobes;
mod model;
mod operators;
mod tables;

use glam::Vec3;

use crate::stack::Stack;
use crate::Rgb;
use model::Model;

/// Smallest roughness of an output lobe (smooth interfaces give zero variance).
pub const MIN_LOBE_ALPHA: f32 = 1e-3;

/// Largest roughness the variance mapping returns.
const MAX_ALPHA: f32 = 1.0;

/// The variance of a lobe of GGX roughness `alpha` (Belcour 2018's mapping, `roughness` its
/// inverse).
#[inline]
fn variance(alpha: f32) -> f32 {
    let a = alpha.clamp(0.0, 0.999).powf(1.1);
    a / (1.0 - a)
}

#[inline]
fn roughness(v: f32) -> f32 {
    if !(v > 0.0) {
        return 0.0;
    }
    if !v.is_finite() {
        return MAX_ALPHA;
    }
    (v / (1.0 + v)).powf(1.0 / 1.1).min(MAX_ALPHA)
}

/// The mean of the channels.
#[inline]
fn avg(c: Rgb) -> f32 {
    (c.x + c.y + c.z) / 3.0
}

#[inline]
fn sanitize(v: Rgb) -> Rgb {
    Rgb::select(v.is_finite_mask() & v.cmpgt(Rgb::ZERO), v, Rgb::ZERO)
}

/// The model for `wi` and the orientation factor that maps directions into it, or None when
/// light cannot arrive from `wi`'s side.
fn model(stack: &Stack, wi: Vec3) -> Option<(Model, Vec3)> {
    if !wi.is_finite() || wi.z == 0.0 {
        return None;
    }
    if wi.z > 0.0 {
        Some((Model::new(stack, wi, false), Vec3::ONE))
    } else if stack.transmissive() {
        let k = Vec3::new(1.0, 1.0, -1.0);
        Some((Model::new(stack, wi * k, true), k))
    } else {
        None
    }
}

/// Whether `w` lies on its side of the outermost interface's micro-frame (normal maps on
/// smooth interfaces; rough ones never block, see `normal_map.rs`): the statistical model
/// ignores normal maps otherwise, but must not light what the unbiased estimators block.
fn visible(stack: &Stack, w: Vec3) -> bool {
    let outer = if w.z > 0.0 {
        stack.interfaces.first()
    } else {
        stack.interfaces.last()
    };
    match outer.filter(|i| i.smooth).and_then(|i| i.frame) {
        Some(f) => f.to_local(w).z * w.z > 0.0,
        None => true,
    }
}

/// f(wi, wo) without the cosine.
pub fn eval(stack: &Stack, wi: Vec3, wo: Vec3) -> Rgb {
    if !visible(stack, wi) || !visible(stack, wo) {
        return Rgb::ZERO;
    }
    let Some((m, k)) = model(stack, wi) else {
        return Rgb::ZERO;
    };
    let wo = wo * k;
    if !wo.is_finite() || !(wo.z.abs() > 1e-7) {
        return Rgb::ZERO;
    }
    sanitize(m.eval_cos(wo) / wo.z.abs())
}

/// A sampled direction, weight f |cos| / pdf and whether it is a delta lobe (never: smooth
/// interfaces give narrow GGX lobes).
pub fn sample(stack: &Stack, wi: Vec3, u: [f32; 3]) -> Option<(Vec3, Rgb, bool)> {
    if !visible(stack, wi) {
        return None;
    }
    let (m, k) = model(stack, wi)?;
    let wo = m.sample(u)?;
    if !visible(stack, wo * k) {
        return None;
    }
    if !(wo.z.abs() > 1e-7) {
        return None;
    }
    let p = m.pdf(wo);
    if !(p > 0.0) || !p.is_finite() {
        return None;
    }
    let w = sanitize(m.eval_cos(wo) / p);
    (w != Rgb::ZERO).then_some((wo * k, w, false))
}

/// The exact density of `sample`.
pub fn pdf(stack: &Stack, wi: Vec3, wo: Vec3) -> f32 {
    if !visible(stack, wi) || !visible(stack, wo) {
        return 0.0;
    }
    let Some((m, k)) = model(stack, wi) else {
        return 0.0;
    };
    let wo = wo * k;
    if !wo.is_finite() || !(wo.z.abs() > 1e-7) {
        return 0.0;
    }
    let p = m.pdf(wo);
    if p.is_finite() && p > 0.0 {
        p
    } else {
        0.0
    }
}
