#!/bin/bash
# e2eaff simulation workers as a Slurm job array: one array task = one
# stateless sim_worker with --threads = $SLURM_CPUS_PER_TASK, pointed at a
# running e2eaff-server (deploy/README.md, "Slurm").
#
#   E2EAFF_SERVER=learner.example.org:50051 E2EAFF_TOKEN_FILE=~/.e2eaff/token \
#     sbatch --array=0-31 deploy/slurm/workers.sbatch
#   sbatch deploy/slurm/workers.sbatch learner.example.org:50051 ~/.e2eaff/token
#   # after server.sbatch (job $SJ) wrote its address into the run directory:
#   E2EAFF_SERVER_FILE=/shared/e2eaff/run/server.address \
#     sbatch --dependency=after:$SJ deploy/slurm/workers.sbatch
#
# Arguments (override the environment): [SERVER [TOKEN_FILE]].
# Environment:
#   E2EAFF_SERVER       HOST:PORT of the server
#   E2EAFF_SERVER_FILE  a file holding HOST:PORT (used when E2EAFF_SERVER is unset)
#   E2EAFF_TOKEN_FILE   the bearer token, readable on the compute nodes
#   E2EAFF_TLS_CA       CA certificate to verify the server's (turns TLS on)
#   E2EAFF_MAX_ENVS     optional --max-envs
#   E2EAFF_PREFIX       install prefix (default /opt/e2eaff)
#   E2EAFF_CACHE_DIR    asset cache (default node-local $TMPDIR)
# Scale by the array size (--array=0-N on the command line overrides the one
# below) and by --cpus-per-task (threads per worker). Cancelling the job sends
# SIGTERM; each worker exits cleanly and the server carries on without it.
#
#SBATCH --job-name=e2eaff-workers
#SBATCH --array=0-7
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=4
#SBATCH --mem-per-cpu=1G
#SBATCH --time=24:00:00
#SBATCH --output=e2eaff-worker-%A_%a.out
#SBATCH --requeue
set -euo pipefail

die() { echo "workers.sbatch: $*" >&2; exit 2; }

server=${1:-${E2EAFF_SERVER:-}}
token_file=${2:-${E2EAFF_TOKEN_FILE:-}}
if [ -z "$server" ] && [ -n "${E2EAFF_SERVER_FILE:-}" ]; then
  # The server job may still be starting: wait up to 10 minutes for its file.
  for _ in $(seq 120); do
    [ -s "$E2EAFF_SERVER_FILE" ] && break
    sleep 5
  done
  [ -s "$E2EAFF_SERVER_FILE" ] || die "E2EAFF_SERVER_FILE $E2EAFF_SERVER_FILE is empty or missing"
  server=$(head -n 1 "$E2EAFF_SERVER_FILE")
fi
[ -n "$server" ] || die "no server address: pass SERVER or set E2EAFF_SERVER (HOST:PORT)"
addr_re='^([A-Za-z0-9._-]+|\[[0-9A-Fa-f:]+\]):[0-9]+$'  # host:port or [v6]:port
[[ "$server" =~ $addr_re ]] || die "server address '$server' is not HOST:PORT"
[ -n "$token_file" ] || die "no token file: pass TOKEN_FILE or set E2EAFF_TOKEN_FILE"
[ -r "$token_file" ] || die "token file $token_file is not readable on $(hostname)"

prefix=${E2EAFF_PREFIX:-/opt/e2eaff}
worker=$prefix/bin/sim_worker
[ -x "$worker" ] || die "$worker is not executable (set E2EAFF_PREFIX)"

threads=${SLURM_CPUS_PER_TASK:-1}
task=${SLURM_ARRAY_TASK_ID:-0}
job=${SLURM_ARRAY_JOB_ID:-${SLURM_JOB_ID:-local}}
cache=${E2EAFF_CACHE_DIR:-${TMPDIR:-/tmp}/e2eaff-cache-$job-$task}
mkdir -p "$cache"

args=(--server "$server" --token-file "$token_file" --threads "$threads"
      --cache-dir "$cache" --name "slurm-${job}_${task}")
if [ -n "${E2EAFF_TLS_CA:-}" ]; then
  [ -r "$E2EAFF_TLS_CA" ] || die "E2EAFF_TLS_CA $E2EAFF_TLS_CA is not readable"
  args+=(--tls-ca "$E2EAFF_TLS_CA")
fi
if [ -n "${E2EAFF_MAX_ENVS:-}" ]; then
  args+=(--max-envs "$E2EAFF_MAX_ENVS")
fi

echo "workers.sbatch: task $task on $(hostname): $worker ${args[*]}"
# exec: the worker receives Slurm's SIGTERM itself.
exec "$worker" "${args[@]}"
