#!/usr/bin/env bash
# End-to-end throughput of named variants of the main job's preset
# (configs/train_push_drawer.json: push drawer, 32 environments, two spawned
# workers), run one after another and repeated for R rounds, so that every
# variant sees the machine's slow and fast minutes alike. Prints each run's
# median env steps/s, core-seconds split and busy share
# (summarize_metrics.py --compare), then per variant the median over its
# rounds and the ratio to the first variant.
#
# Usage: bench/server/variants_bench.sh ITERATIONS ROUNDS NAME='ARGS' [NAME='ARGS' ...]
#   ARGS: e2eaff-server arguments of that variant (word-split), e.g.
#     base='' mbt2='--set learner.ppo.micro_batch_threads=2'
#   A variant's ARGS may start with @DIR to run DIR's e2eaff-server (a build
#   of another commit) instead of ./build's: old='@/tmp/old/build'.
#   The first 5 iterations of every run are skipped.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
[ $# -ge 3 ] || { sed -n '2,16p' "$0"; exit 2; }
iterations=$1 rounds=$2
shift 2
catalogue=${E2EAFF_CATALOGUE:-$root/runs/catalogue}
out=${E2EAFF_BENCH_DIR:-$(mktemp -d /tmp/e2eaff-variants-bench.XXXXXX)}
mkdir -p "$out"
names=() args=()
for v in "$@"; do
  [[ "$v" == *=* ]] || { echo "variants_bench: '$v' is not NAME='ARGS'" >&2; exit 2; }
  names+=("${v%%=*}") args+=("${v#*=}")
done
[ -f "$catalogue/catalogue.json" ] || "$root/build/cli/e2eaffctl" dataset generate --out "$catalogue" >/dev/null
echo "date: $(date -u '+%Y-%m-%d %H:%M UTC'); cpu: $(lscpu | sed -n 's/^Model name: *//p'), $(nproc) cores; load average: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "preset: configs/train_push_drawer.json, $iterations iterations per run, $rounds rounds, runs in $out"
runs=()
for r in $(seq 1 "$rounds"); do
  for i in "${!names[@]}"; do
    build=$root/build a=${args[$i]}
    if [[ "$a" == @* ]]; then build=${a%% *}; build=${build#@}; a=${a#@"$build"}; fi
    dir=$out/${names[$i]}_r$r
    rm -rf "$dir"
    # shellcheck disable=SC2086  # ARGS are meant to be word-split
    "$build/server/e2eaff-server" --config "$root/configs/train_push_drawer.json" \
      --set "catalogue.dir=$catalogue" --run-dir "$dir" --spawn-workers 2 --listen 127.0.0.1:0 \
      --set "server.max_iterations=$iterations" --set "server.time_budget_s=0" $a >"$dir.log" 2>&1 ||
      { echo "run $dir failed:"; tail -5 "$dir.log"; exit 1; }
    runs+=("$dir")
  done
done
python3 "$root/bench/server/summarize_metrics.py" --compare "${runs[@]}" --skip 5
python3 - "$out" "${names[@]}" <<'EOF'
import json, os, statistics, sys
out, names = sys.argv[1], sys.argv[2:]
def rate(d):
    rows = [json.loads(l) for l in open(os.path.join(d, "metrics.jsonl")) if l.strip()][5:]
    return statistics.median(r["env_steps_per_s"] for r in rows if r.get("env_steps_per_s", 0) > 0)
per = {n: [rate(os.path.join(out, f)) for f in sorted(os.listdir(out))
           if f.startswith(n + "_r") and os.path.isdir(os.path.join(out, f))] for n in names}
base = statistics.median(per[names[0]])
print("| variant | median env steps/s per round | median | ratio to %s |" % names[0])
print("|---|---|---|---|")
for n in names:
    m = statistics.median(per[n])
    print("| %s | %s | %.0f | %.2f |" % (n, ", ".join("%.0f" % x for x in per[n]), m, m / base))
EOF
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
