#!/usr/bin/env bash
# Installs what is missing, builds, and runs the whole test suite with CTest.
# Extra arguments go to ctest (e.g. -R geometry, -L unit).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$root/scripts/install-deps.sh"
bash "$root/scripts/build.sh"
build=${E2EAFF_BUILD_DIR:-$root/build}
cd "$build"
ctest --output-on-failure -j "${E2EAFF_TEST_JOBS:-2}" "$@"
