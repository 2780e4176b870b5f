//! `layered-bench`: speed against accuracy of the layered estimators.
//!
//! ```sh
//! cargo run --release -p layered-bench -- [--quick] [options]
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
//!
//! Modules, in the order the data flows: `cli` (flags) → `inputs` (materials and direction
//! pairs) → `measure` (timed calls) and `stats` (their statistics) → `cases` (one material ×
//! pair: references, agreement, curves) → `table1` (equal time / equal quality), `sweeps`
//! (the stability sweeps of `layered_bench::sweep_set`), `images` (the C host's renders),
//! `sampling` (`layered_sample`) → `tables` (CSV), `charts` (SVG + PNG) and `report` (the
//! markdown page, one function per section). `estimators` names the four estimators.

// Index loops over the three RGB channels read better than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use std::collections::BTreeMap;
use std::time::Instant;

mod cases;
mod charts;
mod cli;
mod estimators;
mod image_split;
mod images;
mod inputs;
mod measure;
mod report;
mod sampling;
mod stats;
mod sweeps;
mod table1;
mod tables;
#[cfg(test)]
mod tests;

use cases::{run_material, Case};
use estimators::BASELINES;
use report::{markdown, Report};
use sampling::{sample_stats, SampleStats};
use table1::{table1, Table1};
use tables::{cases_csv, curves_csv, sweeps_csv, table1_csv, write};

fn main() {
    let cfg = cli::parse_args();
    let t0 = Instant::now();
    // Estimators that are not written yet panic inside the library; the C boundary turns that
    // into LAYERED_STATUS_INTERNAL. Report the first panic only.
    let first = std::sync::atomic::AtomicBool::new(true);
    std::panic::set_hook(Box::new(move |info| {
        if first.swap(false, std::sync::atomic::Ordering::Relaxed) {
            eprintln!("layered-bench: a library call panicked (reported once): {info}");
        }
    }));
    if let Err(e) = charts::load_font(&cfg) {
        eprintln!("layered-bench: {e}");
        std::process::exit(1);
    }
    std::fs::create_dir_all(&cfg.out).expect("cannot create the output directory");
    let pairs = inputs::load_pairs(&cfg.directions);
    let materials = inputs::load_materials(&cfg.materials, cfg.only.as_deref());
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
    if charts::error_vs_time(&cfg, &materials, &by_material) {
        charts.push("error_vs_time".to_string());
    }

    let sweeps = if cfg.skip_sweeps {
        Vec::new()
    } else {
        eprintln!("layered-bench: stability sweeps");
        sweeps::run_sweeps(&cfg)
    };
    write(&cfg.out.join("sweeps.csv"), &sweeps_csv(&sweeps));
    charts::sweeps(&cfg, &sweeps);
    let images = cfg.images.as_ref().map(|d| images::run_images(&cfg, d));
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
