#!/usr/bin/env bash
# Runs the MuJoCo anchor scene (/work/shared/anchors/mujoco or $ANCHOR_DIR)
# and the project's sim_bench back to back on the same machine, and prints
# the ratio. libmujoco-dev is needed only here (not for the build):
#   apt-get install -y --no-install-recommends libmujoco-dev
# Usage: bench/sim/run_mujoco_anchor.sh BUILD_DIR [STEPS] [sim_bench flags, e.g. --substeps 17,13]
set -euo pipefail
BUILD=${1:-build}
STEPS=${2:-6000}
shift $(( $# < 2 ? $# : 2 ))
ANCHOR_DIR=${ANCHOR_DIR:-/work/shared/anchors/mujoco}
if [ ! -f /usr/include/mujoco/mujoco.h ] && [ ! -f /usr/include/mujoco.h ]; then
  echo "libmujoco-dev not installed; skipping the anchor" >&2
  exit 0
fi
BIN=$(mktemp -d)/mujoco-anchor
gcc -O2 -o "$BIN" "$ANCHOR_DIR/bench.c" -lmujoco -lm
echo "== MuJoCo anchor ($STEPS control steps)"
"$BIN" "$ANCHOR_DIR/scene.xml" "$STEPS" | tee /tmp/mujoco_anchor.out
echo "== e2eaff sim_bench"
"$BUILD/bench/sim/sim_bench" --steps 3000 "$@" | tee /tmp/sim_bench.out
