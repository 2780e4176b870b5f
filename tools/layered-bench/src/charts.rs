//! The SVG + PNG charts (plotters): log-log panels, one per material or sweep, one line per
//! estimator; and the font their text needs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::cases::{material_curve, Case};
use crate::cli::Config;
use crate::estimators::{APPROX, ESTIMATORS, MC};
use crate::inputs::Material;
use crate::sweeps::SweepPoint;

/// A plotters error as text.
pub fn s<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// Line colours per estimator (colour-blind safe).
const COLORS: [RGBColor; 4] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(204, 121, 167),
    RGBColor(0, 158, 115),
];

/// One panel of a chart.
struct Panel {
    pub title: String,
    /// (estimator index, points) lines.
    pub lines: Vec<(usize, Vec<(f64, f64)>)>,
    /// (estimator index, point, label) markers.
    pub points: Vec<(usize, (f64, f64))>,
    pub xlog: bool,
}

/// Range of the positive finite values `pick` takes over the panels, with a factor-2 margin.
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

/// Tick label: plain decimals in [0.01, 10⁴), else exponent form.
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

/// Writes `<out>/<stem>.svg` and `.png` with the same panels.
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

/// Registers the TrueType font of the chart text: `--font`, `$LAYERED_FONT` or DejaVu Sans.
pub fn load_font(cfg: &Config) -> Result<(), String> {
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

/// `error_vs_time.svg/.png`: per material the mean RMSE-vs-time curve of each Monte Carlo
/// estimator over the direction pairs, and the approximate estimator as a cross. Whether it
/// was written.
pub fn error_vs_time(
    cfg: &Config,
    materials: &[Material],
    by_material: &BTreeMap<&str, Vec<&Case>>,
) -> bool {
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
        Ok(()) => true,
        Err(e) => {
            eprintln!("layered-bench: chart error_vs_time failed: {e}");
            false
        }
    }
}

/// `sweeps_error` and `sweeps_zero` (.svg/.png): one panel per sweep, one line per estimator.
pub fn sweeps(cfg: &Config, sweeps: &[SweepPoint]) {
    if sweeps.is_empty() {
        return;
    }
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
