//! Stability of the estimators where methods fail, with fixed seeds:
//!
//! - ours (unidirectional) never returns NaN, Inf or negative values, and keeps a bounded
//!   relative standard error, across every sweep of `layered-bench` (top roughness 1e-4..1,
//!   incidence angle to 89.9°, optical depth 1e-3..1e3, medium albedo to 0.999, 1..16
//!   interfaces, normal-map tilt to 85° through a texture callback); the raw estimator output is
//!   checked, before the C API maps such values to 0;
//! - the unbiased estimators (ours, GHZ18's bidirectional one and pbrt-v4's random walk) agree
//!   within 4.5σ per channel on every material of `bench/materials/` at one direction pair.
//!
//! The sweeps (parameters, values, stacks and directions) are the bench's own, from
//! `tools/layered-bench/src/sweep_set.rs`.

// Index loops over the three RGB channels.
#![allow(clippy::needless_range_loop)]

use std::path::Path;

use glam::Vec3;
use layered::rng::Sampler;
use layered::{LayeredEstimator, LayeredMaterial, LayeredShadingPoint};
use rayon::prelude::*;

mod common;

// The sweep definitions live in the bench crate, which depends on this library; a dev-dependency
// on it would build its chart crates into every test run, so this test includes the one file
// (it uses only `layered` and std) rather than the crate.
#[path = "../tools/layered-bench/src/sweep_set.rs"]
mod sweep_set;

use sweep_set::{dir, directions, point, Param, SWEEPS};

struct Point {
    what: String,
    param: Param,
    value: f64,
    m: LayeredMaterial,
    wi: [f32; 3],
    wo: [f32; 3],
}

/// Every point of every sweep in order; the incidence sweep also grazes on the exit side.
fn sweep_points() -> Vec<Point> {
    let (wi0, _) = directions();
    let mut v = Vec::new();
    for sweep in &SWEEPS {
        for (i, value) in sweep.values.iter().enumerate() {
            let (m, wi, wo) = point(sweep, i);
            v.push(Point {
                what: format!("{} {value}", sweep.name),
                param: sweep.param,
                value: *value,
                m,
                wi,
                wo,
            });
            if sweep.param == Param::Incidence {
                // Grazing on the other side too.
                v.push(Point {
                    what: format!("exitance angle (deg) {value}"),
                    param: sweep.param,
                    value: *value,
                    m,
                    wi: wi0,
                    wo: dir(*value, 135.0),
                });
            }
        }
    }
    v
}

/// Raw one-path estimates of f: (mean, standard error) per channel in f64, and the first
/// invalid value met.
fn raw_estimate(
    m: &LayeredMaterial,
    wi: [f32; 3],
    wo: [f32; 3],
    seed: u64,
    n: u32,
) -> ([f64; 3], [f64; 3], Option<[f32; 3]>) {
    let stack = layered::stack::resolve(m, &LayeredShadingPoint::default()).expect("resolve");
    let (wi, wo) = (
        Vec3::from_array(wi).normalize(),
        Vec3::from_array(wo).normalize(),
    );
    let mut rng = Sampler::new(seed);
    let (mut s, mut s2) = ([0.0f64; 3], [0.0f64; 3]);
    let mut bad = None;
    for _ in 0..n {
        let (f, _, _, _) = layered::estimator::eval(&stack, wi, wo, 1, &mut rng);
        let f = f.to_array();
        if f.iter().any(|x| !x.is_finite() || *x < 0.0) {
            bad.get_or_insert(f);
            continue;
        }
        for c in 0..3 {
            s[c] += f64::from(f[c]);
            s2[c] += f64::from(f[c]).powi(2);
        }
    }
    let k = f64::from(n);
    let mean = s.map(|x| x / k);
    let se = std::array::from_fn(|c| ((s2[c] / k - mean[c] * mean[c]).max(0.0) / (k - 1.0)).sqrt());
    (mean, se, bad)
}

#[test]
fn ours_is_finite_non_negative_and_bounded_across_the_sweeps() {
    const N: u32 = 20_000;
    // Bound on the relative standard error of N paths: a relative standard deviation of one
    // path of at most ~14. The measured worst over these sweeps is about 3 (layered-bench).
    const MAX_RSE: f64 = 0.1;
    let points = sweep_points();
    let failures: Vec<String> = points
        .par_iter()
        .enumerate()
        .filter_map(|(i, p)| {
            let m = {
                let mut m = p.m;
                m.estimator = LayeredEstimator::Unidirectional as u32;
                m
            };
            let (mean, se, bad) = raw_estimate(&m, p.wi, p.wo, 0xC0FFEE + i as u64, N);
            if let Some(b) = bad {
                return Some(format!("{}: invalid value {b:?}", p.what));
            }
            let mx = mean.iter().fold(0.0f64, |a, &b| a.max(b));
            if !mean.iter().all(|x| x.is_finite()) {
                return Some(format!("{}: non-finite mean {mean:?}", p.what));
            }
            // A strongly tilted normal map (black past 60 degrees before the microfacet-based
            // model) is a walk on the tilted facet and its mirror, each hit estimated by next
            // events on the glossy facet, and the strategies that divide by an exact density
            // use its single-scattering paths: measured 0.13 at 45, 0.19 at 75, 0.11 at 85.
            let tilted = p.param == Param::NormalMapTilt && p.value >= 45.0;
            let max_rse = if tilted {
                2.5 * MAX_RSE
            } else {
                MAX_RSE
            };
            for c in 0..3 {
                // Channels far below the others are not held to a relative bound.
                if mean[c] > 1e-3 * mx && mean[c] > 0.0 && se[c] / mean[c] > max_rse {
                    return Some(format!(
                        "{}: channel {c}: mean {:.4e}, relative standard error {:.3} over {N} paths",
                        p.what,
                        mean[c],
                        se[c] / mean[c]
                    ));
                }
            }
            None
        })
        .collect();
    assert!(
        failures.is_empty(),
        "{} of {} sweep points fail:\n{}",
        failures.len(),
        points.len(),
        failures.join("\n")
    );
}

/// The C API's result (sanitised) is finite and non-negative too, at the extreme points.
#[test]
fn ours_through_the_api_at_the_extremes() {
    for p in sweep_points() {
        for seed in 0..200u64 {
            let (f, _) =
                layered::api::eval(&p.m, &LayeredShadingPoint::default(), p.wi, p.wo, seed, 1)
                    .unwrap_or_else(|e| panic!("{}: {e:?}", p.what));
            assert!(
                f.iter().all(|x| x.is_finite() && *x >= 0.0),
                "{}: {f:?}",
                p.what
            );
        }
    }
}

fn bench_materials() -> Vec<(String, LayeredMaterial)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("bench/materials");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("bench/materials")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    assert!(
        files.len() >= 10,
        "expected the bench materials in {}",
        dir.display()
    );
    files
        .into_iter()
        .map(|f| {
            let text = std::fs::read(&f).unwrap();
            let m = layered::json::material_from_json(&text, None)
                .unwrap_or_else(|e| panic!("{}: {e:?}", f.display()));
            (f.file_stem().unwrap().to_string_lossy().to_string(), m)
        })
        .collect()
}

/// Mean and standard error per channel of one-path `api::eval` calls (f64 accumulation).
fn api_estimate(
    m: &LayeredMaterial,
    wi: [f32; 3],
    wo: [f32; 3],
    seed0: u64,
    n: u64,
) -> ([f64; 3], [f64; 3]) {
    let (mut s, mut s2) = ([0.0f64; 3], [0.0f64; 3]);
    for i in 0..n {
        let (f, _) = layered::api::eval(m, &LayeredShadingPoint::default(), wi, wo, seed0 + i, 1)
            .expect("eval");
        for c in 0..3 {
            s[c] += f64::from(f[c]);
            s2[c] += f64::from(f[c]).powi(2);
        }
    }
    let k = n as f64;
    let mean = s.map(|x| x / k);
    let se = std::array::from_fn(|c| ((s2[c] / k - mean[c] * mean[c]).max(0.0) / (k - 1.0)).sqrt());
    (mean, se)
}

fn e3(v: [f64; 3]) -> String {
    format!("[{:.4e}, {:.4e}, {:.4e}]", v[0], v[1], v[2])
}

#[test]
fn unbiased_estimators_agree_on_every_bench_material() {
    // The "oblique" pair of bench/directions.json: wi at 60°, wo at 40° on the mirror side.
    let (wi, wo) = (dir(60.0, 0.0), dir(40.0, 180.0));
    let mats = bench_materials();
    let rows: Vec<Result<String, String>> = mats
        .par_iter()
        .map(|(name, m)| {
            let mut u = *m;
            u.estimator = LayeredEstimator::Unidirectional as u32;
            let mut b = *m;
            b.estimator = LayeredEstimator::Bidirectional as u32;
            let mut w = *m;
            w.estimator = LayeredEstimator::RandomWalk as u32;
            // Seeded by the name (FNV-1a), so adding a material does not reseed the others.
            let h = name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
                (h ^ b as u64).wrapping_mul(0x1000_0000_01b3)
            });
            let seed = common::stream((h >> 24) << 40);
            let (mu, su) = api_estimate(&u, wi, wo, seed, 200_000);
            let (mb, sb) = api_estimate(&b, wi, wo, seed + (1 << 32), 60_000);
            let (mw, sw) = api_estimate(&w, wi, wo, seed + (2 << 32), 200_000);
            // 4.5 sigma: 13 materials x 3 channels at 3 sigma failed about one seed in ten.
            let mut ok = true;
            let mut z = [[0.0; 3]; 2];
            let mut detect = 0.0f64;
            for (k, (m2, s2)) in [(mb, sb), (mw, sw)].into_iter().enumerate() {
                for c in 0..3 {
                    let d = (mu[c] - m2[c]).abs();
                    let s = (su[c] * su[c] + s2[c] * s2[c]).sqrt();
                    ok &= d <= common::K * s + 1e-6 + 1e-5 * mu[c].abs().max(m2[c].abs());
                    z[k][c] = if s > 0.0 { d / s } else { 0.0 };
                    if m2[c] > 1e-3 * m2.iter().fold(0.0f64, |a, b| a.max(*b)) {
                        detect = detect.max(common::detectable(common::K, s, 1e-6, m2[c]));
                    }
                }
            }
            let zmax = z.iter().flatten().fold(0.0f64, |a, b| a.max(*b));
            common::report(&format!("bench agreement, {name}"), zmax, detect);
            // A broad agreement check at the bench's sample counts: the bias it detects per
            // material is reported (0.6-6%, up to 28% in R for the red mug, where GHZ18 is
            // noisy at the specular peak); tests/mis.rs holds the 1% agreement checks.
            let line = format!(
                "{name}: ours {} ± {}, GHZ18 {} ± {} (z {:.2?}), random walk {} ± {} (z {:.2?}), \
                 detects {:.1}%",
                e3(mu),
                e3(su),
                e3(mb),
                e3(sb),
                z[0],
                e3(mw),
                e3(sw),
                z[1],
                100.0 * detect
            );
            if ok {
                Ok(line)
            } else {
                Err(line)
            }
        })
        .collect();
    let bad: Vec<&String> = rows.iter().filter_map(|r| r.as_ref().err()).collect();
    assert!(
        bad.is_empty(),
        "{} of {} bench materials disagree beyond 4.5 sigma:\n{}",
        bad.len(),
        rows.len(),
        bad.iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>()
            .join("\n")
    );
}
