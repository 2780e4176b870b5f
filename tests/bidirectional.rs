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

#[test]
fn bidirectional_agrees_with_unidirectional() {
    let exposed = material(&[
        LayeredLayer::null(),
        LayeredLayer::medium(0.5, [1.0, 0.5, 2.0], [0.9, 0.8, 0.95], 0.4),
        LayeredLayer::diffuse([0.5, 0.6, 0.7]),
    ]);
    let weak = material(&[
        LayeredLayer::dielectric(1.5, 0.1),
        LayeredLayer::medium(0.5, [1.0; 3], [0.8; 3], 0.0),
        LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.02),
    ]);
    // A rough base under a medium: its reflected chain link often falls below the horizon,
    // which must not change the MIS weights of the other strategies.
    let rough_base = material(&[
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::medium(0.5, [1.0; 3], [0.9; 3], 0.3),
        LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.3),
    ]);
    let cases = [
        (
            "medium over rough conductor",
            rough_base,
            [0.3, 0.1, 0.9],
            [-0.2, 0.3, 0.8],
        ),
        (
            "coated diffuse",
            coated_diffuse(0.2, 0.8),
            dir(25.0, 0.0),
            dir(40.0, 150.0),
        ),
        (
            "coated conductor",
            coated_conductor(),
            dir(30.0, 0.0),
            dir(35.0, 170.0),
        ),
        (
            "three interfaces",
            three_interfaces(),
            dir(50.0, 20.0),
            dir(20.0, 260.0),
        ),
        (
            "slab reflection",
            transmissive_slab(),
            dir(30.0, 0.0),
            dir(45.0, 120.0),
        ),
        (
            "slab transmission",
            transmissive_slab(),
            dir(30.0, 0.0),
            [0.2, -0.3, -0.85],
        ),
        (
            "slab from below",
            transmissive_slab(),
            [0.1, 0.2, -0.9],
            dir(40.0, 300.0),
        ),
        ("exposed medium", exposed, dir(20.0, 40.0), dir(60.0, 200.0)),
        (
            "rough coat, medium, glossy conductor",
            weak,
            dir(20.0, 0.0),
            dir(22.0, 185.0),
        ),
    ];
    for (name, m, wi, wo) in cases {
        let (fu, eu) = eval_mean(
            &with(m, LayeredEstimator::Unidirectional),
            wi,
            wo,
            100_000,
            1,
        );
        let (fb, eb) = eval_mean(&with(m, LayeredEstimator::Bidirectional), wi, wo, 40_000, 2);
        let se: V3 = std::array::from_fn(|c| (eu[c] * eu[c] + eb[c] * eb[c]).sqrt());
        assert!(fu[0] > 0.0, "{name}: f = 0");
        assert_close(name, fu, fb, se, 4.0, 1e-6);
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
    let (fu, eu) = eval_mean(
        &with(m, LayeredEstimator::Unidirectional),
        wi,
        wo,
        400_000,
        3,
    );
    let (fb, eb) = eval_mean(
        &with(m, LayeredEstimator::Bidirectional),
        wi,
        wo,
        400_000,
        4,
    );
    let se: V3 = std::array::from_fn(|c| (eu[c] * eu[c] + eb[c] * eb[c]).sqrt());
    assert!(
        se[0] < 0.003 * fu[0],
        "not sensitive enough: se {se:?} for f {fu:?}"
    );
    assert_close("medium over rough conductor", fu, fb, se, 4.0, 1e-6);
}
