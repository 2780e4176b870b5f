#!/usr/bin/env bash
# Mutation testing of the physics tests: applies each patch of tests/mutations/ (or the
# patches named on the command line) alone to a scratch copy of the working tree, runs the
# physics test binaries there, and prints which tests caught it. Not part of scripts/test.sh
# (each mutant rebuilds the library and the tests: minutes per mutant on 2 cores).
#
#   scripts/mutate.sh                          # every mutant
#   scripts/mutate.sh tests/mutations/ggx-*.patch
#
# Environment: LAYERED_MUTANT_DIR (scratch folder, default target/mutants),
# LAYERED_MUTANT_TESTS (test binaries, default below). Results go to stdout and are appended to
# $LAYERED_MUTANT_DIR/results.txt; each mutant's log to $LAYERED_MUTANT_DIR/<name>.log.
# A patch that no longer applies (the code it mutates changed) is reported as
# "DOES NOT APPLY" and skipped: refresh it against the current source.
set -uo pipefail
cd "$(dirname "$0")/.."
root=$PWD
scratch=${LAYERED_MUTANT_DIR:-$root/target/mutants}
tests=${LAYERED_MUTANT_TESTS:-"physics closed_forms smooth bidirectional mis media"}
if [ $# -gt 0 ]; then patches=("$@"); else patches=(tests/mutations/*.patch); fi
mkdir -p "$scratch"
results=$scratch/results.txt
: >>"$results"
say() { echo "$*" | tee -a "$results"; }
test_args=()
# "lib" names the library's unit tests.
targ() { if [ "$1" = lib ]; then echo --lib; else echo "--test $1"; fi; }
for t in $tests; do test_args+=($(targ "$t")); done

dirty=$(git diff --quiet HEAD -- src tests || echo ", with uncommitted changes")
say "# $(date -u '+%F %H:%M') UTC, at $(git rev-parse --short HEAD)$dirty"
for p in "${patches[@]}"; do
    name=$(basename "$p" .patch)
    copy=$scratch/src
    rm -rf "$copy"
    mkdir -p "$copy"
    # The working tree as it is (tracked files, with their uncommitted changes).
    git ls-files -z | tar --null -T - -cf - | tar -xf - -C "$copy"
    # The copy lies inside this repository's work tree, where `git apply` would take a
    # git-style patch's paths from the repository's top and silently skip them (outside the
    # current directory): stop git's repository search at the scratch folder.
    if ! (cd "$copy" && GIT_CEILING_DIRECTORIES=$scratch git apply --check "$root/$p" 2>/dev/null); then
        say "$name: DOES NOT APPLY (refresh the patch against the current source)"
        continue
    fi
    (cd "$copy" && GIT_CEILING_DIRECTORIES=$scratch git apply "$root/$p")
    # A mutant that changes no file would pass every test for the wrong reason.
    changed=0
    while IFS=$'\t' read -r _ _ f; do
        cmp -s "$root/$f" "$copy/$f" || changed=1
    done < <(cd "$copy" && GIT_CEILING_DIRECTORIES=$scratch git apply --numstat "$root/$p")
    if [ "$changed" -eq 0 ]; then
        say "$name: CHANGES NOTHING (the patch was not applied to the copy)"
        continue
    fi
    log=$scratch/$name.log
    # A "Tests: a b" line in the patch's header narrows the run to those binaries (to save
    # time where the mutated code cannot reach the others), unless LAYERED_MUTANT_TESTS is set.
    args=("${test_args[@]}")
    only=$(sed -n 's/^Tests: *//p' "$p" | head -1)
    if [ -n "$only" ] && [ -z "${LAYERED_MUTANT_TESTS:-}" ]; then
        args=()
        for t in $only; do args+=($(targ "$t")); done
    fi
    start=$(date +%s)
    (cd "$copy" && CARGO_TARGET_DIR=$scratch/target nice cargo test --no-fail-fast \
        "${args[@]}" >"$log" 2>&1)
    rc=$?
    secs=$(( $(date +%s) - start ))
    if grep -q "^error\(\[E[0-9]*\]\)\?:" "$log" && ! grep -q "^test result" "$log"; then
        say "$name: DOES NOT BUILD (${secs} s) -- see $log"
        continue
    fi
    # "test NAME ... FAILED" lines, prefixed with the binary they ran in.
    caught=$(awk '/Running unittests src\/lib.rs/{bin="lib"}
                  /Running tests\//{split($2,a,"/"); bin=a[2]; sub(/\.rs$/,"",bin)}
                  / \.\.\. FAILED$/{print bin "::" $2}' "$log" | sort -u | tr '\n' ' ')
    if [ -n "$caught" ]; then
        say "$name: caught (${secs} s) by $caught"
    elif [ $rc -ne 0 ]; then
        say "$name: caught (${secs} s) by a crash or build failure -- see $log"
    else
        say "$name: NOT CAUGHT (${secs} s)"
    fi
done
echo "results in $results"
