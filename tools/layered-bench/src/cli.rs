//! The command line: flags, defaults and the run times they set.

use std::path::PathBuf;

/// Knobs of one run.
#[derive(Clone, Debug)]
pub struct Config {
    pub quick: bool,
    /// Factor on the CPU seconds of the long runs, curves and sweep references (`--scale`).
    pub scale: f64,
    /// CPU seconds of each long run (reference and efficiency), per estimator and case.
    pub long_secs: f64,
    /// CPU seconds of the RMSE-vs-time curve, per estimator and case.
    pub curve_secs: f64,
    /// Independent repetitions per sample count.
    pub reps: usize,
    /// Sample counts of the curves (cut where the curve budget ends).
    pub counts: Vec<u32>,
    /// Sweeps: CPU seconds of each reference run and of the fixed time budget.
    pub sweep_ref_secs: f64,
    pub sweep_budget_secs: f64,
    pub materials: PathBuf,
    pub directions: PathBuf,
    pub out: PathBuf,
    pub md: Option<PathBuf>,
    pub images: Option<PathBuf>,
    pub only: Option<String>,
    pub skip_sweeps: bool,
    pub font: Option<PathBuf>,
}

/// Prints the usage and exits with status 1.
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

/// The configuration from the command line (`--quick` overrides the run times).
pub fn parse_args() -> Config {
    parse(std::env::args().skip(1))
}

/// The configuration from these arguments (the program name left out).
pub fn parse(mut args: impl Iterator<Item = String>) -> Config {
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
