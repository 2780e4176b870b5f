//! Gives `liblayered.so` its SONAME. Policy (semver, as Cargo reads it): before 1.0 every minor
//! release may break the ABI, so 0.MINOR is in the name (`liblayered.so.0.3` for 0.3.x); from 1.0
//! on, the major version alone (`liblayered.so.1`). A patch release keeps the SONAME, so programs
//! linked against 0.3.0 run with 0.3.1. `scripts/install.sh` installs `liblayered.so.X.Y.Z` with
//! the SONAME link and the `liblayered.so` development link.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    // ELF targets whose linkers take GNU ld's -soname.
    let elf = matches!(
        os.as_str(),
        "linux" | "android" | "freebsd" | "netbsd" | "openbsd" | "dragonfly"
    );
    if !elf {
        return;
    }
    let major = env!("CARGO_PKG_VERSION_MAJOR");
    let minor = env!("CARGO_PKG_VERSION_MINOR");
    let soname = if major == "0" {
        format!("liblayered.so.0.{minor}")
    } else {
        format!("liblayered.so.{major}")
    };
    println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,{soname}");
}
