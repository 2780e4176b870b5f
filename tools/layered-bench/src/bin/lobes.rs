//! Lobes and cost of materials with anisotropic (SGGX) media, for docs/anisotropic_media.md.
//!
//! ```sh
//! cargo run --release -p layered-bench --bin lobes -- [--quick] [--out DIR] MATERIAL.json...
//! ```
//!
//! For each material: `f |cos wo|` in the plane of incidence at two incidence angles, with the
//! plane along the tangent (x, azimuth 0) and across it (y, azimuth 90), next to the same
//! stack with its SGGX media made isotropic (S = identity, same sigma_t): `DIR/NAME.svg` and
//! `DIR/NAME.csv`. Then the cost per one-path call and the efficiency of ours against the
//! bidirectional baseline at the directions of `bench/directions.json`, printed as a Markdown
//! table.

use std::fmt::Write as _;
use std::time::Instant;

use layered::api;
use layered::json::material_from_json;
use layered::*;
use layered_bench::dir;

const INCIDENCE: [f64; 2] = [30.0, 70.0];
const PLANES: [(f64, &str); 2] = [(0.0, "along the tangent (x)"), (90.0, "across it (y)")];

/// The material with every SGGX medium made isotropic (S = identity).
fn isotropic(m: &LayeredMaterial) -> LayeredMaterial {
    let mut m = *m;
    for l in m.layers.iter_mut().take(m.num_layers as usize) {
        if layered::validate::is_sggx(l) {
            l.sggx_diag = LayeredParam::constant(1.0);
            l.sggx_offdiag = LayeredParam::constant(0.0);
        }
    }
    m
}

fn with(mut m: LayeredMaterial, e: LayeredEstimator) -> LayeredMaterial {
    m.estimator = e as u32;
    m
}

fn mean(v: [f32; 3]) -> f64 {
    v.iter().map(|&x| x as f64).sum::<f64>() / 3.0
}

/// A direction pair of bench/directions.json: name, (theta, phi) of wi and of wo in degrees.
type Pair = (&'static str, (f64, f64), (f64, f64));

/// One curve: (signed outgoing angle, f |cos| averaged over channels).
type Curve = Vec<(f64, f64)>;

fn lobe(m: &LayeredMaterial, theta_i: f64, phi: f64, spp: u32) -> Curve {
    let wi = dir(theta_i, phi);
    (-88..=88)
        .step_by(2)
        .map(|t| {
            let t = t as f64;
            // Negative angles are on the side of wi (backward), positive the mirror side.
            let wo = if t < 0.0 {
                dir(-t, phi)
            } else {
                dir(t, phi + 180.0)
            };
            let (f, _) = api::eval(m, &Default::default(), wi, wo, 7, spp).unwrap();
            (t, mean(f) * t.to_radians().cos())
        })
        .collect()
}

/// A small hand-written SVG chart: one panel per incidence angle, solid lines for the
/// material, dashed for its isotropic counterpart, one colour per plane.
fn svg(name: &str, curves: &[(usize, usize, bool, Curve)]) -> String {
    let (w, h, pad) = (420.0, 300.0, 40.0);
    let mut s = String::new();
    let total_w = w * INCIDENCE.len() as f64;
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{total_w}" height="{h}" font-family="sans-serif" font-size="11">"#
    );
    let _ = write!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let colours = ["#1f77b4", "#d62728"];
    for (k, ti) in INCIDENCE.iter().enumerate() {
        let x0 = k as f64 * w;
        let ymax = curves
            .iter()
            .filter(|c| c.0 == k)
            .flat_map(|c| c.3.iter().map(|p| p.1))
            .fold(1e-6f64, f64::max)
            * 1.05;
        let px = |t: f64| x0 + pad + (t + 90.0) / 180.0 * (w - 2.0 * pad);
        let py = |v: f64| h - pad - v / ymax * (h - 2.0 * pad);
        let _ = write!(
            s,
            r##"<rect x="{}" y="{pad}" width="{}" height="{}" fill="none" stroke="#888"/>"##,
            x0 + pad,
            w - 2.0 * pad,
            h - 2.0 * pad
        );
        let _ = write!(
            s,
            r#"<text x="{}" y="16">{name}: wi at {ti} deg (f |cos wo|, channel mean)</text>"#,
            x0 + pad
        );
        for t in [-90.0, -45.0, 0.0, 45.0, 90.0] {
            let _ = write!(
                s,
                r#"<text x="{}" y="{}" text-anchor="middle">{t}</text>"#,
                px(t),
                h - pad + 14.0
            );
        }
        let _ = write!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">outgoing angle (deg; negative: back towards wi)</text>"#,
            x0 + w / 2.0,
            h - 8.0
        );
        let _ = write!(
            s,
            r#"<text x="{}" y="{}" text-anchor="end">{ymax:.3}</text>"#,
            x0 + pad - 3.0,
            pad + 4.0
        );
        for (_, plane, iso, c) in curves.iter().filter(|c| c.0 == k) {
            let pts: Vec<String> = c
                .iter()
                .map(|&(t, v)| format!("{:.1},{:.1}", px(t), py(v)))
                .collect();
            let dash = if *iso {
                r#" stroke-dasharray="5,4""#
            } else {
                ""
            };
            let _ = write!(
                s,
                r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="1.5"{dash}/>"#,
                pts.join(" "),
                colours[*plane]
            );
        }
        for (p, (_, label)) in PLANES.iter().enumerate() {
            let y = pad + 14.0 + 14.0 * p as f64;
            let _ = write!(
                s,
                r#"<text x="{}" y="{y}" fill="{}">plane {label}</text>"#,
                x0 + pad + 6.0,
                colours[p]
            );
        }
        let _ = write!(
            s,
            r##"<text x="{}" y="{}" fill="#444">dashed: S = identity</text>"##,
            x0 + pad + 6.0,
            pad + 42.0
        );
    }
    s.push_str("</svg>\n");
    s
}

/// ns per one-path call and the relative variance of one path, from `n` one-path calls.
fn cost(m: &LayeredMaterial, wi: [f32; 3], wo: [f32; 3], n: u32) -> (f64, f64, f64) {
    let t = Instant::now();
    let (mut s, mut s2) = (0.0f64, 0.0f64);
    for k in 0..n {
        let (f, _) = api::eval(m, &Default::default(), wi, wo, 1000 + k as u64, 1).unwrap();
        let v = mean(f);
        s += v;
        s2 += v * v;
    }
    let ns = t.elapsed().as_secs_f64() * 1e9 / n as f64;
    let mu = s / n as f64;
    let var = (s2 / n as f64 - mu * mu).max(0.0);
    (ns, mu, var)
}

fn main() {
    let mut out = "docs/anisotropic".to_string();
    let mut quick = false;
    let mut files = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--out" => out = args.next().expect("--out DIR"),
            "--quick" => quick = true,
            _ => files.push(a),
        }
    }
    std::fs::create_dir_all(&out).unwrap();
    let (spp, calls) = if quick { (256, 2000) } else { (4096, 40_000) };
    let pairs: [Pair; 5] = [
        ("normal", (0.0, 0.0), (0.0, 0.0)),
        ("oblique", (60.0, 0.0), (40.0, 180.0)),
        ("grazing", (85.0, 0.0), (80.0, 180.0)),
        ("near-specular", (30.0, 0.0), (31.0, 180.0)),
        ("off-specular", (30.0, 0.0), (45.0, 90.0)),
    ];
    let mut table = String::from(
        "| material | directions | ours ns | GHZ18 ns | approx. ns | S = I ours ns | rel. σ ours | rel. σ GHZ18 | eff. ratio |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for file in &files {
        let text = std::fs::read(file).unwrap();
        let m = material_from_json(&text, None).unwrap_or_else(|e| panic!("{file}: {e}"));
        let name = std::path::Path::new(file)
            .file_stem()
            .unwrap()
            .to_string_lossy()
            .to_string();
        let iso = isotropic(&m);
        let mut curves = Vec::new();
        let mut csv = String::from("incidence,plane_azimuth,isotropic,theta_o,f_cos\n");
        for (k, &ti) in INCIDENCE.iter().enumerate() {
            for (p, &(phi, _)) in PLANES.iter().enumerate() {
                for (is_iso, mm) in [(false, &m), (true, &iso)] {
                    let c = lobe(mm, ti, phi, spp);
                    for &(t, v) in &c {
                        let _ = writeln!(csv, "{ti},{phi},{is_iso},{t},{v:.6e}");
                    }
                    curves.push((k, p, is_iso, c));
                }
            }
        }
        std::fs::write(format!("{out}/{name}.csv"), csv).unwrap();
        std::fs::write(format!("{out}/{name}.svg"), svg(&name, &curves)).unwrap();
        for (pname, wi, wo) in pairs {
            let (wi, wo) = (dir(wi.0, wi.1), dir(wo.0, wo.1));
            let (nu, mu, vu) = cost(&m, wi, wo, calls);
            let bi = with(m, LayeredEstimator::Bidirectional);
            let (nb, mb, vb) = cost(&bi, wi, wo, calls / 2);
            let ap = with(m, LayeredEstimator::Approximate);
            let (na, _, _) = cost(&ap, wi, wo, calls / 20);
            let (ni, _, _) = cost(&iso, wi, wo, calls);
            let rel = |v: f64, m: f64| if m > 0.0 { v.sqrt() / m } else { 0.0 };
            let eff = if vu > 0.0 && vb > 0.0 {
                (vb * nb) / (vu * nu)
            } else {
                f64::NAN
            };
            let _ = writeln!(
                table,
                "| {name} | {pname} | {nu:.0} | {nb:.0} | {na:.0} | {ni:.0} | {:.2} | {:.2} | {eff:.2} |",
                rel(vu, mu),
                rel(vb, mb)
            );
        }
        eprintln!("{name}: done");
    }
    print!("{table}");
}
