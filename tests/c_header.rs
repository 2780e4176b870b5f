//! The C side of the ABI: include/layered.h compiles alone as C and C++ with every warning an
//! error, and a C program (tests/c/abi_smoke.c, built as C99 and as C++11) linked against
//! liblayered.a calls the API and prints results that match the same calls made from Rust,
//! with the same struct layout.
//!
//! liblayered.a is built by the test itself into `target/c-abi` (a separate target directory:
//! `cargo test` holds the lock on the main one). The compilers are `cc` and `c++`, or `$CC` and
//! `$CXX`.

use std::collections::HashMap;
use std::mem::{offset_of, size_of};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use layered::ffi::*;
use layered::*;

const WARNINGS: [&str; 4] = ["-Wall", "-Wextra", "-Wpedantic", "-Werror"];

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn scratch() -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("c_header");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn cc() -> String {
    std::env::var("CC").unwrap_or_else(|_| "cc".into())
}

fn cxx() -> String {
    std::env::var("CXX").unwrap_or_else(|_| "c++".into())
}

fn describe(cmd: &Command) -> String {
    let mut s = cmd.get_program().to_string_lossy().into_owned();
    for a in cmd.get_args() {
        s.push(' ');
        s.push_str(&a.to_string_lossy());
    }
    s
}

/// Runs `cmd`; panics with its stdout and stderr unless it exits with 0.
fn run(cmd: &mut Command) -> Output {
    let line = describe(cmd);
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run `{line}`: {e}"));
    if !out.status.success() {
        panic!(
            "`{line}` failed ({})\n--- stdout\n{}\n--- stderr\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    out
}

/// Builds liblayered.a once per test process and returns its path.
fn static_lib() -> &'static Path {
    static LIB: OnceLock<PathBuf> = OnceLock::new();
    LIB.get_or_init(|| {
        let target = root().join("target").join("c-abi");
        let mut cmd = Command::new(env!("CARGO"));
        cmd.current_dir(root())
            .args(["build", "--release", "--lib", "--target-dir"])
            .arg(&target)
            .env_remove("CARGO_TARGET_DIR")
            .env_remove("CARGO_BUILD_TARGET");
        run(&mut cmd);
        let lib = target.join("release").join("liblayered.a");
        assert!(lib.is_file(), "{} was not built", lib.display());
        lib
    })
}

fn header_only_source() -> PathBuf {
    root().join("tests/c/header_only.c")
}

/// Compiles the include-only file with `compiler` as `lang` (`c` or `c++`) and `std`.
fn syntax_check(compiler: &str, lang: &str, std: &str) {
    let mut cmd = Command::new(compiler);
    cmd.arg(format!("-std={std}"))
        .args(WARNINGS)
        .arg("-I")
        .arg(root().join("include"))
        .args(["-fsyntax-only", "-x", lang])
        .arg(header_only_source());
    run(&mut cmd);
}

#[test]
fn header_compiles_alone_as_c99() {
    syntax_check(&cc(), "c", "c99");
}

#[test]
fn header_compiles_alone_as_c11() {
    syntax_check(&cc(), "c", "c11");
}

#[test]
fn header_compiles_alone_as_cxx11() {
    syntax_check(&cxx(), "c++", "c++11");
}

#[test]
fn header_compiles_alone_as_cxx17() {
    syntax_check(&cxx(), "c++", "c++17");
}

/// Every macro the header defines carries the library's prefix. Known bug: cbindgen also
/// exports `MAX` (src/stack.rs) and `PATH_CAP` (src/estimator/unidirectional.rs), and `MAX`
/// collides with `<sys/param.h>` and with many programs' own `MAX(a, b)`.
#[test]
fn header_defines_only_prefixed_macros() {
    let macros = |file: &Path| -> Vec<String> {
        let mut cmd = Command::new(cc());
        cmd.args(["-std=c99", "-dM", "-E", "-I"])
            .arg(root().join("include"))
            .arg(file);
        String::from_utf8(run(&mut cmd).stdout)
            .unwrap()
            .lines()
            .filter_map(|l| l.strip_prefix("#define "))
            .map(|l| l.split([' ', '(']).next().unwrap().to_owned())
            .collect()
    };
    let empty = scratch().join("empty.c");
    std::fs::write(&empty, "#include <stddef.h>\n#include <stdint.h>\n").unwrap();
    let base = macros(&empty);
    let ours: Vec<String> = macros(&header_only_source())
        .into_iter()
        .filter(|m| !base.contains(m))
        .collect();
    assert!(ours.iter().any(|m| m == "LAYERED_MAX_LAYERS"), "{ours:?}");
    let bad: Vec<&String> = ours.iter().filter(|m| !m.starts_with("LAYERED_")).collect();
    assert!(bad.is_empty(), "unprefixed macros in layered.h: {bad:?}");
}

// ---------------------------------------------------------------------------------------------
// The C program

/// Builds tests/c/abi_smoke.c as `lang` with `std`, links it against liblayered.a, runs it and
/// returns its output lines keyed by their first word (repeated keys keep every line).
fn run_smoke(lang: &str, std: &str) -> HashMap<String, Vec<Vec<String>>> {
    let lib = static_lib();
    let exe = scratch().join(format!("abi_smoke_{}", std.replace('+', "x")));
    let compiler = if lang == "c" { cc() } else { cxx() };
    let mut cmd = Command::new(compiler);
    cmd.arg(format!("-std={std}"))
        .args(WARNINGS)
        .arg("-I")
        .arg(root().join("include"))
        .args(["-x", lang])
        .arg(root().join("tests/c/abi_smoke.c"))
        .args(["-x", "none"])
        .arg(lib)
        .args(["-lpthread", "-ldl", "-lm", "-o"])
        .arg(&exe);
    run(&mut cmd);
    let out = Command::new(&exe)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", exe.display()));
    let stdout = String::from_utf8(out.stdout).expect("output is not UTF-8");
    assert!(
        out.status.success(),
        "{} exited with {}\n--- stdout\n{stdout}\n--- stderr\n{}",
        exe.display(),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let mut lines: HashMap<String, Vec<Vec<String>>> = HashMap::new();
    for line in stdout.lines() {
        let mut words = line.split_whitespace().map(str::to_owned);
        let Some(key) = words.next() else { continue };
        lines.entry(key).or_default().push(words.collect());
    }
    lines
}

fn one<'a>(lines: &'a HashMap<String, Vec<Vec<String>>>, key: &str) -> &'a [String] {
    match lines.get(key).map(Vec::as_slice) {
        Some([v]) => v,
        other => panic!("expected one line `{key}`, got {other:?}"),
    }
}

fn many<'a>(lines: &'a HashMap<String, Vec<Vec<String>>>, key: &str) -> &'a [Vec<String>] {
    lines.get(key).unwrap_or_else(|| panic!("no line `{key}`"))
}

fn num<T: std::str::FromStr>(s: &str) -> T
where
    T::Err: std::fmt::Debug,
{
    s.parse()
        .unwrap_or_else(|e| panic!("cannot parse {s:?}: {e:?}"))
}

fn floats(words: &[String]) -> Vec<f32> {
    words.iter().map(|w| num::<f32>(w)).collect()
}

/// The C program's material, built from Rust.
fn two_layers() -> LayeredMaterial {
    let mut m = LayeredMaterial::new();
    assert!(m.push(LayeredLayer::dielectric(1.5, 0.2)));
    assert!(m.push(LayeredLayer::diffuse([0.8, 0.6, 0.4])));
    m
}

const WI: [f32; 3] = [0.3, -0.2, 0.9];
const WO: [f32; 3] = [-0.4, 0.1, 0.8];

fn point() -> LayeredShadingPoint {
    LayeredShadingPoint {
        uv: [0.25, 0.5],
        ..Default::default()
    }
}

/// C and Rust may be built with different optimisation settings; results must agree to
/// rounding (in practice they are identical).
fn close(c: f32, r: f32) -> bool {
    (c - r).abs() <= 1e-6 * c.abs().max(r.abs()) + 1e-30
}

fn check_smoke(lines: &HashMap<String, Vec<Vec<String>>>) {
    assert_eq!(one(lines, "failures"), ["0"]);
    assert_eq!(num::<u32>(&one(lines, "version")[0]), layered_version());
    let abi = [
        LAYERED_ABI_VERSION.to_string(),
        LAYERED_ABI_VERSION.to_string(),
    ];
    assert_eq!(one(lines, "abi_version"), abi);
    assert_eq!(layered_abi_version(), LAYERED_ABI_VERSION);
    assert_eq!(one(lines, "status_str_ok"), ["ok"]);
    assert_eq!(one(lines, "status_str_unknown"), ["1"]);

    // Layout: C's sizeof/offsetof equal Rust's.
    let rust_layout: HashMap<&str, usize> = [
        ("sizeof_material", size_of::<LayeredMaterial>()),
        ("sizeof_layer", size_of::<LayeredLayer>()),
        ("sizeof_param", size_of::<LayeredParam>()),
        ("sizeof_error", size_of::<LayeredError>()),
        ("sizeof_sample", size_of::<LayeredSample>()),
        ("sizeof_stats", size_of::<LayeredEvalStats>()),
        ("sizeof_point", size_of::<LayeredShadingPoint>()),
        ("sizeof_query", size_of::<LayeredTextureQuery>()),
        ("material_flags", offset_of!(LayeredMaterial, flags)),
        (
            "material_texture_fn",
            offset_of!(LayeredMaterial, texture_fn),
        ),
        (
            "material_texture_user",
            offset_of!(LayeredMaterial, texture_user),
        ),
        ("material_layers", offset_of!(LayeredMaterial, layers)),
        ("layer_normal_map", offset_of!(LayeredLayer, normal_map)),
        ("layer_g", offset_of!(LayeredLayer, g)),
        ("layer_phase", offset_of!(LayeredLayer, phase)),
        ("layer_sggx_offdiag", offset_of!(LayeredLayer, sggx_offdiag)),
        ("error_field", offset_of!(LayeredError, field)),
        ("error_message", offset_of!(LayeredError, message)),
        ("sample_pdf", offset_of!(LayeredSample, pdf)),
        ("stats_vertices", offset_of!(LayeredEvalStats, vertices)),
        ("stats_std_error", offset_of!(LayeredEvalStats, std_error)),
        (
            "query_primitive_id",
            offset_of!(LayeredTextureQuery, primitive_id),
        ),
        (
            "point_primitive_id",
            offset_of!(LayeredShadingPoint, primitive_id),
        ),
    ]
    .into_iter()
    .collect();
    let c_layout = many(lines, "layout");
    assert_eq!(c_layout.len(), rust_layout.len());
    for w in c_layout {
        let rust = rust_layout
            .get(w[0].as_str())
            .unwrap_or_else(|| panic!("unknown layout line {w:?}"));
        assert_eq!(num::<usize>(&w[1]), *rust, "layout {}", w[0]);
    }

    // Validation and its errors.
    assert_eq!(one(lines, "validate"), ["0"]);
    let s = |st: LayeredStatus| (st as u32).to_string();
    let e = one(lines, "error_struct_size");
    let want = [s(LayeredStatus::StructSize), s(LayeredStatus::StructSize)];
    assert_eq!(
        e,
        [&want[..], &["-1".into(), "struct_size".into(), "1".into()]].concat()
    );
    let e = one(lines, "error_ior");
    assert_eq!(
        e[..2],
        [
            s(LayeredStatus::InvalidValue),
            s(LayeredStatus::InvalidValue)
        ]
    );
    assert_eq!(e[2..], ["0", "ior", "1"]);
    let e = one(lines, "error_texture");
    assert_eq!(
        e[..2],
        [
            s(LayeredStatus::TextureMissing),
            s(LayeredStatus::TextureMissing)
        ]
    );
    assert_eq!(e[2..], ["1", "albedo", "1"]);
    assert_eq!(one(lines, "error_null"), [s(LayeredStatus::NullPointer)]);
    // The texture list of a JSON library, and its errors, as C sees them.
    assert_eq!(
        one(lines, "json_textures"),
        [
            s(LayeredStatus::Ok),
            "2".into(),
            "wood.png".into(),
            "maps/n.png".into()
        ]
    );
    assert_eq!(
        one(lines, "json_textures_null"),
        [s(LayeredStatus::NullPointer)]
    );
    let short = s(LayeredStatus::BufferTooSmall);
    assert_eq!(
        one(lines, "json_textures_short"),
        [short.clone(), short, "-1".into(), "cap".into(), "1".into()]
    );
    let schema = s(LayeredStatus::JsonSchema);
    assert_eq!(
        one(lines, "json_textures_bad"),
        [
            schema.clone(),
            schema,
            "-1".into(),
            "textures".into(),
            "1".into()
        ]
    );
    assert_eq!(one(lines, "json_textures_bad_at"), ["2", "24"]);
    let e = floats(&one(lines, "error_direction")[1..]);
    assert_eq!(
        one(lines, "error_direction")[0],
        s(LayeredStatus::InvalidDirection)
    );
    assert_eq!(e, [-7.0; 3], "eval wrote its output on error");

    // The resolved handle: unresolved at first, then the one-shot calls' numbers exactly.
    let unresolved = (LayeredStatus::Unresolved as u32).to_string();
    assert_eq!(one(lines, "bsdf_unresolved"), [unresolved]);
    for key in ["eval", "sample", "sample_ex", "pdf"] {
        let bsdf = many(lines, &format!("bsdf_{key}"));
        assert_eq!(bsdf.len(), 16, "bsdf_{key}");
        assert_eq!(bsdf, many(lines, key), "bsdf_{key} differs from {key}");
    }

    // eval / sample / pdf per seed: finite, non-negative, equal to the Rust calls.
    let m = two_layers();
    let p = point();
    let evals = many(lines, "eval");
    let samples = many(lines, "sample");
    let pdfs = many(lines, "pdf");
    let textured = many(lines, "textured_eval");
    assert_eq!(evals.len(), 16);
    assert_eq!((samples.len(), pdfs.len(), textured.len()), (16, 16, 16));
    let mut positive = 0;
    let mut sampled = 0;
    for seed in 0..16u64 {
        let e = &evals[seed as usize];
        assert_eq!(num::<u64>(&e[0]), seed);
        let f = floats(&e[1..]);
        assert_eq!(f.len(), 3);
        assert!(f.iter().all(|x| x.is_finite() && *x >= 0.0), "eval {f:?}");
        positive += f.iter().any(|&x| x > 0.0) as u32;
        let mut rf = [0.0f32; 3];
        let st = unsafe { layered_eval(&m, &p, WI.as_ptr(), WO.as_ptr(), seed, rf.as_mut_ptr()) };
        assert_eq!(st, LayeredStatus::Ok);
        assert!(
            f.iter().zip(&rf).all(|(&c, &r)| close(c, r)),
            "seed {seed}: C eval {f:?}, Rust {rf:?}"
        );
        // The C texture callback gives the same albedo as the constant: the same result.
        let t = &textured[seed as usize];
        assert_eq!(num::<u64>(&t[0]), seed);
        assert_eq!(floats(&t[1..]), f, "seed {seed}: textured eval differs");

        let sm = &samples[seed as usize];
        assert_eq!(num::<u64>(&sm[0]), seed);
        let v = floats(&sm[1..8]);
        let flags: u32 = num(&sm[8]);
        assert!(v.iter().all(|x| x.is_finite()), "sample {v:?}");
        assert!(v[3..].iter().all(|&x| x >= 0.0), "sample {v:?}");
        let mut rs = LayeredSample::default();
        let st = unsafe { layered_sample(&m, &p, WI.as_ptr(), seed, &mut rs) };
        assert_eq!(st, LayeredStatus::Ok);
        assert_eq!(flags, rs.flags, "seed {seed}: sample flags");
        let r: Vec<f32> = rs
            .wo
            .iter()
            .chain(&rs.weight)
            .chain([&rs.pdf])
            .copied()
            .collect();
        assert!(
            v.iter().zip(&r).all(|(&c, &r)| close(c, r)),
            "seed {seed}: C sample {v:?}, Rust {r:?}"
        );
        if flags != 0 {
            sampled += 1;
            assert_eq!(flags, LAYERED_SAMPLE_REFLECTION, "an opaque stack reflects");
            assert!(v[2] > 0.0 && v[6] > 0.0, "sample {v:?}");
        }

        // sample_ex: the same as Rust's with the same numbers.
        let sx = &many(lines, "sample_ex")[seed as usize];
        assert_eq!(num::<u64>(&sx[0]), seed);
        let u = [0.0625 * seed as f32, 0.5, 0.75];
        let mut rs = LayeredSample::default();
        let st = unsafe { layered_sample_ex(&m, &p, WI.as_ptr(), seed, u.as_ptr(), &mut rs) };
        assert_eq!(st, LayeredStatus::Ok);
        assert_eq!(num::<u32>(&sx[8]), rs.flags, "seed {seed}: sample_ex flags");
        let r = [rs.wo, rs.weight, [rs.pdf; 3]].concat();
        let c = floats(&sx[1..8]);
        assert!(
            c.iter().zip(&r).all(|(&c, &r)| close(c, r)),
            "seed {seed}: C sample_ex {c:?}, Rust {r:?}"
        );

        let pd = &pdfs[seed as usize];
        assert_eq!(num::<u64>(&pd[0]), seed);
        let c: f32 = num(&pd[1]);
        let mut r = 0.0f32;
        let st = unsafe { layered_pdf(&m, &p, WI.as_ptr(), WO.as_ptr(), seed, &mut r) };
        assert_eq!(st, LayeredStatus::Ok);
        assert!(c.is_finite() && c > 0.0, "pdf {c}");
        assert!(close(c, r), "seed {seed}: C pdf {c}, Rust {r}");
    }
    assert!(positive >= 8, "eval is mostly zero: {evals:?}");
    assert!(
        sampled >= 2,
        "sample never returned a direction: {samples:?}"
    );
    assert_eq!(one(lines, "texture_calls"), ["16"], "one call per eval");

    // eval_ex: a mean over 4096 paths with its standard error.
    let e = one(lines, "eval_ex");
    let v = floats(&e[..6]);
    assert!(
        v.iter().all(|x| x.is_finite() && *x >= 0.0),
        "eval_ex {v:?}"
    );
    assert!(v[..3].iter().all(|&x| x > 0.0), "eval_ex {v:?}");
    assert!(
        v[3..].iter().zip(&v[..3]).all(|(se, f)| se < f),
        "eval_ex {v:?}"
    );
    assert_eq!(e[6..], ["4096", "0"]);
    let mut rf = [0.0f32; 3];
    let st = unsafe {
        layered_eval_ex(
            &m,
            std::ptr::null(),
            WI.as_ptr(),
            WO.as_ptr(),
            42,
            4096,
            rf.as_mut_ptr(),
            std::ptr::null_mut(),
        )
    };
    assert_eq!(st, LayeredStatus::Ok);
    assert!(
        v[..3].iter().zip(&rf).all(|(&c, &r)| close(c, r)),
        "C eval_ex {v:?}, Rust {rf:?}"
    );
}

#[test]
fn c99_program_calls_the_api() {
    check_smoke(&run_smoke("c", "c99"));
}

#[test]
fn cxx11_program_calls_the_api() {
    check_smoke(&run_smoke("c++", "c++11"));
}

#[test]
fn static_lib_exports_the_api() {
    // Every entry point of the header is a defined global symbol of liblayered.a.
    let header = std::fs::read_to_string(root().join("include/layered.h")).unwrap();
    let functions: Vec<&str> = header
        .lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .filter_map(|l| {
            let (head, _) = l.split_once('(')?;
            let name = head.split_whitespace().last()?.trim_start_matches('*');
            name.starts_with("layered_").then_some(name)
        })
        .collect();
    assert!(functions.len() >= 10, "{functions:?}");
    let out = run(Command::new("nm")
        .args(["-g", "--defined-only"])
        .arg(static_lib()));
    let symbols = String::from_utf8_lossy(&out.stdout);
    for f in functions {
        assert!(
            symbols
                .lines()
                .any(|l| l.split_whitespace().last() == Some(f)),
            "{f} is not exported by liblayered.a"
        );
    }
}
