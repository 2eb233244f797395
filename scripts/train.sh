#!/usr/bin/env bash
# The main job. Installs what is missing, builds, generates the default object
# catalogue if it is not there yet (deterministic from one seed), prints its
# inventory, then trains the method end to end on one machine: e2eaff-server
# with two local sim_worker processes, the one-machine preset of
# configs/train_push_drawer.json (bounded by its time budget), checkpoints in
# the run directory, and a final line with the training-object success rate.
#
# Extra arguments go to e2eaff-server, e.g. --set server.time_budget_s=120
# or --config configs/<other preset>.json.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$root/scripts/install-deps.sh"
bash "$root/scripts/build.sh"
build=${E2EAFF_BUILD_DIR:-$root/build}
catalogue=${E2EAFF_CATALOGUE:-$root/runs/catalogue}
run=${E2EAFF_RUN_DIR:-$root/runs/push_drawer}
workers=${E2EAFF_WORKERS:-2}
if [ ! -f "$catalogue/catalogue.json" ]; then
  "$build/cli/e2eaffctl" dataset generate --out "$catalogue"
fi
"$build/cli/e2eaffctl" dataset inspect "$catalogue"
mkdir -p "$run"
# Debian's OpenBLAS does not recognise some virtual CPUs and falls back to its
# SSE3 "Prescott" kernels, 4-8x slower here (docs/PERFORMANCE_learner.md).
# Pick the kernel family from the CPU flags unless the caller chose one.
if [ -z "${OPENBLAS_CORETYPE:-}" ]; then
  if grep -qw avx512f /proc/cpuinfo; then export OPENBLAS_CORETYPE=SkylakeX
  elif grep -qw avx2 /proc/cpuinfo; then export OPENBLAS_CORETYPE=Haswell
  fi
fi
export OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1}
exec "$build/server/e2eaff-server" --config "$root/configs/train_push_drawer.json" \
  --set "catalogue.dir=$catalogue" --run-dir "$run" --spawn-workers "$workers" "$@"
