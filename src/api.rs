//! Safe Rust entry points behind the C ABI: resolve the stack, check directions, run the
//! estimator, package the results.

use glam::Vec3;

use crate::descriptor::*;
use crate::estimator::{self, unidirectional::PathStats};
use crate::rng::Sampler;
use crate::stack::{self, Reduce, Stack};
use crate::status::LayeredStatus;
use crate::Rgb;

/// Unit direction, or `InvalidDirection` for NaN, infinite or zero-length input.
pub fn direction(w: [f32; 3]) -> Result<Vec3, LayeredStatus> {
    let v = Vec3::from_array(w);
    // Scale first so that huge finite components do not overflow the length.
    let m = v.abs().max_element();
    if !v.is_finite() || !(m > 0.0) {
        return Err(LayeredStatus::InvalidDirection);
    }
    let v = v / m;
    Ok(v / v.length())
}

/// Whether a direction lies on a side of the surface where the stack can receive or emit light.
fn usable(stack: &Stack, w: Vec3) -> bool {
    w.z > 0.0 || (w.z < 0.0 && stack.transmissive())
}

const MIRROR: Vec3 = Vec3::new(1.0, 1.0, -1.0);

/// Two-sided opaque stacks see light from below as if it came from above: returns the factor
/// that maps the query's directions to the stack's (and back).
fn side(m: &LayeredMaterial, stack: &Stack, wi: Vec3) -> Vec3 {
    if m.flags & LAYERED_FLAG_TWO_SIDED != 0 && !stack.transmissive() && wi.z < 0.0 {
        MIRROR
    } else {
        Vec3::ONE
    }
}

pub fn eval(
    m: &LayeredMaterial,
    p: &LayeredShadingPoint,
    wi: [f32; 3],
    wo: [f32; 3],
    seed: u64,
    samples: u32,
) -> Result<([f32; 3], LayeredEvalStats), LayeredStatus> {
    if samples == 0 {
        return Err(LayeredStatus::InvalidArgument);
    }
    let (wi, wo) = (direction(wi)?, direction(wo)?);
    let mut stack = Stack::new();
    stack::resolve_into(m, p, Reduce::All, &mut |_| {}, &mut stack)?;
    eval_resolved(m, &stack, wi, wo, seed, samples)
}

/// `eval` past its checks: unit directions, `stack` resolved from `m` (`samples` > 0). The
/// batch calls share one resolved stack between rows when no texture can differ.
pub fn eval_resolved(
    m: &LayeredMaterial,
    stack: &Stack,
    wi: Vec3,
    wo: Vec3,
    seed: u64,
    samples: u32,
) -> Result<([f32; 3], LayeredEvalStats), LayeredStatus> {
    if stack.estimator == LayeredEstimator::Bidirectional
        && estimator::bidirectional::unsupported(stack)
    {
        return Err(LayeredStatus::Unsupported);
    }
    let k = side(m, stack, wi);
    let (wi, wo) = (wi * k, wo * k);
    let mut out = LayeredEvalStats {
        paths: samples,
        ..Default::default()
    };
    if !usable(stack, wi) || !usable(stack, wo) {
        return Ok(([0.0; 3], out));
    }
    let mut rng = Sampler::new(seed);
    let (f, err, stats, caps) = estimator::eval(stack, wi, wo, samples, &mut rng);
    out.vertices = stats.vertices;
    out.cap_hits = caps;
    out.std_error = err.to_array();
    Ok((sanitize(f).to_array(), out))
}

pub fn sample(
    m: &LayeredMaterial,
    p: &LayeredShadingPoint,
    wi: [f32; 3],
    seed: u64,
) -> Result<LayeredSample, LayeredStatus> {
    sample_with(m, p, wi, Sampler::new(seed))
}

/// `sample` drawing its numbers from `rng` (e.g. one that serves caller-supplied uniforms first).
pub fn sample_with(
    m: &LayeredMaterial,
    p: &LayeredShadingPoint,
    wi: [f32; 3],
    rng: Sampler,
) -> Result<LayeredSample, LayeredStatus> {
    let wi = direction(wi)?;
    let mut stack = Stack::new();
    stack::resolve_into(m, p, Reduce::All, &mut |_| {}, &mut stack)?;
    sample_resolved(m, &stack, wi, rng)
}

/// `sample` past its checks: a unit `wi`, `stack` resolved from `m`, numbers from `rng`.
pub fn sample_resolved(
    m: &LayeredMaterial,
    stack: &Stack,
    wi: Vec3,
    mut rng: Sampler,
) -> Result<LayeredSample, LayeredStatus> {
    let k = side(m, stack, wi);
    let wi = wi * k;
    let none = LayeredSample::default();
    if !usable(stack, wi) {
        return Ok(none);
    }
    let mut stats = PathStats::default();
    let Some((wo, weight, delta)) = estimator::sample(stack, wi, &mut rng, &mut stats) else {
        return Ok(LayeredSample {
            flags: if stats.cap_hit {
                LAYERED_SAMPLE_CAP_HIT
            } else {
                0
            },
            ..none
        });
    };
    let weight = sanitize(weight);
    if wo.z == 0.0 || weight == Rgb::ZERO {
        return Ok(none);
    }
    // Reflection or transmission relative to the side light came from.
    let mut flags = if (wo.z > 0.0) == (wi.z > 0.0) {
        LAYERED_SAMPLE_REFLECTION
    } else {
        LAYERED_SAMPLE_TRANSMISSION
    };
    if delta {
        flags |= LAYERED_SAMPLE_DELTA;
    }
    if stats.cap_hit {
        flags |= LAYERED_SAMPLE_CAP_HIT;
    }
    Ok(LayeredSample {
        wo: (wo * k).to_array(),
        weight: weight.to_array(),
        pdf: if delta {
            0.0
        } else {
            finite_or_zero(estimator::pdf(stack, wi, wo))
        },
        flags,
    })
}

pub fn pdf(
    m: &LayeredMaterial,
    p: &LayeredShadingPoint,
    wi: [f32; 3],
    wo: [f32; 3],
    _seed: u64,
) -> Result<f32, LayeredStatus> {
    let (wi, wo) = (direction(wi)?, direction(wo)?);
    let mut stack = Stack::new();
    stack::resolve_into(m, p, Reduce::All, &mut |_| {}, &mut stack)?;
    Ok(pdf_resolved(m, &stack, wi, wo))
}

/// `pdf` past its checks: unit directions, `stack` resolved from `m`.
pub fn pdf_resolved(m: &LayeredMaterial, stack: &Stack, wi: Vec3, wo: Vec3) -> f32 {
    let k = side(m, stack, wi);
    let (wi, wo) = (wi * k, wo * k);
    if !usable(stack, wi) || !usable(stack, wo) {
        return 0.0;
    }
    finite_or_zero(estimator::pdf(stack, wi, wo))
}

/// A density that underflowed or overflowed (degenerate but legal IORs) becomes 0.
fn finite_or_zero(p: f32) -> f32 {
    if p.is_finite() && p > 0.0 {
        p
    } else {
        0.0
    }
}

/// Non-finite or negative channels (a numerical accident) become 0, never NaN for the caller.
fn sanitize(v: Rgb) -> Rgb {
    Rgb::select(v.is_finite_mask() & v.cmpgt(Rgb::ZERO), v, Rgb::ZERO)
}
