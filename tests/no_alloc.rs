//! The hot calls (`layered_eval`, `layered_eval_ex`, `layered_sample`, `layered_sample_ex`,
//! `layered_pdf`, and `layered_bsdf_resolve` with the queries of the resolved handle) never
//! allocate: a counting global allocator (wrapping `System`, counting per
//! thread) sees zero allocations and frees during thousands of calls on every kind of stack,
//! after a warm-up.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::c_void;

use layered::ffi::*;
use layered::*;

struct Counting;

thread_local! {
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn bump() {
    // try_with: the thread-local may be gone while a thread shuts down.
    let _ = COUNT.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        bump();
        System.alloc(l)
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        bump();
        System.dealloc(p, l)
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        bump();
        System.alloc_zeroed(l)
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        bump();
        System.realloc(p, l, n)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count() -> u64 {
    COUNT.with(|c| c.get())
}

fn material(layers: &[LayeredLayer]) -> LayeredMaterial {
    let mut m = LayeredMaterial::new();
    for l in layers {
        assert!(m.push(*l));
    }
    m
}

unsafe extern "C" fn tex_fn(_: *mut c_void, q: *const LayeredTextureQuery, out: *mut f32) {
    let v = if (*q).texture == 9 {
        [0.1, -0.2, 1.0, 0.0]
    } else {
        [0.3 + 0.1 * (*q).layer as f32, 0.5, 0.7, 1.0]
    };
    std::ptr::copy_nonoverlapping(v.as_ptr(), out, 4);
}

fn materials() -> Vec<LayeredMaterial> {
    let gold = LayeredLayer::conductor([0.18, 0.42, 1.37], [3.42, 2.35, 1.77], 0.2);
    let mut v = vec![
        material(&[
            LayeredLayer::dielectric(1.5, 0.1),
            LayeredLayer::diffuse([0.6; 3]),
        ]),
        material(&[
            LayeredLayer::dielectric(1.5, 0.05),
            LayeredLayer::medium(0.6, [1.0, 2.0, 4.0], [0.3, 0.5, 0.95], 0.4),
            LayeredLayer::medium(1.0, [0.5; 3], [0.8; 3], -0.2),
            gold,
        ]),
        material(&[
            LayeredLayer::dielectric(1.6, 0.15),
            LayeredLayer::medium(0.5, [0.3, 0.6, 0.9], [0.9; 3], 0.6),
            LayeredLayer::dielectric(1.0, 0.25),
        ]),
        material(&[LayeredLayer::dielectric(1.5, 0.0), gold]),
        material(&[gold]),
    ];
    let mut deep = LayeredMaterial::new();
    for i in 0..15 {
        deep.push(if i % 2 == 0 {
            LayeredLayer::dielectric(1.2 + 0.05 * i as f32, 0.1 + 0.02 * i as f32)
        } else {
            LayeredLayer::medium(0.3, [0.5, 1.0, 1.5], [0.9; 3], 0.2)
        });
    }
    deep.push(LayeredLayer::diffuse([0.5; 3]));
    v.push(deep);
    let mut bidir = v[1];
    bidir.estimator = LayeredEstimator::Bidirectional as u32;
    v.push(bidir);
    let mut textured = material(&[
        LayeredLayer {
            alpha_u: LayeredParam {
                value: [0.0; 3],
                texture: 1,
            },
            normal_map: 9,
            ..LayeredLayer::dielectric(1.5, 0.1)
        },
        LayeredLayer {
            albedo: LayeredParam {
                value: [0.0; 3],
                texture: 2,
            },
            ..LayeredLayer::diffuse([0.5; 3])
        },
    ]);
    textured.texture_fn = Some(tex_fn);
    v.push(textured);
    v
}

thread_local! {
    static BSDF: *mut layered::bsdf::LayeredBsdf = layered_bsdf_new();
}

/// Runs every hot call over seeds and direction pairs; returns a checksum so nothing is
/// optimised away.
fn calls(ms: &[LayeredMaterial], seeds: std::ops::Range<u64>, samples: u32) -> u32 {
    let dirs = [
        ([0.3f32, -0.2, 0.9], [-0.4f32, 0.1, 0.8]),
        ([0.1, 0.7, 0.3], [0.2, 0.3, -0.7]),
        ([-0.1, 0.2, -0.9], [0.5, 0.5, 0.5]),
    ];
    let mut acc = 0u32;
    let p = LayeredShadingPoint::default();
    // Made outside the counted calls, as a renderer makes one per thread.
    let bsdf = BSDF.with(|b| *b);
    for m in ms {
        acc ^= unsafe { layered_bsdf_resolve(bsdf, m, &p) } as u32;
        for seed in seeds.clone() {
            for (wi, wo) in dirs {
                unsafe {
                    let mut f = [0.0f32; 3];
                    acc ^=
                        layered_eval(m, &p, wi.as_ptr(), wo.as_ptr(), seed, f.as_mut_ptr()) as u32;
                    let mut st = LayeredEvalStats::default();
                    acc ^= layered_eval_ex(
                        m,
                        std::ptr::null(),
                        wi.as_ptr(),
                        wo.as_ptr(),
                        seed,
                        samples,
                        f.as_mut_ptr(),
                        &mut st,
                    ) as u32;
                    let mut s = LayeredSample::default();
                    acc ^= layered_sample(m, &p, wi.as_ptr(), seed, &mut s) as u32;
                    let u = [0.25, 0.5, (seed % 7) as f32 / 7.0];
                    acc ^= layered_sample_ex(m, &p, wi.as_ptr(), seed, u.as_ptr(), &mut s) as u32;
                    let mut pd = 0.0;
                    acc ^= layered_pdf(m, &p, wi.as_ptr(), wo.as_ptr(), seed, &mut pd) as u32;
                    acc ^= f[0].to_bits() ^ s.weight[1].to_bits() ^ pd.to_bits();
                    // The same queries on the resolved handle.
                    acc ^= layered_bsdf_eval(bsdf, wi.as_ptr(), wo.as_ptr(), seed, f.as_mut_ptr())
                        as u32;
                    acc ^=
                        layered_bsdf_sample_ex(bsdf, wi.as_ptr(), seed, u.as_ptr(), &mut s) as u32;
                    acc ^= layered_bsdf_pdf(bsdf, wi.as_ptr(), wo.as_ptr(), seed, &mut pd) as u32;
                    acc ^= f[1].to_bits() ^ s.weight[2].to_bits() ^ pd.to_bits();
                }
            }
        }
    }
    acc
}

#[test]
fn hot_calls_do_not_allocate() {
    let ms = materials();
    for m in &ms {
        assert_eq!(
            unsafe { layered_validate(m, std::ptr::null_mut()) },
            LayeredStatus::Ok
        );
    }
    // Warm-up (lazy statics, if any, are allowed to allocate once).
    std::hint::black_box(calls(&ms, 0..4, 4));
    let before = count();
    let sum = calls(&ms, 4..260, 8);
    let n = count() - before;
    std::hint::black_box(sum);
    assert_eq!(
        n,
        0,
        "{n} allocations during {} hot calls",
        ms.len() * (1 + 256 * 3 * 8)
    );
    assert!(
        count() > 0 || cfg!(miri),
        "the counting allocator is not installed"
    );
}

/// Error answers of the hot calls (a bad direction, a NULL output, a texel that is NaN) do not
/// allocate either. Validation failures of the descriptor are measured separately (below).
#[test]
fn hot_call_errors_do_not_allocate() {
    let m = materials()[1];
    let nan = [f32::NAN, 0.0, 1.0];
    let wo = [0.0f32, 0.0, 1.0];
    let _ = unsafe {
        let mut f = [0.0f32; 3];
        layered_eval(
            &m,
            std::ptr::null(),
            nan.as_ptr(),
            wo.as_ptr(),
            0,
            f.as_mut_ptr(),
        )
    };
    let before = count();
    for seed in 0..200 {
        unsafe {
            let mut f = [0.0f32; 3];
            let st = layered_eval(
                &m,
                std::ptr::null(),
                nan.as_ptr(),
                wo.as_ptr(),
                seed,
                f.as_mut_ptr(),
            );
            assert_eq!(st, LayeredStatus::InvalidDirection);
            let st = layered_pdf(
                &m,
                std::ptr::null(),
                wo.as_ptr(),
                nan.as_ptr(),
                seed,
                f.as_mut_ptr(),
            );
            assert_eq!(st, LayeredStatus::InvalidDirection);
            let st = layered_sample(
                &m,
                std::ptr::null(),
                wo.as_ptr(),
                seed,
                std::ptr::null_mut(),
            );
            assert_eq!(st, LayeredStatus::NullPointer);
        }
    }
    assert_eq!(count() - before, 0, "error answers allocated");
}
