#!/usr/bin/env bash
# Regenerates docs/results.md and docs/results/ (CSV, SVG and PNG charts, the image-space
# comparison) in one go: builds liblayered, layered-bench (tools/layered-bench) and the Embree
# host, renders the demo scene with each estimator at equal time against a long reference, then
# runs layered-bench.
#
#   scripts/results.sh            # full: about an hour on 2 cores (20 materials, 3 Monte Carlo estimators)
#   scripts/results.sh --quick    # a few minutes, noisy numbers (a smoke run)
#   scripts/results.sh --scale 0.4  # full mode with the run times scaled (about 25 minutes)
#
# Extra arguments go to layered-bench (e.g. --only mug). Installs what the host needs
# (scripts/deps.sh) and a font for the chart text (fonts-dejavu-core) when missing.
set -euo pipefail
cd "$(dirname "$0")/.."

quick=""
bench_args=()
for a in "$@"; do
    case "$a" in
        -h|--help) sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        --quick) quick="--quick" ;;
        *) bench_args+=("$a") ;;
    esac
done

scripts/deps.sh
font=/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf
if [ -z "${LAYERED_FONT:-}" ] && [ ! -f "$font" ]; then
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    echo "results.sh: installing fonts-dejavu-core (chart text)" >&2
    export DEBIAN_FRONTEND=noninteractive
    $sudo apt-get install -y --no-install-recommends fonts-dejavu-core ||
        { $sudo apt-get update && $sudo apt-get install -y --no-install-recommends fonts-dejavu-core; }
fi

# The library (liblayered.a for the host) and the bench (tools/layered-bench, the only crate with
# the chart dependencies) in one build.
cargo build --release --workspace
make -C c_examples/pathtracer

if [ -n "$quick" ]; then
    w=96 h=72 ref_t=5 t=2
else
    # Equal-time renders of 30 s each: at 10 s the bidirectional render's MSE came out 20-25%
    # below the split's prediction in three runs (its evaluation's heavy-tailed noise, a third
    # of its image variance, needs longer renders to average out).
    w=200 h=150 ref_t=90 t=30
fi
img=target/results/images
rm -rf "$img"
mkdir -p "$img" docs/results
pt=c_examples/pathtracer/build/pathtracer
scene=(--width "$w" --height "$h" --camera 0,1.25,2.5,0,0.4,0,52 --quiet
       scenes/demo/demo.obj scenes/demo/materials.json)
echo "results.sh: reference renders (2 x ${ref_t} s, unidirectional, ${w}x${h})" >&2
# Two independent halves: their difference estimates the reference's own variance.
"$pt" --estimator unidirectional --time "$ref_t" --seed 1001 --out "$img/ref_a" "${scene[@]}" \
    >"$img/ref_a.log" 2>&1 || true
"$pt" --estimator unidirectional --time "$ref_t" --seed 2002 --out "$img/ref_b" "${scene[@]}" \
    >"$img/ref_b.log" 2>&1 || true
# Equal time in rounds: each estimator renders t / rounds seconds per round, in an order that
# turns with the round, so that a slow spell of the shared machine falls on all of them alike;
# the bench averages each estimator's rounds (weighted by their sample counts).
rounds=4
tr=$(awk "BEGIN { print $t / $rounds }")
estimators=(unidirectional bidirectional random_walk approximate)
echo "results.sh: equal-time renders, ${#estimators[@]} estimators x $rounds rounds of ${tr} s" >&2
for r in $(seq 0 $((rounds - 1))); do
    for i in "${!estimators[@]}"; do
        e=${estimators[$(( (i + r) % ${#estimators[@]} ))]}
        # Exit status 2 (library calls failed) is recorded in the log and reported on the page.
        "$pt" --estimator "$e" --time "$tr" --seed $((7 + 1000 * r)) --out "$img/$e.r$r" \
            "${scene[@]}" >"$img/$e.r$r.log" 2>&1 || true
    done
done

# Fixed sample count, one seed per round shared by the three unbiased estimators: they trace the
# same camera paths, so the bench can split each one's MSE into the path tracer's own variance
# and its evaluation's (docs/results.md, "Where the image's error comes from").
if [ -n "$quick" ]; then fspp=4; else fspp=32; fi
split=(unidirectional bidirectional random_walk)
echo "results.sh: fixed-count renders, ${#split[@]} estimators x 2 rounds of ${fspp} spp" >&2
for r in 0 1; do
    for i in "${!split[@]}"; do
        e=${split[$(( (i + r) % ${#split[@]} ))]}
        "$pt" --estimator "$e" --spp "$fspp" --seed $((31 + 1000 * r)) --out "$img/fixed.$e.r$r" \
            "${scene[@]}" >"$img/fixed.$e.r$r.log" 2>&1 || true
    done
done

target/release/layered-bench $quick --out docs/results --md docs/results.md --images "$img" \
    ${bench_args[@]+"${bench_args[@]}"}
echo "results.sh: wrote docs/results.md and docs/results/" >&2
