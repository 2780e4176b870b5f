//! The GHZ18 bidirectional baseline against our estimator: two independent unbiased
//! estimators of the same stacks must agree within their standard errors.

mod common;

use common::*;
use layered::api;
use layered::*;

fn with(mut m: LayeredMaterial, e: LayeredEstimator) -> LayeredMaterial {
    m.estimator = e as u32;
    m
}

/// Near-specular pairs and a slab's reflection (the asymmetric pairs of every MIS combination
/// are in `tests/mis.rs`), each sized to detect a 1% bias.
#[test]
fn bidirectional_agrees_with_unidirectional() {
    let weak = material(&[
        LayeredLayer::dielectric(1.5, 0.1),
        LayeredLayer::medium(0.5, [1.0; 3], [0.8; 3], 0.0),
        LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.02),
    ]);
    let cases = [
        (
            "slab reflection",
            transmissive_slab(),
            dir(30.0, 0.0),
            dir(45.0, 120.0),
            1_600_000,
            1_600_000,
        ),
        (
            "rough coat, medium, glossy conductor, near-specular",
            weak,
            dir(20.0, 0.0),
            dir(22.0, 185.0),
            700_000,
            700_000,
        ),
        (
            "coated conductor, near-specular",
            coated_conductor(),
            dir(30.0, 0.0),
            dir(35.0, 170.0),
            300_000,
            300_000,
        ),
    ];
    // Off the peak of a narrow metal under a dense forward medium our estimator joins
    // bidirectional subpaths with the camera's cut short: against GHZ18's full subpaths.
    let dense_forward = material(&[
        LayeredLayer::dielectric(1.5, 0.05),
        LayeredLayer::medium(1.0, [3.0; 3], [0.5, 0.8, 0.95], 0.9),
        LayeredLayer::conductor([1.66, 0.88, 0.52], [9.22, 6.27, 4.84], 0.01),
    ]);
    let cases = cases.into_iter().chain([(
        "dense forward medium, narrow metal, off-specular (bidirectional joins)",
        dense_forward,
        dir(30.0, 0.0),
        dir(45.0, 90.0),
        1_000_000,
        1_000_000,
    )]);
    for (name, m, wi, wo, nu, nb) in cases {
        let u = par_eval(&with(m, LayeredEstimator::Unidirectional), wi, wo, nu, 1);
        let b = par_eval(&with(m, LayeredEstimator::Bidirectional), wi, wo, nb, 2);
        assert!(u.0[0] > 0.0, "{name}: f = 0");
        check_pair(name, u, b, K, AGAINST_ESTIMATOR);
    }
}

#[test]
fn bidirectional_refuses_exact_smooth_interfaces() {
    let m = with(coated_diffuse(0.0, 0.8), LayeredEstimator::Bidirectional);
    let r = api::eval(&m, &point(), dir(10.0, 0.0), dir(20.0, 90.0), 1, 1);
    assert_eq!(r.unwrap_err(), LayeredStatus::Unsupported);
    // Sampling is the shared random walk and works for every stack.
    assert!(api::sample(&m, &point(), dir(10.0, 0.0), 1).is_ok());
}

#[test]
fn bidirectional_is_deterministic() {
    let m = with(three_interfaces(), LayeredEstimator::Bidirectional);
    let a = api::eval(&m, &point(), dir(30.0, 0.0), dir(40.0, 100.0), 9, 16).unwrap();
    let b = api::eval(&m, &point(), dir(30.0, 0.0), dir(40.0, 100.0), 9, 16).unwrap();
    assert_eq!(a.0.map(f32::to_bits), b.0.map(f32::to_bits));
}

#[test]
fn rough_base_under_a_medium_agrees_closely() {
    // Sensitive to a 1% bias: the three-way MIS weights must hold even when this call's
    // reflected chain link fell below the horizon.
    let m = material(&[
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::medium(0.5, [1.0; 3], [0.9; 3], 0.3),
        LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.3),
    ]);
    let (wi, wo) = ([0.3, 0.1, 0.9], [-0.2, 0.3, 0.8]);
    let u = par_eval(
        &with(m, LayeredEstimator::Unidirectional),
        wi,
        wo,
        400_000,
        3,
    );
    let b = par_eval(
        &with(m, LayeredEstimator::Bidirectional),
        wi,
        wo,
        400_000,
        4,
    );
    check_pair("medium over rough conductor", u, b, K, AGAINST_ESTIMATOR);
}
