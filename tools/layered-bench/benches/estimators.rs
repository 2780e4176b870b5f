//! Benchmark of the C entry points: ns per `layered_eval` (one path), `layered_sample` and
//! `layered_pdf`, and the per-sample variance of `layered_eval`, for a few materials and
//! direction pairs.
//!
//! Run with `cargo bench -p layered-bench --bench estimators` (about 1-2 minutes on one core)
//! or `LAYERED_BENCH_QUICK=1 cargo bench -p layered-bench --bench estimators` (about 10 s). An
//! optional argument filters the cases by substring of the material name:
//! `cargo bench -p layered-bench --bench estimators -- conductor`.
//!
//! Method: everything runs on the calling thread. Each function is warmed up, then timed in
//! `reps` repetitions of `calls` calls each (`calls` calibrated so that one repetition takes a
//! fixed wall time); the table reports the median ns per call over the repetitions and the
//! interquartile range relative to the median. Inputs (material pointer, directions, seeds) go
//! through `black_box`, and so do the outputs. The variance of `layered_eval` is estimated
//! separately from `n_var` calls with independent seeds (one path each), per RGB channel, with
//! the relative standard deviation sqrt(var)/mean and the efficiency 1/(var * t_eval), where
//! var is the mean of the channel variances and t_eval the median seconds per eval call.
//!
//! The table goes to stdout and a CSV with every number to `target/bench/estimators.csv`.

use std::fmt::Write as _;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use layered::ffi::{layered_eval, layered_eval_ex, layered_pdf, layered_sample, layered_validate};
use layered::stack::{resolve, Stack};
use layered::{
    LayeredError, LayeredEvalStats, LayeredLayer, LayeredMaterial, LayeredParam, LayeredSample,
    LayeredShadingPoint, LayeredStatus,
};
use layered_bench::clock::thread_cpu_seconds;

/// Knobs of one run.
struct Config {
    /// Wall time of warm-up per function.
    warmup: Duration,
    /// Target wall time of one timed repetition.
    rep_time: Duration,
    /// Timed repetitions per function.
    reps: usize,
    /// Independent seeds for the variance of eval.
    n_var: u64,
    quick: bool,
}

impl Config {
    fn from_env() -> Self {
        let quick = std::env::var("LAYERED_BENCH_QUICK").is_ok_and(|v| !v.is_empty() && v != "0");
        if quick {
            Config {
                warmup: Duration::from_millis(10),
                rep_time: Duration::from_millis(3),
                reps: 7,
                n_var: 50_000,
                quick,
            }
        } else {
            Config {
                warmup: Duration::from_millis(100),
                rep_time: Duration::from_millis(25),
                reps: 15,
                n_var: 500_000,
                quick,
            }
        }
    }
}

fn material(name: &str, layers: &[LayeredLayer]) -> (String, LayeredMaterial) {
    let mut m = LayeredMaterial::new();
    for l in layers {
        assert!(m.push(*l), "too many layers in {name}");
    }
    let mut err = LayeredError::default();
    let status = unsafe { layered_validate(&m, &mut err) };
    assert_eq!(
        status,
        LayeredStatus::Ok,
        "benchmark material {name} does not validate (layer {})",
        err.layer
    );
    (name.to_string(), m)
}

fn materials() -> Vec<(String, LayeredMaterial)> {
    const GOLD_ETA: [f32; 3] = [0.2, 0.92, 1.1];
    const GOLD_K: [f32; 3] = [3.91, 2.45, 2.14];
    // The 3-interface stack of materials/three_interfaces.json.
    let mut inner = LayeredLayer::dielectric(1.3, 0.2);
    inner.alpha_v = LayeredParam::constant(0.1);
    vec![
        material(
            "coated diffuse",
            &[
                LayeredLayer::dielectric(1.5, 0.1),
                LayeredLayer::diffuse([0.8; 3]),
            ],
        ),
        material(
            "coated diffuse smooth",
            &[
                LayeredLayer::dielectric(1.5, 0.001),
                LayeredLayer::diffuse([0.8; 3]),
            ],
        ),
        material(
            "coated conductor",
            &[
                LayeredLayer::dielectric(1.5, 0.1),
                LayeredLayer::conductor(GOLD_ETA, GOLD_K, 0.1),
            ],
        ),
        material(
            "coat+medium+conductor",
            &[
                LayeredLayer::dielectric(1.5, 0.1),
                LayeredLayer::medium(0.5, [1.0; 3], [0.8; 3], 0.0),
                LayeredLayer::conductor(GOLD_ETA, GOLD_K, 0.01),
            ],
        ),
        material(
            "3 interfaces 2 media",
            &[
                LayeredLayer::dielectric(1.5, 0.1),
                LayeredLayer::medium(0.5, [1.0; 3], [0.9; 3], 0.0),
                inner,
                LayeredLayer::medium(1.0, [0.3, 1.0, 3.0], [0.8, 0.6, 0.4], 0.5),
                LayeredLayer::diffuse([0.5; 3]),
            ],
        ),
    ]
}

/// Unit direction at polar angle `theta` and azimuth `phi` (degrees).
fn dir(theta: f32, phi: f32) -> [f32; 3] {
    let (t, p) = (theta.to_radians(), phi.to_radians());
    [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()]
}

/// (name, wi, wo).
fn directions() -> Vec<(&'static str, [f32; 3], [f32; 3])> {
    vec![
        ("normal", [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]),
        // wo is the mirror direction of wi.
        ("oblique 60 specular", dir(60.0, 0.0), dir(60.0, 180.0)),
        // 90 degrees of azimuth away from the mirror plane.
        ("off-specular 30/45", dir(30.0, 0.0), dir(45.0, 90.0)),
    ]
}

fn cpu_clock_available() -> bool {
    thread_cpu_seconds().is_some()
}

/// Robust summary of per-call times (ns) over repetitions.
#[derive(Clone, Copy, Debug, Default)]
struct Timing {
    median: f64,
    /// Median of the wall-clock times (equal to `median` without a CPU clock).
    wall_median: f64,
    q1: f64,
    q3: f64,
    min: f64,
    max: f64,
    calls: u64,
    reps: usize,
}

impl Timing {
    fn spread_pct(&self) -> f64 {
        100.0 * (self.q3 - self.q1) / self.median
    }
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let x = q * (sorted.len() - 1) as f64;
    let (i, f) = (x.floor() as usize, x.fract());
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] * (1.0 - f) + sorted[j] * f
}

/// Times `f(seed)`: warm-up (also calibrates calls per repetition), then `reps` repetitions.
/// Every call gets a fresh seed, so the timing averages over random paths.
fn time_calls(cfg: &Config, seed_base: u64, mut f: impl FnMut(u64)) -> Timing {
    let mut seed = seed_base;
    let start = Instant::now();
    let mut n = 0u64;
    while start.elapsed() < cfg.warmup || n < 16 {
        for _ in 0..16 {
            f(black_box(seed));
            seed = seed.wrapping_add(1);
        }
        n += 16;
    }
    let per_call = start.elapsed().as_secs_f64() / n as f64;
    let calls = ((cfg.rep_time.as_secs_f64() / per_call) as u64).max(16);
    let cpu = cpu_clock_available();
    let (mut ns, mut wall): (Vec<f64>, Vec<f64>) = (0..cfg.reps)
        .map(|_| {
            let c0 = if cpu { thread_cpu_seconds() } else { None };
            let t = Instant::now();
            for _ in 0..calls {
                f(black_box(seed));
                seed = seed.wrapping_add(1);
            }
            let w = t.elapsed().as_secs_f64();
            let c = match (c0, thread_cpu_seconds()) {
                (Some(a), Some(b)) if cpu => b - a,
                _ => w,
            };
            (c * 1e9 / calls as f64, w * 1e9 / calls as f64)
        })
        .unzip();
    ns.sort_by(f64::total_cmp);
    wall.sort_by(f64::total_cmp);
    Timing {
        median: quantile(&ns, 0.5),
        wall_median: quantile(&wall, 0.5),
        q1: quantile(&ns, 0.25),
        q3: quantile(&ns, 0.75),
        min: ns[0],
        max: ns[ns.len() - 1],
        calls,
        reps: cfg.reps,
    }
}

/// Per-channel mean and (unbiased) variance of one-path `layered_eval` over `n` seeds.
struct Variance {
    mean: [f64; 3],
    var: [f64; 3],
    zeros: u64,
}

fn eval_variance(m: &LayeredMaterial, wi: &[f32; 3], wo: &[f32; 3], n: u64) -> Variance {
    let (mut mean, mut m2) = ([0.0f64; 3], [0.0f64; 3]);
    let mut zeros = 0;
    let p = LayeredShadingPoint::default();
    for i in 0..n {
        let mut f = [0.0f32; 3];
        let s = unsafe {
            layered_eval(
                m,
                &p,
                wi.as_ptr(),
                wo.as_ptr(),
                0x5EED_0000_0000 + i,
                f.as_mut_ptr(),
            )
        };
        assert_eq!(s, LayeredStatus::Ok);
        zeros += (f == [0.0; 3]) as u64;
        // Welford.
        let k = (i + 1) as f64;
        for c in 0..3 {
            let x = f64::from(f[c]);
            let d = x - mean[c];
            mean[c] += d / k;
            m2[c] += d * (x - mean[c]);
        }
    }
    let var = m2.map(|v| v / (n.max(2) - 1) as f64);
    Variance { mean, var, zeros }
}

struct Row {
    material: String,
    dirs: &'static str,
    wi: [f32; 3],
    wo: [f32; 3],
    eval: Timing,
    sample: Timing,
    pdf: Timing,
    validate: Timing,
    resolve: Timing,
    var: Variance,
    n_var: u64,
    verts_per_path: f64,
    cap_hits: u32,
    absorbed: f64,
}

impl Row {
    fn rsd(&self) -> [f64; 3] {
        std::array::from_fn(|c| self.var.var[c].sqrt() / self.var.mean[c])
    }
    fn mean_var(&self) -> f64 {
        self.var.var.iter().sum::<f64>() / 3.0
    }
    /// 1 / (variance * seconds per eval).
    fn efficiency(&self) -> f64 {
        1.0 / (self.mean_var() * self.eval.median * 1e-9)
    }
    /// 1 / (relative variance * seconds per eval): scale-free, comparable across materials.
    fn rel_efficiency(&self) -> f64 {
        let rel = self.rsd().iter().map(|r| r * r).sum::<f64>() / 3.0;
        1.0 / (rel * self.eval.median * 1e-9)
    }
}

fn run_case(
    cfg: &Config,
    name: &str,
    m: &LayeredMaterial,
    dirs: &'static str,
    wi: [f32; 3],
    wo: [f32; 3],
) -> Row {
    let p = LayeredShadingPoint::default();
    let mptr: *const LayeredMaterial = m;
    let eval = time_calls(cfg, 1, |seed| {
        let mut f = [0.0f32; 3];
        let s = unsafe {
            layered_eval(
                black_box(mptr),
                black_box(&p),
                black_box(&wi).as_ptr(),
                black_box(&wo).as_ptr(),
                seed,
                f.as_mut_ptr(),
            )
        };
        black_box((s, f));
    });
    let mut absorbed = (0u64, 0u64);
    let sample = time_calls(cfg, 1 << 40, |seed| {
        let mut out = LayeredSample::default();
        let s = unsafe {
            layered_sample(
                black_box(mptr),
                black_box(&p),
                black_box(&wi).as_ptr(),
                seed,
                &mut out,
            )
        };
        absorbed.0 += (out.flags == 0) as u64;
        absorbed.1 += 1;
        black_box((s, out));
    });
    let pdf = time_calls(cfg, 2 << 40, |seed| {
        let mut out = 0.0f32;
        let s = unsafe {
            layered_pdf(
                black_box(mptr),
                black_box(&p),
                black_box(&wi).as_ptr(),
                black_box(&wo).as_ptr(),
                seed,
                &mut out,
            )
        };
        black_box((s, out));
    });
    // Boundary cost alone: every call validates the descriptor before resolving the stack.
    let validate = time_calls(cfg, 0, |_| {
        let s = unsafe { layered_validate(black_box(mptr), std::ptr::null_mut()) };
        black_box(s);
    });
    // Validation plus resolving the stack (textures, reductions), returned by value as every
    // entry point does before the estimator runs.
    let resolve = time_calls(cfg, 0, |_| {
        black_box(resolve(black_box(m), black_box(&p)).is_ok());
    });
    let var = eval_variance(m, &wi, &wo, cfg.n_var);
    // Path statistics from one many-path call.
    let mut stats = LayeredEvalStats::default();
    let mut f = [0.0f32; 3];
    let paths = 10_000;
    let s = unsafe {
        layered_eval_ex(
            m,
            &p,
            wi.as_ptr(),
            wo.as_ptr(),
            7,
            paths,
            f.as_mut_ptr(),
            &mut stats,
        )
    };
    assert_eq!(s, LayeredStatus::Ok);
    Row {
        material: name.to_string(),
        dirs,
        wi,
        wo,
        eval,
        sample,
        pdf,
        validate,
        resolve,
        var,
        n_var: cfg.n_var,
        verts_per_path: stats.vertices as f64 / paths as f64,
        cap_hits: stats.cap_hits,
        absorbed: absorbed.0 as f64 / absorbed.1.max(1) as f64,
    }
}

fn fmt_t(t: &Timing) -> String {
    format!("{:>7.0} ±{:>4.1}%", t.median, t.spread_pct() / 2.0)
}

fn fmt3(v: [f64; 3], prec: usize) -> String {
    v.map(|x| {
        if x.is_finite() {
            format!("{x:.prec$e}")
        } else {
            "-".to_string()
        }
    })
    .join(" ")
}

fn fmt3f(v: [f64; 3]) -> String {
    v.map(|x| {
        if x.is_finite() && x.abs() >= 0.01 {
            format!("{x:.3}")
        } else if x.is_finite() {
            format!("{x:.1e}")
        } else {
            "-".to_string()
        }
    })
    .join(" ")
}

fn print_tables(rows: &[Row]) {
    println!();
    println!(
        "{:<22} {:<20} {:>14} {:>14} {:>14} {:>8} {:>8} {:>10} {:>7}",
        "material",
        "directions",
        "eval ns",
        "sample ns",
        "pdf ns",
        "valid ns",
        "resol ns",
        "verts/path",
        "absorb"
    );
    println!("{}", "-".repeat(126));
    for r in rows {
        println!(
            "{:<22} {:<20} {:>14} {:>14} {:>14} {:>8.0} {:>8.0} {:>10.2} {:>6.1}%",
            r.material,
            r.dirs,
            fmt_t(&r.eval),
            fmt_t(&r.sample),
            fmt_t(&r.pdf),
            r.validate.median,
            r.resolve.median,
            r.verts_per_path,
            100.0 * r.absorbed
        );
    }
    println!();
    println!(
        "{:<22} {:<20} {:>26} {:>26} {:>21} {:>9} {:>9}",
        "material",
        "directions",
        "mean f (R G B)",
        "var/sample (R G B)",
        "RSD (R G B)",
        "eff",
        "rel eff"
    );
    println!("{}", "-".repeat(139));
    for r in rows {
        println!(
            "{:<22} {:<20} {:>26} {:>26} {:>21} {:>9.2e} {:>9.2e}",
            r.material,
            r.dirs,
            fmt3(r.var.mean, 2),
            fmt3(r.var.var, 2),
            fmt3f(r.rsd()),
            r.efficiency(),
            r.rel_efficiency()
        );
    }
    println!();
    println!(
        "time: median ns per call over repetitions, ± half the interquartile range; \
         valid: layered_validate alone; resol: validate + stack::resolve (both part of every call)"
    );
    println!(
        "variance: one-path layered_eval over independent seeds; RSD = sqrt(var)/mean; \
         eff = 1/(mean channel var * eval s); rel eff = 1/(mean channel RSD^2 * eval s)"
    );
    let caps: u32 = rows.iter().map(|r| r.cap_hits).sum();
    if caps > 0 {
        println!("WARNING: {caps} paths hit the safety cap");
    }
}

fn csv(rows: &[Row], cfg: &Config) -> String {
    let mut s = String::new();
    let mut header = vec![
        "material".to_string(),
        "directions".into(),
        "wi_x".into(),
        "wi_y".into(),
        "wi_z".into(),
        "wo_x".into(),
        "wo_y".into(),
        "wo_z".into(),
    ];
    for f in ["eval", "sample", "pdf", "validate", "resolve"] {
        for q in ["median", "q1", "q3", "min", "max", "wall_median"] {
            header.push(format!("{f}_ns_{q}"));
        }
        header.push(format!("{f}_calls_per_rep"));
    }
    header.extend(
        [
            "reps",
            "n_var",
            "mean_r",
            "mean_g",
            "mean_b",
            "var_r",
            "var_g",
            "var_b",
            "rsd_r",
            "rsd_g",
            "rsd_b",
            "zero_fraction",
            "efficiency",
            "rel_efficiency",
            "verts_per_path",
            "cap_hits",
            "sample_absorbed_fraction",
            "quick",
        ]
        .map(String::from),
    );
    writeln!(s, "{}", header.join(",")).unwrap();
    for r in rows {
        let mut v: Vec<String> = vec![format!("\"{}\"", r.material), format!("\"{}\"", r.dirs)];
        v.extend(r.wi.iter().chain(&r.wo).map(|x| format!("{x:.6}")));
        for t in [&r.eval, &r.sample, &r.pdf, &r.validate, &r.resolve] {
            v.extend(
                [t.median, t.q1, t.q3, t.min, t.max, t.wall_median].map(|x| format!("{x:.2}")),
            );
            v.push(t.calls.to_string());
        }
        v.push(r.eval.reps.to_string());
        v.push(r.n_var.to_string());
        v.extend(
            r.var
                .mean
                .iter()
                .chain(&r.var.var)
                .map(|x| format!("{x:.6e}")),
        );
        v.extend(r.rsd().map(|x| format!("{x:.6}")));
        v.push(format!("{:.6}", r.var.zeros as f64 / r.n_var as f64));
        v.push(format!("{:.6e}", r.efficiency()));
        v.push(format!("{:.6e}", r.rel_efficiency()));
        v.push(format!("{:.4}", r.verts_per_path));
        v.push(r.cap_hits.to_string());
        v.push(format!("{:.6}", r.absorbed));
        v.push((cfg.quick as u8).to_string());
        writeln!(s, "{}", v.join(",")).unwrap();
    }
    s
}

/// The time the exact reductions save: one eval path on the stack as resolved, and on the same
/// stack with nothing reduced (null interfaces kept as pass-through interfaces, empty media as
/// slabs, no single-interface closed form). Both give the same expected value (tests/smooth.rs).
fn reductions(cfg: &Config) {
    use layered::estimator;
    use layered::rng::Sampler;
    use layered::stack::{resolve_with, Reduce};
    let m = LayeredMaterial::new;
    let mut cases: Vec<(&str, LayeredMaterial)> = Vec::new();
    let mut a = m();
    for l in [
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::null(),
        LayeredLayer::medium(0.3, [1.0; 3], [0.8; 3], 0.2),
        LayeredLayer::null(),
        LayeredLayer::medium(0.3, [1.0; 3], [0.8; 3], 0.2),
        LayeredLayer::null(),
        LayeredLayer::diffuse([0.8; 3]),
    ] {
        a.push(l);
    }
    cases.push(("medium split by nulls", a));
    let mut b = m();
    for l in [
        LayeredLayer::dielectric(1.5, 0.1),
        LayeredLayer::medium(0.0, [5.0; 3], [0.5; 3], 0.0),
        LayeredLayer::medium(1.0, [0.0; 3], [0.5; 3], 0.0),
        LayeredLayer::conductor([0.2, 0.92, 1.1], [3.91, 2.45, 2.14], 0.2),
    ] {
        b.push(l);
    }
    cases.push(("empty media", b));
    let mut c = m();
    c.push(LayeredLayer::dielectric(1.5, 0.3));
    c.push(LayeredLayer::null());
    cases.push(("single interface", c));
    println!();
    println!("exact reductions: ns per eval path, as resolved vs unreduced (same expected value)");
    println!(
        "{:<24} {:>12} {:>12} {:>8}",
        "stack", "reduced", "unreduced", "saved"
    );
    let p = LayeredShadingPoint::default();
    let (wi, wo) = (glam_dir(dir(30.0, 0.0)), glam_dir(dir(45.0, 150.0)));
    for (name, mat) in &cases {
        let mut t = [0.0; 2];
        for (k, reduce) in [Reduce::All, Reduce::Nothing].into_iter().enumerate() {
            let s = resolve_with(mat, &p, reduce, &mut |_| {}).expect("valid stack");
            t[k] = time_calls(cfg, 1, |seed| {
                let mut rng = Sampler::new(seed);
                black_box(estimator::eval(black_box(&s), wi, wo, 1, &mut rng));
            })
            .median;
        }
        println!(
            "{name:<24} {:>9.0} ns {:>9.0} ns {:>7.0}%",
            t[0],
            t[1],
            100.0 * (1.0 - t[0] / t[1])
        );
    }
}

fn glam_dir(d: [f32; 3]) -> glam::Vec3 {
    glam::Vec3::from_array(d).normalize()
}

fn main() {
    let cfg = Config::from_env();
    // `cargo bench` passes `--bench`; the first other argument filters material names.
    let filter = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let t0 = Instant::now();
    println!(
        "liblayered estimator benchmark ({} mode, 1 thread): {} reps x {:?} per function, \
         {} seeds for the variance",
        if cfg.quick { "quick" } else { "full" },
        cfg.reps,
        cfg.rep_time,
        cfg.n_var
    );
    println!(
        "clock: {}",
        if cpu_clock_available() {
            "thread CPU time (CLOCK_THREAD_CPUTIME_ID); wall-clock medians are in the CSV"
        } else {
            "wall time (std::time::Instant)"
        }
    );
    println!(
        "sizeof(LayeredMaterial) = {} B, sizeof(Stack) = {} B",
        std::mem::size_of::<LayeredMaterial>(),
        std::mem::size_of::<Stack>()
    );
    let mut rows = Vec::new();
    for (name, m) in materials() {
        if filter.as_ref().is_some_and(|f| !name.contains(f.as_str())) {
            continue;
        }
        for (dirs, wi, wo) in directions() {
            let r = run_case(&cfg, &name, &m, dirs, wi, wo);
            eprintln!(
                "  {name:<22} {dirs:<20} eval {:.0} ns  sample {:.0} ns  pdf {:.0} ns",
                r.eval.median, r.sample.median, r.pdf.median
            );
            rows.push(r);
        }
    }
    print_tables(&rows);
    if filter.is_none() {
        reductions(&cfg);
    }

    let dir = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        // The workspace's target directory, two levels above this crate (tools/layered-bench).
        .unwrap_or_else(|| {
            let crate_dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
            crate_dir
                .ancestors()
                .nth(2)
                .unwrap_or(&crate_dir)
                .join("target")
        })
        .join("bench");
    let path = dir.join("estimators.csv");
    match std::fs::create_dir_all(&dir).and_then(|_| std::fs::write(&path, csv(&rows, &cfg))) {
        Ok(()) => println!("CSV: {}", path.display()),
        Err(e) => eprintln!("could not write {}: {e}", path.display()),
    }
    println!("total {:.1} s", t0.elapsed().as_secs_f64());
}
