#!/usr/bin/env bash
# Runs the statistical physics tests at several seeds (LAYERED_TEST_SEED_OFFSET = 1..N, plus
# the committed seeds, offset 0) and summarises every check: its largest |z| over the seeds
# and the smallest bias it detects (see tests/common/stats.rs). Not part of scripts/test.sh;
# run it once per change to the estimators and record the summary in docs/testing.md.
#
#   scripts/seeds.sh [N]      # default N = 4
#
# LAYERED_SEEDS_TESTS overrides the test binaries. Output: a markdown table on stdout, the
# raw report in target/seeds/report.tsv and each run's log in target/seeds/offset-K.log.
set -uo pipefail
cd "$(dirname "$0")/.."
n=${1:-4}
tests=${LAYERED_SEEDS_TESTS:-"physics closed_forms smooth bidirectional mis media stability"}
out=target/seeds
mkdir -p "$out"
report=$PWD/$out/report.tsv
: >"$report"
args=()
# "lib" names the library's unit tests.
for t in $tests; do if [ "$t" = lib ]; then args+=(--lib); else args+=(--test "$t"); fi; done
failed=0
for k in $(seq 0 "$n"); do
    if LAYERED_TEST_SEED_OFFSET=$k LAYERED_TEST_REPORT=$report \
        nice cargo test --no-fail-fast "${args[@]}" >"$out/offset-$k.log" 2>&1; then
        echo "offset $k: all passed" >&2
    else
        failed=$((failed + 1))
        echo "offset $k: FAILURES:" >&2
        grep -E " \.\.\. FAILED$|panicked at|differ by|not sensitive" "$out/offset-$k.log" >&2
    fi
done
echo "| check | seeds | largest \|z\| | detects (worst seed) |"
echo "|---|---|---|---|"
awk -F'\t' '{ n[$1]++; if ($3 > z[$1]) z[$1] = $3; if ($4 > d[$1]) d[$1] = $4 }
    END { for (k in n) printf "| %s | %d | %.2f | %s |\n", k, n[k], z[k],
          (d[k] > 0 ? sprintf("%.2f%%", 100 * d[k]) : "-") }' "$report" | sort
echo
echo "$((n + 1)) seed offsets, $failed with failures"
[ "$failed" -eq 0 ]
