//! Helpers of the unit tests beside the BSDF pieces: a running mean with its standard error,
//! the check that keeps a statistical test sized (the bias it must detect), and seeds that a
//! run can shift (`LAYERED_TEST_SEED_OFFSET`, as for the integration tests).
//!
//! A check `|got - want| <= K se + abs` fails at least half of the time when the true
//! difference is `K se + abs`: that is the smallest bias it detects, and `check` also fails
//! when that is above the test's target, so a test cannot quietly lose its power.

/// Tolerance of the statistical checks, in estimated standard errors.
pub const K: f64 = 4.5;

/// The relative bias each statistical check must detect.
pub const TARGET: f64 = 0.01;

/// Running mean of a sample (f64 sums).
#[derive(Clone, Copy, Debug, Default)]
pub struct Mean {
    n: f64,
    sum: f64,
    sum2: f64,
}

impl Mean {
    pub fn add(&mut self, x: f64) {
        self.n += 1.0;
        self.sum += x;
        self.sum2 += x * x;
    }

    pub fn mean(&self) -> f64 {
        self.sum / self.n
    }

    /// Standard error of the mean.
    pub fn se(&self) -> f64 {
        let m = self.mean();
        ((self.sum2 / self.n - m * m).max(0.0) / (self.n - 1.0)).sqrt()
    }
}

/// The seed a test uses for its nominal seed `s` in this run.
pub fn seed(s: u64) -> u64 {
    let offset: u64 = std::env::var("LAYERED_TEST_SEED_OFFSET")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    s.wrapping_add(offset.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// `got` agrees with `want` within `K se + abs`, and that check detects a bias of
/// `TARGET |want|` (run with `--nocapture` to read each check's z and detectable bias).
pub fn check(what: &str, got: &Mean, want: f64, abs: f64) {
    let (m, se) = (got.mean(), got.se());
    let detect = (K * se + abs) / want.abs();
    let z = (m - want).abs() / se;
    eprintln!(
        "{what}: {m:.6} vs {want:.6}, z {z:.2}, detects {:.2}%",
        100.0 * detect
    );
    assert!(
        (m - want).abs() <= K * se + abs,
        "{what}: {m:.6} vs {want:.6}: {z:.2} se (se {se:.2e}, abs {abs:.1e})"
    );
    assert!(
        detect <= TARGET,
        "{what}: not sensitive enough: detects a {:.2}% bias (se {se:.2e} for {want:.4})",
        100.0 * detect
    );
}
