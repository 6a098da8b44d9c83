#!/usr/bin/env bash
# Makes the README's two pictures from the shipped simple_spread configs' experiment runs
# (scripts/repro/experiments.sh spread_macro and spread_primitive: 3 seeds, 2M env steps, 100
# deterministic evaluation episodes every 1,000 training episodes; trained first where the
# current binary has not made them):
#   docs/img/spread_macro_vs_primitive.png  mean and band over the seeds of that evaluation
#   docs/img/spread_macro_frame.png         step 12 of an episode of macro seed 1's final policy
# The numbers behind the caption are those runs' entries in docs/data/results_runs.json.
#   bash scripts/repro/readme_figures.sh [--runs DIR] [--workers W]
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=runs/experiments
workers="$(nproc)"
while [ $# -gt 0 ]; do
  case "$1" in
    --runs) runs="$2"; shift 2 ;;
    --workers) workers="$2"; shift 2 ;;
    *) echo "readme_figures: unknown argument '$1' (allowed: --runs DIR, --workers W)" >&2; exit 2 ;;
  esac
done
bin="${MACMAPPO_BIN:-build/bin/macmappo}"
bash scripts/repro/experiments.sh --only spread_macro,spread_primitive --runs "$runs" --workers "$workers"
dirs=()
for d in "$runs"/spread_macro/seed_* "$runs"/spread_primitive/seed_*; do [ -d "$d" ] && dirs+=("$d"); done
"$bin" plot "${dirs[@]}" --metric eval_team_return --x env_steps \
  --title "simple_spread N=3: macro vs primitive, shipped configs, 3 seeds" --out docs/img/spread_macro_vs_primitive.png
"$bin" render --checkpoint "$runs/spread_macro/seed_1" --frame 12 --out docs/img/spread_macro_frame.png
