//! `layered_sample_ex`: the caller supplies the uniform numbers of the walk's first decisions
//! (u[0], u[1]: the first direction; u[2]: the lobe), the rest comes from the seed.
//!
//! - NULL `u` is `layered_sample`, bit for bit; the same (seed, u) gives the same sample;
//!   out-of-range numbers are refused and leave the output untouched.
//! - Stratified numbers lower the variance of an albedo estimate (the mean sample weight) well
//!   below that of independent seeds, with the same mean (no bias): measured ratios 0.30-0.38
//!   on a black lacquer under light at 75 degrees.

use layered::ffi::*;
use layered::*;

mod common;
use common::{dir, material};

fn sample_ex(
    m: &LayeredMaterial,
    wi: [f32; 3],
    seed: u64,
    u: Option<[f32; 3]>,
) -> (LayeredStatus, LayeredSample) {
    let mut out = LayeredSample {
        weight: [-7.0; 3],
        ..Default::default()
    };
    let up = u.as_ref().map_or(std::ptr::null(), |u| u.as_ptr());
    let st = unsafe { layered_sample_ex(m, std::ptr::null(), wi.as_ptr(), seed, up, &mut out) };
    (st, out)
}

fn sample(m: &LayeredMaterial, wi: [f32; 3], seed: u64) -> LayeredSample {
    let mut out = LayeredSample::default();
    let st = unsafe { layered_sample(m, std::ptr::null(), wi.as_ptr(), seed, &mut out) };
    assert_eq!(st, LayeredStatus::Ok);
    out
}

fn bits(s: &LayeredSample) -> Vec<u32> {
    s.wo.iter()
        .chain(&s.weight)
        .chain([&s.pdf])
        .map(|x| x.to_bits())
        .chain([s.flags])
        .collect()
}

/// Black lacquer: a rough coat over an absorbing medium on a dark base. The coat's
/// reflect-or-refract choice decides most of the weight, which is what stratifying the first
/// numbers removes.
fn coated_dark() -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.5, 0.05),
        LayeredLayer::medium(0.5, [2.0, 2.0, 3.0], [0.5; 3], 0.3),
        LayeredLayer::diffuse([0.2, 0.3, 0.4]),
    ])
}

#[test]
fn null_u_is_layered_sample_and_u_is_deterministic() {
    let m = coated_dark();
    let wi = dir(40.0, 10.0);
    for seed in 0..64 {
        let (st, a) = sample_ex(&m, wi, seed, None);
        assert_eq!(st, LayeredStatus::Ok);
        assert_eq!(bits(&a), bits(&sample(&m, wi, seed)), "seed {seed}");
        let u = [0.1 + 0.01 * seed as f32, 0.9, 0.5];
        let (_, x) = sample_ex(&m, wi, seed, Some(u));
        let (_, y) = sample_ex(&m, wi, seed, Some(u));
        assert_eq!(bits(&x), bits(&y), "seed {seed}");
    }
    // The numbers decide: with u[2] = 0 the coat reflects (its Fresnel choice) into the one
    // direction u[0], u[1] pick, whatever the seed (which still plays the roulette that may end
    // the path); with u[2] = 1 light enters the stack and leaves it wherever the seed takes it.
    let exits = |u2: f32| {
        let mut v: Vec<[u32; 3]> = (0..1000)
            .map(|s| sample_ex(&m, wi, s, Some([0.3, 0.6, u2])).1)
            .filter(|x| x.flags != 0)
            .map(|x| x.wo.map(f32::to_bits))
            .collect();
        v.sort();
        v.dedup();
        v
    };
    let (mirror, inner) = (exits(0.0), exits(1.0));
    assert_eq!(mirror.len(), 1, "{mirror:?}");
    assert!(
        inner.len() > 10 && !inner.contains(&mirror[0]),
        "{}",
        inner.len()
    );
}

#[test]
fn bad_numbers_are_refused() {
    let m = coated_dark();
    let wi = dir(30.0, 0.0);
    for bad in [-1e-7, 1.000_001, f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        for k in 0..3 {
            let mut u = [0.5; 3];
            u[k] = bad;
            let (st, out) = sample_ex(&m, wi, 3, Some(u));
            assert_eq!(st, LayeredStatus::InvalidArgument, "u[{k}] = {bad}");
            assert_eq!(out.weight, [-7.0; 3], "output written on error");
        }
    }
    // NULL where a pointer is required.
    let u = [0.5f32; 3];
    let mut out = LayeredSample::default();
    use std::ptr::{null, null_mut};
    let calls = [
        unsafe { layered_sample_ex(null(), null(), wi.as_ptr(), 3, u.as_ptr(), &mut out) },
        unsafe { layered_sample_ex(&m, null(), null(), 3, u.as_ptr(), &mut out) },
        unsafe { layered_sample_ex(&m, null(), wi.as_ptr(), 3, u.as_ptr(), null_mut()) },
    ];
    assert_eq!(calls, [LayeredStatus::NullPointer; 3]);
    // 0 and 1 are accepted (1 as the largest float below 1).
    for u in [[0.0; 3], [1.0; 3]] {
        let (st, out) = sample_ex(&m, wi, 3, Some(u));
        assert_eq!(st, LayeredStatus::Ok, "{u:?}");
        assert!(out.weight.iter().all(|w| w.is_finite() && *w >= 0.0));
    }
}

/// Mean and variance (over `reps` repetitions) of an albedo estimate from `n` samples each.
fn albedo_estimates(
    m: &LayeredMaterial,
    wi: [f32; 3],
    n: u32,
    reps: u32,
    base: u64,
    stratified: bool,
) -> (f64, f64) {
    let side = (n as f64).sqrt() as u32;
    assert_eq!(side * side, n);
    let mut est = Vec::new();
    for r in 0..reps {
        let mut rng = layered::rng::Sampler::new(base ^ (0x9e37_79b9 * (r as u64 + 1)));
        // A random permutation pairs the 1-D strata of u[2] with the 2-D cells of (u[0], u[1]).
        let mut perm: Vec<u32> = (0..n).collect();
        for i in (1..n as usize).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            perm.swap(i, j);
        }
        let mut sum = 0.0f64;
        for i in 0..n {
            let seed = base + u64::from(r * n + i) * 7919;
            let u = if stratified {
                let (cx, cy) = (i % side, i / side);
                let [jx, jy, jz] = rng.next3();
                Some([
                    (cx as f32 + jx) / side as f32,
                    (cy as f32 + jy) / side as f32,
                    (perm[i as usize] as f32 + jz) / n as f32,
                ])
            } else {
                None
            };
            let (st, s) = sample_ex(m, wi, seed, u);
            assert_eq!(st, LayeredStatus::Ok);
            sum += s.weight.iter().map(|&w| f64::from(w)).sum::<f64>() / 3.0;
        }
        est.push(sum / f64::from(n));
    }
    let mean = est.iter().sum::<f64>() / est.len() as f64;
    let var = est.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (est.len() - 1) as f64;
    (mean, var)
}

/// A black lacquer: a rough coat over an almost black base, whose albedo is the coat's own
/// reflection. The first numbers choose the microfacet, hence its Fresnel factor, and the lobe;
/// stratified, they leave little variance. (Over a coloured stack the sampler's own choice of
/// lobe, `Interface::sample_entry`, already takes most of what stratifying it would: 0.86x on
/// `coated_dark` instead of 0.22x with the Fresnel choice.)
fn black_lacquer() -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.5, 0.3),
        LayeredLayer::diffuse([0.02, 0.02, 0.02]),
    ])
}

#[test]
fn stratified_numbers_lower_the_variance_of_an_albedo_estimate() {
    let m = black_lacquer();
    // Grazing-ish light: a Fresnel reflectance large enough that the first choice matters.
    let wi = dir(75.0, 25.0);
    // 10000 repetitions of 64 samples: the means' standard error is about 0.23% of the albedo,
    // so a 1% bias of either estimator would show at 4 standard errors.
    let (n, reps) = (64, 10000);
    for base in [1u64, 1_000_003] {
        let (mi, vi) = albedo_estimates(&m, wi, n, reps, base, false);
        let (ms, vs) = albedo_estimates(&m, wi, n, reps, base, true);
        let se = ((vi + vs) / f64::from(reps)).sqrt();
        let ratio = vs / vi;
        println!(
            "base {base}: albedo {mi:.5} / {ms:.5} (se {se:.1e}), variance ratio \
             stratified/independent {ratio:.3}"
        );
        assert!(
            (mi - ms).abs() < 4.0 * se && se < 0.003 * mi,
            "base {base}: independent {mi:.5}, stratified {ms:.5} (se {se:.2e})"
        );
        // Lower variance: each variance is known to about 2%, so a ratio below 0.7 is far
        // outside chance when the numbers did nothing.
        assert!(
            ratio < 0.7,
            "base {base}: variance ratio {ratio:.3} ({vs:.3e} / {vi:.3e})"
        );
    }
}
