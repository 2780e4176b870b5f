//! One material × direction-pair case: the long runs, the reference and the agreement check,
//! the curves and the approximate estimator's run, and the efficiency ratios read from them.

use layered::{LayeredMaterial, LayeredStatus};

use crate::cli::Config;
use crate::estimators::{APPROX, BASELINES, ESTIMATORS, MC, UNI};
use crate::inputs::{with_estimator, Material, Pair};
use crate::measure::{approx_run, available, curve, long_run, Approx, CurvePoint};
use crate::stats::{agreement, combine, merge_all, rel_sq_err, Stats};

/// Rounds of the long runs: each estimator runs `1 / ROUNDS` of its budget per round, in an
/// order that turns with the round, so that a slow spell of the shared machine falls on all of
/// them alike; the rounds also give the jackknife error of the efficiency ratios. Rounds of a
/// few tens of milliseconds: measured with `case` on the coffee machine at normal incidence
/// (the same paths per estimator, five repetitions), the random walk's time per path over
/// ours spread 0.85-0.95 in 8 rounds and 0.91-0.93 in 64, whose mean matches the ratio of
/// their instruction counts (0.90); the slow spells of a shared machine last longer than a
/// round of 8.
pub const ROUNDS: usize = 64;
// The seeds give each round 2^28 and each estimator 2^36 (`run_material`).
const _: () = assert!(ROUNDS <= 1 << 8);

/// Everything measured on one material at one direction pair.
#[derive(Clone, Debug)]
pub struct Case {
    pub material: String,
    pub pair: Pair,
    /// Long runs per Monte Carlo estimator (uni, bi, rw), all rounds merged; None when the
    /// estimator failed.
    pub long: [Option<Stats>; 3],
    /// The rounds of each long run (`ROUNDS`, interleaved between the estimators).
    pub rounds: [Vec<Stats>; 3],
    /// Status of a failed estimator, per estimator.
    pub failed: [Option<LayeredStatus>; 4],
    pub reference: [f64; 3],
    pub reference_se: [f64; 3],
    /// Per baseline b: |uni - b| / sqrt(se_u^2 + se_b^2) per channel (None at UNI).
    pub z: [Option<[f64; 3]>; 3],
    pub agree: Option<bool>,
    pub curves: [Vec<CurvePoint>; 3],
    pub approx: Option<Approx>,
}

impl Case {
    /// Per-channel efficiency 1/(var * s per sample) of uni or bi.
    pub fn eff(&self, e: usize) -> Option<[f64; 3]> {
        let s = self.long[e].as_ref()?;
        let t = s.secs_per_sample();
        Some(s.var().map(|v| 1.0 / (v * t)))
    }
    /// Ours over baseline `e` per channel (inf when ours has zero variance and theirs does not).
    pub fn eff_ratio(&self, e: usize) -> Option<[f64; 3]> {
        Some(ratio(self.long[UNI].as_ref()?, self.long[e].as_ref()?))
    }
    /// Standard error of `ln eff_ratio(e)` per channel: the jackknife over the rounds (each
    /// left out in turn, from ours and the baseline alike), which sees both the variance
    /// estimates' noise and the machine's timing noise between rounds.
    pub fn eff_ratio_log_se(&self, e: usize) -> Option<[f64; 3]> {
        let (ru, rb) = (&self.rounds[UNI], &self.rounds[e]);
        let k = ru.len().min(rb.len());
        if k < 2 {
            return None;
        }
        // All rounds of a run but one, merged.
        let without = |rounds: &[Stats], skip: usize| {
            merge_all(
                rounds[..k]
                    .iter()
                    .enumerate()
                    .filter(|&(i, _)| i != skip)
                    .map(|x| x.1),
            )
        };
        let thetas: Vec<[f64; 3]> = (0..k)
            .map(|skip| ratio(&without(ru, skip), &without(rb, skip)).map(f64::ln))
            .collect();
        let kf = k as f64;
        Some(std::array::from_fn(|c| {
            let mean = thetas.iter().map(|t| t[c]).sum::<f64>() / kf;
            let ss = thetas.iter().map(|t| (t[c] - mean).powi(2)).sum::<f64>();
            ((kf - 1.0) / kf * ss).sqrt()
        }))
    }
    /// Per channel, whether ours is below baseline `e` beyond the noise: the ratio times
    /// exp(2 standard errors of its logarithm) is still below 1.
    pub fn clearly_below_channels(&self, e: usize) -> Option<[bool; 3]> {
        let (r, se) = (self.eff_ratio(e)?, self.eff_ratio_log_se(e)?);
        Some(std::array::from_fn(|c| {
            r[c].is_finite() && se[c].is_finite() && r[c] * (2.0 * se[c]).exp() < 1.0
        }))
    }
    /// Whether ours is below baseline `e` beyond the noise in some channel.
    pub fn clearly_below(&self, e: usize) -> Option<bool> {
        Some(self.clearly_below_channels(e)?.contains(&true))
    }
    /// Ours over the better baseline per channel (the issue-9 target: at least 1 everywhere).
    pub fn eff_ratio_best(&self) -> Option<[f64; 3]> {
        let r: Vec<[f64; 3]> = BASELINES
            .iter()
            .filter_map(|&e| self.eff_ratio(e))
            .collect();
        if r.len() < BASELINES.len() {
            return None;
        }
        Some(std::array::from_fn(|c| {
            r.iter().map(|x| x[c]).fold(f64::INFINITY, f64::min)
        }))
    }
    /// CPU time per path of baseline `e` over ours.
    pub fn cost_ratio(&self, e: usize) -> Option<f64> {
        Some(self.long[e].as_ref()?.secs_per_sample() / self.long[UNI].as_ref()?.secs_per_sample())
    }
    pub fn approx_bias(&self) -> Option<f64> {
        self.approx
            .as_ref()
            .map(|a| rel_sq_err(a.f, self.reference).sqrt())
    }
}

/// The cases of one material: long runs and references for every pair first, then the curves
/// (their largest N set by the curve budget on the slowest pair), then the approximate runs.
pub fn run_material(cfg: &Config, mat: &Material, pairs: &[Pair], seed_base: u64) -> Vec<Case> {
    let ms: Vec<LayeredMaterial> = ESTIMATORS
        .iter()
        .map(|&(e, _)| with_estimator(&mat.m, e))
        .collect();
    let mut cases = Vec::new();
    // Long runs first: they give the references and the cost per sample for the curves.
    for (pi, pair) in pairs.iter().enumerate() {
        let mut case = Case {
            material: mat.name.clone(),
            pair: pair.clone(),
            long: [None, None, None],
            rounds: [Vec::new(), Vec::new(), Vec::new()],
            failed: [None; 4],
            reference: [0.0; 3],
            reference_se: [0.0; 3],
            z: [None; 3],
            agree: None,
            curves: [Vec::new(), Vec::new(), Vec::new()],
            approx: None,
        };
        for e in MC {
            if let Err(st) = available(&ms[e], pair) {
                case.failed[e] = Some(st);
            }
        }
        for round in 0..ROUNDS {
            for i in 0..MC.len() {
                let e = MC[(i + round) % MC.len()];
                if case.failed[e].is_some() {
                    continue;
                }
                // A round's paths take consecutive seeds from its own 2^28 (64 rounds within
                // an estimator's 2^36).
                let seed =
                    seed_base + ((pi as u64) << 40) + ((e as u64) << 36) + ((round as u64) << 28);
                match long_run(
                    &ms[e],
                    &pair.wi,
                    &pair.wo,
                    seed,
                    cfg.long_secs / ROUNDS as f64,
                    1000 / ROUNDS as u64,
                    u64::MAX,
                ) {
                    Ok(s) => case.rounds[e].push(s),
                    Err(st) => case.failed[e] = Some(st),
                }
            }
        }
        for e in MC {
            if case.failed[e].is_none() && !case.rounds[e].is_empty() {
                case.long[e] = Some(merge_all(&case.rounds[e]));
            }
        }
        // Reference: inverse-variance combination of the long runs, per channel.
        let runs: Vec<&Stats> = case.long.iter().flatten().collect();
        (case.reference, case.reference_se) = combine(&runs);
        if let Some(u) = &case.long[UNI] {
            for b in BASELINES {
                let Some(s) = &case.long[b] else {
                    continue;
                };
                let (z, ok) = agreement(u, s);
                case.z[b] = Some(z);
                case.agree = Some(case.agree.unwrap_or(true) && ok);
                if !ok {
                    eprintln!(
                        "!!! AGREEMENT FAILURE: {} / {}: unidirectional {:?} ± {:?}, {} {:?} ± {:?}, z = {:?}",
                        mat.name,
                        pair.name,
                        u.mean,
                        u.se(),
                        ESTIMATORS[b].1,
                        s.mean,
                        s.se(),
                        z
                    );
                }
            }
        }
        cases.push(case);
    }
    // Curves: the largest N whose repetitions fit the curve budget, judged on the slowest pair.
    for e in MC {
        let t = cases
            .iter()
            .filter_map(|c| c.long[e].as_ref().map(Stats::secs_per_sample))
            .fold(0.0f64, f64::max);
        if t == 0.0 {
            continue;
        }
        let max_n = cfg
            .counts
            .iter()
            .copied()
            .take_while(|&n| (n as f64 * 4.0 / 3.0) * cfg.reps as f64 * t <= cfg.curve_secs)
            .last()
            .unwrap_or(cfg.counts[0]);
        for (pi, case) in cases.iter_mut().enumerate() {
            if case.long[e].is_none() {
                continue;
            }
            let seed = seed_base + ((pi as u64) << 40) + ((e as u64) << 36) + (1 << 35);
            match curve(cfg, &ms[e], &case.pair, case.reference, seed, max_n) {
                Ok(c) => case.curves[e] = c,
                Err(st) => case.failed[e] = Some(st),
            }
        }
    }
    for case in &mut cases {
        match available(&ms[APPROX], &case.pair).and_then(|_| {
            approx_run(
                &ms[APPROX],
                &case.pair,
                if cfg.quick { 0.002 } else { 0.02 },
            )
        }) {
            Ok(a) => case.approx = Some(a),
            Err(st) => case.failed[APPROX] = Some(st),
        }
    }
    cases
}

/// Efficiency of run `b` over run `u` per channel, 1/(var · s per sample) each (NaN when
/// both have zero variance).
fn ratio(u: &Stats, b: &Stats) -> [f64; 3] {
    let (vu, vb) = (u.var(), b.var());
    let (tu, tb) = (u.secs_per_sample(), b.secs_per_sample());
    std::array::from_fn(|c| {
        if vu[c] == 0.0 && vb[c] == 0.0 {
            f64::NAN
        } else {
            (vb[c] * tb) / (vu[c] * tu)
        }
    })
}

/// Mean curve of a material over its direction pairs (an "image" of the pairs): at each N the
/// mean time and the mean relative MSE, for the sample counts every pair has.
pub fn material_curve(cases: &[&Case], e: usize) -> Vec<CurvePoint> {
    let Some(first) = cases.first() else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for p in &first.curves[e] {
        let pts: Vec<&CurvePoint> = cases
            .iter()
            .filter_map(|c| c.curves[e].iter().find(|q| q.n == p.n))
            .collect();
        if pts.len() != cases.len() {
            continue;
        }
        let k = pts.len() as f64;
        out.push(CurvePoint {
            n: p.n,
            secs: pts.iter().map(|q| q.secs).sum::<f64>() / k,
            rel_mse: pts.iter().map(|q| q.rel_mse).sum::<f64>() / k,
        });
    }
    out
}
