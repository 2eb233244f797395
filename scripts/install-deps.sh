#!/usr/bin/env bash
# Installs exactly the Debian 12 packages e2eaff needs to build, test and run.
# Idempotent: packages already present are skipped, so a second run is fast.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config git
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libabsl-dev libsimbody-dev libeigen3-dev liburdfdom-dev
  libtorch-dev libopenblas0-pthread
  libgtest-dev googletest
  nlohmann-json3-dev libcli11-dev zlib1g-dev
  libcpp-httplib-dev prometheus-cpp-dev libassimp-dev
  chromium
  openssl iproute2 procps
  python3 python3-yaml
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

# Node.js and npm vendor the dashboard's libraries (dashboard/package.json);
# Debian's packages unless a node is already on the PATH.
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  missing+=(nodejs npm)
fi

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
else
  echo "install-deps: installing ${missing[*]}"
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The dashboard page's vendored libraries (uPlot, three.js) and its browser
# test driver (playwright-core, which drives Debian's chromium; it downloads
# no browser), at the versions package-lock.json pins. The build compiles
# the page's files into e2eaff-server, so nothing is fetched at run time.
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
lock=$root/dashboard/package-lock.json
stamp=$root/dashboard/node_modules/.package-lock.json
# (Skipped where only this script was copied, as in the Dockerfile's
# dependency layer: its build stage runs it again on the whole source.)
if [ -f "$lock" ] && { [ ! -f "$stamp" ] || [ "$lock" -nt "$stamp" ]; }; then
  echo "install-deps: npm ci in dashboard/"
  npm ci --prefix "$root/dashboard" --no-audit --no-fund --loglevel=error
fi
