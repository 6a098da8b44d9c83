#!/usr/bin/env bash
# Checks that the runtime image's packages (scripts/install_deps.sh --runtime) provide every
# shared library the built binaries load: each library's package must be in the dependency
# closure of that list. Prints what is missing and exits 1 if anything is.
#   bash scripts/check_runtime_deps.sh [BIN_DIR]   (default build/bin)
set -euo pipefail
cd "$(dirname "$0")/.."
bin_dir="${1:-build/bin}"
runtime="$(sed -n 's/^RUNTIME=(\(.*\))$/\1/p' scripts/install_deps.sh)"
[ -n "$runtime" ] || { echo "check_runtime_deps: no RUNTIME=(...) line in scripts/install_deps.sh" >&2; exit 2; }
# shellcheck disable=SC2086
closure="$(apt-cache depends --recurse --no-recommends --no-suggests --no-conflicts --no-breaks --no-replaces \
  --no-enhances $runtime | grep -v '^ ' | sed 's/:.*//' | sort -u)"
# every library either binary loads, once, with the paths dpkg may know it by (merged /usr: a
# package ships /lib/... or /usr/lib/...); one dpkg -S call for them all
libs="$(for b in "$bin_dir/macmappo" "$bin_dir/macmappo-worker"; do ldd "$b" | awk '$3 ~ /^\// {print $3}'; done | sort -u)"
candidates() {
  local lib="$1" real
  real="$(readlink -f "$lib")"
  printf '%s\n' "$lib" "$real" "${lib/#\/usr\/lib/\/lib}" "${lib/#\/lib/\/usr\/lib}" "${real/#\/usr\/lib/\/lib}" \
    "${real/#\/lib/\/usr\/lib}"
}
# shellcheck disable=SC2046
owners="$( (dpkg -S $(for l in $libs; do candidates "$l"; done | sort -u) 2> /dev/null || true) | grep -v '^diversion')"
missing=0
for lib in $libs; do
  pkg=""
  for path in $(candidates "$lib"); do
    pkg="$(awk -v p="$path" -F': ' '$2 == p {sub(/:.*/, "", $1); print $1; exit}' <<< "$owners")"
    [ -n "$pkg" ] && break
  done
  if [ -z "$pkg" ] || ! grep -qx "$pkg" <<< "$closure"; then
    echo "check_runtime_deps: $lib (package '${pkg:-?}') is loaded by the binaries but not pulled in by the runtime list"
    missing=1
  fi
done
[ "$missing" -eq 0 ] && echo "check_runtime_deps: every library of macmappo and macmappo-worker comes with: $runtime"
exit "$missing"
