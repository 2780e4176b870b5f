//! The stability sweeps: one parameter at a time on a base stack (rough coat over a scattering
//! medium over rough copper), at fixed directions.
//!
//! Written once here and read by two programs: the `layered-bench` binary measures every
//! estimator along the sweeps (docs/results.md), and the library's `tests/stability.rs` holds
//! ours to finite, non-negative, bounded-variance output at the same points. That test belongs
//! to the root package, which cannot depend on this crate (this crate depends on the library,
//! and a dev-dependency would build the chart crates into every library test run), so it
//! includes this one file with `#[path]`. Hence this file uses only `layered` and `std`.

use layered::{LayeredLayer, LayeredMaterial, LayeredTextureQuery};

/// Unit direction at polar angle `theta` and azimuth `phi` (degrees), z the normal.
pub fn dir(theta: f64, phi: f64) -> [f32; 3] {
    let (t, p) = (theta.to_radians(), phi.to_radians());
    [
        (t.sin() * p.cos()) as f32,
        (t.sin() * p.sin()) as f32,
        t.cos() as f32,
    ]
}

const CU_ETA: [f32; 3] = [0.2, 0.924, 1.102];
const CU_K: [f32; 3] = [3.912, 2.452, 2.142];

/// The sweeps' base stack: rough coat (α `alpha`, 0.1 by default) over a scattering medium
/// (σt `sigma_t`, albedo `albedo`, g 0.3) over a rough copper base (α 0.1), with `interfaces`
/// interfaces in all: 1 is the bare copper, 2 the default thickness-1 medium, k ≥ 3 adds
/// (medium of thickness 0.5, dielectric) pairs.
pub fn base(alpha: f32, sigma_t: f32, albedo: f32, interfaces: usize) -> LayeredMaterial {
    let mut m = LayeredMaterial::new();
    if interfaces <= 1 {
        m.push(LayeredLayer::conductor(CU_ETA, CU_K, 0.1));
        return m;
    }
    m.push(LayeredLayer::dielectric(1.5, alpha));
    for i in 0..interfaces - 1 {
        let d = if interfaces == 2 { 1.0 } else { 0.5 };
        m.push(LayeredLayer::medium(d, [sigma_t; 3], [albedo; 3], 0.3));
        if i + 2 < interfaces {
            // Alternate IORs so that no interface is index-matched (and reduced away).
            m.push(LayeredLayer::dielectric(
                if i % 2 == 0 { 1.3 } else { 1.5 },
                0.1,
            ));
        }
    }
    m.push(LayeredLayer::conductor(CU_ETA, CU_K, 0.1));
    m
}

/// The parameter a sweep varies (the others stay at the base stack's values).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Param {
    TopRoughness,
    /// Polar angle of wi in degrees.
    Incidence,
    OpticalDepth,
    MediumAlbedo,
    Interfaces,
    /// Tilt in degrees about y of the top interface's normal map (a texture callback).
    NormalMapTilt,
}

/// One sweep: the parameter, its name and its values.
pub struct Sweep {
    pub param: Param,
    /// The name in the bench's tables, CSV and charts.
    pub name: &'static str,
    pub values: &'static [f64],
}

/// A static, so that the normal-map points can hand the texture callback a pointer to their
/// value that lives as long as the program.
pub static SWEEPS: [Sweep; 6] = [
    Sweep {
        param: Param::TopRoughness,
        name: "top roughness",
        values: &[1e-4, 1e-3, 1e-2, 0.05, 0.1, 0.3, 1.0],
    },
    Sweep {
        param: Param::Incidence,
        name: "incidence angle (deg)",
        values: &[0.0, 30.0, 60.0, 75.0, 85.0, 89.0, 89.9],
    },
    Sweep {
        param: Param::OpticalDepth,
        name: "optical depth",
        values: &[1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0, 1000.0],
    },
    Sweep {
        param: Param::MediumAlbedo,
        name: "medium albedo",
        values: &[0.0, 0.5, 0.8, 0.9, 0.95, 0.99, 0.999],
    },
    Sweep {
        param: Param::Interfaces,
        name: "interfaces",
        values: &[1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0],
    },
    Sweep {
        param: Param::NormalMapTilt,
        name: "normal-map tilt (deg)",
        values: &[0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 85.0],
    },
];

/// The fixed directions: wi at 30°, wo at 30° and 135° of azimuth.
pub fn directions() -> ([f32; 3], [f32; 3]) {
    (dir(30.0, 0.0), dir(30.0, 135.0))
}

/// Texture callback of the normal-map sweep: a fixed normal tilted by `*user` degrees (an
/// `f64` of [`SWEEPS`]) about y.
unsafe extern "C" fn tilted_normal(
    user: *mut std::ffi::c_void,
    _q: *const LayeredTextureQuery,
    out: *mut f32,
) {
    let t = (*(user as *const f64) as f32).to_radians();
    *out = t.sin();
    *out.add(1) = 0.0;
    *out.add(2) = t.cos();
    *out.add(3) = 1.0;
}

/// The material and the directions (wi, wo) of point `i` of `sweep`.
pub fn point(sweep: &'static Sweep, i: usize) -> (LayeredMaterial, [f32; 3], [f32; 3]) {
    let (wi, wo) = directions();
    let v = &sweep.values[i];
    match sweep.param {
        Param::TopRoughness => (base(*v as f32, 1.0, 0.8, 2), wi, wo),
        Param::Incidence => (base(0.1, 1.0, 0.8, 2), dir(*v, 0.0), wo),
        Param::OpticalDepth => (base(0.1, *v as f32, 0.8, 2), wi, wo),
        Param::MediumAlbedo => (base(0.1, 1.0, *v as f32, 2), wi, wo),
        Param::Interfaces => (base(0.1, 1.0, 0.8, *v as usize), wi, wo),
        Param::NormalMapTilt => {
            let mut m = base(0.1, 1.0, 0.8, 2);
            m.texture_fn = Some(tilted_normal);
            // The callback only reads the value; it lives in a static.
            m.texture_user = v as *const f64 as *mut std::ffi::c_void;
            m.layers[0].normal_map = 1;
            (m, wi, wo)
        }
    }
}
