#!/usr/bin/env bash
# shellcheck disable=SC2015  # "A && ok || fail": ok/echo cannot fail
# Checks deploy/slurm: `bash -n` (and shellcheck when installed) on both batch
# scripts, the #SBATCH header (a job array for workers), and runs each script
# outside Slurm with the SLURM_* variables a job would have and stand-in
# binaries that record their arguments: a worker array task must start
# sim_worker with --threads = $SLURM_CPUS_PER_TASK and the given server and
# token; bad input must be refused before anything starts.
# Usage: check_slurm.sh SOURCE_DIR. Exit 0 pass, 1 fail.
set -euo pipefail
src=${1:?usage: check_slurm.sh SOURCE_DIR}
dir=$src/deploy/slurm
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
status=0
fail() { echo "FAIL: $*"; status=1; }

for f in workers.sbatch server.sbatch; do
  bash -n "$dir/$f" && echo "ok: bash -n $f" || fail "bash -n $f"
  if command -v shellcheck >/dev/null 2>&1; then
    shellcheck -s bash "$dir/$f" && echo "ok: shellcheck $f" || fail "shellcheck $f"
  fi
done
grep -Eq '^#SBATCH --array=[0-9]+-[0-9]+' "$dir/workers.sbatch" || fail "workers.sbatch has no #SBATCH --array=0-N"
grep -Eq '^#SBATCH --cpus-per-task=[0-9]+' "$dir/workers.sbatch" || fail "workers.sbatch has no --cpus-per-task"
grep -Eq '^#SBATCH --signal=B:TERM@[0-9]+' "$dir/server.sbatch" || fail "server.sbatch does not ask for SIGTERM before the time limit"

# Stand-in install prefix: each binary writes its argv, one per line.
mkdir -p "$tmp/prefix/bin"
for b in sim_worker e2eaff-server; do
  # shellcheck disable=SC2016  # the stand-in's own $@, not ours
  printf '#!/bin/sh\nfor a in "$@"; do echo "$a"; done >"%s/%s.args"\n' "$tmp" "$b" >"$tmp/prefix/bin/$b"
  chmod +x "$tmp/prefix/bin/$b"
done
echo secret >"$tmp/token"
echo '{}' >"$tmp/config.json"

# args_of NAME: the recorded argv as one line.
args_of() { tr '\n' ' ' <"$tmp/$1.args"; }

# A worker array task.
if env -i PATH="$PATH" HOME="$tmp" TMPDIR="$tmp" E2EAFF_PREFIX="$tmp/prefix" \
     SLURM_JOB_ID=1234 SLURM_ARRAY_JOB_ID=1200 SLURM_ARRAY_TASK_ID=5 SLURM_CPUS_PER_TASK=6 \
     bash "$dir/workers.sbatch" learner.example.org:50051 "$tmp/token" >"$tmp/out" 2>&1; then
  got=$(args_of sim_worker)
  want="--server learner.example.org:50051 --token-file $tmp/token --threads 6 "
  case "$got" in "$want"*) echo "ok: worker task argv: $got";; *) fail "worker argv '$got' does not start with '$want'";; esac
  case "$got" in *"--name slurm-1200_5"*) ;; *) fail "worker --name does not name the array task: $got";; esac
  case "$got" in *"--tls-ca"*) fail "worker uses TLS without E2EAFF_TLS_CA";; esac
else
  fail "workers.sbatch failed:"; cat "$tmp/out"
fi
rm -f "$tmp/sim_worker.args"

# From the environment, with TLS, and the address from the server's file.
echo "node17.cluster:50999" >"$tmp/server.address"
echo ca >"$tmp/ca.crt"
if env -i PATH="$PATH" TMPDIR="$tmp" E2EAFF_PREFIX="$tmp/prefix" E2EAFF_SERVER_FILE="$tmp/server.address" \
     E2EAFF_TOKEN_FILE="$tmp/token" E2EAFF_TLS_CA="$tmp/ca.crt" E2EAFF_MAX_ENVS=16 \
     SLURM_ARRAY_TASK_ID=0 SLURM_CPUS_PER_TASK=2 bash "$dir/workers.sbatch" >"$tmp/out" 2>&1; then
  got=$(args_of sim_worker)
  case "$got" in "--server node17.cluster:50999 --token-file $tmp/token --threads 2 "*"--tls-ca $tmp/ca.crt --max-envs 16 ") echo "ok: worker argv from env: $got";;
    *) fail "worker argv from env: $got";; esac
else
  fail "workers.sbatch (env) failed:"; cat "$tmp/out"
fi

# Refusals: nothing may start.
refuse() {  # refuse WHAT MESSAGE-FRAGMENT ENV...
  local what=$1 why=$2; shift 2
  rm -f "$tmp/sim_worker.args"
  if env -i PATH="$PATH" TMPDIR="$tmp" E2EAFF_PREFIX="$tmp/prefix" SLURM_CPUS_PER_TASK=2 "$@" \
       bash "$dir/workers.sbatch" >"$tmp/out" 2>&1; then
    fail "workers.sbatch accepted $what"
  elif [ -e "$tmp/sim_worker.args" ]; then
    fail "workers.sbatch started a worker despite $what"
  elif ! grep -q -e "$why" "$tmp/out"; then
    fail "workers.sbatch refused $what for another reason: $(cat "$tmp/out")"
  else
    echo "ok: refuses $what: $(tail -n 1 "$tmp/out")"
  fi
}
refuse "no server" "no server address" E2EAFF_TOKEN_FILE="$tmp/token"
refuse "a server without port" "is not HOST:PORT" E2EAFF_SERVER=learner E2EAFF_TOKEN_FILE="$tmp/token"
refuse "no token" "no token file" E2EAFF_SERVER=learner:50051
refuse "an unreadable token" "is not readable" E2EAFF_SERVER=learner:50051 E2EAFF_TOKEN_FILE="$tmp/nonexistent"
refuse "an unreadable CA" "E2EAFF_TLS_CA" E2EAFF_SERVER="[::1]:50051" E2EAFF_TOKEN_FILE="$tmp/token" E2EAFF_TLS_CA="$tmp/nonexistent"

# The server job.
mkdir -p "$tmp/run"
if env -i PATH="$PATH" E2EAFF_PREFIX="$tmp/prefix" E2EAFF_RUN_DIR="$tmp/run" E2EAFF_CONFIG="$tmp/config.json" \
     E2EAFF_TOKEN_FILE="$tmp/token" SLURM_CPUS_PER_TASK=16 bash "$dir/server.sbatch" >"$tmp/out" 2>&1; then
  got=$(args_of e2eaff-server)
  case "$got" in "--config $tmp/config.json --run-dir $tmp/run --listen 0.0.0.0:50051 --token-file $tmp/token ")
      echo "ok: server argv: $got";;
    *) fail "server argv: $got";; esac
  grep -Eq '^[A-Za-z0-9.-]+:50051$' "$tmp/run/server.address" \
    && echo "ok: server.address $(cat "$tmp/run/server.address")" || fail "server.address not written"
else
  fail "server.sbatch failed:"; cat "$tmp/out"
fi
if env -i PATH="$PATH" E2EAFF_PREFIX="$tmp/prefix" E2EAFF_RUN_DIR="$tmp/run" E2EAFF_CONFIG="$tmp/config.json" \
     E2EAFF_TOKEN_FILE="$tmp/token" E2EAFF_TLS_CERT="$tmp/ca.crt" bash "$dir/server.sbatch" >"$tmp/out" 2>&1; then
  fail "server.sbatch accepted a certificate without a key"
else
  echo "ok: server refuses --tls-cert without --tls-key"
fi

[ $status -eq 0 ] && echo "PASS: slurm scripts"
exit $status
