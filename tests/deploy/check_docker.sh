#!/usr/bin/env bash
# shellcheck disable=SC2015  # "A && ok || fail": ok/echo cannot fail
# Static checks of deploy/docker (no Docker daemon needed, none is assumed):
# the Dockerfile's stages (debian:12, build via scripts/install-deps.sh,
# slim non-root final stage installing runtime-packages.txt), that every
# runtime package exists in the configured Debian archive (apt-cache policy),
# that the runtime list holds the shared-library counterpart of every -dev
# package of scripts/install-deps.sh, and the build-context ignore file.
# Usage: check_docker.sh SOURCE_DIR. Exit 0 pass, 1 fail.
set -euo pipefail
src=${1:?usage: check_docker.sh SOURCE_DIR}
dir=$src/deploy/docker
df=$dir/Dockerfile
status=0
fail() { echo "FAIL: $*"; status=1; }
ok() { echo "ok: $*"; }

[ -f "$df" ] || { fail "$df missing"; exit 1; }
mapfile -t froms < <(grep -E '^FROM ' "$df")
[ ${#froms[@]} -ge 2 ] && ok "${#froms[@]} stages" || fail "expected a build and a final stage, got ${#froms[@]} FROM lines"
grep -Eq '^ARG DEBIAN_IMAGE=debian:12$' "$df" && ok "base debian:12" || fail "base image is not debian:12 (ARG DEBIAN_IMAGE=debian:12)"
for f in "${froms[@]}"; do
  case "$f" in "FROM \${DEBIAN_IMAGE}"*|"FROM debian:12"*) ;; *) fail "stage not on debian:12: $f";; esac
done
grep -Eq '^RUN bash /src/scripts/install-deps.sh' "$df" && ok "build stage runs scripts/install-deps.sh" \
  || fail "build stage does not run scripts/install-deps.sh"
grep -q 'cmake --install build --prefix /opt/e2eaff' "$df" && ok "installs into /opt/e2eaff" \
  || fail "no 'cmake --install build --prefix /opt/e2eaff'"

# The final stage: everything after the last FROM.
final=$(awk '/^FROM /{buf=""} {buf = buf $0 "\n"} END {printf "%s", buf}' "$df")
grep -q 'runtime-packages.txt' <<<"$final" || fail "final stage does not install runtime-packages.txt"
grep -q -- '--no-install-recommends' <<<"$final" || fail "final stage installs recommends"
grep -q 'COPY --from=build /opt/e2eaff /opt/e2eaff' <<<"$final" || fail "final stage does not copy /opt/e2eaff from the build stage"
if grep -Eq 'install-deps\.sh|-dev\b|build-essential' <<<"$final"; then fail "final stage installs build dependencies"; fi
user=$(grep -E '^USER ' <<<"$final" | tail -n 1 | awk '{print $2}')
case "${user%%:*}" in
  ""|0|root) fail "final stage runs as '${user:-root}' (needs a non-root USER)";;
  *) ok "final stage runs as $user";;
esac
[ "${user%%:*}" = 10001 ] || fail "USER ${user} differs from the manifests' runAsUser 10001"
grep -Eq '^EXPOSE 50051$' <<<"$final" || fail "final stage does not EXPOSE 50051 (the default port)"
grep -Eq '^(ENTRYPOINT|CMD) ' <<<"$final" || fail "no ENTRYPOINT/CMD"
for b in e2eaff-server sim_worker e2eaffctl; do
  grep -q "/opt/e2eaff/bin/$b" "$df" || fail "Dockerfile never checks /opt/e2eaff/bin/$b"
done

# The runtime list.
mapfile -t runtime < <(sed -e 's/#.*//' -e 's/[[:space:]]//g' "$dir/runtime-packages.txt" | grep -v '^$')
[ ${#runtime[@]} -gt 0 ] || fail "runtime-packages.txt is empty"
for p in "${runtime[@]}"; do
  case "$p" in *-dev|build-essential|cmake|ninja-build|*-compiler*) fail "runtime package $p is a build dependency";; esac
done

# Packages of scripts/install-deps.sh (its PACKAGES=( ... ) array).
mapfile -t build_pkgs < <(sed -n '/^PACKAGES=(/,/^)/p' "$src/scripts/install-deps.sh" |
                          sed -e '1d' -e '$d' -e 's/#.*//' | tr -s ' \t' '\n' | grep -v '^$')
[ ${#build_pkgs[@]} -gt 0 ] || fail "cannot read PACKAGES from scripts/install-deps.sh"

in_runtime() { local r; for r in "${runtime[@]}"; do [ "$r" = "$1" ] && return 0; done; return 1; }

libc6_policy=$(apt-cache policy libc6 2>/dev/null || true)
if command -v apt-cache >/dev/null 2>&1 && grep -q 'Candidate: [0-9]' <<<"$libc6_policy"; then
  before=$status
  # One apt-cache call for all packages (each call loads the whole cache).
  policy=$(apt-cache policy "${runtime[@]}" 2>/dev/null || true)
  for p in "${runtime[@]}"; do
    cand=$(awk -v p="$p:" '$0 == p {f = 1; next} /^[^ ]/ {f = 0} f && /Candidate:/ {print $2}' <<<"$policy")
    if [ -z "$cand" ] || [ "$cand" = "(none)" ]; then fail "runtime package $p is not in the Debian archive"; fi
  done
  [ $status -eq "$before" ] && ok "all ${#runtime[@]} runtime packages have an archive candidate"
  before=$status
  # Every library -dev package's shared-library Depends must be in the runtime
  # list (libgtest-dev: tests only, not in the image).
  devs=()
  for p in "${build_pkgs[@]}"; do
    case "$p" in libgtest-dev) ;; lib*-dev|zlib1g-dev) devs+=("$p");; esac
  done
  while read -r dev dep; do
    in_runtime "$dep" || fail "install-deps.sh has $dev, whose runtime library $dep is not in runtime-packages.txt"
  done < <(apt-cache depends "${devs[@]}" 2>/dev/null |
           awk '/^[^ ]/ {pkg = $1} /^  (Pre)?Depends:/ {print pkg, $2}' |
           awk '$2 ~ /^(lib|zlib)/ && $2 !~ /-dev$/')
  [ $status -eq "$before" ] && ok "runtime list covers the -dev packages of install-deps.sh"
else
  echo "note: apt-cache has no package lists here; archive checks skipped"
fi
# Runtime libraries named directly in install-deps.sh (e.g. libopenblas0-pthread).
for p in "${build_pkgs[@]}"; do
  case "$p" in lib*-dev|libgtest*) ;; lib*) in_runtime "$p" || fail "install-deps.sh runtime library $p missing from runtime-packages.txt";; esac
done

# Build context filter.
ign=$dir/Dockerfile.dockerignore
if [ -f "$ign" ]; then
  for pat in .git build runs; do
    grep -qx -- "$pat" "$ign" || fail "Dockerfile.dockerignore does not exclude $pat"
  done
  ok "Dockerfile.dockerignore excludes .git, build, runs"
else
  fail "deploy/docker/Dockerfile.dockerignore missing"
fi

bash -n "$dir/check-runtime-deps.sh" || fail "bash -n check-runtime-deps.sh"
if command -v shellcheck >/dev/null 2>&1; then
  shellcheck "$dir/check-runtime-deps.sh" && ok "shellcheck check-runtime-deps.sh" || fail "shellcheck check-runtime-deps.sh"
fi
if command -v hadolint >/dev/null 2>&1; then
  hadolint "$df" && ok "hadolint" || fail "hadolint Dockerfile"
fi

[ $status -eq 0 ] && echo "PASS: Dockerfile (static; not built here)"
exit $status
