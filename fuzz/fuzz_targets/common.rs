//! Bodies of the fuzz targets, shared by `cargo fuzz` (`fuzz/fuzz_targets/{descriptor,stack}.rs`)
//! and by the stable test suite (`tests/fuzz_corpus.rs` includes this file with `#[path]` and
//! runs the committed corpus plus a bounded number of generated inputs through it).
//!
//! Only the C ABI (`layered_*` functions) is called, as a C host would call it. Every check
//! is an `assert!`: a failing assertion is a finding.
//!
//! **Function and user pointers.** `LayeredMaterial` contains `texture_fn` and
//! `texture_user`. Arbitrary bytes in a function pointer would be undefined behaviour at the
//! first call, and no validation can tell a valid function pointer from a random one, so the
//! bodies always overwrite both: `texture_fn` is NULL or [`texture_cb`] (a pure, thread-safe
//! function of the query), `texture_user` points at a [`Texels`] table built from the input.
//! Calling the library with a dangling callback is a contract violation of the caller, not
//! something the library can defend against (SECURITY.md).
#![allow(dead_code)]

use std::ffi::{c_void, CStr};
use std::mem::{size_of, MaybeUninit};
use std::ptr::addr_of_mut;

use layered::ffi::*;
use layered::*;

/// Sentinels and sentinel-filled calls, shared with tests/ffi.rs and tests/bad_input_matrix.rs.
#[path = "../../tests/common/kit.rs"]
mod kit;
use kit::*;

type S = LayeredStatus;

// ---------------------------------------------------------------------------------------------
// Input reading

/// Reads the fuzz input front to back; past the end every read is 0.
pub struct Bytes<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Bytes<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        Self { data, pos: 0 }
    }
    pub fn u8(&mut self) -> u8 {
        let b = self.data.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        b
    }
    pub fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }
    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes([self.u8(), self.u8(), self.u8(), self.u8()])
    }
    pub fn u64(&mut self) -> u64 {
        (self.u32() as u64) | ((self.u32() as u64) << 32)
    }
    /// Raw f32 bits (any value, NaN and infinities included).
    pub fn f32(&mut self) -> f32 {
        f32::from_bits(self.u32())
    }
    /// A uniform value in [0, 1].
    pub fn unit(&mut self) -> f32 {
        self.u16() as f32 / 65535.0
    }
    /// One of `table`.
    pub fn pick(&mut self, table: &[f32]) -> f32 {
        table[self.u8() as usize % table.len()]
    }
    /// What is left (and consumes it).
    pub fn rest(&mut self) -> &'a [u8] {
        let r = self.data.get(self.pos..).unwrap_or(&[]);
        self.pos = self.data.len();
        r
    }
}

/// Values that break numerical code: non-finite, signed zeros, denormals, range edges.
pub const INTERESTING: [f32; 32] = [
    f32::NAN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    0.0,
    -0.0,
    1e-40,
    -1e-40,
    1e-30,
    1e-7,
    1e-4,
    0.02,
    0.3,
    0.5,
    0.7,
    0.999,
    0.9995,
    1.0,
    1.000_001,
    1.0001,
    1.5,
    2.0,
    100.0,
    100.5,
    1e6,
    1e30,
    f32::MAX,
    f32::MIN_POSITIVE,
    -0.5,
    -0.999,
    -1.0,
    -2.0,
    -1e30,
];

// ---------------------------------------------------------------------------------------------
// Texture callback

/// Texels chosen by the input; `texture_user` points at one. Texture id `t` of layer `l` reads
/// entry `(t + l) % 16`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Texels {
    pub values: [[f32; 4]; 16],
}

impl Texels {
    /// Whether some texel could make a call fail with `LAYERED_STATUS_TEXTURE_VALUE` (a
    /// non-finite value among the 3 channels the library reads).
    pub fn may_fail(&self) -> bool {
        self.values
            .iter()
            .any(|t| t[..3].iter().any(|v| !v.is_finite()))
    }
}

/// The only callback the bodies install: a pure function of the query (thread-safe).
///
/// # Safety
/// `user` points at a live `Texels`; `q` and `out` are valid (the library guarantees these two).
pub unsafe extern "C" fn texture_cb(
    user: *mut c_void,
    q: *const LayeredTextureQuery,
    out: *mut f32,
) {
    let t = &*(user as *const Texels);
    let q = &*q;
    // Ids start at 1 (0 is LAYERED_NO_TEXTURE).
    let i = (q.texture as i64 - 1 + q.layer as i64).rem_euclid(16) as usize;
    std::ptr::copy_nonoverlapping(t.values[i].as_ptr(), out, 4);
}

// ---------------------------------------------------------------------------------------------
// Checks shared by both targets

pub use kit::direction_ok;

/// Facts about a descriptor that fixes some outputs exactly.
#[derive(Clone, Copy, Debug)]
pub struct Shape {
    /// A conductor or diffuse layer covering the whole surface (coverage a constant 1): no
    /// transmission, black from below unless two-sided.
    pub opaque: bool,
    pub two_sided: bool,
}

impl Shape {
    pub fn of(m: &LayeredMaterial) -> Shape {
        let n = (m.num_layers as usize).min(LAYERED_MAX_LAYERS);
        Shape {
            opaque: m.layers[..n].iter().any(|l| {
                (l.kind == LayeredLayerKind::Conductor as u32
                    || l.kind == LayeredLayerKind::Diffuse as u32)
                    && l.coverage.texture == LAYERED_NO_TEXTURE
                    && l.coverage.value[0] >= 1.0
            }),
            two_sided: m.flags & LAYERED_FLAG_TWO_SIDED != 0,
        }
    }
}

/// Runs eval, eval_ex, sample and pdf and checks every documented property of the answer.
///
/// `expected`: the status every call must return when its directions are valid (`Ok` for a
/// valid descriptor, the validation status otherwise); `texture_may_fail`: whether
/// `LAYERED_STATUS_TEXTURE_VALUE` is an acceptable answer instead of `Ok`.
pub fn check_calls(
    m: &LayeredMaterial,
    point: Option<&LayeredShadingPoint>,
    wi: [f32; 3],
    wo: [f32; 3],
    seed: u64,
    expected: S,
    texture_may_fail: bool,
) {
    let shape = Shape::of(m);
    // A wrong struct_size is refused before anything else is read; then directions.
    let want = |dirs_ok: bool| {
        if dirs_ok || expected == S::StructSize {
            expected
        } else {
            S::InvalidDirection
        }
    };
    // The bidirectional estimator refuses exact smooth interfaces in eval (not in sample/pdf,
    // and not in validation): LAYERED_STATUS_UNSUPPORTED.
    let bidirectional = m.estimator == LayeredEstimator::Bidirectional as u32;
    let accept = |st: S, want: S, what: &str| {
        let ok = st == want
            || (want == S::Ok && texture_may_fail && st == S::TextureValue)
            || (want == S::Ok && bidirectional && what.starts_with("eval") && st == S::Unsupported);
        assert!(ok, "{what}: status {st:?}, expected {want:?}");
    };
    let pair_ok = direction_ok(wi) && direction_ok(wo);
    // Exactly zero by the documented geometry: opaque stacks never transmit and (one-sided)
    // are black from below.
    let across = (wi[2] < 0.0 && wo[2] > 0.0) || (wi[2] > 0.0 && wo[2] < 0.0);
    let black = shape.opaque && (across || (!shape.two_sided && wi[2] < 0.0));
    let black = black || wi[2] == 0.0 || wo[2] == 0.0;

    // eval
    let (st, f) = eval(m, point, wi, wo, seed);
    accept(st, want(pair_ok), "eval");
    if st == S::Ok {
        assert_finite_nonneg(&f, "eval f");
        if black && pair_ok {
            // Directions are normalised first; a tiny z may round but never flips sign.
            assert_eq!(f, [0.0; 3], "eval: opaque stack across/below, or grazing");
        }
        let (st2, again) = eval(m, point, wi, wo, seed);
        assert_eq!(st2, S::Ok);
        assert_eq!(bits(&f), bits(&again), "eval is not deterministic in seed");
    } else {
        assert_eq!(
            bits(&f),
            bits(&[SENTINEL; 3]),
            "eval wrote outputs on error"
        );
    }

    // eval_ex with a few paths and statistics
    let samples = 1 + (seed % 3) as u32;
    let (st, f, stats) = eval_ex(m, point, wi, wo, seed, samples);
    accept(st, want(pair_ok), "eval_ex");
    if st == S::Ok {
        assert_finite_nonneg(&f, "eval_ex f");
        assert_finite_nonneg(&stats.std_error, "eval_ex std_error");
        assert_eq!(stats.paths, samples, "eval_ex paths");
        assert!(
            stats.cap_hits <= samples,
            "eval_ex cap_hits {}",
            stats.cap_hits
        );
    } else {
        assert_eq!(bits(&f), bits(&[SENTINEL; 3]), "eval_ex wrote f on error");
        assert_eq!(stats.paths, 0xDEAD_BEEF, "eval_ex wrote stats on error");
    }

    // sample
    let (st, s) = sample(m, point, wi, seed);
    accept(st, want(direction_ok(wi)), "sample");
    if st == S::Ok {
        check_sample(&s, wi, shape);
        let (st2, again) = sample(m, point, wi, seed);
        assert_eq!(st2, S::Ok);
        assert_eq!(
            sample_bits(&s),
            sample_bits(&again),
            "sample not deterministic"
        );
        if s.flags & (LAYERED_SAMPLE_REFLECTION | LAYERED_SAMPLE_TRANSMISSION) != 0 {
            // The sampled direction is a valid direction for pdf.
            let (st, pd) = pdf(m, point, wi, s.wo, seed);
            accept(st, S::Ok, "pdf at the sampled direction");
            if st == S::Ok {
                assert_finite_nonneg(&[pd], "pdf at the sampled direction");
            }
        }
    } else {
        assert_eq!(
            sample_bits(&s),
            sample_bits(&sentinel_sample()),
            "sample wrote outputs on error"
        );
    }

    check_bsdf(m, point, wi, wo, seed, expected, texture_may_fail);

    // pdf
    let (st, pd) = pdf(m, point, wi, wo, seed);
    accept(st, want(pair_ok), "pdf");
    if st == S::Ok {
        assert_finite_nonneg(&[pd], "pdf");
        if black {
            assert_eq!(pd, 0.0, "pdf: opaque stack across/below, or grazing");
        }
    } else {
        assert_eq!(
            pd.to_bits(),
            SENTINEL.to_bits(),
            "pdf wrote its output on error"
        );
    }
}

/// The material resolved once (`LayeredBsdf`): the resolve answers the validation's status,
/// and then every query answers exactly what its one-shot call answers; after a failed
/// resolve the queries answer `UNRESOLVED` (or a bad direction's status) and write nothing.
fn check_bsdf(
    m: &LayeredMaterial,
    point: Option<&LayeredShadingPoint>,
    wi: [f32; 3],
    wo: [f32; 3],
    seed: u64,
    expected: S,
    texture_may_fail: bool,
) {
    let b = layered_bsdf_new();
    assert!(!b.is_null(), "layered_bsdf_new");
    let st = unsafe { layered_bsdf_resolve(b, m, point_ptr(point)) };
    let ok = st == expected || (expected == S::Ok && texture_may_fail && st == S::TextureValue);
    assert!(ok, "bsdf_resolve: status {st:?}, expected {expected:?}");
    let mut f = [SENTINEL; 3];
    let se = unsafe { layered_bsdf_eval(b, wi.as_ptr(), wo.as_ptr(), seed, f.as_mut_ptr()) };
    let mut s = sentinel_sample();
    let ss = unsafe { layered_bsdf_sample(b, wi.as_ptr(), seed, &mut s) };
    let mut pd = SENTINEL;
    let sp = unsafe { layered_bsdf_pdf(b, wi.as_ptr(), wo.as_ptr(), seed, &mut pd) };
    unsafe { layered_bsdf_free(b) };
    if st == S::Ok {
        let (st1, f1) = eval(m, point, wi, wo, seed);
        assert_eq!(
            (se, bits(&f)),
            (st1, bits(&f1)),
            "bsdf_eval differs from eval"
        );
        let (st1, s1) = sample(m, point, wi, seed);
        assert_eq!(
            (ss, sample_bits(&s)),
            (st1, sample_bits(&s1)),
            "bsdf_sample differs from sample"
        );
        let (st1, p1) = pdf(m, point, wi, wo, seed);
        assert_eq!(
            (sp, pd.to_bits()),
            (st1, p1.to_bits()),
            "bsdf_pdf differs from pdf"
        );
    } else {
        for (st, what) in [(se, "eval"), (ss, "sample"), (sp, "pdf")] {
            let named = st == S::Unresolved || st == S::InvalidDirection;
            assert!(named, "bsdf_{what} after a failed resolve: {st:?}");
        }
        assert_eq!(bits(&f), bits(&[SENTINEL; 3]), "bsdf_eval wrote f on error");
        assert_eq!(
            sample_bits(&s),
            sample_bits(&sentinel_sample()),
            "bsdf_sample wrote"
        );
        assert_eq!(
            pd.to_bits(),
            SENTINEL.to_bits(),
            "bsdf_pdf wrote its output on error"
        );
    }
}

/// The documented properties of one `LayeredSample`.
pub fn check_sample(s: &LayeredSample, wi: [f32; 3], shape: Shape) {
    let refl = s.flags & LAYERED_SAMPLE_REFLECTION != 0;
    let trans = s.flags & LAYERED_SAMPLE_TRANSMISSION != 0;
    let known = LAYERED_SAMPLE_REFLECTION
        | LAYERED_SAMPLE_TRANSMISSION
        | LAYERED_SAMPLE_DELTA
        | LAYERED_SAMPLE_CAP_HIT;
    assert_eq!(s.flags & !known, 0, "sample: unknown flags {:#x}", s.flags);
    assert_finite_nonneg(&s.weight, "sample weight");
    assert_finite_nonneg(&[s.pdf], "sample pdf");
    if !refl && !trans {
        // No sample. The header says "flags == 0 means no sample", but a walk stopped by the
        // safety cap answers flags == CAP_HIT alone (reported; fuzz/regressions/stack/cap_hit_*).
        assert!(
            s.flags == 0 || s.flags == LAYERED_SAMPLE_CAP_HIT,
            "no sample with flags {:#x}",
            s.flags
        );
        assert_eq!(s.weight, [0.0; 3], "no sample but a weight");
        assert_eq!(s.pdf, 0.0, "no sample but a pdf");
        return;
    }
    assert!(
        refl != trans,
        "sample: flags {:#x} must have exactly one of REFLECTION and TRANSMISSION",
        s.flags
    );
    assert!(
        s.wo.iter().all(|v| v.is_finite()),
        "sample wo not finite: {:?}",
        s.wo
    );
    let len = (s.wo[0] as f64).hypot(s.wo[1] as f64).hypot(s.wo[2] as f64);
    assert!((len - 1.0).abs() < 1e-4, "sample wo not unit: {:?}", s.wo);
    assert!(
        s.weight.iter().any(|w| *w > 0.0),
        "a sample with zero weight"
    );
    // Signs, not products: denormal components underflow a product to zero.
    let wiz = wi[2];
    assert!(
        wiz != 0.0 && s.wo[2] != 0.0,
        "a sample at grazing: wi {wi:?}, {s:?}"
    );
    let same = (s.wo[2] > 0.0) == (wiz > 0.0);
    if refl {
        assert!(same, "REFLECTION on the other side: wi {wi:?}, {s:?}");
    } else {
        assert!(!same, "TRANSMISSION on the same side: wi {wi:?}, {s:?}");
        assert!(!shape.opaque, "an opaque stack transmitted: {s:?}");
    }
    if shape.opaque && !shape.two_sided {
        assert!(
            wiz > 0.0,
            "a one-sided opaque stack scattered from below: {s:?}"
        );
    }
    if s.flags & LAYERED_SAMPLE_DELTA != 0 {
        assert_eq!(s.pdf, 0.0, "DELTA sample with pdf != 0: {s:?}");
    }
}

// ---------------------------------------------------------------------------------------------
// Target (a): arbitrary bytes as a descriptor

/// Layout of a `descriptor` input: a control byte (bit 0: install the texture callback;
/// bit 1: overwrite `struct_size` with the right value, so that mutations reach the deeper
/// checks), the seed (8 bytes), wi and wo (raw f32 bits, 24 bytes), 64 bytes each choosing one
/// texel channel from `INTERESTING`, then the bytes of the `LayeredMaterial` (a prefix; the rest
/// is zero).
pub const DESCRIPTOR_HEADER: usize = 1 + 8 + 24 + 64;

/// Byte offset of `struct_size`, `num_layers`, ... inside the material part of the input.
pub fn material_size() -> usize {
    size_of::<LayeredMaterial>()
}

/// Builds the descriptor of a `descriptor` input; the texel table must outlive it.
pub fn material_from_bytes(bytes: &[u8], ctrl: u8, texels: &Texels) -> LayeredMaterial {
    let mut m = MaybeUninit::<LayeredMaterial>::zeroed();
    let n = bytes.len().min(size_of::<LayeredMaterial>());
    // SAFETY: every field but the two pointers accepts any bit pattern (u32/i32/f32 and
    // padding); the pointers are overwritten before the value is assumed initialised.
    unsafe {
        std::ptr::copy_nonoverlapping(bytes.as_ptr(), m.as_mut_ptr() as *mut u8, n);
        let p = m.as_mut_ptr();
        let cb: LayeredTextureFn = if ctrl & 1 != 0 {
            Some(texture_cb)
        } else {
            None
        };
        addr_of_mut!((*p).texture_fn).write(cb);
        addr_of_mut!((*p).texture_user).write(texels as *const Texels as *mut c_void);
        if ctrl & 2 != 0 {
            addr_of_mut!((*p).struct_size).write(size_of::<LayeredMaterial>() as u32);
        }
        m.assume_init()
    }
}

/// Statuses `layered_validate` may answer.
const VALIDATE_STATUSES: [S; 10] = [
    S::Ok,
    S::StructSize,
    S::NoLayers,
    S::TooManyLayers,
    S::InvalidKind,
    S::InvalidValue,
    S::InvalidLayout,
    S::InvalidEstimator,
    S::Unsupported,
    S::TextureMissing,
];

/// Target (a).
pub fn descriptor(data: &[u8]) {
    let mut r = Bytes::new(data);
    let ctrl = r.u8();
    let seed = r.u64();
    let wi = [r.f32(), r.f32(), r.f32()];
    let wo = [r.f32(), r.f32(), r.f32()];
    let mut texels = Texels::default();
    for i in 0..64 {
        texels.values[i / 4][i % 4] = r.pick(&INTERESTING);
    }
    let m = material_from_bytes(r.rest(), ctrl, &texels);

    let (st, err) = validate(&m);
    assert!(VALIDATE_STATUSES.contains(&st), "validate returned {st:?}");
    assert_eq!(
        unsafe { layered_validate(&m, std::ptr::null_mut()) },
        st,
        "validate with a NULL error"
    );
    if st == S::Ok {
        assert_eq!(
            err.status, 0xDEAD_BEEF,
            "validate wrote the error on success"
        );
    } else {
        assert_eq!(err.status, st as u32, "error.status");
        assert!(
            err.layer >= -1 && err.layer < (m.num_layers.min(64) as i32),
            "error.layer {}",
            err.layer
        );
        assert!(err.message.contains(&0), "message not NUL-terminated");
        let msg = unsafe { CStr::from_ptr(err.message.as_ptr()) };
        assert!(!msg.to_bytes().is_empty(), "empty message");
        if !err.field.is_null() {
            let f = unsafe { CStr::from_ptr(err.field) };
            assert!(!f.to_bytes().is_empty(), "empty field name");
        }
    }
    let may_fail = ctrl & 1 != 0 && texels.may_fail();
    check_calls(&m, None, wi, wo, seed, st, may_fail);
}

// ---------------------------------------------------------------------------------------------
// Target (b): arbitrary valid stacks

fn alpha(r: &mut Bytes) -> f32 {
    match r.u8() % 4 {
        0 => r.pick(&[0.0, 1e-40, 1e-6, 1e-4, 1e-3, 0.01, 1.0, 0.999_999]),
        _ => 1e-4 + r.unit() * (1.0 - 1e-4),
    }
}

fn ior(r: &mut Bytes) -> f32 {
    match r.u8() % 4 {
        0 => r.pick(&[
            1.0,
            1.000_000_1,
            0.999_999_9,
            1.000_001,
            0.999_999,
            1.0001,
            1.33,
            1.5,
            2.4,
            100.0,
            0.5,
            0.01,
            1e-3,
            1e-10,
            1e-40,
        ]),
        1 => 1.0 + (r.unit() - 0.5) * 1e-3,
        _ => 1.0 + r.unit() * 99.0,
    }
}

fn unit_value(r: &mut Bytes) -> f32 {
    match r.u8() % 4 {
        0 => r.pick(&[0.0, 1.0, 1e-40, 0.999_999_9, 1e-7]),
        _ => r.unit(),
    }
}

fn density(r: &mut Bytes) -> f32 {
    match r.u8() % 4 {
        0 => r.pick(&[0.0, 1e-40, 1e-6, 1.0, 1e3, 1e5, 1e6]),
        1 => 10f32.powf(-6.0 + 12.0 * r.unit()),
        _ => r.unit() * 10.0,
    }
}

fn g(r: &mut Bytes) -> f32 {
    match r.u8() % 4 {
        0 => r.pick(&[0.999, -0.999, 0.0, 0.99, -0.99]),
        _ => (r.unit() * 2.0 - 1.0) * 0.999,
    }
}

fn rgb(r: &mut Bytes, f: fn(&mut Bytes) -> f32) -> [f32; 3] {
    if r.u8() % 2 == 0 {
        let v = f(r);
        [v; 3]
    } else {
        [f(r), f(r), f(r)]
    }
}

/// A parameter: a legal constant, or (with a callback) a texture id.
fn param(r: &mut Bytes, textures: bool, v: [f32; 3]) -> LayeredParam {
    if textures && r.u8() < 24 {
        LayeredParam {
            value: v,
            texture: 1 + (r.u8() % 16) as i32,
        }
    } else {
        LayeredParam::rgb(v)
    }
}

/// A direction: mostly from angles (grazing, normal and exactly tangent included), sometimes
/// raw bits or huge components.
pub fn direction(r: &mut Bytes) -> [f32; 3] {
    match r.u8() % 8 {
        0 => [r.f32(), r.f32(), r.f32()],
        1 => {
            let t = [
                [0.0, 0.0, 1.0],
                [0.0, 0.0, -1.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 1e-7],
                [0.6, 0.0, -1e-7],
                [1e30, 1e30, 1e30],
                [-3e38, 0.0, 3e38],
                [1e-40, 0.0, 1e-40],
                [0.0, 0.0, 1e-30],
            ];
            t[r.u8() as usize % t.len()]
        }
        _ => {
            let theta = r.unit() * std::f32::consts::PI;
            let phi = r.unit() * std::f32::consts::TAU;
            let scale = r.pick(&[1.0, 1.0, 1.0, 3.0, 1e-20, 1e20]);
            [
                theta.sin() * phi.cos() * scale,
                theta.sin() * phi.sin() * scale,
                theta.cos() * scale,
            ]
        }
    }
}

/// One texel: out-of-range and non-finite values and all kinds of normals.
fn texel(r: &mut Bytes) -> [f32; 4] {
    match r.u8() % 8 {
        // Anything at all (NaN, infinities, huge, negative).
        0 => [
            r.pick(&INTERESTING),
            r.pick(&INTERESTING),
            r.pick(&INTERESTING),
            r.pick(&INTERESTING),
        ],
        // Zero, straight down, exactly tangent, not unit.
        1 => {
            let t = [
                [0.0, 0.0, 0.0, 0.0],
                [0.0, 0.0, -1.0, 0.0],
                [1.0, 0.0, 0.0, 0.0],
                [0.0, 0.0, 5.0, 0.0],
                [1e-7, 0.0, -1.0, 0.0],
                [3.0, 4.0, 0.01, 0.0],
                [1e30, 1e30, 1e30, 0.0],
                [1e-40, 1e-40, 1e-40, 0.0],
            ];
            t[r.u8() as usize % t.len()]
        }
        // A unit normal anywhere on the sphere (downward included).
        2 | 3 => {
            let d = direction(r);
            [d[0], d[1], d[2], 0.0]
        }
        // In-range-ish values (clamped where they are not).
        _ => [r.unit() * 2.0, r.unit() * 2.0, r.unit() * 2.0, r.unit()],
    }
}

/// The stack of a `stack` input, with its texel table.
pub fn stack_from_bytes(r: &mut Bytes, texels: &mut Texels) -> LayeredMaterial {
    let ctrl = r.u8();
    let textures = ctrl & 1 != 0;
    let mut m = LayeredMaterial::new();
    m.estimator = (r.u8() % 4) as u32;
    m.flags = (ctrl >> 1) as u32 & LAYERED_FLAG_TWO_SIDED;
    m.exterior_ior = if r.u8() % 4 == 0 { ior(r) } else { 1.0 };
    if textures {
        for t in texels.values.iter_mut() {
            *t = texel(r);
        }
        m.texture_fn = Some(texture_cb);
        m.texture_user = texels as *mut Texels as *mut c_void;
    }
    let n = 1 + (r.u8() % 16) as usize;
    for i in 0..n {
        let mut kind = r.u8() % 5;
        // The last layer is an interface (a medium at the bottom or only null layers is not a
        // stack); layers after an opaque one are legal and never reached.
        if i + 1 == n && (kind == 0 || kind == 4) {
            kind = 1;
        }
        let mut l = match kind {
            0 => LayeredLayer::null(),
            1 => LayeredLayer::dielectric(1.5, 0.1),
            2 => LayeredLayer::conductor([1.0; 3], [1.0; 3], 0.1),
            3 => LayeredLayer::diffuse([0.5; 3]),
            _ => LayeredLayer::medium(1.0, [1.0; 3], [1.0; 3], 0.0),
        };
        match kind {
            1 | 2 => {
                if kind == 1 {
                    let v = ior(r);
                    l.ior = param(r, textures, [v; 3]);
                } else {
                    let v = rgb(r, |r| 0.01 + r.unit() * 99.99);
                    l.eta = param(r, textures, v);
                    let v = rgb(r, density);
                    l.k = param(r, textures, v);
                }
                let v = alpha(r);
                l.alpha_u = param(r, textures, [v; 3]);
                l.alpha_v = if r.u8() % 2 == 0 {
                    l.alpha_u
                } else {
                    let v = alpha(r);
                    param(r, textures, [v; 3])
                };
            }
            3 => {
                let v = rgb(r, unit_value);
                l.albedo = param(r, textures, v);
            }
            4 => {
                let v = density(r);
                l.thickness = param(r, textures, [v; 3]);
                let v = rgb(r, density);
                l.sigma_t = param(r, textures, v);
                let v = rgb(r, unit_value);
                l.albedo = param(r, textures, v);
                let v = g(r);
                l.g = param(r, textures, [v; 3]);
            }
            _ => {}
        }
        if textures && (1..=3).contains(&kind) && r.u8() < 96 {
            l.normal_map = 1 + (r.u8() % 16) as i32;
        }
        m.push(l);
    }
    m
}

/// A decoded `stack` input: the material (its `texture_user` points into `texels`), the
/// shading point and the queries (wi, wo, seed).
pub struct StackInput {
    pub material: LayeredMaterial,
    pub texels: Box<Texels>,
    pub point: LayeredShadingPoint,
    pub queries: Vec<([f32; 3], [f32; 3], u64)>,
}

pub fn decode_stack(data: &[u8]) -> StackInput {
    let mut r = Bytes::new(data);
    let mut texels = Box::<Texels>::default();
    let material = stack_from_bytes(&mut r, &mut texels);
    let point = LayeredShadingPoint {
        uv: [r.unit(), r.unit()],
        primitive_id: r.u32(),
        ..Default::default()
    };
    // A few queries per stack: resolving it is the expensive part to generate.
    let queries = (0..1 + r.u8() % 4)
        .map(|_| (direction(&mut r), direction(&mut r), r.u64()))
        .collect();
    StackInput {
        material,
        texels,
        point,
        queries,
    }
}

/// Target (b).
pub fn stack(data: &[u8]) {
    let input = decode_stack(data);
    let m = &input.material;
    let (st, err) = validate(m);
    assert_eq!(st, S::Ok, "a legal stack was refused: {:?}", unsafe {
        CStr::from_ptr(err.message.as_ptr())
    });
    let may_fail = m.texture_fn.is_some() && input.texels.may_fail();
    for &(wi, wo, seed) in &input.queries {
        check_calls(m, Some(&input.point), wi, wo, seed, S::Ok, may_fail);
    }
}
