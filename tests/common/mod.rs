//! Shared helpers for the physics tests: materials, Monte Carlo means with standard errors,
//! direction helpers; `stats` (seeds, tolerances, sensitivity, chi-square), `proposal` (the
//! tests' own direction sampler), `closed` (closed forms written independently of the library),
//! `kit` (the C boundary's sentinels and material builders, shared with the fuzz bodies).
#![allow(
    dead_code,
    clippy::needless_range_loop,
    clippy::neg_cmp_op_on_partial_ord
)]

pub mod closed;
pub mod kit;
pub mod proposal;
pub mod stats;

pub use proposal::Proposal;
pub use stats::*;

use layered::api;
use layered::*;
use std::f64::consts::PI;

pub type V3 = [f64; 3];

pub use kit::material;

pub fn dir(theta_deg: f64, phi_deg: f64) -> [f32; 3] {
    let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
    [
        (t.sin() * p.cos()) as f32,
        (t.sin() * p.sin()) as f32,
        t.cos() as f32,
    ]
}

pub fn point() -> LayeredShadingPoint {
    LayeredShadingPoint::default()
}

/// Running mean and standard error per channel.
#[derive(Default, Clone, Copy, Debug)]
pub struct Acc {
    pub n: f64,
    pub s: V3,
    pub s2: V3,
}

impl Acc {
    pub fn add(&mut self, v: [f32; 3]) {
        self.n += 1.0;
        for c in 0..3 {
            let x = v[c] as f64;
            self.s[c] += x;
            self.s2[c] += x * x;
        }
    }
    pub fn add_f64(&mut self, v: V3) {
        self.n += 1.0;
        for c in 0..3 {
            self.s[c] += v[c];
            self.s2[c] += v[c] * v[c];
        }
    }
    pub fn merge(&self, o: &Acc) -> Acc {
        Acc {
            n: self.n + o.n,
            s: std::array::from_fn(|c| self.s[c] + o.s[c]),
            s2: std::array::from_fn(|c| self.s2[c] + o.s2[c]),
        }
    }
    /// Relative standard deviation of one sample, per channel.
    pub fn rel_sd(&self) -> V3 {
        let (m, e) = (self.mean(), self.se());
        std::array::from_fn(|c| e[c] * self.n.sqrt() / m[c].abs())
    }
    pub fn add_scaled(&mut self, v: [f32; 3], k: f64) {
        self.add([
            (v[0] as f64 * k) as f32,
            (v[1] as f64 * k) as f32,
            (v[2] as f64 * k) as f32,
        ]);
    }
    pub fn mean(&self) -> V3 {
        self.s.map(|x| x / self.n)
    }
    pub fn se(&self) -> V3 {
        let m = self.mean();
        let mut e = [0.0; 3];
        for c in 0..3 {
            let var = (self.s2[c] / self.n - m[c] * m[c]).max(0.0);
            e[c] = (var / (self.n - 1.0).max(1.0)).sqrt();
        }
        e
    }
}

/// Mean of `n` one-path evaluations of f(wi, wo), with its standard error.
pub fn eval_mean(m: &LayeredMaterial, wi: [f32; 3], wo: [f32; 3], n: u32, seed: u64) -> (V3, V3) {
    let (f, s) = api::eval(m, &point(), wi, wo, stats::seed(seed), n).expect("eval failed");
    (f.map(|x| x as f64), s.std_error.map(|x| x as f64))
}

/// Directional albedo from `layered_sample` weights: (reflection, transmission) accumulators.
pub fn albedo(m: &LayeredMaterial, wi: [f32; 3], n: u64, seed: u64) -> (Acc, Acc) {
    let seed = stats::seed(seed);
    let (mut r, mut t) = (Acc::default(), Acc::default());
    for i in 0..n {
        let s = api::sample(
            m,
            &point(),
            wi,
            seed.wrapping_mul(1_000_003).wrapping_add(i),
        )
        .expect("sample failed");
        let w = s.weight;
        let z = [0.0; 3];
        if s.flags & LAYERED_SAMPLE_REFLECTION != 0 {
            r.add(w);
            t.add(z);
        } else if s.flags & LAYERED_SAMPLE_TRANSMISSION != 0 {
            r.add(z);
            t.add(w);
        } else {
            r.add(z);
            t.add(z);
        }
    }
    (r, t)
}

/// Asserts |a - b| <= k * se + abs_tol per channel, with a message.
pub fn assert_close(what: &str, a: V3, b: V3, se: V3, k: f64, abs_tol: f64) {
    for c in 0..3 {
        let d = (a[c] - b[c]).abs();
        assert!(
            d <= k * se[c] + abs_tol,
            "{what}: channel {c}: {} vs {} differ by {d:.3e} > {k} x se {:.3e} + {abs_tol:.1e}",
            a[c],
            b[c],
            se[c]
        );
    }
}

pub fn coated_diffuse(alpha: f32, albedo: f32) -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.5, alpha),
        LayeredLayer::diffuse([albedo; 3]),
    ])
}

pub fn coated_conductor() -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.5, 0.1),
        LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.15),
    ])
}

pub fn three_interfaces() -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::medium(0.5, [1.0, 0.6, 0.3], [0.9, 0.8, 0.95], 0.3),
        LayeredLayer::dielectric(1.3, 0.3),
        LayeredLayer::medium(0.5, [2.0, 2.0, 2.0], [0.7, 0.8, 0.6], -0.2),
        LayeredLayer::diffuse([0.8, 0.6, 0.4]),
    ])
}

/// Glass-like slab with a scattering medium, transmitting into a denser substrate (IOR 1.5).
pub fn transmissive_slab() -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.3, 0.2),
        LayeredLayer::medium(0.5, [1.0, 1.0, 1.0], [0.9, 0.9, 0.9], 0.4),
        LayeredLayer::dielectric(1.5, 0.25),
    ])
}

/// Mean of `n` one-path evaluations on all cores (one call per path, seeds `seed(s0) + i`).
pub fn par_eval(m: &LayeredMaterial, wi: [f32; 3], wo: [f32; 3], n: u64, s0: u64) -> (V3, V3) {
    let s0 = stats::stream(s0);
    par_mean(n, |i| {
        let (f, _) = api::eval(m, &point(), wi, wo, s0.wrapping_add(i), 1).expect("eval");
        f.map(f64::from)
    })
}

/// As `par_eval`, but one path of the default estimator's light path with light entering along
/// `wi` exactly (`eval` itself may trace from `wo` by reciprocity, which would make a
/// reciprocity check compare an estimator with itself); the walks of stochastic interfaces
/// (normal maps, multiple scattering) seeded per path.
pub fn par_light_path(
    m: &LayeredMaterial,
    wi: [f32; 3],
    wo: [f32; 3],
    n: u64,
    s0: u64,
) -> (V3, V3) {
    use layered::estimator::{unidirectional::light_path, PathStats};
    use layered::stack::{self, Reduce, Stack};
    let mut st = Stack::new();
    stack::resolve_into(m, &point(), Reduce::All, &mut |_| {}, &mut st).expect("resolve");
    let (wi, wo) = (
        glam::Vec3::from(wi).normalize(),
        glam::Vec3::from(wo).normalize(),
    );
    let s0 = stats::stream(s0);
    par_mean(n, |i| {
        st.seed(s0 ^ i.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let mut rng = layered::rng::Sampler::new(s0.wrapping_add(i));
        let f = light_path(&st, wi, wo, &mut rng, &mut PathStats::default());
        [f.x as f64, f.y as f64, f.z as f64]
    })
}

/// Total albedo (reflection + transmission) from `n` sample weights: mean, standard error.
pub fn total_albedo(m: &LayeredMaterial, wi: [f32; 3], n: u64, seed: u64) -> (V3, V3) {
    let s0 = stats::stream(seed);
    par_mean(n, |i| {
        let s = api::sample(m, &point(), wi, s0.wrapping_add(i)).unwrap();
        s.weight.map(f64::from)
    })
}

/// Integral of eval |cos| over the sphere (the non-delta albedo), from `n` directions drawn
/// from `q`.
pub fn eval_albedo(m: &LayeredMaterial, wi: [f32; 3], q: &Proposal, n: u64, seed: u64) -> (V3, V3) {
    let s0 = stats::stream(seed);
    par_mean(n, |i| {
        let wo = q.sample(uniforms(s0, i));
        let p = q.pdf(wo);
        if !(p > 0.0) || wo[2] == 0.0 {
            return [0.0; 3];
        }
        let (f, _) = api::eval(m, &point(), wi, wo, s0.wrapping_add(i), 1).unwrap();
        f.map(|x| x as f64 * (wo[2] as f64).abs() / p)
    })
}

/// Uniforms for sample `i` of a test's own sampler.
pub fn uniforms(s0: u64, i: u64) -> [f64; 3] {
    let mut r = layered::rng::Sampler::new(s0 ^ i.wrapping_mul(0xD134_2543_DE82_EF95));
    let u = r.next3();
    u.map(f64::from)
}

/// Bins of the sphere for the sample-against-eval test: `NT` bands of cos theta per
/// hemisphere, `NP` sectors of phi.
const NT: usize = 3;
const NP: usize = 4;
pub const NBINS: usize = 2 * NT * NP;

pub fn bin_of(w: [f32; 3]) -> usize {
    let ct = (w[2] as f64).clamp(-1.0, 1.0);
    let it = (((ct + 1.0) / 2.0 * (2 * NT) as f64) as usize).min(2 * NT - 1);
    let phi = (w[1] as f64).atan2(w[0] as f64).rem_euclid(2.0 * PI);
    let ip = ((phi / (2.0 * PI) * NP as f64) as usize).min(NP - 1);
    it * NP + ip
}

/// `layered_sample` against `layered_eval`: the weighted histogram of `ns` samples (delta
/// lobes left out, as eval leaves them out) against the integral of eval |cos| over each bin
/// from `ne` directions of `proposal`. The totals (the non-delta albedo) must agree within
/// 4.5 se and the check must detect a 1% bias; the bins must pass a chi-square at 4.5 sigma
/// (the median bin's detectable bias is reported). Returns the two totals.
pub fn sample_matches_eval(
    name: &str,
    m: &LayeredMaterial,
    wi: [f32; 3],
    proposal: &Proposal,
    ns: u64,
    ne: u64,
) -> (Acc, Acc) {
    let s0 = stats::stream(77_000_000);
    let hs = par_binned(ns, NBINS, |i| {
        let s = api::sample(m, &point(), wi, s0.wrapping_add(i)).unwrap();
        (s.flags & (LAYERED_SAMPLE_REFLECTION | LAYERED_SAMPLE_TRANSMISSION) != 0
            && s.flags & LAYERED_SAMPLE_DELTA == 0)
            .then(|| (bin_of(s.wo), s.weight.map(f64::from)))
    });
    let e0 = stats::stream(5_000_000);
    let he = par_binned(ne, NBINS, |i| {
        let wo = proposal.sample(uniforms(e0, i));
        let p = proposal.pdf(wo);
        if !(p > 0.0) || wo[2] == 0.0 {
            return None;
        }
        let (f, _) = api::eval(m, &point(), wi, wo, e0.wrapping_add(i), 1).unwrap();
        let k = (wo[2] as f64).abs() / p;
        Some((bin_of(wo), f.map(|x| x as f64 * k)))
    });
    eprintln!(
        "{name}: sample total {:.4?} rel sd {:.3?}; eval total {:.4?} rel sd {:.3?}",
        hs.total.mean(),
        hs.total.rel_sd(),
        he.total.mean(),
        he.total.rel_sd()
    );
    check_pair(
        &format!("{name}: non-delta albedo, sample vs eval"),
        (hs.total.mean(), hs.total.se()),
        (he.total.mean(), he.total.se()),
        K,
        AGAINST_ESTIMATOR,
    );
    for c in 0..3 {
        let (x2, dof, worst, z) = chi2(&hs, &he, c);
        if dof == 0 {
            continue;
        }
        let limit = chi2_quantile(dof as f64, K);
        // The chi-square as a z-score (Wilson-Hilferty), for the report.
        let a = 2.0 / (9.0 * dof as f64);
        let zc = ((x2 / dof as f64).cbrt() - 1.0 + a) / a.sqrt();
        let mut det: Vec<f64> = (0..NBINS)
            .filter(|&k| he.mean(k)[c] > 1e-3 * he.total.mean()[c])
            .map(|k| {
                let se = (hs.se(k)[c].powi(2) + he.se(k)[c].powi(2)).sqrt();
                detectable(K, se, 0.0, he.mean(k)[c])
            })
            .collect();
        det.sort_by(f64::total_cmp);
        let median = det.get(det.len() / 2).copied().unwrap_or(f64::INFINITY);
        report(&format!("{name}: chi-square channel {c}"), zc, median);
        assert!(
            x2 <= limit,
            "{name}: channel {c}: chi-square {x2:.1} over {dof} bins > {limit:.1}; worst bin              {worst}: sample {:.4e} vs eval {:.4e} (z {z:.1})",
            hs.mean(worst)[c],
            he.mean(worst)[c]
        );
    }
    (hs.total, he.total)
}
