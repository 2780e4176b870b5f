//! Concurrency: many threads calling eval/eval_ex/sample/pdf on shared descriptors (one of
//! them textured through a thread-safe callback) give results bit-identical to a serial run,
//! whatever the interleaving of materials, seeds and threads; and the C host, built with
//! ThreadSanitizer, renders with several threads without a report.
//!
//! ThreadSanitizer for the Rust side needs nightly (`-Zsanitizer=thread` and `-Zbuild-std`, with
//! the rust-src component); see SECURITY.md for what was tried. The C host test instruments
//! the host and its texture callback; liblayered itself is linked uninstrumented.

use std::ffi::c_void;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

use layered::ffi::*;
use layered::*;

// ---------------------------------------------------------------------------------------------
// Materials

fn material(layers: &[LayeredLayer]) -> LayeredMaterial {
    let mut m = LayeredMaterial::new();
    for l in layers {
        assert!(m.push(*l));
    }
    m
}

/// A texture callback: a pure function of the query, counting its calls atomically.
struct Tex {
    calls: AtomicUsize,
}

unsafe extern "C" fn tex_fn(user: *mut c_void, q: *const LayeredTextureQuery, out: *mut f32) {
    let t = &*(user as *const Tex);
    t.calls.fetch_add(1, Ordering::Relaxed);
    let q = &*q;
    let h = |k: f32| 0.5 + 0.4 * (q.uv[0] * 9.1 + q.uv[1] * 4.3 + k).sin();
    let k = q.texture as f32 + q.layer as f32 * 0.37;
    let v = if q.texture == 7 {
        // A tilted normal.
        [0.3 * (h(k) - 0.5), 0.2, 1.0, 0.0]
    } else {
        [h(k), h(k + 1.0), h(k + 2.0), 1.0]
    };
    std::ptr::copy_nonoverlapping(v.as_ptr(), out, 4);
}

fn tex(id: i32) -> LayeredParam {
    LayeredParam {
        value: [0.0; 3],
        texture: id,
    }
}

fn materials(t: &Tex) -> Vec<LayeredMaterial> {
    let gold = LayeredLayer::conductor([0.18, 0.42, 1.37], [3.42, 2.35, 1.77], 0.2);
    let car_paint = material(&[
        LayeredLayer::dielectric(1.5, 0.05),
        LayeredLayer::medium(0.6, [1.0, 2.0, 4.0], [0.3, 0.5, 0.95], 0.4),
        LayeredLayer::medium(1.0, [0.5, 0.5, 0.5], [0.8, 0.8, 0.8], -0.2),
        LayeredLayer::conductor([1.1, 0.9, 0.8], [6.0, 5.0, 4.0], 0.3),
    ]);
    let coated_diffuse = material(&[
        LayeredLayer::dielectric(1.45, 0.2),
        LayeredLayer::diffuse([0.7, 0.4, 0.2]),
    ]);
    let glass_slab = material(&[
        LayeredLayer::dielectric(1.6, 0.15),
        LayeredLayer::medium(0.5, [0.3, 0.6, 0.9], [0.9, 0.9, 0.9], 0.6),
        LayeredLayer::dielectric(1.0, 0.25),
    ]);
    let mut bidirectional = car_paint;
    bidirectional.estimator = LayeredEstimator::Bidirectional as u32;
    let mut two_sided = material(&[LayeredLayer::dielectric(1.3, 0.3), gold]);
    two_sided.flags = LAYERED_FLAG_TWO_SIDED;
    let mut textured = material(&[
        LayeredLayer {
            alpha_u: tex(1),
            normal_map: 7,
            ..LayeredLayer::dielectric(1.5, 0.1)
        },
        LayeredLayer {
            sigma_t: tex(2),
            albedo: tex(3),
            ..LayeredLayer::medium(0.8, [1.0; 3], [0.5; 3], 0.3)
        },
        LayeredLayer {
            albedo: tex(4),
            normal_map: 7,
            ..LayeredLayer::diffuse([0.5; 3])
        },
    ]);
    textured.texture_fn = Some(tex_fn);
    textured.texture_user = t as *const Tex as *mut c_void;
    vec![
        car_paint,
        coated_diffuse,
        glass_slab,
        bidirectional,
        two_sided,
        textured,
    ]
}

/// One job: material index, seed, wi, wo, shading point.
#[derive(Clone, Copy)]
struct Job {
    m: usize,
    seed: u64,
    wi: [f32; 3],
    wo: [f32; 3],
    uv: [f32; 2],
}

fn jobs(n: usize, materials: usize) -> Vec<Job> {
    (0..n)
        .map(|i| {
            let h = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
            let u = |s: u32| ((h >> s) & 0xFFFF) as f32 / 65535.0;
            let dir = |a: f32, b: f32, below: bool| {
                let (t, p) = (a * 1.5, b * std::f32::consts::TAU);
                let z = if below { -t.cos() } else { t.cos() };
                [t.sin() * p.cos(), t.sin() * p.sin(), z]
            };
            Job {
                m: i % materials,
                seed: h,
                wi: dir(u(0), u(16), i % 11 == 3),
                wo: dir(u(32), u(48), i % 5 == 1),
                uv: [u(8), u(24)],
            }
        })
        .collect()
}

/// eval (1 path), eval_ex (3 paths, with statistics), sample, and pdf at wo and at the sampled
/// direction, as bits.
fn run(m: &LayeredMaterial, j: &Job) -> Vec<u32> {
    let p = LayeredShadingPoint {
        uv: j.uv,
        primitive_id: j.seed as u32 % 7,
        ..Default::default()
    };
    let mut v = Vec::with_capacity(24);
    unsafe {
        let mut f = [0.0f32; 3];
        v.push(layered_eval(m, &p, j.wi.as_ptr(), j.wo.as_ptr(), j.seed, f.as_mut_ptr()) as u32);
        v.extend(f.map(f32::to_bits));
        let mut st = LayeredEvalStats::default();
        v.push(layered_eval_ex(
            m,
            &p,
            j.wi.as_ptr(),
            j.wo.as_ptr(),
            j.seed,
            3,
            f.as_mut_ptr(),
            &mut st,
        ) as u32);
        v.extend(f.map(f32::to_bits));
        v.extend(st.std_error.map(f32::to_bits));
        v.push(st.vertices as u32);
        let mut s = LayeredSample::default();
        v.push(layered_sample(m, &p, j.wi.as_ptr(), j.seed, &mut s) as u32);
        v.extend(s.wo.map(f32::to_bits));
        v.extend(s.weight.map(f32::to_bits));
        v.extend([s.pdf.to_bits(), s.flags]);
        let mut pd = 0.0f32;
        v.push(layered_pdf(m, &p, j.wi.as_ptr(), j.wo.as_ptr(), j.seed, &mut pd) as u32);
        v.push(pd.to_bits());
        if s.flags != 0 {
            v.push(layered_pdf(m, &p, j.wi.as_ptr(), s.wo.as_ptr(), j.seed, &mut pd) as u32);
            v.push(pd.to_bits());
        }
    }
    v
}

const THREADS: usize = 12;

#[test]
fn threads_match_serial_bit_for_bit() {
    let t = Tex {
        calls: AtomicUsize::new(0),
    };
    let ms = materials(&t);
    for m in &ms {
        assert_eq!(
            unsafe { layered_validate(m, std::ptr::null_mut()) },
            LayeredStatus::Ok
        );
    }
    let jobs = jobs(6000, ms.len());
    let serial: Vec<Vec<u32>> = jobs.iter().map(|j| run(&ms[j.m], j)).collect();
    for (j, r) in jobs.iter().zip(&serial) {
        assert_eq!(r[0], 0, "material {} failed serially", j.m);
    }
    let serial_calls = t.calls.swap(0, Ordering::SeqCst);
    assert!(serial_calls > 0);

    // Round 1: the jobs dealt to 12 threads, odd threads walking backwards, so that every
    // thread interleaves every material and neighbouring seeds run on different threads.
    let mut got: Vec<Option<Vec<u32>>> = vec![None; jobs.len()];
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..THREADS)
            .map(|k| {
                let (ms, jobs) = (&ms, &jobs);
                s.spawn(move || {
                    let mut mine: Vec<usize> = (k..jobs.len()).step_by(THREADS).collect();
                    if k % 2 == 1 {
                        mine.reverse();
                    }
                    mine.into_iter()
                        .map(|i| (i, run(&ms[jobs[i].m], &jobs[i])))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        for h in handles {
            for (i, r) in h.join().unwrap() {
                got[i] = Some(r);
            }
        }
    });
    for (i, r) in got.iter().enumerate() {
        assert_eq!(r.as_ref(), Some(&serial[i]), "round 1, job {i}");
    }
    assert_eq!(
        t.calls.swap(0, Ordering::SeqCst),
        serial_calls,
        "texture calls"
    );

    // Round 2: every thread runs the same 500 jobs at once, each in its own order (the same
    // call on the same descriptor from 12 threads at the same time).
    let subset: Vec<usize> = (0..500).map(|i| (i * 12 + 5) % jobs.len()).collect();
    std::thread::scope(|s| {
        for k in 0..THREADS {
            let (ms, jobs, subset, serial) = (&ms, &jobs, &subset, &serial);
            s.spawn(move || {
                for n in 0..subset.len() {
                    let i = subset[(n * (2 * k + 1) + k) % subset.len()];
                    assert_eq!(
                        run(&ms[jobs[i].m], &jobs[i]),
                        serial[i],
                        "round 2, thread {k}, job {i}"
                    );
                }
            });
        }
    });
}

// ---------------------------------------------------------------------------------------------
// The C host under ThreadSanitizer

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .map(|p| if p.is_absolute() { p } else { root().join(p) })
        .unwrap_or_else(|| root().join("target"))
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// liblayered.a: `$LAYERED_LIB_DIR`, or built as tests/host.rs builds it (same directory).
fn lib_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("LAYERED_LIB_DIR") {
        let d = PathBuf::from(d);
        return if d.is_absolute() { d } else { root().join(d) };
    }
    let td = target_dir().join("host-lib");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(["build", "--release", "--lib", "--target-dir"])
        .arg(&td)
        .current_dir(root())
        .output()
        .expect("cannot run cargo");
    assert!(out.status.success(), "cargo build: {}", text(&out.stderr));
    td.join("release")
}

/// Embree and TBB are not instrumented: TSan cannot see their synchronisation and reports
/// their internal allocations as races. Reports with a frame in them are suppressed; every
/// other report (the host, its texture callback, calls into liblayered) fails the test.
const SUPPRESSIONS: &str = "race:libembree3.so\nrace:libtbb.so\n\
                            called_from_lib:libembree3.so\ncalled_from_lib:libtbb.so\n";

#[test]
fn c_host_under_thread_sanitizer() {
    for (path, pkg) in [
        ("/usr/include/embree3/rtcore.h", "libembree-dev"),
        ("/usr/include/stb/stb_image.h", "libstb-dev"),
    ] {
        assert!(
            Path::new(path).exists(),
            "{path} is missing: install {pkg} (scripts/deps.sh)"
        );
    }
    let build = target_dir().join("host-build").join("pathtracer-tsan");
    let out = Command::new("make")
        .arg("-C")
        .arg(root().join("c_examples/pathtracer"))
        .arg(format!("LAYERED_LIB_DIR={}", lib_dir().display()))
        .arg(format!("BUILD={}", build.display()))
        .arg("SAN=thread")
        .output()
        .expect("cannot run make");
    assert!(
        out.status.success(),
        "make SAN=thread: {}{}",
        text(&out.stdout),
        text(&out.stderr)
    );
    let dir = target_dir().join("host-tests").join("tsan");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let supp = dir.join("tsan.supp");
    std::fs::write(&supp, SUPPRESSIONS).unwrap();
    let stem = dir.join("tsan");
    let out = Command::new(build.join("pathtracer"))
        .args(["--quiet", "--width", "24", "--height", "24", "--spp", "2"])
        .args([
            "--threads",
            "4",
            "--camera",
            "0,1.25,2.5,0,0.4,0,52",
            "--out",
        ])
        .arg(&stem)
        .args(["scenes/demo/demo.obj", "scenes/demo/materials.json"])
        .current_dir(root())
        .env(
            "TSAN_OPTIONS",
            format!(
                "suppressions={} halt_on_error=0 exitcode=66 report_signal_unsafe=0",
                supp.display()
            ),
        )
        .output()
        .expect("cannot run the TSan host");
    let stderr = text(&out.stderr);
    assert!(
        !stderr.contains("ThreadSanitizer"),
        "ThreadSanitizer reports:\n{stderr}"
    );
    assert_eq!(out.status.code(), Some(0), "TSan host: {stderr}");
    assert!(stem.with_extension("pfm").exists(), "no image written");
}
