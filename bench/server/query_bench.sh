#!/usr/bin/env bash
# Query latency / throughput with batching on and off (docs/PERFORMANCE_server.md,
# "Queries"). Starts e2eaff-server (training mode, no workers: only queries
# load it) on a preset, runs build/bench/server/query_bench against it, stops
# it, and prints the server's batch counters; then the same with
# server.query.batching=false.
#   bench/server/query_bench.sh [BUILD_DIR]
# Environment: CATALOGUE (default runs/catalogue, generated when missing),
# CONFIG (default configs/train_push_drawer.json), CLIENTS ("1 8 32"),
# POINTS (2048), SECONDS_PER_LEVEL (10), PORT (50071), EXTRA (more --set flags).
set -euo pipefail
BUILD=${1:-build}
CATALOGUE=${CATALOGUE:-runs/catalogue}
CONFIG=${CONFIG:-configs/train_push_drawer.json}
CLIENTS=${CLIENTS:-1 8 32}
POINTS=${POINTS:-2048}
SECS=${SECONDS_PER_LEVEL:-10}
PORT=${PORT:-50071}
EXTRA=${EXTRA:-}
ADDR=127.0.0.1:$PORT
# As scripts/train.sh: Debian's OpenBLAS otherwise picks slow kernels on some virtual CPUs.
if [ -z "${OPENBLAS_CORETYPE:-}" ]; then
  if grep -qw avx512f /proc/cpuinfo; then export OPENBLAS_CORETYPE=SkylakeX
  elif grep -qw avx2 /proc/cpuinfo; then export OPENBLAS_CORETYPE=Haswell
  fi
fi
export OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1}
if [ ! -e "$CATALOGUE/catalogue.json" ]; then
  "$BUILD/cli/e2eaffctl" dataset generate --out "$CATALOGUE" --quiet
fi
client_args=()
for c in $CLIENTS; do client_args+=(--clients "$c"); done
for mode in on off; do
  run=$(mktemp -d)
  batching=true
  [ "$mode" = off ] && batching=false
  # shellcheck disable=SC2086
  "$BUILD/server/e2eaff-server" --config "$CONFIG" --run-dir "$run" --listen "$ADDR" \
    --set catalogue.dir="$CATALOGUE" --set catalogue.max_objects=1 \
    --set server.query.batching=$batching $EXTRA > "$run/server.log" 2>&1 &
  pid=$!
  for _ in $(seq 600); do
    "$BUILD/cli/e2eaffctl" status --server "$ADDR" --timeout 1 > /dev/null 2>&1 && break
    sleep 0.5
  done
  "$BUILD/bench/server/query_bench" --server "$ADDR" --label "batching_$mode" --points "$POINTS" \
    --seconds "$SECS" "${client_args[@]}"
  kill -TERM "$pid"
  wait "$pid" || true
  grep "queries:" "$run/server.log" || true
  rm -rf "$run"
done
