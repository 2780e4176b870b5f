//! The paper's Table 1 per material and baseline: equal-time MSE ratio and equal-quality
//! speedup, read off the measured error-vs-time curves.

use crate::cases::{material_curve, Case};
use crate::estimators::UNI;

/// log-log interpolation of y(x) through the points (sorted by x); outside their range the
/// nearest end is extended with slope `slope`.
pub fn loglog_interp(pts: &[(f64, f64)], x: f64, slope: f64) -> f64 {
    let lx = x.ln();
    let l: Vec<(f64, f64)> = pts
        .iter()
        .filter(|p| p.0 > 0.0 && p.1 > 0.0)
        .map(|p| (p.0.ln(), p.1.ln()))
        .collect();
    if l.is_empty() {
        return f64::NAN;
    }
    if lx <= l[0].0 {
        return (l[0].1 + slope * (lx - l[0].0)).exp();
    }
    let last = l[l.len() - 1];
    if lx >= last.0 {
        return (last.1 + slope * (lx - last.0)).exp();
    }
    for w in l.windows(2) {
        if lx >= w[0].0 && lx <= w[1].0 {
            let t = (lx - w[0].0) / (w[1].0 - w[0].0).max(1e-300);
            return (w[0].1 + t * (w[1].1 - w[0].1)).exp();
        }
    }
    f64::NAN
}

/// Table-1 row of a material against one baseline.
#[derive(Clone, Debug, Default)]
pub struct Table1 {
    pub material: String,
    pub baseline: usize,
    pub target_secs: f64,
    pub ours_n: u32,
    pub base_n_equal_time: f64,
    /// MSE(baseline) / MSE(ours) at the target time.
    pub mse_ratio: f64,
    /// Cost per sample baseline / ours (mean over pairs).
    pub per_sample: f64,
    /// Time the baseline needs for ours' MSE at the target time, and the ratio.
    pub base_secs_equal_quality: f64,
    pub base_n_equal_quality: f64,
    pub speedup: f64,
}

/// The Table-1 row of a material against baseline `base`, when both curves exist.
pub fn table1(material: &str, cases: &[&Case], base: usize) -> Option<Table1> {
    let (u, b) = (material_curve(cases, UNI), material_curve(cases, base));
    if u.is_empty() || b.is_empty() {
        return None;
    }
    // Target: ours at its largest measured N (like the paper's spp at the target time).
    let top = u.last()?;
    let t = top.secs;
    let mu: Vec<(f64, f64)> = u.iter().map(|p| (p.secs, p.rel_mse)).collect();
    let mb: Vec<(f64, f64)> = b.iter().map(|p| (p.secs, p.rel_mse)).collect();
    let mse_u = loglog_interp(&mu, t, -1.0);
    let mse_b = loglog_interp(&mb, t, -1.0);
    // Inverse: time at which the baseline reaches mse_u (MSE falls with time: flip the axes).
    let inv: Vec<(f64, f64)> = {
        let mut v: Vec<(f64, f64)> = b.iter().map(|p| (p.rel_mse, p.secs)).collect();
        v.sort_by(|a, c| a.0.total_cmp(&c.0));
        v
    };
    let tb = loglog_interp(&inv, mse_u, -1.0);
    let per_sample = |e: usize| -> f64 {
        cases
            .iter()
            .filter_map(|c| c.long[e].map(|s| s.secs_per_sample()))
            .sum::<f64>()
    };
    let per_b_call = b.last().map(|p| p.secs / p.n as f64).unwrap_or(f64::NAN);
    Some(Table1 {
        material: material.to_string(),
        baseline: base,
        target_secs: t,
        ours_n: top.n,
        base_n_equal_time: t / per_b_call,
        mse_ratio: mse_b / mse_u,
        per_sample: per_sample(base) / per_sample(UNI),
        base_secs_equal_quality: tb,
        base_n_equal_quality: tb / per_b_call,
        speedup: tb / t,
    })
}
