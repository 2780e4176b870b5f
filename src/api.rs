//! Safe Rust entry points behind the C ABI: check directions, resolve the stack, handle partial
//! coverage (a mixture of resolved variants), hand each variant to the estimator dispatch
//! (`estimator::*_query`) and package the results (never NaN or negative for the caller).

use glam::Vec3;

use crate::descriptor::*;
use crate::estimator::{self, Estimate, PathStats, Tally};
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

/// Resolves `m` at `p` into `stack`.
fn resolve(
    m: &LayeredMaterial,
    p: &LayeredShadingPoint,
    stack: &mut Stack,
) -> Result<(), LayeredStatus> {
    stack::resolve_into(m, p, Reduce::All, &mut |_| {}, stack)
}

pub fn eval(
    m: &LayeredMaterial,
    p: &LayeredShadingPoint,
    wi: [f32; 3],
    wo: [f32; 3],
    seed: u64,
    samples: u32,
) -> Result<([f32; 3], LayeredEvalStats), LayeredStatus> {
    let (wi, wo) = eval_arguments(wi, wo, samples)?;
    let mut stack = Stack::new();
    resolve(m, p, &mut stack)?;
    eval_resolved(m, &stack, wi, wo, seed, samples)
}

/// An eval call's checks before the material's: `samples` > 0, then both directions (unit).
pub fn eval_arguments(
    wi: [f32; 3],
    wo: [f32; 3],
    samples: u32,
) -> Result<(Vec3, Vec3), LayeredStatus> {
    if samples == 0 {
        return Err(LayeredStatus::InvalidArgument);
    }
    Ok((direction(wi)?, direction(wo)?))
}

/// `eval` past its checks: unit directions, `stack` resolved from `m` (`samples` > 0). The
/// batch calls share one resolved stack between rows when no texture can differ. Here and in
/// the other `*_resolved` calls `m` is read only to resolve partial coverage's variants.
pub fn eval_resolved(
    m: &LayeredMaterial,
    stack: &Stack,
    wi: Vec3,
    wo: Vec3,
    seed: u64,
    samples: u32,
) -> Result<([f32; 3], LayeredEvalStats), LayeredStatus> {
    let e = if stack.cover.single() {
        eval_stack(stack, wi, wo, seed, samples)?
    } else {
        eval_covered(m, stack, wi, wo, seed, samples)?
    };
    let stats = LayeredEvalStats {
        paths: samples,
        vertices: e.vertices,
        cap_hits: e.cap_hits,
        std_error: e.std_error.to_array(),
    };
    Ok((sanitize(e.f).to_array(), stats))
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
) -> Result<Estimate, LayeredStatus> {
    let cover = &stack.cover;
    let mut counts = [0u32; 1 << LAYERED_MAX_PARTIAL_COVERAGE];
    let mut pick = Sampler::new(crate::rng::mix64(seed ^ 0xC0FE_C0FE));
    for _ in 0..samples {
        counts[cover.pick(pick.uniform())] += 1;
    }
    let mut tally = Tally::default();
    let mut v_stack = Stack::new();
    for (v, &n) in counts[..cover.variants()].iter().enumerate() {
        if n == 0 {
            continue;
        }
        variant(m, stack, v, &mut v_stack)?;
        // Each variant's paths and walks get their own streams.
        let vseed = crate::rng::mix64(seed ^ (v as u64 + 1).wrapping_mul(0x9E37_79B9));
        let mut e = eval_stack(&v_stack, wi, wo, vseed, n)?;
        e.f = sanitize(e.f);
        tally.add_estimate(&e, n);
    }
    Ok(tally.finish())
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
    stack: &Stack,
    wi: Vec3,
    wo: Vec3,
    seed: u64,
    samples: u32,
) -> Result<Estimate, LayeredStatus> {
    estimator::eval_query(stack, stack.two_sided, wi, wo, seed, samples).map_err(|e| e.status)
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
    resolve(m, p, &mut stack)?;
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
    let mut stats = PathStats::default();
    let drawn = estimator::sample_query(stack, stack.two_sided, wi, &mut rng, &mut stats);
    let cap_hit = if stats.cap_hit {
        LAYERED_SAMPLE_CAP_HIT
    } else {
        0
    };
    let none = LayeredSample::default();
    let Some(s) = drawn else {
        return Ok(LayeredSample {
            flags: cap_hit,
            ..none
        });
    };
    let weight = sanitize(s.weight);
    if s.wo.z == 0.0 || weight == Rgb::ZERO {
        return Ok(none);
    }
    // Reflection or transmission relative to the side light came from.
    let mut flags = if s.reflected() {
        LAYERED_SAMPLE_REFLECTION
    } else {
        LAYERED_SAMPLE_TRANSMISSION
    };
    if s.delta {
        flags |= LAYERED_SAMPLE_DELTA;
    }
    flags |= cap_hit;
    Ok(LayeredSample {
        wo: s.wo.to_array(),
        weight: weight.to_array(),
        pdf: if s.delta {
            0.0
        } else if whole.cover.single() {
            finite_or_zero(s.pdf(stack))
        } else {
            pdf_resolved(m, whole, wi, s.wo)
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
    resolve(m, p, &mut stack)?;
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
            total += w * f64::from(pdf_stack(&v_stack, wi, wo));
        }
        return finite_or_zero(total as f32);
    }
    pdf_stack(stack, wi, wo)
}

/// `pdf` on one stack that is the whole BSDF.
fn pdf_stack(stack: &Stack, wi: Vec3, wo: Vec3) -> f32 {
    finite_or_zero(estimator::pdf_query(stack, stack.two_sided, wi, wo))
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
