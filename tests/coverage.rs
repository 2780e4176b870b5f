//! Coverage per layer: f = c f(with the layer) + (1 - c) f(without it and the
//! media below it), in eval, sample (albedo) and pdf.

#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod common;
use common::*;
use layered::api;
use layered::*;

fn covered(mut l: LayeredLayer, c: f32) -> LayeredLayer {
    l.coverage = LayeredParam::constant(c);
    l
}

fn cases() -> Vec<(
    &'static str,
    LayeredMaterial,
    LayeredMaterial,
    LayeredMaterial,
    f64,
)> {
    let gold = LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.3);
    vec![
        (
            "partial coat over gold",
            material(&[covered(LayeredLayer::dielectric(1.5, 0.1), 0.3), gold]),
            material(&[LayeredLayer::dielectric(1.5, 0.1), gold]),
            material(&[gold]),
            0.3,
        ),
        (
            "partial coat and its medium over a diffuse base",
            material(&[
                covered(LayeredLayer::dielectric(1.4, 0.2), 0.6),
                LayeredLayer::medium(0.5, [1.0, 2.0, 0.5], [0.9, 0.5, 0.8], 0.2),
                LayeredLayer::diffuse([0.8, 0.7, 0.3]),
            ]),
            material(&[
                LayeredLayer::dielectric(1.4, 0.2),
                LayeredLayer::medium(0.5, [1.0, 2.0, 0.5], [0.9, 0.5, 0.8], 0.2),
                LayeredLayer::diffuse([0.8, 0.7, 0.3]),
            ]),
            material(&[LayeredLayer::diffuse([0.8, 0.7, 0.3])]),
            0.6,
        ),
    ]
}

#[test]
fn eval_is_the_linear_blend() {
    for (k, (name, m, with, without, c)) in cases().into_iter().enumerate() {
        for (j, (wi, wo)) in [
            (dir(20.0, 0.0), dir(35.0, 170.0)),
            (dir(60.0, 0.0), dir(10.0, 90.0)),
        ]
        .into_iter()
        .enumerate()
        {
            let s = 1000 * k as u64 + 10 * j as u64;
            let (f, se) = eval_mean(&m, wi, wo, 400_000, s + 1);
            let (a, sa) = eval_mean(&with, wi, wo, 400_000, s + 2);
            let (b, sb) = eval_mean(&without, wi, wo, 400_000, s + 3);
            let blend: V3 = std::array::from_fn(|i| c * a[i] + (1.0 - c) * b[i]);
            let err: V3 = std::array::from_fn(|i| {
                (se[i].powi(2) + (c * sa[i]).powi(2) + ((1.0 - c) * sb[i]).powi(2)).sqrt()
            });
            assert_close(&format!("{name}, pair {j}"), f, blend, err, 4.0, 1e-5);
        }
    }
}

#[test]
fn albedo_is_the_linear_blend() {
    for (k, (name, m, with, without, c)) in cases().into_iter().enumerate() {
        let wi = dir(40.0, 0.0);
        let s = 100 * k as u64;
        let (r, _) = albedo(&m, wi, 200_000, s + 1);
        let (ra, _) = albedo(&with, wi, 200_000, s + 2);
        let (rb, _) = albedo(&without, wi, 200_000, s + 3);
        let blend: V3 = std::array::from_fn(|i| c * ra.mean()[i] + (1.0 - c) * rb.mean()[i]);
        let err: V3 = std::array::from_fn(|i| {
            (r.se()[i].powi(2) + (c * ra.se()[i]).powi(2) + ((1.0 - c) * rb.se()[i]).powi(2)).sqrt()
        });
        assert_close(&format!("{name}: albedo"), r.mean(), blend, err, 4.0, 1e-5);
    }
}

#[test]
fn pdf_is_the_deterministic_mixture() {
    for (name, m, with, without, c) in cases() {
        for (wi, wo) in [
            (dir(20.0, 0.0), dir(35.0, 170.0)),
            (dir(70.0, 0.0), dir(60.0, 10.0)),
        ] {
            let p = api::pdf(&m, &point(), wi, wo, 0).unwrap() as f64;
            let pa = api::pdf(&with, &point(), wi, wo, 0).unwrap() as f64;
            let pb = api::pdf(&without, &point(), wi, wo, 0).unwrap() as f64;
            let want = c * pa + (1.0 - c) * pb;
            assert!((p - want).abs() <= 1e-5 * want, "{name}: pdf {p} vs {want}");
            // And the pdf a sample reports is the same mixture.
            let s = api::sample(&m, &point(), wi, 3).unwrap();
            if s.flags & LAYERED_SAMPLE_DELTA == 0 && s.flags & 3 != 0 {
                let q = api::pdf(&m, &point(), wi, s.wo, 0).unwrap();
                assert!(
                    (s.pdf - q).abs() <= 1e-5 * q,
                    "{name}: sample pdf {} vs {q}",
                    s.pdf
                );
            }
        }
    }
}

#[test]
fn zero_and_full_coverage_are_the_layer_absent_and_present() {
    let gold = LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.3);
    let coat = LayeredLayer::dielectric(1.5, 0.2);
    let (wi, wo) = (dir(30.0, 0.0), dir(40.0, 180.0));
    let full = material(&[covered(coat, 1.0), gold]);
    let with = material(&[coat, gold]);
    assert_eq!(
        api::eval(&full, &point(), wi, wo, 5, 1000).unwrap().0,
        api::eval(&with, &point(), wi, wo, 5, 1000).unwrap().0
    );
    let none = material(&[covered(coat, 0.0), gold]);
    let bare = material(&[gold]);
    assert_eq!(
        api::eval(&none, &point(), wi, wo, 5, 1000).unwrap().0,
        api::eval(&bare, &point(), wi, wo, 5, 1000).unwrap().0
    );
}

#[test]
fn bad_coverage_is_a_named_error() {
    let m = material(&[
        covered(LayeredLayer::dielectric(1.5, 0.2), 1.5),
        LayeredLayer::diffuse([0.5; 3]),
    ]);
    let e = validate::validate(&m).unwrap_err();
    assert_eq!(e.status, LayeredStatus::InvalidValue);
    assert_eq!((e.layer, e.field), (0, Some("coverage")));
    let mut layers = vec![covered(LayeredLayer::dielectric(1.5, 0.2), 0.5); 7];
    layers.push(LayeredLayer::diffuse([0.5; 3]));
    let e = validate::validate(&material(&layers)).unwrap_err();
    assert_eq!(e.status, LayeredStatus::Unsupported);
    assert_eq!(e.field, Some("coverage"));
}

#[test]
fn json_coverage_and_multiple_scattering() {
    let m = json::material_from_json(
        br#"{"layers": [
            {"interface": "dielectric", "ior": 1.5, "alpha": 0.3, "coverage": 0.25, "multiple_scattering": true},
            {"interface": "diffuse", "albedo": 0.5, "coverage": 1}
        ]}"#,
        None,
    )
    .unwrap();
    assert_eq!(m.layers[0].coverage.value[0], 0.25);
    assert_eq!(m.layers[0].multiple_scattering, 1);
    assert_eq!(m.layers[1].multiple_scattering, 0);
    let e = json::material_from_json(
        br#"{"layers": [{"interface": "dielectric", "ior": 1.5, "alpha": 0.3, "multiple_scattering": 1}]}"#,
        None,
    )
    .unwrap_err();
    assert_eq!(e.status, LayeredStatus::JsonSchema);
}

/// Texture callback: id 1 -> 0.3, id 2 -> 250, id 3 -> 1.38 (in out[0..3]).
unsafe extern "C" fn texels(
    _user: *mut std::ffi::c_void,
    q: *const LayeredTextureQuery,
    out: *mut f32,
) {
    let v = match (*q).texture {
        1 => 0.3,
        2 => 250.0,
        3 => 1.38,
        _ => f32::NAN,
    };
    for k in 0..4 {
        *out.add(k) = v;
    }
}

#[test]
fn textured_coverage_and_film_match_their_constants() {
    let gold = LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.3);
    let mut coat = LayeredLayer::dielectric(1.5, 0.2);
    coat.film_thickness = LayeredParam::constant(250.0);
    coat.film_ior = LayeredParam::constant(1.38);
    let constant = material(&[covered(coat, 0.3), gold]);
    let mut textured = constant;
    textured.texture_fn = Some(texels);
    textured.layers[0].coverage.texture = 1;
    textured.layers[0].film_thickness.texture = 2;
    textured.layers[0].film_ior.texture = 3;
    let (wi, wo) = (dir(25.0, 0.0), dir(40.0, 170.0));
    for seed in [1, 2, 3] {
        assert_eq!(
            api::eval(&constant, &point(), wi, wo, seed, 500).unwrap().0,
            api::eval(&textured, &point(), wi, wo, seed, 500).unwrap().0
        );
        assert_eq!(
            api::sample(&constant, &point(), wi, seed).unwrap(),
            api::sample(&textured, &point(), wi, seed).unwrap()
        );
    }
    assert_eq!(
        api::pdf(&constant, &point(), wi, wo, 0).unwrap(),
        api::pdf(&textured, &point(), wi, wo, 0).unwrap()
    );
}
