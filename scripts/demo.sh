#!/usr/bin/env bash
# The main command: builds liblayered and the Embree host, then renders the demo scene to
# out/demo.png and out/demo.pfm (a few minutes on 2 cores).
#
#   scripts/demo.sh [extra pathtracer options, e.g. --spp 16 --width 320 --height 240]
#
# On Debian, installs the packages the host needs when they are missing: libembree-dev
# (Embree 3), libstb-dev (stb_image), make and a C compiler. Uses sudo when not root.
set -euo pipefail
cd "$(dirname "$0")/.."

missing=()
for pkg in libembree-dev libstb-dev make gcc; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$pkg")
    fi
done
if ((${#missing[@]})); then
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    echo "demo.sh: installing ${missing[*]}" >&2
    export DEBIAN_FRONTEND=noninteractive
    # apt-get update only when the package lists do not know the packages yet.
    if ! $sudo apt-get install -y --no-install-recommends "${missing[@]}"; then
        $sudo apt-get update
        $sudo apt-get install -y --no-install-recommends "${missing[@]}"
    fi
fi

cargo build --release
make -C c_examples/pathtracer
mkdir -p out
c_examples/pathtracer/build/pathtracer \
    --width 640 --height 480 --spp 64 --seed 1 \
    --camera 0,1.25,2.5,0,0.4,0,52 \
    --out out/demo \
    "$@" \
    scenes/demo/demo.obj scenes/demo/materials.json
