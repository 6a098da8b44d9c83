#!/usr/bin/env bash
# Runs the benchmarks behind docs/benchmarks.md and writes docs/data/benchmarks.json: every
# command with its JSON result (bench env, bench macro, bench pipeline) or, for training
# throughput, the env steps/s of each run between its 10th and last update (metrics.csv).
# Run it alone on the machine: throughput is only comparable within one run of this script.
#   bash scripts/repro/benchmarks.sh [--train-runs N] [--out FILE]
set -euo pipefail
cd "$(dirname "$0")/../.."
train_runs=3
out=docs/data/benchmarks.json
while [ $# -gt 0 ]; do
  case "$1" in
    --train-runs) train_runs="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    *) echo "benchmarks: unknown argument '$1' (allowed: --train-runs N, --out FILE)" >&2; exit 2 ;;
  esac
done
bin="${MACMAPPO_BIN:-build/bin/macmappo}"
[ -x "$bin" ] || bash scripts/build.sh
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
results="$tmp/results.jsonl"

# one JSON line per benchmark: {"command": ..., "result": ...}
record() {
  local cmd="$1" json="$2"
  python3 scripts/repro/summarize.py record "$cmd" "$json" >> "$results"
}
run_bench() {
  local args="$1"
  echo "benchmarks: macmappo $args" >&2
  # shellcheck disable=SC2086
  record "macmappo $args" "$("$bin" $args 2> /dev/null | grep '^{' | tail -1)"
}

for s in simple_spread simple_tag simple_world_comm; do run_bench "bench env --scenario $s --json"; done
for c in axis_alternating greedy_discrete pd_continuous; do run_bench "bench macro --scenario simple_spread --controller $c --json"; done
run_bench "bench macro --scenario simple_world_comm --controller pd_continuous --json"
run_bench "bench pipeline --workers 2 --seconds 5 --runs 3 --json --config configs/simple_spread_macro.conf"
run_bench "bench pipeline --workers 2 --seconds 5 --runs 3 --json --config configs/simple_spread_primitive.conf"

# training throughput of the shipped spread configs, evaluations off, each run alone
for mode in macro primitive; do
  steps=2000000
  [ "$mode" = primitive ] && steps=640000
  for ((r = 1; r <= train_runs; r++)); do
    dir="$tmp/train_${mode}_$r"
    cmd="train --workers 2 --config configs/simple_spread_$mode.conf env_steps=$steps eval_every_episodes=0"
    echo "benchmarks: macmappo $cmd (run $r)" >&2
    # shellcheck disable=SC2086
    "$bin" train --run-dir "$dir" ${cmd#train } > "$dir.log" 2>&1
    rate="$(python3 scripts/repro/summarize.py train-rate "$dir/metrics.csv")"
    record "macmappo $cmd (run $r; rate between update 10 and the last)" "$rate"
  done
done

mkdir -p "$(dirname "$out")"
python3 scripts/repro/summarize.py benchmarks "$results" "$out" "$(sha256sum "$bin" | cut -d' ' -f1)" "$(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
