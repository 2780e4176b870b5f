//! Multiple scattering on the microsurface: white furnaces of the BSDF's value
//! (`eval`, independent of the walk that samples it), reciprocity, sampling against eval, the
//! exact density of the mixture sampler, and the estimators agreeing on stacks.

#![allow(clippy::neg_cmp_op_on_partial_ord)]
#![allow(clippy::needless_range_loop)]

mod common;
use common::*;
use glam::Vec3;
use layered::api;
use layered::interface::{cosine_hemisphere, Interface};
use layered::*;

fn ms(mut l: LayeredLayer) -> LayeredLayer {
    l.multiple_scattering = 1;
    l
}

/// The resolved (single) interface of a one-layer material, seeded.
fn interface_of(m: &LayeredMaterial, seed: u64) -> Interface {
    let s = layered::stack::resolve(m, &point()).unwrap();
    s.seed(seed);
    s.interfaces[0]
}

/// R + T as the integral of eval: `eval / pdf` over directions from the exact-density mixture.
fn eval_furnace(it: &Interface, wi: [f32; 3], n: u32, seed: u64) -> Acc {
    let mut r = layered::rng::Sampler::new(seed);
    let mut acc = Acc::default();
    let wi = Vec3::from_array(wi);
    for _ in 0..n {
        let w = it
            .sample_exact(wi, r.next3())
            .map_or([0.0; 3], |s| (it.eval(wi, s.dir) / s.pdf).to_array());
        acc.add(w);
    }
    acc
}

fn assert_furnace(what: &str, acc: &Acc, tol: f64, max_se: f64) {
    let (m, se) = (acc.mean(), acc.se());
    for c in 0..3 {
        assert!(
            se[c] < max_se,
            "{what}: se {} too large for the test",
            se[c]
        );
        assert!(
            (m[c] - 1.0).abs() <= tol,
            "{what}: channel {c}: {} (se {}) is not 1 within {tol}",
            m[c],
            se[c]
        );
    }
}

#[test]
fn rough_dielectric_white_furnace() {
    let m = material(&[ms(LayeredLayer::dielectric(1.5, 1.0))]);
    let plain = material(&[LayeredLayer::dielectric(1.5, 1.0)]);
    for (k, theta) in [0.0, 60.0, 80.0].into_iter().enumerate() {
        let wi = dir(theta, 10.0);
        let it = interface_of(&m, 11 + k as u64);
        let acc = eval_furnace(&it, wi, 1_500_000, 21 + k as u64);
        // Sized so that a 1% loss would stand out at 4 sigma.
        assert_furnace(
            &format!("dielectric alpha 1 at {theta} deg"),
            &acc,
            0.005,
            0.0025,
        );
        // The walk that samples it never loses energy.
        let (r, t) = albedo(&m, wi, 20_000, 31 + k as u64);
        let sum = r.mean()[0] + t.mean()[0];
        assert!((sum - 1.0).abs() < 1e-4, "walk R + T = {sum}");
        // Single scattering alone loses >10% here.
        let (r, t) = albedo(&plain, wi, 20_000, 41 + k as u64);
        assert!(r.mean()[0] + t.mean()[0] < 0.9);
    }
}

#[test]
fn rough_dielectric_white_furnace_from_below() {
    let m = material(&[ms(LayeredLayer::dielectric(1.5, 1.0))]);
    for (k, theta) in [130.0, 170.0].into_iter().enumerate() {
        let it = interface_of(&m, 51 + k as u64);
        let acc = eval_furnace(&it, dir(theta, 10.0), 3_000_000, 61 + k as u64);
        // Light trapped by total internal reflection makes long, noisier walks: 1% here.
        assert_furnace(
            &format!("dielectric from below at {theta} deg"),
            &acc,
            0.01,
            0.0035,
        );
    }
}

#[test]
fn fresnel_one_conductor_white_furnace() {
    let m = material(&[ms(LayeredLayer::conductor([1.0; 3], [1e5; 3], 1.0))]);
    for (k, theta) in [0.0, 70.0].into_iter().enumerate() {
        let it = interface_of(&m, 71 + k as u64);
        let acc = eval_furnace(&it, dir(theta, 10.0), 1_000_000, 81 + k as u64);
        assert_furnace(
            &format!("conductor alpha 1 at {theta} deg"),
            &acc,
            0.005,
            0.0025,
        );
    }
}

#[test]
fn rough_coat_over_white_lambertian_white_furnace() {
    for (k, alpha) in [0.1f32, 0.5, 1.0].into_iter().enumerate() {
        let m = material(&[
            ms(LayeredLayer::dielectric(1.5, alpha)),
            LayeredLayer::diffuse([1.0; 3]),
        ]);
        for (j, theta) in [0.0, 60.0].into_iter().enumerate() {
            // The integral of the stack's eval over cosine-distributed wo.
            let wi = dir(theta, 10.0);
            let mut rng = layered::rng::Sampler::new(91 + k as u64 * 7 + j as u64);
            let mut acc = Acc::default();
            for i in 0..250_000u64 {
                let wo = cosine_hemisphere(rng.next2()).to_array();
                let (f, _) = api::eval(&m, &point(), wi, wo, 1_000_000 * k as u64 + i, 1).unwrap();
                acc.add_scaled(f, std::f64::consts::PI);
            }
            let what = format!("coat alpha {alpha} at {theta} deg");
            let (mean, se) = (acc.mean()[0], acc.se()[0]);
            assert!(se < 0.0035, "{what}: se {se}");
            assert!(
                (mean - 1.0).abs() <= 0.01,
                "{what}: albedo {mean} (se {se})"
            );
        }
    }
}

#[test]
fn reciprocity() {
    // f(a -> b) / eta_b^2 = f(b -> a) / eta_a^2 (eta_x: IOR on the side of x).
    let m = material(&[ms(LayeredLayer::dielectric(1.5, 0.7))]);
    let c = material(&[ms(LayeredLayer::conductor(
        [0.2, 0.92, 1.1],
        [3.91, 2.45, 2.14],
        0.8,
    ))]);
    let cases = [
        (&m, dir(30.0, 0.0), dir(70.0, 140.0), 1.0, 1.0),
        (&m, dir(20.0, 0.0), dir(150.0, 100.0), 1.0, 2.25),
        (&m, dir(125.0, 0.0), dir(160.0, 60.0), 2.25, 2.25),
        (&c, dir(10.0, 0.0), dir(75.0, 200.0), 1.0, 1.0),
    ];
    for (k, (mat, a, b, ea, eb)) in cases.into_iter().enumerate() {
        let (f_ab, s_ab) = eval_mean(mat, a, b, 400_000, 100 + k as u64);
        let (f_ba, s_ba) = eval_mean(mat, b, a, 400_000, 200 + k as u64);
        let x: V3 = f_ab.map(|v| v / eb);
        let y: V3 = f_ba.map(|v| v / ea);
        let se: V3 = std::array::from_fn(|i| (s_ab[i] / eb).hypot(s_ba[i] / ea));
        assert_close(&format!("reciprocity case {k}"), x, y, se, 4.5, 1e-4);
    }
}

#[test]
fn sample_matches_eval_single_interfaces() {
    let d = material(&[ms(LayeredLayer::dielectric(1.5, 0.6))]);
    let wi = dir(40.0, 0.0);
    let q = Proposal::default()
        .cosine_up(0.3)
        .cosine_down(0.3)
        .lobe(0.2, proposal::mirror(wi), 0.6)
        .lobe(0.2, proposal::refracted(wi, 1.5), 0.6);
    sample_matches_eval("ms dielectric", &d, wi, &q, 400_000, 3_000_000);
    let c = material(&[ms(LayeredLayer::conductor(
        [0.2, 0.92, 1.1],
        [3.91, 2.45, 2.14],
        0.9,
    ))]);
    let wi = dir(65.0, 0.0);
    let q = Proposal::default()
        .cosine_up(0.5)
        .lobe(0.5, proposal::mirror(wi), 0.8);
    sample_matches_eval("ms conductor", &c, wi, &q, 400_000, 1_500_000);
}

#[test]
fn sample_matches_eval_in_a_stack() {
    let m = material(&[
        ms(LayeredLayer::dielectric(1.5, 0.5)),
        LayeredLayer::medium(0.3, [1.0; 3], [0.8, 0.6, 0.9], 0.2),
        ms(LayeredLayer::conductor(
            [0.2, 0.92, 1.1],
            [3.91, 2.45, 2.14],
            0.6,
        )),
    ]);
    let wi = dir(30.0, 0.0);
    let q = Proposal::default()
        .cosine_up(0.6)
        .lobe(0.4, proposal::mirror(wi), 0.5);
    sample_matches_eval(
        "ms coat over ms conductor",
        &m,
        wi,
        &q,
        1_200_000,
        1_200_000,
    );
}

#[test]
fn exact_sampler_density_matches_its_histogram_and_integrates_to_one() {
    let m = material(&[ms(LayeredLayer::dielectric(1.5, 0.4))]);
    let it = interface_of(&m, 5);
    let wi = Vec3::from_array(dir(50.0, 0.0));
    // Histogram over 8 x 4 bins of the sphere, against the integral of pdf over each bin.
    let (nt, np) = (8usize, 4usize);
    let n = 400_000u32;
    let mut counts = vec![0u32; nt * np];
    let mut r = layered::rng::Sampler::new(6);
    let bin = |w: Vec3| {
        let t = (((w.z + 1.0) * 0.5 * nt as f32) as usize).min(nt - 1);
        let p = (w.y.atan2(w.x).rem_euclid(std::f32::consts::TAU) / std::f32::consts::TAU
            * np as f32) as usize;
        t * np + p.min(np - 1)
    };
    for _ in 0..n {
        if let Some(s) = it.sample_exact(wi, r.next3()) {
            counts[bin(s.dir)] += 1;
        }
    }
    let mut total = 0.0;
    for k in 0..nt * np {
        let (t, p) = (k / np, k % np);
        let mut acc = 0.0f64;
        let per = 20_000;
        for _ in 0..per {
            let u = r.next2();
            let z = -1.0 + 2.0 * (t as f32 + u[0]) / nt as f32;
            let phi = std::f32::consts::TAU * (p as f32 + u[1]) / np as f32;
            let s = (1.0 - z * z).max(0.0).sqrt();
            let w = Vec3::new(s * phi.cos(), s * phi.sin(), z);
            acc += it.pdf(wi, w) as f64;
        }
        let area = 4.0 * std::f64::consts::PI / (nt * np) as f64;
        let expect = acc / per as f64 * area;
        total += expect;
        let got = counts[k] as f64 / n as f64;
        let se = (expect.max(1e-6) / n as f64).sqrt();
        assert!(
            (got - expect).abs() <= 5.0 * se + 0.01 * expect + 2e-4,
            "bin {k}: histogram {got} vs pdf {expect}"
        );
    }
    assert!(total <= 1.005 && total > 0.95, "pdf integrates to {total}");
}

#[test]
fn estimators_agree_on_a_multiple_scattering_stack() {
    let mut m = material(&[
        ms(LayeredLayer::dielectric(1.5, 0.6)),
        LayeredLayer::medium(0.5, [1.0; 3], [0.9; 3], 0.3),
        ms(LayeredLayer::conductor(
            [0.2, 0.92, 1.1],
            [3.91, 2.45, 2.14],
            0.5,
        )),
    ]);
    for (k, (wi, wo)) in [
        (dir(20.0, 0.0), dir(45.0, 160.0)),
        (dir(70.0, 0.0), dir(60.0, 30.0)),
    ]
    .into_iter()
    .enumerate()
    {
        m.estimator = LayeredEstimator::Unidirectional as u32;
        let (u, su) = eval_mean(&m, wi, wo, 300_000, 300 + k as u64);
        m.estimator = LayeredEstimator::Bidirectional as u32;
        let (b, sb) = eval_mean(&m, wi, wo, 300_000, 400 + k as u64);
        let se: V3 = std::array::from_fn(|i| su[i].hypot(sb[i]));
        assert_close(&format!("uni vs bidir, case {k}"), u, b, se, 4.5, 1e-4);
        m.estimator = LayeredEstimator::RandomWalk as u32;
        let (r, sr) = eval_mean(&m, wi, wo, 300_000, 500 + k as u64);
        let se: V3 = std::array::from_fn(|i| su[i].hypot(sr[i]));
        assert_close(
            &format!("uni vs random walk, case {k}"),
            u,
            r,
            se,
            4.5,
            1e-4,
        );
    }
}

#[test]
fn multiple_scattering_must_be_0_or_1() {
    let mut m = material(&[ms(LayeredLayer::dielectric(1.5, 0.5))]);
    m.layers[0].multiple_scattering = 2;
    let e = layered::validate::validate(&m).unwrap_err();
    assert_eq!(e.status, LayeredStatus::InvalidValue);
    assert_eq!(e.layer, 0);
}
