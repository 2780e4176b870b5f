#!/usr/bin/env bash
# The Python package's tests: a virtual environment under target/ (made once), numpy, pytest
# and matplotlib from PyPI, the package installed from ./python as a user would (pip runs its
# build, which runs cargo), then pytest on python/tests (the examples included).
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-target}"
venv="$target/python-venv"
if [ ! -x "$venv/bin/python" ]; then
    "${PYTHON:-python3}" -m venv "$venv"
fi
pip=("$venv/bin/python" -m pip --disable-pip-version-check --quiet)
"${pip[@]}" install numpy pytest matplotlib
# The build reuses the release library that tests/host.rs builds for the C host, when it is
# there (the same cargo command, so nothing is rebuilt).
LAYERED_CARGO_TARGET_DIR="$target/host-lib" "${pip[@]}" install --force-reinstall --no-deps ./python
"$venv/bin/python" -m pytest -q python/tests
