#!/usr/bin/env bash
# The main job. Installs what is missing, builds, generates the default object
# catalogue (deterministic from one seed) and prints its inventory.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$root/scripts/install-deps.sh"
bash "$root/scripts/build.sh"
build=${E2EAFF_BUILD_DIR:-$root/build}
run=${E2EAFF_RUN_DIR:-$root/runs/default}
mkdir -p "$run"
"$build/cli/e2eaffctl" dataset generate --out "$run/catalogue" "$@"
"$build/cli/e2eaffctl" dataset inspect "$run/catalogue"
