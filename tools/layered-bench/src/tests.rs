//! The bench's own checks: the page keeps its sections in order and the CSV rows their
//! columns, on a tiny real run (one material, one pair, a few milliseconds per estimator);
//! the PFM reader and the log-log interpolation on known inputs.

use std::io::Write as _;

use layered::{LayeredLayer, LayeredMaterial};

use crate::cases::{run_material, Case};
use crate::cli::parse;
use crate::estimators::BASELINES;
use crate::images::{read_pfm, read_render};
use crate::inputs::{Material, Pair};
use crate::report::{markdown, Report};
use crate::sampling::sample_stats;
use crate::table1::{loglog_interp, table1};
use crate::tables::{cases_csv, curves_csv, table1_csv};
use layered_bench::dir;

fn tiny_run() -> (crate::cli::Config, Vec<Material>, Vec<Pair>, Vec<Case>) {
    let args = [
        "--quick",
        "--md",
        "docs/results.md",
        "--out",
        "docs/results",
    ];
    let mut cfg = parse(args.iter().map(|s| s.to_string()));
    (cfg.long_secs, cfg.curve_secs, cfg.reps) = (0.01, 0.01, 4);
    let mut m = LayeredMaterial::new();
    m.push(LayeredLayer::dielectric(1.5, 0.1));
    m.push(LayeredLayer::diffuse([0.6, 0.4, 0.2]));
    let mat = Material {
        name: "coated".into(),
        file: "coated.json".into(),
        m,
        summary: "coat over diffuse".into(),
    };
    let pair = Pair {
        name: "oblique".into(),
        wi: dir(60.0, 0.0),
        wo: dir(40.0, 180.0),
        wi_deg: [60.0, 0.0],
        wo_deg: [40.0, 180.0],
    };
    let cases = run_material(&cfg, &mat, std::slice::from_ref(&pair), 1 << 52);
    (cfg, vec![mat], vec![pair], cases)
}

#[test]
fn the_page_keeps_its_sections_and_the_csv_rows_their_columns() {
    let (cfg, materials, pairs, cases) = tiny_run();
    assert_eq!(cases.len(), 1);
    let c = &cases[0];
    assert!(c.failed.iter().all(Option::is_none), "{:?}", c.failed);
    assert!(c.long.iter().all(Option::is_some) && c.approx.is_some());
    let refs: Vec<&Case> = cases.iter().collect();
    let t1: Vec<_> = BASELINES
        .iter()
        .filter_map(|&b| table1("coated", &refs, b))
        .collect();
    assert_eq!(t1.len(), 2);
    let samples = vec![sample_stats(&materials[0], 0.0, 1000)];
    let r = Report {
        cfg: &cfg,
        materials: &materials,
        pairs: &pairs,
        cases: &cases,
        t1: &t1,
        sweeps: &[],
        images: None,
        samples,
        seconds: 1.0,
        charts: vec!["error_vs_time".into()],
    };
    let md = markdown(&r);
    let headings: Vec<&str> = md.lines().filter(|l| l.starts_with('#')).collect();
    assert_eq!(
        headings,
        [
            "# Speed and accuracy of the layered estimators",
            "## Findings (from the numbers below)",
            "## Table 1: ours against each baseline, per material",
            "### Against GHZ18 (bidirectional)",
            "### Against RW (random_walk)",
            "## Efficiency per channel",
            "## Error against time",
            "## Approximate estimator: bias and cost",
            "## Image space: the demo scene through the C host",
            "## layered_sample: absorbed samples and weight variance",
            "## References and the agreement check",
            "## Materials and direction pairs",
        ]
    );
    // The page sits in docs/, the charts in docs/results/.
    assert!(
        md.contains("![error_vs_time](results/error_vs_time.svg)"),
        "{md}"
    );
    // Every table row has as many cells as its header (the line above a `|---` line).
    let lines: Vec<&str> = md.lines().collect();
    let mut cells = 0;
    for (i, l) in lines.iter().enumerate() {
        if !l.starts_with('|') || l.starts_with("|---") {
            continue;
        }
        let n = l.matches(" | ").count();
        if lines
            .get(i + 1)
            .is_some_and(|next| next.starts_with("|---"))
        {
            cells = n;
        } else {
            assert_eq!(n, cells, "row {l}");
        }
    }
    for csv in [cases_csv(&cases), curves_csv(&cases), table1_csv(&t1)] {
        let mut lines = csv.lines();
        let n = lines.next().unwrap().split(',').count();
        for l in lines {
            assert_eq!(l.split(',').count(), n, "{l}");
        }
    }
}

#[test]
fn pfm_reads_either_byte_order_top_row_first() {
    let dir = std::env::temp_dir().join(format!("layered-bench-pfm-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // 2 x 2, rows stored bottom to top: bottom row pixels 1, 2; top row 3, 4.
    let px = [1.0f32, 2.0, 3.0, 4.0];
    for (scale, name) in [(-1.0, "le.pfm"), (1.0, "be.pfm")] {
        let mut f = std::fs::File::create(dir.join(name)).unwrap();
        write!(f, "PF\n2 2\n{scale}\n").unwrap();
        for v in px {
            for _ in 0..3 {
                let b = if scale < 0.0 {
                    v.to_le_bytes()
                } else {
                    v.to_be_bytes()
                };
                f.write_all(&b).unwrap();
            }
        }
        drop(f);
        let img = read_pfm(&dir.join(name)).unwrap();
        assert_eq!((img.w, img.h), (2, 2));
        let firsts: Vec<f32> = img.px.chunks(3).map(|c| c[0]).collect();
        assert_eq!(firsts, [3.0, 4.0, 1.0, 2.0], "{name}");
    }
    std::fs::write(dir.join("short.pfm"), "PF\n2 2\n-1.0\n\0\0").unwrap();
    assert!(read_pfm(&dir.join("short.pfm")).is_err());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn loglog_interpolation_is_exact_on_power_laws() {
    // y = 3 / x: inside the points, and extended with slope -1 outside them.
    let pts: Vec<(f64, f64)> = [1.0, 4.0, 16.0].iter().map(|&x| (x, 3.0 / x)).collect();
    for x in [0.5, 1.0, 2.0, 10.0, 16.0, 100.0] {
        let y = loglog_interp(&pts, x, -1.0);
        assert!((y - 3.0 / x).abs() < 1e-12 * (3.0 / x), "x {x}: {y}");
    }
    assert!(loglog_interp(&[], 1.0, -1.0).is_nan());
}

/// Rounds merged pairwise give the statistics of the whole run, and the tiny run's cases carry
/// every round with a finite jackknife error.
#[test]
fn rounds_merge_into_the_whole_run() {
    use crate::stats::{merge_all, Stats};
    let xs: Vec<[f32; 3]> = (0..1000)
        .map(|i| {
            let x = ((i * 7919) % 1000) as f32 / 1000.0;
            [x, x * x, 1.0 - x]
        })
        .collect();
    let mut whole = Stats::default();
    xs.iter().for_each(|&x| whole.push(x));
    let parts: Vec<Stats> = xs
        .chunks(137)
        .map(|c| {
            let mut s = Stats::default();
            c.iter().for_each(|&x| s.push(x));
            s
        })
        .collect();
    let merged = merge_all(&parts);
    assert_eq!(merged.n, whole.n);
    for c in 0..3 {
        assert!((merged.mean[c] - whole.mean[c]).abs() < 1e-12);
        assert!((merged.var()[c] - whole.var()[c]).abs() < 1e-9 * whole.var()[c]);
    }
    let (_, _, _, cases) = tiny_run();
    for c in &cases {
        assert_eq!(c.rounds[0].len(), crate::cases::ROUNDS);
        for b in BASELINES {
            let se = c.eff_ratio_log_se(b).expect("rounds");
            assert!(se.iter().all(|s| s.is_finite() && *s >= 0.0), "{se:?}");
        }
    }
}

/// An estimator's render rounds are averaged with their sample counts as weights, samples and
/// seconds summed.
#[test]
fn render_rounds_average_by_sample_count() {
    let dir = std::env::temp_dir().join(format!("layered-bench-rounds-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (k, spp, v) in [(0, 1, 1.0f32), (1, 3, 5.0)] {
        let mut f = std::fs::File::create(dir.join(format!("x.r{k}.pfm"))).unwrap();
        write!(f, "PF\n1 1\n-1.0\n").unwrap();
        for _ in 0..3 {
            f.write_all(&v.to_le_bytes()).unwrap();
        }
        std::fs::write(
            dir.join(format!("x.r{k}.log")),
            format!("rendered 1x1, {spp} spp, 2 threads, in 2.500 s (0.1 Mpaths/s): x\n"),
        )
        .unwrap();
    }
    let r = read_render(&dir, "x");
    assert_eq!(r.spp, Some(4));
    assert_eq!(r.seconds, Some(5.0));
    let img = r.img.unwrap();
    assert!(
        img.px.iter().all(|&x| (x - 4.0).abs() < 1e-6),
        "{:?}",
        img.px
    );
    std::fs::remove_file(dir.join("x.r1.pfm")).unwrap();
    assert!(read_render(&dir, "x").img.is_err());
    std::fs::remove_dir_all(&dir).ok();
}

/// Synthetic same-seed renders (a shared path-tracer noise plus each estimator's own,
/// independent noise of known variance) split back into their parts.
#[test]
fn image_split_recovers_the_path_tracers_and_the_evaluations_variances() {
    let dir = std::env::temp_dir().join(format!("layered-bench-split-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (w, spp) = (20_000usize, 8u64);
    // Per-sample variances: the path tracer's 0.5, the estimators' 0.01, 0.2, 0.04; an image
    // of `spp` samples has 1/spp of them.
    let (v_pt, v_e) = (0.5, [0.01, 0.2, 0.04]);
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut gauss = move || {
        // Box-Muller on a 64-bit LCG: enough for a test of second moments.
        let mut u = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (a, b) = (u(), u());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    };
    let reference = vec![1.0f32; 3 * w];
    for r in 0..2 {
        let common: Vec<f64> = (0..3 * w)
            .map(|_| gauss() * (v_pt / spp as f64).sqrt())
            .collect();
        for (i, e) in crate::image_split::SPLIT_ESTIMATORS.iter().enumerate() {
            let b = format!("fixed.{e}.r{r}");
            let mut f = std::fs::File::create(dir.join(format!("{b}.pfm"))).unwrap();
            write!(f, "PF\n{w} 1\n-1.0\n").unwrap();
            for c in &common {
                let x = 1.0 + c + gauss() * (v_e[i] / spp as f64).sqrt();
                f.write_all(&(x as f32).to_le_bytes()).unwrap();
            }
            let log = format!(
                "rendered {w}x1, {spp} spp, 2 threads, in {}.000 s (1 Mpaths/s): x\n",
                i + 1
            );
            std::fs::write(dir.join(format!("{b}.log")), log).unwrap();
        }
    }
    let sp = crate::image_split::run(&dir, &reference, 0.0)
        .unwrap()
        .unwrap();
    assert_eq!((sp.spp, sp.rounds), (spp, 2));
    // Each D_ab is a mean of 120000 squared normals (relative σ ≈ 0.4%); v_a a combination
    // of three: 10% holds even for the smallest part at well over 5σ.
    for (row, want) in sp.rows.iter().zip(v_e) {
        assert!(
            (row.v_eval - want).abs() < 0.1 * want + 2e-3,
            "{row:?} vs {want}"
        );
    }
    assert!((sp.v_pt - v_pt).abs() < 0.02 * v_pt, "{}", sp.v_pt);
    let u = sp.row("unidirectional").unwrap();
    assert!((u.cost - 1.0 / spp as f64).abs() < 1e-9);
    // Bidirectional: twice the cost and (0.5 + 0.2) / (0.5 + 0.01) the variance.
    let p = sp.predicted_vs_ours("bidirectional").unwrap();
    assert!((p - 2.0 * 0.7 / 0.51).abs() < 0.05, "{p}");
    std::fs::remove_dir_all(&dir).ok();
}
