#!/usr/bin/env bash
# Builds the fuzz configuration (clang, libFuzzer + ASan + UBSan, E2EAFF_FUZZ=ON)
# into build-fuzz/ and runs every fuzz target of tests/fuzz for RUNS
# executions each (libFuzzer -runs=RUNS), starting from the committed corpus
# tests/fuzz/corpus/<target>/ (read only; new inputs go to
# build-fuzz/fuzz-corpus/<target>/, crash inputs to build-fuzz/fuzz-artifacts/).
#   bench/fuzz/run_fuzz.sh [RUNS]        (default 100000)
# Environment: TARGETS (default "obj_reader ply_reader pcd_reader partnet_urdf
# run_config worker_step query_request", and query_handler with FUZZ_TORCH=1), MAX_SECONDS
# (a per-target time cap, default none), E2EAFF_JOBS (build jobs, default 2),
# BUILD (default build-fuzz), FUZZ_TORCH (default 1: also build LibTorch, the
# learner and the query service under ASan + UBSan for the query_handler
# target, E2EAFF_FUZZ_TORCH=ON; 0 for the torch-free targets alone, a faster
# build).
# Prints one line per target (executions, seconds, result); the last line is
# PASS when every target ran its executions without a crash, else FAIL.
set -uo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
runs=${1:-100000}
fuzz_torch=${FUZZ_TORCH:-1}
default_targets="obj_reader ply_reader pcd_reader partnet_urdf run_config worker_step query_request"
[ "$fuzz_torch" = 1 ] && default_targets="$default_targets query_handler"
targets=${TARGETS:-$default_targets}
build=${BUILD:-$root/build-fuzz}
cd "$root"
mkdir -p "$build"

if ! E2EAFF_BUILD_DIR=$build E2EAFF_JOBS=${E2EAFF_JOBS:-2} CXX=clang++ CC=clang \
    bash scripts/build.sh -DE2EAFF_FUZZ=ON -DE2EAFF_FUZZ_TORCH=$([ "$fuzz_torch" = 1 ] && echo ON || echo OFF) \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" >"$build/fuzz-build.log" 2>&1; then
  tail -30 "$build/fuzz-build.log"
  echo "build of the fuzz configuration failed (log: $build/fuzz-build.log)"
  echo FAIL
  exit 1
fi

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
# Leaks inside third-party libraries only, each explained in the file.
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$root/tests/fuzz/lsan_suppressions.txt:print_suppressions=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
ok=1
for t in $targets; do
  exe=$build/tests/fuzz/fuzz_$t
  work=$build/fuzz-corpus/$t
  artifacts=$build/fuzz-artifacts/$t
  log=$build/fuzz-logs/$t.log
  mkdir -p "$work" "$artifacts" "$(dirname "$log")"
  extra=()
  [ -n "${MAX_SECONDS:-}" ] && extra+=(-max_total_time="$MAX_SECONDS")
  start=$(date +%s)
  "$exe" -runs="$runs" -max_len=8192 -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$artifacts/" "${extra[@]}" "$work" "tests/fuzz/corpus/$t" >"$log" 2>&1
  rc=$?
  secs=$(( $(date +%s) - start ))
  done_runs=$(sed -n 's/^Done \([0-9]*\) runs.*/\1/p' "$log" | tail -1)
  execs=$(sed -n 's/^stat::number_of_executed_units: *\([0-9]*\)/\1/p' "$log" | tail -1)
  if [ "$rc" -eq 0 ] && [ -n "$done_runs" ]; then
    result=ok
  else
    result="CRASH (rc $rc; log $log; artifacts $artifacts/)"
    ok=0
  fi
  printf '%-14s executions %-10s seconds %-6s %s\n' "$t" "${execs:-${done_runs:-?}}" "$secs" "$result"
done
if [ "$ok" -eq 1 ]; then echo PASS; else echo FAIL; exit 1; fi
