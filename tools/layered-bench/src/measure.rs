//! Timed calls: one-path `layered_eval` runs for a CPU budget, RMSE-vs-time curves of
//! `layered_eval_ex` calls of N paths, the approximate estimator's cost, and the raw estimator
//! output (before the API sanitises it) for the sweeps. Time is the thread's CPU time.

use std::hint::black_box;
use std::panic::{catch_unwind, AssertUnwindSafe};

use glam::Vec3;
use layered::ffi::{layered_eval, layered_eval_ex};
use layered::rng::Sampler;
use layered::{LayeredEvalStats, LayeredMaterial, LayeredShadingPoint, LayeredStatus};
use layered_bench::clock::cpu_now;

use crate::cli::Config;
use crate::inputs::Pair;
use crate::stats::{rel_sq_err, Stats};

/// One `layered_eval` call (one path), inputs and output through `black_box`.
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

/// One `layered_eval_ex` call of `n` paths.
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
pub fn long_run(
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
pub fn available(m: &LayeredMaterial, pair: &Pair) -> Result<(), LayeredStatus> {
    eval1(m, &pair.wi, &pair.wo, 1).map(|_| ())
}

/// One point of an RMSE-vs-time curve.
#[derive(Clone, Debug)]
pub struct CurvePoint {
    pub n: u32,
    /// CPU seconds per estimate (one call of n paths).
    pub secs: f64,
    /// Relative MSE against the reference, averaged over channels and repetitions.
    pub rel_mse: f64,
}

/// The RMSE-vs-time curve: `cfg.reps` independent `layered_eval_ex` calls at every sample count
/// up to `max_n`, timed together, against `reference`.
pub fn curve(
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

/// The approximate estimator: its (deterministic) value and CPU seconds per call.
#[derive(Clone, Debug, Default)]
pub struct Approx {
    pub f: [f64; 3],
    pub secs: f64,
}

/// The approximate estimator's value, and its cost over `secs` of calls (at least 64).
pub fn approx_run(m: &LayeredMaterial, pair: &Pair, secs: f64) -> Result<Approx, LayeredStatus> {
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

/// Raw one-path estimates (before the API's sanitising) from the resolved stack, for `secs`
/// of CPU time; a panic (an estimator not written yet) becomes an error.
pub fn raw_run(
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
