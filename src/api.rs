//! Safe Rust entry points behind the C ABI: resolve the stack, check directions, run the
//! estimator, package the results.

use glam::{DVec3, Vec3};

use crate::descriptor::*;
use crate::estimator::{self, unidirectional::PathStats};
use crate::rng::Sampler;
use crate::stack::{self, Reduce, Stack};
use crate::status::LayeredStatus;
use crate::validate::Valid;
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
    if !stack.cover.single() {
        return eval_covered(m, stack, wi, wo, seed, samples);
    }
    eval_stack(m, stack, wi, wo, seed, seed, samples)
}

/// A partially covered material: each path evaluates a coverage variant drawn with its
/// weight. The paths are counted per variant first, each drawn variant is resolved once and
/// evaluated with its share, and the paths' sums are pooled (mean and standard error).
fn eval_covered(
    m: &LayeredMaterial,
    stack: &Stack,
    wi: Vec3,
    wo: Vec3,
    seed: u64,
    samples: u32,
) -> Result<([f32; 3], LayeredEvalStats), LayeredStatus> {
    let cover = &stack.cover;
    let mut counts = [0u32; 1 << LAYERED_MAX_PARTIAL_COVERAGE];
    let mut pick = Sampler::new(crate::rng::mix64(seed ^ 0xC0FE_C0FE));
    for _ in 0..samples {
        counts[cover.pick(pick.uniform())] += 1;
    }
    let mut out = LayeredEvalStats {
        paths: samples,
        ..Default::default()
    };
    let (mut sum, mut sum2) = (DVec3::ZERO, DVec3::ZERO);
    let mut v_stack = Stack::new();
    for (v, &n) in counts[..cover.variants()].iter().enumerate() {
        if n == 0 {
            continue;
        }
        variant(m, stack, v, &mut v_stack)?;
        // Each variant's paths and walks get their own streams.
        let vseed = crate::rng::mix64(seed ^ (v as u64 + 1).wrapping_mul(0x9E37_79B9));
        let (f, e) = eval_stack(m, &v_stack, wi, wo, vseed, vseed, n)?;
        let (f, err, k) = (
            Vec3::from_array(f).as_dvec3(),
            Vec3::from_array(e.std_error).as_dvec3(),
            n as f64,
        );
        sum += f * k;
        // Back from the standard error to the sum of squares (err^2 = (s2 / n - f^2) / (n - 1)).
        sum2 += (err * err * (k - 1.0) + f * f) * k;
        out.vertices += e.vertices;
        out.cap_hits += e.cap_hits;
    }
    let n = samples as f64;
    let mean = sum / n;
    if samples > 1 {
        out.std_error = ((sum2 / n - mean * mean).max(DVec3::ZERO) / (n - 1.0))
            .sqrt()
            .as_vec3()
            .to_array();
    }
    Ok((sanitize(mean.as_vec3()).to_array(), out))
}

/// Resolves coverage variant `v` of `stack.cover` (at the point `stack` was resolved at).
fn variant(
    m: &LayeredMaterial,
    stack: &Stack,
    v: usize,
    into: &mut Stack,
) -> Result<f64, LayeredStatus> {
    let (absent, w) = stack.cover.variant(v);
    let point = stack.point;
    stack::resolve_variant(
        Valid::status(m)?,
        &point,
        Reduce::All,
        &mut |_| {},
        into,
        absent,
    )?;
    Ok(w)
}

/// `eval` on one stack that is the whole BSDF (no partial coverage left).
fn eval_stack(
    m: &LayeredMaterial,
    stack: &Stack,
    wi: Vec3,
    wo: Vec3,
    seed: u64,
    walk_seed: u64,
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
    stack.seed(walk_seed);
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
    // A partially covered material samples one variant, drawn with its weight (unbiased for
    // the mixture); its pdf is the mixture's. The choice takes bits of the seeded stream, not
    // the caller's uniforms, which stay for the estimator.
    let mut v_stack;
    let whole = stack;
    let stack = if whole.cover.single() {
        whole
    } else {
        let u = (rng.next_u64() >> 40) as f32 * (1.0 / 16_777_216.0);
        v_stack = Stack::new();
        variant(m, whole, whole.cover.pick(u), &mut v_stack)?;
        &v_stack
    };
    if stack.interfaces.iter().any(|i| i.stochastic()) {
        stack.seed(rng.next_u64());
    }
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
        } else if whole.cover.single() {
            finite_or_zero(estimator::pdf(stack, wi, wo))
        } else {
            pdf_resolved(m, whole, wi * k, wo * k)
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

/// `pdf` past its checks: unit directions, `stack` resolved from `m`. With partial coverage,
/// the deterministic mixture of the variants' densities, each weighted by its share.
pub fn pdf_resolved(m: &LayeredMaterial, stack: &Stack, wi: Vec3, wo: Vec3) -> f32 {
    if !stack.cover.single() {
        let mut v_stack = Stack::new();
        let mut total = 0.0f64;
        for v in 0..stack.cover.variants() {
            // The material was validated with `stack`, so resolving a variant cannot fail.
            let Ok(w) = variant(m, stack, v, &mut v_stack) else {
                return 0.0;
            };
            total += w * f64::from(pdf_stack(m, &v_stack, wi, wo));
        }
        return finite_or_zero(total as f32);
    }
    pdf_stack(m, stack, wi, wo)
}

/// `pdf` on one stack that is the whole BSDF.
fn pdf_stack(m: &LayeredMaterial, stack: &Stack, wi: Vec3, wo: Vec3) -> f32 {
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
