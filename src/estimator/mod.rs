//! Estimators of the layered BSDF over a resolved `Stack`.
//!
//! A stack reduced to a single interface with no media is evaluated in closed form (the
//! analytic microfacet or Lambertian BSDF, exact sampling and density); everything else goes
//! to the chosen Monte Carlo estimator.

pub mod approximate;
pub mod bidirectional;
pub mod pdf;
pub mod random_walk;
pub mod unidirectional;

use glam::{DVec3, Vec3};

use crate::descriptor::LayeredEstimator;
use crate::interface::Interface;
use crate::rng::Sampler;
use crate::stack::Stack;
use crate::Rgb;
use unidirectional::PathStats;

/// The single interface a stack reduces to, if it does.
#[inline]
pub fn single_interface(stack: &Stack) -> Option<&Interface> {
    (stack.closed_form && stack.n() == 1 && stack.slabs.is_empty()).then(|| &stack.interfaces[0])
}

/// Mean of `samples` estimates of f(wi, wo) (without the cosine), with per-channel standard
/// error and statistics.
pub fn eval(
    stack: &Stack,
    wi: Vec3,
    wo: Vec3,
    samples: u32,
    rng: &mut Sampler,
) -> (Rgb, Rgb, PathStats, u32) {
    let mut stats = PathStats::default();
    let single = single_interface(stack);
    if let Some(it) = single.filter(|it| !it.stochastic()) {
        return (it.eval(wi, wo) / wo.z.abs(), Rgb::ZERO, stats, 0);
    }
    // A single interface with multiple scattering averages its own estimates.
    if single.is_none() && stack.estimator == LayeredEstimator::Approximate {
        return (approximate::eval(stack, wi, wo), Rgb::ZERO, stats, 0);
    }
    // Sums in f64: an f32 sum of many samples rounds with a bias of its own.
    let (mut sum, mut sum2, mut caps) = (DVec3::ZERO, DVec3::ZERO, 0);
    for _ in 0..samples {
        let mut s = PathStats::default();
        let f = match (single, stack.estimator) {
            (Some(it), _) => it.eval(wi, wo) / wo.z.abs(),
            (_, LayeredEstimator::Bidirectional) => {
                bidirectional::eval_path(stack, wi, wo, rng, &mut s)
            }
            (_, LayeredEstimator::RandomWalk) => random_walk::eval_path(stack, wi, wo, rng, &mut s),
            _ => unidirectional::eval_path(stack, wi, wo, rng, &mut s),
        };
        let f = f.as_dvec3();
        sum += f;
        sum2 += f * f;
        stats.vertices += s.vertices;
        caps += s.cap_hit as u32;
    }
    let n = samples as f64;
    let mean = sum / n;
    let err = if samples > 1 {
        ((sum2 / n - mean * mean).max(DVec3::ZERO) / (n - 1.0)).sqrt()
    } else {
        DVec3::ZERO
    };
    (mean.as_vec3(), err.as_vec3(), stats, caps)
}

/// A sampled direction, its weight f |cos| / p and whether it lies on a delta lobe, or None
/// (absorbed).
pub fn sample(
    stack: &Stack,
    wi: Vec3,
    rng: &mut Sampler,
    stats: &mut PathStats,
) -> Option<(Vec3, Rgb, bool)> {
    if let Some(it) = single_interface(stack) {
        let s = it.sample(wi, rng.next3())?;
        return Some((s.dir, s.weight, s.is_delta()));
    }
    if stack.estimator == LayeredEstimator::Approximate {
        return approximate::sample(stack, wi, rng.next3());
    }
    // The Monte Carlo estimators sample by the same random walk (the paper, section 4.2).
    unidirectional::sample_path(stack, wi, rng, stats)
}

/// The MIS density of `sample` at `wo`.
pub fn pdf(stack: &Stack, wi: Vec3, wo: Vec3) -> f32 {
    if let Some(it) = single_interface(stack) {
        return it.pdf(wi, wo);
    }
    if stack.estimator == LayeredEstimator::Approximate {
        return approximate::pdf(stack, wi, wo);
    }
    if wi.z > 0.0 {
        pdf::approximate_pdf(stack, wi, wo)
    } else if stack.transmissive() {
        // Light from below: the same mixture with both directions mirrored (an approximation
        // of the upside-down stack, still normalised).
        let m = Vec3::new(1.0, 1.0, -1.0);
        pdf::approximate_pdf(stack, wi * m, wo * m)
    } else {
        0.0
    }
}
