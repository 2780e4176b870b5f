"""Builds liblayered with cargo as part of the install and ships it inside the package.

The library comes from, in order: $LAYERED_LIB (a built liblayered.so, copied as is); else
`cargo build --release --lib` in the repository above this folder (or $LAYERED_SOURCE), with
$LAYERED_CARGO_TARGET_DIR (or $CARGO_TARGET_DIR, or <repository>/target) as target directory.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import Distribution, setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
NAMES = {"linux": "liblayered.so", "darwin": "liblayered.dylib", "win32": "layered.dll"}
LIB = NAMES.get(sys.platform, "liblayered.so")


def cargo_build():
    root = Path(os.environ.get("LAYERED_SOURCE", HERE.parent)).resolve()
    if not (root / "Cargo.toml").exists():
        sys.exit(f"layered: no Cargo.toml in {root}: install from the repository checkout "
                 "(pip install ./python), or set LAYERED_SOURCE or LAYERED_LIB")
    target = os.environ.get("LAYERED_CARGO_TARGET_DIR") or os.environ.get("CARGO_TARGET_DIR")
    target = Path(target) if target else root / "target"
    if not target.is_absolute():
        target = root / target
    cargo = os.environ.get("CARGO", shutil.which("cargo") or "cargo")
    cmd = [cargo, "build", "--release", "--lib", "--target-dir", str(target)]
    print("layered: " + " ".join(cmd), flush=True)
    try:
        subprocess.run(cmd, cwd=root, check=True)
    except FileNotFoundError:
        sys.exit("layered: cargo is not on PATH (install a Rust toolchain, or set LAYERED_LIB)")
    except subprocess.CalledProcessError as e:
        sys.exit(f"layered: cargo build failed ({e.returncode})")
    return target / "release" / LIB


class BuildWithCargo(build_py):
    def run(self):
        super().run()
        lib = Path(os.environ["LAYERED_LIB"]) if os.environ.get("LAYERED_LIB") else cargo_build()
        if not lib.exists():
            sys.exit(f"layered: {lib} does not exist")
        dest = Path(self.build_lib) / "layered"
        dest.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(lib, dest / LIB)


class BinaryDistribution(Distribution):
    """The wheel holds a native library: tag it for this platform, not "any"."""

    def has_ext_modules(self):
        return True


setup(cmdclass={"build_py": BuildWithCargo}, distclass=BinaryDistribution)
