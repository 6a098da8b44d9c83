#!/usr/bin/env bash
# Learner-group scaling: `macmappo bench pipeline --learners W` of the shipped
# spread macro config for each W, every rank with its own --workers worker processes, the Ws
# alternated run by run; writes every run and the medians to docs/data/group_scaling.json.
# Run it alone on the machine. On 2 cores, W=2 shares the cores W=1 had: it cannot show
# scaling, only the overhead (see docs/distributed.md).
#   bash scripts/repro/group_bench.sh [--learners "1 2"] [--workers K] [--runs N] [--seconds S] [--bin B] [--out FILE]
set -euo pipefail
cd "$(dirname "$0")/../.."
learners="1 2"
workers=1
runs=3
seconds=10
bin=build/bin/macmappo
out=docs/data/group_scaling.json
config=configs/simple_spread_macro.conf
while [ $# -gt 0 ]; do
  case "$1" in
    --learners) learners="$2"; shift 2 ;;
    --workers) workers="$2"; shift 2 ;;
    --runs) runs="$2"; shift 2 ;;
    --seconds) seconds="$2"; shift 2 ;;
    --bin) bin="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --config) config="$2"; shift 2 ;;
    *) echo "group_bench: unknown argument '$1' (allowed: --learners \"W ...\", --workers K, --runs N, --seconds S, --bin B, --out FILE, --config FILE)" >&2; exit 2 ;;
  esac
done
[ -x "$bin" ] || { echo "group_bench: $bin is not an executable (build first, or pass --bin)" >&2; exit 2; }
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
lines="$tmp/runs.jsonl"
for r in $(seq 1 "$runs"); do
  for w in $learners; do
    echo "group_bench: run $r, $w learner(s) x $workers worker(s)" >&2
    "$bin" bench pipeline --config "$config" --learners "$w" --workers "$workers" --seconds "$seconds" --runs 1 \
      --json 2> "$tmp/log_${w}_$r" | tail -1 >> "$lines"
  done
done
python3 scripts/repro/summarize.py group-bench "$lines" "$out" "$learners" "$workers" "$runs" "$seconds" "$config" "$(nproc)"
