//! `case`: one material at one direction pair, the estimators' one-path `layered_eval` calls
//! interleaved in rounds (the order turning with the round, so that a slow spell of a shared
//! machine falls on all of them alike), and per channel the mean, the relative variance of one
//! path and the efficiency 1 / (variance × CPU time per path) over the first estimator's. The
//! quick A/B measurement behind docs/benchmarks.md; `layered-bench` runs the whole bench.
//!
//! ```sh
//! cargo run --release -p layered-bench --bin case -- bench/materials/coffee_machine.json \
//!     85,0,80,180 [--paths 100000] [--rounds 8] [--estimators random_walk,unidirectional] [--seed 1]
//! ```
//!
//! The direction pair is θi,φi,θo,φo in degrees. Time is the thread's CPU time.

use std::hint::black_box;
use std::process::exit;

use layered::ffi::layered_eval;
use layered::{LayeredEstimator, LayeredMaterial, LayeredShadingPoint, LayeredStatus};
use layered_bench::clock::cpu_now;
use layered_bench::dir;
use layered_bench::load::material_from_json;

const USAGE: &str = "usage: case MATERIAL.json TI,PI,TO,PO [--paths N] [--rounds R] \
                     [--estimators a,b,...] [--seed S]";

fn fail(msg: &str) -> ! {
    eprintln!("case: {msg}\n{USAGE}");
    exit(2)
}

fn estimator(name: &str) -> LayeredEstimator {
    match name {
        "unidirectional" => LayeredEstimator::Unidirectional,
        "bidirectional" => LayeredEstimator::Bidirectional,
        "random_walk" => LayeredEstimator::RandomWalk,
        _ => fail(&format!("unknown estimator \"{name}\"")),
    }
}

fn load(path: &str) -> LayeredMaterial {
    let text = std::fs::read(path).unwrap_or_else(|e| fail(&format!("cannot read {path}: {e}")));
    material_from_json(&text).unwrap_or_else(|e| fail(&format!("{path}: {e}")))
}

/// Sums over the paths of one estimator, all rounds together, of each value less the first
/// (`shift`): a peak's value can be 1e6 times its spread, whose variance the plain sums of x
/// and x^2 would lose to cancellation.
#[derive(Default, Clone)]
struct Sums {
    n: f64,
    secs: f64,
    shift: Option<[f64; 3]>,
    s1: [f64; 3],
    s2: [f64; 3],
}

impl Sums {
    fn push(&mut self, f: [f32; 3]) {
        let x = f.map(f64::from);
        let k = *self.shift.get_or_insert(x);
        for c in 0..3 {
            let d = x[c] - k[c];
            self.s1[c] += d;
            self.s2[c] += d * d;
        }
    }
    /// Channel `c`'s mean and (unbiased) variance of one path.
    fn mean_var(&self, c: usize) -> (f64, f64) {
        let d = self.s1[c] / self.n;
        let k = self.shift.map_or(0.0, |k| k[c]);
        (
            k + d,
            (self.s2[c] / self.n - d * d) * self.n / (self.n - 1.0),
        )
    }
    /// Per channel, 1 / (variance × CPU seconds per path).
    fn efficiency(&self) -> [f64; 3] {
        std::array::from_fn(|c| 1.0 / (self.mean_var(c).1 * self.secs / self.n))
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut pos = Vec::new();
    let (mut paths, mut rounds, mut seed) = (100_000u64, 8usize, 1u64);
    let mut names = "random_walk,unidirectional".to_string();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = |flag: &str| {
            it.next()
                .cloned()
                .unwrap_or_else(|| fail(&format!("{flag} needs a value")))
        };
        let number = |flag: &str, v: String| -> u64 {
            v.parse()
                .ok()
                .filter(|&n| n > 0)
                .unwrap_or_else(|| fail(&format!("{flag}: not a positive integer: {v}")))
        };
        match a.as_str() {
            "--paths" => paths = number("--paths", value("--paths")),
            "--rounds" => rounds = number("--rounds", value("--rounds")) as usize,
            "--seed" => seed = number("--seed", value("--seed")),
            "--estimators" => names = value("--estimators"),
            "-h" | "--help" => {
                println!("{USAGE}");
                return;
            }
            f if f.starts_with("--") => fail(&format!("unknown flag {f}")),
            _ => pos.push(a.clone()),
        }
    }
    let [file, pair] = pos.as_slice() else {
        fail("needs a material file and a direction pair")
    };
    let m = load(file);
    let deg: Vec<f64> = pair
        .split(',')
        .map(|x| {
            x.parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .unwrap_or_else(|| fail(&format!("bad angle \"{x}\"")))
        })
        .collect();
    let [ti, pi, to, po] = deg.as_slice() else {
        fail("the direction pair is θi,φi,θo,φo")
    };
    let (wi, wo) = (dir(*ti, *pi), dir(*to, *po));
    let ests: Vec<(String, LayeredEstimator)> = names
        .split(',')
        .map(|n| (n.to_string(), estimator(n)))
        .collect();
    let k = ests.len();
    let mut sums = vec![Sums::default(); k];
    let p = LayeredShadingPoint::default();
    for r in 0..rounds {
        for j in 0..k {
            let e = (j + r) % k;
            let mut me = m;
            me.estimator = ests[e].1 as u32;
            // Independent streams per estimator and round.
            let mut s = layered::rng::mix64(seed ^ ((r as u64) << 32) ^ ((e as u64) << 48));
            let t0 = cpu_now();
            for _ in 0..paths {
                let mut f = [0f32; 3];
                // SAFETY: valid pointers to the material, point, directions and output.
                let st = unsafe {
                    layered_eval(
                        black_box(&me),
                        &p,
                        black_box(&wi).as_ptr(),
                        black_box(&wo).as_ptr(),
                        s,
                        f.as_mut_ptr(),
                    )
                };
                if st != LayeredStatus::Ok {
                    fail(&format!("{}: layered_eval returned {st:?}", ests[e].0));
                }
                s = s.wrapping_add(1);
                sums[e].push(f);
            }
            sums[e].secs += cpu_now() - t0;
            sums[e].n += paths as f64;
        }
    }
    let first = sums[0].efficiency();
    println!("estimator ns/path | per channel: mean, relative variance of one path, efficiency over the first");
    for (e, s) in sums.iter().enumerate() {
        let ef = s.efficiency();
        print!("{} {:.0}", ests[e].0, s.secs / s.n * 1e9);
        for c in 0..3 {
            let (mean, var) = s.mean_var(c);
            print!(
                " | {:.5e} {:.4e} {:.3}",
                mean,
                var / (mean * mean),
                ef[c] / first[c]
            );
        }
        println!();
    }
}
