//! Benchmark of the batch calls against the single calls: ns per row of `layered_eval_batch`
//! (one path), `layered_sample_batch` and `layered_pdf_batch` on 1, 2 and all threads, next to
//! ns per single call; and the fixed cost of a small batch on a kept pool against building a
//! rayon pool for every call (why `src/pool.rs` keeps pools).
//!
//! `cargo bench -p layered-bench --bench batch` (about 30 s). Times are medians of 7 repetitions of wall time;
//! on a loaded machine the multi-thread rows say little.

use std::hint::black_box;
use std::ptr::{null, null_mut};
use std::time::Instant;

use layered::ffi::*;
use layered::*;

fn materials() -> Vec<(&'static str, LayeredMaterial)> {
    let mut coated = LayeredMaterial::new();
    coated.push(LayeredLayer::dielectric(1.5, 0.1));
    coated.push(LayeredLayer::diffuse([0.6, 0.4, 0.2]));
    let mut paint = LayeredMaterial::new();
    paint.push(LayeredLayer::dielectric(1.5, 0.05));
    paint.push(LayeredLayer::medium(
        0.6,
        [1.0, 2.0, 4.0],
        [0.3, 0.5, 0.95],
        0.4,
    ));
    paint.push(LayeredLayer::conductor(
        [0.2, 0.92, 1.1],
        [3.91, 2.45, 2.14],
        0.2,
    ));
    let mut conductor = LayeredMaterial::new();
    conductor.push(LayeredLayer::conductor(
        [0.2, 0.92, 1.1],
        [3.91, 2.45, 2.14],
        0.3,
    ));
    vec![
        ("coated diffuse", coated),
        ("car paint", paint),
        ("single conductor (closed form)", conductor),
    ]
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Median over 7 repetitions of the seconds `f` takes.
fn time(mut f: impl FnMut()) -> f64 {
    f();
    median(
        (0..7)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

struct Rows {
    wi: Vec<f32>,
    wo: Vec<f32>,
}

fn rows(n: usize) -> Rows {
    let d = |i: usize, k: f32| {
        let a = i as f32 * 0.618 + k;
        let z = 0.2 + 0.75 * (a * 1.7).sin().abs();
        let r = (1.0 - z * z).sqrt();
        [r * a.cos(), r * a.sin(), z]
    };
    Rows {
        wi: (0..n).flat_map(|i| d(i, 0.0)).collect(),
        wo: (0..n).flat_map(|i| d(i, 2.0)).collect(),
    }
}

fn eval_batch(m: &LayeredMaterial, r: &Rows, threads: u32, out: &mut [f32]) {
    let n = r.wi.len() / 3;
    let s = unsafe {
        layered_eval_batch(
            m,
            n,
            null(),
            black_box(r.wi.as_ptr()),
            r.wo.as_ptr(),
            1,
            1,
            threads,
            out.as_mut_ptr(),
            null_mut(),
            null_mut(),
            null_mut(),
        )
    };
    assert_eq!(s, LayeredStatus::Ok);
    black_box(out);
}

fn main() {
    let n = 20_000;
    let r = rows(n);
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    println!("batch benchmark: {n} rows, {cores} cores; ns per row (median of 7)");
    println!(
        "{:<32} {:>7} {:>9} {:>9} {:>9} {:>8}",
        "material", "call", "single", "batch 1", "batch 2", "batch 0"
    );
    let mut f = vec![0.0f32; 3 * n];
    let mut smp = vec![LayeredSample::default(); n];
    let mut pdf = vec![0.0f32; n];
    for (name, m) in materials() {
        let per = |s: f64| s * 1e9 / n as f64;
        let single = per(time(|| {
            for i in 0..n {
                let mut o = [0.0f32; 3];
                let s = unsafe {
                    layered_eval(
                        &m,
                        null(),
                        black_box(r.wi[3 * i..].as_ptr()),
                        r.wo[3 * i..].as_ptr(),
                        layered_batch_seed(1, i),
                        o.as_mut_ptr(),
                    )
                };
                assert_eq!(s, LayeredStatus::Ok);
                black_box(o);
            }
        }));
        let b = [1, 2, 0].map(|t| per(time(|| eval_batch(&m, &r, t, &mut f))));
        println!(
            "{name:<32} {:>7} {single:>9.0} {:>9.0} {:>9.0} {:>8.0}",
            "eval", b[0], b[1], b[2]
        );
        let single = per(time(|| {
            for i in 0..n {
                let mut o = LayeredSample::default();
                let s = unsafe {
                    layered_sample(
                        &m,
                        null(),
                        black_box(r.wi[3 * i..].as_ptr()),
                        i as u64,
                        &mut o,
                    )
                };
                assert_eq!(s, LayeredStatus::Ok);
                black_box(o);
            }
        }));
        let b = [1, 2, 0].map(|t| {
            per(time(|| {
                let s = unsafe {
                    layered_sample_batch(
                        &m,
                        n,
                        null(),
                        black_box(r.wi.as_ptr()),
                        1,
                        t,
                        smp.as_mut_ptr(),
                        null_mut(),
                        null_mut(),
                    )
                };
                assert_eq!(s, LayeredStatus::Ok);
            }))
        });
        println!(
            "{:<32} {:>7} {single:>9.0} {:>9.0} {:>9.0} {:>8.0}",
            "", "sample", b[0], b[1], b[2]
        );
        let single = per(time(|| {
            for i in 0..n {
                let mut o = 0.0f32;
                let s = unsafe {
                    layered_pdf(
                        &m,
                        null(),
                        black_box(r.wi[3 * i..].as_ptr()),
                        r.wo[3 * i..].as_ptr(),
                        0,
                        &mut o,
                    )
                };
                assert_eq!(s, LayeredStatus::Ok);
                black_box(o);
            }
        }));
        let b = [1, 2, 0].map(|t| {
            per(time(|| {
                let s = unsafe {
                    layered_pdf_batch(
                        &m,
                        n,
                        null(),
                        black_box(r.wi.as_ptr()),
                        r.wo.as_ptr(),
                        1,
                        t,
                        pdf.as_mut_ptr(),
                        null_mut(),
                        null_mut(),
                    )
                };
                assert_eq!(s, LayeredStatus::Ok);
            }))
        });
        println!(
            "{:<32} {:>7} {single:>9.0} {:>9.0} {:>9.0} {:>8.0}",
            "", "pdf", b[0], b[1], b[2]
        );
    }

    // The fixed cost of a small call: 16 rows of the coated diffuse material.
    let (_, m) = &materials()[0];
    let small = rows(16);
    let mut f16 = vec![0.0f32; 48];
    let reps = 2000;
    let us = |s: f64| s * 1e6 / reps as f64;
    let serial = us(time(|| {
        for _ in 0..reps {
            eval_batch(m, &small, 1, &mut f16)
        }
    }));
    let kept = us(time(|| {
        for _ in 0..reps {
            eval_batch(m, &small, 2, &mut f16)
        }
    }));
    let fresh = us(time(|| {
        for _ in 0..reps / 10 {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(2)
                .build()
                .unwrap();
            pool.install(|| eval_batch(m, &small, 1, &mut f16));
        }
    })) * 10.0;
    println!(
        "16-row eval batch, us per call: {serial:.1} on the calling thread, {kept:.1} on the \
         kept 2-thread pool, {fresh:.1} when a 2-thread pool is built for the call"
    );
}
