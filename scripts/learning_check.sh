#!/usr/bin/env bash
# Learning with a learner build against the committed 3-seed spread runs (issue 24 item 4's
# "learning is unchanged"): 3 seeds of each shipped spread config, 2M env steps each, each run's
# newest checkpoint evaluated on 100 episodes; writes every run and the means beside
# docs/data/eigen_worker_learning.json's runs (the build before the critic ensemble) to OUT.
#   bash scripts/learning_check.sh [--bin FILE] [--out FILE] [--seeds "1 2 3"]
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${MACMAPPO_BIN:-build/bin/macmappo}"
out=docs/data/ensemble_learning.json
seeds="1 2 3"
while [ $# -gt 0 ]; do
  case "$1" in
    --bin) bin="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --seeds) seeds="$2"; shift 2 ;;
    *) echo "learning_check: unknown argument '$1' (allowed: --bin FILE, --out FILE, --seeds LIST)" >&2; exit 2 ;;
  esac
done
[ -x "$bin" ] || { echo "learning_check: no executable at $bin (build first: bash scripts/build.sh)" >&2; exit 2; }
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
lines="$tmp/runs.jsonl"
for mode in macro primitive; do
  for s in $seeds; do
    dir="$tmp/${mode}_$s"
    echo "learning_check: $mode seed $s" >&2
    "$bin" train --workers 2 --config "configs/simple_spread_$mode.conf" --run-dir "$dir" seed="$s" \
      base_seed=$((s * 100000)) env_steps=2000000 > "$dir.log" 2>&1
    ev="$("$bin" eval --checkpoint "$dir" --episodes 100 --json 2> /dev/null | grep '^{' | tail -1)"
    python3 -c 'import json, sys; print(json.dumps({"mode": sys.argv[1], "seed": int(sys.argv[2]), "eval": json.loads(sys.argv[3])}))' \
      "$mode" "$s" "$ev" >> "$lines"
  done
done
python3 - "$lines" "$out" "$bin" "$(git rev-parse --short HEAD 2>/dev/null || echo nogit)" <<'PY'
import hashlib, json, statistics, sys
lines, out, binary, commit = sys.argv[1:]
rows = [json.loads(l) for l in open(lines)]
before = json.load(open("docs/data/eigen_worker_learning.json"))
summary = {}
for mode in ("macro", "primitive"):
    now = [r["eval"]["team_return_mean"] for r in rows if r["mode"] == mode]
    old = [r["eigen_workers"]["team_return_mean"] for r in before["runs"] if r["mode"] == mode]
    summary[mode] = {"mean_team_return": statistics.mean(now), "seed_std": statistics.stdev(now) if len(now) > 1 else 0.0,
                     "before_mean_team_return": statistics.mean(old),
                     "before_seed_std": statistics.stdev(old) if len(old) > 1 else 0.0}
    print(f'{mode}: {summary[mode]["mean_team_return"]:.2f} +- {summary[mode]["seed_std"]:.2f} '
          f'(before: {summary[mode]["before_mean_team_return"]:.2f} +- {summary[mode]["before_seed_std"]:.2f})')
json.dump({"what": "issue 24 item 4: learning with the critic ensemble and the fused ops, against "
                   "docs/data/eigen_worker_learning.json's eigen_workers runs (the same commands, the build before)",
           "command": "macmappo train --workers 2 --config configs/simple_spread_MODE.conf --run-dir RUN seed=S "
                      "base_seed=S*100000 env_steps=2000000; macmappo eval --checkpoint RUN --episodes 100 --json",
           "script": "bash scripts/learning_check.sh", "commit": commit,
           "binary_sha256": hashlib.sha256(open(binary, "rb").read()).hexdigest(),
           "summary": summary, "runs": rows}, open(out, "w"), indent=1)
PY
