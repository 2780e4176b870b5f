//! The C ABI: a thin shell that checks pointers, catches panics and converts types. No physics
//! here: every call forwards to `api` (or `json`, `batch`).
//!
//! Every fallible entry point has the same shape: `guard(|| { ... })` around a body that reads
//! its arguments through the helpers below (`non_null`, `read_vec3`, `material`), each of which
//! answers the status to return with `?`, then calls the safe API and writes its outputs only
//! once everything has succeeded.

use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::api;
use crate::descriptor::*;
use crate::rng::Sampler;
use crate::status::{Error, LayeredStatus};

mod batch;
mod bsdf;
pub use batch::*;
pub use bsdf::*;

/// The one panic boundary: runs `body` and answers `LAYERED_STATUS_OK`, the status of its
/// error, or `LAYERED_STATUS_INTERNAL` for a panic, so that no unwind ever crosses the boundary.
fn guard(body: impl FnOnce() -> Result<(), LayeredStatus>) -> LayeredStatus {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => LayeredStatus::Ok,
        Ok(Err(s)) => s,
        Err(_) => LayeredStatus::Internal,
    }
}

/// The largest `f32` below 1: where a caller's uniform 1.0 goes.
const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;

/// A raw pointer, const or mut, that may be NULL.
trait Pointer: Copy {
    fn is_null_ptr(self) -> bool;
}

impl<T> Pointer for *const T {
    fn is_null_ptr(self) -> bool {
        self.is_null()
    }
}

impl<T> Pointer for *mut T {
    fn is_null_ptr(self) -> bool {
        self.is_null()
    }
}

/// `p`, or `LAYERED_STATUS_NULL_POINTER`.
fn non_null<P: Pointer>(p: P) -> Result<P, LayeredStatus> {
    if p.is_null_ptr() {
        Err(LayeredStatus::NullPointer)
    } else {
        Ok(p)
    }
}

/// The three floats at `p` (a direction, or caller uniforms), or `LAYERED_STATUS_NULL_POINTER`.
unsafe fn read_vec3(p: *const f32) -> Result<[f32; 3], LayeredStatus> {
    let p = non_null(p)?;
    Ok([*p, *p.add(1), *p.add(2)])
}

/// The `len` bytes of JSON text at `json`.
unsafe fn read_bytes<'a>(json: *const c_char, len: usize) -> Result<&'a [u8], LayeredStatus> {
    Ok(std::slice::from_raw_parts(
        non_null(json)? as *const u8,
        len,
    ))
}

/// The material behind `p`, after checking its `struct_size` through a plain read of the first
/// field (forming a reference to a smaller, older struct would be undefined behaviour).
unsafe fn material<'a>(p: *const LayeredMaterial) -> Result<&'a LayeredMaterial, LayeredStatus> {
    let p = non_null(p)?;
    if (p as *const u32).read_unaligned() != std::mem::size_of::<LayeredMaterial>() as u32 {
        return Err(LayeredStatus::StructSize);
    }
    Ok(&*p)
}

/// The numbers of a sample call: `seed`'s stream, served after the caller's uniforms `u` (NULL:
/// none; else 3 numbers in [0, 1], 1 taken as the largest float below 1).
unsafe fn sampler(seed: u64, u: *const f32) -> Result<Sampler, LayeredStatus> {
    if u.is_null() {
        return Ok(Sampler::new(seed));
    }
    let u = read_vec3(u)?;
    if !u.iter().all(|x| (0.0..=1.0).contains(x)) {
        return Err(LayeredStatus::InvalidArgument);
    }
    Ok(Sampler::with_prefix(
        seed,
        u.map(|x| x.min(ONE_MINUS_EPSILON)),
    ))
}

unsafe fn point_or_default(p: *const LayeredShadingPoint) -> LayeredShadingPoint {
    if p.is_null() {
        LayeredShadingPoint::default()
    } else {
        *p
    }
}

/// Writes `e` into `*out` when `out` is not NULL, and answers its status (the one place an
/// `Error` becomes a `LayeredError`; `LayeredError::message_text` reads it back).
unsafe fn write_error(out: *mut LayeredError, e: &Error) -> LayeredStatus {
    if out.is_null() {
        return e.status;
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
    // At most 255 bytes, cut at a character boundary so that the C string stays UTF-8.
    let text = e.to_string();
    let end = (0..=text.len().min(255))
        .rev()
        .find(|&i| text.is_char_boundary(i))
        .unwrap_or(0);
    for (dst, src) in c.message.iter_mut().zip(text[..end].bytes()) {
        *dst = src as c_char;
    }
    *out = c;
    e.status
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
        let m = self::material(material).inspect_err(|&s| {
            if s == LayeredStatus::StructSize {
                let e = Error::new(s, -1, Some("struct_size"), s.as_str().to_string());
                write_error(error, &e);
            }
        })?;
        crate::validate::validate(m).map_err(|e| write_error(error, &e))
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
    eval_into(wi, wo, out_f, stats, |wi, wo| {
        api::eval(
            self::material(material)?,
            &point_or_default(point),
            wi,
            wo,
            seed,
            samples,
        )
    })
}

/// The body of both eval entry points (the material's and a `LayeredBsdf`'s): the directions
/// and `out_f` checked first, then `eval`, then f and, when `stats` is not NULL, the
/// statistics written.
unsafe fn eval_into(
    wi: *const f32,
    wo: *const f32,
    out_f: *mut f32,
    stats: *mut LayeredEvalStats,
    eval: impl FnOnce([f32; 3], [f32; 3]) -> Result<([f32; 3], LayeredEvalStats), LayeredStatus>,
) -> LayeredStatus {
    guard(|| {
        let (wi, wo) = (read_vec3(wi)?, read_vec3(wo)?);
        let out_f = non_null(out_f)?;
        let (f, s) = eval(wi, wo)?;
        out_f.copy_from_nonoverlapping(f.as_ptr(), 3);
        if let Some(st) = stats.as_mut() {
            *st = s;
        }
        Ok(())
    })
}

/// Samples an outgoing direction by a random walk from `wi` through the stack. `out->weight`
/// is f·|cos wo|/p taken directly from the path throughput (unbiased); `out->pdf` is
/// `layered_pdf(wi, wo)` for MIS. Neither `LAYERED_SAMPLE_REFLECTION` nor
/// `LAYERED_SAMPLE_TRANSMISSION` in `out->flags` means the walk was absorbed (no sample).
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
/// by the Fresnel factor and what the layers below bring back); stratifying them over a pixel's samples lowers the variance of the mean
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
        let wi = read_vec3(wi)?;
        let out = non_null(out)?;
        let m = self::material(material)?;
        let rng = sampler(seed, u)?;
        out.write(api::sample_with(m, &point_or_default(point), wi, rng)?);
        Ok(())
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
        let (wi, wo) = (read_vec3(wi)?, read_vec3(wo)?);
        let out_pdf = non_null(out_pdf)?;
        let m = self::material(material)?;
        *out_pdf = api::pdf(m, &point_or_default(point), wi, wo, seed)?;
        Ok(())
    })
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
        let text = read_bytes(json, len)?;
        let out = non_null(out)?;
        let name = if name.is_null() {
            None
        } else {
            let name = CStr::from_ptr(name).to_str();
            Some(name.map_err(|_| LayeredStatus::InvalidArgument)?)
        };
        let m = crate::json::material_from_json(text, name).map_err(|e| write_error(error, &e))?;
        out.write(m);
        Ok(())
    })
}

/// Lists the names of `materials` in a JSON library document (in the sorted order of the keys)
/// as NUL-separated strings in `buf` (capacity `cap` bytes) and their number in `*count`.
///
/// Errors: `LAYERED_STATUS_NULL_POINTER` for a NULL `json`, `buf` or `count`; the JSON statuses
/// (with line, column and field in `error`) when the text is not a library document;
/// `LAYERED_STATUS_BUFFER_TOO_SMALL` when the strings need more than `cap` bytes (`error`, field
/// `"cap"`, says how many). On error nothing is written to `buf` or `count`.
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
    json_list(
        crate::json::material_names,
        json,
        len,
        buf,
        cap,
        count,
        error,
    )
}

/// Lists the `"textures"` array of a JSON library document `{"textures": [...], "materials":
/// {...}}` (the host's image paths, as written; texture id N names entry N, from 1) in file
/// order as NUL-separated strings in `buf` (capacity `cap` bytes) and their number in
/// `*count`: 0 when the document has no `"textures"`. The library never opens the images.
///
/// Errors, buffer and `error` as for `layered_json_material_names`; `"textures"` that is not
/// an array, or an entry that is not a string (or holds a NUL character), is
/// `LAYERED_STATUS_JSON_SCHEMA` with field `"textures"` and the entry's line and column.
///
/// # Safety
/// As `layered_json_material_names`.
#[no_mangle]
pub unsafe extern "C" fn layered_json_textures(
    json: *const c_char,
    len: usize,
    buf: *mut c_char,
    cap: usize,
    count: *mut u32,
    error: *mut LayeredError,
) -> LayeredStatus {
    json_list(crate::json::texture_list, json, len, buf, cap, count, error)
}

/// The shape of the JSON list calls: `list` of the document's text, written by `write_strings`.
unsafe fn json_list(
    list: fn(&[u8]) -> Result<Vec<String>, Error>,
    json: *const c_char,
    len: usize,
    buf: *mut c_char,
    cap: usize,
    count: *mut u32,
    error: *mut LayeredError,
) -> LayeredStatus {
    guard(|| {
        let text = read_bytes(json, len)?;
        let (buf, count) = (non_null(buf)?, non_null(count)?);
        let items = list(text).map_err(|e| write_error(error, &e))?;
        write_strings(&items, buf, cap, count, error)
    })
}

/// Writes `list` into `buf` as NUL-terminated strings one after another and its length into
/// `*count`; when they need more than `cap` bytes, writes neither and answers
/// `LAYERED_STATUS_BUFFER_TOO_SMALL`, naming the size they need in `error`.
unsafe fn write_strings(
    list: &[String],
    buf: *mut c_char,
    cap: usize,
    count: *mut u32,
    error: *mut LayeredError,
) -> Result<(), LayeredStatus> {
    let total: usize = list.iter().map(|n| n.len() + 1).sum();
    if total > cap {
        let s = LayeredStatus::BufferTooSmall;
        let text = format!(
            "the {} strings need {total} bytes; cap is {cap}",
            list.len()
        );
        return Err(write_error(error, &Error::new(s, -1, Some("cap"), text)));
    }
    let mut at = 0;
    for n in list {
        std::ptr::copy_nonoverlapping(n.as_ptr() as *const c_char, buf.add(at), n.len());
        *buf.add(at + n.len()) = 0;
        at += n.len() + 1;
    }
    *count = list.len() as u32;
    Ok(())
}
