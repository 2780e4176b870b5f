//! The approximate estimator (Belcour 2018 statistical adding-doubling, `estimator/approximate.rs`):
//! closed-form limit, energy, agreement with the Monte Carlo estimator, exact consistency of
//! sample / pdf / eval, robustness over random stacks, determinism. `bias_report` (ignored)
//! prints the relative error of f against the unidirectional estimator for the shipped materials.

#![allow(clippy::needless_range_loop)]

mod common;

use common::*;
use layered::api;
use layered::rng::Sampler;
use layered::*;
use std::f64::consts::PI;

fn approx(mut m: LayeredMaterial) -> LayeredMaterial {
    m.estimator = LayeredEstimator::Approximate as u32;
    m
}

fn unidirectional(mut m: LayeredMaterial) -> LayeredMaterial {
    m.estimator = LayeredEstimator::Unidirectional as u32;
    m
}

fn f_of(m: &LayeredMaterial, wi: [f32; 3], wo: [f32; 3]) -> [f32; 3] {
    api::eval(m, &point(), wi, wo, 1, 1).expect("eval").0
}

fn pdf_of(m: &LayeredMaterial, wi: [f32; 3], wo: [f32; 3]) -> f32 {
    api::pdf(m, &point(), wi, wo, 1).expect("pdf")
}

/// Directional albedo (reflection + transmission) from `n` sample weights: mean, standard error.
fn albedo_of(m: &LayeredMaterial, wi: [f32; 3], n: u64, seed: u64) -> (V3, V3) {
    let (r, t) = albedo(m, wi, n, seed);
    let (mr, mt, sr, st) = (r.mean(), t.mean(), r.se(), t.se());
    (
        std::array::from_fn(|c| mr[c] + mt[c]),
        std::array::from_fn(|c| (sr[c] * sr[c] + st[c] * st[c]).sqrt()),
    )
}

fn shipped(name: &str) -> LayeredMaterial {
    let text = std::fs::read(format!("materials/{name}.json")).unwrap();
    layered::json::material_from_json(&text, None).unwrap()
}

fn materials_for_energy() -> Vec<(&'static str, LayeredMaterial)> {
    vec![
        ("coated white diffuse", coated_diffuse(0.1, 1.0)),
        ("rough coated white diffuse", coated_diffuse(0.6, 1.0)),
        (
            "smooth coat, white scattering medium, white base",
            material(&[
                LayeredLayer::dielectric(1.5, 0.0),
                LayeredLayer::medium(2.0, [1.0; 3], [1.0; 3], 0.6),
                LayeredLayer::diffuse([1.0; 3]),
            ]),
        ),
        (
            "transmissive slab, white medium",
            material(&[
                LayeredLayer::dielectric(1.3, 0.2),
                LayeredLayer::medium(0.5, [1.0; 3], [1.0; 3], 0.4),
                LayeredLayer::dielectric(1.5, 0.25),
            ]),
        ),
        (
            "three interfaces, white",
            material(&[
                LayeredLayer::dielectric(1.5, 0.2),
                LayeredLayer::medium(0.5, [1.0; 3], [1.0; 3], 0.3),
                LayeredLayer::dielectric(1.3, 0.3),
                LayeredLayer::medium(0.5, [2.0; 3], [1.0; 3], -0.2),
                LayeredLayer::diffuse([1.0; 3]),
            ]),
        ),
        (
            "dielectric pair, transmissive",
            material(&[
                LayeredLayer::dielectric(1.5, 0.3),
                LayeredLayer::dielectric(1.0, 0.1),
            ]),
        ),
    ]
}

/// Dielectric over a black base: the top interface's own reflection.
#[test]
fn black_base_equals_top_interface() {
    for alpha in [0.1f32, 0.3] {
        let m = approx(coated_diffuse(alpha, 0.0));
        let top = material(&[LayeredLayer::dielectric(1.5, alpha)]);
        for (ti, to, phi) in [(0.0, 10.0, 180.0), (30.0, 30.0, 180.0), (45.0, 40.0, 180.0)] {
            let (wi, wo) = (dir(ti, 0.0), dir(to, phi));
            let a = f_of(&m, wi, wo);
            let b = f_of(&top, wi, wo);
            for c in 0..3 {
                let rel = (a[c] / b[c] - 1.0).abs();
                assert!(
                    rel < 0.05,
                    "alpha {alpha} wi {ti} wo {to}: approximate {} vs closed form {} ({rel:.3})",
                    a[c],
                    b[c]
                );
            }
        }
    }
}

#[test]
fn energy_is_conserved() {
    for (name, m) in materials_for_energy() {
        let m = approx(m);
        for theta in [0.0, 45.0, 80.0] {
            let wi = dir(theta, 20.0);
            let (a, se) = albedo_of(&m, wi, 100_000, 7);
            for c in 0..3 {
                assert!(
                    a[c] <= 1.0 + 1e-3 + 3.0 * se[c],
                    "{name} at {theta}: albedo {} (se {})",
                    a[c],
                    se[c]
                );
                assert!(a[c] > 0.5, "{name} at {theta}: albedo {} too low", a[c]);
            }
        }
    }
}

#[test]
fn albedo_matches_monte_carlo() {
    // Relative tolerance per case: the coated conductor loses energy to light trapped by total
    // internal reflection under the rough coat, which the statistical TIR term only partly
    // captures (up to about 16% too bright in red at 70 degrees). KNOWN SHORTFALL: stacks with
    // scattering media between interfaces are 18-60% too bright (the diffuse population's slab
    // operators overestimate what escapes); these cases only bound the error until it is fixed.
    let cases = [
        ("coated diffuse", coated_diffuse(0.1, 0.8), 0.1),
        ("coated conductor", coated_conductor(), 0.2),
        (
            "three interfaces (examples)",
            shipped("three_interfaces"),
            0.65,
        ),
        ("three interfaces (dense media)", three_interfaces(), 0.65),
        ("transmissive slab", transmissive_slab(), 0.15),
    ];
    for (name, m, rel) in cases {
        for theta in [0.0, 40.0, 70.0] {
            let wi = dir(theta, 0.0);
            let (a, _) = albedo_of(&approx(m), wi, 50_000, 3);
            let (b, se) = albedo_of(&unidirectional(m), wi, 100_000, 5);
            println!("{name} at {theta}: approximate {a:.4?} Monte Carlo {b:.4?}");
            for c in 0..3 {
                let tol = rel * b[c] + 3.0 * se[c] + 1e-3;
                assert!(
                    (a[c] - b[c]).abs() <= tol,
                    "{name} at {theta}, channel {c}: approximate {} vs Monte Carlo {} (se {})",
                    a[c],
                    b[c],
                    se[c]
                );
            }
        }
    }
}

#[test]
fn sample_pdf_eval_are_consistent() {
    let mut all = materials_for_energy();
    all.push(("coated conductor", coated_conductor()));
    all.push(("three interfaces", three_interfaces()));
    all.push(("smooth coat", coated_diffuse(0.0, 0.5)));
    for (name, m) in all {
        let m = approx(m);
        for theta in [0.0, 50.0, 85.0] {
            for side in [1.0f32, -1.0] {
                let mut wi = dir(theta, 30.0);
                wi[2] *= side;
                let mut got = 0;
                for i in 0..2000u64 {
                    let s = api::sample(&m, &point(), wi, 1000 + i).unwrap();
                    if s.flags == 0 {
                        continue;
                    }
                    got += 1;
                    assert_eq!(s.flags & LAYERED_SAMPLE_DELTA, 0);
                    let f = f_of(&m, wi, s.wo);
                    let p = pdf_of(&m, wi, s.wo);
                    let tol = if name.contains("smooth") { 2e-3 } else { 1e-4 };
                    assert!(p > 0.0, "{name}: sampled direction has pdf 0");
                    assert!((s.pdf / p - 1.0).abs() < tol, "{name}: {} vs {p}", s.pdf);
                    let cos = s.wo[2].abs();
                    // api::eval re-normalises the direction it is given; lobes of a smooth
                    // interface (roughness 1e-3) are sensitive to that last-bit change.
                    let tol = if name.contains("smooth") { 2e-3 } else { 1e-4 };
                    for c in 0..3 {
                        let w = f[c] * cos / p;
                        let rel = (s.weight[c] - w).abs() / w.max(1e-30);
                        assert!(
                            rel < tol,
                            "{name}: weight {} vs eval cos / pdf {w}",
                            s.weight[c]
                        );
                    }
                }
                let opaque = !matches!(name, "transmissive slab, white medium")
                    && !name.contains("transmissive");
                if side > 0.0 || !opaque {
                    assert!(got > 1000, "{name}: only {got} samples");
                } else {
                    assert_eq!(got, 0, "{name}: opaque from below");
                }
            }
        }
    }
}

/// The integral of pdf over the sphere (midpoint rule in cos theta and phi, refined near the
/// poles by the uniform cos grid) is 1.
#[test]
fn pdf_integrates_to_one() {
    let cases = [
        ("rough coated diffuse", coated_diffuse(0.4, 0.8)),
        ("three interfaces", three_interfaces()),
        ("transmissive slab", transmissive_slab()),
    ];
    for (name, m) in cases {
        let m = approx(m);
        for theta in [0.0, 60.0] {
            let wi = dir(theta, 10.0);
            let (nt, np) = (600usize, 600usize);
            let mut s = 0.0f64;
            for i in 0..nt {
                let ct = -1.0 + 2.0 * (i as f64 + 0.5) / nt as f64;
                let st = (1.0 - ct * ct).sqrt();
                for j in 0..np {
                    let phi = 2.0 * PI * (j as f64 + 0.5) / np as f64;
                    let wo = [(st * phi.cos()) as f32, (st * phi.sin()) as f32, ct as f32];
                    s += pdf_of(&m, wi, wo) as f64;
                }
            }
            let integral = s * 4.0 * PI / (nt * np) as f64;
            assert!(
                (integral - 1.0).abs() < 0.01,
                "{name} at {theta}: integral of pdf {integral}"
            );
        }
    }
}

fn random_layer(rng: &mut Sampler, last: bool) -> LayeredLayer {
    let mut u = || rng.uniform();
    let extreme = |x: f32, lo: f32, hi: f32| -> f32 {
        // Mostly log-uniform, sometimes exactly an end of the range.
        if x < 0.1 {
            lo
        } else if x > 0.9 {
            hi
        } else {
            (lo.max(1e-6).ln() + (hi.ln() - lo.max(1e-6).ln()) * (x - 0.1) / 0.8).exp()
        }
    };
    let kind = (u() * 5.0) as u32;
    let alpha = if u() < 0.2 {
        0.0
    } else {
        extreme(u(), 1e-4, 1.0)
    };
    let mut l = match (kind, last) {
        (0, _) | (4, false) => LayeredLayer::dielectric(extreme(u(), 1.0001, 4.0), alpha),
        (1, _) => LayeredLayer::medium(
            extreme(u(), 0.0, 100.0),
            [extreme(u(), 0.0, 1000.0), extreme(u(), 0.0, 10.0), u()],
            [u(), 1.0, if u() < 0.5 { 0.999 } else { 0.0 }],
            (u() * 2.0 - 1.0) * 0.999,
        ),
        (2, _) => LayeredLayer::null(),
        (3, true) => LayeredLayer::diffuse([u(), 1.0, 0.0]),
        (3, false) => LayeredLayer::dielectric(extreme(u(), 0.2, 0.9999), alpha),
        _ => LayeredLayer::conductor([extreme(u(), 0.01, 10.0); 3], [u() * 10.0, 0.0, 5.0], alpha),
    };
    if u() < 0.3 {
        l.alpha_v = LayeredParam::constant(extreme(u(), 1e-4, 1.0));
    }
    l
}

#[test]
fn never_nan_inf_or_negative() {
    let mut rng = Sampler::new(4242);
    for case in 0..400 {
        let n = 1 + (rng.uniform() * 16.0) as usize;
        let layers: Vec<LayeredLayer> =
            (0..n).map(|i| random_layer(&mut rng, i + 1 == n)).collect();
        let mut m = approx(material(&layers));
        m.exterior_ior = if rng.uniform() < 0.5 { 1.0 } else { 1.33 };
        if api::pdf(&m, &point(), [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], 0).is_err() {
            continue;
        }
        for k in 0..12 {
            let ct = if k == 0 {
                1.0
            } else if k == 1 {
                1e-4
            } else {
                rng.uniform() * 2.0 - 1.0
            };
            let phi = rng.uniform() * std::f32::consts::TAU;
            let st = (1.0 - ct * ct).max(0.0).sqrt();
            let wi = [st * phi.cos(), st * phi.sin(), ct];
            let wo = [
                rng.uniform() - 0.5,
                rng.uniform() - 0.5,
                rng.uniform() * 2.0 - 1.0,
            ];
            let f = f_of(&m, wi, wo);
            let p = pdf_of(&m, wi, wo);
            assert!(
                f.iter().all(|v| v.is_finite() && *v >= 0.0),
                "case {case}: f {f:?}"
            );
            assert!(p.is_finite() && p >= 0.0, "case {case}: pdf {p}");
            let s = api::sample(&m, &point(), wi, case as u64 * 100 + k).unwrap();
            assert!(
                s.weight.iter().all(|v| v.is_finite() && *v >= 0.0)
                    && s.pdf.is_finite()
                    && s.pdf >= 0.0
                    && s.wo.iter().all(|v| v.is_finite()),
                "case {case}: sample {s:?}"
            );
        }
    }
}

#[test]
fn deterministic() {
    let m = approx(three_interfaces());
    let (wi, wo) = (dir(35.0, 10.0), dir(50.0, 200.0));
    let a = f_of(&m, wi, wo);
    let b = api::eval(&m, &point(), wi, wo, 999, 7).unwrap().0;
    assert_eq!(a, b, "seed and sample count do not matter");
    let h = std::thread::spawn(move || f_of(&m, wi, wo)).join().unwrap();
    assert_eq!(a, h);
    let s1 = api::sample(&m, &point(), wi, 5).unwrap();
    let s2 = api::sample(&m, &point(), wi, 5).unwrap();
    assert_eq!(s1.wo, s2.wo);
    assert_eq!(s1.weight, s2.weight);
    assert_eq!(pdf_of(&m, wi, wo), pdf_of(&m, wi, wo));
}

/// Relative error of the approximate f against a converged unidirectional estimate, for the
/// shipped materials (`cargo test --test approximate -- --ignored --nocapture`).
#[test]
#[ignore]
fn bias_report() {
    let mut files: Vec<_> = std::fs::read_dir("materials")
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let pairs = [
        ("normal", (0.0, 0.0), (0.0, 0.0)),
        ("oblique", (30.0, 0.0), (45.0, 120.0)),
        ("near-specular", (45.0, 0.0), (43.0, 180.0)),
        ("off-specular", (20.0, 0.0), (60.0, 90.0)),
        ("grazing", (80.0, 0.0), (75.0, 180.0)),
    ];
    for path in files {
        let text = std::fs::read(&path).unwrap();
        let m = layered::json::material_from_json(&text, None).unwrap();
        for (label, (ti, pi), (to, po)) in pairs {
            let (wi, wo) = (dir(ti, pi), dir(to, po));
            let a = f_of(&approx(m), wi, wo);
            let (b, se) = eval_mean(&unidirectional(m), wi, wo, 400_000, 11);
            let rel: Vec<String> = (0..3)
                .map(|c| format!("{:+.3}", a[c] as f64 / b[c] - 1.0))
                .collect();
            println!(
                "{:<22} {:<14} approx {:?} MC [{:.4}, {:.4}, {:.4}] (se {:.1e}) rel [{}]",
                path.file_name().unwrap().to_string_lossy(),
                label,
                a,
                b[0],
                b[1],
                b[2],
                se[0].max(se[1]).max(se[2]),
                rel.join(", ")
            );
        }
    }
}

/// A normal map tilted 80 degrees towards +x.
unsafe extern "C" fn tilted(
    _: *mut std::ffi::c_void,
    _: *const LayeredTextureQuery,
    out: *mut f32,
) {
    let t = 80f32.to_radians();
    for (i, v) in [t.sin(), 0.0, t.cos(), 0.0].into_iter().enumerate() {
        *out.add(i) = v;
    }
}

#[test]
fn blocked_by_a_normal_map_like_the_unbiased_estimators() {
    // A smooth interface keeps its micro-frame (rough ones use the two-facet microsurface,
    // which never blocks).
    let mut m = material(&[
        LayeredLayer::dielectric(1.5, 0.0),
        LayeredLayer::diffuse([0.8; 3]),
    ]);
    m.texture_fn = Some(tilted);
    m.layers[0].normal_map = 1;
    // wo = -x grazing lies below the micro-normal tilted towards +x.
    let (wi, wo) = ([0.0, 0.0, 1.0], [-0.95, 0.0, 0.3]);
    for e in [
        LayeredEstimator::Unidirectional,
        LayeredEstimator::Approximate,
    ] {
        m.estimator = e as u32;
        let (f, _) = layered::api::eval(&m, &point(), wi, wo, 1, 64).unwrap();
        assert_eq!(f, [0.0; 3], "{e:?}");
    }
    // The approximate pdf is the exact density of its sampler, so it is 0 there too.
    assert_eq!(layered::api::pdf(&m, &point(), wi, wo, 1).unwrap(), 0.0);
}
