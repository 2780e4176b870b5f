//! The batch calls (`layered_eval_batch`, `layered_sample_batch`, `layered_pdf_batch`): every
//! row bit-identical to the single call with `layered_batch_seed(seed, row)`, whatever the
//! thread count; call-level failures write nothing; bad rows get their own status and zeros
//! while the other rows are computed; pointer checks (NULL, alignment, overlap).

mod common;

use std::ffi::{c_void, CStr};
use std::ptr::{null, null_mut};

use common::*;
use layered::ffi::*;
use layered::*;

const THREADS: [u32; 5] = [1, 2, 3, 0, 8];

/// Texels from the point alone (pure, thread-safe); texture 13 is NaN on every 7th primitive.
unsafe extern "C" fn tex_fn(_: *mut c_void, q: *const LayeredTextureQuery, out: *mut f32) {
    let q = &*q;
    let u = q.uv[0];
    let v = match q.texture {
        10 => [0.05 + 0.3 * u, 0.0, 0.0, 0.0],
        11 => [0.2 + 0.7 * u, 0.9 - 0.5 * u, 0.6, 0.0],
        12 => [0.5 + u, 1.0, 2.0 - u, 0.0],
        13 if q.primitive_id % 7 == 3 => [f32::NAN; 4],
        13 => [0.7, 0.6 * u + 0.2, 0.3, 0.0],
        20 => [0.2 * u - 0.1, 0.1, 1.0, 0.0],
        _ => [0.5; 4],
    };
    std::ptr::copy_nonoverlapping(v.as_ptr(), out, 4);
}

fn textured(id: i32, value: f32) -> LayeredParam {
    LayeredParam {
        value: [value; 3],
        texture: id,
    }
}

fn textured_material() -> LayeredMaterial {
    let mut m = material(&[
        LayeredLayer::dielectric(1.5, 0.15),
        LayeredLayer::medium(0.4, [1.0, 2.0, 3.0], [0.9, 0.8, 0.7], 0.4),
        LayeredLayer::dielectric(1.33, 0.3),
        LayeredLayer::medium(0.8, [0.5, 0.7, 0.9], [0.95, 0.9, 0.85], -0.3),
        LayeredLayer::diffuse([0.7; 3]),
    ]);
    m.texture_fn = Some(tex_fn);
    m.layers[0].alpha_u = textured(10, 0.1);
    m.layers[1].albedo = textured(11, 0.5);
    m.layers[3].sigma_t = textured(12, 1.0);
    m.layers[4].albedo = textured(13, 0.5);
    m.layers[2].normal_map = 20;
    m
}

/// Untextured materials over every estimator and the closed-form and smooth paths.
fn materials() -> Vec<(&'static str, LayeredMaterial)> {
    let mut bidir = coated_conductor();
    bidir.estimator = LayeredEstimator::Bidirectional as u32;
    let mut approx = three_interfaces();
    approx.estimator = LayeredEstimator::Approximate as u32;
    let mut two_sided = coated_diffuse(0.2, 0.8);
    two_sided.flags = LAYERED_FLAG_TWO_SIDED;
    vec![
        ("coated diffuse", coated_diffuse(0.2, 0.6)),
        ("three interfaces", three_interfaces()),
        ("transmissive slab", transmissive_slab()),
        ("bidirectional", bidir),
        ("approximate", approx),
        ("two-sided", two_sided),
        (
            "smooth coat",
            material(&[
                LayeredLayer::dielectric(1.5, 0.0),
                LayeredLayer::diffuse([0.5; 3]),
            ]),
        ),
        (
            "closed form",
            material(&[LayeredLayer::conductor(
                [0.2, 0.9, 1.1],
                [3.9, 2.4, 2.1],
                0.3,
            )]),
        ),
    ]
}

/// Directions of both hemispheres, deterministic in the row.
fn dir_of(i: usize, k: u64) -> [f32; 3] {
    let h = layered::rng::mix64(i as u64 ^ (k << 40));
    let u = (h & 0xFFFF) as f32 / 65536.0;
    let v = ((h >> 16) & 0xFFFF) as f32 / 65536.0;
    let z = 1.0 - 2.0 * u;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let p = 2.0 * std::f32::consts::PI * v;
    [r * p.cos(), r * p.sin(), z]
}

fn point_of(i: usize) -> LayeredShadingPoint {
    let x = (i % 97) as f32 / 97.0;
    LayeredShadingPoint {
        uv: [x, 1.0 - x * x],
        position: [x * 3.0, -x, 0.5],
        normal: [0.0, 0.0, 1.0],
        tangent: [1.0, 0.0, 0.0],
        primitive_id: i as u32,
    }
}

struct Rows {
    wi: Vec<f32>,
    wo: Vec<f32>,
    points: Vec<LayeredShadingPoint>,
}

fn rows(n: usize) -> Rows {
    Rows {
        wi: (0..n).flat_map(|i| dir_of(i, 1)).collect(),
        wo: (0..n).flat_map(|i| dir_of(i, 2)).collect(),
        points: (0..n).map(point_of).collect(),
    }
}

fn row3(v: &[f32], i: usize) -> [f32; 3] {
    [v[3 * i], v[3 * i + 1], v[3 * i + 2]]
}

fn points_ptr(r: &Rows, with: bool) -> *const LayeredShadingPoint {
    if with {
        r.points.as_ptr()
    } else {
        null()
    }
}

struct EvalOut {
    status: LayeredStatus,
    f: Vec<f32>,
    stats: Vec<LayeredEvalStats>,
    rows: Vec<u32>,
    error: LayeredError,
}

fn eval_batch(
    m: &LayeredMaterial,
    r: &Rows,
    points: bool,
    seed: u64,
    samples: u32,
    threads: u32,
) -> EvalOut {
    let n = r.wi.len() / 3;
    let mut o = EvalOut {
        status: LayeredStatus::Internal,
        f: vec![-1.0; 3 * n],
        stats: vec![LayeredEvalStats::default(); n],
        rows: vec![u32::MAX; n],
        error: LayeredError::default(),
    };
    o.status = unsafe {
        layered_eval_batch(
            m,
            n,
            points_ptr(r, points),
            r.wi.as_ptr(),
            r.wo.as_ptr(),
            seed,
            samples,
            threads,
            o.f.as_mut_ptr(),
            o.stats.as_mut_ptr(),
            o.rows.as_mut_ptr(),
            &mut o.error,
        )
    };
    o
}

fn sample_batch(
    m: &LayeredMaterial,
    r: &Rows,
    points: bool,
    seed: u64,
    threads: u32,
) -> (LayeredStatus, Vec<LayeredSample>, Vec<u32>, LayeredError) {
    let n = r.wi.len() / 3;
    let mut out = vec![
        LayeredSample {
            pdf: -1.0,
            ..Default::default()
        };
        n
    ];
    let mut st = vec![u32::MAX; n];
    let mut e = LayeredError::default();
    let s = unsafe {
        layered_sample_batch(
            m,
            n,
            points_ptr(r, points),
            r.wi.as_ptr(),
            seed,
            threads,
            out.as_mut_ptr(),
            st.as_mut_ptr(),
            &mut e,
        )
    };
    (s, out, st, e)
}

fn pdf_batch(
    m: &LayeredMaterial,
    r: &Rows,
    points: bool,
    seed: u64,
    threads: u32,
) -> (LayeredStatus, Vec<f32>, Vec<u32>, LayeredError) {
    let n = r.wi.len() / 3;
    let mut out = vec![-1.0f32; n];
    let mut st = vec![u32::MAX; n];
    let mut e = LayeredError::default();
    let s = unsafe {
        layered_pdf_batch(
            m,
            n,
            points_ptr(r, points),
            r.wi.as_ptr(),
            r.wo.as_ptr(),
            seed,
            threads,
            out.as_mut_ptr(),
            st.as_mut_ptr(),
            &mut e,
        )
    };
    (s, out, st, e)
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn sample_bits(v: &[LayeredSample]) -> Vec<u32> {
    v.iter()
        .flat_map(|s| {
            let mut b = bits(&s.wo);
            b.extend(bits(&s.weight));
            b.push(s.pdf.to_bits());
            b.push(s.flags);
            b
        })
        .collect()
}

fn message(e: &LayeredError) -> String {
    unsafe { CStr::from_ptr(e.message.as_ptr()) }
        .to_string_lossy()
        .into_owned()
}

fn field(e: &LayeredError) -> Option<String> {
    (!e.field.is_null()).then(|| {
        unsafe { CStr::from_ptr(e.field) }
            .to_string_lossy()
            .into_owned()
    })
}

/// Every row equals the single call with the row's seed, bit for bit (statistics included),
/// and the row statuses are those of the single calls.
fn check_rows_equal_single(name: &str, m: &LayeredMaterial, r: &Rows, points: bool, seed: u64) {
    let n = r.wi.len() / 3;
    let e = eval_batch(m, r, points, seed, 3, 1);
    let (ss, smp, sst, _) = sample_batch(m, r, points, seed, 1);
    let (ps, pdf, pst, _) = pdf_batch(m, r, points, seed, 1);
    let mut first = [None; 3];
    for i in 0..n {
        let rs = layered_batch_seed(seed, i);
        let p: *const LayeredShadingPoint = if points { &r.points[i] } else { null() };
        let (wi, wo) = (row3(&r.wi, i), row3(&r.wo, i));
        let mut f = [0.0f32; 3];
        let mut st = LayeredEvalStats::default();
        let s = unsafe {
            layered_eval_ex(
                m,
                p,
                wi.as_ptr(),
                wo.as_ptr(),
                rs,
                3,
                f.as_mut_ptr(),
                &mut st,
            )
        };
        assert_eq!(e.rows[i], s as u32, "{name}: eval row {i} status");
        if s == LayeredStatus::Ok {
            assert_eq!(
                bits(&f),
                bits(&e.f[3 * i..3 * i + 3]),
                "{name}: eval row {i}"
            );
            assert_eq!(st, e.stats[i], "{name}: eval stats row {i}");
        } else {
            assert_eq!(
                e.f[3 * i..3 * i + 3],
                [0.0; 3],
                "{name}: failed row {i} not zeroed"
            );
            first[0].get_or_insert((i, s));
        }
        let mut one = LayeredSample::default();
        let s = unsafe { layered_sample(m, p, wi.as_ptr(), rs, &mut one) };
        assert_eq!(sst[i], s as u32, "{name}: sample row {i} status");
        if s == LayeredStatus::Ok {
            assert_eq!(
                sample_bits(&[one]),
                sample_bits(&smp[i..i + 1]),
                "{name}: sample row {i}"
            );
        } else {
            assert_eq!(smp[i], LayeredSample::default());
            first[1].get_or_insert((i, s));
        }
        let mut pd = 0.0f32;
        let s = unsafe { layered_pdf(m, p, wi.as_ptr(), wo.as_ptr(), rs, &mut pd) };
        assert_eq!(pst[i], s as u32, "{name}: pdf row {i} status");
        if s == LayeredStatus::Ok {
            assert_eq!(pd.to_bits(), pdf[i].to_bits(), "{name}: pdf row {i}");
        } else {
            assert_eq!(pdf[i], 0.0);
            first[2].get_or_insert((i, s));
        }
    }
    // The call's status is the lowest failed row's.
    for (k, status) in [e.status, ss, ps].into_iter().enumerate() {
        assert_eq!(
            status,
            first[k].map_or(LayeredStatus::Ok, |f| f.1),
            "{name}: call status {k}"
        );
    }
}

#[test]
fn rows_equal_single_calls() {
    let r = rows(300);
    for (name, m) in materials() {
        check_rows_equal_single(name, &m, &r, false, 7);
        check_rows_equal_single(name, &m, &r, true, 0xDEAD_BEEF);
    }
    check_rows_equal_single("textured", &textured_material(), &r, true, 3);
}

#[test]
fn results_do_not_depend_on_threads() {
    let r = rows(1000);
    let mut all = materials();
    all.push(("textured", textured_material()));
    for (name, m) in &all {
        let points = *name == "textured";
        let e1 = eval_batch(m, &r, points, 11, 2, 1);
        let (s1, smp1, sst1, _) = sample_batch(m, &r, points, 11, 1);
        let (p1, pdf1, pst1, _) = pdf_batch(m, &r, points, 11, 1);
        if *name == "textured" {
            // Rows with a NaN texel fail; the rest must still agree.
            assert_eq!(e1.status, LayeredStatus::TextureValue);
        } else {
            assert_eq!(
                (e1.status, s1, p1),
                (LayeredStatus::Ok, LayeredStatus::Ok, LayeredStatus::Ok),
                "{name}"
            );
        }
        for t in THREADS {
            let e = eval_batch(m, &r, points, 11, 2, t);
            assert_eq!(e.status, e1.status, "{name}, {t} threads");
            assert_eq!(bits(&e.f), bits(&e1.f), "{name}: eval, {t} threads");
            assert_eq!(e.stats, e1.stats, "{name}: eval stats, {t} threads");
            assert_eq!(e.rows, e1.rows, "{name}: eval row status, {t} threads");
            let (s, smp, sst, _) = sample_batch(m, &r, points, 11, t);
            assert_eq!((s, &sst), (s1, &sst1), "{name}: sample, {t} threads");
            assert_eq!(
                sample_bits(&smp),
                sample_bits(&smp1),
                "{name}: sample, {t} threads"
            );
            let (p, pdf, pst, _) = pdf_batch(m, &r, points, 11, t);
            assert_eq!((p, &pst), (p1, &pst1), "{name}: pdf, {t} threads");
            assert_eq!(bits(&pdf), bits(&pdf1), "{name}: pdf, {t} threads");
        }
    }
}

#[test]
fn row_seeds_are_independent_between_calls() {
    // With `seed + row` the rows of seed 1 would repeat those of seed 0 shifted by one.
    let m = coated_diffuse(0.3, 0.7);
    let n = 64;
    let r = Rows {
        wi: [0.3f32, 0.1, 0.9].repeat(n),
        wo: [-0.2f32, 0.4, 0.8].repeat(n),
        points: vec![],
    };
    let a = eval_batch(&m, &r, false, 0, 1, 1);
    let b = eval_batch(&m, &r, false, 1, 1, 1);
    let shared = (1..n)
        .filter(|&i| row3(&a.f, i) == row3(&b.f, i - 1))
        .count();
    assert_eq!(shared, 0, "rows of seeds 0 and 1 overlap");
    // Distinct rows of one call differ too (the material is not deterministic in seed).
    let distinct = (1..n).filter(|&i| row3(&a.f, i) != row3(&a.f, 0)).count();
    assert!(distinct > n / 2);
    assert_ne!(layered_batch_seed(0, 1), layered_batch_seed(1, 0));
}

#[test]
fn bad_rows_get_their_status_and_the_others_their_results() {
    let m = three_interfaces();
    let mut r = rows(200);
    let good = rows(200);
    // Row 17: NaN wo; row 5: zero wi; row 150: infinite wi.
    r.wo[3 * 17 + 1] = f32::NAN;
    r.wi[3 * 5..3 * 5 + 3].copy_from_slice(&[0.0; 3]);
    r.wi[3 * 150] = f32::INFINITY;
    for t in [1, 2, 0] {
        let e = eval_batch(&m, &r, false, 5, 1, t);
        assert_eq!(e.status, LayeredStatus::InvalidDirection);
        assert_eq!(e.error.status, LayeredStatus::InvalidDirection as u32);
        assert!(
            message(&e.error).starts_with("row 5: wi: "),
            "{}",
            message(&e.error)
        );
        assert_eq!(field(&e.error).as_deref(), Some("wi"));
        let g = eval_batch(&m, &good, false, 5, 1, t);
        for i in 0..200 {
            if [5, 17, 150].contains(&i) {
                assert_eq!(e.rows[i], LayeredStatus::InvalidDirection as u32);
                assert_eq!(row3(&e.f, i), [0.0; 3]);
                assert_eq!(e.stats[i], LayeredEvalStats::default());
            } else {
                assert_eq!(e.rows[i], 0, "row {i}");
                assert_eq!(row3(&e.f, i), row3(&g.f, i), "row {i}");
            }
        }
        // wo only: named as such; sample does not read wo and succeeds.
        let mut r2 = rows(40);
        r2.wo[3 * 33 + 2] = f32::NAN;
        let e = eval_batch(&m, &r2, false, 5, 1, t);
        assert_eq!(e.status, LayeredStatus::InvalidDirection);
        assert!(
            message(&e.error).starts_with("row 33: wo: "),
            "{}",
            message(&e.error)
        );
        assert_eq!(field(&e.error).as_deref(), Some("wo"));
        let (s, _, st, _) = sample_batch(&m, &r2, false, 5, t);
        assert_eq!(s, LayeredStatus::Ok);
        assert!(st.iter().all(|&x| x == 0));
        let (s, pdf, st, err) = pdf_batch(&m, &r2, false, 5, t);
        assert_eq!(s, LayeredStatus::InvalidDirection);
        assert_eq!(field(&err).as_deref(), Some("wo"));
        assert_eq!(
            (st[33], pdf[33]),
            (LayeredStatus::InvalidDirection as u32, 0.0)
        );
        let (s, smp, st, err) = sample_batch(&m, &r, false, 5, t);
        assert_eq!(s, LayeredStatus::InvalidDirection);
        assert!(message(&err).contains("row 5: "));
        assert_eq!(st[17], 0, "sample does not read wo");
        assert_eq!(smp[150], LayeredSample::default());
    }
}

#[test]
fn texel_failures_are_per_row() {
    let m = textured_material();
    let r = rows(100);
    let e = eval_batch(&m, &r, true, 1, 1, 2);
    assert_eq!(e.status, LayeredStatus::TextureValue);
    assert!(
        message(&e.error).contains("row 3: "),
        "{}",
        message(&e.error)
    );
    for i in 0..100 {
        let bad = i % 7 == 3;
        assert_eq!(e.rows[i] != 0, bad, "row {i}");
        if bad {
            assert_eq!(e.rows[i], LayeredStatus::TextureValue as u32);
        }
    }
    // Without points every row is at primitive 0, whose texels are fine.
    assert_eq!(eval_batch(&m, &r, false, 1, 1, 2).status, LayeredStatus::Ok);
}

#[test]
fn call_failures_write_nothing() {
    let r = rows(10);
    let untouched =
        |o: &EvalOut| o.f.iter().all(|&x| x == -1.0) && o.rows.iter().all(|&x| x == u32::MAX);
    // An invalid material: the error names layer and field, as layered_validate does.
    let mut bad = three_interfaces();
    bad.layers[1].g.value[0] = 2.0;
    let mut expect = LayeredError::default();
    let vs = unsafe { layered_validate(&bad, &mut expect) };
    for t in [1, 0] {
        let o = eval_batch(&bad, &r, false, 0, 1, t);
        assert_eq!(o.status, vs);
        assert!(untouched(&o));
        assert_eq!((o.error.layer, field(&o.error)), (1, Some("g".into())));
        assert_eq!(message(&o.error), message(&expect));
        let (s, smp, st, e) = sample_batch(&bad, &r, false, 0, t);
        assert_eq!((s, e.layer), (vs, 1));
        assert!(smp.iter().all(|x| x.pdf == -1.0) && st.iter().all(|&x| x == u32::MAX));
        let (s, pdf, _, _) = pdf_batch(&bad, &r, false, 0, t);
        assert_eq!(s, vs);
        assert!(pdf.iter().all(|&x| x == -1.0));
    }
    // samples = 0.
    let m = three_interfaces();
    let o = eval_batch(&m, &r, false, 0, 0, 1);
    assert_eq!(o.status, LayeredStatus::InvalidArgument);
    assert_eq!(field(&o.error).as_deref(), Some("samples"));
    assert!(untouched(&o));
    // struct_size.
    let mut old = m;
    old.struct_size -= 8;
    let o = eval_batch(&old, &r, false, 0, 1, 1);
    assert_eq!(o.status, LayeredStatus::StructSize);
    assert!(untouched(&o));
    // The bidirectional estimator refuses a smooth interface for the whole call.
    let mut smooth = material(&[
        LayeredLayer::dielectric(1.5, 0.0),
        LayeredLayer::medium(1.0, [1.0; 3], [0.8; 3], 0.0),
        LayeredLayer::diffuse([0.5; 3]),
    ]);
    smooth.estimator = LayeredEstimator::Bidirectional as u32;
    let o = eval_batch(&smooth, &r, false, 0, 1, 1);
    assert_eq!(o.status, LayeredStatus::Unsupported);
    assert_eq!(field(&o.error).as_deref(), Some("estimator"));
    assert!(untouched(&o));
    let mut f = [0.0f32; 3];
    let s = unsafe {
        layered_eval(
            &smooth,
            null(),
            r.wi.as_ptr(),
            r.wo.as_ptr(),
            0,
            f.as_mut_ptr(),
        )
    };
    assert_eq!(s, LayeredStatus::Unsupported, "as the single call");
}

#[test]
fn pointer_checks() {
    let m = coated_diffuse(0.2, 0.5);
    let r = rows(8);
    let mut f = vec![0.0f32; 24];
    let mut e = LayeredError::default();
    let call = |mat: *const LayeredMaterial,
                n: usize,
                wi: *const f32,
                wo: *const f32,
                out: *mut f32,
                st: *mut u32,
                e: &mut LayeredError| unsafe {
        layered_eval_batch(mat, n, null(), wi, wo, 1, 1, 1, out, null_mut(), st, e)
    };
    let (wi, wo) = (r.wi.as_ptr(), r.wo.as_ptr());
    let out = f.as_mut_ptr();
    assert_eq!(
        call(null(), 8, wi, wo, out, null_mut(), &mut e),
        LayeredStatus::NullPointer
    );
    assert_eq!(field(&e).as_deref(), Some("material"));
    assert_eq!(
        call(&m, 8, null(), wo, out, null_mut(), &mut e),
        LayeredStatus::NullPointer
    );
    assert_eq!(field(&e).as_deref(), Some("wi"));
    assert_eq!(
        call(&m, 8, wi, wo, null_mut(), null_mut(), &mut e),
        LayeredStatus::NullPointer
    );
    assert_eq!(field(&e).as_deref(), Some("out"));
    // n = 0: nothing to read or write, NULL arrays allowed; the material is still checked.
    assert_eq!(
        call(&m, 0, null(), null(), null_mut(), null_mut(), &mut e),
        LayeredStatus::Ok
    );
    let mut bad = m;
    bad.num_layers = 0;
    assert_eq!(
        call(&bad, 0, null(), null(), null_mut(), null_mut(), &mut e),
        LayeredStatus::NoLayers
    );
    // Misaligned, overlapping, too large.
    let mis = unsafe { (wi as *const u8).add(1) as *const f32 };
    assert_eq!(
        call(&m, 7, mis, wo, out, null_mut(), &mut e),
        LayeredStatus::InvalidArgument
    );
    assert_eq!(field(&e).as_deref(), Some("wi"));
    let mut inplace = r.wi.clone();
    let p = inplace.as_mut_ptr();
    assert_eq!(
        call(&m, 8, p, wo, p, null_mut(), &mut e),
        LayeredStatus::InvalidArgument
    );
    assert!(message(&e).contains("overlaps"), "{}", message(&e));
    let mut st = vec![0u32; 8];
    let sp = unsafe { (out as *mut u8).add(8) as *mut u32 };
    assert_eq!(
        call(&m, 8, wi, wo, out, sp, &mut e),
        LayeredStatus::InvalidArgument
    );
    assert_eq!(
        call(&m, usize::MAX / 4, wi, wo, out, null_mut(), &mut e),
        LayeredStatus::InvalidArgument
    );
    // Everything fine, and NULL error pointers are fine too.
    let s = unsafe {
        layered_eval_batch(
            &m,
            8,
            null(),
            wi,
            wo,
            1,
            1,
            2,
            out,
            null_mut(),
            st.as_mut_ptr(),
            null_mut(),
        )
    };
    assert_eq!(s, LayeredStatus::Ok);
    assert!(f.iter().all(|x| x.is_finite()));
    let mut smp = vec![LayeredSample::default(); 8];
    let s = unsafe {
        layered_sample_batch(
            &m,
            8,
            null(),
            wi,
            1,
            1,
            smp.as_mut_ptr(),
            null_mut(),
            null_mut(),
        )
    };
    assert_eq!(s, LayeredStatus::Ok);
    let s =
        unsafe { layered_sample_batch(&m, 8, null(), wi, 1, 1, null_mut(), null_mut(), &mut e) };
    assert_eq!(
        (s, field(&e).as_deref()),
        (LayeredStatus::NullPointer, Some("out"))
    );
    let s = unsafe { layered_pdf_batch(&m, 8, null(), wi, null(), 1, 1, out, null_mut(), &mut e) };
    assert_eq!(
        (s, field(&e).as_deref()),
        (LayeredStatus::NullPointer, Some("wo"))
    );
}

#[test]
fn many_threads_and_pool_sizes() {
    // More distinct pool sizes than the library keeps, over-large counts (clamped), and
    // concurrent callers: all the same results.
    let m = three_interfaces();
    let r = rows(257);
    let base = bits(&eval_batch(&m, &r, false, 9, 1, 1).f);
    std::thread::scope(|s| {
        for t in [2u32, 3, 4, 5, 6, 7, 1000, u32::MAX] {
            let (m, r, base) = (&m, &r, &base);
            s.spawn(move || {
                for _ in 0..3 {
                    let e = eval_batch(m, r, false, 9, 1, t);
                    assert_eq!(&bits(&e.f), base, "{t} threads");
                }
            });
        }
    });
}
