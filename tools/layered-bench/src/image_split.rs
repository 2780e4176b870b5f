//! Where the image's error comes from: the path tracer's own variance against the variance the
//! layered estimator adds through its stochastic `layered_eval`.
//!
//! The host gives every library call its seed from the pixel sample's stream and
//! `layered_sample`/`layered_pdf` do not depend on the estimator, so renders at one seed and one
//! sample count trace the same camera paths whatever the estimator: two such renders differ only
//! by their evaluations' noise. With three unbiased estimators a, b, c the mean squared
//! differences give each one's part, v_a = (D_ab + D_ac − D_bc) / 2, and the rest of its MSE
//! against the reference is the path tracer's (the same for all). Per sample per pixel, with
//! c the render's time per sample per pixel, an equal-time render of estimator e has an MSE
//! ∝ c_e (V_pt + V_e), which is what the equal-time table measures directly.

use std::path::Path;

use crate::images::{read_pfm, Pfm};

/// The estimators rendered at a fixed sample count (the unbiased ones; the approximate one's
/// bias would count as variance).
pub const SPLIT_ESTIMATORS: [&str; 3] = ["unidirectional", "bidirectional", "random_walk"];

/// One estimator's part, per sample per pixel (variances of one pixel sample, per pixel and
/// channel of linear radiance).
#[derive(Clone, Debug)]
pub struct SplitRow {
    pub estimator: String,
    /// Seconds per sample per pixel of the whole render (all rounds).
    pub cost: f64,
    /// The variance `layered_eval`'s own noise adds.
    pub v_eval: f64,
    /// Its MSE against the reference (less the reference's variance), per sample.
    pub v_total: f64,
}

/// The decomposition, from `rounds` same-seed triples of `spp` samples each.
#[derive(Clone, Debug)]
pub struct Split {
    pub rows: Vec<SplitRow>,
    /// The path tracer's own variance per sample (mean over the estimators of total − eval).
    pub v_pt: f64,
    pub spp: u64,
    pub rounds: usize,
}

impl Split {
    pub fn row(&self, name: &str) -> Option<&SplitRow> {
        self.rows.iter().find(|r| r.estimator == name)
    }
    /// The equal-time MSE of `name` over ours' predicted from the parts: c_e (V_pt + V_e) over
    /// c_u (V_pt + V_u).
    pub fn predicted_vs_ours(&self, name: &str) -> Option<f64> {
        let (e, u) = (self.row(name)?, self.row("unidirectional")?);
        Some(e.cost * (self.v_pt + e.v_eval) / (u.cost * (self.v_pt + u.v_eval)))
    }
}

fn mean_sq(a: &Pfm, b: &[f32]) -> f64 {
    a.px.iter()
        .zip(b)
        .map(|(x, y)| f64::from(x - y).powi(2))
        .sum::<f64>()
        / a.px.len() as f64
}

/// Reads `<dir>/fixed.<estimator>.r<k>.pfm` / `.log` (scripts/results.sh: the estimators of
/// [`SPLIT_ESTIMATORS`] at one seed per round and a fixed sample count) and splits each
/// estimator's MSE against `reference` (whose own variance is `ref_var`). `Ok(None)` when
/// there are no such renders.
pub fn run(dir: &Path, reference: &[f32], ref_var: f64) -> Result<Option<Split>, String> {
    let mut d = [[0.0f64; 3]; 3];
    let mut total = [0.0f64; 3];
    let mut seconds = [0.0f64; 3];
    let mut spp = None;
    let mut rounds = 0;
    for k in 0.. {
        let name = |e: &str, ext: &str| dir.join(format!("fixed.{e}.r{k}.{ext}"));
        if !name(SPLIT_ESTIMATORS[0], "log").exists() {
            break;
        }
        let mut imgs = Vec::new();
        for (i, e) in SPLIT_ESTIMATORS.iter().enumerate() {
            let log = std::fs::read_to_string(name(e, "log")).map_err(|x| format!("{e}: {x}"))?;
            if log.contains("library calls failed") {
                return Err(format!("fixed.{e}.r{k}: library calls failed"));
            }
            let (n, s) = crate::images::log_figures(&log);
            let (Some(n), Some(s)) = (n, s) else {
                return Err(format!(
                    "fixed.{e}.r{k}: no sample count or time in its log"
                ));
            };
            if *spp.get_or_insert(n) != n {
                return Err(format!("fixed.{e}.r{k}: {n} spp, not {}", spp.unwrap_or(0)));
            }
            let img = read_pfm(&name(e, "pfm"))?;
            if img.px.len() != reference.len() {
                return Err(format!("fixed.{e}.r{k}: size differs from the reference"));
            }
            total[i] += mean_sq(&img, reference) - ref_var;
            seconds[i] += s;
            imgs.push(img);
        }
        for i in 0..3 {
            for j in i + 1..3 {
                d[i][j] += mean_sq(&imgs[i], &imgs[j].px);
            }
        }
        rounds += 1;
    }
    let Some(spp) = spp else {
        return Ok(None);
    };
    // Per sample per pixel: an image of n samples has 1/n of one sample's variance.
    let per = spp as f64 / rounds as f64;
    let v = |i: usize, j: usize, k: usize| {
        let dd = |a: usize, b: usize| d[a.min(b)][a.max(b)];
        0.5 * (dd(i, j) + dd(i, k) - dd(j, k)) * per
    };
    let rows: Vec<SplitRow> = (0..3)
        .map(|i| SplitRow {
            estimator: SPLIT_ESTIMATORS[i].into(),
            cost: seconds[i] / (spp as f64 * rounds as f64),
            v_eval: v(i, (i + 1) % 3, (i + 2) % 3),
            v_total: total[i] * per,
        })
        .collect();
    let v_pt = rows.iter().map(|r| r.v_total - r.v_eval).sum::<f64>() / 3.0;
    Ok(Some(Split {
        rows,
        v_pt,
        spp,
        rounds,
    }))
}
