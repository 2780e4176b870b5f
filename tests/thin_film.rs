//! Thin-film interference against closed forms: zero thickness, the incoherent
//! limit of a thick film, a quarter-wave anti-reflection coating, energy conservation, the
//! spectral integral done directly, and the colour cycling with thickness.

#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod common;
use common::*;
use glam::Vec3;
use layered::thin_film::{self, Film};
use layered::*;

/// Unpolarised Fresnel reflectance per polarisation (s, p) between real IORs.
fn fresnel_sp(n1: f64, n2: f64, cos1: f64) -> (f64, f64) {
    let sin2 = (n1 / n2).powi(2) * (1.0 - cos1 * cos1);
    if sin2 >= 1.0 {
        return (1.0, 1.0);
    }
    let cos2 = (1.0 - sin2).sqrt();
    let rs = (n1 * cos1 - n2 * cos2) / (n1 * cos1 + n2 * cos2);
    let rp = (n2 * cos1 - n1 * cos2) / (n2 * cos1 + n1 * cos2);
    (rs * rs, rp * rp)
}

#[test]
fn a_thick_film_averages_to_the_incoherent_two_interface_result() {
    let (n1, n2, n3) = (1.0f64, 1.33f64, 1.5f64);
    let film = Film {
        thickness_nm: 40_000.0,
        ior: n2 as f32,
    };
    for cos1 in [1.0f64, 0.8, 0.5, 0.2] {
        let cos2 = (1.0 - (n1 / n2).powi(2) * (1.0 - cos1 * cos1)).sqrt();
        let (a_s, a_p) = fresnel_sp(n1, n2, cos1);
        let (b_s, b_p) = fresnel_sp(n2, n3, cos2);
        let inc = |r12: f64, r23: f64| r12 + (1.0 - r12).powi(2) * r23 / (1.0 - r12 * r23);
        let want = 0.5 * (inc(a_s, b_s) + inc(a_p, b_p));
        let got = thin_film::dielectric(&film, cos1 as f32, true, 1.0, 1.5);
        for c in 0..3 {
            assert!(
                (got[c] as f64 - want).abs() < 2e-4,
                "cos {cos1}: channel {c}: {} vs incoherent {want}",
                got[c]
            );
        }
    }
}

#[test]
fn a_quarter_wave_film_is_anti_reflective() {
    // n2 = sqrt(n1 n3), thickness a quarter wave at 550 nm: R(550 nm) = 0 at normal incidence.
    let n2 = 1.5f64.sqrt();
    let film = Film {
        thickness_nm: (550.0 / (4.0 * n2)) as f32,
        ior: n2 as f32,
    };
    let r550 = thin_film::reflectance_at(&film, 1.0, 1.0, (1.5, 0.0), 550.0);
    assert!(r550 < 1e-9, "R(550 nm) = {r550}");
    let bare = 0.04;
    let rgb = thin_film::dielectric(&film, 1.0, true, 1.0, 1.5);
    assert!(rgb.y < 0.003, "green {rgb}");
    assert!(rgb.max_element() < 0.5 * bare, "{rgb} vs bare {bare}");
}

#[test]
fn rgb_is_the_spectral_integral_of_airy() {
    // Direct integration at 0.25 nm steps against the table-driven series.
    for (d, n2, n3, cos1) in [
        (300.0f32, 1.33f32, (1.5, 0.0), 1.0f64),
        (520.0, 1.8, (1.5, 0.0), 0.6),
        (150.0, 2.2, (0.2 * 1.0, 3.9), 0.9),
        (900.0, 1.45, (1.1, 2.1), 0.4),
    ] {
        let film = Film {
            thickness_nm: d,
            ior: n2,
        };
        let (mut num, mut den) = ([0.0f64; 3], [0.0f64; 3]);
        let mut l = 360.0;
        while l <= 830.0 {
            let r = thin_film::reflectance_at(&film, 1.0, cos1, n3, l);
            let s = thin_film::sensitivity(l);
            for c in 0..3 {
                num[c] += r * s[c];
                den[c] += s[c];
            }
            l += 0.25;
        }
        let got = if n3.1 == 0.0 {
            thin_film::dielectric(&film, cos1 as f32, true, 1.0, n3.0 as f32)
        } else {
            let e = n3.0 as f32;
            let k = n3.1 as f32;
            thin_film::conductor(&film, cos1 as f32, 1.0, Vec3::splat(e), Vec3::splat(k))
        };
        for c in 0..3 {
            let want = num[c] / den[c];
            assert!(
                (got[c] as f64 - want).abs() < 1e-4,
                "d {d}: channel {c}: {} vs {want}",
                got[c]
            );
        }
    }
}

#[test]
fn light_from_below_sees_the_same_reflectance() {
    let film = Film {
        thickness_nm: 400.0,
        ior: 1.38,
    };
    // cos at 1.5 for which the angle above has cos 0.7.
    let cos_above = 0.7f32;
    let sin_below = (1.0 - cos_above * cos_above).sqrt() / 1.5;
    let cos_below = (1.0 - sin_below * sin_below).sqrt();
    let a = thin_film::dielectric(&film, cos_above, true, 1.0, 1.5);
    let b = thin_film::dielectric(&film, cos_below, false, 1.0, 1.5);
    assert!((a - b).abs().max_element() < 1e-6, "{a} vs {b}");
    // Past the critical angle: total reflection.
    assert_eq!(
        thin_film::dielectric(&film, 0.3, false, 1.0, 1.5),
        Vec3::ONE
    );
}

#[test]
fn colour_cycles_with_thickness() {
    // The strongest channel changes several times over 100..1000 nm (interference orders).
    let mut changes = 0;
    let mut last = None;
    for i in 0..=90 {
        let film = Film {
            thickness_nm: 100.0 + 10.0 * i as f32,
            ior: 1.33,
        };
        let rgb = thin_film::dielectric(&film, 1.0, true, 1.0, 1.5);
        let top = (0..3).max_by(|&a, &b| rgb[a].total_cmp(&rgb[b])).unwrap();
        if last.is_some_and(|l| l != top) {
            changes += 1;
        }
        last = Some(top);
    }
    assert!(changes >= 4, "dominant channel changed {changes} times");
}

fn filmed(mut l: LayeredLayer, d: f32, n: f32) -> LayeredLayer {
    l.film_thickness = LayeredParam::constant(d);
    l.film_ior = LayeredParam::constant(n);
    l
}

#[test]
fn a_filmed_rough_dielectric_conserves_energy() {
    // Non-absorbing film: R + T = 1, with multiple scattering, from eval.
    let mut l = filmed(LayeredLayer::dielectric(1.5, 0.8), 350.0, 1.9);
    l.multiple_scattering = 1;
    let m = material(&[l]);
    let s = layered::stack::resolve(&m, &point()).unwrap();
    s.seed(3);
    let it = &s.interfaces[0];
    let wi = Vec3::from_array(dir(35.0, 0.0));
    let mut r = layered::rng::Sampler::new(4);
    let mut acc = Acc::default();
    for _ in 0..1_500_000 {
        let w = it
            .sample_exact(wi, r.next3())
            .map_or([0.0; 3], |s| (it.eval(wi, s.dir) / s.pdf).to_array());
        acc.add(w);
    }
    let (m, se) = (acc.mean(), acc.se());
    for c in 0..3 {
        assert!(
            se[c] < 0.0025 && (m[c] - 1.0).abs() < 0.006,
            "channel {c}: {} ± {}",
            m[c],
            se[c]
        );
    }
    // A smooth filmed dielectric: its delta lobes' weights sum to 1 exactly in expectation.
    let sm = material(&[filmed(LayeredLayer::dielectric(1.5, 0.0), 350.0, 1.9)]);
    let (r, t) = albedo(&sm, dir(35.0, 0.0), 50_000, 9);
    for c in 0..3 {
        let sum = r.mean()[c] + t.mean()[c];
        assert!(
            (sum - 1.0).abs() < 4.0 * (r.se()[c] + t.se()[c]) + 1e-3,
            "smooth {sum}"
        );
    }
}

#[test]
fn a_filmed_smooth_conductor_reflects_the_film_colour() {
    let eta = [0.2f32, 0.92, 1.1];
    let k = [3.91f32, 2.45, 2.14];
    let m = material(&[filmed(LayeredLayer::conductor(eta, k, 0.0), 250.0, 1.5)]);
    let s = api::sample(&m, &point(), dir(20.0, 0.0), 1).unwrap();
    let film = Film {
        thickness_nm: 250.0,
        ior: 1.5,
    };
    let want = thin_film::conductor(
        &film,
        20f32.to_radians().cos(),
        1.0,
        Vec3::from_array(eta),
        Vec3::from_array(k),
    );
    for c in 0..3 {
        assert!(
            (s.weight[c] - want[c]).abs() < 1e-4,
            "{:?} vs {want}",
            s.weight
        );
    }
}

use layered::api;

#[test]
fn json_thin_film() {
    let m = json::material_from_json(
        br#"{"layers": [{"interface": "conductor", "eta": 1.5, "k": 3, "alpha": 0.2,
            "thin_film": {"thickness_nm": 320, "ior": {"texture": 2}}}]}"#,
        None,
    )
    .unwrap();
    assert_eq!(m.layers[0].film_thickness.value[0], 320.0);
    assert_eq!(m.layers[0].film_ior.texture, 2);
    let e = json::material_from_json(
        br#"{"layers": [{"interface": "dielectric", "ior": 1.5, "alpha": 0.2,
            "thin_film": {"thickness": 320, "ior": 1.4}}]}"#,
        None,
    )
    .unwrap_err();
    assert_eq!(e.status, LayeredStatus::JsonSchema);
}
