//! What the bench measures: the direction pairs of `bench/directions.json` and the materials
//! of `bench/materials/*.json`, loaded through the C entry point as a host would.

use std::path::{Path, PathBuf};

use layered::{LayeredEstimator, LayeredMaterial};
use layered_bench::dir;
use layered_bench::load::material_from_json;

/// A direction pair of `bench/directions.json`.
#[derive(Clone, Debug)]
pub struct Pair {
    pub name: String,
    pub wi: [f32; 3],
    pub wo: [f32; 3],
    /// (theta, phi) in degrees, for the tables.
    pub wi_deg: [f64; 2],
    pub wo_deg: [f64; 2],
}

/// The pairs of a directions file (`{"pairs": [{"name", "wi": [θ, φ], "wo": [θ, φ]}]}`).
pub fn load_pairs(path: &Path) -> Vec<Pair> {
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

/// A bench material: its name (the file stem), file, descriptor and one-line summary.
pub struct Material {
    pub name: String,
    pub file: String,
    pub m: LayeredMaterial,
    pub summary: String,
}

/// The `*.json` materials of `dir` in name order, those whose name contains `only` when given.
pub fn load_materials(dir: &Path, only: Option<&str>) -> Vec<Material> {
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
        let m = material_from_json(&text).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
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

/// The material with its estimator set to `e`.
pub fn with_estimator(m: &LayeredMaterial, e: LayeredEstimator) -> LayeredMaterial {
    let mut m = *m;
    m.estimator = e as u32;
    m
}
