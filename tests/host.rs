//! Builds and runs the C side: the Embree host (`c_examples/pathtracer`, also under
//! AddressSanitizer + UndefinedBehaviorSanitizer), the minimal C program and the C++ caller.
//! (The Python package has its own tests: `python/tests`, run by `scripts/test.sh`.)
//!
//! Needs `make`, a C/C++ compiler and Debian's `libembree-dev` + `libstb-dev`
//! (`scripts/demo.sh` installs them). A missing prerequisite fails the test with a message; no
//! test is skipped.
//!
//! The C programs link `liblayered.a`/`.so` from `$LAYERED_LIB_DIR` when set (e.g. `target/release`
//! after `cargo build --release`); otherwise the test builds the library itself with
//! `cargo build --release --lib --target-dir <target>/host-lib` (a separate target directory, so
//! the nested cargo never waits on the lock held by the `cargo test` that runs it). Build outputs
//! of the C programs go to `<target>/host-build/`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .map(|p| if p.is_absolute() { p } else { root().join(p) })
        .unwrap_or_else(|| root().join("target"))
}

fn scratch(name: &str) -> PathBuf {
    let d = target_dir().join("host-tests").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn describe(what: &str, out: &Output) -> String {
    format!(
        "{what}: {}\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        text(&out.stdout),
        text(&out.stderr)
    )
}

/// The directory holding liblayered.a and liblayered.so.
fn lib_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        if let Some(d) = std::env::var_os("LAYERED_LIB_DIR") {
            let d = PathBuf::from(d);
            let d = if d.is_absolute() { d } else { root().join(d) };
            assert!(
                d.join("liblayered.a").exists() && d.join("liblayered.so").exists(),
                "LAYERED_LIB_DIR={} has no liblayered.a/.so (run cargo build --release)",
                d.display()
            );
            return d;
        }
        let td = target_dir().join("host-lib");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let out = Command::new(cargo)
            .args(["build", "--release", "--lib", "--target-dir"])
            .arg(&td)
            .current_dir(root())
            .output()
            .expect("cannot run cargo");
        assert!(
            out.status.success(),
            "{}",
            describe("cargo build --release --lib", &out)
        );
        td.join("release")
    })
}

fn check_prerequisites() {
    for (path, pkg) in [
        ("/usr/include/embree3/rtcore.h", "libembree-dev"),
        ("/usr/include/stb/stb_image.h", "libstb-dev"),
    ] {
        assert!(
            Path::new(path).exists(),
            "{path} is missing: install Debian's {pkg} (apt-get install libembree-dev libstb-dev; \
             scripts/demo.sh does this)"
        );
    }
}

/// Runs `make` in `c_examples/<dir>` with the build directory under target/ and returns the
/// make output. Panics with the compiler's messages on failure.
fn make(dir: &str, build: &str, extra: &[&str]) -> (PathBuf, String) {
    let build_dir = target_dir().join("host-build").join(build);
    let out = Command::new("make")
        .arg("-C")
        .arg(root().join("c_examples").join(dir))
        .arg(format!("LAYERED_LIB_DIR={}", lib_dir().display()))
        .arg(format!("BUILD={}", build_dir.display()))
        .args(extra)
        .output()
        .expect("cannot run make (install make and a C compiler)");
    assert!(
        out.status.success(),
        "{}",
        describe(&format!("make -C c_examples/{dir}"), &out)
    );
    (build_dir, text(&out.stdout) + &text(&out.stderr))
}

fn host() -> &'static Path {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        check_prerequisites();
        make("pathtracer", "pathtracer", &[]).0.join("pathtracer")
    })
}

fn host_san() -> &'static Path {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        check_prerequisites();
        make("pathtracer", "pathtracer-san", &["SAN=1"])
            .0
            .join("pathtracer")
    })
}

fn run(bin: &Path, args: &[&str]) -> Output {
    Command::new(bin)
        .args(args)
        .current_dir(root())
        // LeakSanitizer reports are failures too; abort on the first ASan report.
        .env(
            "ASAN_OPTIONS",
            "detect_leaks=1:abort_on_error=0:exitcode=99",
        )
        .env(
            "UBSAN_OPTIONS",
            "print_stacktrace=1:halt_on_error=1:exitcode=98",
        )
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", bin.display()))
}

/// Reads a PFM written by the host: (width, height, RGB floats top row first).
fn read_pfm(path: &Path) -> (usize, usize, Vec<f32>) {
    let data = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut fields = Vec::new();
    let mut pos = 0;
    while fields.len() < 4 {
        while data[pos].is_ascii_whitespace() {
            pos += 1;
        }
        let start = pos;
        while !data[pos].is_ascii_whitespace() {
            pos += 1;
        }
        fields.push(text(&data[start..pos]));
    }
    pos += 1;
    assert_eq!(fields[0], "PF");
    assert_eq!(fields[3], "-1.0", "little-endian PFM expected");
    let (w, h): (usize, usize) = (fields[1].parse().unwrap(), fields[2].parse().unwrap());
    let floats: Vec<f32> = data[pos..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    assert_eq!(floats.len(), w * h * 3, "PFM size");
    let mut rgb = vec![0.0; w * h * 3];
    for y in 0..h {
        let src = &floats[(h - 1 - y) * w * 3..(h - y) * w * 3];
        rgb[y * w * 3..(y + 1) * w * 3].copy_from_slice(src);
    }
    (w, h, rgb)
}

const DEMO_CAMERA: &str = "0,1.25,2.5,0,0.4,0,52";

fn render_demo(bin: &Path, dir: &Path, name: &str, extra: &[&str]) -> (Output, PathBuf) {
    let stem = dir.join(name);
    let stem_s = stem.to_str().unwrap().to_owned();
    let mut args = vec![
        "--quiet",
        "--width",
        "32",
        "--height",
        "32",
        "--camera",
        DEMO_CAMERA,
        "--out",
        &stem_s,
    ];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["scenes/demo/demo.obj", "scenes/demo/materials.json"]);
    let out = run(bin, &args);
    (out, stem.with_extension("pfm"))
}

#[test]
fn host_builds_with_warnings_as_errors() {
    check_prerequisites();
    let (_, log) = make("pathtracer", "pathtracer-werror", &["-B"]);
    let compiles: Vec<&str> = log
        .lines()
        .filter(|l| l.contains(" -c ") && !l.contains("stb_impl"))
        .collect();
    assert!(
        compiles.len() >= 5,
        "expected the host's compile commands in:\n{log}"
    );
    for l in compiles {
        for flag in ["-Wall", "-Wextra", "-Werror"] {
            assert!(l.contains(flag), "compile command without {flag}: {l}");
        }
    }
}

#[test]
fn stratified_samples_hold_at_every_sample_count() {
    // tests/c/qmc.c checks the host's shuffled, scrambled Sobol pairs (pt.h).
    let dir = scratch("qmc");
    let bin = dir.join("qmc");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let out = Command::new(cc)
        .args(["-O2", "-Wall", "-Wextra", "-Werror", "-o"])
        .arg(&bin)
        .arg(root().join("tests/c/qmc.c"))
        .arg("-I")
        .arg(root().join("c_examples/pathtracer"))
        .arg("-I")
        .arg(root().join("include"))
        .arg("-lm")
        .output()
        .expect("cannot run the C compiler");
    assert!(
        out.status.success(),
        "{}",
        describe("cc tests/c/qmc.c", &out)
    );
    let out = run(&bin, &[]);
    assert!(out.status.success(), "{}", describe("tests/c/qmc.c", &out));
}

#[test]
fn small_render_is_deterministic_across_thread_counts() {
    let dir = scratch("determinism");
    let mut images = Vec::new();
    for threads in ["1", "2"] {
        let (out, pfm) = render_demo(
            host(),
            &dir,
            &format!("t{threads}"),
            &["--spp", "2", "--seed", "7", "--threads", threads],
        );
        assert_eq!(out.status.code(), Some(0), "{}", describe("render", &out));
        let stderr = text(&out.stderr);
        assert!(!stderr.contains("non-finite"), "{stderr}");
        let (w, h, rgb) = read_pfm(&pfm);
        assert_eq!((w, h), (32, 32));
        assert!(
            rgb.iter().all(|v| v.is_finite() && *v >= 0.0),
            "NaN/Inf/negative pixels"
        );
        assert!(rgb.iter().any(|v| *v > 0.0), "the image is black");
        assert!(dir.join(format!("t{threads}.png")).exists());
        images.push(std::fs::read(&pfm).unwrap());
    }
    assert!(
        images[0] == images[1],
        "1 and 2 threads gave different images"
    );

    // Another seed gives another (noisy) image; the same seed in equal-time mode and an exact
    // comparison against itself as a reference run too.
    let (out, pfm) = render_demo(host(), &dir, "seed8", &["--spp", "2", "--seed", "8"]);
    assert_eq!(out.status.code(), Some(0), "{}", describe("render", &out));
    assert!(
        std::fs::read(&pfm).unwrap() != images[0],
        "the seed does not change the image"
    );
    let reference = dir.join("t1.pfm");
    let (out, _) = render_demo(
        host(),
        &dir,
        "timed",
        &[
            "--time",
            "0.3",
            "--seed",
            "7",
            "--reference",
            reference.to_str().unwrap(),
        ],
    );
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        describe("timed render", &out)
    );
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains("MSE") && stdout.contains("relMSE"),
        "{stdout}"
    );
}

/// Writes an OBJ sphere (radius 1 at the origin, smooth normals, uvs) using material `mat`.
fn write_sphere(dir: &Path, mtl: &str) {
    let (nu, nv) = (48, 24);
    let mut s = String::from("mtllib sphere.mtl\n");
    for j in 0..=nv {
        let theta = std::f64::consts::PI * j as f64 / nv as f64;
        for i in 0..=nu {
            let phi = 2.0 * std::f64::consts::PI * i as f64 / nu as f64;
            let (x, y, z) = (
                theta.sin() * phi.cos(),
                theta.cos(),
                -theta.sin() * phi.sin(),
            );
            s += &format!("v {x:.6} {y:.6} {z:.6}\nvn {x:.6} {y:.6} {z:.6}\n");
            s += &format!(
                "vt {:.6} {:.6}\n",
                i as f64 / nu as f64,
                1.0 - j as f64 / nv as f64
            );
        }
    }
    s += "usemtl coat\n";
    for j in 0..nv {
        for i in 0..nu {
            let a = j * (nu + 1) + i + 1;
            let b = a + nu + 1;
            for (p, q, r) in [(a, b, b + 1), (a, b + 1, a + 1)] {
                s += &format!("f {p}/{p}/{p} {q}/{q}/{q} {r}/{r}/{r}\n");
            }
        }
    }
    std::fs::write(dir.join("sphere.obj"), s).unwrap();
    std::fs::write(dir.join("sphere.mtl"), mtl).unwrap();
}

/// Renders the sphere in a uniform white environment twice (two seeds) and checks that the image
/// is ~1 everywhere: the mean within `mean_tol`, and every pixel within a tolerance from the noise
/// measured between the two renders.
fn furnace(name: &str, mtl: &str, json: Option<&str>, extra: &[&str]) -> (f64, f64, f64) {
    let dir = scratch(name);
    write_sphere(&dir, mtl);
    if let Some(j) = json {
        std::fs::write(dir.join("sphere.json"), j).unwrap();
    }
    let mut imgs = Vec::new();
    for seed in ["1", "2"] {
        let stem = dir.join(format!("s{seed}"));
        let mut args = vec![
            "--quiet",
            "--width",
            "32",
            "--height",
            "32",
            "--spp",
            "64",
            "--seed",
            seed,
            "--env",
            "1",
            "--camera",
            "0,0,4,0,0,0,32",
            "--out",
            stem.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let obj = dir.join("sphere.obj");
        let js = dir.join("sphere.json");
        args.push(obj.to_str().unwrap());
        if json.is_some() {
            args.push(js.to_str().unwrap());
        }
        let out = run(host(), &args);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{}",
            describe("furnace render", &out)
        );
        imgs.push(read_pfm(&stem.with_extension("pfm")).2);
    }
    let n = imgs[0].len() as f64;
    let mean: f64 = imgs.iter().flatten().map(|v| *v as f64).sum::<f64>() / (2.0 * n);
    // Per-pixel noise of the average of the two renders, from their difference.
    let var_diff: f64 = imgs[0]
        .iter()
        .zip(&imgs[1])
        .map(|(a, b)| ((a - b) as f64).powi(2))
        .sum::<f64>()
        / n;
    let sigma = (var_diff / 2.0).sqrt() / 2f64.sqrt();
    let tol = 6.0 * sigma + 0.03;
    let worst = imgs[0]
        .iter()
        .zip(&imgs[1])
        .map(|(a, b)| ((*a as f64 + *b as f64) / 2.0 - 1.0).abs())
        .fold(0.0, f64::max);
    eprintln!("{name}: mean {mean:.4}, pixel noise {sigma:.4}, worst |pixel - 1| {worst:.4}");
    (mean, worst, tol)
}

/// The host's own plumbing (NEE, MIS, environment, frames) with its Lambertian preview shading:
/// Kd = 1 must give exactly the environment back.
#[test]
fn white_furnace_host_lambertian() {
    let (mean, worst, tol) = furnace(
        "furnace-lambert",
        "newmtl coat\nKd 1 1 1\n",
        None,
        &["--lambert"],
    );
    assert!(
        (mean - 1.0).abs() < 0.01,
        "Lambertian furnace mean {mean:.4}, expected 1"
    );
    assert!(
        worst < tol,
        "a pixel is {worst:.4} away from 1 (tolerance {tol:.4})"
    );
}

/// The full path: a dielectric coat over a white diffuse base (nothing absorbs) shaded through
/// layered_eval / layered_sample / layered_pdf with MIS. The coat is nearly smooth (alpha 0.01)
/// because single-scattering microfacet interfaces lose energy, and inside a stack the loss
/// compounds over the internal reflections: with alpha 0.3 the library's albedo of this stack is
/// ~0.70 at normal incidence (see the rough-coat test below), with alpha 0.01 it is ~1.
/// The near-specular coat also stresses the MIS weights (a spiky BSDF pdf against the light pdf).
#[test]
fn white_furnace_layered() {
    let json = r#"{"materials": {"coat": {"layers": [
        {"interface": "dielectric", "ior": 1.5, "alpha": [0.01, 0.01]},
        {"interface": "diffuse", "albedo": [1, 1, 1]}]}}}"#;
    let (mean, worst, tol) = furnace(
        "furnace-layered",
        "newmtl coat\nKd 0.5 0.5 0.5\n",
        Some(json),
        &[],
    );
    assert!(
        (mean - 1.0).abs() < 0.03,
        "white furnace mean {mean:.4}, expected 1 +- 0.03 (energy lost or gained)"
    );
    assert!(
        worst < tol,
        "a pixel is {worst:.4} away from 1 (tolerance {tol:.4})"
    );
}

/// The same furnace with `--estimator random_walk`: the host selects the new estimator by name
/// and its eval keeps the energy.
#[test]
fn white_furnace_layered_random_walk() {
    let json = r#"{"materials": {"coat": {"layers": [
        {"interface": "dielectric", "ior": 1.5, "alpha": [0.01, 0.01]},
        {"interface": "diffuse", "albedo": [1, 1, 1]}]}}}"#;
    let (mean, worst, tol) = furnace(
        "furnace-random-walk",
        "newmtl coat\nKd 0.5 0.5 0.5\n",
        Some(json),
        &["--estimator", "random_walk"],
    );
    assert!(
        (mean - 1.0).abs() < 0.03,
        "white furnace mean {mean:.4} with the random walk, expected 1 +- 0.03"
    );
    assert!(
        worst < tol,
        "a pixel is {worst:.4} away from 1 (tolerance {tol:.4})"
    );
}

/// A rough coat (alpha 0.3): the image may be darker than 1 (microfacet energy loss, see above)
/// but never brighter, and it must not be far from the library's own albedo (~0.7).
#[test]
fn white_furnace_layered_rough_coat_gains_no_energy() {
    let json = r#"{"materials": {"coat": {"layers": [
        {"interface": "dielectric", "ior": 1.5, "alpha": [0.3, 0.3]},
        {"interface": "diffuse", "albedo": [1, 1, 1]}]}}}"#;
    let (mean, _, tol) = furnace(
        "furnace-rough",
        "newmtl coat\nKd 0.5 0.5 0.5\n",
        Some(json),
        &[],
    );
    assert!(
        mean < 1.01 && mean > 0.5,
        "rough-coat furnace mean {mean:.4}"
    );
    let (_, _, img) = read_pfm(&target_dir().join("host-tests/furnace-rough/s1.pfm"));
    let brightest = img.iter().cloned().fold(0.0f32, f32::max) as f64;
    assert!(
        brightest < 1.0 + tol,
        "a pixel is brighter than the environment: {brightest:.4}"
    );
}

const GOOD_MTL: &str = "newmtl m\nKd 0.5 0.5 0.5\n";
const GOOD_OBJ: &str = "mtllib s.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nusemtl m\nf 1 2 3\n";

/// (name, obj, mtl, json or None, expected text in the message)
type Case = (&'static str, String, String, Option<String>, &'static str);

fn malformed_cases() -> Vec<Case> {
    let obj = |body: &str| format!("mtllib s.mtl\nusemtl m\n{body}");
    let mut v: Vec<Case> = vec![
        (
            "truncated face",
            obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2"),
            GOOD_MTL.into(),
            None,
            "s.obj:6:",
        ),
        (
            "truncated vertex",
            obj("v 0 0 0\nv 1 0"),
            GOOD_MTL.into(),
            None,
            "s.obj:4:",
        ),
        (
            "index out of range",
            obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9"),
            GOOD_MTL.into(),
            None,
            "out of range",
        ),
        (
            "index zero",
            obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2"),
            GOOD_MTL.into(),
            None,
            "out of range",
        ),
        (
            "negative index",
            obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4"),
            GOOD_MTL.into(),
            None,
            "out of range",
        ),
        (
            "texcoord index",
            obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2/1 3/1"),
            GOOD_MTL.into(),
            None,
            "texcoord index",
        ),
        (
            "normal index",
            obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//2 3//1"),
            GOOD_MTL.into(),
            None,
            "normal index",
        ),
        (
            "huge index",
            obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999"),
            GOOD_MTL.into(),
            None,
            "s.obj:6:",
        ),
        (
            "garbage index",
            obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x"),
            GOOD_MTL.into(),
            None,
            "s.obj:6:",
        ),
        (
            "nan vertex",
            obj("v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3"),
            GOOD_MTL.into(),
            None,
            "not finite",
        ),
        (
            "inf vertex",
            obj("v 0 1e999 0\nv 1 0 0\nv 0 1 0\nf 1 2 3"),
            GOOD_MTL.into(),
            None,
            "not finite",
        ),
        (
            "bad number",
            obj("v 0 0 0\nv 1.0abc 0 0\nv 0 1 0\nf 1 2 3"),
            GOOD_MTL.into(),
            None,
            "s.obj:4:",
        ),
        (
            "no faces",
            obj("v 0 0 0\n"),
            GOOD_MTL.into(),
            None,
            "no faces",
        ),
        (
            "empty obj",
            String::new(),
            GOOD_MTL.into(),
            None,
            "no faces",
        ),
        (
            "binary obj",
            "v 0 0 0\n\0\u{1}\u{2}garbage\nf 1 1 1\n".into(),
            GOOD_MTL.into(),
            None,
            "s.obj:2:",
        ),
        (
            "undefined material",
            "mtllib s.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl nosuch\nf 1 2 3\n".into(),
            GOOD_MTL.into(),
            None,
            "s.obj:5: usemtl 'nosuch'",
        ),
        (
            "missing mtllib",
            GOOD_OBJ.replace("s.mtl", "nothere.mtl"),
            GOOD_MTL.into(),
            None,
            "nothere.mtl: cannot open",
        ),
        (
            "mtl bad number",
            GOOD_OBJ.into(),
            "newmtl m\nKd 0.5 abc 0.5\n".into(),
            None,
            "s.mtl:2:",
        ),
        (
            "mtl nan",
            GOOD_OBJ.into(),
            "newmtl m\nKd 0.5 NaN 0.5\n".into(),
            None,
            "s.mtl:2:",
        ),
        (
            "mtl before newmtl",
            GOOD_OBJ.into(),
            "Kd 0.5 0.5 0.5\nnewmtl m\n".into(),
            None,
            "s.mtl:1:",
        ),
        (
            "mtl truncated",
            GOOD_OBJ.into(),
            "newmtl m\nKd 0.5 0.5".into(),
            None,
            "s.mtl:2:",
        ),
        (
            "mtl kd > 1",
            GOOD_OBJ.into(),
            "newmtl m\nKd 2 0.5 0.5\n".into(),
            None,
            "s.mtl:2:",
        ),
        (
            "missing texture",
            GOOD_OBJ.into(),
            "newmtl m\nKd 0.5 0.5 0.5\nmap_Kd nothere.png\n".into(),
            None,
            "nothere.png",
        ),
        (
            "texture not an image",
            GOOD_OBJ.into(),
            "newmtl m\nmap_Kd s.obj\n".into(),
            None,
            "cannot load",
        ),
    ];
    let json_cases: [(&str, &str, &str); 13] = [
        ("json unknown material", r#"{"materials": {"m": {"layers": [{"interface": "diffuse", "albedo": 0.5}]}, "ghost": {"layers": [{"interface": "diffuse", "albedo": 0.5}]}}}"#, "unknown material name 'ghost'"),
        ("json truncated", r#"{"materials": {"m": {"layers": [{"interface": "diffuse", "#, "s.json:1:"),
        ("json nan", "{\"materials\": {\"m\": {\"layers\": [\n{\"interface\": \"diffuse\", \"albedo\": NaN}]}}}", "s.json:2:"),
        ("json out of range", r#"{"materials": {"m": {"layers": [{"interface": "dielectric", "ior": 1e999, "alpha": 0.1}, {"interface": "diffuse", "albedo": 0.5}]}}}"#, "s.json:"),
        ("json negative", r#"{"materials": {"m": {"layers": [{"interface": "diffuse", "albedo": -1}]}}}"#, "albedo"),
        ("json texture index", r#"{"textures": [], "materials": {"m": {"layers": [{"interface": "diffuse", "albedo": {"texture": 7}}]}}}"#, "texture 7"),
        ("json missing texture", r#"{"textures": ["gone.png"], "materials": {"m": {"layers": [{"interface": "diffuse", "albedo": {"texture": 1}}]}}}"#, "gone.png"),
        ("json duplicate key", r#"{"materials": {"m": {"layers": [{"interface": "diffuse", "albedo": 0.5, "albedo": 0.5}]}}}"#, "duplicate key \"albedo\""),
        ("json not json", "this is not json", "s.json:1:"),
        ("json textures not an array", "{\"materials\": {},\n\"textures\": \"a.png\"}", "s.json:2:13: field 'textures': \"textures\" must be an array of image paths"),
        ("json texture not a string", r#"{"textures": ["a.png", 3], "materials": {}}"#, "\"textures\"[1] must be a string (an image path)"),
        ("json texture listed twice", r#"{"textures": ["a.png", "a.png"], "materials": {}}"#, "textures[1] ('a.png') is listed twice"),
        ("json textures typo", r#"{"texture": ["a.png"], "materials": {}}"#, "did you mean \"textures\""),
    ];
    for (name, json, expect) in json_cases {
        v.push((
            name,
            GOOD_OBJ.into(),
            GOOD_MTL.into(),
            Some(json.into()),
            expect,
        ));
    }
    v
}

fn check_malformed(bin: &Path, tag: &str) {
    let dir = scratch(&format!("malformed-{tag}"));
    let mut failures = Vec::new();
    for (i, (name, obj, mtl, json, expect)) in malformed_cases().into_iter().enumerate() {
        let d = dir.join(format!("case{i}"));
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("s.obj"), obj).unwrap();
        std::fs::write(d.join("s.mtl"), mtl).unwrap();
        let obj_path = d.join("s.obj");
        let json_path = d.join("s.json");
        let out_stem = d.join("out");
        let mut args = vec![
            "--quiet",
            "--width",
            "4",
            "--height",
            "4",
            "--spp",
            "1",
            "--out",
            out_stem.to_str().unwrap(),
            obj_path.to_str().unwrap(),
        ];
        if let Some(j) = &json {
            std::fs::write(&json_path, j).unwrap();
            args.push(json_path.to_str().unwrap());
        }
        let out = run(bin, &args);
        let stderr = text(&out.stderr);
        let ok = out.status.code() == Some(1)
            && stderr.contains("pathtracer: error:")
            && stderr.contains(expect)
            && !stderr.contains("Sanitizer")
            && !stderr.contains("runtime error");
        if !ok {
            failures.push(format!(
                "case '{name}': expected exit 1 and a message containing {expect:?}; got {}\n{stderr}",
                out.status
            ));
        }
    }
    // Bad command lines.
    for (args, expect) in [
        (vec!["--spp", "0", "x.obj"], "--spp"),
        (vec!["--estimator", "bogus", "x.obj"], "unknown estimator"),
        (vec!["--width", "-3", "x.obj"], "--width"),
        (vec!["--camera", "1,2,3", "x.obj"], "--camera"),
        (vec!["--bogus"], "unknown option"),
        (vec!["nothere.obj"], "cannot open"),
    ] {
        let out = run(bin, &args);
        let stderr = text(&out.stderr);
        if out.status.code() != Some(1) || !stderr.contains(expect) {
            failures.push(format!(
                "args {args:?}: expected exit 1 and {expect:?}; got {}\n{stderr}",
                out.status
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} malformed inputs mishandled:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn malformed_inputs_fail_with_a_message() {
    check_malformed(host(), "plain");
}

#[test]
fn sanitizers_malformed_inputs() {
    check_malformed(host_san(), "san");
}

#[test]
fn sanitizers_small_render() {
    let dir = scratch("san-render");
    let (out, pfm) = render_demo(host_san(), &dir, "san", &["--spp", "1", "--threads", "2"]);
    let stderr = text(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        describe("sanitized render", &out)
    );
    assert!(
        !stderr.contains("Sanitizer") && !stderr.contains("runtime error"),
        "{stderr}"
    );
    let (_, _, rgb) = read_pfm(&pfm);
    assert!(rgb.iter().all(|v| v.is_finite()));
}

/// A small triangle scene lit by an emitter (or, with `lit == false`, by nothing).
fn write_tiny(dir: &Path, lit: bool) -> PathBuf {
    let mtl = if lit {
        "newmtl m\nKd 0.5 0.5 0.5\nnewmtl lamp\nKd 0 0 0\nKe 4 4 4\n"
    } else {
        "newmtl m\nKd 0.5 0.5 0.5\n"
    };
    let mut obj = String::from(GOOD_OBJ);
    if lit {
        obj += "v 0 0 1\nv 1 0 1\nv 0 1 1\nusemtl lamp\nf 4 5 6\n";
    }
    std::fs::write(dir.join("s.mtl"), mtl).unwrap();
    std::fs::write(dir.join("s.obj"), obj).unwrap();
    dir.join("s.obj")
}

/// `rendered WxH, N spp, T thread(s), in S s (...)`: (N, S) from the host's report.
fn reported(stdout: &str) -> (u64, f64) {
    let line = stdout
        .lines()
        .find(|l| l.starts_with("rendered "))
        .unwrap_or_else(|| panic!("no report in {stdout}"));
    let spp = line.split(", ").nth(1).and_then(|x| x.strip_suffix(" spp"));
    let secs = line
        .split(" in ")
        .nth(1)
        .and_then(|x| x.split(" s ").next());
    match (spp.map(str::parse), secs.map(str::parse)) {
        (Some(Ok(n)), Some(Ok(t))) => (n, t),
        _ => panic!("cannot read the report: {line}"),
    }
}

fn render_tiny(dir: &Path, extra: &[&str]) -> Output {
    let obj = dir.join("s.obj");
    let stem = dir.join("out");
    let mut args = vec![
        "--quiet",
        "--width",
        "4",
        "--height",
        "4",
        "--out",
        stem.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    args.push(obj.to_str().unwrap());
    let out = run(host(), &args);
    assert_eq!(out.status.code(), Some(0), "{}", describe("render", &out));
    out
}

/// The reported time is the render's own: a render of a few microseconds reports well under the
/// 0.1 s a polling loop would round it up to, and never more than the process took.
#[test]
fn short_render_reports_its_own_time() {
    let dir = scratch("short-time");
    write_tiny(&dir, true);
    let t0 = std::time::Instant::now();
    let out = render_tiny(&dir, &["--spp", "1", "--threads", "1"]);
    let wall = t0.elapsed().as_secs_f64();
    let (spp, secs) = reported(&text(&out.stdout));
    assert_eq!(spp, 1);
    assert!(
        secs < 0.05 && secs <= wall,
        "reported {secs} s (process {wall:.3} s)"
    );
    // The same in equal-time mode: a 0.3 s budget is used up, not overrun by a polling tick.
    let out = render_tiny(&dir, &["--time", "0.3"]);
    let (_, secs) = reported(&text(&out.stdout));
    assert!((0.25..0.6).contains(&secs), "--time 0.3 took {secs} s");
}

/// With --time, --spp is the maximum: a budget far beyond what N samples take stops at N
/// (also when the budget holds more than INT_MAX samples of this tiny image), and a short
/// budget stops below N.
#[test]
fn spp_is_the_maximum_with_time() {
    let dir = scratch("spp-max");
    write_tiny(&dir, true);
    for budget in ["30", "1e9"] {
        let t0 = std::time::Instant::now();
        let out = render_tiny(&dir, &["--time", budget, "--spp", "5"]);
        let (spp, _) = reported(&text(&out.stdout));
        assert_eq!(spp, 5, "--time {budget} --spp 5");
        assert!(t0.elapsed().as_secs_f64() < 20.0, "--time {budget} ran on");
    }
    let out = render_tiny(&dir, &["--time", "0.2", "--spp", "16000000"]);
    let (spp, secs) = reported(&text(&out.stdout));
    assert!(
        spp < 16_000_000 && spp > 1 && secs >= 0.15,
        "{spp} spp in {secs} s"
    );
}

/// A scene with nothing that emits renders (black) with a warning; with an emitter or --env,
/// no warning. The thread count is reported with its grammatical number.
#[test]
fn no_emitter_warns_and_thread_grammar() {
    let dir = scratch("no-emitter");
    write_tiny(&dir, false);
    let out = render_tiny(&dir, &["--spp", "1", "--threads", "1"]);
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert!(
        stderr.contains("pathtracer: warning: the scene has no emitter"),
        "{stderr}"
    );
    assert!(stdout.contains(" 1 thread, "), "{stdout}");
    let out = render_tiny(&dir, &["--spp", "1", "--threads", "2", "--env", "1"]);
    assert!(
        !text(&out.stderr).contains("no emitter"),
        "{}",
        text(&out.stderr)
    );
    assert!(
        text(&out.stdout).contains(" 2 threads, "),
        "{}",
        text(&out.stdout)
    );
    write_tiny(&dir, true);
    let out = render_tiny(&dir, &["--spp", "1"]);
    assert!(
        !text(&out.stderr).contains("no emitter"),
        "{}",
        text(&out.stderr)
    );
}

/// A JSON error says where it is once, as file:line:column, followed by the layer and field.
#[test]
fn json_errors_give_their_location_once() {
    let dir = scratch("json-location");
    let obj = write_tiny(&dir, true);
    let json = dir.join("s.json");
    for (text_, needle) in [
        (
            "{\"materials\": {\"m\": {\"layers\": [\n  {\"interface\": \"diffuse\", \"albedo\": -1}]}}}",
            ":2:38: material 'm': layer 0: field 'albedo': ",
        ),
        (
            "{\"materials\": {\"m\": {\"layers\": [\n  {\"interface\": \"diffuse\", \"albedo\": 1, \"albedo\": 1}]}}}",
            ":2:41: layer 0: field 'albedo': duplicate key",
        ),
        ("{\"materials\": {\n\"m\": ", ":2:5: EOF"),
    ] {
        std::fs::write(&json, text_).unwrap();
        let out = run(
            host(),
            &["--quiet", obj.to_str().unwrap(), json.to_str().unwrap()],
        );
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{stderr}");
        assert!(
            stderr.contains(&format!("s.json{needle}")),
            "expected s.json{needle} in {stderr}"
        );
        // Not again in the library's words ("line 2, column 38: ...").
        let at: Vec<&str> = needle.split(':').skip(1).take(2).collect();
        let again = format!("line {}, column {}", at[0], at[1]);
        assert!(!stderr.contains(&again), "the location twice: {stderr}");
        assert_eq!(stderr.matches("layer 0").count(), usize::from(needle.contains("layer")), "{stderr}");
    }
}

#[test]
fn minimal_c_example_runs() {
    let (build, _) = make("minimal", "minimal", &[]);
    let out = run(&build.join("minimal"), &[]);
    assert!(out.status.success(), "{}", describe("minimal", &out));
    let stdout = text(&out.stdout);
    for word in ["eval", "sample", "pdf"] {
        assert!(stdout.contains(word), "{stdout}");
    }
}

#[test]
fn cpp_caller_runs() {
    let (build, _) = make("cpp", "cpp", &[]);
    let out = run(&build.join("caller"), &[]);
    assert!(out.status.success(), "{}", describe("C++ caller", &out));
    assert!(text(&out.stdout).contains("rejected as expected"));
}
