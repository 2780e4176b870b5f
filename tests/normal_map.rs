//! Microfacet-based normal mapping: no black regions at large tilts, energy kept
//! under a strongly tilted map, and sampling consistent with eval and pdf.

#![allow(clippy::neg_cmp_op_on_partial_ord)]
#![allow(clippy::needless_range_loop)]

mod common;
use common::*;
use layered::api;
use layered::*;

static TILTS: [f32; 5] = [30.0, 60.0, 75.0, 85.0, 45.0];

/// Texture callback: a fixed normal tilted by `*user` degrees about y.
unsafe extern "C" fn tilted_normal(
    user: *mut std::ffi::c_void,
    _q: *const LayeredTextureQuery,
    out: *mut f32,
) {
    let t = (*(user as *const f32)).to_radians();
    *out = t.sin();
    *out.add(1) = 0.0;
    *out.add(2) = t.cos();
    *out.add(3) = 1.0;
}

fn mapped(layers: &[LayeredLayer], at: usize, tilt: &'static f32) -> LayeredMaterial {
    let mut m = material(layers);
    m.texture_fn = Some(tilted_normal);
    m.texture_user = tilt as *const f32 as *mut std::ffi::c_void;
    m.layers[at].normal_map = 1;
    m
}

fn kinds() -> Vec<(&'static str, Vec<LayeredLayer>, usize)> {
    let gold = LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.3);
    vec![
        ("rough conductor", vec![gold], 0),
        ("diffuse", vec![LayeredLayer::diffuse([0.8; 3])], 0),
        (
            "rough dielectric",
            vec![LayeredLayer::dielectric(1.5, 0.3)],
            0,
        ),
        (
            "coat over diffuse, map on the coat",
            vec![
                LayeredLayer::dielectric(1.5, 0.2),
                LayeredLayer::diffuse([0.8; 3]),
            ],
            0,
        ),
        (
            "coat over gold, map on the base",
            vec![LayeredLayer::dielectric(1.5, 0.1), gold],
            1,
        ),
    ]
}

#[test]
fn no_black_regions_up_to_85_degrees() {
    let dirs: Vec<[f32; 3]> = [
        (0.0, 0.0),
        (40.0, 0.0),
        (70.0, 0.0),
        (85.0, 0.0),
        (70.0, 180.0),
        (85.0, 180.0),
        (60.0, 90.0),
        (80.0, 270.0),
    ]
    .iter()
    .map(|&(t, p)| dir(t, p))
    .collect();
    for tilt in &TILTS[..4] {
        for (name, layers, at) in kinds() {
            let m = mapped(&layers, at, tilt);
            for (i, &wi) in dirs.iter().enumerate() {
                for (j, &wo) in dirs.iter().enumerate() {
                    let (f, _) = eval_mean(&m, wi, wo, 256, (i * 16 + j) as u64);
                    assert!(
                        f.iter().all(|&x| x > 0.0),
                        "{name}, tilt {tilt}: f({wi:?}, {wo:?}) = {f:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn a_white_lambertian_under_a_60_degree_map_keeps_its_energy() {
    let m = mapped(&[LayeredLayer::diffuse([1.0; 3])], 0, &TILTS[1]);
    for (k, theta) in [0.0, 30.0, 60.0, 80.0].into_iter().enumerate() {
        for phi in [0.0, 90.0, 180.0] {
            let (r, _) = albedo(&m, dir(theta, phi), 40_000, 10 + k as u64);
            let a = r.mean()[0];
            assert!(
                a >= 0.95 && a <= 1.0 + 4.0 * r.se()[0],
                "albedo at ({theta}, {phi}): {a}"
            );
        }
    }
}

#[test]
fn sample_matches_eval_under_a_tilted_map() {
    // The lone rough dielectric's eval (a walk with next events into both sides) is too noisy
    // for this check's 1% target at a test's budget; its totals are checked against the walk
    // in `a_tilted_rough_dielectric_keeps_sample_and_eval_totals_together`.
    for (name, layers, at) in kinds().into_iter().filter(|k| k.0 != "rough dielectric") {
        let m = mapped(&layers, at, &TILTS[4]);
        let wi = dir(50.0, 180.0);
        let q = Proposal::default()
            .cosine_up(0.3)
            .cosine_down(0.2)
            .lobe(0.3, proposal::mirror(wi), 0.8)
            .lobe(0.2, proposal::refracted(wi, 1.5), 0.6);
        sample_matches_eval(name, &m, wi, &q, 1_000_000, 2_200_000);
    }
}

/// The resolved interface of a one-layer material, seeded.
fn interface_of(m: &LayeredMaterial, seed: u64) -> layered::interface::Interface {
    let s = layered::stack::resolve(m, &point()).unwrap();
    s.seed(seed);
    s.interfaces[0]
}

#[test]
fn the_integral_of_eval_keeps_the_energy_too() {
    // The walk's weights are exactly 1 for a white Lambertian; its eval, integrated with the
    // exact-density sampler, must agree.
    let m = mapped(&[LayeredLayer::diffuse([1.0; 3])], 0, &TILTS[1]);
    let it = interface_of(&m, 3);
    for (k, theta) in [0.0, 60.0].into_iter().enumerate() {
        for phi in [0.0, 180.0] {
            let wi = glam::Vec3::from_array(dir(theta, phi));
            let mut r = layered::rng::Sampler::new(20 + k as u64);
            let mut acc = Acc::default();
            for _ in 0..400_000 {
                let w = it
                    .sample_exact(wi, r.next3())
                    .map_or([0.0; 3], |s| s.weight.to_array());
                acc.add(w);
            }
            let (a, se) = (acc.mean()[0], acc.se()[0]);
            assert!(se < 0.0025, "se {se}");
            assert!(
                (a - 1.0).abs() < 4.0 * se + 0.002,
                "eval albedo at ({theta}, {phi}): {a} ± {se}"
            );
        }
    }
}

#[test]
fn pdf_is_the_density_of_the_exact_sampler() {
    // Histogram of sample_exact's directions against the integral of pdf over each bin.
    let m = mapped(
        &[LayeredLayer::conductor(
            [0.2, 0.92, 1.1],
            [3.91, 2.45, 2.14],
            0.4,
        )],
        0,
        &TILTS[2],
    );
    let it = interface_of(&m, 4);
    let wi = glam::Vec3::from_array(dir(60.0, 180.0));
    let (nt, np) = (6usize, 4usize);
    let n = 300_000u64;
    let mut counts = vec![0u64; nt * np];
    let bin = |w: glam::Vec3| {
        let t = ((w.z.clamp(0.0, 1.0) * nt as f32) as usize).min(nt - 1);
        let p = (w.y.atan2(w.x).rem_euclid(std::f32::consts::TAU) / std::f32::consts::TAU
            * np as f32) as usize;
        t * np + p.min(np - 1)
    };
    let mut rng = layered::rng::Sampler::new(5);
    for _ in 0..n {
        if let Some(s) = it.sample_exact(wi, rng.next3()) {
            counts[bin(s.dir)] += 1;
        }
    }
    let mut total = 0.0;
    for k in 0..nt * np {
        let (t, p) = (k / np, k % np);
        let per = 4000;
        let mut acc = 0.0f64;
        for _ in 0..per {
            let u = rng.next2();
            let z = (t as f32 + u[0]) / nt as f32;
            let phi = std::f32::consts::TAU * (p as f32 + u[1]) / np as f32;
            let s = (1.0 - z * z).max(0.0).sqrt();
            let w = glam::Vec3::new(s * phi.cos(), s * phi.sin(), z);
            acc += it.pdf(wi, w) as f64;
        }
        let area = 2.0 * std::f64::consts::PI / (nt * np) as f64;
        let expect = acc / per as f64 * area;
        total += expect;
        let got = counts[k] as f64 / n as f64;
        let se = (expect.max(1e-6) / n as f64).sqrt();
        assert!(
            (got - expect).abs() <= 5.0 * se + 0.02 * expect + 1e-4,
            "bin {k}: histogram {got} vs pdf {expect}"
        );
    }
    // Paths that would meet p a second time are dropped: at this tilt most are.
    assert!(total > 0.05 && total <= 1.01, "pdf integrates to {total}");
    // The layered_pdf of a sample is this density.
    let s = api::sample(&m, &point(), dir(60.0, 180.0), 9).unwrap();
    if s.flags & LAYERED_SAMPLE_REFLECTION != 0 {
        let q = it.pdf(wi, glam::Vec3::from_array(s.wo));
        assert!((s.pdf - q).abs() <= 1e-4 * q);
    }
}

#[test]
fn a_tilted_rough_dielectric_keeps_sample_and_eval_totals_together() {
    let m = mapped(&[LayeredLayer::dielectric(1.5, 0.3)], 0, &TILTS[4]);
    let it = interface_of(&m, 8);
    let wi3 = dir(50.0, 180.0);
    let wi = glam::Vec3::from_array(wi3);
    let mut r = layered::rng::Sampler::new(12);
    let mut e = Acc::default();
    for _ in 0..1_000_000 {
        let w = it
            .sample_exact(wi, r.next3())
            .map_or([0.0; 3], |s| s.weight.to_array());
        e.add(w);
    }
    let (sr, st) = albedo(&m, wi3, 200_000, 13);
    let (a, b) = (e.mean()[0], sr.mean()[0] + st.mean()[0]);
    let se = (e.se()[0].powi(2) + sr.se()[0].powi(2) + st.se()[0].powi(2)).sqrt();
    assert!(se < 0.005, "se {se}");
    assert!(
        (a - b).abs() < 4.5 * se,
        "eval total {a} vs sampled {b} (se {se})"
    );
}

#[test]
fn anisotropy_keeps_its_orientation_under_a_nearly_flat_map() {
    // The micro-frame's tangent is the stack's x axis projected onto the mapped normal, so a
    // map tilted by 0.06 degrees (about y) must leave an anisotropic conductor (alpha_u 0.1
    // along x, alpha_v 0.4 along y) as it is. At these pairs the half vector leans 10-20
    // degrees towards +-y, across the tilt: the tilt changes f by 1.2-1.8e-4 (measured),
    // roughness turned by 90 degrees by a factor of about 10. eval is deterministic here (its
    // standard error is 1e-9 of f), so the tolerance is relative, 5e-4.
    static TINY: f32 = 0.06;
    let mut l = LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.1);
    l.alpha_v = LayeredParam::constant(0.4);
    let flat = material(&[l]);
    let m = mapped(&[l], 0, &TINY);
    let pairs = [
        (dir(30.0, 90.0), dir(50.0, 270.0)),
        (dir(60.0, 90.0), dir(20.0, 270.0)),
    ];
    for (k, (wi, wo)) in pairs.into_iter().enumerate() {
        let (want, _) = eval_mean(&flat, wi, wo, 1, 0);
        let (got, _) = eval_mean(&m, wi, wo, 64, 70 + k as u64);
        for c in 0..3 {
            assert!(
                (got[c] - want[c]).abs() <= 5e-4 * want[c],
                "pair {k}, channel {c}: {} under the map, {} without",
                got[c],
                want[c]
            );
        }
    }
}

/// Eval chooses which direction light enters along by reciprocity, normal-mapped stacks
/// included: traced either way, a mapped coat over a mapped metal, a coat over a mapped
/// Lambertian and a mapped rough slab in transmission (f(wi -> wo) / eta(wo)^2 = f(wo -> wi) /
/// eta(wi)^2) agree at 1% of f.
#[test]
fn normal_mapped_stacks_are_reciprocal() {
    let gold = LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.3);
    let amber = LayeredLayer::medium(0.5, [0.2, 0.6, 1.2], [0.0; 3], 0.0);
    let haze = LayeredLayer::medium(0.3, [1.0; 3], [0.8, 0.6, 0.4], 0.3);
    let coat = LayeredLayer::dielectric(1.5, 0.2);
    let mut lacquer = mapped(&[coat, amber, gold], 0, &TILTS[0]);
    lacquer.layers[2].normal_map = 1;
    let coated = mapped(
        &[coat, haze, LayeredLayer::diffuse([0.8, 0.6, 0.4])],
        2,
        &TILTS[0],
    );
    let slab = mapped(
        &[coat, haze, LayeredLayer::dielectric(1.5, 0.3)],
        0,
        &TILTS[0],
    );
    let reflection = [
        (dir(20.0, 0.0), dir(60.0, 140.0)),
        (dir(70.0, 30.0), dir(15.0, 250.0)),
    ];
    for (name, m, n) in [
        ("mapped lacquer", lacquer, 800_000),
        ("mapped base", coated, 400_000),
    ] {
        for (k, (a, b)) in reflection.iter().enumerate() {
            let ab = par_light_path(&m, *a, *b, n, 50 + k as u64);
            let ba = par_light_path(&m, *b, *a, n, 60 + k as u64);
            check_pair(
                &format!("reciprocity, {name}, pair {k}"),
                ab,
                ba,
                K,
                AGAINST_ESTIMATOR,
            );
        }
    }
    // Exterior 1 above, 1.5 below: f(a -> b) / 2.25 = f(b -> a).
    let (a, b) = (dir(30.0, 10.0), [0.2, -0.3, -0.85]);
    let (f, e) = par_light_path(&slab, a, b, 1_800_000, 70);
    let ba = par_light_path(&slab, b, a, 1_800_000, 71);
    let scaled = (f.map(|x| x / 2.25), e.map(|x| x / 2.25));
    check_pair("reciprocity, mapped slab", scaled, ba, K, AGAINST_ESTIMATOR);
}
