//! The stability sweeps (defined in `layered_bench::sweep_set`): at each point a reference from
//! the unbiased estimators' raw output, then every estimator for a fixed CPU budget.

use layered_bench::sweep_set::{point, SWEEPS};

use crate::cli::Config;
use crate::estimators::{APPROX, BI, ESTIMATORS, MC, RW, UNI};
use crate::inputs::with_estimator;
use crate::measure::raw_run;
use crate::stats::{combine, rel_sq_err, rel_var, Stats};

/// One point of a sweep: its reference and every estimator's fixed-budget run.
#[derive(Clone, Debug)]
pub struct SweepPoint {
    pub sweep: &'static str,
    pub value: f64,
    pub reference: [f64; 3],
    /// Per estimator: fixed-budget statistics (raw estimator output), or the failure.
    pub runs: [Result<Stats, String>; 4],
}

impl SweepPoint {
    /// Expected relative RMSE at the fixed budget (unbiased: from the budget run's variance),
    /// or the bias for the approximate estimator.
    pub fn error(&self, e: usize) -> Option<f64> {
        let s = self.runs[e].as_ref().ok()?;
        if e == APPROX {
            return Some(rel_sq_err(s.mean, self.reference).sqrt());
        }
        Some((rel_var(s.var(), self.reference) / s.n.max(1) as f64).sqrt())
    }
    /// Realised relative error of the budget run against the reference.
    pub fn realised(&self, e: usize) -> Option<f64> {
        let s = self.runs[e].as_ref().ok()?;
        Some(rel_sq_err(s.mean, self.reference).sqrt())
    }
}

/// Every point of every sweep of [`SWEEPS`], in order (progress on stderr).
pub fn run_sweeps(cfg: &Config) -> Vec<SweepPoint> {
    let mut out = Vec::new();
    for (si, sweep) in SWEEPS.iter().enumerate() {
        let name = sweep.name;
        for (vi, &v) in sweep.values.iter().enumerate() {
            let (m, wi, wo) = point(sweep, vi);
            let seed = ((si as u64) << 48) + ((vi as u64) << 40);
            let long: Vec<Stats> = MC
                .iter()
                .filter_map(|&e| {
                    raw_run(
                        &with_estimator(&m, ESTIMATORS[e].0),
                        wi,
                        wo,
                        seed + ((e as u64) << 36),
                        cfg.sweep_ref_secs,
                        1000,
                    )
                    .ok()
                })
                .collect();
            let (reference, _) = combine(&long.iter().collect::<Vec<_>>());
            let runs = [UNI, BI, RW, APPROX].map(|e| {
                raw_run(
                    &with_estimator(&m, ESTIMATORS[e].0),
                    wi,
                    wo,
                    seed + ((e as u64) << 36) + (1 << 35),
                    cfg.sweep_budget_secs,
                    1,
                )
            });
            let p = SweepPoint {
                sweep: name,
                value: v,
                reference,
                runs,
            };
            eprintln!(
                "  sweep {name:<24} {v:>9}: ref {:.3e} {:.3e} {:.3e}  err {}",
                reference[0],
                reference[1],
                reference[2],
                (0..ESTIMATORS.len())
                    .map(|e| p.error(e).map_or("-".into(), |x| format!("{x:.3}")))
                    .collect::<Vec<_>>()
                    .join(" / ")
            );
            out.push(p);
        }
    }
    out
}
