//! The test kit of the C boundary, shared by the FFI tests (tests/ffi.rs), the bad-input
//! matrix (tests/bad_input_matrix.rs) and the fuzz bodies (fuzz/fuzz_targets/common.rs, which
//! includes this file with `#[path]`, so it uses nothing but `layered` and std).
//!
//! - **Sentinels**: every output of a call is pre-filled with a value no call produces, so a
//!   test can tell "untouched" from "written"; `eval`, `eval_ex`, `sample`, `pdf` and
//!   `validate` call the C entry points with sentinel-filled outputs and hand both back.
//! - **Materials**: a descriptor from a list of layers, built as a C host builds it
//!   (`layered_material_init`), and the few layers every boundary test reaches for.
#![allow(dead_code)]

use std::ffi::CStr;
use std::ptr::null;

use layered::ffi::*;
use layered::*;

// ---------------------------------------------------------------------------------------------
// Sentinels

/// Written into every float output before a call; no call writes it (it is negative, and
/// exactly representable, so a bit comparison is exact).
pub const SENTINEL: f32 = -12345.625;
/// The `field` of `sentinel_error`: a pointer no call writes.
pub const SENTINEL_FIELD: &CStr = cstr(b"sentinel\0");

/// A C string literal (written without `c"..."` so that plain `rustfmt` parses the files).
pub const fn cstr(bytes: &'static [u8]) -> &'static CStr {
    match CStr::from_bytes_with_nul(bytes) {
        Ok(c) => c,
        Err(_) => panic!("not a C string"),
    }
}

pub fn sentinel_sample() -> LayeredSample {
    LayeredSample {
        wo: [SENTINEL; 3],
        weight: [SENTINEL; 3],
        pdf: SENTINEL,
        flags: 0xDEAD_BEEF,
    }
}

/// Every field a different pattern, so that a partial write shows.
pub fn sentinel_stats() -> LayeredEvalStats {
    LayeredEvalStats {
        paths: 0xDEAD_BEEF,
        vertices: 0x0123_4567_89AB_CDEF,
        cap_hits: 0xCAFE_F00D,
        std_error: [SENTINEL; 3],
    }
}

pub fn sentinel_error() -> LayeredError {
    LayeredError {
        status: 0xDEAD_BEEF,
        layer: 0x7777_7777,
        field: SENTINEL_FIELD.as_ptr(),
        line: 0xAAAA,
        column: 0xBBBB,
        message: [0x5A; 256],
    }
}

pub fn same_error(a: &LayeredError, b: &LayeredError) -> bool {
    a.status == b.status
        && a.layer == b.layer
        && a.field == b.field
        && a.line == b.line
        && a.column == b.column
        && a.message == b.message
}

/// The bits of floats: NaN-safe, and -0 differs from 0.
pub fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

pub fn sample_bits(s: &LayeredSample) -> Vec<u32> {
    let mut v = bits(&s.wo);
    v.extend(bits(&s.weight));
    v.push(s.pdf.to_bits());
    v.push(s.flags);
    v
}

/// The message of an error, checked to be a NUL-terminated UTF-8 string.
pub fn message(e: &LayeredError) -> String {
    let text = e.message_cstr().expect("message not NUL-terminated");
    text.to_str().expect("message not UTF-8").to_owned()
}

pub fn field(e: &LayeredError) -> Option<String> {
    (!e.field.is_null()).then(|| {
        // SAFETY: the library writes static NUL-terminated strings or NULL.
        unsafe { CStr::from_ptr(e.field) }
            .to_str()
            .unwrap()
            .to_owned()
    })
}

/// What the library accepts as a direction: finite and not all zero.
pub fn direction_ok(w: [f32; 3]) -> bool {
    w.iter().all(|v| v.is_finite()) && w.iter().any(|v| *v != 0.0)
}

pub fn assert_finite_nonneg(v: &[f32], what: &str) {
    assert!(
        v.iter().all(|x| x.is_finite() && *x >= 0.0),
        "{what}: not finite and non-negative: {v:?}"
    );
}

// ---------------------------------------------------------------------------------------------
// The C entry points with sentinel-filled outputs

pub fn point_ptr(p: Option<&LayeredShadingPoint>) -> *const LayeredShadingPoint {
    p.map_or(null(), |p| p as *const _)
}

/// `layered_validate` into a `sentinel_error`.
pub fn validate(m: &LayeredMaterial) -> (LayeredStatus, LayeredError) {
    let mut e = sentinel_error();
    let s = unsafe { layered_validate(m, &mut e) };
    (s, e)
}

pub fn eval(
    m: &LayeredMaterial,
    p: Option<&LayeredShadingPoint>,
    wi: [f32; 3],
    wo: [f32; 3],
    seed: u64,
) -> (LayeredStatus, [f32; 3]) {
    let mut f = [SENTINEL; 3];
    let p = point_ptr(p);
    let s = unsafe { layered_eval(m, p, wi.as_ptr(), wo.as_ptr(), seed, f.as_mut_ptr()) };
    (s, f)
}

pub fn eval_ex(
    m: &LayeredMaterial,
    p: Option<&LayeredShadingPoint>,
    wi: [f32; 3],
    wo: [f32; 3],
    seed: u64,
    samples: u32,
) -> (LayeredStatus, [f32; 3], LayeredEvalStats) {
    let mut f = [SENTINEL; 3];
    let mut st = sentinel_stats();
    let p = point_ptr(p);
    let s = unsafe {
        layered_eval_ex(
            m,
            p,
            wi.as_ptr(),
            wo.as_ptr(),
            seed,
            samples,
            f.as_mut_ptr(),
            &mut st,
        )
    };
    (s, f, st)
}

pub fn sample(
    m: &LayeredMaterial,
    p: Option<&LayeredShadingPoint>,
    wi: [f32; 3],
    seed: u64,
) -> (LayeredStatus, LayeredSample) {
    let mut out = sentinel_sample();
    let s = unsafe { layered_sample(m, point_ptr(p), wi.as_ptr(), seed, &mut out) };
    (s, out)
}

pub fn pdf(
    m: &LayeredMaterial,
    p: Option<&LayeredShadingPoint>,
    wi: [f32; 3],
    wo: [f32; 3],
    seed: u64,
) -> (LayeredStatus, f32) {
    let mut out = SENTINEL;
    let p = point_ptr(p);
    let s = unsafe { layered_pdf(m, p, wi.as_ptr(), wo.as_ptr(), seed, &mut out) };
    (s, out)
}

// ---------------------------------------------------------------------------------------------
// Materials

/// A descriptor with `layers`, top first, initialised as a C host does.
pub fn material(layers: &[LayeredLayer]) -> LayeredMaterial {
    let mut m = std::mem::MaybeUninit::<LayeredMaterial>::uninit();
    // SAFETY: init writes the whole struct.
    let mut m = unsafe {
        layered_material_init(m.as_mut_ptr());
        m.assume_init()
    };
    for l in layers {
        assert!(m.push(*l), "more than {LAYERED_MAX_LAYERS} layers");
    }
    m
}

/// A rough gold conductor.
pub fn gold() -> LayeredLayer {
    LayeredLayer::conductor([0.143, 0.374, 1.442], [3.983, 2.385, 1.603], 0.2)
}

/// A rough dielectric coat (IOR 1.5).
pub fn coat() -> LayeredLayer {
    LayeredLayer::dielectric(1.5, 0.3)
}

/// A forward-scattering medium with coloured extinction and albedo.
pub fn medium() -> LayeredLayer {
    LayeredLayer::medium(0.5, [1.0, 2.0, 3.0], [0.9, 0.8, 0.7], 0.3)
}

/// The parameter of `l` that the C field `field` names.
pub fn param_mut<'a>(l: &'a mut LayeredLayer, field: &str) -> &'a mut LayeredParam {
    match field {
        "ior" => &mut l.ior,
        "eta" => &mut l.eta,
        "k" => &mut l.k,
        "alpha_u" => &mut l.alpha_u,
        "alpha_v" => &mut l.alpha_v,
        "albedo" => &mut l.albedo,
        "thickness" => &mut l.thickness,
        "sigma_t" => &mut l.sigma_t,
        "g" => &mut l.g,
        _ => panic!("no field {field}"),
    }
}
