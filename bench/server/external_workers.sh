#!/usr/bin/env bash
# End-to-end throughput with workers that connect the way remote hosts do:
# e2eaff-server listening on loopback TCP with TLS and a bearer token, and N
# sim_worker processes started separately (not --spawn-workers) with the CA
# and the token. Trains the main-job preset for SECONDS, then prints the
# run's summary (bench/server/summarize_metrics.py).
#
# Usage: bench/server/external_workers.sh [BUILD_DIR] [WORKERS] [SECONDS] [extra server args...]
#   defaults: build 2 120
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
build=${1:-$root/build}
workers=${2:-2}
seconds=${3:-120}
shift $(( $# < 3 ? $# : 3 ))
work=$(mktemp -d /tmp/e2eaff-external.XXXXXX)
port=$(( 52000 + RANDOM % 2000 ))
openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost \
  -addext "subjectAltName=DNS:localhost,IP:127.0.0.1" \
  -keyout "$work/server.key" -out "$work/server.crt" > "$work/openssl.log" 2>&1
head -c 32 /dev/urandom | od -An -tx1 | tr -d ' \n' > "$work/token"
export OPENBLAS_NUM_THREADS=1
if [ -z "${OPENBLAS_CORETYPE:-}" ] && grep -qw avx512f /proc/cpuinfo; then export OPENBLAS_CORETYPE=SkylakeX; fi
catalogue=${E2EAFF_CATALOGUE:-$root/runs/catalogue}
[ -f "$catalogue/catalogue.json" ] || "$build/cli/e2eaffctl" dataset generate --out "$catalogue"
"$build/server/e2eaff-server" --config "$root/configs/train_push_drawer.json" \
  --set "catalogue.dir=$catalogue" --set "server.time_budget_s=$seconds" \
  --set "server.min_workers_to_start=$workers" --set server.start_grace_s=60 \
  --listen "127.0.0.1:$port" --tls-cert "$work/server.crt" --tls-key "$work/server.key" \
  --token-file "$work/token" --run-dir "$work/run" "$@" > "$work/server.log" 2>&1 &
server=$!
pids=()
for i in $(seq 1 "$workers"); do
  "$build/sim_worker/sim_worker" --server "127.0.0.1:$port" --tls-ca "$work/server.crt" \
    --token-file "$work/token" --name "remote-$i" --cache-dir "$work/cache-$i" > "$work/worker-$i.log" 2>&1 &
  pids+=($!)
done
trap 'kill ${pids[*]} $server 2>/dev/null || true' EXIT
wait "$server" || { echo "server failed; log: $work/server.log" >&2; tail -n 20 "$work/server.log" >&2; exit 1; }
tail -n 1 "$work/server.log"
python3 "$root/bench/server/summarize_metrics.py" "$work/run" --markdown
echo "(run directory: $work)"
