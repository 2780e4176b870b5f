//! The page's findings: what the numbers below say, in bullets.

use std::fmt::Write as _;

use super::{fx, Report};
use crate::cases::{Case, ROUNDS};
use crate::estimators::{APPROX, BASELINES, BI, ESTIMATORS, RW, SHORT, UNI};
use crate::stats::rel_var;

/// Section: Findings, in bullets: the targets against the baselines, the approximate estimator,
/// the noisiest cases, the sweeps.
pub fn findings(r: &Report, o: &mut String) {
    let _ = writeln!(o, "## Findings (from the numbers below)\n");
    let _ = write!(o, "{}", baseline_findings(r));
    ghz18_target(r, o);
    ghz18_stand_in(r, o);
    approximate(r, o);
    noisiest(r, o, BI, "GHZ18");
    noisiest(r, o, RW, "Random walk");
    noisiest(r, o, UNI, "Ours");
    sweeps(r, o);
    o.push('\n');
}

/// Efficiency of the in-house GHZ18 up to 0.4.8 against its authors' code, measured from
/// outside the project (the issue that asked for the random walk): a fair stand-in on most
/// stacks, weaker on near-specular bases. Not re-measurable here: the authors' code does not
/// run on this machine (neither in the repository nor in the package registries it reaches).
const STAND_IN_MOST: (f64, f64) = (0.6, 1.8);
const STAND_IN_NEAR_SPECULAR: (f64, f64) = (0.14, 0.66);
/// The authors' code's relative variance of one path on a coat over a dense forward medium
/// (tau 2-5, g 0.9-0.95) over an alpha 0.01 conductor, from the same measurement.
const AUTHORS_DENSE_FORWARD_REL_VAR: (f64, f64) = (0.5, 2.0);
/// Henyey-Greenstein g from which a medium counts as dense-forward for that comparison.
const FORWARD_G: f32 = 0.9;
/// Base roughness at or below which a base counts as near-specular for that measurement.
const NEAR_SPECULAR_ALPHA: f32 = 0.025;

/// Whether the deepest layer of `m` is a conductor of roughness at most `NEAR_SPECULAR_ALPHA`.
fn near_specular_base(m: &layered::LayeredMaterial) -> bool {
    let n = m.num_layers as usize;
    n > 0 && {
        let l = &m.layers[n - 1];
        l.kind == layered::LayeredLayerKind::Conductor as u32
            && l.alpha_u.value[0].max(l.alpha_v.value[0]) <= NEAR_SPECULAR_ALPHA
    }
}

/// What the ratios against GHZ18 mean given how the stand-in compares with the authors' code:
/// the outside measurement (of the stand-in up to 0.4.8), what 0.4.9 took from their code, and
/// the stand-in's per-path variance where theirs is known.
fn ghz18_stand_in(r: &Report, o: &mut String) {
    let near: Vec<&str> = r
        .materials
        .iter()
        .filter(|m| near_specular_base(&m.m))
        .map(|m| m.name.as_str())
        .collect();
    let forward: Vec<&str> = r
        .materials
        .iter()
        .filter(|m| near_specular_base(&m.m) && dense_forward(&m.m))
        .map(|m| m.name.as_str())
        .collect();
    let mut lowest: Option<(f64, String)> = None;
    let mut forward_var: Option<(f64, f64)> = None;
    for c in r
        .cases
        .iter()
        .filter(|c| near.contains(&c.material.as_str()))
    {
        if let Some(ratio) = c.eff_ratio(BI) {
            for (ch, &x) in ratio.iter().enumerate() {
                if x.is_finite() && lowest.as_ref().is_none_or(|l| x < l.0) {
                    let what =
                        format!("{} / {} / {}", c.material, c.pair.name, ["R", "G", "B"][ch]);
                    lowest = Some((x, what));
                }
            }
        }
        if let (true, Some(s)) = (forward.contains(&c.material.as_str()), c.long[BI]) {
            let v = rel_var(s.var(), c.reference);
            forward_var = Some(forward_var.map_or((v, v), |(a, b)| (a.min(v), b.max(v))));
        }
    }
    let _ = write!(
        o,
        "- **The GHZ18 baseline is the in-house bidirectional estimator.** Measured from outside \
         the project against its authors' code, the stand-in up to 0.4.8 had {:.1}–{:.1}× their \
         efficiency on most stacks but {:.2}–{:.2}× on near-specular bases (conductor α ≤ {}). \
         Their published code differs in two ways that 0.4.9 adopts: it joins every pair of \
         vertices both ways (each vertex's sampled direction to the other, evaluated there), and \
         no walk ends by a roulette on the path-measure throughput (the stand-in's, per unit \
         depth at a medium vertex, ended most walks at their first collision in a dense medium). \
         Their code does not run on this machine (not in the package registries it reaches), so \
         the efficiency is not re-measured;",
        STAND_IN_MOST.0,
        STAND_IN_MOST.1,
        STAND_IN_NEAR_SPECULAR.0,
        STAND_IN_NEAR_SPECULAR.1,
        NEAR_SPECULAR_ALPHA,
    );
    match forward_var {
        Some((a, b)) => {
            let _ = write!(
                o,
                " on the regime where theirs is known (a coat over a dense forward medium over an \
                 α 0.01 conductor), their relative variance of one path was {:.1}–{:.1} and the \
                 stand-in's is at most {b:.2} ({}, its noisiest direction pair, channel mean; \
                 {a:.1e} at its quietest).",
                AUTHORS_DENSE_FORWARD_REL_VAR.0,
                AUTHORS_DENSE_FORWARD_REL_VAR.1,
                forward.join(", "),
            );
        }
        None => {
            let _ = write!(
                o,
                " no bench material here is of the regime where theirs is known."
            );
        }
    }
    match lowest {
        Some((x, what)) => {
            let _ = writeln!(
                o,
                " Near-specular materials here: {}; their lowest ratio against the stand-in is \
                 {x:.2}× ({what}).",
                near.join(", "),
            );
        }
        None => {
            let _ = writeln!(o, " No bench material here has a near-specular base.");
        }
    }
}

/// Whether `m` has a Henyey-Greenstein medium of `g >= FORWARD_G` and optical depth above 1.
fn dense_forward(m: &layered::LayeredMaterial) -> bool {
    m.layers[..m.num_layers as usize].iter().any(|l| {
        l.kind == layered::LayeredLayerKind::Medium as u32
            && l.g.value[0] >= FORWARD_G
            && l.sigma_t.value.iter().sum::<f32>() / 3.0 * l.thickness.value[0] > 1.0
    })
}

/// The 2× target against GHZ18 per material and channel, and the worst cases.
fn ghz18_target(r: &Report, o: &mut String) {
    let mut below = Vec::new();
    let mut n_ratio = 0;
    let mut worst: Option<(f64, String)> = None;
    let mut best: Option<(f64, String)> = None;
    for c in r.cases {
        if let Some(ratio) = c.eff_ratio(BI) {
            n_ratio += 1;
            for (ch, &x) in ratio.iter().enumerate() {
                if !x.is_finite() {
                    continue;
                }
                let what = format!("{} / {} / {}", c.material, c.pair.name, ["R", "G", "B"][ch]);
                if worst.as_ref().is_none_or(|w| x < w.0) {
                    worst = Some((x, what.clone()));
                }
                if best.as_ref().is_none_or(|w| x > w.0) {
                    best = Some((x, what.clone()));
                }
            }
            let m = ratio
                .iter()
                .copied()
                .filter(|x| x.is_finite())
                .fold(f64::INFINITY, f64::min);
            if m < 2.0 {
                below.push((m, c));
            }
        }
    }
    if n_ratio == 0 {
        let _ = writeln!(
            o,
            "- **Target (ours ≥ 2× the efficiency of GHZ18 on every material and channel): not measured** — \
             the bidirectional estimator did not run.\n"
        );
    } else {
        let mats_below: std::collections::BTreeSet<&str> =
            below.iter().map(|(_, c)| c.material.as_str()).collect();
        let _ = writeln!(
            o,
            "- **Target (ours ≥ 2× the efficiency 1/(variance·time) of GHZ18 on every material and channel): {}** \
             {} of {} material × direction cases have a channel below 2× ({} of {} materials: {}). Range over all \
             cases and channels: {} ({}) to {} ({}).",
            if below.is_empty() { "met." } else { "not met." },
            below.len(),
            n_ratio,
            mats_below.len(),
            r.materials.len(),
            if mats_below.is_empty() {
                "none".to_string()
            } else {
                mats_below.iter().copied().collect::<Vec<_>>().join(", ")
            },
            worst.as_ref().map_or("–".into(), |w| format!("{:.2}×", w.0)),
            worst.as_ref().map_or("".into(), |w| w.1.clone()),
            best.as_ref().map_or("–".into(), |w| format!("{:.2}×", w.0)),
            best.as_ref().map_or("".into(), |w| w.1.clone()),
        );
        let mut below = below;
        below.sort_by(|a, b| a.0.total_cmp(&b.0));
        let list: Vec<String> = below
            .iter()
            .take(12)
            .map(|(m, c)| format!("{} / {} ({:.2}×)", c.material, c.pair.name, m))
            .collect();
        if !list.is_empty() {
            let _ = writeln!(o, "  Worst cases (lowest channel): {}.", list.join(", "));
        }
    }
}

/// The approximate estimator's error against the reference and its cost.
fn approximate(r: &Report, o: &mut String) {
    let biases: Vec<(f64, &Case)> = r
        .cases
        .iter()
        .filter_map(|c| c.approx_bias().map(|b| (b, c)))
        .collect();
    if !biases.is_empty() {
        let mut v = biases.clone();
        v.sort_by(|a, b| b.0.total_cmp(&a.0));
        let med = {
            let mut x: Vec<f64> = v.iter().map(|p| p.0).collect();
            x.sort_by(f64::total_cmp);
            x[x.len() / 2]
        };
        let _ = writeln!(
            o,
            "- **Approximate**: relative error (RMS over channels) against the reference: median {:.1}%, \
             above 10% on {} of {} cases; worst: {}.",
            100.0 * med,
            v.iter().filter(|p| p.0 > 0.1).count(),
            v.len(),
            v.iter()
                .take(5)
                .map(|(b, c)| format!("{} / {} ({:.0}%)", c.material, c.pair.name, 100.0 * b))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let median = |mut x: Vec<f64>| {
            x.sort_by(f64::total_cmp);
            x.get(x.len() / 2).copied().unwrap_or(f64::NAN)
        };
        let ta = median(
            r.cases
                .iter()
                .filter_map(|c| c.approx.as_ref().map(|a| a.secs))
                .collect(),
        );
        let tu = median(
            r.cases
                .iter()
                .filter_map(|c| c.long[UNI].map(|s| s.secs_per_sample()))
                .collect(),
        );
        let _ = writeln!(
            o,
            "  Cost: median {:.0} ns per call, against {:.0} ns for one path of ours ({:.2}×).",
            ta * 1e9,
            tu * 1e9,
            ta / tu
        );
    }
}

/// The five cases of the highest relative standard deviation of one path of estimator `e`.
fn noisiest(r: &Report, o: &mut String, e: usize, label: &str) {
    let mut noisy: Vec<(f64, &Case)> = r
        .cases
        .iter()
        .filter_map(|c| c.long[e].map(|s| (rel_var(s.var(), c.reference).sqrt(), c)))
        .collect();
    noisy.sort_by(|a, b| b.0.total_cmp(&a.0));
    if !noisy.is_empty() {
        let _ = writeln!(
            o,
            "- **{label}, noisiest cases** (relative standard deviation of one path): {}.",
            noisy
                .iter()
                .take(5)
                .map(|(x, c)| format!("{} / {} ({:.1})", c.material, c.pair.name, x))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
}

/// Per estimator along the sweeps: invalid values, the largest errors at the fixed budget,
/// failed points, the growth of the cost per call, and non-zero output where the reference is 0.
fn sweeps(r: &Report, o: &mut String) {
    for (e, (_, name)) in ESTIMATORS.iter().enumerate() {
        let mut bad = Vec::new();
        let mut errs = Vec::new();
        let mut fails = Vec::new();
        let mut nonzero = Vec::new();
        for p in r.sweeps {
            match &p.runs[e] {
                Ok(st) => {
                    if st.invalid() > 0 {
                        bad.push(format!(
                            "{} = {} ({} NaN, {} Inf, {} negative of {})",
                            p.sweep, p.value, st.nan, st.inf, st.neg, st.n
                        ));
                    }
                    if let Some(x) = p.error(e) {
                        errs.push((x, format!("{} = {}", p.sweep, p.value)));
                    }
                    if p.reference == [0.0; 3] && st.mean.iter().any(|&m| m != 0.0) {
                        nonzero.push(format!(
                            "{} = {} (mean {})",
                            p.sweep,
                            p.value,
                            st.mean.map(fx).join(" ")
                        ));
                    }
                }
                Err(m) => fails.push(format!("{} = {}: {m}", p.sweep, p.value)),
            }
        }
        if r.sweeps.is_empty() {
            break;
        }
        errs.sort_by(|a, b| b.0.total_cmp(&a.0));
        // Cost per path along each sweep: the largest growth from its cheapest point.
        let mut growth: Option<(f64, String)> = None;
        let mut names: Vec<&str> = r.sweeps.iter().map(|p| p.sweep).collect();
        names.dedup();
        for n in names {
            let t: Vec<(f64, f64)> = r
                .sweeps
                .iter()
                .filter(|p| p.sweep == n)
                .filter_map(|p| {
                    p.runs[e]
                        .as_ref()
                        .ok()
                        .map(|st| (p.value, st.secs_per_sample()))
                })
                .collect();
            let lo = t.iter().min_by(|a, b| a.1.total_cmp(&b.1));
            let hi = t.iter().max_by(|a, b| a.1.total_cmp(&b.1));
            if let (Some(lo), Some(hi)) = (lo, hi) {
                let g = hi.1 / lo.1;
                if growth.as_ref().is_none_or(|x| g > x.0) {
                    growth = Some((
                        g,
                        format!(
                            "{n}: {:.0} ns at {} to {:.0} ns at {}",
                            lo.1 * 1e9,
                            lo.0,
                            hi.1 * 1e9,
                            hi.0
                        ),
                    ));
                }
            }
        }
        let _ = writeln!(
            o,
            "- **Sweeps, {name}**: {}; largest {} at the fixed budget: {}{}{}.",
            if bad.is_empty() {
                "no NaN/Inf/negative values".to_string()
            } else {
                format!("**invalid values** at {}", bad.join(", "))
            },
            if e == APPROX {
                "relative error (bias)"
            } else {
                "relative RMSE"
            },
            errs.iter()
                .take(4)
                .map(|(x, w)| format!("{w} ({:.0}%)", 100.0 * x))
                .collect::<Vec<_>>()
                .join(", "),
            if fails.is_empty() {
                String::new()
            } else {
                format!("; did not run at {} points", fails.len())
            },
            growth.map_or(String::new(), |(g, w)| format!(
                "; cost per call grows most along {w} ({g:.1}×)"
            ))
        );
        if !nonzero.is_empty() {
            let _ = writeln!(
                o,
                "  **Non-zero where both unbiased estimators give exactly 0** (wi or wo below the perturbed \
                 shading normal): {}.",
                nonzero.join(", ")
            );
        }
    }
}

/// Geometric mean, range and the cases below 1x of per-channel ratios.
struct RatioSummary {
    pub n: usize,
    pub geo: f64,
    pub lo: (f64, String),
    pub hi: (f64, String),
    /// (lowest channel, case) of the cases with a channel below 1.
    pub below: Vec<(f64, String)>,
    /// Those of them below 1 beyond the noise (`Case::clearly_below`).
    pub clearly: Vec<(f64, String)>,
    pub cases: usize,
}

fn summarise(
    r: &Report,
    ratio: impl Fn(&Case) -> Option<[f64; 3]>,
    clearly: impl Fn(&Case) -> bool,
) -> Option<RatioSummary> {
    let mut logs = Vec::new();
    let mut lo = (f64::INFINITY, String::new());
    let mut hi = (0.0, String::new());
    let mut below = Vec::new();
    let mut clear = Vec::new();
    let mut cases = 0;
    for c in r.cases {
        let Some(x) = ratio(c) else {
            continue;
        };
        cases += 1;
        let mut m = f64::INFINITY;
        for (ch, &v) in x.iter().enumerate() {
            if !(v.is_finite() && v > 0.0) {
                continue;
            }
            logs.push(v.ln());
            m = m.min(v);
            let what = format!("{} / {} / {}", c.material, c.pair.name, ["R", "G", "B"][ch]);
            if v < lo.0 {
                lo = (v, what.clone());
            }
            if v > hi.0 {
                hi = (v, what);
            }
        }
        if m < 1.0 {
            below.push((m, format!("{} / {}", c.material, c.pair.name)));
            if clearly(c) {
                clear.push((m, format!("{} / {}", c.material, c.pair.name)));
            }
        }
    }
    if logs.is_empty() {
        return None;
    }
    below.sort_by(|a, b| a.0.total_cmp(&b.0));
    clear.sort_by(|a, b| a.0.total_cmp(&b.0));
    Some(RatioSummary {
        n: logs.len(),
        geo: (logs.iter().sum::<f64>() / logs.len() as f64).exp(),
        lo,
        hi,
        below,
        clearly: clear,
        cases,
    })
}

/// The findings against the two baselines, and the issue-9 target (at least 1x the better
/// baseline on every channel, at least 2x on the geometric mean).
fn baseline_findings(r: &Report) -> String {
    let mut o = String::new();
    let list = |b: &[(f64, String)]| {
        b.iter()
            .take(10)
            .map(|(m, w)| format!("{w} ({m:.2}×)"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let any_clearly = |c: &Case| BASELINES.iter().any(|&b| c.clearly_below(b) == Some(true));
    let beyond = |t: &RatioSummary| {
        format!(
            "; {} of them below beyond the noise (ratio × e^(2σ) < 1, σ the jackknife error of its logarithm over \
             the {ROUNDS} interleaved rounds){}",
            t.clearly.len(),
            if t.clearly.is_empty() {
                String::new()
            } else {
                format!(": {}", list(&t.clearly))
            }
        )
    };
    match summarise(r, Case::eff_ratio_best, any_clearly) {
        Some(t) => {
            let met = t.below.is_empty() && t.geo >= 2.0;
            let _ = writeln!(
                o,
                "- **Target (ours ≥ 1× the efficiency of the better baseline on every material, direction pair and \
                 channel, and ≥ 2× on the geometric mean): {}** Geometric mean {:.2}× over {} channel cases; {} of \
                 {} cases have a channel below 1×{}{}.",
                if met { "met." } else { "not met." },
                t.geo,
                t.n,
                t.below.len(),
                t.cases,
                if t.below.is_empty() {
                    String::new()
                } else {
                    format!(": {}", list(&t.below))
                },
                beyond(&t)
            );
        }
        None => {
            let _ = writeln!(
                o,
                "- **Target (ours ≥ 1× the better baseline everywhere, ≥ 2× on the geometric mean): not measured** — \
                 a baseline did not run."
            );
        }
    }
    for b in BASELINES {
        if let Some(t) = summarise(r, |c| c.eff_ratio(b), |c| c.clearly_below(b) == Some(true)) {
            let _ = writeln!(
                o,
                "- **Against {} ({})**: efficiency ratio geometric mean {:.2}×, from {:.2}× ({}) to {:.2}× ({}); \
                 a channel below 1× on {} of {} cases, {} of them beyond the noise.",
                SHORT[b],
                ESTIMATORS[b].1,
                t.geo,
                t.lo.0,
                t.lo.1,
                t.hi.0,
                t.hi.1,
                t.below.len(),
                t.cases,
                t.clearly.len()
            );
        }
    }
    o
}
