#!/usr/bin/env bash
# Checks that the Debian packages in RUNTIME_LIST provide every shared library
# the installed e2eaff binaries need.
#   check-runtime-deps.sh PREFIX RUNTIME_LIST
# Two uses (deploy/docker/Dockerfile):
#  - build stage: each DT_NEEDED library of PREFIX/bin/* and PREFIX/lib/*.so*
#    is mapped to its package (dpkg -S); that package must be in RUNTIME_LIST
#    or in the dependency closure of RUNTIME_LIST (apt-cache depends), else
#    the final image would miss it. Prints the packages found.
#  - final stage (E2EAFF_CHECK_LDD=1): `ldd` must resolve every library.
# Exit 0 when satisfied, 1 otherwise (naming the binary, library, package).
set -euo pipefail
prefix=${1:?usage: check-runtime-deps.sh PREFIX RUNTIME_LIST}
list=${2:?usage: check-runtime-deps.sh PREFIX RUNTIME_LIST}

mapfile -t elves < <(find "$prefix/bin" "$prefix/lib" -type f \( -perm -u+x -o -name '*.so*' \) 2>/dev/null |
                     while read -r f; do
                       magic=$(LC_ALL=C dd if="$f" bs=4 count=1 2>/dev/null | od -An -tx1 | tr -d ' \n')
                       [ "$magic" = 7f454c46 ] && echo "$f"
                     done)
[ ${#elves[@]} -gt 0 ] || { echo "check-runtime-deps: no ELF files under $prefix/bin or $prefix/lib"; exit 1; }
status=0

if [ "${E2EAFF_CHECK_LDD:-0}" = 1 ]; then
  for f in "${elves[@]}"; do
    missing=$(ldd "$f" 2>&1 | grep 'not found' || true)
    if [ -n "$missing" ]; then
      echo "check-runtime-deps: $f: unresolved: $missing"; status=1
    fi
  done
  [ $status -eq 0 ] && echo "check-runtime-deps: ldd resolves all libraries of ${#elves[@]} files"
  exit $status
fi

mapfile -t wanted < <(sed -e 's/#.*//' -e 's/[[:space:]]//g' "$list" | grep -v '^$')
# The closure apt will install for the list (Depends/PreDepends, recursively).
closure=$( { printf '%s\n' "${wanted[@]}";
             apt-cache depends --recurse --no-recommends --no-suggests --no-conflicts \
               --no-breaks --no-replaces --no-enhances "${wanted[@]}" 2>/dev/null |
             sed -n 's/^ *\(Pre\)\{0,1\}Depends: \([^ <>]*\).*/\2/p'; } |
           sed 's/:.*//' | sort -u)

declare -A seen=()
for f in "${elves[@]}"; do
  while read -r lib; do
    # Our own libraries are not packages.
    [ -e "$prefix/lib/$lib" ] && continue
    path=$(ldconfig -p | awk -v l="$lib" '$1 == l && !p { print $NF; p = 1 }')
    if [ -z "$path" ]; then
      echo "check-runtime-deps: $f needs $lib, which is not installed here"; status=1; continue
    fi
    # dpkg knows the path it unpacked: the symlink (usually) or its target.
    pkg=$( { dpkg -S "$path" || dpkg -S "$(readlink -f "$path")"; } 2>/dev/null |
           awk -F: 'NR == 1 { print $1 }')
    if [ -z "$pkg" ]; then
      echo "check-runtime-deps: $f needs $lib ($path), owned by no package"; status=1; continue
    fi
    seen[$pkg]=1
    if ! grep -qx -- "$pkg" <<<"$closure"; then
      echo "check-runtime-deps: $f needs $lib from package $pkg, not in $list nor pulled by it"
      status=1
    fi
  done < <(objdump -p "$f" | awk '$1 == "NEEDED" { print $2 }')
done
echo "check-runtime-deps: ${#elves[@]} files need packages: ${!seen[*]}"
exit $status
