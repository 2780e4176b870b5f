//! Estimators of the layered BSDF over a resolved `Stack`, and the one dispatch to them.
//!
//! `Estimator::of` picks what runs a stack: a stack reduced to a single interface with no
//! media is evaluated in closed form (the analytic microfacet or Lambertian BSDF, exact
//! sampling and density); everything else goes to the material's chosen estimator:
//!
//! | estimator | eval | sample, pdf | cannot evaluate |
//! |---|---|---|---|
//! | unidirectional (the paper's) | `unidirectional.rs` (GHZ18's joins, cut, in one regime) | shared | - |
//! | bidirectional (GHZ18) | `bidirectional.rs` | shared | exact smooth interfaces |
//! | random walk (pbrt-v4) | `random_walk.rs` | shared | - |
//! | approximate (Belcour 2018) | `approximate.rs` | its own, exact for its eval | - |
//!
//! The Monte Carlo estimators share one sampler (the weighted random walk,
//! `unidirectional::sample_path`) and its MIS density (`mis_density.rs`), so only their eval
//! differs. `supports` says which chosen estimator cannot evaluate which stack.
//!
//! `eval`, `sample` and `pdf` take directions in the stack's frame; `eval_query`,
//! `sample_query` and `pdf_query` take the caller's (they mirror light from below for a
//! two-sided opaque stack and answer zero on a side where the stack neither receives nor emits
//! light) and are what `api` calls. Path statistics are counted and summed here for every
//! estimator alike (`PathStats` per path, `Tally` over paths).

pub mod approximate;
pub mod bidirectional;
pub mod flight;
pub mod mis_density;
pub mod random_walk;
pub mod unidirectional;

use glam::{DVec3, Vec3};

use crate::descriptor::LayeredEstimator;
use crate::interface::Interface;
use crate::rng::Sampler;
use crate::stack::Stack;
use crate::status::{Error, LayeredStatus};
use crate::Rgb;

/// Per-path counters every Monte Carlo estimator keeps (vertices, whether the safety cap on
/// path length stopped it), and that cap.
/// Safety cap on vertices per path; Russian roulette ends paths long before it.
pub const PATH_CAP: u32 = 1 << 16;

/// What one path did: its vertices, and whether it reached `PATH_CAP`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PathStats {
    pub vertices: u64,
    pub cap_hit: bool,
}

/// What runs a stack (see the table above).
#[derive(Clone, Copy, Debug)]
pub enum Estimator<'a> {
    /// One interface and no media: its own BSDF, sampling and density. A stochastic
    /// (multiple-scattering) interface still averages its eval over paths.
    ClosedForm(&'a Interface),
    Unidirectional,
    Bidirectional,
    RandomWalk,
    Approximate,
}

/// The power heuristic (exponent 2): the MIS weight of a strategy with density `p` against
/// one with density `q`, computed as a ratio so that large densities (narrow lobes) do not
/// overflow when squared. A delta strategy (`p` infinite) takes the whole weight from a
/// finite one; two infinite densities give 0 (neither has a non-delta value there).
#[inline]
pub(crate) fn power(p: f32, q: f32) -> f32 {
    if !(p > 0.0) {
        return 0.0;
    }
    if !(q > 0.0) {
        return 1.0;
    }
    let r = q / p;
    if r.is_nan() {
        return 0.0;
    }
    1.0 / (1.0 + r * r)
}

/// The factor that turns an estimate of f(wo -> wi) into one of f(wi -> wo), by the BSDF's
/// reciprocity: 1 for reflection, `eta(wo)^2 / eta(wi)^2` for transmission (the exterior IOR
/// on each direction's side).
#[inline]
pub(crate) fn reversal_factor(stack: &Stack, wi: Vec3, wo: Vec3) -> f32 {
    if (wi.z > 0.0) == (wo.z > 0.0) {
        return 1.0;
    }
    let eta = |w: Vec3| match stack.interfaces.last() {
        Some(last) if w.z < 0.0 => last.eta_below,
        _ => stack.exterior_ior,
    };
    (eta(wo) / eta(wi)).powi(2)
}

/// The single interface a stack reduces to, if it does.
#[inline]
pub fn single_interface(stack: &Stack) -> Option<&Interface> {
    (stack.closed_form && stack.n() == 1 && stack.slabs.is_empty()).then(|| &stack.interfaces[0])
}

/// Whether the material's chosen estimator can evaluate `stack`, or the named error saying why
/// not. It is asked of the choice before any closed-form reduction, so a material's answer does
/// not depend on what its stack reduces to at a point. Only eval has limits: sample and pdf run
/// on every stack.
pub fn supports(stack: &Stack) -> Result<(), Error> {
    match stack.estimator {
        // Its connections need interface BSDFs with a density off the delta lobe.
        LayeredEstimator::Bidirectional if bidirectional::unsupported(stack) => Err(Error::new(
            LayeredStatus::Unsupported,
            -1,
            Some("estimator"),
            "the bidirectional estimator does not evaluate exact smooth interfaces".to_string(),
        )),
        LayeredEstimator::Unidirectional
        | LayeredEstimator::Bidirectional
        | LayeredEstimator::RandomWalk
        | LayeredEstimator::Approximate => Ok(()),
    }
}

/// The mean of an eval, its per-channel standard error and the paths' statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Estimate {
    pub f: Rgb,
    pub std_error: Rgb,
    pub vertices: u64,
    pub cap_hits: u32,
}

impl Estimate {
    /// A value computed without paths (closed form, deterministic approximation).
    fn exact(f: Rgb) -> Estimate {
        Estimate {
            f,
            ..Default::default()
        }
    }
}

/// Sums over path estimates, in f64: an f32 sum of many samples rounds with a bias of its own.
#[derive(Clone, Copy, Debug, Default)]
pub struct Tally {
    sum: DVec3,
    sum2: DVec3,
    paths: u32,
    vertices: u64,
    cap_hits: u32,
}

impl Tally {
    /// One path's estimate `f` and its statistics.
    #[inline]
    pub fn add(&mut self, f: Rgb, s: &PathStats) {
        let f = f.as_dvec3();
        self.sum += f;
        self.sum2 += f * f;
        self.paths += 1;
        self.vertices += s.vertices;
        self.cap_hits += s.cap_hit as u32;
    }

    /// `e`, an estimate over `n` paths summarised by `finish` (its mean and standard error),
    /// pooled as if its paths had been added one by one.
    pub fn add_estimate(&mut self, e: &Estimate, n: u32) {
        let (f, err, k) = (e.f.as_dvec3(), e.std_error.as_dvec3(), n as f64);
        self.sum += f * k;
        // Back from the standard error to the sum of squares (err^2 = (s2 / n - f^2) / (n - 1)).
        self.sum2 += (err * err * (k - 1.0) + f * f) * k;
        self.paths += n;
        self.vertices += e.vertices;
        self.cap_hits += e.cap_hits;
    }

    /// The mean and its standard error (0 with fewer than 2 paths).
    pub fn finish(&self) -> Estimate {
        let n = self.paths as f64;
        let mean = self.sum / n;
        let err = if self.paths > 1 {
            ((self.sum2 / n - mean * mean).max(DVec3::ZERO) / (n - 1.0)).sqrt()
        } else {
            DVec3::ZERO
        };
        Estimate {
            f: mean.as_vec3(),
            std_error: err.as_vec3(),
            vertices: self.vertices,
            cap_hits: self.cap_hits,
        }
    }
}

impl<'a> Estimator<'a> {
    /// The closed form if `stack` reduces to it, else the material's choice.
    pub fn of(stack: &'a Stack) -> Estimator<'a> {
        if let Some(it) = single_interface(stack) {
            return Estimator::ClosedForm(it);
        }
        match stack.estimator {
            LayeredEstimator::Unidirectional => Estimator::Unidirectional,
            LayeredEstimator::Bidirectional => Estimator::Bidirectional,
            LayeredEstimator::RandomWalk => Estimator::RandomWalk,
            LayeredEstimator::Approximate => Estimator::Approximate,
        }
    }

    /// Mean of `samples` estimates of f(wi, wo) (without the cosine), stack frame.
    pub fn eval(
        self,
        stack: &Stack,
        wi: Vec3,
        wo: Vec3,
        samples: u32,
        rng: &mut Sampler,
    ) -> Estimate {
        match self {
            Estimator::ClosedForm(it) if !it.stochastic() => {
                return Estimate::exact(it.eval(wi, wo) / wo.z.abs())
            }
            Estimator::Approximate => return Estimate::exact(approximate::eval(stack, wi, wo)),
            _ => {}
        }
        let mut tally = Tally::default();
        for _ in 0..samples {
            let mut s = PathStats::default();
            let f = self.eval_path(stack, wi, wo, rng, &mut s);
            tally.add(f, &s);
        }
        tally.finish()
    }

    /// One path's estimate of f(wi, wo).
    #[inline]
    fn eval_path(
        self,
        stack: &Stack,
        wi: Vec3,
        wo: Vec3,
        rng: &mut Sampler,
        s: &mut PathStats,
    ) -> Rgb {
        match self {
            // A stochastic interface averages its own estimates.
            Estimator::ClosedForm(it) => it.eval(wi, wo) / wo.z.abs(),
            Estimator::Unidirectional => unidirectional::eval_path(stack, wi, wo, rng, s),
            Estimator::Bidirectional => bidirectional::eval_path(stack, wi, wo, rng, s),
            Estimator::RandomWalk => random_walk::eval_path(stack, wi, wo, rng, s),
            Estimator::Approximate => approximate::eval(stack, wi, wo),
        }
    }

    /// A sampled direction, its weight f |cos| / p and whether it lies on a delta lobe, or None
    /// (absorbed); stack frame.
    pub fn sample(
        self,
        stack: &Stack,
        wi: Vec3,
        rng: &mut Sampler,
        stats: &mut PathStats,
    ) -> Option<(Vec3, Rgb, bool)> {
        match self {
            Estimator::ClosedForm(it) => {
                let s = it.sample(wi, rng.next3())?;
                Some((s.dir, s.weight, s.is_delta()))
            }
            Estimator::Approximate => approximate::sample(stack, wi, rng.next3()),
            // The Monte Carlo estimators sample by the same random walk (the paper, section 4.2).
            Estimator::Unidirectional | Estimator::Bidirectional | Estimator::RandomWalk => {
                unidirectional::sample_path(stack, wi, rng, stats)
            }
        }
    }

    /// The density of `sample` at `wo` (for the Monte Carlo estimators, the MIS mixture);
    /// stack frame.
    pub fn pdf(self, stack: &Stack, wi: Vec3, wo: Vec3) -> f32 {
        match self {
            Estimator::ClosedForm(it) => it.pdf(wi, wo),
            Estimator::Approximate => approximate::pdf(stack, wi, wo),
            Estimator::Unidirectional | Estimator::Bidirectional | Estimator::RandomWalk => {
                if wi.z > 0.0 {
                    mis_density::mixture_pdf(stack, wi, wo, true)
                } else if stack.transmissive() {
                    // Light from below: the same mixture with both directions mirrored (an
                    // approximation of the upside-down stack, still normalised).
                    mis_density::mixture_pdf(stack, wi * MIRROR, wo * MIRROR, false)
                } else {
                    0.0
                }
            }
        }
    }
}

/// `Estimator::eval` for `stack` (stack frame): mean, standard error, the paths' summed
/// statistics (`cap_hit` unused) and the number of paths the cap stopped.
pub fn eval(
    stack: &Stack,
    wi: Vec3,
    wo: Vec3,
    samples: u32,
    rng: &mut Sampler,
) -> (Rgb, Rgb, PathStats, u32) {
    let e = Estimator::of(stack).eval(stack, wi, wo, samples, rng);
    let stats = PathStats {
        vertices: e.vertices,
        cap_hit: false,
    };
    (e.f, e.std_error, stats, e.cap_hits)
}

/// `Estimator::sample` for `stack` (stack frame).
pub fn sample(
    stack: &Stack,
    wi: Vec3,
    rng: &mut Sampler,
    stats: &mut PathStats,
) -> Option<(Vec3, Rgb, bool)> {
    Estimator::of(stack).sample(stack, wi, rng, stats)
}

/// `Estimator::pdf` for `stack` (stack frame).
pub fn pdf(stack: &Stack, wi: Vec3, wo: Vec3) -> f32 {
    Estimator::of(stack).pdf(stack, wi, wo)
}

// ---------------------------------------------------------------------------------------------
// Queries in the caller's frame.

const MIRROR: Vec3 = Vec3::new(1.0, 1.0, -1.0);

/// Two-sided opaque stacks see light from below as if it came from above: the factor that
/// maps a query's directions to the stack's frame (and back).
#[inline]
fn side(stack: &Stack, two_sided: bool, wi: Vec3) -> Vec3 {
    if two_sided && !stack.transmissive() && wi.z < 0.0 {
        MIRROR
    } else {
        Vec3::ONE
    }
}

/// Whether a direction (stack frame) lies on a side where the stack can receive or emit light.
#[inline]
fn usable(stack: &Stack, w: Vec3) -> bool {
    w.z > 0.0 || (w.z < 0.0 && stack.transmissive())
}

/// eval of one stack that is the whole BSDF, directions in the caller's frame: `supports`,
/// then zero on an unusable side, else `samples` paths from `seed` (which also seeds the
/// stochastic interfaces' walks).
pub fn eval_query(
    stack: &Stack,
    two_sided: bool,
    wi: Vec3,
    wo: Vec3,
    seed: u64,
    samples: u32,
) -> Result<Estimate, Error> {
    supports(stack)?;
    let k = side(stack, two_sided, wi);
    let (wi, wo) = (wi * k, wo * k);
    if !usable(stack, wi) || !usable(stack, wo) {
        return Ok(Estimate::default());
    }
    let mut rng = Sampler::new(seed);
    stack.seed(seed);
    Ok(Estimator::of(stack).eval(stack, wi, wo, samples, &mut rng))
}

/// A sample drawn by `sample_query`, direction in the caller's frame.
#[derive(Clone, Copy, Debug)]
pub struct Sampled {
    pub wo: Vec3,
    /// f |cos| / p, as the estimator returned it.
    pub weight: Rgb,
    pub delta: bool,
    /// The query in the stack's frame (for `pdf`).
    wi_s: Vec3,
    wo_s: Vec3,
}

impl Sampled {
    /// Whether it left on the side the light came from.
    pub fn reflected(&self) -> bool {
        (self.wo_s.z > 0.0) == (self.wi_s.z > 0.0)
    }

    /// The density `stack` (the one it was drawn from) samples it with; 0 on a delta lobe.
    pub fn pdf(&self, stack: &Stack) -> f32 {
        if self.delta {
            0.0
        } else {
            pdf(stack, self.wi_s, self.wo_s)
        }
    }
}

/// sample of one stack that is the whole BSDF, `wi` in the caller's frame: the sample, or None
/// (nothing on this side, or absorbed); `stats.cap_hit` says whether the safety cap ended it.
pub fn sample_query(
    stack: &Stack,
    two_sided: bool,
    wi: Vec3,
    rng: &mut Sampler,
    stats: &mut PathStats,
) -> Option<Sampled> {
    if stack.interfaces.iter().any(|i| i.stochastic()) {
        stack.seed(rng.next_u64());
    }
    let k = side(stack, two_sided, wi);
    let wi_s = wi * k;
    if !usable(stack, wi_s) {
        return None;
    }
    let (wo_s, weight, delta) = sample(stack, wi_s, rng, stats)?;
    Some(Sampled {
        wo: wo_s * k,
        weight,
        delta,
        wi_s,
        wo_s,
    })
}

/// pdf of one stack that is the whole BSDF, directions in the caller's frame (0 on an
/// unusable side).
pub fn pdf_query(stack: &Stack, two_sided: bool, wi: Vec3, wo: Vec3) -> f32 {
    let k = side(stack, two_sided, wi);
    let (wi, wo) = (wi * k, wo * k);
    if !usable(stack, wi) || !usable(stack, wo) {
        return 0.0;
    }
    pdf(stack, wi, wo)
}
