#!/usr/bin/env bash
# The CP forward of two builds side by side: alternating rounds of
# `learner_bench --profile_cp` (seconds per forward) on the small preset (8
# clouds) and the method preset (22 clouds), then the median ratio.
#   bench/learner/ab_cp_forward.sh OLD_BUILD_DIR NEW_BUILD_DIR [ROUNDS=4] [SECONDS=3]
# Each build dir needs bench/learner/learner_bench with --profile_cp.
set -euo pipefail
old=$1 new=$2 rounds=${3:-4} secs=${4:-3}
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
export OPENBLAS_CORETYPE=${OPENBLAS_CORETYPE:-SkylakeX} OPENBLAS_NUM_THREADS=1
out=$(mktemp)
for cfg in "configs/learner_small.json 8" "configs/learner_method.json 22"; do
  set -- $cfg
  for r in $(seq "$rounds"); do
    for b in "old:$old" "new:$new"; do
      t=$("${b#*:}/bench/learner/learner_bench" --config "$1" --threads 1 --cp_batch "$2" --profile_cp "$secs" | tail -1 | awk '{print $(NF-2)}')
      echo "$1 $2 $r ${b%%:*} $t" | tee -a "$out"
    done
  done
done
python3 - "$out" <<'PY'
import collections, statistics, sys
d = collections.defaultdict(list)
for line in open(sys.argv[1]):
    cfg, clouds, _r, which, t = line.split()
    d[(cfg, clouds, which)].append(float(t))
for cfg, clouds in sorted({(k[0], k[1]) for k in d}):
    o, n = d[(cfg, clouds, "old")], d[(cfg, clouds, "new")]
    print("%s, %s clouds: old %.4f-%.4f s, new %.4f-%.4f s, median ratio %.2fx (per round %s)" % (
        cfg, clouds, min(o), max(o), min(n), max(n), statistics.median(o) / statistics.median(n),
        " ".join("%.2f" % (a / b) for a, b in zip(o, n))))
PY
rm -f "$out"
