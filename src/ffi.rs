//! The C ABI: a thin shell that checks pointers, catches panics and converts types. No physics
//! here: every call forwards to `api`.

use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::api;
use crate::descriptor::*;
use crate::rng::Sampler;
use crate::status::{Error, LayeredStatus};

mod batch;
pub use batch::*;

/// Runs `body` and turns a panic into `LAYERED_STATUS_INTERNAL`, so that no unwind ever
/// crosses the boundary.
fn guard(body: impl FnOnce() -> LayeredStatus) -> LayeredStatus {
    catch_unwind(AssertUnwindSafe(body)).unwrap_or(LayeredStatus::Internal)
}

/// The largest `f32` below 1: where a caller's uniform 1.0 goes.
const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;

unsafe fn read_dir(p: *const f32) -> Option<[f32; 3]> {
    if p.is_null() {
        None
    } else {
        Some([*p, *p.add(1), *p.add(2)])
    }
}

/// The material behind `p`, after checking its `struct_size` through a plain read of the first
/// field (forming a reference to a smaller, older struct would be undefined behaviour).
unsafe fn material<'a>(p: *const LayeredMaterial) -> Result<&'a LayeredMaterial, LayeredStatus> {
    if p.is_null() {
        return Err(LayeredStatus::NullPointer);
    }
    if (p as *const u32).read_unaligned() != std::mem::size_of::<LayeredMaterial>() as u32 {
        return Err(LayeredStatus::StructSize);
    }
    Ok(&*p)
}

unsafe fn point_or_default(p: *const LayeredShadingPoint) -> LayeredShadingPoint {
    if p.is_null() {
        LayeredShadingPoint::default()
    } else {
        *p
    }
}

/// Writes `e` into `*out` when `out` is not NULL.
unsafe fn write_error(out: *mut LayeredError, e: &Error) {
    if out.is_null() {
        return;
    }
    let mut c = LayeredError {
        status: e.status as u32,
        layer: e.layer,
        field: std::ptr::null(),
        line: e.line,
        column: e.column,
        message: [0; 256],
    };
    if let Some(f) = e.field {
        c.field = crate::validate::field_cstr(f);
    }
    let text = e.to_string();
    for (dst, src) in c.message.iter_mut().zip(text.bytes().take(255)) {
        *dst = src as c_char;
    }
    *out = c;
}

/// Library version as `(major << 16) | (minor << 8) | patch`.
#[no_mangle]
pub extern "C" fn layered_version() -> u32 {
    let v = |s: &str| s.parse::<u32>().unwrap_or(0);
    (v(env!("CARGO_PKG_VERSION_MAJOR")) << 16)
        | (v(env!("CARGO_PKG_VERSION_MINOR")) << 8)
        | v(env!("CARGO_PKG_VERSION_PATCH"))
}

/// The library's `LAYERED_ABI_VERSION`: a program should check that it equals the header's
/// `LAYERED_ABI_VERSION` before calling anything else (the struct layouts and the meaning of
/// their fields differ between ABI versions).
#[no_mangle]
pub extern "C" fn layered_abi_version() -> u32 {
    LAYERED_ABI_VERSION
}

/// Static, NUL-terminated name of a status code (never NULL).
#[no_mangle]
pub extern "C" fn layered_status_str(status: u32) -> *const c_char {
    LayeredStatus::ALL
        .iter()
        .find(|s| **s as u32 == status)
        .map(|s| s.as_cstr().as_ptr())
        .unwrap_or(c"unknown status".as_ptr())
}

/// Fills `*material` with the defaults: `struct_size` set, no layers, exterior IOR 1, the
/// unidirectional estimator, no textures, every layer a null interface. NULL is ignored.
///
/// # Safety
/// `material` is NULL or points to writable memory of `sizeof(LayeredMaterial)` bytes.
#[no_mangle]
pub unsafe extern "C" fn layered_material_init(material: *mut LayeredMaterial) {
    if !material.is_null() {
        material.write(LayeredMaterial::new());
    }
}

/// Checks the descriptor. On failure returns the status and, if `error` is not NULL, writes
/// which layer and field are wrong.
///
/// # Safety
/// `material` is NULL or a valid `LayeredMaterial`; `error` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn layered_validate(
    material: *const LayeredMaterial,
    error: *mut LayeredError,
) -> LayeredStatus {
    guard(|| {
        let m = match self::material(material) {
            Ok(m) => m,
            Err(s) => {
                let e = Error::new(s, -1, Some("struct_size"), s.as_str().to_string());
                if s == LayeredStatus::StructSize {
                    write_error(error, &e);
                }
                return s;
            }
        };
        match crate::validate::validate(m) {
            Ok(()) => LayeredStatus::Ok,
            Err(e) => {
                write_error(error, &e);
                e.status
            }
        }
    })
}

/// Evaluates the BSDF value f(wi, wo) (without the cosine) with one Monte Carlo path.
/// See `layered_eval_ex`.
///
/// # Safety
/// As `layered_eval_ex`.
#[no_mangle]
pub unsafe extern "C" fn layered_eval(
    material: *const LayeredMaterial,
    point: *const LayeredShadingPoint,
    wi: *const f32,
    wo: *const f32,
    seed: u64,
    out_f: *mut f32,
) -> LayeredStatus {
    layered_eval_ex(
        material,
        point,
        wi,
        wo,
        seed,
        1,
        out_f,
        std::ptr::null_mut(),
    )
}

/// Evaluates f(wi, wo) (RGB, **without** the cosine factor) in the local shading frame
/// (z = normal; `wi` towards the light, `wo` towards the viewer, both pointing away from the
/// surface, need not be normalised) as the mean of `samples` independent paths. Writes
/// `out_f[0..3]` and, if `stats` is not NULL, the statistics. Deterministic in `seed`.
/// `point` may be NULL (all zero).
///
/// # Safety
/// Pointers are NULL or valid: `wi`, `wo` 3 floats, `out_f` 3 writable floats.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn layered_eval_ex(
    material: *const LayeredMaterial,
    point: *const LayeredShadingPoint,
    wi: *const f32,
    wo: *const f32,
    seed: u64,
    samples: u32,
    out_f: *mut f32,
    stats: *mut LayeredEvalStats,
) -> LayeredStatus {
    guard(|| {
        // `material` is checked (NULL, then struct_size) by `self::material` below.
        let (Some(wi), Some(wo)) = (read_dir(wi), read_dir(wo)) else {
            return LayeredStatus::NullPointer;
        };
        if out_f.is_null() {
            return LayeredStatus::NullPointer;
        }
        let m = match self::material(material) {
            Ok(m) => m,
            Err(s) => return s,
        };
        match api::eval(m, &point_or_default(point), wi, wo, seed, samples) {
            Ok((f, s)) => {
                out_f.copy_from_nonoverlapping(f.as_ptr(), 3);
                if let Some(st) = stats.as_mut() {
                    *st = s;
                }
                LayeredStatus::Ok
            }
            Err(e) => e,
        }
    })
}

/// Samples an outgoing direction by a random walk from `wi` through the stack. `out->weight`
/// is f·|cos wo|/p taken directly from the path throughput (unbiased); `out->pdf` is
/// `layered_pdf(wi, wo)` for MIS. `out->flags == 0` means the walk was absorbed (no sample).
/// Every random number is drawn from `seed`; see `layered_sample_ex` to supply the first ones.
///
/// # Safety
/// Pointers are NULL or valid: `wi` 3 floats, `out` writable.
#[no_mangle]
pub unsafe extern "C" fn layered_sample(
    material: *const LayeredMaterial,
    point: *const LayeredShadingPoint,
    wi: *const f32,
    seed: u64,
    out: *mut LayeredSample,
) -> LayeredStatus {
    layered_sample_ex(material, point, wi, seed, std::ptr::null(), out)
}

/// `layered_sample` with the walk's first decisions driven by the caller's own uniform numbers
/// (a stratified, QMC or blue-noise sampler), the rest drawn from `seed`. `u` is NULL (exactly
/// `layered_sample`) or 3 numbers in [0, 1] (1 is taken as the largest float below 1): the
/// first three numbers the walk uses. When the top layer is an interface (the usual stack),
/// `u[0], u[1]` choose the first scattered direction (its microfacet normal, or the
/// cosine-weighted direction of a diffuse top) and `u[2]` its lobe (reflection or refraction,
/// by Fresnel); stratifying them over a pixel's samples lowers the variance of the mean
/// weight. For a fixed `seed`, the numbers after `u` do not depend on `u`, so use a different
/// `seed` per sample as with `layered_sample`. A number outside [0, 1] or NaN gives
/// `LAYERED_STATUS_INVALID_ARGUMENT`.
///
/// # Safety
/// Pointers are NULL or valid: `wi` and `u` 3 floats, `out` writable.
#[no_mangle]
pub unsafe extern "C" fn layered_sample_ex(
    material: *const LayeredMaterial,
    point: *const LayeredShadingPoint,
    wi: *const f32,
    seed: u64,
    u: *const f32,
    out: *mut LayeredSample,
) -> LayeredStatus {
    guard(|| {
        // `material` is checked (NULL, then struct_size) by `self::material` below.
        let Some(wi) = read_dir(wi) else {
            return LayeredStatus::NullPointer;
        };
        if out.is_null() {
            return LayeredStatus::NullPointer;
        }
        let m = match self::material(material) {
            Ok(m) => m,
            Err(s) => return s,
        };
        let rng = match read_dir(u) {
            None => Sampler::new(seed),
            Some(u) => {
                if !u.iter().all(|x| (0.0..=1.0).contains(x)) {
                    return LayeredStatus::InvalidArgument;
                }
                Sampler::with_prefix(seed, u.map(|x| x.min(ONE_MINUS_EPSILON)))
            }
        };
        match api::sample_with(m, &point_or_default(point), wi, rng) {
            Ok(s) => {
                out.write(s);
                LayeredStatus::Ok
            }
            Err(e) => e,
        }
    })
}

/// The approximate, normalised density of `layered_sample` for MIS (deterministic; `seed` is
/// accepted for future stochastic estimators and ignored). Positive wherever f > 0.
///
/// # Safety
/// Pointers are NULL or valid: `wi`, `wo` 3 floats, `out_pdf` writable.
#[no_mangle]
pub unsafe extern "C" fn layered_pdf(
    material: *const LayeredMaterial,
    point: *const LayeredShadingPoint,
    wi: *const f32,
    wo: *const f32,
    seed: u64,
    out_pdf: *mut f32,
) -> LayeredStatus {
    guard(|| {
        // `material` is checked (NULL, then struct_size) by `self::material` below.
        let (Some(wi), Some(wo)) = (read_dir(wi), read_dir(wo)) else {
            return LayeredStatus::NullPointer;
        };
        if out_pdf.is_null() {
            return LayeredStatus::NullPointer;
        }
        let m = match self::material(material) {
            Ok(m) => m,
            Err(s) => return s,
        };
        match api::pdf(m, &point_or_default(point), wi, wo, seed) {
            Ok(p) => {
                *out_pdf = p;
                LayeredStatus::Ok
            }
            Err(e) => e,
        }
    })
}

unsafe fn json_text<'a>(json: *const c_char, len: usize) -> Option<&'a [u8]> {
    if json.is_null() {
        None
    } else {
        Some(std::slice::from_raw_parts(json as *const u8, len))
    }
}

/// Parses a JSON material (the format of README.md and `src/json.rs`) into `*out` (initialised and validated).
/// With `name == NULL` the document is one material; otherwise `materials[name]` is read from
/// a document `{"materials": {...}}`. On failure nothing is written to `out` and `error` (if
/// not NULL) names the line, layer and field.
///
/// # Safety
/// `json` points to `len` readable bytes; `name` is NULL or NUL-terminated; `out`, `error`
/// are NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn layered_material_from_json(
    json: *const c_char,
    len: usize,
    name: *const c_char,
    out: *mut LayeredMaterial,
    error: *mut LayeredError,
) -> LayeredStatus {
    guard(|| {
        let Some(text) = json_text(json, len) else {
            return LayeredStatus::NullPointer;
        };
        if out.is_null() {
            return LayeredStatus::NullPointer;
        }
        let name = if name.is_null() {
            None
        } else {
            match CStr::from_ptr(name).to_str() {
                Ok(s) => Some(s),
                Err(_) => return LayeredStatus::InvalidArgument,
            }
        };
        match crate::json::material_from_json(text, name) {
            Ok(m) => {
                out.write(m);
                LayeredStatus::Ok
            }
            Err(e) => {
                write_error(error, &e);
                e.status
            }
        }
    })
}

/// Lists the names of `materials` in a JSON document as NUL-separated strings in `buf`
/// (capacity `cap` bytes) and their number in `*count`.
///
/// # Safety
/// `json` points to `len` readable bytes; `buf` to `cap` writable bytes; `count` writable;
/// `error` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn layered_json_material_names(
    json: *const c_char,
    len: usize,
    buf: *mut c_char,
    cap: usize,
    count: *mut u32,
    error: *mut LayeredError,
) -> LayeredStatus {
    guard(|| {
        let Some(text) = json_text(json, len) else {
            return LayeredStatus::NullPointer;
        };
        if buf.is_null() || count.is_null() {
            return LayeredStatus::NullPointer;
        }
        match crate::json::material_names(text) {
            Ok(names) => {
                let total: usize = names.iter().map(|n| n.len() + 1).sum();
                if total > cap {
                    return LayeredStatus::BufferTooSmall;
                }
                let mut at = 0;
                for n in &names {
                    std::ptr::copy_nonoverlapping(
                        n.as_ptr() as *const c_char,
                        buf.add(at),
                        n.len(),
                    );
                    *buf.add(at + n.len()) = 0;
                    at += n.len() + 1;
                }
                *count = names.len() as u32;
                LayeredStatus::Ok
            }
            Err(e) => {
                write_error(error, &e);
                e.status
            }
        }
    })
}
