#!/usr/bin/env bash
# Renders deploy/k8s (base, overlays/example, overlays/example-tls,
# overlays/gpu-example) with `kubectl kustomize` (or `kustomize build`) and checks the rendered
# objects with check_k8s.py, including its self-test (deliberate breakages
# of each rendering must be caught).
# Usage: check_k8s.sh SOURCE_DIR. Exit 0 pass, 1 fail, 77 skipped (no kubectl
# with kustomize v4+: Debian 12 packages only kubectl 1.20; deploy/README.md).
set -euo pipefail
src=${1:?usage: check_k8s.sh SOURCE_DIR}
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
k8s=$src/deploy/k8s

# The renderer: kubectl's built-in kustomize, v4 or newer (components,
# labels:, replicas:, configMapGenerator envs:). Debian 12's own kubectl
# (package kubernetes-client, v1.20.2) embeds kustomize v2.0.3, which cannot
# read these kustomizations, so it counts as absent; a standalone `kustomize`
# binary is used when present.
render=()
if command -v kustomize >/dev/null 2>&1; then
  render=(kustomize build)
elif command -v kubectl >/dev/null 2>&1; then
  kv=$(kubectl version --client 2>/dev/null | sed -n 's/^Kustomize Version: v\([0-9][0-9]*\).*/\1/p')
  if [ -n "$kv" ] && [ "$kv" -ge 4 ]; then
    render=(kubectl kustomize)
  else
    echo "SKIP: $(command -v kubectl) embeds no kustomize v4+ ($(kubectl version --client 2>&1 | head -n 1));"
    echo "      Debian 12's kubernetes-client 1.20 is too old: install kubectl >= 1.24 from the"
    echo "      Kubernetes apt repository (or a kustomize binary) to run this check"
    exit 77
  fi
else
  echo "SKIP: kubectl not found (Debian 12 only has kubernetes-client 1.20, whose kustomize is"
  echo "      too old; install kubectl >= 1.24 from the Kubernetes apt repository to run this check)"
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
  if ! "${render[@]}" "$k8s/$dir" >"$tmp/$name.yaml" 2>"$tmp/$name.err"; then
    echo "FAIL $dir: ${render[*]} failed:"; cat "$tmp/$name.err"; status=1; return
  fi
  if [ -s "$tmp/$name.err" ]; then
    echo "FAIL $dir: ${render[*]} warned:"; cat "$tmp/$name.err"; status=1; return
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
