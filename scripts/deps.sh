#!/usr/bin/env bash
# Installs the Debian packages the C host, the C examples and their tests need, when missing:
# Embree 3, stb, a C/C++ toolchain, make, Python 3 with venv (the Python package's tests,
# scripts/python-test.sh, which takes numpy, pytest and matplotlib from PyPI), and cmake,
# pkg-config and binutils (scripts/install.sh and the tests that use the installed library).
# Uses sudo when not root.
set -euo pipefail
missing=()
for pkg in libembree-dev libstb-dev make gcc g++ python3 python3-venv cmake pkg-config binutils; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$pkg")
    fi
done
((${#missing[@]})) || exit 0
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
echo "deps.sh: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
# apt-get update only when the package lists do not know the packages yet.
if ! $sudo apt-get install -y --no-install-recommends "${missing[@]}"; then
    $sudo apt-get update
    $sudo apt-get install -y --no-install-recommends "${missing[@]}"
fi
