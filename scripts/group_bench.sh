#!/usr/bin/env bash
# Learner-group scaling (issue 20 item 6): `macmappo bench pipeline --learners W` of the shipped
# spread macro config for each W, every rank with its own --workers worker processes, the Ws
# alternated run by run; writes every run and the medians to docs/data/group_scaling.json.
# Run it alone on the machine. On 2 cores, W=2 shares the cores W=1 had: it cannot show
# scaling, only the overhead (see docs/distributed.md).
#   bash scripts/group_bench.sh [--learners "1 2"] [--workers K] [--runs N] [--seconds S] [--bin B] [--out FILE]
set -euo pipefail
cd "$(dirname "$0")/.."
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
python3 - "$lines" "$out" "$learners" "$workers" "$runs" "$seconds" "$config" "$(nproc)" <<'PY'
import json, statistics, sys
lines, out, learners, workers, runs, seconds, config, cores = sys.argv[1:]
rows = [json.loads(l) for l in open(lines) if l.strip()]
summary = {}
for w in learners.split():
    rs = [r for r in rows if r["learners"] == int(w)]
    med = lambda k: statistics.median(r[k] for r in rs)
    summary[w] = {k: med(k) for k in ("learning_on_trained_env_steps_per_second", "allreduce_share_of_update",
                                      "allreduce_thread_s_per_update", "update_s", "learner_update_share_of_wall")}
    summary[w]["runs"] = [r["learning_on_trained_env_steps_per_second"] for r in rs]
base = summary[learners.split()[0]]["learning_on_trained_env_steps_per_second"]
for w in summary:
    summary[w]["speedup_vs_first"] = summary[w]["learning_on_trained_env_steps_per_second"] / base
first = rows[0]
json.dump({"command": f"bash scripts/group_bench.sh --learners \"{learners}\" --workers {workers} --runs {runs} --seconds {seconds}",
           "config": config, "cores": int(cores), "workers_per_learner": int(workers),
           "allreduce_bytes_per_update": first["allreduce_bytes_per_update"],
           "allreduces_per_update": first["allreduces_per_update"], "parameters": first["parameters"],
           "networks": first["networks"], "buckets_per_step": first["buckets_per_step"], "summary": summary,
           "runs": rows}, open(out, "w"), indent=1)
print(json.dumps(summary, indent=1))
PY
