#!/usr/bin/env bash
# The test command: installs what the tests need (scripts/deps.sh), then runs the whole suite
# (unit, physics, FFI, CLI, C header, C host and examples; the tools crate, tools/layered-bench,
# with --workspace; then the Python package's tests, scripts/python-test.sh). The test profile is
# optimised.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/deps.sh
cargo test --workspace "$@"
scripts/python-test.sh
