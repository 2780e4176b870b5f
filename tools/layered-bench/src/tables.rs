//! The CSV files under `--out`: every number per case, the curves, Table 1 and the sweeps.

use std::fmt::Write as _;
use std::path::Path;

use crate::cases::Case;
use crate::estimators::{BASELINES, ESTIMATORS, MC};
use crate::sweeps::SweepPoint;
use crate::table1::Table1;

/// Writes a file, creating its directory; panics with the path on failure.
pub fn write(path: &Path, text: &str) {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).ok();
    }
    std::fs::write(path, text).unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
}

/// Three values in exponent form, comma-separated.
pub fn f3(v: [f64; 3]) -> String {
    v.map(|x| format!("{x:.6e}")).join(",")
}

/// `cases.csv`: every number per material and direction pair.
pub fn cases_csv(cases: &[Case]) -> String {
    let mut o = String::from(
        "material,pair,wi_theta,wi_phi,wo_theta,wo_phi,ref_r,ref_g,ref_b,ref_se_r,ref_se_g,ref_se_b,agree",
    );
    for b in BASELINES {
        let n = ESTIMATORS[b].1;
        let _ = write!(o, ",z_{n}_r,z_{n}_g,z_{n}_b");
    }
    for e in MC {
        let n = ESTIMATORS[e].1;
        let _ = write!(
            o,
            ",{n}_n,{n}_ns_per_sample,{n}_mean_r,{n}_mean_g,{n}_mean_b,{n}_var_r,{n}_var_g,{n}_var_b,\
             {n}_eff_r,{n}_eff_g,{n}_eff_b,{n}_zero_fraction"
        );
    }
    for b in BASELINES {
        let n = ESTIMATORS[b].1;
        let _ = write!(
            o,
            ",eff_ratio_over_{n}_r,eff_ratio_over_{n}_g,eff_ratio_over_{n}_b,cost_ratio_{n}"
        );
    }
    o.push_str(",approx_r,approx_g,approx_b,approx_ns,approx_rel_bias,failures\n");
    let triple = |v: Option<[f64; 3]>, prec: usize| {
        v.map_or(",,".into(), |z| z.map(|x| format!("{x:.prec$}")).join(","))
    };
    for c in cases {
        let _ = write!(
            o,
            "{},{},{},{},{},{},{},{},{}",
            c.material,
            c.pair.name,
            c.pair.wi_deg[0],
            c.pair.wi_deg[1],
            c.pair.wo_deg[0],
            c.pair.wo_deg[1],
            f3(c.reference),
            f3(c.reference_se),
            c.agree.map_or("".into(), |a| a.to_string()),
        );
        for b in BASELINES {
            let _ = write!(o, ",{}", triple(c.z[b], 3));
        }
        for e in MC {
            match &c.long[e] {
                Some(st) => {
                    let _ = write!(
                        o,
                        ",{},{:.2},{},{},{},{:.6}",
                        st.n,
                        st.secs_per_sample() * 1e9,
                        f3(st.mean),
                        f3(st.var()),
                        f3(c.eff(e).unwrap()),
                        st.zeros as f64 / st.n as f64
                    );
                }
                None => o.push_str(",,,,,,,,,,,,"),
            }
        }
        for b in BASELINES {
            let _ = write!(
                o,
                ",{},{}",
                triple(c.eff_ratio(b), 4),
                c.cost_ratio(b).map_or("".into(), |x| format!("{x:.4}"))
            );
        }
        match &c.approx {
            Some(a) => {
                let _ = write!(
                    o,
                    ",{},{:.2},{:.6},",
                    f3(a.f),
                    a.secs * 1e9,
                    c.approx_bias().unwrap()
                );
            }
            None => o.push_str(",,,,,,"),
        }
        let fails: Vec<String> = (0..ESTIMATORS.len())
            .filter_map(|e| c.failed[e].map(|st| format!("{}:{st:?}", ESTIMATORS[e].1)))
            .collect();
        let _ = writeln!(o, "\"{}\"", fails.join(" "));
    }
    o
}

/// `curves.csv`: the RMSE-vs-time points per case and estimator.
pub fn curves_csv(cases: &[Case]) -> String {
    let mut o =
        String::from("material,pair,estimator,samples,seconds_per_estimate,rel_mse,rel_rmse\n");
    for c in cases {
        for e in MC {
            for p in &c.curves[e] {
                let _ = writeln!(
                    o,
                    "{},{},{},{},{:.6e},{:.6e},{:.6e}",
                    c.material,
                    c.pair.name,
                    ESTIMATORS[e].1,
                    p.n,
                    p.secs,
                    p.rel_mse,
                    p.rel_mse.sqrt()
                );
            }
        }
    }
    o
}

/// `sweeps.csv`: every sweep point per estimator.
pub fn sweeps_csv(points: &[SweepPoint]) -> String {
    let mut o = String::from(
        "sweep,value,ref_r,ref_g,ref_b,estimator,status,samples,ns_per_sample,mean_r,mean_g,mean_b,\
         rel_rmse_at_budget,realised_rel_error,nan_rate,inf_rate,negative_rate,zero_rate\n",
    );
    for p in points {
        for e in 0..ESTIMATORS.len() {
            let _ = write!(
                o,
                "\"{}\",{},{},{},",
                p.sweep,
                p.value,
                f3(p.reference),
                ESTIMATORS[e].1
            );
            match &p.runs[e] {
                Ok(st) => {
                    let n = st.n as f64;
                    let _ = writeln!(
                        o,
                        "ok,{},{:.2},{},{:.6e},{:.6e},{:.6},{:.6},{:.6},{:.6}",
                        st.n,
                        st.secs_per_sample() * 1e9,
                        f3(st.mean),
                        p.error(e).unwrap_or(f64::NAN),
                        p.realised(e).unwrap_or(f64::NAN),
                        st.nan as f64 / n,
                        st.inf as f64 / n,
                        st.neg as f64 / n,
                        st.zeros as f64 / n
                    );
                }
                Err(msg) => {
                    let _ = writeln!(o, "\"{msg}\",,,,,,,,,,,");
                }
            }
        }
    }
    o
}

/// `table1.csv`: the Table-1 rows.
pub fn table1_csv(rows: &[Table1]) -> String {
    let mut o = String::from(
        "material,baseline,target_seconds,ours_samples,baseline_samples_equal_time,mse_ratio_baseline_over_ours,\
         per_sample_cost_ratio,baseline_samples_equal_quality,baseline_seconds_equal_quality,equal_quality_speedup\n",
    );
    for r in rows {
        let _ = writeln!(
            o,
            "{},{},{:.6e},{},{:.1},{:.4},{:.4},{:.1},{:.6e},{:.4}",
            r.material,
            ESTIMATORS[r.baseline].1,
            r.target_secs,
            r.ours_n,
            r.base_n_equal_time,
            r.mse_ratio,
            r.per_sample,
            r.base_n_equal_quality,
            r.base_secs_equal_quality,
            r.speedup
        );
    }
    o
}
