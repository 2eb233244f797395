#!/usr/bin/env bash
# Checks deploy/systemd with `systemd-analyze verify` and `systemd-analyze
# security --offline`. verify needs every ExecStart binary to exist, and the
# e2eaff binaries are not installed on a build machine, so it runs on copies in
# a temporary unit directory whose /opt/e2eaff/bin/* paths are replaced by
# /bin/true stand-ins (drop-ins included, as installed: NAME.service.d/*.conf).
# Any output of verify (unknown keys, bad values, missing commands) fails.
# Usage: check_systemd.sh SOURCE_DIR. Exit 0 pass, 1 fail, 77 skipped.
set -euo pipefail
src=${1:?usage: check_systemd.sh SOURCE_DIR}
dir=$src/deploy/systemd

if ! command -v systemd-analyze >/dev/null 2>&1; then
  echo "SKIP: systemd-analyze not found (Debian package systemd)"
  exit 77
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# Does verify work here at all (it needs no running systemd, but some
# sandboxes lack what it uses)? Probe with a trivial unit.
printf '[Unit]\nDescription=probe\n[Service]\nExecStart=/bin/true\n' >"$tmp/probe.service"
if ! out=$(SYSTEMD_UNIT_PATH="$tmp:" systemd-analyze verify --man=no "$tmp/probe.service" 2>&1) || [ -n "$out" ]; then
  echo "SKIP: systemd-analyze verify does not work in this environment: $out"
  exit 77
fi
rm "$tmp/probe.service"

status=0
cp "$dir/e2eaff-server.service" "$dir/sim-worker@.service" "$tmp/"
mkdir "$tmp/e2eaff-server.service.d" "$tmp/sim-worker@.service.d"
cp "$dir/e2eaff-server-tls.conf" "$tmp/e2eaff-server.service.d/tls.conf"
cp "$dir/sim-worker-tls.conf" "$tmp/sim-worker@.service.d/tls.conf"
# The stand-ins: only the binary path changes; every other line is verified.
sed -i 's|/opt/e2eaff/bin/[A-Za-z0-9_-]*|/bin/true|g' "$tmp"/*.service "$tmp"/*.d/*.conf

for unit in e2eaff-server.service sim-worker@1.service sim-worker@gpu-node-7.service; do
  if out=$(cd "$tmp" && SYSTEMD_UNIT_PATH="$tmp:" systemd-analyze verify --man=no "$tmp/$unit" 2>&1) && [ -z "$out" ]; then
    echo "ok: verify $unit (with tls.conf drop-in)"
  else
    echo "FAIL: verify $unit:"; echo "$out"; status=1
  fi
done

# Without the drop-ins too (the plain units are what most hosts install).
rm -r "$tmp/e2eaff-server.service.d" "$tmp/sim-worker@.service.d"
for unit in e2eaff-server.service sim-worker@1.service; do
  if out=$(cd "$tmp" && SYSTEMD_UNIT_PATH="$tmp:" systemd-analyze verify --man=no "$tmp/$unit" 2>&1) && [ -z "$out" ]; then
    echo "ok: verify $unit"
  else
    echo "FAIL: verify $unit:"; echo "$out"; status=1
  fi
done

# Fields the deployment relies on (deploy/README.md, "systemd").
need() {  # need FILE REGEX WHAT
  if ! grep -Eq -e "$2" "$dir/$1"; then echo "FAIL: $1 lacks $3"; status=1; fi
}
for u in e2eaff-server.service sim-worker@.service; do
  need "$u" '^Restart=on-failure$' "Restart=on-failure"
  need "$u" '^RestartSec=' "RestartSec="
  need "$u" '^StartLimitIntervalSec=' "StartLimitIntervalSec="
  need "$u" '^StartLimitBurst=' "StartLimitBurst="
  need "$u" '^DynamicUser=yes$' "DynamicUser=yes"
  need "$u" '^ProtectSystem=strict$' "ProtectSystem=strict"
  need "$u" '^ProtectHome=yes$' "ProtectHome=yes"
  need "$u" '^PrivateTmp=yes$' "PrivateTmp=yes"
  need "$u" '^NoNewPrivileges=yes$' "NoNewPrivileges=yes"
  need "$u" '^CapabilityBoundingSet=$' "an empty CapabilityBoundingSet="
  need "$u" '^RestrictAddressFamilies=AF_INET AF_INET6 AF_UNIX$' "RestrictAddressFamilies=AF_INET AF_INET6 AF_UNIX"
  need "$u" '^MemoryMax=' "MemoryMax="
  need "$u" '^EnvironmentFile=-/etc/e2eaff/' "an EnvironmentFile under /etc/e2eaff"
  need "$u" '^LoadCredential=token:/etc/e2eaff/token$' "the token credential"
  need "$u" '--token-file %d/token' "--token-file from the credential directory"
done
need e2eaff-server.service '^StateDirectory=e2eaff$' "StateDirectory=e2eaff"
need e2eaff-server.service '--run-dir %S/e2eaff ' "--run-dir in the StateDirectory"
need e2eaff-server.service '--listen \$\{E2EAFF_LISTEN\}' "--listen from the environment file"
need e2eaff-server.service '^TimeoutStopSec=' "TimeoutStopSec= (SIGTERM checkpoint)"
need sim-worker@.service '--server \$\{E2EAFF_SERVER\}' "--server from the environment file"
need sim-worker@.service '%i' "use of the instance name %i"
need e2eaff-server-tls.conf '--tls-cert %d/server.crt --tls-key %d/server.key' "--tls-cert/--tls-key"
need sim-worker-tls.conf '--tls-ca %d/ca.crt' "--tls-ca"
need server.env '^E2EAFF_LISTEN=0\.0\.0\.0:[0-9]+$' "E2EAFF_LISTEN=0.0.0.0:PORT"
need worker.env '^E2EAFF_SERVER=[A-Za-z0-9.-]+:[0-9]+$' "E2EAFF_SERVER=HOST:PORT"

# Exposure score (0 = locked down, 10 = unrestricted): at most 2.5.
for unit in e2eaff-server.service sim-worker@1.service; do
  if out=$(cd "$tmp" && SYSTEMD_UNIT_PATH="$tmp:" systemd-analyze security --offline=yes \
             --threshold=25 --no-pager "$tmp/$unit" 2>&1); then
    echo "ok: $(echo "$out" | grep 'Overall exposure' | sed 's/^→ *//')"
  else
    echo "FAIL: security $unit:"; echo "$out" | grep -v '^✓' | tail -25; status=1
  fi
done

[ $status -eq 0 ] && echo "PASS: systemd units"
exit $status
