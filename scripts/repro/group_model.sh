#!/usr/bin/env bash
# The learner group's scaling model (docs/distributed.md), from figures measured here: one PPO
# update of the spread macro config at shrinking per-rank batches (`bench update`), the group's
# all-reduce at the sizes it sends (`bench allreduce`, loopback), the bytes and all-reduces per
# update and the measured W=1/W=2 rates (docs/data/group_scaling.json, scripts/repro/group_bench.sh).
# Projects the group's env steps/s for W = 1..64 machines on an assumed network (ring
# all-reduce: 2(W-1) message costs (Gloo's, measured on loopback, + the network's latency) +
# 2(W-1)/W x bytes / bandwidth per all-reduce), for a fixed group
# batch (strong scaling) and a fixed batch per rank (weak scaling). Writes docs/data/group_model.json.
#   bash scripts/repro/group_model.sh [--latency-us 30] [--gbit 10] [--bin B] [--out FILE]
set -euo pipefail
cd "$(dirname "$0")/../.."
latency_us=30
gbit=10
bin=build/bin/macmappo
out=docs/data/group_model.json
config=configs/simple_spread_macro.conf
while [ $# -gt 0 ]; do
  case "$1" in
    --latency-us) latency_us="$2"; shift 2 ;;
    --gbit) gbit="$2"; shift 2 ;;
    --bin) bin="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    *) echo "group_model: unknown argument '$1' (allowed: --latency-us US, --gbit G, --bin B, --out FILE)" >&2; exit 2 ;;
  esac
done
[ -x "$bin" ] || { echo "group_model: $bin is not an executable" >&2; exit 2; }
[ -f docs/data/group_scaling.json ] || { echo "group_model: run scripts/repro/group_bench.sh first" >&2; exit 2; }
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
for b in 1600 800 400 200 100 50; do
  echo "group_model: bench update, batch_size=$b" >&2
  "$bin" bench update --config "$config" --updates 15 --no-profile --json batch_size="$b" batch_size_end=0 \
    2> /dev/null | tail -1 > "$tmp/update_$b.json"
done
echo "group_model: bench allreduce" >&2
"$bin" bench allreduce --learners 2 --floats 1 1024 7682 15364 30000 --iters 300 --json 2> /dev/null | tail -1 > "$tmp/allreduce.json"
python3 scripts/repro/summarize.py group-model "$tmp" "$out" "$latency_us" "$gbit" "$config"
