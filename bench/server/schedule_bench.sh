#!/usr/bin/env bash
# Side-by-side end-to-end throughput of the two PPO schedules on the main
# job's preset (configs/train_push_drawer.json: push drawer, 32 environments,
# two spawned workers): runs N iterations under server.schedule=sync, then
# under the default (overlapped), then sync again, and prints each run's
# median env steps/s, the overlapped / sync ratio (against the mean of the two
# sync runs, which bracket it in time), the core-seconds split per 1,000 env
# steps and the machine's busy share, with the date, CPU and load average.
#
# Usage: bench/server/schedule_bench.sh [BUILD_DIR] [ITERATIONS] [-- extra server args]
#   BUILD_DIR   default ./build;  ITERATIONS default 40 (the first 5 are skipped)
#   E2EAFF_BASELINE_BUILD=DIR also runs DIR's e2eaff-server (e.g. a build of
#   an older commit, which has no server.schedule) first, as "baseline".
#   E2EAFF_BENCH_ENV_A="VAR=value ..." compares environments instead of
#   schedules: the default schedule with those variables set (env_a_1, env_a_2)
#   brackets it without them ("default"); the spawned workers inherit them.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
build=${1:-$root/build}
iterations=${2:-40}
shift $(( $# >= 2 ? 2 : $# ))
[ "${1:-}" = "--" ] && shift
catalogue=${E2EAFF_CATALOGUE:-$root/runs/catalogue}
out=${E2EAFF_BENCH_DIR:-$(mktemp -d /tmp/e2eaff-schedule-bench.XXXXXX)}
mkdir -p "$out"
if [ ! -f "$catalogue/catalogue.json" ]; then
  "$build/cli/e2eaffctl" dataset generate --out "$catalogue" >/dev/null
fi
# OPENBLAS_CORETYPE and OpenBLAS's thread count: the programs choose them (README "Programs").

echo "date: $(date -u '+%Y-%m-%d %H:%M UTC'); cpu: $(lscpu | sed -n 's/^Model name: *//p'), $(nproc) cores; load average: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "preset: configs/train_push_drawer.json, $iterations iterations per run, runs in $out"
run() {  # name build schedule|- [extra server args]; $run_env: VAR=value words
  local dir="$out/$1" bin=$2/server/e2eaff-server schedule=()
  [ "$3" != "-" ] && schedule=(--set "server.schedule=$3")
  shift 3
  rm -rf "$dir"
  env ${run_env:-} "$bin" --config "$root/configs/train_push_drawer.json" \
    --set "catalogue.dir=$catalogue" --run-dir "$dir" --spawn-workers 2 --listen 127.0.0.1:0 \
    --set "server.max_iterations=$iterations" --set "server.time_budget_s=0" \
    "${schedule[@]}" "$@" >"$dir.log" 2>&1 || { echo "run $dir failed:"; tail -5 "$dir.log"; exit 1; }
}
runs=()
if [ -n "${E2EAFF_BASELINE_BUILD:-}" ]; then
  run baseline "$E2EAFF_BASELINE_BUILD" - "$@"
  runs+=("$out/baseline")
fi
if [ -n "${E2EAFF_BENCH_ENV_A:-}" ]; then
  echo "comparing the environment '$E2EAFF_BENCH_ENV_A' (env_a_1, env_a_2) with none (default)"
  run_env=$E2EAFF_BENCH_ENV_A run env_a_1 "$build" - "$@"
  run default "$build" - "$@"
  run_env=$E2EAFF_BENCH_ENV_A run env_a_2 "$build" - "$@"
  runs+=("$out/env_a_1" "$out/default" "$out/env_a_2")
else
  run sync_a "$build" sync "$@"
  run overlapped "$build" overlapped "$@"
  run sync_b "$build" sync "$@"
  runs+=("$out/sync_a" "$out/overlapped" "$out/sync_b")
fi
python3 "$root/bench/server/summarize_metrics.py" --compare "${runs[@]}" --skip 5
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
