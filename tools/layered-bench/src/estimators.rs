//! The estimators the bench compares, by index into [`ESTIMATORS`]: ours (unidirectional) and
//! the two unbiased baselines it is measured against, plus the approximate estimator.

use layered::LayeredEstimator;

pub const ESTIMATORS: [(LayeredEstimator, &str); 4] = [
    (LayeredEstimator::Unidirectional, "unidirectional"),
    (LayeredEstimator::Bidirectional, "bidirectional"),
    (LayeredEstimator::RandomWalk, "random_walk"),
    (LayeredEstimator::Approximate, "approximate"),
];
pub const UNI: usize = 0;
pub const BI: usize = 1;
pub const RW: usize = 2;
pub const APPROX: usize = 3;
/// The unbiased (Monte Carlo) estimators, and the baselines ours is compared against.
pub const MC: [usize; 3] = [UNI, BI, RW];
pub const BASELINES: [usize; 2] = [BI, RW];
/// Short names of the estimators in tables.
pub const SHORT: [&str; 4] = ["ours", "GHZ18", "RW", "approx."];
