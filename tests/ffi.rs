//! FFI boundary tests: the `extern "C"` entry points called as a C host would call them.
//!
//! Every status code the API can return is provoked (NULL pointers per argument, enums out of
//! range, bad parameters per field and kind, layout, textures, directions, JSON), the returned
//! `LayeredError` is checked for the right layer and field, and every output is pre-filled
//! with a sentinel and checked to be untouched on error. Valid calls give finite,
//! non-negative results, and results are deterministic per seed, on any thread.
//!
//! `LAYERED_STATUS_INTERNAL` is the only code not provoked: it is returned only when a panic
//! is caught at the boundary, which no input is known to cause.

use std::collections::BTreeSet;
use std::ffi::{c_char, c_void, CStr};
use std::mem::{size_of, MaybeUninit};
use std::ptr::{null, null_mut};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use layered::ffi::*;
use layered::*;
use rayon::prelude::*;

mod common;
use common::kit::*;

type S = LayeredStatus;

const WI: [f32; 3] = [0.3, -0.2, 0.9];
const WO: [f32; 3] = [-0.4, 0.1, 0.8];

// ---------------------------------------------------------------------------------------------
// Materials

/// Smooth-ish dielectric coat over a coloured Lambertian base.
fn coated_diffuse() -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.5, 0.2),
        LayeredLayer::diffuse([0.8, 0.6, 0.4]),
    ])
}

fn medium_b() -> LayeredLayer {
    LayeredLayer::medium(1.0, [0.5, 0.5, 0.5], [0.95, 0.95, 0.95], -0.2)
}

/// Five entries: dielectric, medium, dielectric, medium, `base` (indices 0..5).
fn five(base: LayeredLayer) -> LayeredMaterial {
    material(&[
        LayeredLayer::dielectric(1.5, 0.1),
        medium(),
        LayeredLayer::dielectric(1.33, 0.3),
        medium_b(),
        base,
    ])
}

fn textured(texture: i32) -> LayeredParam {
    LayeredParam {
        value: [f32::NAN; 3],
        texture,
    }
}

// ---------------------------------------------------------------------------------------------
// Texture callback: a pure function of the query, counting its calls.

struct Tex {
    calls: AtomicUsize,
    queries: Mutex<Vec<LayeredTextureQuery>>,
}

impl Tex {
    fn new() -> Self {
        Tex {
            calls: AtomicUsize::new(0),
            queries: Mutex::new(Vec::new()),
        }
    }
    fn calls(&self) -> usize {
        self.calls.load(Ordering::SeqCst)
    }
    fn reset(&self) {
        self.calls.store(0, Ordering::SeqCst);
        self.queries.lock().unwrap().clear();
    }
    fn attach(&self, m: &mut LayeredMaterial) {
        m.texture_fn = Some(tex_fn);
        m.texture_user = self as *const Tex as *mut c_void;
    }
}

/// Texture ids (0 is `LAYERED_NO_TEXTURE`): 21 NaN, 1 +inf, 2 -inf, 3 NaN only in `out[1]`, 4 NaN only in `out[3]`
/// (unused alpha), 5 the constant 5.0, 6 -3.0, 7 1e9, 8 0.0, 9 (0, 0, 0) normal,
/// 10.. procedural in uv/position/primitive (values in [0.1, 0.9]), 20 a tilted normal.
fn texel(q: &LayeredTextureQuery) -> [f32; 4] {
    let h = |k: f32| {
        let x = (q.uv[0] * 7.3 + q.uv[1] * 3.1 + q.position[0] * 0.7 + k).sin();
        0.5 + 0.4 * x * (1.0 - (q.primitive_id % 3) as f32 * 0.1)
    };
    match q.texture {
        21 => [f32::NAN; 4],
        1 => [f32::INFINITY; 4],
        2 => [f32::NEG_INFINITY; 4],
        3 => [0.5, f32::NAN, 0.5, 0.5],
        4 => [0.5, 0.5, 0.5, f32::NAN],
        5 => [5.0; 4],
        6 => [-3.0; 4],
        7 => [1e9; 4],
        8 => [0.0; 4],
        9 => [0.0; 4],
        20 => [0.2, -0.1, 1.0, 0.0],
        t => {
            let k = t as f32 + q.layer as f32 * 0.37;
            [h(k), h(k + 1.0), h(k + 2.0), 1.0]
        }
    }
}

unsafe extern "C" fn tex_fn(user: *mut c_void, q: *const LayeredTextureQuery, out: *mut f32) {
    let tex = &*(user as *const Tex);
    tex.calls.fetch_add(1, Ordering::SeqCst);
    let q = &*q;
    tex.queries.lock().unwrap().push(*q);
    let v = texel(q);
    std::ptr::copy_nonoverlapping(v.as_ptr(), out, 4);
}

// ---------------------------------------------------------------------------------------------
// Checks on top of the kit's sentinel-filled calls

/// `validate`, checked to answer the same without an error struct.
fn validate(m: &LayeredMaterial) -> (S, LayeredError) {
    let (s, e) = common::kit::validate(m);
    let s_null = unsafe { layered_validate(m, null_mut()) };
    assert_eq!(s, s_null, "validate with and without an error struct");
    (s, e)
}

/// eval, eval_ex, sample and pdf all fail with `status` and leave their outputs untouched.
fn assert_calls_fail(
    m: &LayeredMaterial,
    p: Option<&LayeredShadingPoint>,
    wi: [f32; 3],
    wo: [f32; 3],
    status: S,
    what: &str,
) {
    let (s, f) = eval(m, p, wi, wo, 7);
    assert_eq!(s, status, "eval: {what}");
    assert_eq!(
        bits(&f),
        bits(&[SENTINEL; 3]),
        "eval wrote its output on error: {what}"
    );
    let (s, f, st) = eval_ex(m, p, wi, wo, 7, 4);
    assert_eq!(s, status, "eval_ex: {what}");
    assert_eq!(
        bits(&f),
        bits(&[SENTINEL; 3]),
        "eval_ex wrote f on error: {what}"
    );
    assert_eq!(st, sentinel_stats(), "eval_ex wrote stats on error: {what}");
    let (s, out) = sample(m, p, wi, 7);
    assert_eq!(s, status, "sample: {what}");
    assert_eq!(
        out,
        sentinel_sample(),
        "sample wrote its output on error: {what}"
    );
    let (s, out) = pdf(m, p, wi, wo, 7);
    assert_eq!(s, status, "pdf: {what}");
    assert_eq!(
        out.to_bits(),
        SENTINEL.to_bits(),
        "pdf wrote its output on error: {what}"
    );
}

/// Validation fails with `status` naming `layer` and `field`, and so does every hot call.
fn assert_rejected(m: &LayeredMaterial, status: S, layer: i32, fld: &str, what: &str) {
    let (s, e) = validate(m);
    assert_eq!(s, status, "validate: {what}");
    assert_eq!(e.status, status as u32, "error.status: {what}");
    assert_eq!(e.layer, layer, "error.layer: {what}: {}", message(&e));
    assert_eq!(
        field(&e).as_deref(),
        Some(fld),
        "error.field: {what}: {}",
        message(&e)
    );
    assert_eq!(
        (e.line, e.column),
        (0, 0),
        "validation errors have no line: {what}"
    );
    let msg = message(&e);
    assert!(!msg.is_empty(), "empty message: {what}");
    assert!(
        msg.contains(fld),
        "message {msg:?} does not name {fld}: {what}"
    );
    if layer >= 0 {
        assert!(
            msg.contains(&format!("layer {layer}")),
            "message {msg:?} does not name layer {layer}: {what}"
        );
    }
    assert_calls_fail(m, None, WI, WO, status, what);
}

fn assert_valid(m: &LayeredMaterial, what: &str) {
    let (s, e) = validate(m);
    assert_eq!(s, S::Ok, "validate: {what}: {}", message(&e));
    assert!(
        same_error(&e, &sentinel_error()),
        "validate wrote the error struct on success: {what}"
    );
}

/// All hot calls succeed with finite, non-negative outputs.
fn assert_calls_ok(m: &LayeredMaterial, p: Option<&LayeredShadingPoint>, what: &str) {
    let (s, f) = eval(m, p, WI, WO, 3);
    assert_eq!(s, S::Ok, "eval: {what}");
    assert_finite_nonneg(&f, what);
    let (s, f, st) = eval_ex(m, p, WI, WO, 3, 8);
    assert_eq!(s, S::Ok, "eval_ex: {what}");
    assert_finite_nonneg(&f, what);
    assert_eq!(st.paths, 8, "{what}");
    assert_finite_nonneg(&st.std_error, what);
    let (s, out) = sample(m, p, WI, 3);
    assert_eq!(s, S::Ok, "sample: {what}");
    assert_finite_nonneg(&out.weight, what);
    assert!(out.pdf.is_finite() && out.pdf >= 0.0, "{what}: {out:?}");
    assert!(out.wo.iter().all(|x| x.is_finite()), "{what}: {out:?}");
    let (s, p) = pdf(m, p, WI, WO, 3);
    assert_eq!(s, S::Ok, "pdf: {what}");
    assert!(p.is_finite() && p >= 0.0, "{what}: {p}");
}

// ---------------------------------------------------------------------------------------------
// Small entry points

/// The highest status code.
const LAST: u32 = S::Unresolved as u32;

#[test]
fn status_str_names_every_code() {
    let mut names = BTreeSet::new();
    for code in 0..=LAST {
        let p = layered_status_str(code);
        assert!(!p.is_null(), "code {code}");
        let s = unsafe { CStr::from_ptr(p) }.to_str().unwrap();
        assert!(!s.is_empty(), "code {code}");
        assert!(
            names.insert(s.to_owned()),
            "code {code}: {s:?} names two codes"
        );
    }
    for code in [LAST + 1, 100, 0x8000_0000, u32::MAX] {
        let p = layered_status_str(code);
        assert!(!p.is_null(), "code {code}");
        let s = unsafe { CStr::from_ptr(p) }.to_str().unwrap();
        assert!(!s.is_empty(), "code {code}");
        assert!(
            !names.contains(s),
            "unknown code {code} named like a known one: {s:?}"
        );
    }
    assert_eq!(layered_status_str(LAST + 1), layered_status_str(u32::MAX));
}

#[test]
fn version_matches_cargo() {
    let v = |s: &str| s.parse::<u32>().unwrap();
    let expected = (v(env!("CARGO_PKG_VERSION_MAJOR")) << 16)
        | (v(env!("CARGO_PKG_VERSION_MINOR")) << 8)
        | v(env!("CARGO_PKG_VERSION_PATCH"));
    let got = layered_version();
    assert_eq!(got, expected);
    let text = format!("{}.{}.{}", got >> 16, (got >> 8) & 0xff, got & 0xff);
    assert_eq!(text, env!("CARGO_PKG_VERSION"));
}

#[test]
fn material_init_fills_defaults() {
    unsafe { layered_material_init(null_mut()) };
    let mut raw = MaybeUninit::<LayeredMaterial>::uninit();
    unsafe {
        raw.as_mut_ptr()
            .cast::<u8>()
            .write_bytes(0xA5, size_of::<LayeredMaterial>());
        layered_material_init(raw.as_mut_ptr());
    }
    let m = unsafe { raw.assume_init() };
    assert_eq!(m.struct_size as usize, size_of::<LayeredMaterial>());
    assert_eq!(m.num_layers, 0);
    assert_eq!(m.exterior_ior, 1.0);
    assert_eq!(m.estimator, LayeredEstimator::Unidirectional as u32);
    assert_eq!(m.flags, 0);
    assert!(m.texture_fn.is_none());
    assert!(m.texture_user.is_null());
    for l in &m.layers {
        assert_eq!(l.kind, LayeredLayerKind::Null as u32);
        assert_eq!(l.normal_map, LAYERED_NO_TEXTURE);
        for p in [
            &l.ior,
            &l.eta,
            &l.k,
            &l.alpha_u,
            &l.alpha_v,
            &l.albedo,
            &l.thickness,
            &l.sigma_t,
            &l.g,
        ] {
            assert_eq!(p.texture, LAYERED_NO_TEXTURE);
            assert!(p.value.iter().all(|v| v.is_finite()));
        }
    }
    // An initialised material with no layers is not yet a material.
    assert_rejected(&m, S::NoLayers, -1, "num_layers", "fresh material");
}

// ---------------------------------------------------------------------------------------------
// NULL pointers

#[test]
fn null_pointers_per_argument() {
    let m = coated_diffuse();
    let p = LayeredShadingPoint::default();
    let (wi, wo) = (WI, WO);
    unsafe {
        assert_eq!(layered_validate(null(), null_mut()), S::NullPointer);
        let mut e = sentinel_error();
        assert_eq!(layered_validate(null(), &mut e), S::NullPointer);
        assert!(same_error(&e, &sentinel_error()));

        // eval: material, wi, wo, out_f.
        let mut f = [SENTINEL; 3];
        assert_eq!(
            layered_eval(null(), &p, wi.as_ptr(), wo.as_ptr(), 1, f.as_mut_ptr()),
            S::NullPointer
        );
        assert_eq!(
            layered_eval(&m, &p, null(), wo.as_ptr(), 1, f.as_mut_ptr()),
            S::NullPointer
        );
        assert_eq!(
            layered_eval(&m, &p, wi.as_ptr(), null(), 1, f.as_mut_ptr()),
            S::NullPointer
        );
        assert_eq!(
            layered_eval(&m, &p, wi.as_ptr(), wo.as_ptr(), 1, null_mut()),
            S::NullPointer
        );
        assert_eq!(bits(&f), bits(&[SENTINEL; 3]));
        // The point may be NULL.
        assert_eq!(
            layered_eval(&m, null(), wi.as_ptr(), wo.as_ptr(), 1, f.as_mut_ptr()),
            S::Ok
        );
        assert_finite_nonneg(&f, "eval with NULL point");

        // eval_ex: the same, and NULL stats are allowed.
        let mut f = [SENTINEL; 3];
        let mut st = sentinel_stats();
        let fp = f.as_mut_ptr();
        assert_eq!(
            layered_eval_ex(null(), &p, wi.as_ptr(), wo.as_ptr(), 1, 4, fp, &mut st),
            S::NullPointer
        );
        assert_eq!(
            layered_eval_ex(&m, &p, null(), wo.as_ptr(), 1, 4, fp, &mut st),
            S::NullPointer
        );
        assert_eq!(
            layered_eval_ex(&m, &p, wi.as_ptr(), null(), 1, 4, fp, &mut st),
            S::NullPointer
        );
        assert_eq!(
            layered_eval_ex(&m, &p, wi.as_ptr(), wo.as_ptr(), 1, 4, null_mut(), &mut st),
            S::NullPointer
        );
        // NULL beats samples = 0.
        assert_eq!(
            layered_eval_ex(&m, &p, wi.as_ptr(), wo.as_ptr(), 1, 0, null_mut(), &mut st),
            S::NullPointer
        );
        assert_eq!(bits(&f), bits(&[SENTINEL; 3]));
        assert_eq!(st, sentinel_stats());
        assert_eq!(
            layered_eval_ex(&m, null(), wi.as_ptr(), wo.as_ptr(), 1, 4, fp, null_mut()),
            S::Ok
        );
        assert_finite_nonneg(&f, "eval_ex with NULL stats");

        // sample: material, wi, out.
        let mut out = sentinel_sample();
        assert_eq!(
            layered_sample(null(), &p, wi.as_ptr(), 1, &mut out),
            S::NullPointer
        );
        assert_eq!(layered_sample(&m, &p, null(), 1, &mut out), S::NullPointer);
        assert_eq!(
            layered_sample(&m, &p, wi.as_ptr(), 1, null_mut()),
            S::NullPointer
        );
        assert_eq!(out, sentinel_sample());
        assert_eq!(layered_sample(&m, null(), wi.as_ptr(), 1, &mut out), S::Ok);
        assert_ne!(out, sentinel_sample());

        // pdf: material, wi, wo, out_pdf.
        let mut out = SENTINEL;
        assert_eq!(
            layered_pdf(null(), &p, wi.as_ptr(), wo.as_ptr(), 1, &mut out),
            S::NullPointer
        );
        assert_eq!(
            layered_pdf(&m, &p, null(), wo.as_ptr(), 1, &mut out),
            S::NullPointer
        );
        assert_eq!(
            layered_pdf(&m, &p, wi.as_ptr(), null(), 1, &mut out),
            S::NullPointer
        );
        assert_eq!(
            layered_pdf(&m, &p, wi.as_ptr(), wo.as_ptr(), 1, null_mut()),
            S::NullPointer
        );
        assert_eq!(out.to_bits(), SENTINEL.to_bits());
        assert_eq!(
            layered_pdf(&m, null(), wi.as_ptr(), wo.as_ptr(), 1, &mut out),
            S::Ok
        );
        assert!(out.is_finite() && out > 0.0);

        // JSON: json, out (name and error may be NULL); names: json, buf, count.
        let json = VALID_JSON.as_bytes();
        let jp = json.as_ptr() as *const c_char;
        let mut mat = sentinel_material();
        let mut e = sentinel_error();
        assert_eq!(
            layered_material_from_json(null(), json.len(), null(), mat.as_mut_ptr(), &mut e),
            S::NullPointer
        );
        assert_eq!(
            layered_material_from_json(jp, json.len(), null(), null_mut(), &mut e),
            S::NullPointer
        );
        assert_untouched(&mat, "from_json NULL");
        assert!(same_error(&e, &sentinel_error()));
        assert_eq!(
            layered_material_from_json(jp, json.len(), null(), mat.as_mut_ptr(), null_mut()),
            S::Ok
        );

        let lib = LIBRARY_JSON.as_bytes();
        let lp = lib.as_ptr() as *const c_char;
        let mut buf = [0x5A as c_char; 64];
        let mut count = 0xDEAD_u32;
        assert_eq!(
            layered_json_material_names(
                null(),
                lib.len(),
                buf.as_mut_ptr(),
                64,
                &mut count,
                &mut e
            ),
            S::NullPointer
        );
        assert_eq!(
            layered_json_material_names(lp, lib.len(), null_mut(), 64, &mut count, &mut e),
            S::NullPointer
        );
        assert_eq!(
            layered_json_material_names(lp, lib.len(), buf.as_mut_ptr(), 64, null_mut(), &mut e),
            S::NullPointer
        );
        assert_eq!(buf, [0x5A as c_char; 64]);
        assert_eq!(count, 0xDEAD);
        assert!(same_error(&e, &sentinel_error()));
        assert_eq!(
            layered_json_material_names(
                lp,
                lib.len(),
                buf.as_mut_ptr(),
                64,
                &mut count,
                null_mut()
            ),
            S::Ok
        );
        assert_eq!(count, 2);
    }
}

// ---------------------------------------------------------------------------------------------
// Material-level errors

#[test]
fn struct_size_must_match() {
    let size = size_of::<LayeredMaterial>() as u32;
    for bad in [
        0,
        4,
        size - 8,
        size - 1,
        size + 1,
        size + 8,
        2 * size,
        u32::MAX,
    ] {
        let mut m = coated_diffuse();
        m.struct_size = bad;
        assert_rejected(
            &m,
            S::StructSize,
            -1,
            "struct_size",
            &format!("struct_size {bad}"),
        );
    }
    // struct_size is checked before anything else.
    let mut m = material(&[]);
    m.struct_size = size + 4;
    m.estimator = 9;
    assert_rejected(&m, S::StructSize, -1, "struct_size", "struct_size first");
}

#[test]
fn layer_count_limits() {
    let mut m = coated_diffuse();
    m.num_layers = 0;
    assert_rejected(&m, S::NoLayers, -1, "num_layers", "0 layers");
    for n in [LAYERED_MAX_LAYERS as u32 + 1, 1000, u32::MAX] {
        m.num_layers = n;
        assert_rejected(
            &m,
            S::TooManyLayers,
            -1,
            "num_layers",
            &format!("{n} layers"),
        );
    }
    // Exactly the maximum is fine: 63 null interfaces over a diffuse base.
    let mut m = material(&[]);
    for _ in 0..LAYERED_MAX_LAYERS - 1 {
        assert!(m.push(LayeredLayer::null()));
    }
    assert!(m.push(LayeredLayer::diffuse([0.5; 3])));
    assert!(!m.push(LayeredLayer::null()), "push beyond the maximum");
    assert_eq!(m.num_layers as usize, LAYERED_MAX_LAYERS);
    assert_valid(&m, "64 layers");
    assert_calls_ok(&m, None, "64 layers");
    // A 64-entry stack alternating dielectrics and media.
    let mut m = material(&[]);
    for i in 0..LAYERED_MAX_LAYERS - 1 {
        let l = if i % 2 == 0 {
            LayeredLayer::dielectric(if i % 4 == 0 { 1.5 } else { 1.3 }, 0.2)
        } else {
            LayeredLayer::medium(0.05, [0.5; 3], [0.9; 3], 0.0)
        };
        assert!(m.push(l));
    }
    assert!(m.push(LayeredLayer::diffuse([0.7; 3])));
    assert_valid(&m, "64 mixed layers");
    assert_calls_ok(&m, None, "64 mixed layers");
}

#[test]
fn enums_out_of_range() {
    for bad in [4, 5, 0x100, u32::MAX] {
        let mut m = coated_diffuse();
        m.estimator = bad;
        assert_rejected(
            &m,
            S::InvalidEstimator,
            -1,
            "estimator",
            &format!("estimator {bad}"),
        );
    }
    for bad in [5, 6, 0x8000_0000, u32::MAX] {
        for at in [0usize, 1, 3] {
            let mut m = five(gold());
            m.layers[at].kind = bad;
            assert_rejected(
                &m,
                S::InvalidKind,
                at as i32,
                "kind",
                &format!("kind {bad} at {at}"),
            );
        }
    }
    // Entries past num_layers are never read, whatever they hold.
    let mut m = coated_diffuse();
    m.layers[2].kind = 99;
    m.layers[3].ior = LayeredParam::constant(f32::NAN);
    m.layers[LAYERED_MAX_LAYERS - 1].kind = u32::MAX;
    assert_valid(&m, "garbage past num_layers");
    assert_calls_ok(&m, None, "garbage past num_layers");
}

#[test]
fn reserved_flags_are_unsupported() {
    // High bits only: low bits are where new flags get defined.
    for bad in [0x0100_0000, 0x4000_0000, 0x8000_0000, 0xFFFF_0000, u32::MAX] {
        let mut m = coated_diffuse();
        m.flags = bad;
        assert_rejected(&m, S::Unsupported, -1, "flags", &format!("flags {bad:#x}"));
    }
}

#[test]
fn exterior_ior_range() {
    for bad in [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        0.0,
        -0.0,
        -1.0,
        100.5,
        f32::MAX,
    ] {
        let mut m = coated_diffuse();
        m.exterior_ior = bad;
        assert_rejected(
            &m,
            S::InvalidValue,
            -1,
            "exterior_ior",
            &format!("exterior_ior {bad}"),
        );
    }
    for good in [0.5, 1.0, 1.33, 100.0] {
        let mut m = coated_diffuse();
        m.exterior_ior = good;
        assert_valid(&m, &format!("exterior_ior {good}"));
        assert_calls_ok(&m, None, &format!("exterior_ior {good}"));
    }
}

// ---------------------------------------------------------------------------------------------
// Parameters per kind and field

struct FieldCase {
    kind: &'static str,
    /// Index of the layer under test in its material.
    at: usize,
    make: fn() -> LayeredMaterial,
    field: &'static str,
    rgb: bool,
    bad: &'static [f32],
    good: &'static [f32],
}

const NONFINITE: [f32; 3] = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY];

fn field_cases() -> Vec<FieldCase> {
    let top_dielectric = || five(gold());
    let mid_dielectric = || five(LayeredLayer::diffuse([0.5; 3]));
    let conductor = || five(gold());
    let diffuse = || five(LayeredLayer::diffuse([0.5; 3]));
    let medium = || five(gold());
    vec![
        FieldCase {
            kind: "dielectric",
            at: 0,
            make: top_dielectric,
            field: "ior",
            rgb: false,
            bad: &[0.0, -0.0, -1.5, 100.5, 1e30],
            good: &[1e-3, 0.7, 100.0],
        },
        FieldCase {
            kind: "dielectric",
            at: 2,
            make: mid_dielectric,
            field: "ior",
            rgb: false,
            bad: &[0.0, -1.5, 101.0],
            good: &[1.0, 2.4],
        },
        FieldCase {
            kind: "dielectric",
            at: 0,
            make: top_dielectric,
            field: "alpha_u",
            rgb: false,
            bad: &[-0.1, -1e-6, 1.0001, 2.0],
            good: &[1e-4, 0.5, 1.0],
        },
        FieldCase {
            kind: "dielectric",
            at: 2,
            make: mid_dielectric,
            field: "alpha_v",
            rgb: false,
            bad: &[-0.1, 1.5],
            good: &[1e-4, 1.0],
        },
        FieldCase {
            kind: "conductor",
            at: 4,
            make: conductor,
            field: "eta",
            rgb: true,
            bad: &[0.0, -0.2, 100.5],
            good: &[0.01, 100.0],
        },
        FieldCase {
            kind: "conductor",
            at: 4,
            make: conductor,
            field: "k",
            rgb: true,
            bad: &[-1e-3, -5.0, 1.5e6],
            good: &[0.0, 1e6],
        },
        FieldCase {
            kind: "conductor",
            at: 4,
            make: conductor,
            field: "alpha_u",
            rgb: false,
            bad: &[-0.5, 1.2],
            good: &[1e-4, 1.0],
        },
        FieldCase {
            kind: "conductor",
            at: 4,
            make: conductor,
            field: "alpha_v",
            rgb: false,
            bad: &[-0.5, 1.2],
            good: &[1e-4, 1.0],
        },
        FieldCase {
            kind: "diffuse",
            at: 4,
            make: diffuse,
            field: "albedo",
            rgb: true,
            bad: &[-0.01, 1.01, 5.0],
            good: &[0.0, 1.0],
        },
        FieldCase {
            kind: "medium",
            at: 1,
            make: medium,
            field: "thickness",
            rgb: false,
            bad: &[-1e-3, -1.0, 2e6],
            good: &[0.0, 1e-3, 10.0],
        },
        FieldCase {
            kind: "medium",
            at: 3,
            make: medium,
            field: "sigma_t",
            rgb: true,
            bad: &[-1e-3, -2.0, 2e6],
            good: &[0.0, 1e-3, 50.0],
        },
        FieldCase {
            kind: "medium",
            at: 1,
            make: medium,
            field: "albedo",
            rgb: true,
            bad: &[-0.01, 1.01],
            good: &[0.0, 1.0],
        },
        FieldCase {
            kind: "medium",
            at: 3,
            make: medium,
            field: "g",
            rgb: false,
            bad: &[-1.0, 1.0, 0.9995, -2.0, 3.0],
            good: &[-0.999, 0.0, 0.999],
        },
    ]
}

#[test]
fn invalid_values_per_field_name_layer_and_field() {
    for c in field_cases() {
        let base = (c.make)();
        assert_eq!(
            LayeredLayerKind::from_u32(base.layers[c.at].kind)
                .map(|k| format!("{k:?}").to_lowercase()),
            Some(c.kind.to_owned())
        );
        assert_valid(&base, c.kind);
        let channels = if c.rgb { 3 } else { 1 };
        for &v in NONFINITE.iter().chain(c.bad) {
            for ch in 0..channels {
                let mut m = base;
                param_mut(&mut m.layers[c.at], c.field).value[ch] = v;
                let what = format!("{} layer {} field {}[{ch}] = {v}", c.kind, c.at, c.field);
                assert_rejected(&m, S::InvalidValue, c.at as i32, c.field, &what);
            }
        }
        for &v in c.good {
            let mut m = base;
            param_mut(&mut m.layers[c.at], c.field).value = [v; 3];
            let what = format!("{} layer {} field {} = {v}", c.kind, c.at, c.field);
            assert_valid(&m, &what);
            assert_calls_ok(&m, None, &what);
        }
        // A scalar reads only value[0]: garbage in the other channels is ignored.
        if !c.rgb {
            let mut m = base;
            let p = param_mut(&mut m.layers[c.at], c.field);
            p.value[1] = f32::NAN;
            p.value[2] = -1e30;
            assert_valid(
                &m,
                &format!("{} {}: scalar reads value[0] only", c.kind, c.field),
            );
        }
        // Negative texture ids are invalid (even with a callback), -1 (ABI 1's "no texture")
        // included.
        let tex = Tex::new();
        for id in [-1, -2, -100, i32::MIN] {
            let mut m = base;
            tex.attach(&mut m);
            param_mut(&mut m.layers[c.at], c.field).texture = id;
            let what = format!("{} {} texture {id}", c.kind, c.field);
            assert_rejected(&m, S::InvalidValue, c.at as i32, c.field, &what);
        }
        // A texture id without a callback.
        let mut m = base;
        param_mut(&mut m.layers[c.at], c.field).texture = 11;
        assert_rejected(
            &m,
            S::TextureMissing,
            c.at as i32,
            c.field,
            &format!("{} {} without callback", c.kind, c.field),
        );
        assert_eq!(tex.calls(), 0, "validation called the texture");
    }
}

#[test]
fn fields_a_kind_does_not_read_are_ignored() {
    let nan = LayeredParam::constant(f32::NAN);
    let mut m = five(gold());
    // Null interface with every field NaN, inserted between medium and conductor.
    m.layers[4] = LayeredLayer {
        ior: nan,
        eta: nan,
        k: nan,
        alpha_u: nan,
        alpha_v: nan,
        albedo: nan,
        thickness: nan,
        sigma_t: nan,
        g: nan,
        ..LayeredLayer::null()
    };
    m.layers[5] = gold();
    m.num_layers = 6;
    // Dielectric: conductor/medium/diffuse fields ignored.
    let l = &mut m.layers[0];
    (l.eta, l.k, l.albedo, l.thickness, l.sigma_t, l.g) = (nan, nan, nan, nan, nan, nan);
    // Medium: interface fields ignored.
    let l = &mut m.layers[1];
    (l.ior, l.eta, l.k, l.alpha_u, l.alpha_v) = (nan, nan, nan, nan, nan);
    l.normal_map = 12; // a medium has no normal map, and there is no callback
                       // Conductor: ior, albedo and medium fields ignored.
    let l = &mut m.layers[5];
    (l.ior, l.albedo, l.thickness, l.sigma_t, l.g) = (nan, nan, nan, nan, nan);
    assert_valid(&m, "unread fields");
    assert_calls_ok(&m, None, "unread fields");
}

/// alpha = 0 is an exactly smooth interface: valid, and its samples carry the delta flag
/// with pdf 0. (Earlier versions refused it with `LAYERED_STATUS_UNSUPPORTED`; reserved flags
/// still are.)
#[test]
fn alpha_zero_is_a_smooth_interface() {
    // One zero alpha of an anisotropic pair, or both, in any layer: valid.
    for (at, flds) in [
        (0usize, &["alpha_u"][..]),
        (2, &["alpha_v"][..]),
        (4, &["alpha_u", "alpha_v"][..]),
        (0, &["alpha_u", "alpha_v"][..]),
    ] {
        for zero in [0.0f32, -0.0] {
            let mut m = five(gold());
            for f in flds {
                param_mut(&mut m.layers[at], f).value[0] = zero;
            }
            let what = format!("layer {at} {flds:?} = {zero}");
            assert_valid(&m, &what);
            assert_calls_ok(&m, None, &what);
        }
    }
    // A smooth dielectric alone: every sample is the mirror or the refracted direction, on a
    // delta lobe, with pdf 0.
    let glass = material(&[LayeredLayer::dielectric(1.5, 0.0)]);
    assert_valid(&glass, "smooth glass");
    let len = WI.iter().map(|x| x * x).sum::<f32>().sqrt();
    let (mut reflected, mut refracted) = (0, 0);
    for seed in 0..64 {
        let (s, out) = sample(&glass, None, WI, seed);
        assert_eq!(s, S::Ok);
        assert_ne!(out.flags & LAYERED_SAMPLE_DELTA, 0, "{out:?}");
        assert_eq!(out.pdf, 0.0, "delta samples have pdf 0: {out:?}");
        assert_finite_nonneg(&out.weight, "smooth glass");
        let expect = if out.flags & LAYERED_SAMPLE_REFLECTION != 0 {
            reflected += 1;
            [-WI[0] / len, -WI[1] / len, WI[2] / len]
        } else {
            assert_ne!(out.flags & LAYERED_SAMPLE_TRANSMISSION, 0, "{out:?}");
            refracted += 1;
            // Snell: the tangential component shrinks by 1/1.5 and points away from wi's.
            let (x, y) = (-WI[0] / len / 1.5, -WI[1] / len / 1.5);
            [x, y, -(1.0 - x * x - y * y).sqrt()]
        };
        for (w, e) in out.wo.iter().zip(expect) {
            assert!((w - e).abs() < 1e-5, "{out:?} vs {expect:?}");
        }
    }
    assert!(
        reflected > 0 && refracted > reflected,
        "{reflected} {refracted}"
    );
}

/// Known bug (see the report of the FFI tests): the pass-through check of `stack::resolve_into`
/// treats a smooth conductor (eta_above == eta_below, smooth) as index-matched glass, so a
/// perfect mirror validates but every hot call returns `LAYERED_STATUS_UNSUPPORTED`.
#[test]
fn smooth_conductor_alone_is_a_mirror() {
    let mirror = material(&[LayeredLayer::conductor(
        [0.143, 0.374, 1.442],
        [3.983, 2.385, 1.603],
        0.0,
    )]);
    assert_valid(&mirror, "smooth conductor");
    let len = WI.iter().map(|x| x * x).sum::<f32>().sqrt();
    for seed in 0..16 {
        let (s, out) = sample(&mirror, None, WI, seed);
        assert_eq!(s, S::Ok);
        assert_eq!(
            out.flags,
            LAYERED_SAMPLE_REFLECTION | LAYERED_SAMPLE_DELTA,
            "{out:?}"
        );
        assert_eq!(out.pdf, 0.0);
        let expect = [-WI[0] / len, -WI[1] / len, WI[2] / len];
        for (w, e) in out.wo.iter().zip(expect) {
            assert!((w - e).abs() < 1e-5, "{out:?}");
        }
        for w in out.weight {
            assert!(w > 0.0 && w <= 1.0, "{out:?}");
        }
    }
}

#[test]
fn first_problem_wins() {
    let mut m = five(gold());
    m.layers[2].ior.value[0] = f32::NAN;
    m.layers[3].g.value[0] = 5.0;
    m.layers[4].kind = 77;
    assert_rejected(&m, S::InvalidValue, 2, "ior", "two bad layers");
    m.layers[1].kind = 77;
    assert_rejected(&m, S::InvalidKind, 1, "kind", "bad kind above");
}

#[test]
fn layout_errors() {
    // A medium at the bottom of the stack.
    let m = material(&[LayeredLayer::dielectric(1.5, 0.1), medium()]);
    assert_rejected(&m, S::InvalidLayout, 1, "kind", "medium at the bottom");
    let m = material(&[
        LayeredLayer::dielectric(1.5, 0.1),
        medium(),
        LayeredLayer::null(),
        medium_b(),
    ]);
    assert_rejected(&m, S::InvalidLayout, 3, "kind", "media at the bottom");
    let m = material(&[medium()]);
    assert_rejected(&m, S::InvalidLayout, 0, "kind", "medium alone");
    // A stack of null interfaces does not scatter.
    let m = material(&[LayeredLayer::null(), LayeredLayer::null()]);
    assert_rejected(&m, S::InvalidLayout, -1, "layers", "only null interfaces");
    // Below the opaque base nothing is reached, so a medium there is not "at the bottom".
    let m = material(&[
        LayeredLayer::dielectric(1.5, 0.1),
        LayeredLayer::diffuse([0.5; 3]),
        medium(),
    ]);
    assert_valid(&m, "medium below the base");
    assert_calls_ok(&m, None, "medium below the base");
    // A medium right above an opaque base is fine.
    let m = material(&[LayeredLayer::dielectric(1.5, 0.1), medium(), gold()]);
    assert_valid(&m, "medium above the base");
    assert_calls_ok(&m, None, "medium above the base");
}

// ---------------------------------------------------------------------------------------------
// Textures

/// A parameter written as a C constant, `(LayeredParam){{r, g, b}}` (texture 0), is that
/// constant even when a texture callback is set: the callback is never asked, and the result is
/// the one of the same material without a callback.
#[test]
fn zero_initialised_param_is_the_constant() {
    let zeroed = |v: [f32; 3]| {
        // SAFETY: LayeredParam is plain old data; all-zero is a valid value.
        let mut p: LayeredParam = unsafe { std::mem::zeroed() };
        p.value = v;
        p
    };
    assert_eq!(zeroed([0.1; 3]).texture, LAYERED_NO_TEXTURE);
    let mut plain = five(LayeredLayer::diffuse([0.5; 3]));
    plain.layers[4].albedo = zeroed([0.8, 0.5, 0.2]);
    plain.layers[1].sigma_t = zeroed([1.0, 2.0, 3.0]);
    plain.layers[0].normal_map = 0;
    let tex = Tex::new();
    let mut with_callback = plain;
    tex.attach(&mut with_callback);
    assert_valid(&with_callback, "zero-initialised params with a callback");
    assert_eq!(
        fingerprint(&with_callback, None, 0..16),
        fingerprint(&plain, None, 0..16)
    );
    assert_eq!(tex.calls(), 0, "a zero texture id reached the callback");
    // A non-zero id is a texture: the callback is asked (11 is procedural, see `texel`).
    with_callback.layers[4].albedo.texture = 11;
    assert_calls_ok(&with_callback, None, "texture 11");
    assert!(tex.calls() > 0);
}

#[test]
fn normal_map_without_callback_or_negative() {
    for at in [0usize, 2, 4] {
        let mut m = five(gold());
        m.layers[at].normal_map = 3;
        assert_rejected(
            &m,
            S::TextureMissing,
            at as i32,
            "normal_map",
            &format!("normal map at {at}"),
        );
        let tex = Tex::new();
        tex.attach(&mut m);
        m.layers[at].normal_map = -5;
        assert_rejected(
            &m,
            S::InvalidValue,
            at as i32,
            "normal_map",
            &format!("normal map -5 at {at}"),
        );
    }
}

#[test]
fn texture_non_finite_values() {
    let tex = Tex::new();
    // Each textured field, with NaN, +inf, -inf, NaN in a used channel.
    let cases: Vec<(usize, &str, bool)> = vec![
        (0, "ior", false),
        (0, "alpha_u", false),
        (2, "alpha_v", false),
        (1, "thickness", false),
        (1, "sigma_t", true),
        (3, "albedo", true),
        (3, "g", false),
        (4, "eta", true),
        (4, "k", true),
        (4, "alpha_u", false),
    ];
    for (at, fld, rgb) in cases {
        let ids: &[i32] = if rgb { &[21, 1, 2, 3] } else { &[21, 1, 2] };
        for &id in ids {
            let mut m = five(gold());
            tex.attach(&mut m);
            *param_mut(&mut m.layers[at], fld) = textured(id);
            let what = format!("layer {at} {fld} texture {id}");
            assert_valid(&m, &what);
            assert_calls_fail(&m, None, WI, WO, S::TextureValue, &what);
        }
        // NaN in a channel the parameter does not read is harmless.
        let mut m = five(gold());
        tex.attach(&mut m);
        *param_mut(&mut m.layers[at], fld) = textured(if rgb { 4 } else { 3 });
        assert_calls_ok(
            &m,
            None,
            &format!("layer {at} {fld}: NaN in an unread channel"),
        );
    }
    // Diffuse albedo and normal maps.
    for id in [21, 1, 2] {
        let mut m = five(LayeredLayer::diffuse([0.5; 3]));
        tex.attach(&mut m);
        m.layers[4].albedo = textured(id);
        assert_calls_fail(
            &m,
            None,
            WI,
            WO,
            S::TextureValue,
            &format!("diffuse albedo texture {id}"),
        );
        let mut m = five(gold());
        tex.attach(&mut m);
        m.layers[2].normal_map = id;
        assert_valid(&m, "normal map");
        assert_calls_fail(
            &m,
            None,
            WI,
            WO,
            S::TextureValue,
            &format!("normal map texture {id}"),
        );
    }
    // A zero normal means "unperturbed"; a tilted one works.
    for id in [9, 20] {
        let mut m = five(gold());
        tex.attach(&mut m);
        m.layers[0].normal_map = id;
        m.layers[4].normal_map = id;
        assert_calls_ok(&m, None, &format!("normal map {id}"));
    }
}

/// eval/sample/pdf bits of a material over many seeds.
fn fingerprint(
    m: &LayeredMaterial,
    p: Option<&LayeredShadingPoint>,
    seeds: std::ops::Range<u64>,
) -> Vec<Vec<u32>> {
    seeds
        .map(|seed| {
            let (s1, f) = eval(m, p, WI, WO, seed);
            let (s2, f4, _) = eval_ex(m, p, WI, WO, seed, 4);
            let (s3, smp) = sample(m, p, WI, seed);
            let (s4, pd) = pdf(m, p, WI, smp.wo, seed);
            assert_eq!([s1, s2, s3], [S::Ok; 3]);
            let mut v = bits(&f);
            v.extend(bits(&f4));
            v.extend(sample_bits(&smp));
            if smp.flags != 0 {
                assert_eq!(s4, S::Ok);
                v.push(pd.to_bits());
            }
            v
        })
        .collect()
}

type ClampCase = (fn() -> LayeredMaterial, usize, &'static str, i32, f32);

#[test]
fn out_of_range_texture_values_are_clamped() {
    let tex = Tex::new();
    // (material, layer index, field, texture id, the constant it must behave as)
    let cases: Vec<ClampCase> = vec![
        (
            || five(LayeredLayer::diffuse([0.5; 3])),
            4,
            "albedo",
            5,
            1.0,
        ),
        (
            || five(LayeredLayer::diffuse([0.5; 3])),
            4,
            "albedo",
            6,
            0.0,
        ),
        (|| five(gold()), 1, "albedo", 5, 1.0),
        (|| five(gold()), 3, "albedo", 6, 0.0),
        (|| five(gold()), 3, "g", 5, 0.999),
        (|| five(gold()), 1, "g", 6, -0.999),
        (|| five(gold()), 1, "sigma_t", 6, 0.0),
        (|| five(gold()), 1, "thickness", 6, 0.0),
        (|| five(gold()), 0, "ior", 7, 100.0),
        (|| five(gold()), 2, "alpha_u", 5, 1.0),
        (|| five(gold()), 4, "alpha_v", 7, 1.0),
        (|| five(gold()), 4, "k", 6, 0.0),
        (|| five(gold()), 4, "eta", 7, 100.0),
        // alpha 0 from a texture is clamped to the smallest roughness, not refused.
        (
            || five(gold()),
            0,
            "alpha_u",
            8,
            layered::validate::MIN_ALPHA,
        ),
        (
            || five(gold()),
            4,
            "alpha_v",
            6,
            layered::validate::MIN_ALPHA,
        ),
    ];
    for (make, at, fld, id, constant) in cases {
        let what = format!("layer {at} {fld} texture {id} as {constant}");
        let mut tm = make();
        tex.attach(&mut tm);
        *param_mut(&mut tm.layers[at], fld) = textured(id);
        let mut cm = make();
        param_mut(&mut cm.layers[at], fld).value = [constant; 3];
        assert_valid(&cm, &what);
        let a = fingerprint(&tm, None, 0..48);
        let b = fingerprint(&cm, None, 0..48);
        assert_eq!(a, b, "{what}");
    }
}

#[test]
fn texture_query_and_call_counts() {
    let tex = Tex::new();
    let mut m = five(LayeredLayer::diffuse([0.5; 3]));
    tex.attach(&mut m);
    m.layers[0].ior = textured(10); // scalar in [0.1, 0.9]: an IOR below the exterior's
    m.layers[0].alpha_v = textured(11);
    m.layers[1].sigma_t = textured(12);
    m.layers[1].g = textured(13);
    m.layers[2].normal_map = 20;
    m.layers[3].albedo = textured(14);
    m.layers[4].albedo = textured(15);
    let textured_params = 7;
    let p = LayeredShadingPoint {
        uv: [0.25, 0.75],
        position: [1.0, -2.0, 3.5],
        normal: [0.0, 0.6, 0.8],
        tangent: [1.0, 0.0, 0.0],
        primitive_id: 4242,
    };
    assert_valid(&m, "textured");
    assert_eq!(tex.calls(), 0);

    for samples in [1u32, 3, 64] {
        tex.reset();
        let (s, f, st) = eval_ex(&m, Some(&p), WI, WO, 5, samples);
        assert_eq!(s, S::Ok);
        assert_finite_nonneg(&f, "textured eval");
        assert_eq!(st.paths, samples);
        assert_eq!(
            tex.calls(),
            textured_params,
            "eval_ex with {samples} samples"
        );
    }
    tex.reset();
    assert_eq!(eval(&m, Some(&p), WI, WO, 5).0, S::Ok);
    assert_eq!(tex.calls(), textured_params, "eval");
    tex.reset();
    assert_eq!(sample(&m, Some(&p), WI, 5).0, S::Ok);
    assert_eq!(tex.calls(), textured_params, "sample (its pdf included)");
    tex.reset();
    assert_eq!(pdf(&m, Some(&p), WI, WO, 5).0, S::Ok);
    assert_eq!(tex.calls(), textured_params, "pdf");

    // The query forwards the shading point, the texture id and the layer index.
    let mut seen: Vec<(i32, u32)> = tex
        .queries
        .lock()
        .unwrap()
        .iter()
        .map(|q| {
            assert_eq!(q.uv, p.uv);
            assert_eq!(q.position, p.position);
            assert_eq!(q.normal, p.normal);
            assert_eq!(q.tangent, p.tangent);
            assert_eq!(q.primitive_id, p.primitive_id);
            (q.texture, q.layer)
        })
        .collect();
    seen.sort();
    assert_eq!(
        seen,
        vec![
            (10, 0),
            (11, 0),
            (12, 1),
            (13, 1),
            (14, 3),
            (15, 4),
            (20, 2)
        ]
    );

    // A NULL point reads as all zero.
    tex.reset();
    assert_eq!(eval(&m, None, WI, WO, 5).0, S::Ok);
    for q in tex.queries.lock().unwrap().iter() {
        assert_eq!((q.uv, q.position, q.primitive_id), ([0.0; 2], [0.0; 3], 0));
    }

    // Texture values depend on the point, and so do the results.
    let q = LayeredShadingPoint {
        uv: [0.9, 0.1],
        ..p
    };
    let a = fingerprint(&m, Some(&p), 0..16);
    let b = fingerprint(&m, Some(&q), 0..16);
    assert_ne!(a, b, "the shading point does not reach the texture");
}

// ---------------------------------------------------------------------------------------------
// Directions and arguments

#[test]
fn invalid_directions() {
    let m = five(gold());
    let bad = [
        [f32::NAN, 0.0, 1.0],
        [0.0, f32::NAN, 1.0],
        [0.0, 0.0, f32::NAN],
        [f32::INFINITY, 0.0, 1.0],
        [0.0, f32::NEG_INFINITY, 1.0],
        [0.0, 0.0, f32::INFINITY],
        [0.0, 0.0, 0.0],
        [-0.0, 0.0, -0.0],
    ];
    for d in bad {
        let (s, f) = eval(&m, None, d, WO, 1);
        assert_eq!(
            (s, bits(&f)),
            (S::InvalidDirection, bits(&[SENTINEL; 3])),
            "eval wi {d:?}"
        );
        let (s, f) = eval(&m, None, WI, d, 1);
        assert_eq!(
            (s, bits(&f)),
            (S::InvalidDirection, bits(&[SENTINEL; 3])),
            "eval wo {d:?}"
        );
        let (s, f, st) = eval_ex(&m, None, WI, d, 1, 4);
        assert_eq!(
            (s, bits(&f), st),
            (S::InvalidDirection, bits(&[SENTINEL; 3]), sentinel_stats()),
            "eval_ex wo {d:?}"
        );
        let (s, out) = sample(&m, None, d, 1);
        assert_eq!(
            (s, out),
            (S::InvalidDirection, sentinel_sample()),
            "sample wi {d:?}"
        );
        let (s, out) = pdf(&m, None, d, WO, 1);
        assert_eq!(
            (s, out.to_bits()),
            (S::InvalidDirection, SENTINEL.to_bits()),
            "pdf wi {d:?}"
        );
        let (s, out) = pdf(&m, None, WI, d, 1);
        assert_eq!(
            (s, out.to_bits()),
            (S::InvalidDirection, SENTINEL.to_bits()),
            "pdf wo {d:?}"
        );
    }
    // Directions need not be normalised.
    let scaled = |k: f32| WI.map(|x| x * k);
    for k in [1e-6f32, 0.5, 3.0, 1e6] {
        let (s, f) = eval(&m, None, scaled(k), WO, 9);
        assert_eq!(s, S::Ok, "scale {k}");
        assert_finite_nonneg(&f, "scaled wi");
    }
}

/// Known bug (see the report of the FFI tests): `api::direction` computes the length in f32,
/// which overflows for finite components above ~1.8e19, so such directions are refused.
#[test]
fn huge_finite_directions_are_valid() {
    let m = coated_diffuse();
    for k in [1e20f32, 1e30, f32::MAX] {
        let (s, f) = eval(&m, None, WI.map(|x| x * k), WO, 1);
        assert_eq!(s, S::Ok, "wi scaled by {k}");
        assert_finite_nonneg(&f, "huge wi");
        let (s, p) = pdf(&m, None, WI, WO.map(|x| x * k), 1);
        assert_eq!(s, S::Ok, "wo scaled by {k}");
        assert!(p.is_finite() && p > 0.0);
    }
}

#[test]
fn zero_samples_is_an_invalid_argument() {
    for m in [coated_diffuse(), five(gold()), material(&[gold()])] {
        let (s, f, st) = eval_ex(&m, None, WI, WO, 1, 0);
        assert_eq!(s, S::InvalidArgument);
        assert_eq!(bits(&f), bits(&[SENTINEL; 3]));
        assert_eq!(st, sentinel_stats());
    }
}

#[test]
fn valid_calls_are_finite_and_non_negative() {
    let tex = Tex::new();
    let mut textured_stack = five(LayeredLayer::diffuse([0.5; 3]));
    tex.attach(&mut textured_stack);
    textured_stack.layers[3].albedo = textured(14);
    let materials = [
        ("gold", material(&[gold()])),
        (
            "diffuse",
            material(&[LayeredLayer::diffuse([0.9, 0.5, 0.1])]),
        ),
        (
            "rough glass",
            material(&[LayeredLayer::dielectric(1.5, 0.3)]),
        ),
        ("coated diffuse", coated_diffuse()),
        (
            "coated gold",
            material(&[LayeredLayer::dielectric(1.5, 0.05), medium(), gold()]),
        ),
        ("three interfaces", five(gold())),
        ("textured", textured_stack),
        (
            "glass slab",
            material(&[
                LayeredLayer::dielectric(1.5, 0.2),
                medium_b(),
                LayeredLayer::dielectric(1.0, 0.2),
            ]),
        ),
    ];
    let dirs = [
        [0.0, 0.0, 1.0],
        WI,
        WO,
        [0.9, 0.1, 0.05],
        [0.3, 0.3, -0.9],
        [1.0, 0.0, 0.0],
    ];
    for (name, m) in &materials {
        assert_valid(m, name);
        let mut any_positive = false;
        let mut sampled = 0;
        for (i, &wi) in dirs.iter().enumerate() {
            for (j, &wo) in dirs.iter().enumerate() {
                for seed in 0..8u64 {
                    let seed = seed + 100 * (i * dirs.len() + j) as u64;
                    let (s, f, st) = eval_ex(m, None, wi, wo, seed, 2);
                    assert_eq!(s, S::Ok, "{name}");
                    assert_finite_nonneg(&f, name);
                    assert_finite_nonneg(&st.std_error, name);
                    assert_eq!(st.paths, 2);
                    assert_eq!(st.cap_hits, 0, "{name}");
                    any_positive |= f.iter().any(|&x| x > 0.0);
                    let (s, p) = pdf(m, None, wi, wo, seed);
                    assert_eq!(s, S::Ok, "{name}");
                    assert!(p.is_finite() && p >= 0.0, "{name}: pdf {p}");
                }
            }
            for seed in 0..32u64 {
                let (s, out) = sample(m, None, wi, seed);
                assert_eq!(s, S::Ok, "{name}");
                assert_finite_nonneg(&out.weight, name);
                assert!(out.pdf.is_finite() && out.pdf >= 0.0, "{name}: {out:?}");
                assert_eq!(
                    out.flags
                        & !(LAYERED_SAMPLE_REFLECTION
                            | LAYERED_SAMPLE_TRANSMISSION
                            | LAYERED_SAMPLE_DELTA
                            | LAYERED_SAMPLE_CAP_HIT),
                    0,
                    "{name}: {out:?}"
                );
                let side = out.flags & (LAYERED_SAMPLE_REFLECTION | LAYERED_SAMPLE_TRANSMISSION);
                if side != 0 {
                    sampled += 1;
                    assert_ne!(
                        side,
                        LAYERED_SAMPLE_REFLECTION | LAYERED_SAMPLE_TRANSMISSION,
                        "{name}"
                    );
                    let len = out.wo.iter().map(|x| x * x).sum::<f32>().sqrt();
                    assert!((len - 1.0).abs() < 1e-4, "{name}: |wo| = {len}");
                    // Reflection: on the side of wi; transmission: the other side.
                    let same_side = (out.wo[2] > 0.0) == (wi[2] > 0.0);
                    assert_ne!(out.wo[2], 0.0, "{name}: {out:?}");
                    assert_eq!(
                        same_side,
                        side == LAYERED_SAMPLE_REFLECTION,
                        "{name}: wi {wi:?} {out:?}"
                    );
                    assert_eq!(out.flags & LAYERED_SAMPLE_DELTA, 0, "{name}: rough stack");
                    // The returned pdf is layered_pdf(wi, wo).
                    let (s, p) = pdf(m, None, wi, out.wo, seed);
                    assert_eq!(s, S::Ok);
                    let tol = 1e-4 * p.max(out.pdf);
                    assert!(
                        (p - out.pdf).abs() <= tol,
                        "{name}: sample pdf {} vs layered_pdf {p}",
                        out.pdf
                    );
                } else {
                    assert_eq!(out.weight, [0.0; 3], "{name}: weight of no sample");
                }
            }
        }
        assert!(any_positive, "{name}: eval is zero everywhere");
        assert!(sampled > 0, "{name}: never sampled");
    }
}

#[test]
fn back_side_of_opaque_stacks() {
    for (name, m) in [
        ("gold", material(&[gold()])),
        ("coated diffuse", coated_diffuse()),
        ("three interfaces", five(gold())),
    ] {
        let below = [0.2, 0.1, -0.9];
        for seed in 0..16u64 {
            for (wi, wo) in [(below, WO), (WI, below), (below, below)] {
                let (s, f, st) = eval_ex(&m, None, wi, wo, seed, 4);
                assert_eq!(s, S::Ok, "{name}");
                assert_eq!(bits(&f), bits(&[0.0; 3]), "{name}: f below an opaque stack");
                assert_eq!(st.paths, 4);
                let (s, p) = pdf(&m, None, wi, wo, seed);
                assert_eq!(
                    (s, p.to_bits()),
                    (S::Ok, 0.0f32.to_bits()),
                    "{name}: pdf below"
                );
            }
            let (s, out) = sample(&m, None, below, seed);
            assert_eq!(s, S::Ok, "{name}");
            assert_eq!(out.flags, 0, "{name}: sample from below");
            assert_eq!(out.weight, [0.0; 3], "{name}");
            // Grazing exactly at z = 0 is not a side either.
            let (s, out) = sample(&m, None, [1.0, 0.0, 0.0], seed);
            assert_eq!((s, out.flags), (S::Ok, 0), "{name}: grazing");
        }
    }
}

/// With `LAYERED_FLAG_TWO_SIDED` an opaque stack seen from below is the stack seen from above,
/// mirrored: bit for bit, since mirroring only flips signs.
#[test]
fn two_sided_opaque_stacks_mirror_bit_for_bit() {
    let mirror = |w: [f32; 3]| [w[0], w[1], -w[2]];
    for (name, mut m) in [
        ("gold", material(&[gold()])),
        ("coated diffuse", coated_diffuse()),
        ("three interfaces", five(gold())),
    ] {
        m.flags = LAYERED_FLAG_TWO_SIDED;
        assert_valid(&m, name);
        for seed in 0..32u64 {
            let (s1, top, _) = eval_ex(&m, None, WI, WO, seed, 2);
            let (s2, bottom, _) = eval_ex(&m, None, mirror(WI), mirror(WO), seed, 2);
            assert_eq!((s1, s2), (S::Ok, S::Ok));
            assert_eq!(bits(&top), bits(&bottom), "{name}: eval seed {seed}");
            // Across the surface: nothing.
            let (s, f, _) = eval_ex(&m, None, mirror(WI), WO, seed, 2);
            assert_eq!((s, bits(&f)), (S::Ok, bits(&[0.0; 3])), "{name}");
            let (_, p1) = pdf(&m, None, WI, WO, seed);
            let (_, p2) = pdf(&m, None, mirror(WI), mirror(WO), seed);
            assert_eq!(p1.to_bits(), p2.to_bits(), "{name}: pdf");
            let (_, a) = sample(&m, None, WI, seed);
            let (_, b) = sample(&m, None, mirror(WI), seed);
            assert_eq!(a.flags, b.flags, "{name}: sample flags");
            assert_eq!(bits(&a.weight), bits(&b.weight), "{name}: weight");
            assert_eq!(a.pdf.to_bits(), b.pdf.to_bits(), "{name}: sample pdf");
            if a.flags != 0 {
                assert_eq!(bits(&mirror(a.wo)), bits(&b.wo), "{name}: wo");
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// JSON entry points (status codes only; the loader has its own tests)

const VALID_JSON: &str = r#"{"layers": [
  {"interface": "dielectric", "ior": 1.5, "alpha": 0.1},
  {"interface": "diffuse", "albedo": [0.8, 0.6, 0.4]}
]}"#;

const LIBRARY_JSON: &str = r#"{"materials": {
  "plastic": {"layers": [{"interface": "dielectric", "ior": 1.5, "alpha": 0.1}, {"interface": "diffuse", "albedo": 0.5}]},
  "gold": {"layers": [{"interface": "conductor", "eta": [0.143, 0.374, 1.442], "k": [3.983, 2.385, 1.603], "alpha": 0.1}]}
}}"#;

fn sentinel_material() -> MaybeUninit<LayeredMaterial> {
    let mut m = MaybeUninit::<LayeredMaterial>::uninit();
    unsafe {
        m.as_mut_ptr()
            .cast::<u8>()
            .write_bytes(0xA5, size_of::<LayeredMaterial>())
    };
    m
}

fn assert_untouched(m: &MaybeUninit<LayeredMaterial>, what: &str) {
    // SAFETY: every byte was written by `sentinel_material` (or by the library).
    let bytes = unsafe {
        std::slice::from_raw_parts(m.as_ptr().cast::<u8>(), size_of::<LayeredMaterial>())
    };
    assert!(
        bytes.iter().all(|&b| b == 0xA5),
        "{what}: the output material was written"
    );
}

fn from_json(text: &[u8], name: Option<&CStr>) -> (S, MaybeUninit<LayeredMaterial>, LayeredError) {
    let mut out = sentinel_material();
    let mut e = sentinel_error();
    let s = unsafe {
        layered_material_from_json(
            text.as_ptr() as *const c_char,
            text.len(),
            name.map_or(null(), |n| n.as_ptr()),
            out.as_mut_ptr(),
            &mut e,
        )
    };
    (s, out, e)
}

#[test]
fn json_status_codes() {
    // Success writes a validated material.
    let (s, out, e) = from_json(VALID_JSON.as_bytes(), None);
    assert_eq!(s, S::Ok, "{}", message(&e));
    let m = unsafe { out.assume_init() };
    assert_eq!(m.num_layers, 2);
    assert_eq!(m.struct_size as usize, size_of::<LayeredMaterial>());
    assert_valid(&m, "from JSON");
    assert_calls_ok(&m, None, "from JSON");
    let (s, out, _) = from_json(LIBRARY_JSON.as_bytes(), Some(cstr(b"gold\0")));
    assert_eq!(s, S::Ok);
    assert_eq!(unsafe { out.assume_init() }.num_layers, 1);

    let cases: Vec<(&[u8], Option<&CStr>, S)> = vec![
        (b"", None, S::JsonSyntax),
        (b"{", None, S::JsonSyntax),
        (b"{\"layers\": [}", None, S::JsonSyntax),
        (b"\xff\xfe", None, S::JsonSyntax),
        (b"[1, 2]", None, S::JsonSchema),
        (b"{\"layers\": 5}", None, S::JsonSchema),
        (b"{\"layers\": [{\"interface\": \"dielectric\", \"ior\": 1.5, \"alpha\": 0.1}], \"bogus\": 1}", None, S::JsonSchema),
        (b"{\"layers\": [{\"interface\": \"diffuse\", \"albedo\": \"white\"}]}", None, S::JsonSchema),
        (LIBRARY_JSON.as_bytes(), None, S::JsonSchema),
        (LIBRARY_JSON.as_bytes(), Some(cstr(b"silver\0")), S::JsonUnknownMaterial),
        (LIBRARY_JSON.as_bytes(), Some(cstr(b"\0")), S::JsonUnknownMaterial),
        (LIBRARY_JSON.as_bytes(), Some(cstr(b"\xff\xfe\0")), S::InvalidArgument),
        (b"{\"layers\": [{\"interface\": \"diffuse\", \"albedo\": 2}]}", None, S::InvalidValue),
    ];
    for (text, name, status) in cases {
        let what = format!("{:?} name {name:?}", String::from_utf8_lossy(text));
        let (s, out, e) = from_json(text, name);
        assert_eq!(
            s,
            status,
            "{what}: {}",
            if same_error(&e, &sentinel_error()) {
                String::new()
            } else {
                message(&e)
            }
        );
        assert_untouched(&out, &what);
        if status == S::InvalidArgument {
            assert!(same_error(&e, &sentinel_error()), "{what}: error written");
        } else {
            assert_eq!(e.status, status as u32, "{what}");
            assert!(!message(&e).is_empty(), "{what}");
        }
        // Without an error struct: the same status.
        let mut out = sentinel_material();
        let n = name.map_or(null(), |n| n.as_ptr());
        let s = unsafe {
            layered_material_from_json(
                text.as_ptr() as *const c_char,
                text.len(),
                n,
                out.as_mut_ptr(),
                null_mut(),
            )
        };
        assert_eq!(s, status, "{what} (NULL error)");
        assert_untouched(&out, &what);
    }
}

#[test]
fn json_material_names_buffer() {
    let lib = LIBRARY_JSON.as_bytes();
    let lp = lib.as_ptr() as *const c_char;
    let needed = "gold\0plastic\0".len();
    for cap in [0usize, 1, 4, needed - 1] {
        let mut buf = [0x5A as c_char; 32];
        let mut count = 0xDEAD_u32;
        let mut e = sentinel_error();
        let s = unsafe {
            layered_json_material_names(lp, lib.len(), buf.as_mut_ptr(), cap, &mut count, &mut e)
        };
        assert_eq!(s, S::BufferTooSmall, "cap {cap}");
        assert_eq!(buf, [0x5A as c_char; 32], "cap {cap}: buffer written");
        assert_eq!(count, 0xDEAD, "cap {cap}: count written");
        assert_eq!(
            field(&e).as_deref(),
            Some("cap"),
            "cap {cap}: {}",
            message(&e)
        );
        assert!(
            message(&e).contains(&format!("need {needed} bytes")),
            "{}",
            message(&e)
        );
    }
    let mut buf = [0x5A as c_char; 32];
    let mut count = 0u32;
    let s = unsafe {
        layered_json_material_names(
            lp,
            lib.len(),
            buf.as_mut_ptr(),
            needed,
            &mut count,
            null_mut(),
        )
    };
    assert_eq!(s, S::Ok);
    assert_eq!(count, 2);
    let bytes: Vec<u8> = buf.iter().map(|&c| c as u8).collect();
    assert_eq!(&bytes[..needed], b"gold\0plastic\0");
    assert!(
        bytes[needed..].iter().all(|&b| b == 0x5A),
        "wrote past the names"
    );
    // Errors of the document itself.
    for (text, status) in [
        (&b"{"[..], S::JsonSyntax),
        (b"{\"layers\": []}", S::JsonSchema),
        (b"{\"materials\": 3}", S::JsonSchema),
    ] {
        let mut buf = [0x5A as c_char; 32];
        let mut count = 0xDEAD_u32;
        let mut e = sentinel_error();
        let s = unsafe {
            layered_json_material_names(
                text.as_ptr() as *const c_char,
                text.len(),
                buf.as_mut_ptr(),
                32,
                &mut count,
                &mut e,
            )
        };
        assert_eq!(s, status, "{:?}", String::from_utf8_lossy(text));
        assert_eq!(e.status, status as u32);
        assert_eq!((buf, count), ([0x5A as c_char; 32], 0xDEAD));
    }
}

/// `layered_json_textures` as a C host calls it: NULL arguments, a short buffer, bad JSON and
/// a bad list each fail with their named status and write nothing else; a good list comes back
/// in file order.
#[test]
fn json_textures_buffer() {
    let lib = br#"{"textures": ["wood.png", "maps/n.png"],
  "materials": {"m": {"layers": [{"interface": "diffuse", "albedo": {"texture": 1}}]}}}"#;
    let needed = "wood.png\0maps/n.png\0".len();
    let call = |text: &[u8], buf: *mut c_char, cap: usize, count: *mut u32, e| unsafe {
        layered_json_textures(
            text.as_ptr() as *const c_char,
            text.len(),
            buf,
            cap,
            count,
            e,
        )
    };
    // NULL arguments.
    let mut buf = [0x5A as c_char; 32];
    let mut count = 0xDEAD_u32;
    let mut e = sentinel_error();
    let bp = buf.as_mut_ptr();
    let st = unsafe { layered_json_textures(null(), lib.len(), bp, 32, &mut count, &mut e) };
    assert_eq!(st, S::NullPointer);
    assert_eq!(
        call(lib, null_mut(), 32, &mut count, &mut e),
        S::NullPointer
    );
    assert_eq!(call(lib, bp, 32, null_mut(), &mut e), S::NullPointer);
    assert_eq!((buf, count), ([0x5A as c_char; 32], 0xDEAD));
    assert!(same_error(&e, &sentinel_error()));
    // A short buffer: nothing written but the error, which names `cap` and the size needed.
    for cap in [0usize, 1, 8, needed - 1] {
        let mut buf = [0x5A as c_char; 32];
        let mut count = 0xDEAD_u32;
        let mut e = sentinel_error();
        let st = call(lib, buf.as_mut_ptr(), cap, &mut count, &mut e);
        assert_eq!(st, S::BufferTooSmall, "cap {cap}");
        assert_eq!((buf, count), ([0x5A as c_char; 32], 0xDEAD), "cap {cap}");
        assert_eq!(e.status, S::BufferTooSmall as u32);
        assert_eq!((e.layer, field(&e).as_deref()), (-1, Some("cap")));
        let msg = message(&e);
        assert!(msg.contains(&format!("need {needed} bytes")), "{msg}");
        let mut count = 0xDEAD_u32;
        let st = call(lib, buf.as_mut_ptr(), cap, &mut count, null_mut());
        assert_eq!(
            (st, count),
            (S::BufferTooSmall, 0xDEAD),
            "cap {cap}, NULL error"
        );
    }
    // The list, in file order, and nothing past it.
    let mut buf = [0x5A as c_char; 32];
    let mut count = 0u32;
    assert_eq!(
        call(lib, buf.as_mut_ptr(), needed, &mut count, null_mut()),
        S::Ok
    );
    assert_eq!(count, 2);
    let bytes: Vec<u8> = buf.iter().map(|&c| c as u8).collect();
    assert_eq!(&bytes[..needed], b"wood.png\0maps/n.png\0");
    assert!(
        bytes[needed..].iter().all(|&b| b == 0x5A),
        "wrote past the list"
    );
    // No "textures": an empty list (count 0, buffer untouched).
    let mut e = sentinel_error();
    let st = call(
        LIBRARY_JSON.as_bytes(),
        buf.as_mut_ptr(),
        0,
        &mut count,
        &mut e,
    );
    assert_eq!((st, count), (S::Ok, 0));
    assert!(
        same_error(&e, &sentinel_error()),
        "error written on success"
    );
    // Bad documents and bad lists: the JSON status, with line, column and field.
    for (text, status, fld, line) in [
        (&b"{"[..], S::JsonSyntax, None, 1),
        (b"{\"layers\": []}", S::JsonSchema, None, 1),
        (
            b"{\"textures\": \"a.png\"}",
            S::JsonSchema,
            Some("textures"),
            1,
        ),
        (
            b"{\"materials\": {},\n\"textures\": [\"a\", null]}",
            S::JsonSchema,
            Some("textures"),
            2,
        ),
        (
            b"{\"textures\": [\"a\\u0000b\"]}",
            S::JsonSchema,
            Some("textures"),
            1,
        ),
    ] {
        let what = String::from_utf8_lossy(text);
        let mut buf = [0x5A as c_char; 32];
        let mut count = 0xDEAD_u32;
        let mut e = sentinel_error();
        let st = call(text, buf.as_mut_ptr(), 32, &mut count, &mut e);
        assert_eq!(st, status, "{what}");
        assert_eq!(e.status, status as u32, "{what}");
        assert_eq!(field(&e).as_deref(), fld, "{what}: {}", message(&e));
        assert_eq!(e.line, line, "{what}: {}", message(&e));
        assert!(e.column > 0, "{what}: {}", message(&e));
        assert_eq!((buf, count), ([0x5A as c_char; 32], 0xDEAD), "{what}");
    }
}

// ---------------------------------------------------------------------------------------------
// Every status code

#[test]
fn every_status_code_is_reachable() {
    let mut seen = BTreeSet::new();
    let mut note = |s: S| {
        seen.insert(s as u32);
    };
    let ok = coated_diffuse();
    note(validate(&ok).0);
    note(unsafe { layered_validate(null(), null_mut()) });
    let mut m = ok;
    m.struct_size += 1;
    note(validate(&m).0);
    let mut m = ok;
    m.num_layers = 0;
    note(validate(&m).0);
    m.num_layers = 65;
    note(validate(&m).0);
    let mut m = ok;
    m.layers[0].kind = 5;
    note(validate(&m).0);
    let mut m = ok;
    m.layers[0].ior.value[0] = f32::NAN;
    note(validate(&m).0);
    note(validate(&material(&[LayeredLayer::dielectric(1.5, 0.1), medium()])).0);
    let mut m = ok;
    m.estimator = 4;
    note(validate(&m).0);
    let mut m = ok;
    m.flags = 0x8000_0000;
    note(validate(&m).0);
    note(eval(&ok, None, [0.0; 3], WO, 0).0);
    let mut m = ok;
    m.layers[1].albedo.texture = 21;
    note(validate(&m).0);
    let tex = Tex::new();
    tex.attach(&mut m);
    note(eval(&m, None, WI, WO, 0).0);
    note(from_json(b"{", None).0);
    note(from_json(b"[]", None).0);
    note(from_json(LIBRARY_JSON.as_bytes(), Some(cstr(b"nope\0"))).0);
    let mut buf = [0 as c_char; 2];
    let mut count = 0;
    note(unsafe {
        layered_json_material_names(
            LIBRARY_JSON.as_ptr() as *const c_char,
            LIBRARY_JSON.len(),
            buf.as_mut_ptr(),
            2,
            &mut count,
            null_mut(),
        )
    });
    note(eval_ex(&ok, None, WI, WO, 0, 0).0);
    let bsdf = layered_bsdf_new();
    let mut f = [0.0f32; 3];
    note(unsafe { layered_bsdf_eval(bsdf, WI.as_ptr(), WO.as_ptr(), 0, f.as_mut_ptr()) });
    unsafe { layered_bsdf_free(bsdf) };
    let all: BTreeSet<u32> = (0..=LAST).filter(|&c| c != S::Internal as u32).collect();
    assert_eq!(seen, all, "codes provoked");
}

// ---------------------------------------------------------------------------------------------
// Determinism

/// Three interfaces, two media, textures everywhere (pure functions of the query).
fn textured_three_interfaces(tex: &Tex) -> LayeredMaterial {
    let mut m = material(&[
        LayeredLayer::dielectric(1.5, 0.15),
        LayeredLayer::medium(0.4, [1.0, 2.0, 3.0], [0.9, 0.8, 0.7], 0.4),
        LayeredLayer::dielectric(1.33, 0.3),
        LayeredLayer::medium(0.8, [0.5, 0.7, 0.9], [0.95, 0.9, 0.85], -0.3),
        LayeredLayer::diffuse([0.7; 3]),
    ]);
    tex.attach(&mut m);
    m.layers[0].alpha_u = textured(10);
    m.layers[1].albedo = textured(11);
    m.layers[3].sigma_t = textured(12);
    m.layers[4].albedo = textured(13);
    m.layers[2].normal_map = 20;
    m
}

fn point_of(seed: u64) -> LayeredShadingPoint {
    let x = (seed % 97) as f32 / 97.0;
    LayeredShadingPoint {
        uv: [x, 1.0 - x * x],
        position: [x * 3.0, -x, 0.5],
        normal: [0.0, 0.0, 1.0],
        tangent: [1.0, 0.0, 0.0],
        primitive_id: seed as u32,
    }
}

fn wi_of(seed: u64) -> [f32; 3] {
    let t = (seed % 13) as f32 * 0.1;
    [t.cos() * 0.5, t.sin() * 0.5, 0.7]
}

/// eval (1 and 4 paths), sample and pdf at a seed, as bits.
fn run_seed(m: &LayeredMaterial, seed: u64) -> Vec<u32> {
    let p = point_of(seed);
    let wi = wi_of(seed);
    let (s1, f) = eval(m, Some(&p), wi, WO, seed);
    let (s2, f4, st) = eval_ex(m, Some(&p), wi, WO, seed, 4);
    let (s3, smp) = sample(m, Some(&p), wi, seed);
    let (s4, pd) = pdf(m, Some(&p), wi, WO, seed);
    assert_eq!([s1, s2, s3, s4], [S::Ok; 4], "seed {seed}");
    let mut v = bits(&f);
    v.extend(bits(&f4));
    v.extend(bits(&st.std_error));
    v.push(st.vertices as u32);
    v.extend(sample_bits(&smp));
    v.push(pd.to_bits());
    v
}

#[test]
fn deterministic_per_seed() {
    let tex = Tex::new();
    let m = textured_three_interfaces(&tex);
    assert_valid(&m, "textured three interfaces");
    let first: Vec<Vec<u32>> = (0..64).map(|s| run_seed(&m, s)).collect();
    let again: Vec<Vec<u32>> = (0..64).rev().map(|s| run_seed(&m, s)).rev().collect();
    assert_eq!(first, again, "repeated calls differ");

    // Different seeds give different paths (fixed point and directions).
    let p = point_of(1);
    let evals: BTreeSet<Vec<u32>> = (0..64u64)
        .map(|s| bits(&eval_ex(&m, Some(&p), WI, WO, s, 4).1))
        .collect();
    assert!(
        evals.len() > 48,
        "only {} distinct eval results over 64 seeds",
        evals.len()
    );
    // Samples: absorbed walks all read "no sample", every real sample differs.
    let taken: Vec<Vec<u32>> = (0..256u64)
        .map(|s| sample(&m, Some(&p), WI, s).1)
        .filter(|s| s.flags != 0)
        .map(|s| sample_bits(&s))
        .collect();
    let distinct: BTreeSet<&Vec<u32>> = taken.iter().collect();
    assert!(
        taken.len() >= 16,
        "only {} samples over 256 seeds",
        taken.len()
    );
    assert_eq!(
        distinct.len(),
        taken.len(),
        "two seeds gave the same sample"
    );
    // Seeds next to each other and far apart.
    for (a, b) in [
        (0u64, 1u64),
        (1, 2),
        (0, u64::MAX),
        (1 << 32, (1 << 32) + 1),
    ] {
        let fa = eval_ex(&m, Some(&p), WI, WO, a, 4).1;
        let fb = eval_ex(&m, Some(&p), WI, WO, b, 4).1;
        assert_ne!(bits(&fa), bits(&fb), "seeds {a} and {b}");
    }
}

#[test]
fn threads_match_serial_bit_for_bit() {
    let tex = Tex::new();
    let m = textured_three_interfaces(&tex);
    let seeds: Vec<u64> = (0..512u64)
        .map(|i| i.wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .collect();
    let serial: Vec<Vec<u32>> = seeds.iter().map(|&s| run_seed(&m, s)).collect();
    let serial_calls = tex.calls();
    assert_eq!(
        serial_calls,
        seeds.len() * 4 * 5,
        "texture calls (4 calls x 5 textures per seed)"
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(8)
        .build()
        .unwrap();
    for round in 0..2 {
        tex.reset();
        let parallel: Vec<Vec<u32>> =
            pool.install(|| seeds.par_iter().map(|&s| run_seed(&m, s)).collect());
        assert_eq!(
            parallel, serial,
            "round {round}: threads differ from serial"
        );
        assert_eq!(tex.calls(), serial_calls, "round {round}");
    }
    // In another order, interleaved with other materials on the same threads.
    let other = five(gold());
    let parallel: Vec<Vec<u32>> = pool.install(|| {
        seeds
            .par_iter()
            .rev()
            .map(|&s| {
                let _ = run_seed(&other, s ^ 1);
                run_seed(&m, s)
            })
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect()
    });
    assert_eq!(parallel, serial, "interleaved");
}
