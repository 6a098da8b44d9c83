#!/usr/bin/env bash
# Computes the anchors of every task, written to docs/data/anchors.json: a uniformly random
# primitive policy and the scripted policy (`macmappo rollout --policy scripted`: the true state,
# driven through macro-actions by the pd_continuous controller at its defaults: no avoidance, the
# task's settings and nothing tuned), each over EPISODES episodes (default
# 2,000) from seed 12345. A method's normalized score on a task is (R - random) / (scripted -
# random), R being the task's metric (simple_spread: the team return; else the mean return over
# agents).
#   bash scripts/repro/anchors.sh [--episodes N] [--out FILE]
set -euo pipefail
cd "$(dirname "$0")/../.."
episodes=2000
out=docs/data/anchors.json
while [ $# -gt 0 ]; do
  case "$1" in
    --episodes) episodes="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    *) echo "anchors: unknown argument '$1' (allowed: --episodes N, --out FILE)" >&2; exit 2 ;;
  esac
done
bin="${MACMAPPO_BIN:-build/bin/macmappo}"
[ -x "$bin" ] || bash scripts/build.sh
# task | scenario | scenario overrides
TASKS=(
  "simple|simple|"
  "spread|simple_spread|"
  "reference|simple_reference|"
  "speaker_listener|simple_speaker_listener|"
  "spread_100|simple_spread|max_cycles=100"
  "spread_n6_50|simple_spread|N=6 max_cycles=50"
  "reference_100|simple_reference|max_cycles=100"
)
mean_line() { grep '^mean over ' | tail -1; }
rows=()
for t in "${TASKS[@]}"; do
  IFS='|' read -r name scenario extra <<< "$t"
  keys="controller=pd_continuous"
  echo "anchors: $name" >&2
  # shellcheck disable=SC2086
  random="$("$bin" rollout --scenario "$scenario" --mode primitive --policy random --episodes "$episodes" --seed 12345 $extra 2> /dev/null | mean_line)"
  # shellcheck disable=SC2086
  scripted="$("$bin" rollout --scenario "$scenario" --mode macro --policy scripted --episodes "$episodes" --seed 12345 $keys $extra 2> /dev/null | mean_line)"
  rows+=("$name|$scenario|$extra|$keys|$random|$scripted")
done
mkdir -p "$(dirname "$out")"
printf '%s\n' "${rows[@]}" | python3 scripts/repro/summarize.py anchors "$out"
