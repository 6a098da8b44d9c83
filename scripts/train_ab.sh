#!/usr/bin/env bash
# Learning-on training throughput of two builds side by side (issue 24 item 4's measurement):
# `macmappo train --workers 2` of the shipped spread configs with evaluations off, the two
# binaries alternated, N runs each; each run's env steps/s between its 10th and last update
# (metrics.csv). Writes every run, the medians and the ratio to docs/data/train_ab.json. Run it
# alone on the machine.
#   bash scripts/train_ab.sh --before OLD/macmappo --after NEW/macmappo [--runs N] [--out FILE]
# Each binary needs the macmappo-worker of its own build beside it (a build older than the
# LibTorch-free worker needs none).
set -euo pipefail
cd "$(dirname "$0")/.."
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
      python3 - "$dir/metrics.csv" "$which" "$mode" "$bin" >> "$lines" <<'PY'
import csv, json, sys
rows = list(csv.DictReader(open(sys.argv[1])))
a, b = rows[9], rows[-1]
rate = (float(b["env_steps"]) - float(a["env_steps"])) / (float(b["wall_s"]) - float(a["wall_s"]))
print(json.dumps({"binary": sys.argv[2], "mode": sys.argv[3], "path": sys.argv[4], "env_steps_per_second": rate,
                  "median_update_s": sorted(float(r["update_s"]) for r in rows)[len(rows) // 2]}))
PY
      rm -rf "$dir"
    done
  done
done
python3 - "$lines" "$out" "$before" "$after" "$runs" <<'PY'
import json, statistics, sys
lines, out, before, after, runs = sys.argv[1:]
rows = [json.loads(l) for l in open(lines)]
summary = {}
for mode in ("macro", "primitive"):
    med = {w: statistics.median(r["env_steps_per_second"] for r in rows if r["mode"] == mode and r["binary"] == w)
           for w in ("before", "after")}
    upd = {w: statistics.median(r["median_update_s"] for r in rows if r["mode"] == mode and r["binary"] == w)
           for w in ("before", "after")}
    summary[mode] = {"env_steps_per_second": med, "median_update_s": upd, "ratio_after_over_before": med["after"] / med["before"]}
json.dump({"command": f"bash scripts/train_ab.sh --before {before} --after {after} --runs {runs}",
           "note": "macmappo train --workers 2 --config configs/simple_spread_MODE.conf env_steps=E eval_every_episodes=0 "
                   "(E = 2,000,000 macro, 640,000 primitive); rate between the 10th and the last update; medians",
           "summary": summary, "runs": rows}, open(out, "w"), indent=1)
print(json.dumps(summary, indent=1))
PY
