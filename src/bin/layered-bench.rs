//! `layered-bench`: speed against accuracy of the layered estimators.
//!
//! ```sh
//! cargo run --release --features bench-tools --bin layered-bench -- [--quick] [options]
//! ```
//!
//! For every material of `bench/materials/*.json` and every direction pair of
//! `bench/directions.json` it
//!
//! 1. computes a converged reference from long runs of the three unbiased estimators
//!    (unidirectional = ours; the baselines bidirectional = GHZ18 and random walk = pbrt-v4's
//!    LayeredBxDF) and checks that each baseline agrees with ours within 3σ per channel
//!    (failures are flagged loudly, on stderr and in the page);
//! 2. measures relative RMSE against time for each estimator at increasing sample counts (one
//!    `layered_eval_ex` call of N paths, repeated over independent seeds), on this one thread,
//!    and the approximate estimator's time and bias;
//! 3. computes the efficiency 1/(variance · time per sample) per RGB channel from the long runs
//!    (one-path `layered_eval` calls, as a renderer makes them);
//!
//! then runs the stability sweeps (one parameter at a time on a base stack: top roughness,
//! incidence angle, optical depth, medium albedo, number of interfaces, normal-map tilt) with
//! the raw estimator output (before the API turns NaN/Inf/negative values into 0), and, with
//! `--images DIR`, compares the equal-time renders of the C host found there against their
//! reference. Everything goes to CSV files and SVG + PNG charts under `--out` and to a markdown
//! page (`--md`). `scripts/results.sh` runs the whole thing.
//!
//! Time is the thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`), so other processes on a shared
//! machine do not inflate it.

// Index loops over the three RGB channels read better than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::hint::black_box;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::Vec3;
use layered::ffi::{layered_eval, layered_eval_ex, layered_material_from_json};
use layered::rng::Sampler;
use layered::{
    LayeredError, LayeredEstimator, LayeredEvalStats, LayeredLayer, LayeredMaterial,
    LayeredShadingPoint, LayeredStatus, LayeredTextureQuery,
};
use plotters::coord::Shift;
use plotters::prelude::*;

// ------------------------------------------------------------------------------------ setup

const ESTIMATORS: [(LayeredEstimator, &str); 4] = [
    (LayeredEstimator::Unidirectional, "unidirectional"),
    (LayeredEstimator::Bidirectional, "bidirectional"),
    (LayeredEstimator::RandomWalk, "random_walk"),
    (LayeredEstimator::Approximate, "approximate"),
];
const UNI: usize = 0;
const BI: usize = 1;
const RW: usize = 2;
const APPROX: usize = 3;
/// The unbiased (Monte Carlo) estimators, and the baselines ours is compared against.
const MC: [usize; 3] = [UNI, BI, RW];
const BASELINES: [usize; 2] = [BI, RW];
/// Short names of the estimators in tables.
const SHORT: [&str; 4] = ["ours", "GHZ18", "RW", "approx."];

/// Knobs of one run.
#[derive(Clone, Debug)]
struct Config {
    quick: bool,
    /// Factor on the CPU seconds of the long runs, curves and sweep references (`--scale`).
    scale: f64,
    /// CPU seconds of each long run (reference and efficiency), per estimator and case.
    long_secs: f64,
    /// CPU seconds of the RMSE-vs-time curve, per estimator and case.
    curve_secs: f64,
    /// Independent repetitions per sample count.
    reps: usize,
    /// Sample counts of the curves (cut where the curve budget ends).
    counts: Vec<u32>,
    /// Sweeps: CPU seconds of each reference run and of the fixed time budget.
    sweep_ref_secs: f64,
    sweep_budget_secs: f64,
    materials: PathBuf,
    directions: PathBuf,
    out: PathBuf,
    md: Option<PathBuf>,
    images: Option<PathBuf>,
    only: Option<String>,
    skip_sweeps: bool,
    font: Option<PathBuf>,
}

fn usage() -> ! {
    eprintln!(
        "usage: layered-bench [--quick] [--scale X] [--out DIR] [--md FILE] [--images DIR] [--only SUBSTR]\n\
         \x20                    [--materials DIR] [--directions FILE] [--skip-sweeps] [--font TTF]\n\
         \n\
         Speed against accuracy of the layered estimators: references with the 3-sigma agreement\n\
         check, relative RMSE against time, efficiency per channel, a Table-1 summary, stability\n\
         sweeps, and (with --images) the image-space comparison of the C host's renders.\n\
         Defaults: --out docs/results, --materials bench/materials, --directions bench/directions.json"
    );
    std::process::exit(1)
}

fn parse_args() -> Config {
    let mut c = Config {
        quick: false,
        long_secs: 2.0,
        curve_secs: 1.2,
        reps: 24,
        counts: vec![1, 4, 16, 64, 256, 1024, 4096, 16384],
        sweep_ref_secs: 0.4,
        sweep_budget_secs: 0.02,
        materials: "bench/materials".into(),
        directions: "bench/directions.json".into(),
        out: "docs/results".into(),
        md: None,
        images: None,
        only: None,
        skip_sweeps: false,
        font: None,
        scale: 1.0,
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().unwrap_or_else(|| usage());
        match a.as_str() {
            "--quick" => c.quick = true,
            "--out" => c.out = val().into(),
            "--md" => c.md = Some(val().into()),
            "--images" => c.images = Some(val().into()),
            "--only" => c.only = Some(val()),
            "--materials" => c.materials = val().into(),
            "--directions" => c.directions = val().into(),
            "--font" => c.font = Some(val().into()),
            "--skip-sweeps" => c.skip_sweeps = true,
            "--scale" => c.scale = val().parse().unwrap_or_else(|_| usage()),
            _ => usage(),
        }
    }
    if c.scale.is_nan() || c.scale <= 0.0 {
        usage();
    }
    c.long_secs *= c.scale;
    c.curve_secs *= c.scale;
    c.sweep_ref_secs *= c.scale;
    if c.quick {
        c.long_secs = 0.08;
        c.curve_secs = 0.1;
        c.reps = 8;
        c.counts = vec![1, 4, 16, 64, 256, 1024];
        c.sweep_ref_secs = 0.05;
        c.sweep_budget_secs = 0.005;
    }
    c
}

/// CPU time of the calling thread in seconds (wall time where the clock is missing).
#[cfg(all(target_os = "linux", target_pointer_width = "64"))]
fn cpu_now() -> f64 {
    #[repr(C)]
    struct Timespec {
        tv_sec: i64,
        tv_nsec: i64,
    }
    extern "C" {
        fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
    }
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut ts = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec (64-bit Linux layout).
    if unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) } == 0 {
        ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
    } else {
        wall_now()
    }
}

#[cfg(not(all(target_os = "linux", target_pointer_width = "64")))]
fn cpu_now() -> f64 {
    wall_now()
}

fn wall_now() -> f64 {
    use std::sync::OnceLock;
    static T0: OnceLock<Instant> = OnceLock::new();
    T0.get_or_init(Instant::now).elapsed().as_secs_f64()
}

/// Unit direction at polar angle `theta` and azimuth `phi` (degrees).
fn dir(theta: f64, phi: f64) -> [f32; 3] {
    let (t, p) = (theta.to_radians(), phi.to_radians());
    [
        (t.sin() * p.cos()) as f32,
        (t.sin() * p.sin()) as f32,
        t.cos() as f32,
    ]
}

#[derive(Clone, Debug)]
struct Pair {
    name: String,
    wi: [f32; 3],
    wo: [f32; 3],
    /// (theta, phi) in degrees, for the tables.
    wi_deg: [f64; 2],
    wo_deg: [f64; 2],
}

fn load_pairs(path: &Path) -> Vec<Pair> {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let doc: serde_json::Value = serde_json::from_str(&text).expect("directions: bad JSON");
    let angle = |v: &serde_json::Value| -> [f64; 2] {
        let a = v.as_array().expect("directions: [theta, phi]");
        [a[0].as_f64().unwrap(), a[1].as_f64().unwrap()]
    };
    doc["pairs"]
        .as_array()
        .expect("directions: \"pairs\" array")
        .iter()
        .map(|p| {
            let (wi, wo) = (angle(&p["wi"]), angle(&p["wo"]));
            Pair {
                name: p["name"].as_str().unwrap().to_string(),
                wi: dir(wi[0], wi[1]),
                wo: dir(wo[0], wo[1]),
                wi_deg: wi,
                wo_deg: wo,
            }
        })
        .collect()
}

struct Material {
    name: String,
    file: String,
    m: LayeredMaterial,
    summary: String,
}

fn load_materials(dir: &Path, only: Option<&str>) -> Vec<Material> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    let mut out = Vec::new();
    for f in files {
        let name = f.file_stem().unwrap().to_string_lossy().to_string();
        if only.is_some_and(|o| !name.contains(o)) {
            continue;
        }
        let text = std::fs::read(&f).unwrap();
        let mut m = LayeredMaterial::new();
        let mut err = LayeredError::default();
        // SAFETY: valid buffer and length, NULL name, valid outputs.
        let st = unsafe {
            layered_material_from_json(
                text.as_ptr().cast(),
                text.len(),
                std::ptr::null(),
                &mut m,
                &mut err,
            )
        };
        if st != LayeredStatus::Ok {
            let msg: Vec<u8> = err
                .message
                .iter()
                .take_while(|&&c| c != 0)
                .map(|&c| c as u8)
                .collect();
            panic!("{}: {}", f.display(), String::from_utf8_lossy(&msg));
        }
        out.push(Material {
            summary: describe(&m),
            name,
            file: f.to_string_lossy().to_string(),
            m,
        });
    }
    out
}

/// One line per stack: "dielectric 1.5 a0.001 / medium t1 s[..] a[..] / diffuse [..]".
fn describe(m: &LayeredMaterial) -> String {
    let v3 = |v: [f32; 3]| {
        if v[0] == v[1] && v[1] == v[2] {
            format!("{}", v[0])
        } else {
            format!("({}, {}, {})", v[0], v[1], v[2])
        }
    };
    (0..m.num_layers as usize)
        .map(|i| {
            let l = &m.layers[i];
            match l.kind {
                0 => "null".to_string(),
                1 => format!("dielectric η {} α {}", l.ior.value[0], l.alpha_u.value[0]),
                2 => format!(
                    "conductor η {} k {} α {}",
                    v3(l.eta.value),
                    v3(l.k.value),
                    l.alpha_u.value[0]
                ),
                3 => format!("diffuse {}", v3(l.albedo.value)),
                _ if layered::validate::is_sggx(l) => format!(
                    "SGGX medium d {} σt {} albedo {} S diag {} off {}",
                    l.thickness.value[0],
                    v3(l.sigma_t.value),
                    v3(l.albedo.value),
                    v3(l.sggx_diag.value),
                    v3(l.sggx_offdiag.value)
                ),
                _ => format!(
                    "medium d {} σt {} albedo {} g {}",
                    l.thickness.value[0],
                    v3(l.sigma_t.value),
                    v3(l.albedo.value),
                    l.g.value[0]
                ),
            }
        })
        .collect::<Vec<_>>()
        .join(" / ")
}

fn with_estimator(m: &LayeredMaterial, e: LayeredEstimator) -> LayeredMaterial {
    let mut m = *m;
    m.estimator = e as u32;
    m
}

// ------------------------------------------------------------------------- measurements

/// Mean, variance and cost of one-path estimates.
#[derive(Clone, Copy, Debug, Default)]
struct Stats {
    n: u64,
    mean: [f64; 3],
    m2: [f64; 3],
    secs: f64,
    zeros: u64,
    nan: u64,
    inf: u64,
    neg: u64,
}

impl Stats {
    fn push(&mut self, f: [f32; 3]) {
        let bad_nan = f.iter().any(|x| x.is_nan());
        let bad_inf = f.iter().any(|x| x.is_infinite());
        let bad_neg = f.iter().any(|&x| x < 0.0);
        self.nan += bad_nan as u64;
        self.inf += bad_inf as u64;
        self.neg += bad_neg as u64;
        self.zeros += (f == [0.0; 3]) as u64;
        // Non-finite values are counted, not averaged (they would poison every number).
        let x: [f64; 3] = if bad_nan || bad_inf {
            [0.0; 3]
        } else {
            f.map(f64::from)
        };
        self.n += 1;
        let k = self.n as f64;
        for c in 0..3 {
            let d = x[c] - self.mean[c];
            self.mean[c] += d / k;
            self.m2[c] += d * (x[c] - self.mean[c]);
        }
    }
    /// Per-sample variance per channel.
    fn var(&self) -> [f64; 3] {
        self.m2.map(|v| v / (self.n.max(2) - 1) as f64)
    }
    /// Standard error of the mean per channel.
    fn se(&self) -> [f64; 3] {
        self.var().map(|v| (v / self.n.max(1) as f64).sqrt())
    }
    fn secs_per_sample(&self) -> f64 {
        self.secs / self.n.max(1) as f64
    }
    fn invalid(&self) -> u64 {
        self.nan + self.inf + self.neg
    }
}

/// Denominator of relative errors per channel: the reference, floored at 1e-3 of its largest
/// channel (a channel that is practically black would otherwise dominate) and at 1e-6
/// (a black reference: any non-zero estimate there is a large error).
fn rel_den(r: [f64; 3]) -> [f64; 3] {
    let mx = r.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    r.map(|x| x.abs().max(1e-3 * mx).max(1e-6))
}

/// Relative per-sample variance, averaged over channels.
fn rel_var(var: [f64; 3], r: [f64; 3]) -> f64 {
    let d = rel_den(r);
    (0..3).map(|c| var[c] / (d[c] * d[c])).sum::<f64>() / 3.0
}

/// Relative squared error of an estimate, averaged over channels.
fn rel_sq_err(f: [f64; 3], r: [f64; 3]) -> f64 {
    let d = rel_den(r);
    (0..3).map(|c| ((f[c] - r[c]) / d[c]).powi(2)).sum::<f64>() / 3.0
}

fn eval1(
    m: &LayeredMaterial,
    wi: &[f32; 3],
    wo: &[f32; 3],
    seed: u64,
) -> Result<[f32; 3], LayeredStatus> {
    let p = LayeredShadingPoint::default();
    let mut f = [0.0f32; 3];
    // SAFETY: valid pointers to the material, point, directions and output.
    let s = unsafe {
        layered_eval(
            black_box(m),
            &p,
            black_box(wi).as_ptr(),
            black_box(wo).as_ptr(),
            seed,
            f.as_mut_ptr(),
        )
    };
    if s == LayeredStatus::Ok {
        Ok(black_box(f))
    } else {
        Err(s)
    }
}

fn eval_n(
    m: &LayeredMaterial,
    wi: &[f32; 3],
    wo: &[f32; 3],
    seed: u64,
    n: u32,
) -> Result<[f32; 3], LayeredStatus> {
    let p = LayeredShadingPoint::default();
    let mut f = [0.0f32; 3];
    let mut st = LayeredEvalStats::default();
    // SAFETY: valid pointers to the material, point, directions and outputs.
    let s = unsafe {
        layered_eval_ex(
            black_box(m),
            &p,
            black_box(wi).as_ptr(),
            black_box(wo).as_ptr(),
            seed,
            n,
            f.as_mut_ptr(),
            &mut st,
        )
    };
    if s == LayeredStatus::Ok {
        Ok(black_box(f))
    } else {
        Err(s)
    }
}

/// One-path `layered_eval` calls with consecutive seeds until `secs` of CPU time are used
/// (at least `min_n` calls, at most `max_n`).
fn long_run(
    m: &LayeredMaterial,
    wi: &[f32; 3],
    wo: &[f32; 3],
    seed0: u64,
    secs: f64,
    min_n: u64,
    max_n: u64,
) -> Result<Stats, LayeredStatus> {
    let mut s = Stats::default();
    let t0 = cpu_now();
    let mut seed = seed0;
    loop {
        for _ in 0..64 {
            s.push(eval1(m, wi, wo, seed)?);
            seed += 1;
        }
        let t = cpu_now() - t0;
        if (t >= secs && s.n >= min_n) || s.n >= max_n {
            s.secs = t;
            return Ok(s);
        }
    }
}

/// Whether an estimator runs at all on a material (the others may still be being written:
/// their calls come back as LAYERED_STATUS_INTERNAL).
fn available(m: &LayeredMaterial, pair: &Pair) -> Result<(), LayeredStatus> {
    eval1(m, &pair.wi, &pair.wo, 1).map(|_| ())
}

#[derive(Clone, Debug)]
struct CurvePoint {
    n: u32,
    /// CPU seconds per estimate (one call of n paths).
    secs: f64,
    /// Relative MSE against the reference, averaged over channels and repetitions.
    rel_mse: f64,
}

fn curve(
    cfg: &Config,
    m: &LayeredMaterial,
    pair: &Pair,
    reference: [f64; 3],
    seed0: u64,
    max_n: u32,
) -> Result<Vec<CurvePoint>, LayeredStatus> {
    let mut out = Vec::new();
    let mut seed = seed0;
    for &n in cfg.counts.iter().filter(|&&n| n <= max_n) {
        let mut se = 0.0;
        let t0 = cpu_now();
        let mut fs = Vec::with_capacity(cfg.reps);
        for _ in 0..cfg.reps {
            fs.push(eval_n(m, &pair.wi, &pair.wo, seed, n)?);
            seed += 1 << 32;
        }
        let secs = (cpu_now() - t0) / cfg.reps as f64;
        for f in fs {
            se += rel_sq_err(f.map(f64::from), reference);
        }
        out.push(CurvePoint {
            n,
            secs,
            rel_mse: se / cfg.reps as f64,
        });
    }
    Ok(out)
}

#[derive(Clone, Debug, Default)]
struct Approx {
    f: [f64; 3],
    secs: f64,
}

fn approx_run(m: &LayeredMaterial, pair: &Pair, secs: f64) -> Result<Approx, LayeredStatus> {
    let f = eval1(m, &pair.wi, &pair.wo, 0)?;
    let t0 = cpu_now();
    let mut n = 0u64;
    while cpu_now() - t0 < secs || n < 64 {
        for _ in 0..64 {
            eval1(m, &pair.wi, &pair.wo, n)?;
            n += 1;
        }
    }
    Ok(Approx {
        f: f.map(f64::from),
        secs: (cpu_now() - t0) / n as f64,
    })
}

// ----------------------------------------------------------------------- material cases

#[derive(Clone, Debug)]
struct Case {
    material: String,
    pair: Pair,
    /// Long runs per Monte Carlo estimator (uni, bi, rw); None when the estimator failed.
    long: [Option<Stats>; 3],
    /// Status of a failed estimator, per estimator.
    failed: [Option<LayeredStatus>; 4],
    reference: [f64; 3],
    reference_se: [f64; 3],
    /// Per baseline b: |uni - b| / sqrt(se_u^2 + se_b^2) per channel (None at UNI).
    z: [Option<[f64; 3]>; 3],
    agree: Option<bool>,
    curves: [Vec<CurvePoint>; 3],
    approx: Option<Approx>,
}

impl Case {
    /// Per-channel efficiency 1/(var * s per sample) of uni or bi.
    fn eff(&self, e: usize) -> Option<[f64; 3]> {
        let s = self.long[e].as_ref()?;
        let t = s.secs_per_sample();
        Some(s.var().map(|v| 1.0 / (v * t)))
    }
    /// Ours over baseline `e` per channel (inf when ours has zero variance and theirs does not).
    fn eff_ratio(&self, e: usize) -> Option<[f64; 3]> {
        let (u, b) = (self.long[UNI].as_ref()?, self.long[e].as_ref()?);
        let (vu, vb) = (u.var(), b.var());
        let (tu, tb) = (u.secs_per_sample(), b.secs_per_sample());
        Some(std::array::from_fn(|c| {
            if vu[c] == 0.0 && vb[c] == 0.0 {
                f64::NAN
            } else {
                (vb[c] * tb) / (vu[c] * tu)
            }
        }))
    }
    /// Ours over the better baseline per channel (the issue-9 target: at least 1 everywhere).
    fn eff_ratio_best(&self) -> Option<[f64; 3]> {
        let r: Vec<[f64; 3]> = BASELINES
            .iter()
            .filter_map(|&e| self.eff_ratio(e))
            .collect();
        if r.len() < BASELINES.len() {
            return None;
        }
        Some(std::array::from_fn(|c| {
            r.iter().map(|x| x[c]).fold(f64::INFINITY, f64::min)
        }))
    }
    /// CPU time per path of baseline `e` over ours.
    fn cost_ratio(&self, e: usize) -> Option<f64> {
        Some(self.long[e].as_ref()?.secs_per_sample() / self.long[UNI].as_ref()?.secs_per_sample())
    }
    fn approx_bias(&self) -> Option<f64> {
        self.approx
            .as_ref()
            .map(|a| rel_sq_err(a.f, self.reference).sqrt())
    }
}

/// Agreement within 3 sigma per channel, plus a tiny tolerance for f32 rounding.
fn agreement(u: &Stats, b: &Stats) -> ([f64; 3], bool) {
    let (su, sb) = (u.se(), b.se());
    let mut ok = true;
    let z = std::array::from_fn(|c| {
        let d = (u.mean[c] - b.mean[c]).abs();
        let s = (su[c] * su[c] + sb[c] * sb[c]).sqrt();
        let tol = 1e-6 + 1e-5 * u.mean[c].abs().max(b.mean[c].abs());
        ok &= d <= 3.0 * s + tol;
        if s > 0.0 {
            d / s
        } else if d <= tol {
            0.0
        } else {
            f64::INFINITY
        }
    });
    (z, ok)
}

/// Inverse-variance combination of runs per channel (a run with zero variance, i.e. exact,
/// wins outright): the reference and its standard error.
fn combine(runs: &[&Stats]) -> ([f64; 3], [f64; 3]) {
    let (mut r, mut se) = ([0.0; 3], [0.0; 3]);
    for c in 0..3 {
        let exact = runs.iter().find(|s| s.se()[c] == 0.0);
        let w: Vec<f64> = runs.iter().map(|s| 1.0 / s.se()[c].powi(2)).collect();
        let sum: f64 = w.iter().sum();
        if let Some(s) = exact {
            r[c] = s.mean[c];
        } else if sum.is_finite() && sum > 0.0 {
            r[c] = runs.iter().zip(&w).map(|(s, w)| w * s.mean[c]).sum::<f64>() / sum;
            se[c] = (1.0 / sum).sqrt();
        } else if let Some(s) = runs.first() {
            r[c] = s.mean[c];
            se[c] = s.se()[c];
        }
    }
    (r, se)
}

fn run_material(cfg: &Config, mat: &Material, pairs: &[Pair], seed_base: u64) -> Vec<Case> {
    let ms: Vec<LayeredMaterial> = ESTIMATORS
        .iter()
        .map(|&(e, _)| with_estimator(&mat.m, e))
        .collect();
    let mut cases = Vec::new();
    // Long runs first: they give the references and the cost per sample for the curves.
    for (pi, pair) in pairs.iter().enumerate() {
        let mut case = Case {
            material: mat.name.clone(),
            pair: pair.clone(),
            long: [None, None, None],
            failed: [None; 4],
            reference: [0.0; 3],
            reference_se: [0.0; 3],
            z: [None; 3],
            agree: None,
            curves: [Vec::new(), Vec::new(), Vec::new()],
            approx: None,
        };
        for e in MC {
            let seed = seed_base + ((pi as u64) << 40) + ((e as u64) << 36);
            match available(&ms[e], pair).and_then(|_| {
                long_run(
                    &ms[e],
                    &pair.wi,
                    &pair.wo,
                    seed,
                    cfg.long_secs,
                    1000,
                    u64::MAX,
                )
            }) {
                Ok(s) => case.long[e] = Some(s),
                Err(st) => case.failed[e] = Some(st),
            }
        }
        // Reference: inverse-variance combination of the long runs, per channel.
        let runs: Vec<&Stats> = case.long.iter().flatten().collect();
        (case.reference, case.reference_se) = combine(&runs);
        if let Some(u) = &case.long[UNI] {
            for b in BASELINES {
                let Some(s) = &case.long[b] else {
                    continue;
                };
                let (z, ok) = agreement(u, s);
                case.z[b] = Some(z);
                case.agree = Some(case.agree.unwrap_or(true) && ok);
                if !ok {
                    eprintln!(
                        "!!! AGREEMENT FAILURE: {} / {}: unidirectional {:?} ± {:?}, {} {:?} ± {:?}, z = {:?}",
                        mat.name,
                        pair.name,
                        u.mean,
                        u.se(),
                        ESTIMATORS[b].1,
                        s.mean,
                        s.se(),
                        z
                    );
                }
            }
        }
        cases.push(case);
    }
    // Curves: the largest N whose repetitions fit the curve budget, judged on the slowest pair.
    for e in MC {
        let t = cases
            .iter()
            .filter_map(|c| c.long[e].as_ref().map(Stats::secs_per_sample))
            .fold(0.0f64, f64::max);
        if t == 0.0 {
            continue;
        }
        let max_n = cfg
            .counts
            .iter()
            .copied()
            .take_while(|&n| (n as f64 * 4.0 / 3.0) * cfg.reps as f64 * t <= cfg.curve_secs)
            .last()
            .unwrap_or(cfg.counts[0]);
        for (pi, case) in cases.iter_mut().enumerate() {
            if case.long[e].is_none() {
                continue;
            }
            let seed = seed_base + ((pi as u64) << 40) + ((e as u64) << 36) + (1 << 35);
            match curve(cfg, &ms[e], &case.pair, case.reference, seed, max_n) {
                Ok(c) => case.curves[e] = c,
                Err(st) => case.failed[e] = Some(st),
            }
        }
    }
    for case in &mut cases {
        match available(&ms[APPROX], &case.pair).and_then(|_| {
            approx_run(
                &ms[APPROX],
                &case.pair,
                if cfg.quick { 0.002 } else { 0.02 },
            )
        }) {
            Ok(a) => case.approx = Some(a),
            Err(st) => case.failed[APPROX] = Some(st),
        }
    }
    cases
}

/// Mean curve of a material over its direction pairs (an "image" of the pairs): at each N the
/// mean time and the mean relative MSE, for the sample counts every pair has.
fn material_curve(cases: &[&Case], e: usize) -> Vec<CurvePoint> {
    let Some(first) = cases.first() else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for p in &first.curves[e] {
        let pts: Vec<&CurvePoint> = cases
            .iter()
            .filter_map(|c| c.curves[e].iter().find(|q| q.n == p.n))
            .collect();
        if pts.len() != cases.len() {
            continue;
        }
        let k = pts.len() as f64;
        out.push(CurvePoint {
            n: p.n,
            secs: pts.iter().map(|q| q.secs).sum::<f64>() / k,
            rel_mse: pts.iter().map(|q| q.rel_mse).sum::<f64>() / k,
        });
    }
    out
}

/// log-log interpolation of y(x) through the points (sorted by x); outside their range the
/// nearest end is extended with slope `slope`.
fn loglog_interp(pts: &[(f64, f64)], x: f64, slope: f64) -> f64 {
    let lx = x.ln();
    let l: Vec<(f64, f64)> = pts
        .iter()
        .filter(|p| p.0 > 0.0 && p.1 > 0.0)
        .map(|p| (p.0.ln(), p.1.ln()))
        .collect();
    if l.is_empty() {
        return f64::NAN;
    }
    if lx <= l[0].0 {
        return (l[0].1 + slope * (lx - l[0].0)).exp();
    }
    let last = l[l.len() - 1];
    if lx >= last.0 {
        return (last.1 + slope * (lx - last.0)).exp();
    }
    for w in l.windows(2) {
        if lx >= w[0].0 && lx <= w[1].0 {
            let t = (lx - w[0].0) / (w[1].0 - w[0].0).max(1e-300);
            return (w[0].1 + t * (w[1].1 - w[0].1)).exp();
        }
    }
    f64::NAN
}

/// Table-1 row of a material against one baseline.
#[derive(Clone, Debug, Default)]
struct Table1 {
    material: String,
    baseline: usize,
    target_secs: f64,
    ours_n: u32,
    base_n_equal_time: f64,
    /// MSE(baseline) / MSE(ours) at the target time.
    mse_ratio: f64,
    /// Cost per sample baseline / ours (mean over pairs).
    per_sample: f64,
    /// Time the baseline needs for ours' MSE at the target time, and the ratio.
    base_secs_equal_quality: f64,
    base_n_equal_quality: f64,
    speedup: f64,
}

fn table1(material: &str, cases: &[&Case], base: usize) -> Option<Table1> {
    let (u, b) = (material_curve(cases, UNI), material_curve(cases, base));
    if u.is_empty() || b.is_empty() {
        return None;
    }
    // Target: ours at its largest measured N (like the paper's spp at the target time).
    let top = u.last()?;
    let t = top.secs;
    let mu: Vec<(f64, f64)> = u.iter().map(|p| (p.secs, p.rel_mse)).collect();
    let mb: Vec<(f64, f64)> = b.iter().map(|p| (p.secs, p.rel_mse)).collect();
    let mse_u = loglog_interp(&mu, t, -1.0);
    let mse_b = loglog_interp(&mb, t, -1.0);
    // Inverse: time at which the baseline reaches mse_u (MSE falls with time: flip the axes).
    let inv: Vec<(f64, f64)> = {
        let mut v: Vec<(f64, f64)> = b.iter().map(|p| (p.rel_mse, p.secs)).collect();
        v.sort_by(|a, c| a.0.total_cmp(&c.0));
        v
    };
    let tb = loglog_interp(&inv, mse_u, -1.0);
    let per_sample = |e: usize| -> f64 {
        cases
            .iter()
            .filter_map(|c| c.long[e].map(|s| s.secs_per_sample()))
            .sum::<f64>()
    };
    let per_b_call = b.last().map(|p| p.secs / p.n as f64).unwrap_or(f64::NAN);
    Some(Table1 {
        material: material.to_string(),
        baseline: base,
        target_secs: t,
        ours_n: top.n,
        base_n_equal_time: t / per_b_call,
        mse_ratio: mse_b / mse_u,
        per_sample: per_sample(base) / per_sample(UNI),
        base_secs_equal_quality: tb,
        base_n_equal_quality: tb / per_b_call,
        speedup: tb / t,
    })
}

// ---------------------------------------------------------------------------- sweeps

/// Texture callback of the normal-map sweep: a fixed normal tilted by `*user` degrees about y.
unsafe extern "C" fn tilted_normal(
    user: *mut std::ffi::c_void,
    _q: *const LayeredTextureQuery,
    out: *mut f32,
) {
    let deg = *(user as *const f32);
    let t = deg.to_radians();
    *out = t.sin();
    *out.add(1) = 0.0;
    *out.add(2) = t.cos();
    *out.add(3) = 1.0;
}

const CU_ETA: [f32; 3] = [0.2, 0.924, 1.102];
const CU_K: [f32; 3] = [3.912, 2.452, 2.142];

/// The sweeps' base stack: rough coat (α 0.1) over a scattering medium (τ 1, albedo 0.8, g 0.3)
/// over a rough copper base (α 0.1).
fn sweep_base(alpha: f32, sigma_t: f32, albedo: f32, interfaces: usize) -> LayeredMaterial {
    let mut m = LayeredMaterial::new();
    if interfaces <= 1 {
        m.push(LayeredLayer::conductor(CU_ETA, CU_K, 0.1));
        return m;
    }
    m.push(LayeredLayer::dielectric(1.5, alpha));
    for i in 0..interfaces - 1 {
        let d = if interfaces == 2 { 1.0 } else { 0.5 };
        m.push(LayeredLayer::medium(d, [sigma_t; 3], [albedo; 3], 0.3));
        if i + 2 < interfaces {
            // Alternate IORs so that no interface is index-matched (and reduced away).
            m.push(LayeredLayer::dielectric(
                if i % 2 == 0 { 1.3 } else { 1.5 },
                0.1,
            ));
        }
    }
    m.push(LayeredLayer::conductor(CU_ETA, CU_K, 0.1));
    m
}

#[derive(Clone, Debug)]
struct SweepPoint {
    sweep: &'static str,
    value: f64,
    reference: [f64; 3],
    /// Per estimator: fixed-budget statistics (raw estimator output), or the failure.
    runs: [Result<Stats, String>; 4],
}

impl SweepPoint {
    /// Expected relative RMSE at the fixed budget (unbiased: from the budget run's variance),
    /// or the bias for the approximate estimator.
    fn error(&self, e: usize) -> Option<f64> {
        let s = self.runs[e].as_ref().ok()?;
        if e == APPROX {
            return Some(rel_sq_err(s.mean, self.reference).sqrt());
        }
        Some((rel_var(s.var(), self.reference) / s.n.max(1) as f64).sqrt())
    }
    /// Realised relative error of the budget run against the reference.
    fn realised(&self, e: usize) -> Option<f64> {
        let s = self.runs[e].as_ref().ok()?;
        Some(rel_sq_err(s.mean, self.reference).sqrt())
    }
}

/// Raw one-path estimates (before the API's sanitising) from the resolved stack, for `secs`
/// of CPU time; a panic (an estimator not written yet) becomes an error.
fn raw_run(
    m: &LayeredMaterial,
    wi: [f32; 3],
    wo: [f32; 3],
    seed: u64,
    secs: f64,
    min_n: u64,
) -> Result<Stats, String> {
    let p = LayeredShadingPoint::default();
    let stack = layered::stack::resolve(m, &p).map_err(|s| format!("{s:?}"))?;
    let (wi, wo) = (
        Vec3::from_array(wi).normalize(),
        Vec3::from_array(wo).normalize(),
    );
    catch_unwind(AssertUnwindSafe(|| {
        let mut rng = Sampler::new(seed);
        let mut s = Stats::default();
        let t0 = cpu_now();
        loop {
            for _ in 0..32 {
                let (f, _, _, _) = layered::estimator::eval(&stack, wi, wo, 1, &mut rng);
                s.push(black_box(f).to_array());
            }
            let t = cpu_now() - t0;
            if t >= secs && s.n >= min_n {
                s.secs = t;
                return s;
            }
        }
    }))
    .map_err(|_| "panicked (not implemented?)".to_string())
}

fn run_sweeps(cfg: &Config) -> Vec<SweepPoint> {
    type Setup = Box<dyn Fn(f64) -> (LayeredMaterial, [f32; 3], [f32; 3])>;
    let wi0 = dir(30.0, 0.0);
    let wo0 = dir(30.0, 135.0);
    let tilt_store: &'static mut [f32; 1] = Box::leak(Box::new([0.0f32]));
    let tilt_ptr = tilt_store.as_mut_ptr();
    let sweeps: Vec<(&'static str, Vec<f64>, Setup)> = vec![
        (
            "top roughness",
            vec![1e-4, 1e-3, 1e-2, 0.05, 0.1, 0.3, 1.0],
            Box::new(move |v| (sweep_base(v as f32, 1.0, 0.8, 2), wi0, wo0)),
        ),
        (
            "incidence angle (deg)",
            vec![0.0, 30.0, 60.0, 75.0, 85.0, 89.0, 89.9],
            Box::new(move |v| (sweep_base(0.1, 1.0, 0.8, 2), dir(v, 0.0), wo0)),
        ),
        (
            "optical depth",
            vec![1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0, 1000.0],
            Box::new(move |v| (sweep_base(0.1, v as f32, 0.8, 2), wi0, wo0)),
        ),
        (
            "medium albedo",
            vec![0.0, 0.5, 0.8, 0.9, 0.95, 0.99, 0.999],
            Box::new(move |v| (sweep_base(0.1, 1.0, v as f32, 2), wi0, wo0)),
        ),
        (
            "interfaces",
            vec![1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0],
            Box::new(move |v| (sweep_base(0.1, 1.0, 0.8, v as usize), wi0, wo0)),
        ),
        (
            "normal-map tilt (deg)",
            vec![0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 85.0],
            Box::new(move |v| {
                let mut m = sweep_base(0.1, 1.0, 0.8, 2);
                // SAFETY: the sweeps run on this thread, one point at a time.
                unsafe { *tilt_ptr = v as f32 };
                m.texture_fn = Some(tilted_normal);
                m.texture_user = tilt_ptr.cast();
                m.layers[0].normal_map = 1;
                (m, wi0, wo0)
            }),
        ),
    ];
    let mut out = Vec::new();
    for (si, (name, values, setup)) in sweeps.iter().enumerate() {
        for (vi, &v) in values.iter().enumerate() {
            let (m, wi, wo) = setup(v);
            let seed = ((si as u64) << 48) + ((vi as u64) << 40);
            let long: Vec<Stats> = MC
                .iter()
                .filter_map(|&e| {
                    raw_run(
                        &with_estimator(&m, ESTIMATORS[e].0),
                        wi,
                        wo,
                        seed + ((e as u64) << 36),
                        cfg.sweep_ref_secs,
                        1000,
                    )
                    .ok()
                })
                .collect();
            let (reference, _) = combine(&long.iter().collect::<Vec<_>>());
            let runs = [UNI, BI, RW, APPROX].map(|e| {
                raw_run(
                    &with_estimator(&m, ESTIMATORS[e].0),
                    wi,
                    wo,
                    seed + ((e as u64) << 36) + (1 << 35),
                    cfg.sweep_budget_secs,
                    1,
                )
            });
            let p = SweepPoint {
                sweep: name,
                value: v,
                reference,
                runs,
            };
            eprintln!(
                "  sweep {name:<24} {v:>9}: ref {:.3e} {:.3e} {:.3e}  err {}",
                reference[0],
                reference[1],
                reference[2],
                (0..ESTIMATORS.len())
                    .map(|e| p.error(e).map_or("-".into(), |x| format!("{x:.3}")))
                    .collect::<Vec<_>>()
                    .join(" / ")
            );
            out.push(p);
        }
    }
    out
}

// ------------------------------------------------------------------------------ images

struct Pfm {
    w: usize,
    h: usize,
    /// Top row first, RGB.
    px: Vec<f32>,
}

fn read_pfm(path: &Path) -> Result<Pfm, String> {
    let b = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    // Header: three whitespace-separated tokens after "PF", then one whitespace byte.
    let mut pos = 0;
    let mut tokens = Vec::new();
    while tokens.len() < 4 {
        while pos < b.len() && b[pos].is_ascii_whitespace() {
            pos += 1;
        }
        let s = pos;
        while pos < b.len() && !b[pos].is_ascii_whitespace() {
            pos += 1;
        }
        if s == pos {
            return Err(format!("{}: truncated header", path.display()));
        }
        tokens.push(String::from_utf8_lossy(&b[s..pos]).to_string());
    }
    pos += 1;
    if tokens[0] != "PF" {
        return Err(format!("{}: not an RGB PFM", path.display()));
    }
    let w: usize = tokens[1].parse().map_err(|_| "bad width")?;
    let h: usize = tokens[2].parse().map_err(|_| "bad height")?;
    let scale: f32 = tokens[3].parse().map_err(|_| "bad scale")?;
    let n = w * h * 3;
    if b.len() < pos + 4 * n {
        return Err(format!("{}: truncated data", path.display()));
    }
    let mut px = vec![0.0f32; n];
    for y in 0..h {
        // PFM rows go bottom to top.
        let src = pos + 4 * 3 * w * (h - 1 - y);
        for i in 0..3 * w {
            let q = [
                b[src + 4 * i],
                b[src + 4 * i + 1],
                b[src + 4 * i + 2],
                b[src + 4 * i + 3],
            ];
            px[3 * w * y + i] = if scale < 0.0 {
                f32::from_le_bytes(q)
            } else {
                f32::from_be_bytes(q)
            };
        }
    }
    Ok(Pfm { w, h, px })
}

#[derive(Clone, Debug)]
struct ImageRow {
    estimator: String,
    status: String,
    spp: Option<u64>,
    seconds: Option<f64>,
    mse: f64,
    rel_mse: f64,
    /// MSE with the reference's own variance (estimated from its two halves) removed.
    mse_corrected: f64,
}

fn srgb(x: f32) -> u8 {
    let x = x.max(0.0);
    let v = if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    };
    (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

/// Log-scaled false colour (black - blue - red - yellow - white) of t in [0, 1].
fn heat(t: f64) -> RGBColor {
    let stops = [
        (0.0, (0.0, 0.0, 0.0)),
        (0.25, (0.1, 0.1, 0.6)),
        (0.5, (0.75, 0.1, 0.25)),
        (0.75, (1.0, 0.7, 0.0)),
        (1.0, (1.0, 1.0, 1.0)),
    ];
    let t = t.clamp(0.0, 1.0);
    for w in stops.windows(2) {
        if t <= w[1].0 {
            let s = (t - w[0].0) / (w[1].0 - w[0].0);
            let c = |a: f64, b: f64| ((a + s * (b - a)) * 255.0) as u8;
            return RGBColor(
                c(w[0].1 .0, w[1].1 .0),
                c(w[0].1 .1, w[1].1 .1),
                c(w[0].1 .2, w[1].1 .2),
            );
        }
    }
    RGBColor(255, 255, 255)
}

/// Reads `<dir>/ref_a.pfm`, `<dir>/ref_b.pfm` (two reference halves, different seeds) and
/// `<dir>/<estimator>.pfm` + `.log` (the host's output); writes the side-by-side PNG.
fn run_images(cfg: &Config, dir: &Path) -> ImageResult {
    let ra = read_pfm(&dir.join("ref_a.pfm"))?;
    let rb = read_pfm(&dir.join("ref_b.pfm"))?;
    if (ra.w, ra.h) != (rb.w, rb.h) {
        return Err("reference halves differ in size".into());
    }
    let (w, h) = (ra.w, ra.h);
    let reference: Vec<f32> = ra
        .px
        .iter()
        .zip(&rb.px)
        .map(|(a, b)| 0.5 * (a + b))
        .collect();
    // Var of the averaged reference = MSE(a, b) / 4.
    let ref_var = ra
        .px
        .iter()
        .zip(&rb.px)
        .map(|(a, b)| f64::from(a - b).powi(2))
        .sum::<f64>()
        / reference.len() as f64
        / 4.0;
    let mut rows = Vec::new();
    let mut imgs: Vec<(String, Option<Vec<f32>>)> = Vec::new();
    for (_, name) in ESTIMATORS {
        let log = std::fs::read_to_string(dir.join(format!("{name}.log"))).unwrap_or_default();
        let spp = log.split("rendered ").nth(1).and_then(|s| {
            s.split(", ")
                .nth(1)
                .and_then(|x| x.trim_end_matches(" spp").parse::<u64>().ok())
        });
        let seconds = log
            .split(" in ")
            .nth(1)
            .and_then(|s| s.split(" s ").next())
            .and_then(|x| x.trim().parse::<f64>().ok());
        let failed = log.contains("library calls failed");
        match read_pfm(&dir.join(format!("{name}.pfm"))) {
            Ok(img) if (img.w, img.h) == (w, h) && !failed => {
                let mut mse = 0.0;
                let mut rel = 0.0;
                for (x, r) in img.px.iter().zip(&reference) {
                    let d = f64::from(x - r);
                    mse += d * d;
                    rel += d * d / (f64::from(*r).powi(2) + 1e-2);
                }
                let n = reference.len() as f64;
                rows.push(ImageRow {
                    estimator: name.into(),
                    status: "ok".into(),
                    spp,
                    seconds,
                    mse: mse / n,
                    rel_mse: rel / n,
                    mse_corrected: mse / n - ref_var,
                });
                imgs.push((name.into(), Some(img.px)));
            }
            other => {
                let why = match other {
                    Err(e) => e,
                    Ok(_) if failed => log
                        .lines()
                        .find(|l| l.contains("library calls failed"))
                        .unwrap_or("library calls failed")
                        .to_string(),
                    Ok(_) => "size mismatch".into(),
                };
                rows.push(ImageRow {
                    estimator: name.into(),
                    status: why,
                    spp,
                    seconds,
                    mse: f64::NAN,
                    rel_mse: f64::NAN,
                    mse_corrected: f64::NAN,
                });
                imgs.push((name.into(), None));
            }
        }
    }
    // Side by side: reference and renders on top, |error| maps below (log scale, shared).
    let scale = if w < 240 { 2 } else { 1 };
    let (cw, ch) = (w * scale, h * scale);
    let pad = 4;
    let label = 22;
    let cols = 1 + imgs.len();
    let width = cols * (cw + pad) + pad;
    let height = 2 * (ch + label + pad) + pad + 20;
    let png = cfg.out.join("images.png");
    {
        let root = BitMapBackend::new(&png, (width as u32, height as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(s)?;
        let err_lum = |img: &[f32], i: usize| -> f64 {
            let d: f64 = (0..3)
                .map(|c| f64::from(img[3 * i + c] - reference[3 * i + c]).abs())
                .sum::<f64>()
                / 3.0;
            d
        };
        // Shared colour scale: log10 |error| from 1e-3 to the 99.5th percentile of all maps.
        let mut all: Vec<f64> = imgs
            .iter()
            .filter_map(|(_, i)| i.as_ref())
            .flat_map(|img| (0..w * h).map(move |i| (img, i)))
            .map(|(img, i)| err_lum(img, i))
            .collect();
        all.sort_by(f64::total_cmp);
        let hi = all
            .get(((all.len() as f64) * 0.995) as usize)
            .copied()
            .unwrap_or(1.0)
            .max(1e-6);
        let lo = hi * 1e-3;
        let style = ("sans-serif", 15).into_font().color(&BLACK);
        let draw_img =
            |x0: usize, y0: usize, f: &dyn Fn(usize) -> RGBColor| -> Result<(), String> {
                for y in 0..ch {
                    for x in 0..cw {
                        let i = (y / scale) * w + x / scale;
                        root.draw_pixel(((x0 + x) as i32, (y0 + y) as i32), &f(i))
                            .map_err(s)?;
                    }
                }
                Ok(())
            };
        let tone = |img: &[f32], i: usize| {
            RGBColor(srgb(img[3 * i]), srgb(img[3 * i + 1]), srgb(img[3 * i + 2]))
        };
        let mut col = 0;
        let x_of = |c: usize| pad + c * (cw + pad);
        root.draw_text("reference", &style, (x_of(col) as i32, 4))
            .map_err(s)?;
        draw_img(x_of(col), label, &|i| tone(&reference, i))?;
        col += 1;
        for (name, img) in &imgs {
            let row = rows.iter().find(|r| &r.estimator == name).unwrap();
            let text = match row.spp {
                Some(spp) if img.is_some() => format!("{name} {spp} spp"),
                _ => format!("{name}: failed"),
            };
            root.draw_text(&text, &style, (x_of(col) as i32, 4))
                .map_err(s)?;
            if let Some(img) = img {
                draw_img(x_of(col), label, &|i| tone(img, i))?;
                let y1 = label + ch + pad + label;
                root.draw_text(
                    &format!("|error|, MSE {:.2e}", row.mse),
                    &style,
                    (x_of(col) as i32, (label + ch + pad + 4) as i32),
                )
                .map_err(s)?;
                draw_img(x_of(col), y1, &|i| {
                    let e = err_lum(img, i);
                    heat(((e.max(lo) / lo).log10() / (hi / lo).log10()).clamp(0.0, 1.0))
                })?;
            }
            col += 1;
        }
        root.draw_text(
            &format!(
                "error maps: mean |render - reference| over RGB, log colour scale {lo:.1e} (black) to {hi:.1e} (white)"
            ),
            &style,
            (pad as i32, (height - 20) as i32),
        )
        .map_err(s)?;
        root.present().map_err(s)?;
    }
    let mut csv = String::from("estimator,status,spp,seconds,mse,rel_mse,mse_minus_reference_variance,reference_variance\n");
    for r in &rows {
        writeln!(
            csv,
            "{},\"{}\",{},{},{:.6e},{:.6e},{:.6e},{:.6e}",
            r.estimator,
            r.status.replace('"', "'"),
            r.spp.map_or(String::new(), |x| x.to_string()),
            r.seconds.map_or(String::new(), |x| format!("{x:.3}")),
            r.mse,
            r.rel_mse,
            r.mse_corrected,
            ref_var
        )
        .unwrap();
    }
    write(&cfg.out.join("images.csv"), &csv);
    let note = format!(
        "reference: mean of two independent renders ({w}x{h}), whose own variance per pixel and channel \
         ({ref_var:.2e}) is estimated from their difference and subtracted in the corrected column"
    );
    Ok((rows, Some(note)))
}

// ------------------------------------------------------------------------------ charts

fn s<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

const COLORS: [RGBColor; 4] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(204, 121, 167),
    RGBColor(0, 158, 115),
];

struct Panel {
    title: String,
    /// (estimator index, points) lines.
    lines: Vec<(usize, Vec<(f64, f64)>)>,
    /// (estimator index, point, label) markers.
    points: Vec<(usize, (f64, f64))>,
    xlog: bool,
}

fn bounds(panels: &[Panel], pick: impl Fn(&(f64, f64)) -> f64) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for p in panels {
        for v in p
            .lines
            .iter()
            .flat_map(|l| l.1.iter())
            .chain(p.points.iter().map(|q| &q.1))
        {
            let x = pick(v);
            if x.is_finite() && x > 0.0 {
                lo = lo.min(x);
                hi = hi.max(x);
            }
        }
    }
    if !lo.is_finite() {
        return (1e-3, 1.0);
    }
    (lo / 2.0, hi * 2.0)
}

/// Log-log panels: one per material (or sweep), one line per estimator.
#[allow(clippy::too_many_arguments)]
fn draw_panels<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    panels: &[Panel],
    cols: usize,
    xlabel: &str,
    ylabel: &str,
    shared_y: bool,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(s)?;
    let root = root
        .titled(title, ("sans-serif", 22).into_font())
        .map_err(s)?;
    let rows = panels.len().div_ceil(cols);
    let areas = root.split_evenly((rows, cols));
    let gy = bounds(panels, |p| p.1);
    for (panel, area) in panels.iter().zip(areas) {
        let one = std::slice::from_ref(panel);
        let xlog = panel.xlog;
        let (x0, x1) = if xlog {
            bounds(one, |p| p.0)
        } else {
            let xs: Vec<f64> = panel
                .lines
                .iter()
                .flat_map(|l| l.1.iter().map(|p| p.0))
                .collect();
            let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            if lo.is_finite() {
                (lo - 0.05 * (hi - lo + 1.0), hi + 0.05 * (hi - lo + 1.0))
            } else {
                (0.0, 1.0)
            }
        };
        let (y0, y1) = if shared_y { gy } else { bounds(one, |p| p.1) };
        let mut b = ChartBuilder::on(&area);
        b.caption(&panel.title, ("sans-serif", 15).into_font())
            .margin(6)
            .x_label_area_size(32)
            .y_label_area_size(52);
        macro_rules! body {
            ($chart:ident) => {{
                $chart
                    .configure_mesh()
                    .x_desc(xlabel)
                    .y_desc(ylabel)
                    .label_style(("sans-serif", 11).into_font())
                    .axis_desc_style(("sans-serif", 12).into_font())
                    .x_labels(5)
                    .y_labels(5)
                    .x_label_formatter(&|v| fmt_tick(*v))
                    .y_label_formatter(&|v| fmt_tick(*v))
                    .light_line_style(RGBColor(235, 235, 235))
                    .draw()
                    .map_err(s)?;
                for (e, pts) in &panel.lines {
                    let c = COLORS[*e];
                    let pts: Vec<(f64, f64)> = pts
                        .iter()
                        .copied()
                        .filter(|p| p.1.is_finite() && p.1 > 0.0 && p.0.is_finite())
                        .collect();
                    $chart
                        .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                        .map_err(s)?
                        .label(ESTIMATORS[*e].1)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                        });
                    $chart
                        .draw_series(pts.iter().map(|&p| Circle::new(p, 2, c.filled())))
                        .map_err(s)?;
                }
                for (e, p) in &panel.points {
                    let c = COLORS[*e];
                    if p.1.is_finite() && p.1 > 0.0 {
                        $chart
                            .draw_series(std::iter::once(Cross::new(*p, 6, c.stroke_width(2))))
                            .map_err(s)?
                            .label(format!("{} (bias)", ESTIMATORS[*e].1))
                            .legend(move |(x, y)| Cross::new((x + 9, y), 5, c.stroke_width(2)));
                    }
                }
                $chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .label_font(("sans-serif", 11).into_font())
                    .background_style(WHITE.mix(0.8))
                    .border_style(RGBColor(200, 200, 200))
                    .draw()
                    .map_err(s)?;
            }};
        }
        if xlog {
            let mut chart = b
                .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
                .map_err(s)?;
            body!(chart);
        } else {
            let mut chart = b
                .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
                .map_err(s)?;
            body!(chart);
        }
    }
    root.present().map_err(s)?;
    Ok(())
}

fn fmt_tick(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e-2 && v.abs() < 1e4 {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.0e}")
    }
}

#[allow(clippy::too_many_arguments)]
fn chart(
    out: &Path,
    stem: &str,
    title: &str,
    panels: &[Panel],
    cols: usize,
    xlabel: &str,
    ylabel: &str,
    shared_y: bool,
) -> Result<(), String> {
    let rows = panels.len().div_ceil(cols);
    let size = (340 * cols as u32, 270 * rows as u32 + 40);
    let svg = out.join(format!("{stem}.svg"));
    let png = out.join(format!("{stem}.png"));
    draw_panels(
        SVGBackend::new(&svg, size).into_drawing_area(),
        title,
        panels,
        cols,
        xlabel,
        ylabel,
        shared_y,
    )?;
    draw_panels(
        BitMapBackend::new(&png, size).into_drawing_area(),
        title,
        panels,
        cols,
        xlabel,
        ylabel,
        shared_y,
    )
}

fn load_font(cfg: &Config) -> Result<(), String> {
    let candidates: Vec<PathBuf> = cfg
        .font
        .iter()
        .cloned()
        .chain(std::env::var_os("LAYERED_FONT").map(PathBuf::from))
        .chain(
            [
                "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
                "/usr/share/fonts/TTF/DejaVuSans.ttf",
                "/usr/share/fonts/dejavu/DejaVuSans.ttf",
            ]
            .map(PathBuf::from),
        )
        .collect();
    for c in &candidates {
        if let Ok(bytes) = std::fs::read(c) {
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                return Ok(());
            }
        }
    }
    Err(format!(
        "no TrueType font found for the chart text (tried {}); on Debian: apt-get install fonts-dejavu-core, \
         or pass --font FILE.ttf / LAYERED_FONT",
        candidates
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    ))
}

// ----------------------------------------------------------------------------- outputs

fn write(path: &Path, text: &str) {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).ok();
    }
    std::fs::write(path, text).unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
}

fn f3(v: [f64; 3]) -> String {
    v.map(|x| format!("{x:.6e}")).join(",")
}

fn cases_csv(cases: &[Case]) -> String {
    let mut o = String::from(
        "material,pair,wi_theta,wi_phi,wo_theta,wo_phi,ref_r,ref_g,ref_b,ref_se_r,ref_se_g,ref_se_b,agree",
    );
    for b in BASELINES {
        let n = ESTIMATORS[b].1;
        let _ = write!(o, ",z_{n}_r,z_{n}_g,z_{n}_b");
    }
    for e in MC {
        let n = ESTIMATORS[e].1;
        let _ = write!(
            o,
            ",{n}_n,{n}_ns_per_sample,{n}_mean_r,{n}_mean_g,{n}_mean_b,{n}_var_r,{n}_var_g,{n}_var_b,\
             {n}_eff_r,{n}_eff_g,{n}_eff_b,{n}_zero_fraction"
        );
    }
    for b in BASELINES {
        let n = ESTIMATORS[b].1;
        let _ = write!(
            o,
            ",eff_ratio_over_{n}_r,eff_ratio_over_{n}_g,eff_ratio_over_{n}_b,cost_ratio_{n}"
        );
    }
    o.push_str(",approx_r,approx_g,approx_b,approx_ns,approx_rel_bias,failures\n");
    let triple = |v: Option<[f64; 3]>, prec: usize| {
        v.map_or(",,".into(), |z| z.map(|x| format!("{x:.prec$}")).join(","))
    };
    for c in cases {
        let _ = write!(
            o,
            "{},{},{},{},{},{},{},{},{}",
            c.material,
            c.pair.name,
            c.pair.wi_deg[0],
            c.pair.wi_deg[1],
            c.pair.wo_deg[0],
            c.pair.wo_deg[1],
            f3(c.reference),
            f3(c.reference_se),
            c.agree.map_or("".into(), |a| a.to_string()),
        );
        for b in BASELINES {
            let _ = write!(o, ",{}", triple(c.z[b], 3));
        }
        for e in MC {
            match &c.long[e] {
                Some(st) => {
                    let _ = write!(
                        o,
                        ",{},{:.2},{},{},{},{:.6}",
                        st.n,
                        st.secs_per_sample() * 1e9,
                        f3(st.mean),
                        f3(st.var()),
                        f3(c.eff(e).unwrap()),
                        st.zeros as f64 / st.n as f64
                    );
                }
                None => o.push_str(",,,,,,,,,,,,"),
            }
        }
        for b in BASELINES {
            let _ = write!(
                o,
                ",{},{}",
                triple(c.eff_ratio(b), 4),
                c.cost_ratio(b).map_or("".into(), |x| format!("{x:.4}"))
            );
        }
        match &c.approx {
            Some(a) => {
                let _ = write!(
                    o,
                    ",{},{:.2},{:.6},",
                    f3(a.f),
                    a.secs * 1e9,
                    c.approx_bias().unwrap()
                );
            }
            None => o.push_str(",,,,,,"),
        }
        let fails: Vec<String> = (0..ESTIMATORS.len())
            .filter_map(|e| c.failed[e].map(|st| format!("{}:{st:?}", ESTIMATORS[e].1)))
            .collect();
        let _ = writeln!(o, "\"{}\"", fails.join(" "));
    }
    o
}

fn curves_csv(cases: &[Case]) -> String {
    let mut o =
        String::from("material,pair,estimator,samples,seconds_per_estimate,rel_mse,rel_rmse\n");
    for c in cases {
        for e in MC {
            for p in &c.curves[e] {
                let _ = writeln!(
                    o,
                    "{},{},{},{},{:.6e},{:.6e},{:.6e}",
                    c.material,
                    c.pair.name,
                    ESTIMATORS[e].1,
                    p.n,
                    p.secs,
                    p.rel_mse,
                    p.rel_mse.sqrt()
                );
            }
        }
    }
    o
}

fn sweeps_csv(points: &[SweepPoint]) -> String {
    let mut o = String::from(
        "sweep,value,ref_r,ref_g,ref_b,estimator,status,samples,ns_per_sample,mean_r,mean_g,mean_b,\
         rel_rmse_at_budget,realised_rel_error,nan_rate,inf_rate,negative_rate,zero_rate\n",
    );
    for p in points {
        for e in 0..ESTIMATORS.len() {
            let _ = write!(
                o,
                "\"{}\",{},{},{},",
                p.sweep,
                p.value,
                f3(p.reference),
                ESTIMATORS[e].1
            );
            match &p.runs[e] {
                Ok(st) => {
                    let n = st.n as f64;
                    let _ = writeln!(
                        o,
                        "ok,{},{:.2},{},{:.6e},{:.6e},{:.6},{:.6},{:.6},{:.6}",
                        st.n,
                        st.secs_per_sample() * 1e9,
                        f3(st.mean),
                        p.error(e).unwrap_or(f64::NAN),
                        p.realised(e).unwrap_or(f64::NAN),
                        st.nan as f64 / n,
                        st.inf as f64 / n,
                        st.neg as f64 / n,
                        st.zeros as f64 / n
                    );
                }
                Err(msg) => {
                    let _ = writeln!(o, "\"{msg}\",,,,,,,,,,,");
                }
            }
        }
    }
    o
}

fn table1_csv(rows: &[Table1]) -> String {
    let mut o = String::from(
        "material,baseline,target_seconds,ours_samples,baseline_samples_equal_time,mse_ratio_baseline_over_ours,\
         per_sample_cost_ratio,baseline_samples_equal_quality,baseline_seconds_equal_quality,equal_quality_speedup\n",
    );
    for r in rows {
        let _ = writeln!(
            o,
            "{},{},{:.6e},{},{:.1},{:.4},{:.4},{:.1},{:.6e},{:.4}",
            r.material,
            ESTIMATORS[r.baseline].1,
            r.target_secs,
            r.ours_n,
            r.base_n_equal_time,
            r.mse_ratio,
            r.per_sample,
            r.base_n_equal_quality,
            r.base_secs_equal_quality,
            r.speedup
        );
    }
    o
}

fn fx(x: f64) -> String {
    if !x.is_finite() {
        return if x.is_nan() {
            "–".into()
        } else {
            "∞".into()
        };
    }
    if x == 0.0 {
        "0".into()
    } else if x.abs() >= 1e-2 && x.abs() < 1e3 {
        format!("{x:.2}")
    } else {
        format!("{x:.1e}")
    }
}

fn fsecs(x: f64) -> String {
    if !x.is_finite() {
        "–".into()
    } else if x < 1e-3 {
        format!("{:.1} µs", x * 1e6)
    } else if x < 1.0 {
        format!("{:.2} ms", x * 1e3)
    } else {
        format!("{x:.2} s")
    }
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let n = std::thread::available_parallelism().map_or(0, |n| n.get());
    if let Ok(c) = std::env::var("LAYERED_BENCH_COMMIT") {
        return format!("{cpu}, {n} logical CPUs; {c}");
    }
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    let dirty = std::process::Command::new("git")
        .args(["status", "--porcelain", "--untracked-files=no", "src"])
        .output()
        .ok()
        .is_some_and(|o| !o.stdout.is_empty());
    format!(
        "{cpu}, {n} logical CPUs; commit {commit}{}",
        if dirty {
            " with uncommitted changes under src/"
        } else {
            ""
        }
    )
}

// --------------------------------------------------------------------------- markdown

type ImageResult = Result<(Vec<ImageRow>, Option<String>), String>;

/// `layered_sample` on one material at one incidence: the fraction of calls that return no
/// sample (absorbed), the relative variance of the weight per channel (E[w^2]/E[w]^2 - 1, what
/// a renderer's BSDF-sampled continuation carries), the albedo and the CPU time per call.
struct SampleStats {
    material: String,
    theta: f64,
    none: f64,
    rel_var: [f64; 3],
    albedo: [f64; 3],
    ns: f64,
}

fn sample_stats(mat: &Material, theta: f64, n: u64) -> SampleStats {
    let wi = dir(theta, 0.0);
    let p = LayeredShadingPoint::default();
    let (mut none, mut s1, mut s2) = (0u64, [0f64; 3], [0f64; 3]);
    let t0 = cpu_now();
    for seed in 0..n {
        let w = match layered::api::sample(&mat.m, &p, wi, seed) {
            Ok(s) => s.weight,
            Err(_) => [0.0; 3],
        };
        none += (w == [0.0; 3]) as u64;
        for c in 0..3 {
            s1[c] += w[c] as f64;
            s2[c] += (w[c] as f64).powi(2);
        }
    }
    let ns = (cpu_now() - t0) / n as f64 * 1e9;
    let k = n as f64;
    SampleStats {
        material: mat.name.clone(),
        theta,
        none: none as f64 / k,
        rel_var: std::array::from_fn(|c| {
            let m = s1[c] / k;
            if m > 0.0 {
                s2[c] / k / (m * m) - 1.0
            } else {
                0.0
            }
        }),
        albedo: std::array::from_fn(|c| s1[c] / k),
        ns,
    }
}

struct Report<'a> {
    cfg: &'a Config,
    materials: &'a [Material],
    pairs: &'a [Pair],
    cases: &'a [Case],
    t1: &'a [Table1],
    sweeps: &'a [SweepPoint],
    images: Option<ImageResult>,
    samples: Vec<SampleStats>,
    seconds: f64,
    charts: Vec<String>,
}

/// Geometric mean, range and the cases below 1x of per-channel ratios.
struct RatioSummary {
    n: usize,
    geo: f64,
    lo: (f64, String),
    hi: (f64, String),
    /// (lowest channel, case) of the cases with a channel below 1.
    below: Vec<(f64, String)>,
    cases: usize,
}

fn summarise(r: &Report, ratio: impl Fn(&Case) -> Option<[f64; 3]>) -> Option<RatioSummary> {
    let mut logs = Vec::new();
    let mut lo = (f64::INFINITY, String::new());
    let mut hi = (0.0, String::new());
    let mut below = Vec::new();
    let mut cases = 0;
    for c in r.cases {
        let Some(x) = ratio(c) else {
            continue;
        };
        cases += 1;
        let mut m = f64::INFINITY;
        for (ch, &v) in x.iter().enumerate() {
            if !(v.is_finite() && v > 0.0) {
                continue;
            }
            logs.push(v.ln());
            m = m.min(v);
            let what = format!("{} / {} / {}", c.material, c.pair.name, ["R", "G", "B"][ch]);
            if v < lo.0 {
                lo = (v, what.clone());
            }
            if v > hi.0 {
                hi = (v, what);
            }
        }
        if m < 1.0 {
            below.push((m, format!("{} / {}", c.material, c.pair.name)));
        }
    }
    if logs.is_empty() {
        return None;
    }
    below.sort_by(|a, b| a.0.total_cmp(&b.0));
    Some(RatioSummary {
        n: logs.len(),
        geo: (logs.iter().sum::<f64>() / logs.len() as f64).exp(),
        lo,
        hi,
        below,
        cases,
    })
}

/// The findings against the two baselines, and the issue-9 target (at least 1x the better
/// baseline on every channel, at least 2x on the geometric mean).
fn baseline_findings(r: &Report) -> String {
    let mut o = String::new();
    let list = |b: &[(f64, String)]| {
        b.iter()
            .take(10)
            .map(|(m, w)| format!("{w} ({m:.2}×)"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    match summarise(r, Case::eff_ratio_best) {
        Some(t) => {
            let met = t.below.is_empty() && t.geo >= 2.0;
            let _ = writeln!(
                o,
                "- **Target (ours ≥ 1× the efficiency of the better baseline on every material, direction pair and \
                 channel, and ≥ 2× on the geometric mean): {}** Geometric mean {:.2}× over {} channel cases; {} of \
                 {} cases have a channel below 1×{}.",
                if met { "met." } else { "not met." },
                t.geo,
                t.n,
                t.below.len(),
                t.cases,
                if t.below.is_empty() {
                    String::new()
                } else {
                    format!(": {}", list(&t.below))
                }
            );
        }
        None => {
            let _ = writeln!(
                o,
                "- **Target (ours ≥ 1× the better baseline everywhere, ≥ 2× on the geometric mean): not measured** — \
                 a baseline did not run."
            );
        }
    }
    for b in BASELINES {
        if let Some(t) = summarise(r, |c| c.eff_ratio(b)) {
            let _ = writeln!(
                o,
                "- **Against {} ({})**: efficiency ratio geometric mean {:.2}×, from {:.2}× ({}) to {:.2}× ({}); \
                 a channel below 1× on {} of {} cases.",
                SHORT[b],
                ESTIMATORS[b].1,
                t.geo,
                t.lo.0,
                t.lo.1,
                t.hi.0,
                t.hi.1,
                t.below.len(),
                t.cases
            );
        }
    }
    o
}

fn markdown(r: &Report) -> String {
    let cfg = r.cfg;
    let rel = |name: &str| -> String {
        // The page lives in docs/, the charts in docs/results/ (or wherever --out points).
        let md_dir = cfg
            .md
            .as_ref()
            .and_then(|p| p.parent().map(Path::to_path_buf))
            .unwrap_or_default();
        let out = &cfg.out;
        out.strip_prefix(&md_dir)
            .unwrap_or(out)
            .join(name)
            .to_string_lossy()
            .to_string()
    };
    let mut o = String::new();
    let _ = writeln!(o, "# Speed and accuracy of the layered estimators\n");
    let _ = writeln!(
        o,
        "Generated by `scripts/results.sh{}` (`layered-bench`, `src/bin/layered-bench.rs`) in {:.0} s: \
         {}, one thread for the BSDF measurements, {}. Do not edit by hand.\n",
        if cfg.quick {
            " --quick".to_string()
        } else if cfg.scale != 1.0 {
            format!(" --scale {}", cfg.scale)
        } else {
            String::new()
        },
        r.seconds,
        if cfg.quick {
            "quick mode (short runs, noisy numbers)".to_string()
        } else if cfg.scale != 1.0 {
            format!("full mode with run times scaled by {}", cfg.scale)
        } else {
            "full mode".to_string()
        },
        machine()
    );
    // Estimator availability.
    let mut missing = Vec::new();
    for (e, (_, name)) in ESTIMATORS.iter().enumerate() {
        let fails: Vec<&Case> = r.cases.iter().filter(|c| c.failed[e].is_some()).collect();
        if !fails.is_empty() {
            missing.push(format!(
                "**{name}** failed on {} of {} cases ({:?}): its numbers are missing below",
                fails.len(),
                r.cases.len(),
                fails[0].failed[e].unwrap()
            ));
        }
    }
    if !missing.is_empty() {
        let _ = writeln!(o, "> **Incomplete run.** {}.\n", missing.join("; "));
    }
    let disagree: Vec<&Case> = r.cases.iter().filter(|c| c.agree == Some(false)).collect();
    let checked = r.cases.iter().filter(|c| c.agree.is_some()).count();
    if !disagree.is_empty() {
        let _ = writeln!(
            o,
            "> **AGREEMENT FAILURES: a baseline disagrees with ours by more than 3σ on {} of {} cases:** {}. \
             Either one of them is biased there or the variance estimate is unreliable (heavy tails); see the \
             reference table.\n",
            disagree.len(),
            checked,
            disagree
                .iter()
                .map(|c| {
                    let zs: Vec<String> = BASELINES
                        .iter()
                        .filter_map(|&b| {
                            c.z[b].map(|z| {
                                format!(
                                    "z vs {} = {}",
                                    SHORT[b],
                                    z.map(|z| format!("{z:.1}")).join(", ")
                                )
                            })
                        })
                        .collect();
                    format!("{} / {} ({})", c.material, c.pair.name, zs.join("; "))
                })
                .collect::<Vec<_>>()
                .join("; ")
        );
    } else if checked > 0 {
        let _ = writeln!(
            o,
            "All {checked} material × direction cases pass the agreement check (unidirectional, \
             bidirectional and random walk within 3σ per channel).\n"
        );
    }

    // ---- findings
    let _ = writeln!(o, "## Findings (from the numbers below)\n");
    let _ = write!(o, "{}", baseline_findings(r));
    let mut below = Vec::new();
    let mut n_ratio = 0;
    let mut worst: Option<(f64, String)> = None;
    let mut best: Option<(f64, String)> = None;
    for c in r.cases {
        if let Some(ratio) = c.eff_ratio(BI) {
            n_ratio += 1;
            for (ch, &x) in ratio.iter().enumerate() {
                if !x.is_finite() {
                    continue;
                }
                let what = format!("{} / {} / {}", c.material, c.pair.name, ["R", "G", "B"][ch]);
                if worst.as_ref().is_none_or(|w| x < w.0) {
                    worst = Some((x, what.clone()));
                }
                if best.as_ref().is_none_or(|w| x > w.0) {
                    best = Some((x, what.clone()));
                }
            }
            let m = ratio
                .iter()
                .copied()
                .filter(|x| x.is_finite())
                .fold(f64::INFINITY, f64::min);
            if m < 2.0 {
                below.push((m, c));
            }
        }
    }
    if n_ratio == 0 {
        let _ = writeln!(
            o,
            "- **Target (ours ≥ 2× the efficiency of GHZ18 on every material and channel): not measured** — \
             the bidirectional estimator did not run.\n"
        );
    } else {
        let mats_below: std::collections::BTreeSet<&str> =
            below.iter().map(|(_, c)| c.material.as_str()).collect();
        let _ = writeln!(
            o,
            "- **Target (ours ≥ 2× the efficiency 1/(variance·time) of GHZ18 on every material and channel): {}** \
             {} of {} material × direction cases have a channel below 2× ({} of {} materials: {}). Range over all \
             cases and channels: {} ({}) to {} ({}).",
            if below.is_empty() { "met." } else { "not met." },
            below.len(),
            n_ratio,
            mats_below.len(),
            r.materials.len(),
            if mats_below.is_empty() {
                "none".to_string()
            } else {
                mats_below.iter().copied().collect::<Vec<_>>().join(", ")
            },
            worst.as_ref().map_or("–".into(), |w| format!("{:.2}×", w.0)),
            worst.as_ref().map_or("".into(), |w| w.1.clone()),
            best.as_ref().map_or("–".into(), |w| format!("{:.2}×", w.0)),
            best.as_ref().map_or("".into(), |w| w.1.clone()),
        );
        let mut below = below;
        below.sort_by(|a, b| a.0.total_cmp(&b.0));
        let list: Vec<String> = below
            .iter()
            .take(12)
            .map(|(m, c)| format!("{} / {} ({:.2}×)", c.material, c.pair.name, m))
            .collect();
        if !list.is_empty() {
            let _ = writeln!(o, "  Worst cases (lowest channel): {}.", list.join(", "));
        }
    }
    // Approximate estimator.
    let biases: Vec<(f64, &Case)> = r
        .cases
        .iter()
        .filter_map(|c| c.approx_bias().map(|b| (b, c)))
        .collect();
    if !biases.is_empty() {
        let mut v = biases.clone();
        v.sort_by(|a, b| b.0.total_cmp(&a.0));
        let med = {
            let mut x: Vec<f64> = v.iter().map(|p| p.0).collect();
            x.sort_by(f64::total_cmp);
            x[x.len() / 2]
        };
        let _ = writeln!(
            o,
            "- **Approximate**: relative error (RMS over channels) against the reference: median {:.1}%, \
             above 10% on {} of {} cases; worst: {}.",
            100.0 * med,
            v.iter().filter(|p| p.0 > 0.1).count(),
            v.len(),
            v.iter()
                .take(5)
                .map(|(b, c)| format!("{} / {} ({:.0}%)", c.material, c.pair.name, 100.0 * b))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let median = |mut x: Vec<f64>| {
            x.sort_by(f64::total_cmp);
            x.get(x.len() / 2).copied().unwrap_or(f64::NAN)
        };
        let ta = median(
            r.cases
                .iter()
                .filter_map(|c| c.approx.as_ref().map(|a| a.secs))
                .collect(),
        );
        let tu = median(
            r.cases
                .iter()
                .filter_map(|c| c.long[UNI].map(|s| s.secs_per_sample()))
                .collect(),
        );
        let _ = writeln!(
            o,
            "  Cost: median {:.0} ns per call, against {:.0} ns for one path of ours ({:.2}×).",
            ta * 1e9,
            tu * 1e9,
            ta / tu
        );
    }
    // Bidirectional: the noisiest cases and the cost per path.
    let mut noisy_b: Vec<(f64, &Case)> = r
        .cases
        .iter()
        .filter_map(|c| c.long[BI].map(|s| (rel_var(s.var(), c.reference).sqrt(), c)))
        .collect();
    noisy_b.sort_by(|a, b| b.0.total_cmp(&a.0));
    if !noisy_b.is_empty() {
        let _ = writeln!(
            o,
            "- **GHZ18, noisiest cases** (relative standard deviation of one path): {}.",
            noisy_b
                .iter()
                .take(5)
                .map(|(x, c)| format!("{} / {} ({:.1})", c.material, c.pair.name, x))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    // Random walk: the noisiest cases.
    let mut noisy_w: Vec<(f64, &Case)> = r
        .cases
        .iter()
        .filter_map(|c| c.long[RW].map(|s| (rel_var(s.var(), c.reference).sqrt(), c)))
        .collect();
    noisy_w.sort_by(|a, b| b.0.total_cmp(&a.0));
    if !noisy_w.is_empty() {
        let _ = writeln!(
            o,
            "- **Random walk, noisiest cases** (relative standard deviation of one path): {}.",
            noisy_w
                .iter()
                .take(5)
                .map(|(x, c)| format!("{} / {} ({:.1})", c.material, c.pair.name, x))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    // Ours: relative noise per sample.
    let mut noisy: Vec<(f64, &Case)> = r
        .cases
        .iter()
        .filter_map(|c| c.long[UNI].map(|s| (rel_var(s.var(), c.reference).sqrt(), c)))
        .collect();
    noisy.sort_by(|a, b| b.0.total_cmp(&a.0));
    if !noisy.is_empty() {
        let _ = writeln!(
            o,
            "- **Ours, noisiest cases** (relative standard deviation of one path): {}.",
            noisy
                .iter()
                .take(5)
                .map(|(x, c)| format!("{} / {} ({:.1})", c.material, c.pair.name, x))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    // Sweeps: degradations.
    for (e, (_, name)) in ESTIMATORS.iter().enumerate() {
        let mut bad = Vec::new();
        let mut errs = Vec::new();
        let mut fails = Vec::new();
        let mut nonzero = Vec::new();
        for p in r.sweeps {
            match &p.runs[e] {
                Ok(st) => {
                    if st.invalid() > 0 {
                        bad.push(format!(
                            "{} = {} ({} NaN, {} Inf, {} negative of {})",
                            p.sweep, p.value, st.nan, st.inf, st.neg, st.n
                        ));
                    }
                    if let Some(x) = p.error(e) {
                        errs.push((x, format!("{} = {}", p.sweep, p.value)));
                    }
                    if p.reference == [0.0; 3] && st.mean.iter().any(|&m| m != 0.0) {
                        nonzero.push(format!(
                            "{} = {} (mean {})",
                            p.sweep,
                            p.value,
                            st.mean.map(fx).join(" ")
                        ));
                    }
                }
                Err(m) => fails.push(format!("{} = {}: {m}", p.sweep, p.value)),
            }
        }
        if r.sweeps.is_empty() {
            break;
        }
        errs.sort_by(|a, b| b.0.total_cmp(&a.0));
        // Cost per path along each sweep: the largest growth from its cheapest point.
        let mut growth: Option<(f64, String)> = None;
        let mut names: Vec<&str> = r.sweeps.iter().map(|p| p.sweep).collect();
        names.dedup();
        for n in names {
            let t: Vec<(f64, f64)> = r
                .sweeps
                .iter()
                .filter(|p| p.sweep == n)
                .filter_map(|p| {
                    p.runs[e]
                        .as_ref()
                        .ok()
                        .map(|st| (p.value, st.secs_per_sample()))
                })
                .collect();
            let lo = t.iter().min_by(|a, b| a.1.total_cmp(&b.1));
            let hi = t.iter().max_by(|a, b| a.1.total_cmp(&b.1));
            if let (Some(lo), Some(hi)) = (lo, hi) {
                let g = hi.1 / lo.1;
                if growth.as_ref().is_none_or(|x| g > x.0) {
                    growth = Some((
                        g,
                        format!(
                            "{n}: {:.0} ns at {} to {:.0} ns at {}",
                            lo.1 * 1e9,
                            lo.0,
                            hi.1 * 1e9,
                            hi.0
                        ),
                    ));
                }
            }
        }
        let _ = writeln!(
            o,
            "- **Sweeps, {name}**: {}; largest {} at the fixed budget: {}{}{}.",
            if bad.is_empty() {
                "no NaN/Inf/negative values".to_string()
            } else {
                format!("**invalid values** at {}", bad.join(", "))
            },
            if e == APPROX {
                "relative error (bias)"
            } else {
                "relative RMSE"
            },
            errs.iter()
                .take(4)
                .map(|(x, w)| format!("{w} ({:.0}%)", 100.0 * x))
                .collect::<Vec<_>>()
                .join(", "),
            if fails.is_empty() {
                String::new()
            } else {
                format!("; did not run at {} points", fails.len())
            },
            growth.map_or(String::new(), |(g, w)| format!(
                "; cost per call grows most along {w} ({g:.1}×)"
            ))
        );
        if !nonzero.is_empty() {
            let _ = writeln!(
                o,
                "  **Non-zero where both unbiased estimators give exactly 0** (wi or wo below the perturbed \
                 shading normal): {}.",
                nonzero.join(", ")
            );
        }
    }
    o.push('\n');

    // ---- Table 1
    let _ = writeln!(o, "## Table 1: ours against each baseline, per material\n");
    if r.t1.is_empty() {
        let _ = writeln!(o, "Not available (no baseline ran).\n");
    } else {
        let _ = writeln!(
            o,
            "Shaped like the paper's Table 1, once per baseline (GHZ18's bidirectional estimator, then pbrt-v4's \
             random walk). A material's \"image\" is its {} direction pairs: MSE is the relative MSE averaged over \
             them, time the summed time of one estimate per pair. The target time is ours at its largest measured \
             sample count; the baseline's MSE at that time and its time to reach ours' MSE are read off its \
             measured error-vs-time curve (log-log interpolation, slope −1 outside the measured range). \
             Per-sample speedup: the baseline's CPU time per one-path `layered_eval` call over ours (long runs). \
             For unbiased estimators MSE ∝ 1/time, so the equal-time MSE ratio and the equal-quality speedup \
             estimate the same number, the efficiency ratio; they differ by measurement noise.\n",
            r.pairs.len()
        );
        for b in BASELINES {
            let rows: Vec<&Table1> = r.t1.iter().filter(|t| t.baseline == b).collect();
            if rows.is_empty() {
                continue;
            }
            let n = SHORT[b];
            let _ = writeln!(o, "### Against {} ({})\n", n, ESTIMATORS[b].1);
            let _ = writeln!(
                o,
                "| material | target time | ours spp | ours MSE | {n} spp | {n} MSE | per-sample speedup | ours spp | ours time | {n} spp | {n} time | equal-quality speedup |"
            );
            let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|---|---|");
            for t in rows {
                let _ = writeln!(
                    o,
                    "| {} | {} | {} | 1.00× | {:.0} | {:.2}× | {:.2}× | {} | {} | {:.0} | {} | **{:.2}×** |",
                    t.material,
                    fsecs(t.target_secs * r.pairs.len() as f64),
                    t.ours_n,
                    t.base_n_equal_time,
                    t.mse_ratio,
                    t.per_sample,
                    t.ours_n,
                    fsecs(t.target_secs * r.pairs.len() as f64),
                    t.base_n_equal_quality,
                    fsecs(t.base_secs_equal_quality * r.pairs.len() as f64),
                    t.speedup
                );
            }
            o.push('\n');
        }
    }

    // ---- efficiency
    let _ = writeln!(o, "## Efficiency per channel\n");
    let _ = writeln!(
        o,
        "Efficiency = 1/(variance of one path × CPU seconds per one-path `layered_eval` call), from the long runs \
         ({} CPU-seconds per estimator and case). The ratios are ours over each baseline per RGB channel (GHZ18 = \
         bidirectional, RW = random walk); **bold** marks a channel below 1× (a baseline ahead), *italics* one \
         below the 2× target against GHZ18. `rel. σ` is the relative standard deviation of one path.\n",
        cfg.long_secs
    );
    let _ = writeln!(
        o,
        "| material | directions | ns ours | ns GHZ18 | ns RW | rel. σ ours | rel. σ GHZ18 | rel. σ RW | over GHZ18 R | G | B | over RW R | G | B |"
    );
    let _ = writeln!(
        o,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for c in r.cases {
        let rs = |e: usize| {
            c.long[e].map_or("–".to_string(), |s| {
                fx(rel_var(s.var(), c.reference).sqrt())
            })
        };
        let ns = |e: usize| {
            c.long[e].map_or("–".to_string(), |s| {
                format!("{:.0}", s.secs_per_sample() * 1e9)
            })
        };
        let ratio = |b: usize| {
            c.eff_ratio(b)
                .map_or(["–".to_string(), "–".into(), "–".into()], |r| {
                    r.map(|x| {
                        if x.is_finite() && x < 1.0 {
                            format!("**{}**", fx(x))
                        } else if x.is_finite() && x < 2.0 && b == BI {
                            format!("*{}*", fx(x))
                        } else {
                            fx(x)
                        }
                    })
                })
                .join(" | ")
        };
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            c.material,
            c.pair.name,
            ns(UNI),
            ns(BI),
            ns(RW),
            rs(UNI),
            rs(BI),
            rs(RW),
            ratio(BI),
            ratio(RW)
        );
    }
    o.push('\n');

    // ---- charts
    let _ = writeln!(o, "## Error against time\n");
    let _ = writeln!(
        o,
        "Relative RMSE (over channels, {} independent seeds per point) of one `layered_eval_ex` call of N paths \
         against the CPU time of that call, averaged over the {} direction pairs; N = {}. The approximate \
         estimator is a cross at its time per call and its error against the reference (its bias). The \
         reference's own error (table below) is a floor under every curve. Per-pair curves are in \
         `results/curves.csv`.\n",
        cfg.reps,
        r.pairs.len(),
        cfg.counts.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(", ")
    );
    for c in &r.charts {
        let _ = writeln!(o, "![{c}]({})\n", rel(&format!("{c}.svg")));
        let _ = writeln!(o, "([PNG]({}))\n", rel(&format!("{c}.png")));
        if c == "error_vs_time" {
            break;
        }
    }

    // ---- approximate
    if r.cases.iter().any(|c| c.approx.is_some()) {
        let _ = writeln!(o, "## Approximate estimator: bias and cost\n");
        let _ = writeln!(o, "| material | directions | reference (R G B) | approximate (R G B) | rel. error | ns per call |");
        let _ = writeln!(o, "|---|---|---|---|---|---|");
        for c in r.cases {
            if let Some(a) = &c.approx {
                let _ = writeln!(
                    o,
                    "| {} | {} | {} | {} | {} | {:.0} |",
                    c.material,
                    c.pair.name,
                    c.reference.map(fx).join(" "),
                    a.f.map(fx).join(" "),
                    fx(c.approx_bias().unwrap()),
                    a.secs * 1e9
                );
            }
        }
        o.push('\n');
    }

    // ---- sweeps
    if !r.sweeps.is_empty() {
        let _ = writeln!(o, "## Stability sweeps\n");
        let _ = writeln!(
            o,
            "One parameter at a time on a base stack: rough coat (dielectric 1.5, α 0.1) over a scattering medium \
             (thickness 1, σt 1, albedo 0.8, g 0.3) over rough copper (α 0.1); wi at 30°, wo at 30° and 135° of \
             azimuth. Interfaces k: k = 1 is the bare copper, k ≥ 3 adds (medium of thickness 0.5, dielectric \
             1.3/1.5 alternating, α 0.1) pairs. Normal-map tilt: the top interface's normal map (a Rust texture \
             callback) returns a fixed normal tilted about y. The estimators' raw output (before the C API maps \
             NaN/Inf/negative to 0) is recorded for {} of CPU time per point and estimator; the error is the \
             expected relative RMSE of that run (its own variance over its sample count) against a reference \
             from {} s runs of the three unbiased estimators, and the approximate estimator's relative error (bias).\n",
            fsecs(cfg.sweep_budget_secs),
            cfg.sweep_ref_secs
        );
        let _ = writeln!(
            o,
            "![sweeps]({})\n\n([PNG]({}))\n",
            rel("sweeps_error.svg"),
            rel("sweeps_error.png")
        );
        let _ = writeln!(
            o,
            "![sweeps zero rate]({})\n\n([PNG]({}))\n",
            rel("sweeps_zero.svg"),
            rel("sweeps_zero.png")
        );
        let _ = writeln!(
            o,
            "| sweep | value | reference (R G B) | ours err | ours bad/zero | GHZ18 err | GHZ18 bad/zero | RW err | RW bad/zero | approx. err |"
        );
        let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|");
        for p in r.sweeps {
            let cell = |e: usize| match &p.runs[e] {
                Ok(st) => (
                    fx(p.error(e).unwrap_or(f64::NAN)),
                    format!(
                        "{}{} / {:.0}%",
                        st.invalid(),
                        if st.invalid() > 0 { " **!**" } else { "" },
                        100.0 * st.zeros as f64 / st.n as f64
                    ),
                ),
                Err(_) => ("failed".into(), "–".into()),
            };
            let (ue, ub) = cell(UNI);
            let (be, bb) = cell(BI);
            let (we, wb) = cell(RW);
            let (ae, _) = cell(APPROX);
            let _ = writeln!(
                o,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                p.sweep,
                p.value,
                p.reference.map(fx).join(" "),
                ue,
                ub,
                be,
                bb,
                we,
                wb,
                ae
            );
        }
        let _ = writeln!(
            o,
            "\n`bad` counts NaN, Inf or negative one-path results; `zero` is the share of paths that contributed \
             nothing (absorbed or missed), which is not an error by itself.\n"
        );
    }

    // ---- images
    let _ = writeln!(o, "## Image space: the demo scene through the C host\n");
    match &r.images {
        None => {
            let _ = writeln!(o, "Not run (no `--images`).\n");
        }
        Some(Err(e)) => {
            let _ = writeln!(o, "Failed: {e}\n");
        }
        Some(Ok((rows, note))) => {
            let _ = writeln!(
                o,
                "`c_examples/pathtracer --estimator NAME --time T` on `scenes/demo` (every material's estimator \
                 set by the host), all CPUs, against a long unidirectional reference; {}. MSE per pixel and channel \
                 of linear radiance; relative MSE as the host computes it (mean of (x − ref)² / (ref² + 0.01)).\n",
                note.clone().unwrap_or_default()
            );
            let _ = writeln!(o, "| estimator | status | spp | seconds | MSE | MSE − ref. variance | relMSE | MSE vs ours |");
            let _ = writeln!(o, "|---|---|---|---|---|---|---|---|");
            let ours = rows
                .iter()
                .find(|r| r.estimator == "unidirectional")
                .map(|r| r.mse_corrected);
            for row in rows {
                let _ = writeln!(
                    o,
                    "| {} | {} | {} | {} | {} | {} | {} | {} |",
                    row.estimator,
                    row.status,
                    row.spp.map_or("–".into(), |x| x.to_string()),
                    row.seconds.map_or("–".into(), |x| format!("{x:.1}")),
                    fx(row.mse),
                    fx(row.mse_corrected),
                    fx(row.rel_mse),
                    ours.map_or("–".into(), |u| format!("{}×", fx(row.mse_corrected / u)))
                );
            }
            let _ = writeln!(o, "\n![renders and error maps]({})\n", rel("images.png"));
        }
    }

    // ---- layered_sample
    let _ = writeln!(
        o,
        "## layered_sample: absorbed samples and weight variance\n"
    );
    let _ = writeln!(
        o,
        "The weighted walk behind `layered_sample` (the same for every Monte Carlo estimator) on every \
         bench material, from normal and 60° incidence: the fraction of calls that return no sample, the \
         relative variance of the weight per channel (E[w²]/E[w]² − 1) and the albedo E[w]; {} calls each.\n",
        r.samples.first().map_or(0, |_| if r.cfg.quick { 20_000 } else { 200_000 })
    );
    let _ = writeln!(
        o,
        "| material | θi | no sample | rel. var. R | G | B | albedo | ns per call |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|");
    for s in &r.samples {
        let _ = writeln!(
            o,
            "| {} | {:.0}° | {:.1}% | {:.2} | {:.2} | {:.2} | {:.3}, {:.3}, {:.3} | {:.0} |",
            s.material,
            s.theta,
            100.0 * s.none,
            s.rel_var[0],
            s.rel_var[1],
            s.rel_var[2],
            s.albedo[0],
            s.albedo[1],
            s.albedo[2],
            s.ns
        );
    }
    let _ = writeln!(o);

    // ---- references
    let _ = writeln!(o, "## References and the agreement check\n");
    let _ = writeln!(
        o,
        "Reference = inverse-variance combination of the long runs of the three unbiased estimators. z = |ours − \
         baseline| / √(se² + se²) per channel, for each baseline; a case passes when every channel of both has \
         z ≤ 3 (plus 1e-6 + 1e-5·|f| for float rounding).\n"
    );
    let _ = writeln!(
        o,
        "| material | directions | reference f (R G B) | rel. std. error | z vs GHZ18 (R G B) | z vs RW (R G B) | check |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|");
    for c in r.cases {
        let d = rel_den(c.reference);
        let rse = (0..3)
            .map(|k| c.reference_se[k] / d[k])
            .fold(0.0f64, f64::max);
        let z = |b: usize| c.z[b].map_or("–".into(), |z| z.map(|x| format!("{x:.1}")).join(" "));
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {} | {} | {} |",
            c.material,
            c.pair.name,
            c.reference.map(fx).join(" "),
            fx(rse),
            z(BI),
            z(RW),
            match c.agree {
                Some(true) => "pass",
                Some(false) => "**FAIL**",
                None => "not checked",
            }
        );
    }
    o.push('\n');

    // ---- materials
    let _ = writeln!(o, "## Materials and direction pairs\n");
    let _ = writeln!(
        o,
        "From `{}` (reconstructed from the paper's section 5 text; GHZ18's figure-2 configurations were not \
         available here, so `ghz18_*` are the canonical stacks of that kind: a rough dielectric over a scattering \
         medium with albedo 0.5/0.95 channels over a diffuse or a conductor base).\n",
        cfg.materials.display()
    );
    let _ = writeln!(o, "| material | stack (top first) |");
    let _ = writeln!(o, "|---|---|");
    for m in r.materials {
        let _ = writeln!(o, "| [{}]({}) | {} |", m.name, m.file, m.summary);
    }
    let _ = writeln!(o, "\n| directions | wi (θ, φ) | wo (θ, φ) |\n|---|---|---|");
    for p in r.pairs {
        let _ = writeln!(
            o,
            "| {} | {}°, {}° | {}°, {}° |",
            p.name, p.wi_deg[0], p.wi_deg[1], p.wo_deg[0], p.wo_deg[1]
        );
    }
    let _ = writeln!(
        o,
        "\nFiles: `results/cases.csv` (every number per material and direction pair), `results/curves.csv`, \
         `results/table1.csv`, `results/sweeps.csv`, `results/images.csv`."
    );
    o
}

// -------------------------------------------------------------------------------- main

fn main() {
    let cfg = parse_args();
    let t0 = Instant::now();
    // Estimators that are not written yet panic inside the library; the C boundary turns that
    // into LAYERED_STATUS_INTERNAL. Report the first panic only.
    let first = std::sync::atomic::AtomicBool::new(true);
    std::panic::set_hook(Box::new(move |info| {
        if first.swap(false, std::sync::atomic::Ordering::Relaxed) {
            eprintln!("layered-bench: a library call panicked (reported once): {info}");
        }
    }));
    if let Err(e) = load_font(&cfg) {
        eprintln!("layered-bench: {e}");
        std::process::exit(1);
    }
    std::fs::create_dir_all(&cfg.out).expect("cannot create the output directory");
    let pairs = load_pairs(&cfg.directions);
    let materials = load_materials(&cfg.materials, cfg.only.as_deref());
    eprintln!(
        "layered-bench: {} materials x {} direction pairs, {} mode",
        materials.len(),
        pairs.len(),
        if cfg.quick { "quick" } else { "full" }
    );
    let mut cases = Vec::new();
    for (i, m) in materials.iter().enumerate() {
        let t = Instant::now();
        let c = run_material(&cfg, m, &pairs, (i as u64 + 1) << 52);
        eprintln!(
            "  {:<24} {:>5.1} s  eff ratio over the better baseline (min channel) per pair: {}",
            m.name,
            t.elapsed().as_secs_f64(),
            c.iter()
                .map(|c| c.eff_ratio_best().map_or("-".into(), |r| format!(
                    "{:.2}",
                    r.iter()
                        .copied()
                        .filter(|x| x.is_finite())
                        .fold(f64::INFINITY, f64::min)
                )))
                .collect::<Vec<_>>()
                .join(" ")
        );
        cases.extend(c);
    }
    let mut by_material: BTreeMap<&str, Vec<&Case>> = BTreeMap::new();
    for c in &cases {
        by_material.entry(c.material.as_str()).or_default().push(c);
    }
    let t1: Vec<Table1> = BASELINES
        .iter()
        .flat_map(|&b| {
            materials
                .iter()
                .filter_map(|m| table1(&m.name, by_material.get(m.name.as_str())?, b))
                .collect::<Vec<_>>()
        })
        .collect();
    write(&cfg.out.join("cases.csv"), &cases_csv(&cases));
    write(&cfg.out.join("curves.csv"), &curves_csv(&cases));
    write(&cfg.out.join("table1.csv"), &table1_csv(&t1));

    let mut charts = Vec::new();
    let panels: Vec<Panel> = materials
        .iter()
        .filter_map(|m| {
            let cs = by_material.get(m.name.as_str())?;
            let lines = MC
                .into_iter()
                .map(|e| {
                    (
                        e,
                        material_curve(cs, e)
                            .iter()
                            .map(|p| (p.secs, p.rel_mse.sqrt()))
                            .collect::<Vec<_>>(),
                    )
                })
                .filter(|l| !l.1.is_empty())
                .collect();
            let ap: Vec<&Case> = cs.iter().copied().filter(|c| c.approx.is_some()).collect();
            let points = if ap.len() == cs.len() && !ap.is_empty() {
                let k = ap.len() as f64;
                let t = ap
                    .iter()
                    .map(|c| c.approx.as_ref().unwrap().secs)
                    .sum::<f64>()
                    / k;
                let e = (ap
                    .iter()
                    .map(|c| c.approx_bias().unwrap().powi(2))
                    .sum::<f64>()
                    / k)
                    .sqrt();
                vec![(APPROX, (t, e))]
            } else {
                Vec::new()
            };
            Some(Panel {
                title: m.name.clone(),
                lines,
                points,
                xlog: true,
            })
        })
        .collect();
    match chart(
        &cfg.out,
        "error_vs_time",
        "relative RMSE vs CPU time per estimate (mean over direction pairs)",
        &panels,
        4,
        "seconds",
        "rel. RMSE",
        false,
    ) {
        Ok(()) => charts.push("error_vs_time".to_string()),
        Err(e) => eprintln!("layered-bench: chart error_vs_time failed: {e}"),
    }

    let sweeps = if cfg.skip_sweeps {
        Vec::new()
    } else {
        eprintln!("layered-bench: stability sweeps");
        run_sweeps(&cfg)
    };
    write(&cfg.out.join("sweeps.csv"), &sweeps_csv(&sweeps));
    if !sweeps.is_empty() {
        let names: Vec<&str> = {
            let mut v: Vec<&str> = sweeps.iter().map(|p| p.sweep).collect();
            v.dedup();
            v
        };
        let logx = |n: &str| n == "top roughness" || n == "optical depth";
        for (stem, title, ylabel, f) in [
            (
                "sweeps_error",
                "stability sweeps: relative error at a fixed CPU budget",
                "rel. error",
                Box::new(|p: &SweepPoint, e: usize| p.error(e))
                    as Box<dyn Fn(&SweepPoint, usize) -> Option<f64>>,
            ),
            (
                "sweeps_zero",
                "stability sweeps: share of zero (or invalid) one-path results",
                "rate",
                Box::new(|p: &SweepPoint, e: usize| {
                    p.runs[e]
                        .as_ref()
                        .ok()
                        .filter(|_| e != APPROX)
                        .map(|st| ((st.zeros + st.invalid()) as f64 / st.n as f64).max(1e-4))
                }),
            ),
        ] {
            let panels: Vec<Panel> = names
                .iter()
                .map(|n| Panel {
                    title: n.to_string(),
                    lines: (0..ESTIMATORS.len())
                        .map(|e| {
                            (
                                e,
                                sweeps
                                    .iter()
                                    .filter(|p| p.sweep == *n)
                                    .filter_map(|p| f(p, e).map(|y| (p.value, y)))
                                    .collect::<Vec<_>>(),
                            )
                        })
                        .filter(|l| !l.1.is_empty())
                        .collect(),
                    points: Vec::new(),
                    xlog: logx(n),
                })
                .collect();
            if let Err(e) = chart(
                &cfg.out,
                stem,
                title,
                &panels,
                3,
                "parameter",
                ylabel,
                false,
            ) {
                eprintln!("layered-bench: chart {stem} failed: {e}");
            }
        }
    }
    let images = cfg.images.as_ref().map(|d| run_images(&cfg, d));
    if let Some(Err(e)) = &images {
        eprintln!("layered-bench: image comparison failed: {e}");
    }
    let n_sample = if cfg.quick { 20_000 } else { 200_000 };
    let samples: Vec<SampleStats> = materials
        .iter()
        .flat_map(|m| [0.0, 60.0].map(|t| sample_stats(m, t, n_sample)))
        .collect();
    let seconds = t0.elapsed().as_secs_f64();
    let report = Report {
        cfg: &cfg,
        materials: &materials,
        pairs: &pairs,
        cases: &cases,
        t1: &t1,
        sweeps: &sweeps,
        images,
        samples,
        seconds,
        charts,
    };
    let md = markdown(&report);
    if let Some(p) = &cfg.md {
        write(p, &md);
        eprintln!("layered-bench: wrote {}", p.display());
    } else {
        println!("{md}");
    }
    let fails = cases.iter().filter(|c| c.agree == Some(false)).count();
    if fails > 0 {
        eprintln!("layered-bench: !!! {fails} AGREEMENT FAILURES (see the page) !!!");
    }
    eprintln!("layered-bench: done in {seconds:.1} s");
}
