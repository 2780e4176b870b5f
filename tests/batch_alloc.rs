//! The batch calls allocate nothing per row: on the calling thread alone (threads = 1) a call
//! allocates nothing at all, and on a pool what it allocates (rayon's bookkeeping) does not
//! grow with the number of rows. A counting global allocator sees every thread.

use std::alloc::{GlobalAlloc, Layout, System};
use std::ptr::{null, null_mut};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

use layered::ffi::*;
use layered::*;

struct Counting;

static COUNT: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        COUNT.fetch_add(1, Ordering::Relaxed);
        System.alloc(l)
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l)
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        COUNT.fetch_add(1, Ordering::Relaxed);
        System.alloc_zeroed(l)
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        COUNT.fetch_add(1, Ordering::Relaxed);
        System.realloc(p, l, n)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The tests of this file run one at a time: the counter is global.
static SERIAL: Mutex<()> = Mutex::new(());

unsafe extern "C" fn tex_fn(
    _: *mut std::ffi::c_void,
    q: *const LayeredTextureQuery,
    out: *mut f32,
) {
    let u = (*q).uv[0];
    std::ptr::copy_nonoverlapping([0.2 + 0.5 * u, 0.5, 0.7, 0.0].as_ptr(), out, 4);
}

fn materials() -> Vec<LayeredMaterial> {
    let mut plain = LayeredMaterial::new();
    plain.push(LayeredLayer::dielectric(1.5, 0.1));
    plain.push(LayeredLayer::medium(0.5, [1.0, 2.0, 3.0], [0.8; 3], 0.3));
    plain.push(LayeredLayer::diffuse([0.6; 3]));
    let mut tex = plain;
    tex.texture_fn = Some(tex_fn);
    tex.layers[2].albedo = LayeredParam {
        value: [0.5; 3],
        texture: 4,
    };
    vec![plain, tex]
}

struct Rows {
    wi: Vec<f32>,
    wo: Vec<f32>,
    points: Vec<LayeredShadingPoint>,
    f: Vec<f32>,
    stats: Vec<LayeredEvalStats>,
    samples: Vec<LayeredSample>,
    pdf: Vec<f32>,
    status: Vec<u32>,
}

fn rows(n: usize) -> Rows {
    Rows {
        wi: [0.3f32, 0.1, 0.9].repeat(n),
        wo: [-0.4f32, 0.2, 0.8].repeat(n),
        points: (0..n)
            .map(|i| LayeredShadingPoint {
                uv: [i as f32 / n as f32, 0.5],
                ..Default::default()
            })
            .collect(),
        f: vec![0.0; 3 * n],
        stats: vec![LayeredEvalStats::default(); n],
        samples: vec![LayeredSample::default(); n],
        pdf: vec![0.0; n],
        status: vec![0; n],
    }
}

/// Allocations made by one eval, sample and pdf batch call each over `r`.
fn allocations(m: &LayeredMaterial, r: &mut Rows, threads: u32, points: bool) -> u64 {
    let n = r.pdf.len();
    let p = if points { r.points.as_ptr() } else { null() };
    let before = COUNT.load(Ordering::SeqCst);
    let s = unsafe {
        [
            layered_eval_batch(
                m,
                n,
                p,
                r.wi.as_ptr(),
                r.wo.as_ptr(),
                1,
                2,
                threads,
                r.f.as_mut_ptr(),
                r.stats.as_mut_ptr(),
                r.status.as_mut_ptr(),
                null_mut(),
            ),
            layered_sample_batch(
                m,
                n,
                p,
                r.wi.as_ptr(),
                1,
                threads,
                r.samples.as_mut_ptr(),
                r.status.as_mut_ptr(),
                null_mut(),
            ),
            layered_pdf_batch(
                m,
                n,
                p,
                r.wi.as_ptr(),
                r.wo.as_ptr(),
                1,
                threads,
                r.pdf.as_mut_ptr(),
                r.status.as_mut_ptr(),
                null_mut(),
            ),
        ]
    };
    let after = COUNT.load(Ordering::SeqCst);
    assert_eq!(s, [LayeredStatus::Ok; 3]);
    after - before
}

#[test]
fn calling_thread_only_allocates_nothing() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut r = rows(2000);
    for m in materials() {
        for points in [false, true] {
            allocations(&m, &mut r, 1, points);
            assert_eq!(allocations(&m, &mut r, 1, points), 0, "points {points}");
        }
    }
}

#[test]
fn pool_allocations_do_not_grow_with_rows() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (mut small, mut large) = (rows(16), rows(20_000));
    for m in materials() {
        for threads in [2, 0] {
            // Warm up: the pool, and rayon's per-thread queues.
            allocations(&m, &mut large, threads, true);
            allocations(&m, &mut small, threads, true);
            let a = (0..3)
                .map(|_| allocations(&m, &mut small, threads, true))
                .max()
                .unwrap();
            let b = (0..3)
                .map(|_| allocations(&m, &mut large, threads, true))
                .min()
                .unwrap();
            eprintln!("{threads} threads: {a} allocations for 16 rows, {b} for 20000");
            // 20000 rows are 1250x as many as 16; a per-row allocation would show thousands.
            assert!(
                b <= a + 32,
                "{threads} threads: {a} allocations for 16 rows, {b} for 20000"
            );
        }
    }
}
