//! Statistics of the physics tests: seeds that a run can shift, tolerances from estimated
//! standard errors, the smallest bias a check can detect, a chi-square over histogram bins,
//! and a report of every check's z-score for multi-seed runs (`scripts/seeds.sh`).
//!
//! A check `|a - b| <= k se + abs` fails at least half of the time when the true difference
//! is `k se + abs`, and 97.7% of the time at `(k + 2) se + abs`; the first is what the tests
//! call the smallest bias they detect, and `check` fails when it is above the test's target
//! (1% for estimator against estimator, 0.5% against a closed form), so that a test cannot
//! quietly lose its power when a sample count or a variance changes.

use super::V3;
use rayon::prelude::*;
use std::io::Write;

/// Tolerance of the statistical checks, in estimated standard errors.
pub const K: f64 = 4.5;
/// Target sensitivities: the bias a check must detect.
pub const AGAINST_ESTIMATOR: f64 = 0.01;
pub const AGAINST_CLOSED_FORM: f64 = 0.005;

/// `LAYERED_TEST_SEED_OFFSET`: shifts every seed of the statistical tests (0 by default, the
/// committed seeds).
pub fn seed_offset() -> u64 {
    std::env::var("LAYERED_TEST_SEED_OFFSET")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// The seed a test uses for its nominal seed `s` in this run.
pub fn seed(s: u64) -> u64 {
    s.wrapping_add(seed_offset().wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// The first call seed of the stream of nominal seed `s` (calls use `stream(s) + i`): far
/// apart for nearby `s`, so that two estimates never share the calls' seeds.
pub fn stream(s: u64) -> u64 {
    seed(s).wrapping_mul(0xA24B_AED4_963E_E407)
}

/// The smallest relative bias a check at `k` standard errors detects with `n` samples of
/// relative standard deviation `rel_sd` (per sample): `k rel_sd / sqrt(n)`.
pub fn detectable_bias(rel_sd: f64, n: f64, k: f64) -> f64 {
    k * rel_sd / n.sqrt()
}

/// Samples needed to detect a relative bias `bias` at `k` standard errors.
pub fn samples_needed(rel_sd: f64, bias: f64, k: f64) -> f64 {
    (k * rel_sd / bias).powi(2)
}

/// The smallest bias (relative to `value`) that `|a - b| <= k se + abs` detects.
pub fn detectable(k: f64, se: f64, abs: f64, value: f64) -> f64 {
    if value == 0.0 {
        f64::INFINITY
    } else {
        (k * se + abs) / value.abs()
    }
}

/// Appends a line to the file named by `LAYERED_TEST_REPORT` (if set): the check, the seed
/// offset, its largest |z| over the channels and its smallest detectable bias.
pub fn report(what: &str, z: f64, detect: f64) {
    let Ok(path) = std::env::var("LAYERED_TEST_REPORT") else {
        return;
    };
    let line = format!("{what}\t{}\t{z:.3}\t{detect:.5}\n", seed_offset());
    if let Ok(mut f) = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
    {
        let _ = f.write_all(line.as_bytes());
    }
}

/// Checks `got` against `want` per channel within `k se + abs`, and that the check detects a
/// bias of `target` (relative to `want`) on every channel that carries at least 1e-3 of the
/// largest one. Reports the z-scores.
pub fn check(what: &str, got: V3, want: V3, se: V3, k: f64, abs: f64, target: f64) {
    let big = want.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let (mut zmax, mut dmax) = (0.0f64, 0.0f64);
    for c in 0..3 {
        let d = (got[c] - want[c]).abs();
        let z = if se[c] > 0.0 { d / se[c] } else { 0.0 };
        zmax = zmax.max(z);
        if want[c].abs() >= 1e-3 * big && want[c] != 0.0 {
            dmax = dmax.max(detectable(k, se[c], abs, want[c]));
        }
    }
    report(what, zmax, dmax);
    for c in 0..3 {
        let d = (got[c] - want[c]).abs();
        // 1e-6 relative: f32 rounding between two exact evaluations.
        assert!(
            d <= k * se[c] + abs + 1e-6 * want[c].abs(),
            "{what}: channel {c}: {:.6e} vs {:.6e} differ by {d:.3e} = {:.2} se \
             (tolerance {k} se {:.3e} + {abs:.1e})",
            got[c],
            want[c],
            d / se[c],
            se[c]
        );
    }
    assert!(
        dmax <= target,
        "{what}: not sensitive enough: detects a {:.2}% bias, the target is {:.2}% \
         (se {se:.3?} for {want:.4?})",
        100.0 * dmax,
        100.0 * target
    );
}

/// `check` for two estimates with their own standard errors (relative to `b`).
pub fn check_pair(what: &str, a: (V3, V3), b: (V3, V3), k: f64, target: f64) {
    let se: V3 = std::array::from_fn(|c| (a.1[c].powi(2) + b.1[c].powi(2)).sqrt());
    if std::env::var_os("LAYERED_TEST_VERBOSE").is_some() {
        eprintln!(
            "{what}: {:.4?} +- {:.6?} vs {:.4?} +- {:.6?}",
            a.0, a.1, b.0, b.1
        );
    }
    check(what, a.0, b.0, se, k, 0.0, target);
}

/// Upper `z`-sigma quantile of chi-square with `dof` degrees of freedom (Wilson-Hilferty).
pub fn chi2_quantile(dof: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * dof);
    dof * (1.0 - a + z * a.sqrt()).powi(3)
}

/// Per-bin sums of one-bin-per-sample estimates (a sample adds to one bin, zero elsewhere),
/// with the total over all bins.
#[derive(Clone, Debug)]
pub struct Binned {
    pub n: f64,
    pub s: Vec<V3>,
    pub s2: Vec<V3>,
    pub total: super::Acc,
}

impl Binned {
    pub fn new(bins: usize) -> Binned {
        Binned {
            n: 0.0,
            s: vec![[0.0; 3]; bins],
            s2: vec![[0.0; 3]; bins],
            total: super::Acc::default(),
        }
    }
    /// One sample: `Some((bin, value))`, or None for a sample that adds 0 everywhere.
    pub fn add(&mut self, x: Option<(usize, V3)>) {
        self.n += 1.0;
        match x {
            Some((b, v)) => {
                for c in 0..3 {
                    self.s[b][c] += v[c];
                    self.s2[b][c] += v[c] * v[c];
                }
                self.total.add_f64(v);
            }
            None => self.total.add_f64([0.0; 3]),
        }
    }
    fn merge(mut self, o: Binned) -> Binned {
        self.n += o.n;
        for b in 0..self.s.len() {
            for c in 0..3 {
                self.s[b][c] += o.s[b][c];
                self.s2[b][c] += o.s2[b][c];
            }
        }
        self.total = self.total.merge(&o.total);
        self
    }
    pub fn mean(&self, b: usize) -> V3 {
        self.s[b].map(|x| x / self.n)
    }
    pub fn se(&self, b: usize) -> V3 {
        std::array::from_fn(|c| {
            let m = self.s[b][c] / self.n;
            ((self.s2[b][c] / self.n - m * m).max(0.0) / (self.n - 1.0)).sqrt()
        })
    }
}

/// `n` samples of `f(i)` (i = 0..n, deterministic in i) binned, on all cores; the result does
/// not depend on the number of threads.
pub fn par_binned(n: u64, bins: usize, f: impl Fn(u64) -> Option<(usize, V3)> + Sync) -> Binned {
    const CHUNK: u64 = 4096;
    let chunks: Vec<Binned> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut b = Binned::new(bins);
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                b.add(f(i));
            }
            b
        })
        .collect();
    chunks
        .into_iter()
        .fold(Binned::new(bins), |a, b| a.merge(b))
}

/// Mean and standard error of `n` samples of `f(i)`, on all cores.
pub fn par_mean(n: u64, f: impl Fn(u64) -> V3 + Sync) -> (V3, V3) {
    let b = par_binned(n, 1, |i| Some((0, f(i))));
    (b.total.mean(), b.total.se())
}

/// Chi-square of two binned estimates over the bins where the pair's standard error is
/// positive: (statistic, degrees of freedom, the worst bin and its z).
pub fn chi2(a: &Binned, b: &Binned, channel: usize) -> (f64, usize, usize, f64) {
    let (mut x2, mut dof, mut worst, mut zw) = (0.0, 0, 0, 0.0f64);
    for k in 0..a.s.len() {
        let se = (a.se(k)[channel].powi(2) + b.se(k)[channel].powi(2)).sqrt();
        if se > 0.0 {
            let z = (a.mean(k)[channel] - b.mean(k)[channel]) / se;
            x2 += z * z;
            dof += 1;
            if z.abs() > zw.abs() {
                (worst, zw) = (k, z);
            }
        }
    }
    (x2, dof, worst, zw)
}
