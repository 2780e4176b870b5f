//! SGGX microflake media: the isotropic case against Henyey-Greenstein g = 0,
//! energy conservation, reciprocity, sample against eval, the estimators against each other,
//! and closed forms for non-scattering anisotropic slabs. Tolerances are multiples of the
//! estimated standard error.

#![allow(clippy::needless_range_loop)]

mod common;

use common::*;
use layered::api;
use layered::estimator;
use layered::rng::Sampler;
use layered::sggx;
use layered::stack::{self, Reduce};
use layered::*;
use std::f64::consts::PI;

/// Fibres along a tilted direction (every entry of S non-zero), roughness 0.3.
fn tilted_fibres() -> [f32; 6] {
    sggx::fibre(glam::Vec3::new(0.8, 0.35, 0.5), 0.3)
}

/// eval through a stack resolved with `reduce` (to keep an isotropic SGGX medium SGGX).
fn eval_reduced(
    m: &LayeredMaterial,
    reduce: Reduce,
    wi: [f32; 3],
    wo: [f32; 3],
    n: u32,
    seed: u64,
) -> (V3, V3) {
    let s = stack::resolve_with(m, &point(), reduce, &mut |_| {}).unwrap();
    let mut rng = Sampler::new(seed);
    let (wi, wo) = (api::direction(wi).unwrap(), api::direction(wo).unwrap());
    let (f, e, _, caps) = estimator::eval(&s, wi, wo, n, &mut rng);
    assert_eq!(caps, 0);
    (
        f.to_array().map(|x| x as f64),
        e.to_array().map(|x| x as f64),
    )
}

fn with(mut m: LayeredMaterial, e: LayeredEstimator) -> LayeredMaterial {
    m.estimator = e as u32;
    m
}

fn combined(a: V3, b: V3) -> V3 {
    std::array::from_fn(|c| (a[c] * a[c] + b[c] * b[c]).sqrt())
}

#[test]
fn identity_matrix_is_the_isotropic_medium() {
    let stack_with = |medium: LayeredLayer| {
        material(&[
            LayeredLayer::dielectric(1.5, 0.2),
            medium,
            LayeredLayer::diffuse([0.6, 0.4, 0.8]),
        ])
    };
    let hg = stack_with(LayeredLayer::medium(
        1.0,
        [1.0, 2.0, 0.5],
        [0.9, 0.7, 0.8],
        0.0,
    ));
    for k in [1.0, 4.0] {
        let s = stack_with(LayeredLayer::sggx_medium(
            1.0,
            [1.0, 2.0, 0.5],
            [0.9, 0.7, 0.8],
            [k, k, k, 0.0, 0.0, 0.0],
        ));
        // The exact reduction: the same numbers as g = 0, bit for bit.
        let (wi, wo) = (dir(30.0, 10.0), dir(55.0, 200.0));
        let a = api::eval(&s, &point(), wi, wo, 7, 500).unwrap();
        let b = api::eval(&hg, &point(), wi, wo, 7, 500).unwrap();
        assert_eq!(a, b);
        // Kept as SGGX (no reductions), an independent estimate agrees within 3 sigma.
        for (i, (wi, wo)) in [(wi, wo), (dir(70.0, 0.0), dir(20.0, 90.0))]
            .into_iter()
            .enumerate()
        {
            let (fs, es) = eval_reduced(&s, Reduce::Nothing, wi, wo, 150_000, 1 + i as u64);
            let (fh, eh) = eval_reduced(&hg, Reduce::Nothing, wi, wo, 150_000, 11 + i as u64);
            assert_close(
                &format!("S = {k} I vs g = 0, pair {i}"),
                fs,
                fh,
                combined(es, eh),
                3.0,
                1e-6,
            );
        }
    }
}

/// R + T of a stack from the integral of eval over both hemispheres (directions uniform in
/// solid angle, jittered on a 512-column grid: 2 pi f |cos| per sample, bounded where f grows
/// as 1 / |cos| near the horizon), with its standard error (that of independent samples, an
/// overestimate).
fn eval_albedo(m: &LayeredMaterial, wi: [f32; 3], n: u64, seed: u64) -> (V3, V3) {
    let mut rng = Sampler::new(seed);
    let (mut r, mut t) = (Acc::default(), Acc::default());
    let (cols, rows) = (512, n / 512);
    for k in 0..rows * cols {
        let j = rng.next2();
        let u = [
            ((k / cols) as f32 + j[0]) / rows as f32,
            ((k % cols) as f32 + j[1]) / cols as f32,
        ];
        let (ct, phi) = (u[0] as f64, 2.0 * PI * u[1] as f64);
        let st = (1.0 - ct * ct).max(0.0).sqrt();
        let up = [(st * phi.cos()) as f32, (st * phi.sin()) as f32, ct as f32];
        let down = [up[0], up[1], -up[2]];
        let s = seed.wrapping_mul(7_777_777).wrapping_add(2 * k);
        let (fr, _) = api::eval(m, &point(), wi, up, s, 1).unwrap();
        let (ft, _) = api::eval(m, &point(), wi, down, s + 1, 1).unwrap();
        r.add_scaled(fr, 2.0 * PI * ct);
        t.add_scaled(ft, 2.0 * PI * ct);
    }
    let total = std::array::from_fn(|c| r.mean()[c] + t.mean()[c]);
    (total, combined(r.se(), t.se()))
}

#[test]
fn white_anisotropic_slab_between_index_matched_interfaces_conserves_energy() {
    // R + T = 1 (within 0.5%) for an albedo-1 fibre slab with chromatic extinction: the
    // scattered part from the next-event estimates of eval (the sample weights would be 1 by
    // construction), plus the unscattered delta transmission in closed form.
    let sigma_t = [1.0, 1.5, 2.0];
    let m = material(&[
        LayeredLayer::dielectric(1.0, 0.3),
        LayeredLayer::sggx_medium(1.0, sigma_t, [1.0; 3], tilted_fibres()),
        LayeredLayer::dielectric(1.0, 0.3),
    ]);
    let seed = std::env::var("LAYERED_TEST_SEED").map_or(3, |s| s.parse().unwrap());
    for (i, wi) in [dir(15.0, 0.0), dir(65.0, 120.0)].into_iter().enumerate() {
        let (scattered, se) = eval_albedo(&m, wi, 600_000, seed + i as u64);
        let direct = closed_transmittance(tilted_fibres(), sigma_t, 1.0, wi);
        let total: V3 = std::array::from_fn(|c| scattered[c] + direct[c]);
        assert!(scattered[0] > 0.4, "{scattered:?}");
        for c in 0..3 {
            // Sized to see a 1% bias at 5 sigma (chromatic free flights have a heavy tail in
            // the densest channel, as with Henyey-Greenstein media: keep the spread moderate).
            assert!(se[c] < 2e-3, "standard error {} too large", se[c]);
            assert!(
                (total[c] - 1.0).abs() < 0.005,
                "R + T at {wi:?}, channel {c}: {} (se {})",
                total[c],
                se[c]
            );
        }
    }
}

/// A coat over a rotated fibre medium over a base: every part anisotropic.
fn brushed(base: LayeredLayer) -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.5, 0.25),
        LayeredLayer::sggx_medium(0.6, [1.5, 2.5, 4.0], [0.9, 0.8, 0.7], tilted_fibres()),
        base,
    ])
}

fn flake_sheen() -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.4, 0.3),
        LayeredLayer::sggx_medium(
            1.0,
            [3.0; 3],
            [0.95, 0.9, 0.8],
            sggx::flakes(glam::Vec3::new(0.3, -0.2, 0.93), 0.2),
        ),
        LayeredLayer::diffuse([0.3, 0.5, 0.7]),
    ])
}

#[test]
fn anisotropic_reflection_is_reciprocal() {
    let pairs = [
        (dir(20.0, 0.0), dir(60.0, 140.0)),
        (dir(70.0, 30.0), dir(35.0, 250.0)),
    ];
    let conductor = LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.2);
    for (name, m) in [
        ("fibres over conductor", brushed(conductor)),
        ("flakes over diffuse", flake_sheen()),
    ] {
        for (k, (a, b)) in pairs.iter().enumerate() {
            // The light path from each side (eval itself traces from the more grazing one).
            let (f1, e1) = par_light_path(&m, *a, *b, 150_000, 100 + k as u64);
            let (f2, e2) = par_light_path(&m, *b, *a, 150_000, 200 + k as u64);
            assert_close(
                &format!("{name} pair {k}"),
                f1,
                f2,
                combined(e1, e2),
                4.0,
                1e-6,
            );
        }
    }
}

#[test]
fn anisotropic_transmission_obeys_its_reciprocity_rule() {
    // Exterior 1 above, 1.5 below: f(a -> b) / 1.5^2 = f(b -> a).
    let m = material(&[
        LayeredLayer::dielectric(1.3, 0.2),
        LayeredLayer::sggx_medium(0.7, [1.0, 2.0, 3.0], [0.9; 3], tilted_fibres()),
        LayeredLayer::dielectric(1.5, 0.25),
    ]);
    let a = dir(30.0, 10.0);
    let b = [0.2, -0.3, -0.85];
    let (f1, e1) = par_light_path(&m, a, b, 150_000, 30);
    let (f2, e2) = par_light_path(&m, b, a, 150_000, 31);
    let s1 = f1.map(|x| x / 2.25);
    assert!(f1[0] > 0.0 && f2[0] > 0.0);
    assert_close(
        "BTDF reciprocity",
        s1,
        f2,
        combined(e1.map(|x| x / 2.25), e2),
        4.0,
        1e-6,
    );
}

#[test]
fn sample_matches_eval_anisotropic() {
    let conductor = LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.2);
    // Proposals for the eval side: a cosine lobe plus one around the mirror direction.
    for (name, m, wi) in [
        ("fibres over conductor", brushed(conductor), dir(40.0, 30.0)),
        ("flake sheen", flake_sheen(), dir(60.0, 200.0)),
    ] {
        let q = Proposal::default()
            .cosine_up(0.6)
            .lobe(0.4, proposal::mirror(wi), 0.5);
        sample_matches_eval(name, &m, wi, &q, 3_000_000, 3_000_000);
    }
}

#[test]
fn bidirectional_agrees_with_unidirectional_on_anisotropic_stacks() {
    let conductor = LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.2);
    // Velvet-like: fibres along the normal, exposed (a null top), over a diffuse base.
    let velvet = material(&[
        LayeredLayer::null(),
        LayeredLayer::sggx_medium(
            0.8,
            [2.0, 3.0, 4.0],
            [0.8, 0.6, 0.9],
            sggx::fibre(glam::Vec3::Z, 0.2),
        ),
        LayeredLayer::diffuse([0.4, 0.3, 0.5]),
    ]);
    let cases = [
        (
            "fibres over conductor",
            brushed(conductor),
            dir(35.0, 0.0),
            dir(50.0, 160.0),
        ),
        (
            "flake sheen",
            flake_sheen(),
            dir(60.0, 20.0),
            dir(30.0, 250.0),
        ),
        ("velvet", velvet, dir(75.0, 0.0), dir(70.0, 180.0)),
    ];
    for (i, (name, m, wi, wo)) in cases.into_iter().enumerate() {
        let (fu, eu) = eval_mean(&m, wi, wo, 100_000, 300 + i as u64);
        let bi = with(m, LayeredEstimator::Bidirectional);
        let (fb, eb) = eval_mean(&bi, wi, wo, 60_000, 400 + i as u64);
        assert!(fu[0] > 1e-3, "{name}: f {fu:?}");
        assert_close(name, fu, fb, combined(eu, eb), 4.0, 1e-6);
    }
}

/// exp(-sigma_t sqrt(w^T S w) d / |cos w|) for the normalised S of `s`.
fn closed_transmittance(s: [f32; 6], sigma_t: [f32; 3], d: f32, w: [f32; 3]) -> [f64; 3] {
    let g = sggx::Sggx::new(&s);
    let w = glam::Vec3::from_array(w);
    let area = g.sigma(w) as f64;
    sigma_t.map(|st| (-(st as f64) * area * d as f64 / (w.z as f64).abs()).exp())
}

const ANGLES: [(f64, f64); 5] = [
    (0.0, 0.0),
    (40.0, 0.0),
    (40.0, 90.0),
    (70.0, 30.0),
    (80.0, 200.0),
];

#[test]
fn thin_absorbing_anisotropic_slab_transmits_in_closed_form() {
    // Between index-matched interfaces the slab is a delta transmission of weight
    // exp(-sigma_t sigma(w) d / |cos|), at every angle and azimuth, per channel.
    let s = tilted_fibres();
    let (sigma_t, d) = ([0.3, 0.6, 1.2], 0.25);
    let m = material(&[
        LayeredLayer::dielectric(1.0, 0.1),
        LayeredLayer::sggx_medium(d, sigma_t, [0.0; 3], s),
        LayeredLayer::dielectric(1.0, 0.1),
    ]);
    let mut seen = Vec::new();
    for (theta, phi) in ANGLES {
        let wi = dir(theta, phi);
        let r = api::sample(&m, &point(), wi, 1).unwrap();
        assert_eq!(
            r.flags,
            LAYERED_SAMPLE_TRANSMISSION | LAYERED_SAMPLE_DELTA,
            "{theta}, {phi}"
        );
        for c in 0..3 {
            assert!((r.wo[c] + wi[c]).abs() < 1e-6);
        }
        let want = closed_transmittance(s, sigma_t, d, wi);
        for c in 0..3 {
            let got = r.weight[c] as f64;
            assert!(
                (got - want[c]).abs() < 2e-5 * want[c] + 1e-7,
                "({theta}, {phi}) channel {c}: {got} vs {}",
                want[c]
            );
        }
        seen.push(want[0]);
    }
    // The extinction really depends on the direction: same polar angle, other azimuth.
    assert!((seen[1] - seen[2]).abs() > 0.01, "{seen:?}");
}

#[test]
fn absorbing_anisotropic_slab_over_a_diffuse_base_in_closed_form() {
    // f = albedo / pi * T(wi) T(wo): one bounce, exact in every path of both estimators.
    let s = sggx::flakes(glam::Vec3::new(0.5, 0.0, 0.87), 0.15);
    let (sigma_t, d, rho) = ([0.8, 0.4, 1.6], 0.3, [0.9, 0.5, 0.7]);
    let m = material(&[
        LayeredLayer::sggx_medium(d, sigma_t, [0.0; 3], s),
        LayeredLayer::diffuse(rho),
    ]);
    for e in [
        LayeredEstimator::Unidirectional,
        LayeredEstimator::Bidirectional,
    ] {
        let m = with(m, e);
        for (k, (theta, phi)) in ANGLES.into_iter().enumerate() {
            let wi = dir(theta, phi);
            let wo = dir(ANGLES[(k + 2) % 5].0, ANGLES[(k + 2) % 5].1 + 15.0);
            let (f, _) = api::eval(&m, &point(), wi, wo, 3, 16).unwrap();
            let (ti, to) = (
                closed_transmittance(s, sigma_t, d, wi),
                closed_transmittance(s, sigma_t, d, wo),
            );
            for c in 0..3 {
                let want = rho[c] as f64 / PI * ti[c] * to[c];
                let got = f[c] as f64;
                assert!(
                    (got - want).abs() < 1e-4 * want,
                    "{e:?} ({theta}, {phi}) channel {c}: {got} vs {want}"
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// JSON, validation, textures.

fn load(text: &str) -> Result<LayeredMaterial, Error> {
    layered::json::material_from_json(text.as_bytes(), None)
}

fn with_sggx(sggx: &str) -> String {
    format!(
        r#"{{"layers": [
  {{"interface": "dielectric", "ior": 1.5, "alpha": 0.2}},
  {{"medium": {{"thickness": 0.5, "sigma_t": [1, 2, 3], "albedo": 0.9, "sggx": {sggx}}}}},
  {{"interface": "diffuse", "albedo": 0.5}}
]}}"#
    )
}

#[test]
fn json_forms_of_the_sggx_matrix() {
    let s = [0.5f32, 0.8, 1.0, 0.1, -0.2, 0.05];
    let m = load(&with_sggx(r#"{"S": [0.5, 0.8, 1.0, 0.1, -0.2, 0.05]}"#)).unwrap();
    let l = m.layers[1];
    assert_eq!(l.phase, LayeredPhase::Sggx as u32);
    assert_eq!(l.sggx_diag.value, [s[0], s[1], s[2]]);
    assert_eq!(l.sggx_offdiag.value, [s[3], s[4], s[5]]);
    let rust = material(&[
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::sggx_medium(0.5, [1.0, 2.0, 3.0], [0.9; 3], s),
        LayeredLayer::diffuse([0.5; 3]),
    ]);
    let (wi, wo) = (dir(20.0, 0.0), dir(50.0, 100.0));
    assert_eq!(
        api::eval(&m, &point(), wi, wo, 1, 64).unwrap(),
        api::eval(&rust, &point(), wi, wo, 1, 64).unwrap()
    );
    // diag/offdiag, with a texture.
    let m = load(&with_sggx(
        r#"{"diag": [0.5, 0.8, 1.0], "offdiag": {"texture": 4}}"#,
    ))
    .unwrap();
    assert_eq!(m.layers[1].sggx_offdiag.texture, 4);
    // The convenience forms.
    let t = glam::Vec3::new(1.0, 2.0, 0.5);
    for (form, want) in [
        ("fibre", sggx::fibre(t.normalize(), 0.3)),
        ("flakes", sggx::flakes(t.normalize(), 0.3)),
    ] {
        let m = load(&with_sggx(&format!(
            r#"{{"{form}": [1, 2, 0.5], "roughness": 0.3}}"#
        )))
        .unwrap();
        let l = m.layers[1];
        let got = [
            l.sggx_diag.value[0],
            l.sggx_diag.value[1],
            l.sggx_diag.value[2],
            l.sggx_offdiag.value[0],
            l.sggx_offdiag.value[1],
            l.sggx_offdiag.value[2],
        ];
        for i in 0..6 {
            assert!(
                (got[i] - want[i]).abs() < 1e-6,
                "{form}: {got:?} vs {want:?}"
            );
        }
    }
}

#[test]
fn json_sggx_errors_name_the_key() {
    let cases = [
        (r#"{"S": [1, 1, 1, 2, 0, 0]}"#, LayeredStatus::InvalidValue),
        (r#"{"S": [0, 0, 0, 0, 0, 0]}"#, LayeredStatus::InvalidValue),
        (r#"{"S": [1, 1, 1]}"#, LayeredStatus::JsonSchema),
        (
            r#"{"S": [1, 1, 1, 0, 0, 0], "fibre": [1, 0, 0]}"#,
            LayeredStatus::JsonSchema,
        ),
        (r#"{"fibre": [1, 0, 0]}"#, LayeredStatus::JsonSchema),
        (
            r#"{"fibre": [0, 0, 0], "roughness": 0.5}"#,
            LayeredStatus::InvalidValue,
        ),
        (
            r#"{"flakes": [0, 0, 1], "roughness": 1.5}"#,
            LayeredStatus::InvalidValue,
        ),
        (
            r#"{"flakes": [0, 0, 1], "roughness": 0}"#,
            LayeredStatus::InvalidValue,
        ),
        (
            r#"{"S": [1, 1, 1, 0, 0, 0], "roughness": 0.5}"#,
            LayeredStatus::JsonSchema,
        ),
        (r#"{"diag": [1, 1, 1]}"#, LayeredStatus::JsonSchema),
        (
            r#"{"diag": [-1, 1, 1], "offdiag": 0}"#,
            LayeredStatus::InvalidValue,
        ),
        (
            r#"{"fiber": [1, 0, 0], "roughness": 0.5}"#,
            LayeredStatus::JsonSchema,
        ),
        (r#"[1, 1, 1, 0, 0, 0]"#, LayeredStatus::JsonSchema),
    ];
    for (sggx, status) in cases {
        let e = load(&with_sggx(sggx)).expect_err(sggx);
        assert_eq!(e.status, status, "{sggx}: {e}");
        assert_eq!(e.layer, 1, "{sggx}: {e}");
        let field = match sggx {
            s if s.contains("fiber") => None,
            r#"{"diag": [1, 1, 1]}"# => Some("offdiag"),
            _ => Some("sggx"),
        };
        assert_eq!(e.field, field, "{sggx}: {e}");
        assert!(e.line > 0, "{sggx}: located");
    }
    // "g" and "sggx" exclude each other.
    let text = with_sggx(r#"{"S": [1, 1, 1, 0, 0, 0]}, "g": 0.3"#);
    let e = load(&text).unwrap_err();
    assert_eq!(
        (e.status, e.field),
        (LayeredStatus::JsonSchema, Some("sggx"))
    );
}

#[test]
fn descriptor_validation_names_the_sggx_fields() {
    let check = |l: LayeredLayer| {
        let m = material(&[l, LayeredLayer::diffuse([0.5; 3])]);
        layered::validate::validate(&m).map_err(|e| (e.status, e.layer, e.field))
    };
    let ok = LayeredLayer::sggx_medium(1.0, [1.0; 3], [0.5; 3], tilted_fibres());
    assert_eq!(check(ok), Ok(()));
    let bad = |f: fn(&mut LayeredLayer), field: &'static str| {
        let mut l = ok;
        f(&mut l);
        assert_eq!(
            check(l),
            Err((LayeredStatus::InvalidValue, 0, Some(field))),
            "{field}"
        );
    };
    bad(|l| l.phase = 2, "phase");
    bad(|l| l.sggx_diag.value[1] = -0.5, "sggx_diag");
    bad(|l| l.sggx_diag.value[0] = f32::NAN, "sggx_diag");
    bad(|l| l.sggx_offdiag.value[2] = 2e6, "sggx_offdiag");
    bad(
        |l| {
            l.sggx_diag = LayeredParam::constant(0.0);
            l.sggx_offdiag = LayeredParam::constant(0.0);
        },
        "sggx_diag",
    );
    bad(
        |l| l.sggx_diag = LayeredParam::constant(0.0),
        "sggx_offdiag",
    );
    bad(|l| l.sggx_offdiag.value = [0.9, 0.9, -0.9], "sggx_offdiag");
    bad(|l| l.sggx_offdiag.texture = -1, "sggx_offdiag");
    // A Henyey-Greenstein medium does not read the SGGX fields, and an SGGX one not `g`.
    let mut hg = LayeredLayer::medium(1.0, [1.0; 3], [0.5; 3], 0.0);
    hg.sggx_diag.value = [-1.0; 3];
    assert_eq!(check(hg), Ok(()));
    let mut s = ok;
    s.g.value[0] = 5.0;
    assert_eq!(check(s), Ok(()));
}

/// Texels: a texture id's value is (1 + id) / 10 per channel, except texture 9, whose texel
/// is not positive semi-definite.
unsafe extern "C" fn texels(
    _: *mut std::ffi::c_void,
    q: *const LayeredTextureQuery,
    out: *mut f32,
) {
    let id = (*q).texture;
    let v: [f32; 4] = match id {
        9 => [5.0, -5.0, 5.0, 0.0],
        _ => [(1 + id) as f32 / 10.0; 4],
    };
    for (i, x) in v.iter().enumerate() {
        *out.add(i) = *x;
    }
}

#[test]
fn textured_sggx_matrices_resolve_like_constants() {
    let base = LayeredLayer::sggx_medium(1.0, [2.0; 3], [0.8; 3], [0.3, 0.5, 1.0, 0.0, 0.0, 0.0]);
    let mut textured = base;
    textured.sggx_offdiag.texture = 1; // (0.2, 0.2, 0.2)
    let mut constant = base;
    constant.sggx_offdiag.value = [0.2; 3];
    let mk = |l: LayeredLayer| {
        let mut m = material(&[
            LayeredLayer::dielectric(1.5, 0.2),
            l,
            LayeredLayer::diffuse([0.5; 3]),
        ]);
        m.texture_fn = Some(texels);
        m
    };
    let (wi, wo) = (dir(30.0, 40.0), dir(60.0, 250.0));
    let a = api::eval(&mk(textured), &point(), wi, wo, 5, 64).unwrap();
    let b = api::eval(&mk(constant), &point(), wi, wo, 5, 64).unwrap();
    assert_eq!(a, b);
    // A texel that is not positive semi-definite is repaired (eigenvalues raised), never NaN.
    let mut broken = base;
    broken.sggx_offdiag.texture = 9;
    let (f, _) = api::eval(&mk(broken), &point(), wi, wo, 5, 256).unwrap();
    assert!(f.iter().all(|x| x.is_finite() && *x >= 0.0), "{f:?}");
    let s = api::sample(&mk(broken), &point(), wi, 3).unwrap();
    assert!(s.weight.iter().all(|x| x.is_finite()));
}

#[test]
fn describe_and_the_isotropic_reduction_note() {
    let mut notes = Vec::new();
    let m = material(&[
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::sggx_medium(1.0, [1.0; 3], [0.5; 3], [2.0, 2.0, 2.0, 0.0, 0.0, 0.0]),
        LayeredLayer::sggx_medium(1.0, [1.0; 3], [0.5; 3], tilted_fibres()),
        LayeredLayer::diffuse([0.5; 3]),
    ]);
    let s = stack::resolve_with(&m, &point(), Reduce::All, &mut |n| notes.push(n)).unwrap();
    assert!(notes.contains(&stack::Note::IsotropicSggx { layer: 1 }));
    assert!(!notes.contains(&stack::Note::IsotropicSggx { layer: 2 }));
    assert!(!s.slabs[0].is_anisotropic() && s.slabs[1].is_anisotropic());
    assert!(s.gaps[1].anisotropic);
    // An empty SGGX medium is still removed.
    let mut notes = Vec::new();
    let e = material(&[
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::sggx_medium(0.0, [1.0; 3], [0.5; 3], tilted_fibres()),
        LayeredLayer::diffuse([0.5; 3]),
    ]);
    let s = stack::resolve_with(&e, &point(), Reduce::All, &mut |n| notes.push(n)).unwrap();
    assert!(s.slabs.is_empty());
    assert!(notes.contains(&stack::Note::EmptyMedium { layer: 1 }));
}

#[test]
fn random_matrices_give_finite_non_negative_results_in_every_estimator() {
    // Degenerate, huge, tiny and rotated matrices: eval, sample and pdf stay finite and
    // non-negative, and only invalid matrices are refused (with the right field).
    let mut rng = Sampler::new(2024);
    let pick = |rng: &mut Sampler| -> f32 {
        let u = rng.uniform();
        match (rng.uniform() * 6.0) as u32 {
            0 => 0.0,
            1 => 1e-40,
            2 => 1e-6 * u,
            3 => 1e6 * u,
            _ => u,
        }
    };
    let (mut valid, mut refused) = (0, 0);
    for k in 0..300u64 {
        let d = [pick(&mut rng), pick(&mut rng), pick(&mut rng)];
        // Off-diagonal entries up to 1.2 times the largest positive semi-definite value.
        let o = [(0, 1), (0, 2), (1, 2)]
            .map(|(i, j)| (d[i] * d[j]).sqrt() * 1.2 * (2.0 * rng.uniform() - 1.0));
        let s = [d[0], d[1], d[2], o[0], o[1], o[2]];
        let e = [
            LayeredEstimator::Unidirectional,
            LayeredEstimator::Bidirectional,
            LayeredEstimator::Approximate,
        ][k as usize % 3];
        let m = with(
            material(&[
                LayeredLayer::dielectric(1.5, 0.3),
                LayeredLayer::sggx_medium(0.5 + rng.uniform(), [2.0, 1.0, 0.5], [0.9; 3], s),
                LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.3),
            ]),
            e,
        );
        if let Err(err) = layered::validate::validate(&m) {
            assert_eq!(err.status, LayeredStatus::InvalidValue, "{s:?}");
            assert!(
                matches!(err.field, Some("sggx_diag" | "sggx_offdiag")),
                "{s:?}: {err}"
            );
            assert!(sggx::check(&s).is_err(), "{s:?}");
            refused += 1;
            continue;
        }
        valid += 1;
        let wi = dir(89.0 * rng.uniform() as f64, 360.0 * rng.uniform() as f64);
        let wo = dir(89.0 * rng.uniform() as f64, 360.0 * rng.uniform() as f64);
        let (f, _) = api::eval(&m, &point(), wi, wo, k, 8).unwrap();
        assert!(
            f.iter().all(|x| x.is_finite() && *x >= 0.0),
            "{s:?}: f {f:?}"
        );
        let smp = api::sample(&m, &point(), wi, k).unwrap();
        assert!(
            smp.weight.iter().all(|x| x.is_finite() && *x >= 0.0) && smp.pdf.is_finite(),
            "{s:?}: sample {smp:?}"
        );
        let p = api::pdf(&m, &point(), wi, wo, k).unwrap();
        assert!(p.is_finite() && p >= 0.0, "{s:?}: pdf {p}");
    }
    assert!(
        valid > 150 && refused > 10,
        "{valid} valid, {refused} refused"
    );
}
