#!/usr/bin/env bash
# Makes the README's two pictures, and the summary file behind their caption, from the shipped
# simple_spread configs:
#   docs/img/spread_macro_vs_primitive.png  mean and band over 3 seeds of the deterministic
#                                           evaluation (100 episodes every 1,000 training episodes)
#   docs/img/spread_macro_frame.png         step 12 of an episode of macro seed 1's final policy
#   docs/data/readme_figure.json            every run: config hash, seed, binary, final 100-episode
#                                           eval JSON, eval curve (scripts/results_report.py)
#   bash scripts/readme_figures.sh [--runs DIR] [--seeds N] [--workers W]
# Runs that the same binary already finished in DIR (default runs/readme) are reused.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=runs/readme
seeds=3
workers="$(nproc)"
while [ $# -gt 0 ]; do
  case "$1" in
    --runs) runs="$2"; shift 2 ;;
    --seeds) seeds="$2"; shift 2 ;;
    --workers) workers="$2"; shift 2 ;;
    *) echo "readme_figures: unknown argument '$1' (allowed: --runs DIR, --seeds N, --workers W)" >&2; exit 2 ;;
  esac
done
bin="${MACMAPPO_BIN:-build/bin/macmappo}"
[ -x "$bin" ] || bash scripts/build.sh
bin_sha="$(sha256sum "$bin" | cut -d' ' -f1)"
for mode in macro primitive; do
  for ((s = 1; s <= seeds; s++)); do
    dir="$runs/spread_$mode/seed_$s"
    if [ -f "$dir/eval.json" ] && [ "$(cat "$dir/binary.sha256" 2>/dev/null)" = "$bin_sha" ]; then continue; fi
    rm -rf "$dir"
    mkdir -p "$(dirname "$dir")"
    echo "readme_figures: spread $mode seed $s -> $dir"
    "$bin" train --workers "$workers" --config "configs/simple_spread_$mode.conf" --run-dir "$dir" seed="$s" \
      base_seed=$((s * 100000)) eval_every_episodes=1000 eval_episodes=100 > "$dir.log" 2>&1
    "$bin" eval --checkpoint "$dir" --episodes 100 --json 2> /dev/null | grep '^{' > "$dir/eval.json"
    echo "$bin_sha" > "$dir/binary.sha256"
  done
done
"$bin" plot "$runs"/spread_macro/seed_* "$runs"/spread_primitive/seed_* --metric eval_team_return --x env_steps \
  --title "simple_spread N=3: macro vs primitive (shipped configs, 3 seeds)" --out docs/img/spread_macro_vs_primitive.png
"$bin" render --checkpoint "$runs/spread_macro/seed_1" --frame 12 --out docs/img/spread_macro_frame.png
tmp="$(mktemp -d)"
python3 scripts/results_report.py "$runs" "$tmp/report.md" "$tmp" docs/data/readme_figure.json
sed -n '/^| experiment/,/^$/p' "$tmp/report.md"
rm -rf "$tmp"
