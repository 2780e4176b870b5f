//! Safe Rust entry points behind the C ABI: resolve the stack, check directions, run the
//! estimator, package the results.

use glam::{DVec3, Vec3};

use crate::coverage::Cover;
use crate::descriptor::*;
use crate::estimator::{self, unidirectional::PathStats};
use crate::rng::Sampler;
use crate::stack::{self, Reduce, Stack};
use crate::status::LayeredStatus;
use crate::validate;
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

/// Resolves coverage variant `v` of `cover` into `stack`.
fn variant(
    m: &LayeredMaterial,
    p: &LayeredShadingPoint,
    cover: &Cover,
    v: usize,
    stack: &mut Stack,
) -> Result<f64, LayeredStatus> {
    let (absent, w) = cover.variant(v);
    stack::resolve_variant(m, p, Reduce::All, &mut |_| {}, stack, absent)?;
    Ok(w)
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
    validate::status(m)?;
    let cover = Cover::new(m, p)?;
    let mut stack = Stack::new();
    let mut out = LayeredEvalStats {
        paths: samples,
        ..Default::default()
    };
    let mut rng = Sampler::new(seed);
    if cover.single() {
        variant(m, p, &cover, 0, &mut stack)?;
        let (f, err, stats, caps) = eval_stack(m, &stack, wi, wo, samples, seed, &mut rng)?;
        out.vertices = stats.vertices;
        out.cap_hits = caps;
        out.std_error = err.to_array();
        return Ok((sanitize(f).to_array(), out));
    }
    // Each path evaluates a variant drawn with its weight: count the paths per variant, then
    // evaluate each drawn variant once with its share, and pool the paths' sums.
    let mut counts = [0u32; 1 << LAYERED_MAX_PARTIAL_COVERAGE];
    let mut pick = Sampler::new(crate::rng::mix64(seed ^ 0xC0FE_C0FE));
    for _ in 0..samples {
        counts[cover.pick(pick.uniform())] += 1;
    }
    let (mut sum, mut sum2) = (DVec3::ZERO, DVec3::ZERO);
    for (v, &n) in counts[..cover.variants()].iter().enumerate() {
        if n == 0 {
            continue;
        }
        variant(m, p, &cover, v, &mut stack)?;
        // Each variant's interfaces get their own stream of walk numbers.
        let walk_seed = crate::rng::mix64(seed ^ (v as u64 + 1).wrapping_mul(0x9E37_79B9));
        let (f, err, stats, caps) = eval_stack(m, &stack, wi, wo, n, walk_seed, &mut rng)?;
        let (f, err, k) = (f.as_dvec3(), err.as_dvec3(), n as f64);
        sum += f * k;
        // Back from the standard error to the sum of squares (err^2 = (s2 / n - f^2) / (n - 1)).
        sum2 += (err * err * (k - 1.0) + f * f) * k;
        out.vertices += stats.vertices;
        out.cap_hits += caps;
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

/// `eval` on one resolved stack.
fn eval_stack(
    m: &LayeredMaterial,
    stack: &Stack,
    wi: Vec3,
    wo: Vec3,
    samples: u32,
    walk_seed: u64,
    rng: &mut Sampler,
) -> Result<(Rgb, Rgb, PathStats, u32), LayeredStatus> {
    if stack.estimator == LayeredEstimator::Bidirectional
        && estimator::bidirectional::unsupported(stack)
    {
        return Err(LayeredStatus::Unsupported);
    }
    let k = side(m, stack, wi);
    let (wi, wo) = (wi * k, wo * k);
    if !usable(stack, wi) || !usable(stack, wo) {
        return Ok((Rgb::ZERO, Rgb::ZERO, PathStats::default(), 0));
    }
    stack.seed(walk_seed);
    Ok(estimator::eval(stack, wi, wo, samples, rng))
}

pub fn sample(
    m: &LayeredMaterial,
    p: &LayeredShadingPoint,
    wi: [f32; 3],
    seed: u64,
) -> Result<LayeredSample, LayeredStatus> {
    let wi = direction(wi)?;
    validate::status(m)?;
    let cover = Cover::new(m, p)?;
    let mut stack = Stack::new();
    let mut rng = Sampler::new(seed);
    // One variant per sample, drawn with its weight (unbiased for the mixture's weight).
    let v = if cover.single() {
        0
    } else {
        cover.pick(rng.uniform())
    };
    variant(m, p, &cover, v, &mut stack)?;
    let k = side(m, &stack, wi);
    let wi = wi * k;
    let none = LayeredSample::default();
    if !usable(&stack, wi) {
        return Ok(none);
    }
    stack.seed(seed);
    let mut stats = PathStats::default();
    let Some((wo, weight, delta)) = estimator::sample(&stack, wi, &mut rng, &mut stats) else {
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
    let pdf = if delta {
        0.0
    } else if cover.single() {
        finite_or_zero(estimator::pdf(&stack, wi, wo))
    } else {
        mixture_pdf(m, p, &cover, (wi * k).to_array(), (wo * k).to_array())?
    };
    Ok(LayeredSample {
        wo: (wo * k).to_array(),
        weight: weight.to_array(),
        pdf,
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
    validate::status(m)?;
    let cover = Cover::new(m, p)?;
    mixture_pdf(m, p, &cover, wi.to_array(), wo.to_array())
}

/// The density over all coverage variants, each weighted by its share of the surface.
fn mixture_pdf(
    m: &LayeredMaterial,
    p: &LayeredShadingPoint,
    cover: &Cover,
    wi: [f32; 3],
    wo: [f32; 3],
) -> Result<f32, LayeredStatus> {
    let (wi, wo) = (Vec3::from_array(wi), Vec3::from_array(wo));
    let mut stack = Stack::new();
    let mut total = 0.0f64;
    for v in 0..cover.variants() {
        let w = variant(m, p, cover, v, &mut stack)?;
        let k = side(m, &stack, wi);
        let (wi, wo) = (wi * k, wo * k);
        if usable(&stack, wi) && usable(&stack, wo) {
            total += w * finite_or_zero(estimator::pdf(&stack, wi, wo)) as f64;
        }
    }
    Ok(finite_or_zero(total as f32))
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
