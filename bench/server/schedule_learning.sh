#!/usr/bin/env bash
# Learning per environment step under the two schedules: trains the main
# job's preset (configs/train_push_drawer.json with task=<task>) for N
# iterations per run, for each task x schedule x seed, one run after another,
# then prints the training-object success EMA at fixed env-step marks per run
# (bench/server/learning_marks.py) and draws each run's curves
# (e2eaffctl plot). Runs that already finished are kept (rerun to resume).
#
# Usage: bench/server/schedule_learning.sh OUT_DIR [ITERATIONS] [TASKS] [SEEDS]
#   defaults: 250 iterations (128 k env steps), "push_drawer close_door", "1 2";
#   E2EAFF_SCHEDULES="sync overlapped" (default) picks the schedules,
#   E2EAFF_EXTRA="--set a=b ..." adds server arguments to every run.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
build=${E2EAFF_BUILD_DIR:-$root/build}
out=${1:?usage: schedule_learning.sh OUT_DIR [ITERATIONS] [TASKS] [SEEDS]}
iterations=${2:-250}
tasks=${3:-push_drawer close_door}
seeds=${4:-1 2}
catalogue=${E2EAFF_CATALOGUE:-$root/runs/catalogue}
if [ ! -f "$catalogue/catalogue.json" ]; then
  "$build/cli/e2eaffctl" dataset generate --out "$catalogue" >/dev/null
fi
# OPENBLAS_CORETYPE and OpenBLAS's thread count: the programs choose them (README "Programs").
mkdir -p "$out"
for task in $tasks; do
  for seed in $seeds; do
    for schedule in ${E2EAFF_SCHEDULES:-sync overlapped}; do
      dir="$out/${task}_${schedule}_s${seed}"
      if [ -f "$dir/done" ]; then continue; fi
      echo "[$(date -u +%H:%M:%S)] $dir"
      "$build/server/e2eaff-server" --config "$root/configs/train_push_drawer.json" \
        --set "catalogue.dir=$catalogue" --run-dir "$dir" --spawn-workers 2 --listen 127.0.0.1:0 \
        --set "task=$task" --set "seed=$seed" --set "server.schedule=$schedule" \
        --set "server.max_iterations=$iterations" --set "server.time_budget_s=0" ${E2EAFF_EXTRA:-} >"$dir.log" 2>&1
      touch "$dir/done"
      "$build/cli/e2eaffctl" plot "$dir" --png "$dir/curves.png" >/dev/null 2>&1 || true
    done
  done
done
python3 "$root/bench/server/learning_marks.py" "$out"/*/
