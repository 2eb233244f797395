#!/usr/bin/env bash
# Renders deploy/k8s (base, overlays/example, overlays/example-tls,
# overlays/gpu-example) with `kubectl kustomize` and checks the rendered
# objects with check_k8s.py, including its self-test (deliberate breakages
# of each rendering must be caught).
# Usage: check_k8s.sh SOURCE_DIR. Exit 0 pass, 1 fail, 77 skipped (no kubectl:
# it is not packaged in Debian 12; see deploy/README.md).
set -euo pipefail
src=${1:?usage: check_k8s.sh SOURCE_DIR}
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
k8s=$src/deploy/k8s

if ! command -v kubectl >/dev/null 2>&1; then
  echo "SKIP: kubectl not found (not in Debian 12's archive; install it from"
  echo "      the Kubernetes apt repository to run this check)"
  exit 77
fi
if ! python3 -c 'import yaml' 2>/dev/null; then
  echo "FAIL: python3 module yaml missing (Debian package python3-yaml, in scripts/install-deps.sh)"
  exit 1
fi

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
status=0

# check NAME DIR CHECKER-ARGS...
check() {
  local name=$1 dir=$2; shift 2
  if ! kubectl kustomize "$k8s/$dir" >"$tmp/$name.yaml" 2>"$tmp/$name.err"; then
    echo "FAIL $dir: kubectl kustomize failed:"; cat "$tmp/$name.err"; status=1; return
  fi
  if [ -s "$tmp/$name.err" ]; then
    echo "FAIL $dir: kubectl kustomize warned:"; cat "$tmp/$name.err"; status=1; return
  fi
  echo "== $dir"
  python3 "$here/check_k8s.py" --render "$tmp/$name.yaml" "$@" || status=1
  python3 "$here/check_k8s.py" --render "$tmp/$name.yaml" --self-test "$@" || status=1
}

check base        base                  --workers 2
check example     overlays/example      --workers 8 --namespace e2eaff
check example-tls overlays/example-tls  --workers 8 --namespace e2eaff --tls
check gpu         overlays/gpu-example  --workers 8 --namespace e2eaff --gpu

# The overlay must really change the base: resources patched.
python3 - "$tmp/base.yaml" "$tmp/example.yaml" <<'PY' || status=1
import sys, yaml
def res(path):
    for d in yaml.safe_load_all(open(path)):
        if d and d["kind"] == "StatefulSet":
            return d["spec"]["template"]["spec"]["containers"][0]["resources"]
base, ex = res(sys.argv[1]), res(sys.argv[2])
if base == ex:
    print("FAIL overlays/example: server resources equal the base's (patch not applied)")
    sys.exit(1)
print(f"overlay resources: base {base['limits']} -> example {ex['limits']}")
PY

# Every JSON config in deploy/ parses.
while IFS= read -r -d '' f; do
  python3 -c 'import json,sys; json.load(open(sys.argv[1]))' "$f" \
    || { echo "FAIL: $f is not valid JSON"; status=1; }
done < <(find "$src/deploy" -name '*.json' -print0)

[ $status -eq 0 ] && echo "PASS: kustomize renderings"
exit $status
