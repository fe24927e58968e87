#!/usr/bin/env bash
# Fuzzes one harness and keeps what it learnt (docs/reliability.md, "Fuzzing"):
#   fuzz/run.sh HARNESS [SECONDS] [BUILD]      e.g. fuzz/run.sh fuzz_gmsh 600
# Runs BUILD/fuzz/HARNESS (default build-fuzz, `make test-fuzz` configures it) for SECONDS
# (default 600) from fuzz/corpus/HARNESS with its dictionary, new inputs going to a scratch
# directory; then merges corpus + scratch into a fresh minimal corpus (-merge=1 keeps only the
# inputs that add coverage) and puts it in place of fuzz/corpus/HARNESS. A crash, leak, UB
# report or timeout (-timeout=10 s per input: a hang) stops the run and leaves the input as
# fuzz/findings/HARNESS/crash-* (or leak-, timeout-): fix the code, add a regression test, and
# copy the input into fuzz/regressions/HARNESS/ under a name that says what it was (the corpus
# is renamed by hash at every merge; regressions are replayed as they are, and seed the run).
# FUZZ_JOBS>1 runs that many fuzzing processes (libFuzzer -fork); FUZZ_MAX_LEN is the longest
# input tried (default 8192 bytes); FUZZ_ARGS more libFuzzer flags (e.g. -len_control=0: long
# inputs from the start, not only after the short ones stop adding coverage).
set -euo pipefail
cd "$(dirname "$0")/.."
h=${1:?usage: fuzz/run.sh HARNESS [SECONDS] [BUILD]}
secs=${2:-600}
build=${3:-build-fuzz}
bin=$build/fuzz/$h
[ -x "$bin" ] || { echo "fuzz/run.sh: $bin not built (make test-fuzz builds it)" >&2; exit 2; }
corpus=fuzz/corpus/$h
dict=fuzz/${h#fuzz_}.dict
regressions=""
[ -d fuzz/regressions/$h ] && regressions=fuzz/regressions/$h
mkdir -p "$corpus" "fuzz/findings/$h"
scratch=$(mktemp -d)
trap 'rm -rf "$scratch" "$scratch.min"' EXIT
fork=()
[ "${FUZZ_JOBS:-1}" -gt 1 ] && fork=(-fork="$FUZZ_JOBS" -ignore_crashes=0)
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
rc=0
"$bin" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
  -max_len="${FUZZ_MAX_LEN:-8192}" -dict="$dict" -artifact_prefix="fuzz/findings/$h/" "${fork[@]}" ${FUZZ_ARGS:-} "$scratch" "$corpus" $regressions || rc=$?
mkdir "$scratch.min"
"$bin" -merge=1 -timeout=10 "$scratch.min" "$corpus" "$scratch" >/dev/null 2>&1
rm -f "$corpus"/*
cp "$scratch.min"/* "$corpus"/
echo "fuzz/run.sh: $h: corpus $(ls "$corpus" | wc -l) files, $(du -sk "$corpus" | cut -f1) KiB; fuzzer exit $rc"
exit $rc
