//! Statistics of one-path estimates: running mean and variance with the invalid values counted,
//! relative errors against a reference, the 3σ agreement check and the inverse-variance
//! reference.

/// Mean, variance and cost of one-path estimates.
#[derive(Clone, Copy, Debug, Default)]
pub struct Stats {
    pub n: u64,
    pub mean: [f64; 3],
    pub m2: [f64; 3],
    pub secs: f64,
    pub zeros: u64,
    pub nan: u64,
    pub inf: u64,
    pub neg: u64,
}

impl Stats {
    pub fn push(&mut self, f: [f32; 3]) {
        let bad_nan = f.iter().any(|x| x.is_nan());
        let bad_inf = f.iter().any(|x| x.is_infinite());
        let bad_neg = f.iter().any(|&x| x < 0.0);
        self.nan += bad_nan as u64;
        self.inf += bad_inf as u64;
        self.neg += bad_neg as u64;
        self.zeros += (f == [0.0; 3]) as u64;
        // Non-finite values are counted, not averaged (they would poison every number).
        let x: [f64; 3] = if bad_nan || bad_inf {
            [0.0; 3]
        } else {
            f.map(f64::from)
        };
        self.n += 1;
        let k = self.n as f64;
        for c in 0..3 {
            let d = x[c] - self.mean[c];
            self.mean[c] += d / k;
            self.m2[c] += d * (x[c] - self.mean[c]);
        }
    }
    /// Per-sample variance per channel.
    pub fn var(&self) -> [f64; 3] {
        self.m2.map(|v| v / (self.n.max(2) - 1) as f64)
    }
    /// Standard error of the mean per channel.
    pub fn se(&self) -> [f64; 3] {
        self.var().map(|v| (v / self.n.max(1) as f64).sqrt())
    }
    pub fn secs_per_sample(&self) -> f64 {
        self.secs / self.n.max(1) as f64
    }
    pub fn invalid(&self) -> u64 {
        self.nan + self.inf + self.neg
    }
    /// The statistics of both runs together (Chan et al.'s pairwise update).
    pub fn merge(&self, o: &Stats) -> Stats {
        let n = self.n + o.n;
        if n == 0 {
            return *self;
        }
        let (a, b) = (self.n as f64, o.n as f64);
        let mut out = Stats {
            n,
            secs: self.secs + o.secs,
            zeros: self.zeros + o.zeros,
            nan: self.nan + o.nan,
            inf: self.inf + o.inf,
            neg: self.neg + o.neg,
            ..Stats::default()
        };
        for c in 0..3 {
            let d = o.mean[c] - self.mean[c];
            out.mean[c] = self.mean[c] + d * b / (a + b);
            out.m2[c] = self.m2[c] + o.m2[c] + d * d * a * b / (a + b);
        }
        out
    }
}

/// All runs merged into one.
pub fn merge_all<'a>(runs: impl IntoIterator<Item = &'a Stats>) -> Stats {
    runs.into_iter()
        .fold(Stats::default(), |acc, s| acc.merge(s))
}

/// Denominator of relative errors per channel: the reference, floored at 1e-3 of its largest
/// channel (a channel that is practically black would otherwise dominate) and at 1e-6
/// (a black reference: any non-zero estimate there is a large error).
pub fn rel_den(r: [f64; 3]) -> [f64; 3] {
    let mx = r.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    r.map(|x| x.abs().max(1e-3 * mx).max(1e-6))
}

/// Relative per-sample variance, averaged over channels.
pub fn rel_var(var: [f64; 3], r: [f64; 3]) -> f64 {
    let d = rel_den(r);
    (0..3).map(|c| var[c] / (d[c] * d[c])).sum::<f64>() / 3.0
}

/// Relative squared error of an estimate, averaged over channels.
pub fn rel_sq_err(f: [f64; 3], r: [f64; 3]) -> f64 {
    let d = rel_den(r);
    (0..3).map(|c| ((f[c] - r[c]) / d[c]).powi(2)).sum::<f64>() / 3.0
}

/// Agreement within 3 sigma per channel, plus a tiny tolerance for f32 rounding.
pub fn agreement(u: &Stats, b: &Stats) -> ([f64; 3], bool) {
    let (su, sb) = (u.se(), b.se());
    let mut ok = true;
    let z = std::array::from_fn(|c| {
        let d = (u.mean[c] - b.mean[c]).abs();
        let s = (su[c] * su[c] + sb[c] * sb[c]).sqrt();
        let tol = 1e-6 + 1e-5 * u.mean[c].abs().max(b.mean[c].abs());
        ok &= d <= 3.0 * s + tol;
        if s > 0.0 {
            d / s
        } else if d <= tol {
            0.0
        } else {
            f64::INFINITY
        }
    });
    (z, ok)
}

/// Inverse-variance combination of runs per channel (a run with zero variance, i.e. exact,
/// wins outright): the reference and its standard error.
pub fn combine(runs: &[&Stats]) -> ([f64; 3], [f64; 3]) {
    let (mut r, mut se) = ([0.0; 3], [0.0; 3]);
    for c in 0..3 {
        let exact = runs.iter().find(|s| s.se()[c] == 0.0);
        let w: Vec<f64> = runs.iter().map(|s| 1.0 / s.se()[c].powi(2)).collect();
        let sum: f64 = w.iter().sum();
        if let Some(s) = exact {
            r[c] = s.mean[c];
        } else if sum.is_finite() && sum > 0.0 {
            r[c] = runs.iter().zip(&w).map(|(s, w)| w * s.mean[c]).sum::<f64>() / sum;
            se[c] = (1.0 / sum).sqrt();
        } else if let Some(s) = runs.first() {
            r[c] = s.mean[c];
            se[c] = s.se()[c];
        }
    }
    (r, se)
}
