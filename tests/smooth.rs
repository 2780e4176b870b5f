//! Exact smooth interfaces (alpha = 0), two-sided stacks and the exact reductions.

#![allow(clippy::needless_range_loop)]

mod common;

use common::*;
use layered::api;
use layered::stack::{self, Reduce};
use layered::*;
use std::f64::consts::PI;

fn fresnel(cos_i: f64, eta: f64) -> f64 {
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    let rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    0.5 * (rs * rs + rp * rp)
}

#[test]
fn smooth_coat_over_lambertian_matches_closed_form_exactly_smooth() {
    let (eta, rho) = (1.5f64, 0.8f64);
    let m = material(&[
        LayeredLayer::dielectric(eta as f32, 0.0),
        LayeredLayer::diffuse([rho as f32; 3]),
    ]);
    let n = 200_000;
    let rbar: f64 = (0..n)
        .map(|i| {
            let mu = (i as f64 + 0.5) / n as f64;
            fresnel(mu, 1.0 / eta) * 2.0 * mu / n as f64
        })
        .sum();
    for (wi, wo) in [
        (dir(10.0, 0.0), dir(30.0, 100.0)),
        (dir(70.0, 0.0), dir(45.0, 250.0)),
    ] {
        let want = (1.0 - fresnel(wi[2] as f64, eta)) * (1.0 - fresnel(wo[2] as f64, eta)) * rho
            / (PI * eta * eta * (1.0 - rho * rbar));
        let (f, se) = par_eval(&m, wi, wo, 700_000, 3);
        check(
            &format!("smooth coat over Lambertian {wi:?} -> {wo:?}"),
            f,
            [want; 3],
            se,
            K,
            0.0,
            AGAINST_CLOSED_FORM,
        );
    }
    // The top reflection is a delta lobe: sample reports it, eval and pdf leave it out. Its
    // samples carry the Fresnel reflectance in expectation, however often the sampler picks
    // it (`Interface::sample_entry`: more often than F over a base that gives back less).
    let wi = dir(40.0, 0.0);
    let n = 20_000;
    let (mut deltas, mut energy) = (0, 0.0f64);
    for s in 0..n {
        let x = api::sample(&m, &point(), wi, s).unwrap();
        if x.flags & LAYERED_SAMPLE_DELTA != 0 {
            deltas += 1;
            energy += f64::from(x.weight[0]);
            assert_eq!(x.pdf, 0.0);
            let mirror = [-wi[0], -wi[1], wi[2]];
            assert!(
                (0..3).all(|c| (x.wo[c] - mirror[c]).abs() < 1e-5),
                "delta sample is the mirror direction"
            );
            assert!(x.weight[0] == x.weight[1] && x.weight[1] == x.weight[2]);
        }
    }
    let f = fresnel(wi[2] as f64, eta);
    let q = deltas as f64 / n as f64;
    // Each delta sample weighs f / q: the mean's standard error is f sqrt((1 / q - 1) / n).
    let se = f * ((1.0 / q - 1.0) / n as f64).sqrt();
    let mean = energy / n as f64;
    assert!(
        (mean - f).abs() < 4.0 * se + 1e-4,
        "delta reflectance {mean} vs Fresnel {f} (se {se:.1e}, picked {q})"
    );
    assert!(
        q >= f,
        "the delta lobe picked in {q} of the samples, below F = {f}"
    );
}

#[test]
fn smooth_conductor_under_smooth_coat_samples_the_mirror_chain() {
    let (eta, ceta, ck) = (1.5f64, [0.2f32, 0.92, 1.1], [3.91f32, 2.45, 2.14]);
    let m = material(&[
        LayeredLayer::dielectric(eta as f32, 0.0),
        LayeredLayer::conductor(ceta, ck, 0.0),
    ]);
    let wi = dir(35.0, 60.0);
    let mut acc = Acc::default();
    let s0 = common::stream(6);
    for s in 0..200_000 {
        let x = api::sample(&m, &point(), wi, s0.wrapping_add(s)).unwrap();
        if x.flags == 0 {
            acc.add([0.0; 3]);
            continue;
        }
        assert_ne!(x.flags & LAYERED_SAMPLE_DELTA, 0, "every sample is a delta");
        let mirror = [-wi[0], -wi[1], wi[2]];
        assert!((0..3).all(|c| (x.wo[c] - mirror[c]).abs() < 1e-5));
        acc.add(x.weight);
    }
    // R = F + (1 - F)^2 Rc / (1 - F Rc), Rc the conductor's Fresnel at the refracted angle
    // under IOR 1.5.
    let ci = wi[2] as f64;
    let f = fresnel(ci, eta);
    let ct = (1.0 - (1.0 - ci * ci) / (eta * eta)).sqrt();
    let mut want = [0.0; 3];
    for c in 0..3 {
        let rc = conductor_fresnel(ct, ceta[c] as f64 / eta, ck[c] as f64 / eta);
        want[c] = f + (1.0 - f).powi(2) * rc / (1.0 - f * rc);
    }
    check(
        "mirror chain",
        acc.mean(),
        want,
        acc.se(),
        K,
        1e-4,
        AGAINST_CLOSED_FORM,
    );
    let (fv, _) = api::eval(&m, &point(), wi, dir(20.0, 10.0), 1, 100).unwrap();
    assert_eq!(fv, [0.0; 3], "a fully smooth stack has no non-delta part");
}

fn conductor_fresnel(c: f64, eta: f64, k: f64) -> f64 {
    let s2 = 1.0 - c * c;
    let t0 = eta * eta - k * k - s2;
    let a2b2 = (t0 * t0 + 4.0 * eta * eta * k * k).sqrt();
    let a = (0.5 * (a2b2 + t0)).sqrt();
    let t1 = a2b2 + c * c;
    let t2 = 2.0 * c * a;
    let rs = (t1 - t2) / (t1 + t2);
    let t3 = c * c * a2b2 + s2 * s2;
    let t4 = t2 * s2;
    let rp = rs * (t3 - t4) / (t3 + t4);
    0.5 * (rp + rs)
}

#[test]
fn rough_interfaces_converge_to_smooth() {
    let stacks = |alpha: f32| {
        [
            material(&[
                LayeredLayer::dielectric(1.5, alpha),
                LayeredLayer::diffuse([0.7; 3]),
            ]),
            material(&[
                LayeredLayer::dielectric(1.5, alpha),
                LayeredLayer::medium(0.5, [1.0, 0.5, 2.0], [0.9; 3], 0.3),
                LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.2),
            ]),
            material(&[
                LayeredLayer::dielectric(1.4, 0.2),
                LayeredLayer::medium(0.3, [1.0; 3], [0.8; 3], 0.0),
                LayeredLayer::dielectric(1.7, alpha),
                LayeredLayer::medium(0.3, [2.0; 3], [0.9; 3], 0.5),
                LayeredLayer::diffuse([0.6; 3]),
            ]),
        ]
    };
    let (wi, wo) = (dir(30.0, 0.0), dir(50.0, 140.0));
    for (k, (rough, smooth)) in stacks(0.002).iter().zip(stacks(0.0).iter()).enumerate() {
        let (fr, er) = eval_mean(rough, wi, wo, 100_000, 70 + k as u64);
        let (fs, es) = eval_mean(smooth, wi, wo, 100_000, 80 + k as u64);
        let se: V3 = std::array::from_fn(|c| (er[c] * er[c] + es[c] * es[c]).sqrt());
        // alpha 0.002 differs from 0 by a little Smith masking; allow 1%.
        assert_close(
            &format!("stack {k}: alpha 0.002 vs 0"),
            fr,
            fs,
            se,
            4.0,
            0.01 * fs[0].max(fs[1]).max(fs[2]),
        );
        assert!(fs[0] > 0.0);
    }
}

#[test]
fn sample_matches_eval_with_a_smooth_middle_interface() {
    let m = material(&[
        LayeredLayer::dielectric(1.4, 0.2),
        LayeredLayer::medium(0.3, [1.0; 3], [0.8; 3], 0.0),
        LayeredLayer::dielectric(1.7, 0.0),
        LayeredLayer::medium(0.3, [2.0, 1.0, 0.5], [0.9; 3], 0.5),
        LayeredLayer::diffuse([0.6; 3]),
    ]);
    let wi = dir(40.0, 30.0);
    let q = Proposal::default()
        .cosine_up(0.7)
        .lobe(0.3, proposal::mirror(wi), 0.4);
    sample_matches_eval("smooth middle", &m, wi, &q, 1_500_000, 1_500_000);
    let top = material(&[
        LayeredLayer::dielectric(1.5, 0.0),
        LayeredLayer::medium(0.5, [1.0; 3], [0.9; 3], 0.2),
        LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.1),
    ]);
    let wi = dir(25.0, 300.0);
    let q = Proposal::default()
        .cosine_up(0.4)
        .lobe(0.6, proposal::mirror(wi), 0.3);
    sample_matches_eval("smooth top", &top, wi, &q, 800_000, 1_000_000);
}

#[test]
fn smooth_slab_conserves_energy_reflect_plus_transmit() {
    let m = material(&[
        LayeredLayer::dielectric(1.5, 0.0),
        LayeredLayer::medium(1.0, [1.0; 3], [1.0; 3], 0.3),
        LayeredLayer::dielectric(1.0, 0.0),
    ]);
    for theta in [0.0, 50.0, 80.0] {
        let (total, se) = total_albedo(&m, dir(theta, 0.0), 40_000, 5);
        // Every weight is 1: any lost or doubled path shows.
        check(
            &format!("smooth slab R + T at {theta}"),
            total,
            [1.0; 3],
            se,
            K,
            1e-4,
            AGAINST_CLOSED_FORM,
        );
    }
}

#[test]
fn two_sided_flag_mirrors_opaque_stacks() {
    let mut m = coated_conductor();
    let (wi, wo) = (dir(30.0, 20.0), dir(60.0, 200.0));
    let flip = |w: [f32; 3]| [w[0], w[1], -w[2]];
    let (fb, _) = api::eval(&m, &point(), flip(wi), flip(wo), 9, 10).unwrap();
    assert_eq!(fb, [0.0; 3], "one-sided by default: black from below");
    assert_eq!(api::sample(&m, &point(), flip(wi), 9).unwrap().flags, 0);
    m.flags = LAYERED_FLAG_TWO_SIDED;
    let (ft, _) = api::eval(&m, &point(), wi, wo, 9, 10).unwrap();
    let (fb, _) = api::eval(&m, &point(), flip(wi), flip(wo), 9, 10).unwrap();
    assert_eq!(ft, fb);
    assert!(ft[0] > 0.0);
    let s = api::sample(&m, &point(), flip(wi), 4).unwrap();
    let t = api::sample(&m, &point(), wi, 4).unwrap();
    assert_eq!(s.wo, flip(t.wo));
    assert_eq!((s.weight, s.pdf, s.flags), (t.weight, t.pdf, t.flags));
    assert_eq!(
        api::pdf(&m, &point(), flip(wi), flip(wo), 0).unwrap(),
        api::pdf(&m, &point(), wi, wo, 0).unwrap()
    );
    let (mixed, _) = api::eval(&m, &point(), flip(wi), wo, 9, 10).unwrap();
    assert_eq!(mixed, [0.0; 3], "an opaque stack never transmits");
}

/// eval through the unreduced stack (null interfaces kept, empty media kept, no closed form).
fn eval_unreduced(m: &LayeredMaterial, wi: [f32; 3], wo: [f32; 3], n: u32, seed: u64) -> (V3, V3) {
    let s = stack::resolve_with(m, &point(), Reduce::Nothing, &mut |_| {}).unwrap();
    let mut rng = layered::rng::Sampler::new(common::stream(seed));
    let norm = |w: [f32; 3]| glam::Vec3::from_array(w).normalize();
    let (f, e, _, _) = layered::estimator::eval(&s, norm(wi), norm(wo), n, &mut rng);
    (
        f.to_array().map(|x| x as f64),
        e.to_array().map(|x| x as f64),
    )
}

#[test]
fn reductions_are_exact() {
    let cases = [
        (
            "nulls and an index-matched dielectric",
            material(&[
                LayeredLayer::null(),
                LayeredLayer::dielectric(1.5, 0.2),
                LayeredLayer::medium(0.3, [1.0; 3], [0.8; 3], 0.2),
                LayeredLayer::null(),
                LayeredLayer::medium(0.3, [0.5, 1.0, 2.0], [0.9; 3], -0.3),
                LayeredLayer::dielectric(1.5, 0.3),
                LayeredLayer::diffuse([0.8; 3]),
            ]),
        ),
        (
            "empty media and layers below the base",
            material(&[
                LayeredLayer::dielectric(1.5, 0.1),
                LayeredLayer::medium(0.0, [5.0; 3], [0.5; 3], 0.0),
                LayeredLayer::medium(2.0, [0.0; 3], [0.5; 3], 0.0),
                LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.2),
                LayeredLayer::medium(1.0, [1.0; 3], [0.5; 3], 0.0),
                LayeredLayer::diffuse([0.3; 3]),
            ]),
        ),
        (
            "single interface",
            material(&[LayeredLayer::dielectric(1.5, 0.3), LayeredLayer::null()]),
        ),
    ];
    let (wi, wo) = (dir(35.0, 0.0), dir(55.0, 160.0));
    for (name, m) in &cases {
        let reduced = par_eval(m, wi, wo, 300_000, 90);
        let unreduced = eval_unreduced(m, wi, wo, 300_000, 91);
        check_pair(name, reduced, unreduced, K, AGAINST_ESTIMATOR);
        assert!(reduced.0[0] > 0.0);
    }
    // The reduced stacks really are smaller.
    let s = stack::resolve(&cases[0].1, &point()).unwrap();
    let u = stack::resolve_with(&cases[0].1, &point(), Reduce::Nothing, &mut |_| {}).unwrap();
    assert_eq!((s.n(), u.n()), (2, 5));
    let s = stack::resolve(&cases[1].1, &point()).unwrap();
    assert_eq!((s.n(), s.slabs.len()), (2, 0));
}
