//! `scripts/install.sh` into a temporary prefix, then a renderer's view from outside the
//! repository: tests/install/app.c built with the README's exact command lines (gcc and g++,
//! shared and static, by hand and through pkg-config) and as a CMake project through
//! `find_package(layered)`; every program runs and reports the library's ABI.
//!
//! Checks the installed files too: the SONAME and its links, no debug info (nor LLVM bitcode)
//! in the archive, the pkg-config modules, the CMake version rule, and DESTDIR staging.
//!
//! Needs gcc, g++, pkg-config, cmake and binutils (`scripts/deps.sh` installs them); a missing
//! tool fails the test with a message. The library is built by install.sh with
//! `CARGO_TARGET_DIR=<target>/install-lib` (its own directory: the `cargo test` running this
//! holds the lock on the main one).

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

/// A fresh directory outside the repository.
fn outside(name: &str) -> PathBuf {
    let d = std::env::temp_dir()
        .join(format!("liblayered-install-{}", std::process::id()))
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    assert!(
        !d.starts_with(root()),
        "{} is inside the repository",
        d.display()
    );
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

fn ok(cmd: &mut Command, what: &str) -> Output {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {what}: {e} (scripts/deps.sh installs the tools)"));
    assert!(out.status.success(), "{}", describe(what, &out));
    out
}

fn install(prefix: &str, destdir: Option<&Path>) -> Output {
    let mut cmd = Command::new(root().join("scripts/install.sh"));
    cmd.args(["--prefix", prefix])
        .current_dir(std::env::temp_dir())
        .env("CARGO_TARGET_DIR", target_dir().join("install-lib"))
        .env_remove("CARGO_BUILD_TARGET")
        .env_remove("DESTDIR");
    if let Some(d) = destdir {
        cmd.env("DESTDIR", d);
    }
    ok(&mut cmd, "scripts/install.sh")
}

/// The prefix, installed once per test process.
fn prefix() -> &'static Path {
    static PREFIX: OnceLock<PathBuf> = OnceLock::new();
    PREFIX.get_or_init(|| {
        let p = outside("prefix");
        install(p.to_str().unwrap(), None);
        p
    })
}

const VERSION: &str = env!("CARGO_PKG_VERSION");

fn soname() -> String {
    let major = env!("CARGO_PKG_VERSION_MAJOR");
    if major == "0" {
        format!("liblayered.so.0.{}", env!("CARGO_PKG_VERSION_MINOR"))
    } else {
        format!("liblayered.so.{major}")
    }
}

fn readelf(args: &[&str], file: &Path) -> String {
    text(&ok(Command::new("readelf").args(args).arg(file), "readelf").stdout)
}

fn needed(exe: &Path) -> Vec<String> {
    readelf(&["-d"], exe)
        .lines()
        .filter(|l| l.contains("(NEEDED)"))
        .filter_map(|l| {
            l.split('[')
                .nth(1)
                .map(|s| s.trim_end_matches(']').to_owned())
        })
        .collect()
}

/// Runs a program built against the prefix, with no help from the environment to find the
/// library, and checks what it prints.
fn run_app(exe: &Path) {
    let out = ok(
        Command::new(exe).env_remove("LD_LIBRARY_PATH"),
        &exe.display().to_string(),
    );
    let want = format!(
        "liblayered {VERSION} abi {} f ",
        layered::LAYERED_ABI_VERSION
    );
    assert!(
        text(&out.stdout).starts_with(&want),
        "{}",
        text(&out.stdout)
    );
}

#[test]
fn installs_the_files_a_c_library_has() {
    let p = prefix();
    let lib = p.join("lib");
    for f in [
        "include/layered.h",
        "lib/liblayered.a",
        "lib/pkgconfig/layered.pc",
        "lib/pkgconfig/layered-static.pc",
        "lib/cmake/layered/layeredConfig.cmake",
        "lib/cmake/layered/layeredConfigVersion.cmake",
    ] {
        assert!(p.join(f).is_file(), "{f} not installed");
    }
    assert_eq!(
        std::fs::read(p.join("include/layered.h")).unwrap(),
        std::fs::read(root().join("include/layered.h")).unwrap()
    );
    // The shared library, its SONAME and the links.
    let real = format!("liblayered.so.{VERSION}");
    assert!(lib.join(&real).is_file() && !lib.join(&real).is_symlink());
    let soname = soname();
    assert_eq!(
        std::fs::read_link(lib.join(&soname)).unwrap(),
        Path::new(&real)
    );
    assert_eq!(
        std::fs::read_link(lib.join("liblayered.so")).unwrap(),
        Path::new(&soname)
    );
    assert!(
        readelf(&["-d"], &lib.join(&real)).contains(&format!("Library soname: [{soname}]")),
        "no SONAME {soname}"
    );
    // No debug info, no bitcode in either library.
    for f in ["liblayered.a", real.as_str()] {
        let sections = readelf(&["-S", "-W"], &lib.join(f));
        assert!(
            !sections.contains(".debug_") && !sections.contains(".llvmbc"),
            "{f} carries debug info or bitcode"
        );
    }
    let size = std::fs::metadata(lib.join("liblayered.a")).unwrap().len();
    eprintln!("installed liblayered.a: {:.1} MB", size as f64 / 1e6);
    assert!(size < 10_000_000, "liblayered.a is {size} bytes");
    // pkg-config: the shared module lists what the archive needs as Libs.private.
    let pc = std::fs::read_to_string(lib.join("pkgconfig/layered.pc")).unwrap();
    assert!(pc.contains(&format!("prefix={}\n", p.display())), "{pc}");
    assert!(pc.contains(&format!("Version: {VERSION}\n")), "{pc}");
    let private = pc
        .lines()
        .find_map(|l| l.strip_prefix("Libs.private: "))
        .unwrap_or_else(|| panic!("no Libs.private in {pc}"));
    assert!(
        private.contains("-lpthread") && private.contains("-lm"),
        "{pc}"
    );
}

/// The lines of README.md's "Use it in your renderer", run as written with `$PREFIX` set.
const README_LINES: &[(&str, bool)] = &[
    // (command, links the shared library)
    (
        "gcc app.c -o app -I$PREFIX/include -L$PREFIX/lib -llayered -Wl,-rpath,$PREFIX/lib",
        true,
    ),
    (
        "gcc app.c -o app -I$PREFIX/include $PREFIX/lib/liblayered.a -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc",
        false,
    ),
    (
        "g++ app.cpp -o app -I$PREFIX/include -L$PREFIX/lib -llayered -Wl,-rpath,$PREFIX/lib",
        true,
    ),
    (
        "g++ app.cpp -o app -I$PREFIX/include $PREFIX/lib/liblayered.a -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc",
        false,
    ),
    (
        "gcc app.c -o app $(pkg-config --cflags --libs layered) -Wl,-rpath,$(pkg-config --variable=libdir layered)",
        true,
    ),
    (
        "gcc app.c -o app $(pkg-config --cflags --libs layered-static)",
        false,
    ),
    (
        "g++ app.cpp -o app $(pkg-config --cflags --libs layered-static)",
        false,
    ),
];

#[test]
fn readme_command_lines_build_and_run() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let p = prefix();
    let app = std::fs::read(root().join("tests/install/app.c")).unwrap();
    for (i, &(line, shared)) in README_LINES.iter().enumerate() {
        assert!(readme.contains(line), "README.md lacks the line\n{line}");
        let dir = outside(&format!("readme-{i}"));
        std::fs::write(dir.join("app.c"), &app).unwrap();
        std::fs::write(dir.join("app.cpp"), &app).unwrap();
        ok(
            Command::new("sh")
                .args(["-ec", line])
                .current_dir(&dir)
                .env("PREFIX", p)
                .env("PKG_CONFIG_PATH", p.join("lib/pkgconfig")),
            line,
        );
        let exe = dir.join("app");
        let deps = needed(&exe);
        assert_eq!(deps.contains(&soname()), shared, "{line}: needs {deps:?}");
        assert!(
            !deps.iter().any(|d| d == "liblayered.so"),
            "{line}: linked by the development name: {deps:?}"
        );
        run_app(&exe);
    }
}

fn cmake_configure(src: &Path, build: &Path, request: &str) -> Output {
    Command::new("cmake")
        .arg("-S")
        .arg(src)
        .arg("-B")
        .arg(build)
        .arg(format!("-DCMAKE_PREFIX_PATH={}", prefix().display()))
        .arg(format!("-DLAYERED_REQUEST={request}"))
        .output()
        .expect("cannot run cmake (scripts/deps.sh installs it)")
}

#[test]
fn cmake_find_package_builds_shared_and_static() {
    let dir = outside("cmake");
    let src = dir.join("src");
    std::fs::create_dir_all(&src).unwrap();
    for f in ["app.c", "CMakeLists.txt"] {
        std::fs::copy(root().join("tests/install").join(f), src.join(f)).unwrap();
    }
    let minor = env!("CARGO_PKG_VERSION_MINOR");
    let request = format!("{}.{minor}", env!("CARGO_PKG_VERSION_MAJOR"));
    let build = dir.join("build");
    let out = cmake_configure(&src, &build, &request);
    assert!(
        out.status.success(),
        "{}",
        describe("cmake configure", &out)
    );
    ok(
        Command::new("cmake").arg("--build").arg(&build),
        "cmake --build",
    );
    let shared = build.join("app_shared");
    let static_cxx = build.join("app_static_cxx");
    assert!(needed(&shared).contains(&soname()), "{:?}", needed(&shared));
    assert!(
        !needed(&static_cxx)
            .iter()
            .any(|d| d.starts_with("liblayered")),
        "{:?}",
        needed(&static_cxx)
    );
    run_app(&shared);
    run_app(&static_cxx);
    // The version rule: before 1.0, another minor version is another API.
    let next = format!("0.{}", minor.parse::<u32>().unwrap() + 1);
    let patch: u32 = env!("CARGO_PKG_VERSION_PATCH").parse().unwrap();
    let newer_patch = format!("{request}.{}", patch + 1);
    for bad in [next.as_str(), newer_patch.as_str()] {
        let out = cmake_configure(&src, &dir.join(format!("build-{bad}")), bad);
        assert!(
            !out.status.success(),
            "find_package(layered {bad}) accepted {VERSION}"
        );
        assert!(
            text(&out.stderr).contains("compatible with requested version"),
            "{}",
            describe("cmake", &out)
        );
    }
}

/// DESTDIR stages the files under it; they name the final prefix.
#[test]
fn destdir_stages_under_it() {
    let stage = outside("stage");
    install("/opt/liblayered-test", Some(&stage));
    let root_ = stage.join("opt/liblayered-test");
    assert!(root_.join("lib/liblayered.a").is_file());
    assert!(root_.join("include/layered.h").is_file());
    let pc = std::fs::read_to_string(root_.join("lib/pkgconfig/layered.pc")).unwrap();
    assert!(pc.starts_with("prefix=/opt/liblayered-test\n"), "{pc}");
    assert!(!Path::new("/opt/liblayered-test").exists());
}
