#!/usr/bin/env bash
# The main command: builds liblayered and the Embree host, then renders the demo scene to
# out/demo.png and out/demo.pfm (a few minutes on 2 cores).
#
#   scripts/demo.sh [extra pathtracer options, e.g. --spp 16 --width 320 --height 240]
#
# On Debian, scripts/deps.sh first installs the packages the host needs when they are missing:
# libembree-dev (Embree 3), libstb-dev (stb_image), make and a C/C++ compiler.
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/deps.sh
cargo build --release
make -C c_examples/pathtracer
mkdir -p out
c_examples/pathtracer/build/pathtracer \
    --width 640 --height 480 --spp 64 --seed 1 \
    --camera 0,1.25,2.5,0,0.4,0,52 \
    --out out/demo \
    "$@" \
    scenes/demo/demo.obj scenes/demo/materials.json
