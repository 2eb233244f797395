#!/bin/bash
# The e2eaff learner as a Slurm job (deploy/README.md, "Slurm"): one task,
# many CPUs (or a GPU), the run directory on a shared file system so a
# requeued or resubmitted job resumes from the newest checkpoint there.
#
#   E2EAFF_RUN_DIR=/shared/e2eaff/run E2EAFF_CONFIG=/shared/e2eaff/config.json \
#   E2EAFF_TOKEN_FILE=~/.e2eaff/token sbatch deploy/slurm/server.sbatch
#
# It writes HOST:PORT to $E2EAFF_RUN_DIR/server.address for workers.sbatch
# (E2EAFF_SERVER_FILE). Environment:
#   E2EAFF_RUN_DIR     run directory (checkpoints), required, shared storage
#   E2EAFF_CONFIG      learner config JSON (default: the image's preset
#                      $E2EAFF_PREFIX/share/e2eaff/configs/default.json)
#   E2EAFF_TOKEN_FILE  bearer token file, required
#   E2EAFF_PORT        port (default 50051)
#   E2EAFF_TLS_CERT, E2EAFF_TLS_KEY  server certificate and key (TLS)
#   E2EAFF_SPAWN_WORKERS  also run N local workers on this node
#   E2EAFF_PREFIX      install prefix (default /opt/e2eaff)
# For a GPU learner (CUDA LibTorch build, "device": "cuda" in the config) add
# --gres=gpu:1 (or your site's equivalent) to the sbatch line.
#
#SBATCH --job-name=e2eaff-server
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=16
#SBATCH --mem=32G
#SBATCH --time=48:00:00
#SBATCH --output=e2eaff-server-%j.out
#SBATCH --requeue
# SIGTERM to the server 5 minutes before the time limit: it checkpoints and
# exits, and the next job resumes from that checkpoint.
#SBATCH --signal=B:TERM@300
set -euo pipefail

die() { echo "server.sbatch: $*" >&2; exit 2; }

prefix=${E2EAFF_PREFIX:-/opt/e2eaff}
server=$prefix/bin/e2eaff-server
run_dir=${E2EAFF_RUN_DIR:-}
config=${E2EAFF_CONFIG:-$prefix/share/e2eaff/configs/default.json}
token_file=${E2EAFF_TOKEN_FILE:-}
port=${E2EAFF_PORT:-50051}

[ -x "$server" ] || die "$server is not executable (set E2EAFF_PREFIX)"
[ -n "$run_dir" ] || die "set E2EAFF_RUN_DIR (shared storage: checkpoints live there)"
[ -r "$config" ] || die "config $config is not readable (set E2EAFF_CONFIG)"
if [ -z "$token_file" ] || [ ! -r "$token_file" ]; then
  die "set E2EAFF_TOKEN_FILE to a readable token file"
fi
[[ "$port" =~ ^[0-9]+$ ]] || die "E2EAFF_PORT '$port' is not a port number"
mkdir -p "$run_dir"

args=(--config "$config" --run-dir "$run_dir" --listen "0.0.0.0:$port"
      --token-file "$token_file")
if [ -n "${E2EAFF_TLS_CERT:-}" ] || [ -n "${E2EAFF_TLS_KEY:-}" ]; then
  if [ ! -r "${E2EAFF_TLS_CERT:-}" ] || [ ! -r "${E2EAFF_TLS_KEY:-}" ]; then
    die "TLS needs both E2EAFF_TLS_CERT and E2EAFF_TLS_KEY, readable"
  fi
  args+=(--tls-cert "$E2EAFF_TLS_CERT" --tls-key "$E2EAFF_TLS_KEY")
fi
if [ -n "${E2EAFF_SPAWN_WORKERS:-}" ]; then
  args+=(--spawn-workers "$E2EAFF_SPAWN_WORKERS")
fi
export OMP_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}

# The address workers dial (the certificate's name, with TLS).
host=$(hostname -f 2>/dev/null || hostname)
echo "$host:$port" >"$run_dir/server.address.tmp"
mv "$run_dir/server.address.tmp" "$run_dir/server.address"
echo "server.sbatch: $server ${args[*]} (workers: E2EAFF_SERVER=$host:$port)"
exec "$server" "${args[@]}"
