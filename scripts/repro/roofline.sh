#!/usr/bin/env bash
# The roofline of the PPO update for the shipped simple_spread configs: one
# `macmappo bench update --updates N --json` per config, written with its command to
# docs/data/update_roofline.json. Run it alone on the machine.
#   bash scripts/repro/roofline.sh [--updates N] [--out FILE]
# MACMAPPO_BIN=FILE runs another build; MACMAPPO_BIN_COMMIT=C then names its commit in the file
# (default: this checkout's HEAD, which is that build's only for build/bin/macmappo).
set -euo pipefail
cd "$(dirname "$0")/../.."
updates=10
out=docs/data/update_roofline.json
while [ $# -gt 0 ]; do
  case "$1" in
    --updates) updates="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    *) echo "roofline: unknown argument '$1' (allowed: --updates N, --out FILE)" >&2; exit 2 ;;
  esac
done
bin="${MACMAPPO_BIN:-build/bin/macmappo}"
[ -x "$bin" ] || bash scripts/build.sh
tmp="$(mktemp)"
trap 'rm -f "$tmp"' EXIT
for c in macro primitive; do
  cmd="bench update --config configs/simple_spread_$c.conf --updates $updates --json"
  echo "roofline: macmappo $cmd" >&2
  # shellcheck disable=SC2086
  python3 scripts/repro/summarize.py record "macmappo $cmd" "$("$bin" $cmd 2> /dev/null | grep '^{' | tail -1)" >> "$tmp"
done
python3 scripts/repro/summarize.py roofline "$tmp" "$out" "${MACMAPPO_BIN_COMMIT:-$(git rev-parse --short HEAD 2>/dev/null || echo nogit)}"
