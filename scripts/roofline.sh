#!/usr/bin/env bash
# The roofline of the PPO update for the shipped simple_spread configs (issue 24): one
# `macmappo bench update --updates N --json` per config, written with its command to
# docs/data/update_roofline.json. Run it alone on the machine.
#   bash scripts/roofline.sh [--updates N] [--out FILE]
# MACMAPPO_BIN=FILE runs another build; MACMAPPO_BIN_COMMIT=C then names its commit in the file
# (default: this checkout's HEAD, which is that build's only for build/bin/macmappo).
set -euo pipefail
cd "$(dirname "$0")/.."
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
  python3 -c 'import json,sys; print(json.dumps({"command": "macmappo " + sys.argv[1], "result": json.loads(sys.argv[2])}))' \
    "$cmd" "$("$bin" $cmd 2> /dev/null | grep '^{' | tail -1)" >> "$tmp"
done
python3 - "$tmp" "$out" "${MACMAPPO_BIN_COMMIT:-$(git rev-parse --short HEAD 2>/dev/null || echo nogit)}" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
json.dump({"script": "bash scripts/roofline.sh", "commit": sys.argv[3], "runs": rows}, open(sys.argv[2], "w"), indent=1)
for r in rows:
    x = r["result"]
    print(f'{x["scenario"]} {x["mode"]}: {x["update_s"]:.3f} s/update, {x["achieved_gflops"]:.1f} GFLOP/s, '
          f'mm {x["gemm_same_shapes_gflops"]:.1f}, peak {x["fma_peak"]["gflops"]:.0f}, '
          + " ".join(f'{k} {v["share"]:.0%}' for k, v in x.get("op_kinds", {}).get("by_kind", {}).items()))
PY
