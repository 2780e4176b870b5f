//! The image-space comparison: the C host's equal-time renders (PFM) against the mean of two
//! reference halves, MSE per estimator (CSV) and the side-by-side PNG with error maps.

use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;

use crate::charts::s;
use crate::cli::Config;
use crate::estimators::ESTIMATORS;
use crate::image_split::{self, Split};
use crate::tables::write;

/// The comparison, or why it failed.
pub type ImageResult = Result<Images, String>;

/// The rows per estimator, a note on the reference and the split of the error into the path
/// tracer's and the estimators' parts (`None`: no fixed-count renders; `Err`: why it failed).
pub struct Images {
    pub rows: Vec<ImageRow>,
    pub note: String,
    pub split: Result<Option<Split>, String>,
}
/// An RGB float image.
pub struct Pfm {
    pub w: usize,
    pub h: usize,
    /// Top row first, RGB.
    pub px: Vec<f32>,
}

/// Reads an RGB PFM file (either byte order).
pub fn read_pfm(path: &Path) -> Result<Pfm, String> {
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

/// One render against the reference.
#[derive(Clone, Debug)]
pub struct ImageRow {
    pub estimator: String,
    pub status: String,
    pub spp: Option<u64>,
    pub seconds: Option<f64>,
    pub mse: f64,
    pub rel_mse: f64,
    /// MSE with the reference's own variance (estimated from its two halves) removed.
    pub mse_corrected: f64,
}

/// sRGB encoding of a linear value, clamped to [0, 1].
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
/// One estimator's equal-time render: the host's log(s), the image, its samples per pixel
/// and seconds.
pub(crate) struct Render {
    pub log: String,
    pub img: Result<Pfm, String>,
    pub spp: Option<u64>,
    pub seconds: Option<f64>,
}

/// Samples per pixel and seconds from a host log ("rendered WxH, N spp, ... in S s ...").
pub(crate) fn log_figures(log: &str) -> (Option<u64>, Option<f64>) {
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
    (spp, seconds)
}

/// The render of estimator `name`: its rounds `NAME.rK.pfm` / `.log` (K = 0, 1, ...; see
/// scripts/results.sh) averaged with their sample counts as weights, samples and seconds
/// summed.
pub(crate) fn read_render(dir: &Path, name: &str) -> Render {
    let mut r = Render {
        log: String::new(),
        img: Err(format!("{name}: no render rounds")),
        spp: Some(0),
        seconds: Some(0.0),
    };
    // Sum of spp-weighted pixels, the image size and the total weight.
    let mut acc: Option<(Vec<f64>, (usize, usize))> = None;
    for k in 0.. {
        let b = format!("{name}.r{k}");
        let Ok(log) = std::fs::read_to_string(dir.join(format!("{b}.log"))) else {
            break;
        };
        let (spp, seconds) = log_figures(&log);
        r.log.push_str(&log);
        r.spp = r.spp.zip(spp).map(|(a, b)| a + b);
        r.seconds = r.seconds.zip(seconds).map(|(a, b)| a + b);
        let (img, n) = match (read_pfm(&dir.join(format!("{b}.pfm"))), spp) {
            (Ok(img), Some(n)) if n > 0 => (img, n as f64),
            (Err(e), _) => {
                r.img = Err(e);
                return r;
            }
            _ => {
                r.img = Err(format!("{b}: no sample count in its log"));
                return r;
            }
        };
        let (sum, size) = acc.get_or_insert_with(|| (vec![0.0; img.px.len()], (img.w, img.h)));
        if *size != (img.w, img.h) {
            r.img = Err(format!("{b}: size differs from the first round"));
            return r;
        }
        for (a, &x) in sum.iter_mut().zip(&img.px) {
            *a += f64::from(x) * n;
        }
    }
    if let (Some((sum, (w, h))), Some(total)) = (acc, r.spp) {
        let px = sum.iter().map(|a| (a / total as f64) as f32).collect();
        r.img = Ok(Pfm { w, h, px });
    }
    r
}

pub fn run_images(cfg: &Config, dir: &Path) -> ImageResult {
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
        let Render {
            log,
            img,
            spp,
            seconds,
        } = read_render(dir, name);
        let failed = log.contains("library calls failed");
        match img {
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
    let split = image_split::run(dir, &reference, ref_var);
    Ok(Images { rows, note, split })
}
