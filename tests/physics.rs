//! Physics checks that need no reference: energy conservation, reciprocity, sample against
//! eval, PDF normalisation, two descriptions of one stack. Fixed seeds; tolerances are
//! multiples of the estimated standard error, so a failure means bias, not bad luck.

#![allow(clippy::needless_range_loop)]

mod common;

use common::*;
use layered::api;
use layered::*;
use std::f64::consts::PI;

/// White furnaces: nothing absorbs, interfaces are exactly smooth (a rough GGX interface
/// loses the energy of its multiple microfacet bounces), so all light comes back: the
/// sampled albedo is exactly 1 and, with the delta lobes taken out in closed form, so is the
/// integral of eval. Chromatic sigma_t (0.3, 1, 3) exercises the weights of the chromatic
/// free flight, which a grey medium leaves at 1.
fn white_stack(sigma_t: [f32; 3]) -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.5, 0.0),
        LayeredLayer::medium(0.5, sigma_t, [1.0; 3], 0.5),
        LayeredLayer::diffuse([1.0; 3]),
    ])
}

fn white_slab(sigma_t: [f32; 3]) -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.5, 0.0),
        LayeredLayer::medium(0.5, sigma_t, [1.0; 3], 0.5),
        LayeredLayer::dielectric(1.0, 0.0),
    ])
}

const CHROMATIC: [f32; 3] = [0.3, 1.0, 3.0];

#[test]
fn white_furnace_sampled_grey_and_chromatic() {
    // Grey: every weight is exactly 1, so few samples suffice; chromatic weights vary (a
    // per-sample relative deviation of about 1.3), hence 1.6M samples for 0.5%.
    for (name, m, n, angles) in [
        (
            "coated diffuse",
            coated_diffuse(0.0, 1.0),
            20_000,
            &[0.0, 45.0, 80.0][..],
        ),
        (
            "grey medium",
            white_stack([1.0; 3]),
            20_000,
            &[0.0, 45.0, 80.0],
        ),
        (
            "chromatic medium",
            white_stack(CHROMATIC),
            1_600_000,
            &[0.0, 70.0],
        ),
        (
            "chromatic slab (R + T)",
            white_slab(CHROMATIC),
            1_600_000,
            &[30.0],
        ),
    ] {
        for &theta in angles {
            let (r, se) = total_albedo(&m, dir(theta, 30.0), n, 1);
            check(
                &format!("white furnace, {name}, sampled, {theta} deg"),
                r,
                [1.0; 3],
                se,
                K,
                1e-4,
                AGAINST_CLOSED_FORM,
            );
        }
    }
}

/// Delta part of the albedo of `white_slab`: light that crosses the medium unscattered,
/// reflected by the faces any number of times (both faces see the same Fresnel term).
fn slab_delta(theta: f64, tau: f64) -> f64 {
    let ci = theta.to_radians().cos();
    let f = closed::fresnel_d(ci, 1.5);
    let ct = (1.0 - (1.0 - ci * ci) / 2.25).sqrt();
    let t = (-tau / ct).exp();
    let r = f + (1.0 - f).powi(2) * f * t * t / (1.0 - f * f * t * t);
    let tr = (1.0 - f).powi(2) * t / (1.0 - f * f * t * t);
    r + tr
}

#[test]
fn white_furnace_eval_grey_and_chromatic() {
    let up = Proposal::default().cosine_up(1.0);
    const N: u64 = 1_100_000;
    // Only the top's mirror reflection is a delta lobe: the rest integrates to 1 - F.
    // The chromatic medium's eval is about 3.5x noisier per path (variance) than the grey one.
    for (name, m, theta, n) in [
        ("grey medium", white_stack([1.0; 3]), 10.0, N),
        ("chromatic medium", white_stack(CHROMATIC), 20.0, 4 * N),
    ] {
        let wi = dir(theta, 30.0);
        let fr = closed::fresnel_d(wi[2] as f64, 1.5);
        let (e, se) = eval_albedo(&m, wi, &up, n, 2);
        check(
            &format!("white furnace, {name}, eval, {theta} deg"),
            e,
            [1.0 - fr; 3],
            se,
            K,
            0.0,
            AGAINST_CLOSED_FORM,
        );
    }
}

/// Eval's white furnace on a chromatic smooth slab: light whose last scattering is followed by
/// delta reflections inside the gap (a medium vertex, a mirror reflection off the other face,
/// then the exit through a smooth face) reaches the exit only through the chain's mirror
/// echoes (`unidirectional::echo`); without them eval lost 8-12% of the non-delta albedo.
#[test]
fn white_furnace_eval_smooth_slab() {
    let both = Proposal::default().cosine_up(0.5).cosine_down(0.5);
    for theta in [10.0, 60.0] {
        let want = CHROMATIC.map(|s| 1.0 - slab_delta(theta, 0.5 * s as f64));
        let (e, se) = eval_albedo(
            &white_slab(CHROMATIC),
            dir(theta, 30.0),
            &both,
            16_000_000,
            3,
        );
        check(
            &format!("white furnace, chromatic slab, eval, {theta} deg"),
            e,
            want,
            se,
            K,
            0.0,
            AGAINST_CLOSED_FORM,
        );
    }
}

#[test]
fn dense_white_medium_loses_no_energy_to_a_depth_cap() {
    // Optical depth 20 at albedo 1: paths need hundreds of bounces. A depth cap would lose
    // energy; Russian roulette must not.
    let m = material(&[
        LayeredLayer::dielectric(1.5, 0.0),
        LayeredLayer::medium(1.0, [20.0; 3], [1.0; 3], 0.0),
        LayeredLayer::diffuse([1.0; 3]),
    ]);
    let (r, se) = total_albedo(&m, dir(30.0, 0.0), 20_000, 3);
    // Every weight is 1 (nothing absorbs, Russian roulette never fires at throughput 1):
    // the standard error is 0 and any lost path shows.
    check(
        "dense slab albedo",
        r,
        [1.0; 3],
        se,
        K,
        1e-4,
        AGAINST_CLOSED_FORM,
    );
    let (_, stats) = api::eval(&m, &point(), dir(30.0, 0.0), dir(50.0, 120.0), 4, 2000).unwrap();
    assert_eq!(stats.cap_hits, 0);
    assert!(
        stats.vertices > 2000 * 20,
        "paths are long: {} vertices",
        stats.vertices
    );
}

#[test]
fn sample_matches_eval_coated_diffuse() {
    let wi = dir(40.0, 10.0);
    let q = Proposal::default()
        .cosine_up(0.6)
        .lobe(0.4, proposal::mirror(wi), 0.4);
    sample_matches_eval(
        "coated diffuse",
        &coated_diffuse(0.2, 0.8),
        wi,
        &q,
        500_000,
        500_000,
    );
}

#[test]
fn sample_matches_eval_coated_conductor() {
    let wi = dir(30.0, 200.0);
    let q = Proposal::default()
        .cosine_up(0.3)
        .lobe(0.7, proposal::mirror(wi), 0.3);
    sample_matches_eval(
        "coated conductor",
        &coated_conductor(),
        wi,
        &q,
        400_000,
        600_000,
    );
}

#[test]
fn sample_matches_eval_three_interfaces() {
    let wi = dir(55.0, 80.0);
    let q = Proposal::default()
        .cosine_up(0.7)
        .lobe(0.3, proposal::mirror(wi), 0.4);
    sample_matches_eval(
        "three interfaces",
        &three_interfaces(),
        wi,
        &q,
        1_600_000,
        800_000,
    );
}

#[test]
fn sample_matches_eval_transmissive_slab_both_sides() {
    let wi = dir(35.0, 0.0);
    let q = Proposal::default()
        .cosine_up(0.3)
        .cosine_down(0.3)
        .lobe(0.1, proposal::mirror(wi), 0.4)
        .lobe(0.2, proposal::refracted(wi, 1.5), 0.15)
        .lobe(0.1, proposal::refracted(wi, 1.5), 0.05);
    sample_matches_eval(
        "slab from above",
        &transmissive_slab(),
        wi,
        &q,
        400_000,
        1_600_000,
    );
    let wi = [0.3, -0.2, -0.9];
    let q = Proposal::default()
        .cosine_up(0.3)
        .cosine_down(0.3)
        .lobe(0.1, proposal::mirror(wi), 0.4)
        .lobe(0.2, proposal::refracted(wi, 1.0 / 1.5), 0.2)
        .lobe(0.1, proposal::refracted(wi, 1.0 / 1.5), 0.07);
    sample_matches_eval(
        "slab from below",
        &transmissive_slab(),
        wi,
        &q,
        400_000,
        2_400_000,
    );
}

/// Integral of layered_pdf over the sphere by the midpoint rule on an `nt` x `np` grid in
/// (theta, phi): deterministic, so no seed to depend on (a jittered grid in (cos theta, phi)
/// of the same size scattered by 5e-3 for a narrow lobe at grazing incidence; the midpoint
/// rule in theta also resolves lobes at the pole).
fn pdf_integral(m: &LayeredMaterial, wi: [f32; 3], nt: usize, np: usize) -> f64 {
    use rayon::prelude::*;
    let sum: f64 = (0..nt)
        .into_par_iter()
        .map(|i| {
            let theta = PI * (i as f64 + 0.5) / nt as f64;
            let (st, ct) = theta.sin_cos();
            st * (0..np)
                .map(|j| {
                    let phi = 2.0 * PI * (j as f64 + 0.5) / np as f64;
                    let wo = [(st * phi.cos()) as f32, (st * phi.sin()) as f32, ct as f32];
                    api::pdf(m, &point(), wi, wo, 0).unwrap() as f64
                })
                .sum::<f64>()
        })
        .collect::<Vec<_>>()
        .iter()
        .sum();
    sum * 2.0 * PI * PI / (nt * np) as f64
}

#[test]
fn pdf_integrates_to_one() {
    // The mixture is normalised exactly; the integrals measured on this grid deviate by at
    // most 1.7e-4 (at 80 deg, lobes cut by the horizon), so 5e-4 sees a 0.05% error (it
    // allowed 5% before).
    let cases = [
        ("coated diffuse", coated_diffuse(0.1, 0.8)),
        ("smooth coated diffuse", coated_diffuse(0.02, 0.8)),
        ("coated conductor", coated_conductor()),
        ("three interfaces", three_interfaces()),
        ("slab", transmissive_slab()),
    ];
    for (name, m) in &cases {
        for theta in [0.0, 50.0, 80.0] {
            let i = pdf_integral(m, dir(theta, 15.0), 1000, 2000);
            assert!(
                (i - 1.0).abs() < 5e-4,
                "{name} at {theta} deg: pdf integrates to {i}"
            );
        }
    }
}

#[test]
fn pdf_positive_where_f_positive() {
    let mut rng = layered::rng::Sampler::new(5);
    for m in [
        coated_diffuse(0.1, 0.8),
        coated_conductor(),
        three_interfaces(),
        transmissive_slab(),
    ] {
        for k in 0..3000 {
            let a = rng.next3();
            let b = rng.next3();
            let wi = [a[0] - 0.5, a[1] - 0.5, a[2] * 1.2 - 0.2];
            let wo = [b[0] - 0.5, b[1] - 0.5, b[2] * 1.2 - 0.2];
            let (f, _) = api::eval(&m, &point(), wi, wo, k, 4).unwrap();
            let p = api::pdf(&m, &point(), wi, wo, k).unwrap();
            assert!(p.is_finite() && p >= 0.0);
            if f.iter().any(|&x| x > 0.0) {
                assert!(p > 0.0, "pdf 0 where f = {f:?} (wi {wi:?}, wo {wo:?})");
            }
        }
    }
}

/// Reciprocity sees only a bias that differs between f(a, b) and f(b, a) (not one that
/// scales both), at 1% of f. The light path is traced from each side explicitly (eval traces
/// from the more grazing one by this very reciprocity).
#[test]
fn reflection_is_reciprocal() {
    let pairs = [
        (dir(20.0, 0.0), dir(60.0, 140.0)),
        (dir(70.0, 30.0), dir(10.0, 250.0)),
    ];
    for (name, m, n) in [
        ("coated diffuse", coated_diffuse(0.15, 0.8), 200_000),
        ("coated conductor", coated_conductor(), 600_000),
        ("three interfaces", three_interfaces(), 500_000),
    ] {
        for (k, (a, b)) in pairs.iter().enumerate() {
            // Eval is noisier with wo the more grazing direction: three times the paths.
            let (na, nb) = if a[2] < b[2] { (n, 3 * n) } else { (3 * n, n) };
            let ab = par_light_path(&m, *a, *b, na, 10 + k as u64);
            let ba = par_light_path(&m, *b, *a, nb, 20 + k as u64);
            check_pair(
                &format!("reciprocity, {name}, pair {k}"),
                ab,
                ba,
                K,
                AGAINST_ESTIMATOR,
            );
        }
    }
}

#[test]
fn transmission_obeys_its_reciprocity_rule() {
    // f(wi -> wo) / eta(wo)^2 = f(wo -> wi) / eta(wi)^2, exterior 1 above and 1.5 below.
    let m = transmissive_slab();
    let a = dir(30.0, 10.0);
    let b = [0.2, -0.3, -0.85];
    let (f1, e1) = par_light_path(&m, a, b, 900_000, 30);
    let ba = par_light_path(&m, b, a, 900_000, 31);
    assert!(f1[0] > 0.0 && ba.0[0] > 0.0);
    let scaled = (f1.map(|x| x / 2.25), e1.map(|x| x / 2.25));
    check_pair("BTDF reciprocity", scaled, ba, K, AGAINST_ESTIMATOR);
}

#[test]
fn deep_stack_agrees_with_itself_written_with_null_interfaces() {
    // Eight interfaces with media; the second version splits every medium in two halves with
    // a null interface between them (different slabs, same physics).
    let mut a = Vec::new();
    let mut b = Vec::new();
    for i in 0..7 {
        let ior = if i % 2 == 0 { 1.6 } else { 1.4 };
        let d = LayeredLayer::dielectric(ior, 0.15 + 0.02 * i as f32);
        let med = |t: f32| LayeredLayer::medium(t, [0.4, 0.5, 0.6], [0.9, 0.8, 0.7], 0.2);
        a.extend([d, med(0.4)]);
        b.extend([d, med(0.2), LayeredLayer::null(), med(0.2)]);
    }
    a.push(LayeredLayer::diffuse([0.9, 0.7, 0.5]));
    b.push(LayeredLayer::diffuse([0.9, 0.7, 0.5]));
    let (ma, mb) = (material(&a), material(&b));
    assert!(mb.num_layers > 20);
    let (wi, wo) = (dir(25.0, 0.0), dir(45.0, 170.0));
    let fa = par_eval(&ma, wi, wo, 300_000, 40);
    let fb = par_eval(&mb, wi, wo, 300_000, 41);
    check_pair("deep stack vs null-split", fa, fb, K, AGAINST_ESTIMATOR);
    // The deepest layer matters: a black base changes the result (no silently ignored layers).
    let mut dark = a.clone();
    *dark.last_mut().unwrap() = LayeredLayer::diffuse([0.0; 3]);
    let (fd, _) = par_eval(&material(&dark), wi, wo, 60_000, 42);
    assert!(
        fa.0[0] > fd[0] + 10.0 * fa.1[0],
        "base albedo must change f: {} vs {}",
        fa.0[0],
        fd[0]
    );
    // Two estimators on the deep stack: sample() albedo vs the integral of eval.
    let r = total_albedo(&ma, wi, 1_800_000, 43);
    let e = eval_albedo(&ma, wi, &Proposal::default().cosine_up(1.0), 800_000, 44);
    check_pair(
        "deep stack albedo: sample vs eval",
        r,
        e,
        K,
        AGAINST_ESTIMATOR,
    );
}

/// The chromatic test material: sigma_t per channel or grey.
fn chromatic_layers(s: [f32; 3]) -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::medium(1.0, s, [0.95; 3], 0.3),
        LayeredLayer::diffuse([0.9; 3]),
    ])
}

#[test]
fn chromatic_sigma_t_is_unbiased() {
    // RGB sigma_t = (0.3, 1, 3) must give, per channel, what grey media give.
    let rgb = chromatic_layers(CHROMATIC);
    let (wi, wo) = (dir(30.0, 0.0), dir(50.0, 150.0));
    let f = par_eval(&rgb, wi, wo, 800_000, 50);
    let r = total_albedo(&rgb, wi, 1_500_000, 51);
    let (mut fg, mut rg) = (([0.0; 3], [0.0; 3]), ([0.0; 3], [0.0; 3]));
    for (c, s) in CHROMATIC.into_iter().enumerate() {
        let grey = chromatic_layers([s; 3]);
        let e = par_eval(&grey, wi, wo, 400_000, 52 + c as u64);
        let a = total_albedo(&grey, wi, 750_000, 60 + c as u64);
        (fg.0[c], fg.1[c], rg.0[c], rg.1[c]) = (e.0[c], e.1[c], a.0[c], a.1[c]);
    }
    check_pair(
        "chromatic eval vs grey, per channel",
        f,
        fg,
        K,
        AGAINST_ESTIMATOR,
    );
    check_pair(
        "chromatic albedo vs grey, per channel",
        r,
        rg,
        K,
        AGAINST_ESTIMATOR,
    );
    // Variance budget: per path, each channel of the chromatic medium may be at most 10x as
    // noisy (variance) as the grey medium of that channel's sigma_t. Measured: eval 1.9-3.5x,
    // sample 3.3-7.2x (the mixture density over channels costs variance where the channels'
    // free paths differ, and the weighted walk's longer paths compound it; the grey
    // reference samples exactly, without the mixture); a free flight that ignored the
    // throughput or sampled one fixed channel would be far above.
    const BUDGET: f64 = 10.0;
    for (what, rgb, n_rgb, grey, n_grey) in [
        ("eval", f.1, 800_000.0, fg.1, 400_000.0),
        ("sample", r.1, 1_500_000.0, rg.1, 750_000.0),
    ] {
        for c in 0..3 {
            let ratio = (rgb[c].powi(2) * n_rgb) / (grey[c].powi(2) * n_grey);
            report(
                &format!("chromatic {what} variance ratio, channel {c}"),
                ratio,
                0.0,
            );
            assert!(
                ratio <= BUDGET,
                "chromatic {what}, channel {c}: variance per path {ratio:.2}x the grey medium's \
                 (budget {BUDGET}x)"
            );
        }
    }
}
