#!/usr/bin/env bash
# Configures and builds e2eaff into ./build (or $E2EAFF_BUILD_DIR) with Ninja.
# Extra arguments go to CMake's configure step, e.g. -DE2EAFF_SANITIZE=ON.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${E2EAFF_BUILD_DIR:-$root/build}
jobs=${E2EAFF_JOBS:-$(nproc)}
if [ ! -f "$build/build.ninja" ] || [ $# -gt 0 ]; then
  cmake -S "$root" -B "$build" -G Ninja "$@"
fi
cmake --build "$build" -j "$jobs"
