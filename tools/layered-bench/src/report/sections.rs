//! The sections of the page other than the findings, one function each, in page order.

use std::fmt::Write as _;

use super::{fsecs, fx, Report};
use crate::cases::ROUNDS;
use crate::estimators::{APPROX, BASELINES, BI, ESTIMATORS, RW, SHORT, UNI};
use crate::image_split::{Split, SplitRow};
use crate::stats::{rel_den, rel_var};
use crate::table1::Table1;

/// Section: Table 1: ours against each baseline, one table per baseline.
pub fn table1(r: &Report, o: &mut String) {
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
}

/// Section: Efficiency per channel: cost, noise and ratios per case.
pub fn efficiency(r: &Report, o: &mut String) {
    let cfg = r.cfg;
    let _ = writeln!(o, "## Efficiency per channel\n");
    let _ = writeln!(
        o,
        "Efficiency = 1/(variance of one path × CPU seconds per one-path `layered_eval` call), from the long runs \
         ({} CPU-seconds per estimator and case). The ratios are ours over each baseline per RGB channel (GHZ18 = \
         bidirectional, RW = random walk); **bold** marks a channel below 1× (a baseline ahead), *italics* one \
         below the 2× target against GHZ18, and † a channel below 1× beyond the noise (the ratio × e^(2σ) < 1, σ \
         the jackknife error of the ratio's logarithm over the {} rounds in which the estimators took turns). \
         `rel. σ` is the relative standard deviation of one path.\n",
        cfg.long_secs,
        ROUNDS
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
            let clear = c.clearly_below_channels(b).unwrap_or([false; 3]);
            c.eff_ratio(b)
                .map_or(["–".to_string(), "–".into(), "–".into()], |r| {
                    std::array::from_fn::<(f64, bool), 3, _>(|ch| (r[ch], clear[ch])).map(
                        |(x, clear)| {
                            if clear {
                                format!("**{}**†", fx(x))
                            } else if x.is_finite() && x < 1.0 {
                                format!("**{}**", fx(x))
                            } else if x.is_finite() && x < 2.0 && b == BI {
                                format!("*{}*", fx(x))
                            } else {
                                fx(x)
                            }
                        },
                    )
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
}

/// Section: Error against time: the chart of the curves.
pub fn error_vs_time(r: &Report, o: &mut String) {
    let cfg = r.cfg;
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
        let _ = writeln!(o, "![{c}]({})\n", r.rel(&format!("{c}.svg")));
        let _ = writeln!(o, "([PNG]({}))\n", r.rel(&format!("{c}.png")));
        if c == "error_vs_time" {
            break;
        }
    }
}

/// Section: The approximate estimator's bias and cost (when it ran).
pub fn approximate(r: &Report, o: &mut String) {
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
}

/// Section: Stability sweeps: charts and table (when they ran).
pub fn sweeps(r: &Report, o: &mut String) {
    let cfg = r.cfg;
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
            r.rel("sweeps_error.svg"),
            r.rel("sweeps_error.png")
        );
        let _ = writeln!(
            o,
            "![sweeps zero rate]({})\n\n([PNG]({}))\n",
            r.rel("sweeps_zero.svg"),
            r.rel("sweeps_zero.png")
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
}

/// Section: Image space: the C host's renders against the reference.
pub fn images(r: &Report, o: &mut String) {
    let _ = writeln!(o, "## Image space: the demo scene through the C host\n");
    match &r.images {
        None => {
            let _ = writeln!(o, "Not run (no `--images`).\n");
        }
        Some(Err(e)) => {
            let _ = writeln!(o, "Failed: {e}\n");
        }
        Some(Ok(images)) => {
            let rows = &images.rows;
            let _ = writeln!(
                o,
                "`c_examples/pathtracer --estimator NAME --time T` on `scenes/demo` (every material's estimator \
                 set by the host), all CPUs, in rounds (scripts/results.sh: each estimator renders T / rounds \
                 seconds per round, the order turning with the round, so that the shared machine's slow spells fall \
                 on all of them alike; a row is its rounds averaged by sample count, spp and seconds summed), \
                 against a long unidirectional reference; {}. MSE per pixel and channel \
                 of linear radiance; relative MSE as the host computes it (mean of (x − ref)² / (ref² + 0.01)).\n",
                images.note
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
            let _ = writeln!(o, "\n![renders and error maps]({})\n", r.rel("images.png"));
            image_split(&images.split, o);
        }
    }
}

/// Section: `layered_sample`: absorbed samples and weight variance.
pub fn sampling(r: &Report, o: &mut String) {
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
}

/// Section: References and the agreement check, per case.
pub fn references(r: &Report, o: &mut String) {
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
}

/// Section: Materials and direction pairs, and the list of CSV files.
pub fn materials(r: &Report, o: &mut String) {
    let cfg = r.cfg;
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
}

/// Subsection of the image section: the path tracer's variance against the estimators' own.
fn image_split(split: &Result<Option<Split>, String>, o: &mut String) {
    let _ = writeln!(o, "### Where the image's error comes from\n");
    let sp = match split {
        Ok(None) => {
            let _ = writeln!(o, "Not run (no fixed-count renders).\n");
            return;
        }
        Err(e) => {
            let _ = writeln!(o, "Failed: {e}\n");
            return;
        }
        Ok(Some(sp)) => sp,
    };
    let _ = writeln!(
        o,
        "The host draws every library call's seed from the pixel sample's stream, and `layered_sample` and \
         `layered_pdf` are the same for every Monte Carlo estimator, so renders at one seed and one sample count \
         trace the same camera paths whatever the estimator: they differ only by `layered_eval`'s noise. From \
         {} rounds of {} spp (each round one fresh seed shared by the three unbiased estimators), the pairwise \
         mean squared differences give each estimator's part, v_a = (D_ab + D_ac − D_bc) / 2, and the rest of \
         its MSE is the path tracer's own (light sampling, the BSDF-sampled continuation, roulette). Per sample \
         per pixel (variance of one pixel sample per pixel and channel); an equal-time render's MSE is \
         ∝ cost × (path tracer's + eval's variance).\n",
        sp.rounds, sp.spp
    );
    let _ = writeln!(
        o,
        "| estimator | seconds per spp | eval's variance | total variance | eval's share | predicted equal-time MSE vs ours |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|");
    for row in &sp.rows {
        let _ = writeln!(
            o,
            "| {} | {:.3} | {:.2e} | {:.2e} | {:.1}% | {} |",
            row.estimator,
            row.cost,
            row.v_eval,
            row.v_total,
            100.0 * row.v_eval / (sp.v_pt + row.v_eval),
            sp.predicted_vs_ours(&row.estimator)
                .map_or("–".into(), |x| format!("{}×", fx(x)))
        );
    }
    let _ = writeln!(
        o,
        "\nThe path tracer's own variance per sample: {:.2e}, the same for every estimator.",
        sp.v_pt
    );
    let (Some(u), Some(b), Some(w)) = (
        sp.row("unidirectional"),
        sp.row("bidirectional"),
        sp.row("random_walk"),
    ) else {
        return;
    };
    let v = sp.v_pt;
    // Ours' cost per spp at which its equal-time MSE is `target` times that of `e`.
    let need = |e: &SplitRow, target: f64, v_u: f64| target * e.cost * (v + e.v_eval) / (v + v_u);
    let _ = writeln!(
        o,
        "Half the bidirectional's MSE at equal time needs ours at ≤ {:.3} s per spp (now {:.3} s); even with \
         an exact evaluation (no eval variance) ≤ {:.3} s, {:.0}% of ours' present cost of the whole render \
         (tracing, sampling, densities and evaluation together). The random walk's MSE at equal time needs \
         ours at ≤ {:.3} s per spp.{}\n",
        need(b, 0.5, u.v_eval),
        u.cost,
        need(b, 0.5, 0.0),
        100.0 * need(b, 0.5, 0.0) / u.cost,
        need(w, 1.0, u.v_eval),
        if [u, w].iter().all(|e| e.v_eval < 0.1 * v) {
            " Both evaluations' variances are below a tenth of the path tracer's here, so the image ranks \
             ours and the random walk by their cost per call, not by their efficiency per call."
        } else {
            ""
        }
    );
}
