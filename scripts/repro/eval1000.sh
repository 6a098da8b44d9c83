#!/usr/bin/env bash
# Evaluates finished runs on 1,000 deterministic episodes (for a claim near its threshold):
#   bash scripts/repro/eval1000.sh RUN_DIR [RUN_DIR ...]
# writes RUN_DIR/eval1000.json (`macmappo eval --checkpoint RUN_DIR --episodes 1000 --json`, the
# newest checkpoint; the same first seed as eval.json's 100 episodes). scripts/repro/long_horizon_report.py
# uses it where both modes of a task have it.
set -euo pipefail
cd "$(dirname "$0")/../.."
bin="${MACMAPPO_BIN:-build/bin/macmappo}"
[ $# -gt 0 ] || { echo "usage: bash scripts/repro/eval1000.sh RUN_DIR [RUN_DIR ...]" >&2; exit 2; }
for d in "$@"; do
  [ -f "$d/eval.json" ] || { echo "eval1000: $d has no eval.json (not a finished run)" >&2; exit 2; }
  "$bin" eval --checkpoint "$d" --episodes 1000 --json 2> /dev/null | grep '^{' > "$d/eval1000.json.tmp"
  mv "$d/eval1000.json.tmp" "$d/eval1000.json"
  echo "eval1000: $d"
done
