//! `LayeredBsdf`: a material resolved once at a shading point, then queried there. Every query
//! must give exactly (bit for bit) what its one-shot call gives at the same point and seed, on
//! every kind of stack that resolves differently (textures, partial coverage, normal maps,
//! two-sided, each estimator); the textures are looked up once per resolve; and a handle that
//! is not resolved, or whose last resolve failed, answers `LAYERED_STATUS_UNRESOLVED`, never a
//! stale result.

use std::ffi::c_void;
use std::ptr::{null, null_mut};
use std::sync::atomic::{AtomicUsize, Ordering};

use layered::bsdf::LayeredBsdf;
use layered::ffi::*;
use layered::*;

mod common;
use common::kit::*;

type S = LayeredStatus;

/// Texture ids: 1 a normal tilted with the uv, 2 an albedo, 3 a coverage, 4 a roughness; every
/// value a function of the query (so a resolve at another point gives another stack).
unsafe extern "C" fn texture(user: *mut c_void, q: *const LayeredTextureQuery, out: *mut f32) {
    (*(user as *const AtomicUsize)).fetch_add(1, Ordering::SeqCst);
    let q = &*q;
    let (u, v) = (q.uv[0], q.uv[1]);
    let t = match q.texture {
        1 => {
            let (x, y) = (0.5 * (u - 0.5), 0.4 * (v - 0.5));
            let l = (x * x + y * y + 1.0f32).sqrt();
            [x / l, y / l, 1.0 / l, 1.0]
        }
        2 => [0.2 + 0.6 * u, 0.5, 0.8 - 0.5 * v, 1.0],
        3 => [0.2 + 0.6 * v; 4],
        _ => [0.05 + 0.3 * u; 4],
    };
    for (i, x) in t.iter().enumerate() {
        *out.add(i) = *x;
    }
}

fn textured(layers: &[LayeredLayer], calls: &AtomicUsize) -> LayeredMaterial {
    let mut m = material(layers);
    m.texture_fn = Some(texture);
    m.texture_user = calls as *const AtomicUsize as *mut c_void;
    m
}

fn point(u: f32, v: f32) -> LayeredShadingPoint {
    LayeredShadingPoint {
        uv: [u, v],
        position: [u, 0.3, v],
        normal: [0.0, 0.0, 1.0],
        tangent: [1.0, 0.0, 0.0],
        primitive_id: 7,
    }
}

/// The stacks that resolve differently, each with every estimator.
fn materials(calls: &AtomicUsize) -> Vec<(String, LayeredMaterial)> {
    let base = |m: &mut LayeredMaterial| m.layers[m.num_layers as usize - 1].albedo.texture = 2;
    let mut plain = textured(&[coat(), medium(), LayeredLayer::diffuse([0.7; 3])], calls);
    base(&mut plain);
    plain.layers[0].alpha_u.texture = 4;
    plain.layers[0].alpha_v.texture = 4;
    let mut covered = textured(&[coat(), LayeredLayer::diffuse([0.7; 3])], calls);
    covered.layers[0].coverage.texture = 3;
    base(&mut covered);
    let mut mapped = textured(&[LayeredLayer::dielectric(1.5, 0.1), gold()], calls);
    mapped.layers[0].normal_map = 1;
    let mut two_sided = textured(&[coat(), gold()], calls);
    two_sided.flags |= LAYERED_FLAG_TWO_SIDED;
    let mut glass = textured(&[LayeredLayer::dielectric(1.4, 0.2), medium()], calls);
    glass.push(LayeredLayer::dielectric(1.3, 0.3));
    let mut out = Vec::new();
    for (name, m) in [
        ("textured", plain),
        ("partial coverage", covered),
        ("normal-mapped", mapped),
        ("two-sided", two_sided),
        ("transmissive", glass),
    ] {
        for (e, est) in [
            ("unidirectional", LayeredEstimator::Unidirectional),
            ("bidirectional", LayeredEstimator::Bidirectional),
            ("random_walk", LayeredEstimator::RandomWalk),
            ("approximate", LayeredEstimator::Approximate),
        ] {
            let mut m = m;
            m.estimator = est as u32;
            out.push((format!("{name}, {e}"), m));
        }
    }
    out
}

fn new_bsdf() -> *mut LayeredBsdf {
    let b = layered_bsdf_new();
    assert!(!b.is_null());
    b
}

fn resolve(b: *mut LayeredBsdf, m: &LayeredMaterial, p: &LayeredShadingPoint) -> S {
    unsafe { layered_bsdf_resolve(b, m, p) }
}

fn b_eval(b: *const LayeredBsdf, wi: [f32; 3], wo: [f32; 3], seed: u64, n: u32) -> (S, [f32; 3]) {
    let mut f = [SENTINEL; 3];
    let mut st = sentinel_stats();
    let s = unsafe {
        layered_bsdf_eval_ex(
            b,
            wi.as_ptr(),
            wo.as_ptr(),
            seed,
            n,
            f.as_mut_ptr(),
            &mut st,
        )
    };
    (s, f)
}

fn b_sample(
    b: *const LayeredBsdf,
    wi: [f32; 3],
    seed: u64,
    u: Option<[f32; 3]>,
) -> (S, LayeredSample) {
    let mut out = sentinel_sample();
    let u = u.map(|u| u.to_vec());
    let up = u.as_ref().map_or(null(), |u| u.as_ptr());
    let s = unsafe { layered_bsdf_sample_ex(b, wi.as_ptr(), seed, up, &mut out) };
    (s, out)
}

fn b_pdf(b: *const LayeredBsdf, wi: [f32; 3], wo: [f32; 3]) -> (S, f32) {
    let mut p = SENTINEL;
    let s = unsafe { layered_bsdf_pdf(b, wi.as_ptr(), wo.as_ptr(), 3, &mut p) };
    (s, p)
}

const PAIRS: [([f32; 3], [f32; 3]); 4] = [
    ([0.3, -0.2, 0.9], [-0.4, 0.1, 0.8]),
    ([0.9, 0.1, 0.2], [-0.85, 0.2, 0.15]),
    ([0.1, 0.2, 0.95], [0.3, -0.1, -0.9]),
    ([0.2, 0.4, -0.8], [-0.3, 0.2, -0.9]),
];

#[test]
fn queries_match_the_one_shot_calls_bit_for_bit() {
    let calls = AtomicUsize::new(0);
    let b = new_bsdf();
    for (name, m) in materials(&calls) {
        for (k, (u, v)) in [(0.2f32, 0.7f32), (0.8, 0.1)].into_iter().enumerate() {
            let p = point(u, v);
            assert_eq!(resolve(b, &m, &p), S::Ok, "{name}");
            for (i, &(wi, wo)) in PAIRS.iter().enumerate() {
                for seed in [1u64, 99, 12345] {
                    let at = format!("{name}, point {k}, pair {i}, seed {seed}");
                    let (s1, f1, _) = eval_ex(&m, Some(&p), wi, wo, seed, 3);
                    let (s2, f2) = b_eval(b, wi, wo, seed, 3);
                    assert_eq!((s1, bits(&f1)), (s2, bits(&f2)), "eval: {at}");
                    let (s1, s1v) = sample(&m, Some(&p), wi, seed);
                    let (s2, s2v) = b_sample(b, wi, seed, None);
                    assert_eq!(
                        (s1, sample_bits(&s1v)),
                        (s2, sample_bits(&s2v)),
                        "sample: {at}"
                    );
                    let uu = [0.3, 0.9, 0.5];
                    let mut o1 = sentinel_sample();
                    let s1 = unsafe {
                        layered_sample_ex(&m, &p, wi.as_ptr(), seed, uu.as_ptr(), &mut o1)
                    };
                    let (s2, o2) = b_sample(b, wi, seed, Some(uu));
                    assert_eq!(
                        (s1, sample_bits(&o1)),
                        (s2, sample_bits(&o2)),
                        "sample_ex: {at}"
                    );
                    let (s1, p1) = pdf(&m, Some(&p), wi, wo, seed);
                    let (s2, p2) = b_pdf(b, wi, wo);
                    assert_eq!((s1, p1.to_bits()), (s2, p2.to_bits()), "pdf: {at}");
                }
            }
        }
    }
    unsafe { layered_bsdf_free(b) };
}

#[test]
fn textures_are_looked_up_once_per_resolve() {
    let calls = AtomicUsize::new(0);
    let m = &materials(&calls)[0].1; // textured: the base albedo and the coat's two alphas
    let p = point(0.3, 0.6);
    let (wi, wo) = PAIRS[0];
    calls.store(0, Ordering::SeqCst);
    assert_eq!(eval(m, Some(&p), wi, wo, 1).0, S::Ok);
    let per_call = calls.swap(0, Ordering::SeqCst);
    assert!(per_call >= 3, "{per_call} texture calls per one-shot eval");
    let b = new_bsdf();
    assert_eq!(resolve(b, m, &p), S::Ok);
    assert_eq!(calls.swap(0, Ordering::SeqCst), per_call);
    for seed in 0..10 {
        assert_eq!(b_eval(b, wi, wo, seed, 1).0, S::Ok);
        assert_eq!(b_sample(b, wi, seed, None).0, S::Ok);
        assert_eq!(b_pdf(b, wi, wo).0, S::Ok);
    }
    assert_eq!(
        calls.load(Ordering::SeqCst),
        0,
        "queries called the texture"
    );
    unsafe { layered_bsdf_free(b) };
}

#[test]
fn the_handle_keeps_its_point_when_the_material_changes_or_goes_away() {
    let calls = AtomicUsize::new(0);
    for idx in [0, 4] {
        // textured, partial coverage
        let (name, m) = materials(&calls).swap_remove(idx);
        let p = point(0.4, 0.45);
        let (wi, wo) = PAIRS[0];
        let want = (
            eval_ex(&m, Some(&p), wi, wo, 5, 64).1,
            pdf(&m, Some(&p), wi, wo, 5).1,
        );
        let b = new_bsdf();
        {
            let mut doomed = Box::new(m);
            assert_eq!(resolve(b, &doomed, &p), S::Ok);
            doomed.layers[0].ior.value = [2.4; 3];
            doomed.num_layers = 0;
        }
        let got = (b_eval(b, wi, wo, 5, 64).1, b_pdf(b, wi, wo).1);
        assert_eq!(bits(&got.0), bits(&want.0), "{name}");
        assert_eq!(got.1.to_bits(), want.1.to_bits(), "{name}");
        unsafe { layered_bsdf_free(b) };
    }
}

#[test]
fn an_unresolved_or_failed_handle_answers_unresolved() {
    let (wi, wo) = PAIRS[0];
    let b = new_bsdf();
    let unresolved = |b: *mut LayeredBsdf| {
        let (s, f) = b_eval(b, wi, wo, 1, 1);
        assert_eq!((s, bits(&f)), (S::Unresolved, bits(&[SENTINEL; 3])));
        let (s, o) = b_sample(b, wi, 1, None);
        assert_eq!(
            (s, sample_bits(&o)),
            (S::Unresolved, sample_bits(&sentinel_sample()))
        );
        let (s, p) = b_pdf(b, wi, wo);
        assert_eq!((s, p.to_bits()), (S::Unresolved, SENTINEL.to_bits()));
    };
    unresolved(b);
    let good = material(&[coat(), gold()]);
    let p = point(0.5, 0.5);
    assert_eq!(resolve(b, &good, &p), S::Ok);
    assert_eq!(b_eval(b, wi, wo, 1, 1).0, S::Ok);
    // Each failure, from the material or the textures, leaves the handle unresolved.
    let mut bad = good;
    bad.layers[0].ior.value[0] = f32::NAN;
    let mut untextured = good;
    untextured.layers[0].alpha_u.texture = 4; // no callback
    let mut wrong_size = good;
    wrong_size.struct_size -= 4;
    for (m, status) in [
        (&bad as *const LayeredMaterial, S::InvalidValue),
        (&untextured, S::TextureMissing),
        (&wrong_size, S::StructSize),
        (null(), S::NullPointer),
    ] {
        assert_eq!(unsafe { layered_bsdf_resolve(b, m, &p) }, status);
        unresolved(b);
        assert_eq!(resolve(b, &good, &p), S::Ok);
    }
    // A NULL point is the zero point, as for the one-shot calls.
    assert_eq!(unsafe { layered_bsdf_resolve(b, &good, null()) }, S::Ok);
    assert_eq!(b_eval(b, wi, wo, 7, 1), {
        let (s, f) = eval(&good, None, wi, wo, 7);
        (s, f)
    });
    unsafe { layered_bsdf_free(b) };
}

#[test]
fn bad_arguments_get_their_one_shot_statuses() {
    let (wi, wo) = PAIRS[0];
    let b = new_bsdf();
    assert_eq!(
        resolve(b, &material(&[coat(), gold()]), &point(0.5, 0.5)),
        S::Ok
    );
    assert_eq!(b_eval(b, [0.0; 3], wo, 1, 1).0, S::InvalidDirection);
    assert_eq!(
        b_eval(b, wi, [f32::NAN, 0.0, 1.0], 1, 1).0,
        S::InvalidDirection
    );
    assert_eq!(b_eval(b, wi, wo, 1, 0).0, S::InvalidArgument);
    assert_eq!(
        b_sample(b, [f32::INFINITY, 0.0, 1.0], 1, None).0,
        S::InvalidDirection
    );
    assert_eq!(
        b_sample(b, wi, 1, Some([0.5, 1.5, 0.5])).0,
        S::InvalidArgument
    );
    assert_eq!(b_pdf(b, wi, [0.0; 3]).0, S::InvalidDirection);
    let mut f = [SENTINEL; 3];
    let mut p = SENTINEL;
    let mut o = sentinel_sample();
    unsafe {
        assert_eq!(
            layered_bsdf_eval(null(), wi.as_ptr(), wo.as_ptr(), 1, f.as_mut_ptr()),
            S::NullPointer
        );
        assert_eq!(
            layered_bsdf_eval(b, null(), wo.as_ptr(), 1, f.as_mut_ptr()),
            S::NullPointer
        );
        assert_eq!(
            layered_bsdf_eval(b, wi.as_ptr(), wo.as_ptr(), 1, null_mut()),
            S::NullPointer
        );
        assert_eq!(
            layered_bsdf_sample(null(), wi.as_ptr(), 1, &mut o),
            S::NullPointer
        );
        assert_eq!(
            layered_bsdf_sample(b, wi.as_ptr(), 1, null_mut()),
            S::NullPointer
        );
        assert_eq!(
            layered_bsdf_pdf(null(), wi.as_ptr(), wo.as_ptr(), 1, &mut p),
            S::NullPointer
        );
        assert_eq!(
            layered_bsdf_pdf(b, wi.as_ptr(), null(), 1, &mut p),
            S::NullPointer
        );
        assert_eq!(
            layered_bsdf_resolve(null_mut(), &material(&[gold()]), null()),
            S::NullPointer
        );
        layered_bsdf_free(null_mut());
        layered_bsdf_free(b);
    }
    assert_eq!(bits(&f), bits(&[SENTINEL; 3]));
    assert_eq!(p.to_bits(), SENTINEL.to_bits());
    assert_eq!(sample_bits(&o), sample_bits(&sentinel_sample()));
}

#[test]
fn one_resolved_handle_serves_many_threads() {
    let calls = AtomicUsize::new(0);
    let (_, m) = materials(&calls).swap_remove(0);
    let p = point(0.6, 0.2);
    let b = new_bsdf();
    assert_eq!(resolve(b, &m, &p), S::Ok);
    let addr = b as usize;
    let results: Vec<Vec<u32>> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..4)
            .map(|_| {
                s.spawn(move || {
                    let b = addr as *const LayeredBsdf;
                    (0..200u64)
                        .flat_map(|seed| bits(&b_eval(b, PAIRS[0].0, PAIRS[0].1, seed, 1).1))
                        .collect()
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let want: Vec<u32> = (0..200u64)
        .flat_map(|seed| bits(&eval(&m, Some(&p), PAIRS[0].0, PAIRS[0].1, seed).1))
        .collect();
    for r in results {
        assert_eq!(r, want);
    }
    unsafe { layered_bsdf_free(b) };
}
