#!/usr/bin/env bash
# Learning-on training throughput of two builds side by side (measurement):
# `macmappo train --workers 2` of the shipped spread configs with evaluations off, the two
# binaries alternated, N runs each; each run's env steps/s between its 10th and last update
# (metrics.csv). Writes every run, the medians and the ratio to docs/data/train_ab.json. Run it
# alone on the machine.
#   bash scripts/repro/train_ab.sh --before OLD/macmappo --after NEW/macmappo [--runs N] [--out FILE]
# Each binary needs the macmappo-worker of its own build beside it (a build older than the
# LibTorch-free worker needs none).
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=3
out=docs/data/train_ab.json
before=""
after=""
while [ $# -gt 0 ]; do
  case "$1" in
    --before) before="$2"; shift 2 ;;
    --after) after="$2"; shift 2 ;;
    --runs) runs="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    *) echo "train_ab: unknown argument '$1' (allowed: --before FILE, --after FILE, --runs N, --out FILE)" >&2; exit 2 ;;
  esac
done
[ -x "$before" ] && [ -x "$after" ] || { echo "train_ab: --before and --after must name executables" >&2; exit 2; }
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
lines="$tmp/runs.jsonl"
for mode in macro primitive; do
  steps=2000000
  [ "$mode" = primitive ] && steps=640000
  for r in $(seq 1 "$runs"); do
    for which in before after; do
      bin="$before"; [ "$which" = after ] && bin="$after"
      dir="$tmp/${mode}_${which}_$r"
      echo "train_ab: $which run $r: $mode" >&2
      "$bin" train --workers 2 --config "configs/simple_spread_$mode.conf" --run-dir "$dir" env_steps="$steps" \
        eval_every_episodes=0 > "$dir.log" 2>&1
      python3 scripts/repro/summarize.py train-rate "$dir/metrics.csv" binary="$which" mode="$mode" path="$bin" >> "$lines"
      rm -rf "$dir"
    done
  done
done
python3 scripts/repro/summarize.py train-ab "$lines" "$out" "$before" "$after" "$runs"
