#!/usr/bin/env bash
# Soak run: `macmappo train` (learner + SOAK_WORKERS=4 local workers) for SOAK_SECONDS=600 on
# the default task, SIGKILLing one worker process every SOAK_KILL_EVERY=60 s. Samples the
# learner's RSS every 10 s and prints the samples, the restarts, the updates done and the
# end-of-run accounting. Fails when training hangs (no progress line for 60 s), when the run
# does not end cleanly, when RSS after the first third grows by more than SOAK_RSS_SLACK=10%,
# or when the accounting does not reconcile. Needs a built tree (scripts/build.sh).
#
#   bash scripts/soak.sh --hosts   (root) the multi-host soak instead: three network namespaces as
#     worker hosts, each with a host launcher, whose links go down and come back and whose
#     processes are killed and started again on a schedule, for SOAK_SECONDS (default 180);
#     FleetMultiHostTest in tests/runtime/fleet_runtime_test.cc, which the test suite runs for 40 s.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" = "--hosts" ]; then
  [ "$(id -u)" -eq 0 ] || { echo "soak: --hosts needs root (network namespaces)" >&2; exit 2; }
  MACMAPPO_FLEET_SOAK_S="${SOAK_SECONDS:-180}" exec build/bin/runtime_test --gtest_filter='FleetMultiHostTest.*'
elif [ $# -gt 0 ]; then
  echo "soak: unknown argument '$1' (allowed: --hosts, or nothing for the single-machine soak)" >&2
  exit 2
fi
secs="${SOAK_SECONDS:-600}"
workers="${SOAK_WORKERS:-4}"
kill_every="${SOAK_KILL_EVERY:-60}"
slack="${SOAK_RSS_SLACK:-10}"
bin=build/bin/macmappo
out="$(mktemp -d)"
run="$out/run"
"$bin" train --workers "$workers" --run-dir "$run" env_steps=0 updates=0 wall_clock_s="$secs" \
  > "$out/train.log" 2>&1 &
train=$!
trap 'kill -INT $train 2>/dev/null || true' EXIT
start=$(date +%s)
next_kill=$((start + kill_every))
next_sample=$start
last_progress=$start
last_lines=0
echo "soak: $workers workers, ${secs} s, a worker killed every ${kill_every} s; log $out/train.log"
printf '%8s %10s %9s\n' "t[s]" "rss[MB]" "updates"
rss=()
while kill -0 "$train" 2>/dev/null; do
  now=$(date +%s)
  if [ "$now" -ge "$next_kill" ]; then
    victim=$(pgrep -o -P "$train" macmappo || true)
    if [ -n "$victim" ]; then kill -KILL "$victim" && echo "soak: t=$((now - start)) s: killed worker pid $victim"; fi
    next_kill=$((next_kill + kill_every))
  fi
  lines=$(grep -c "^\[.*\] \[info\] update " "$out/train.log" || true)
  if [ "$lines" -gt "$last_lines" ]; then last_lines=$lines; last_progress=$now; fi
  if [ $((now - last_progress)) -gt 60 ]; then echo "soak: FAILED: no update for 60 s (hang?)" >&2; exit 1; fi
  if [ "$now" -ge "$next_sample" ]; then
    next_sample=$((next_sample + 10))
    r=$(awk '/VmRSS/ {print int($2 / 1024)}' "/proc/$train/status" 2>/dev/null || echo 0)
    rss+=("$r")
    printf '%8d %10d %9d\n' "$((now - start))" "$r" "$lines"
  fi
  sleep 1  # the sampling period of this monitor, not a synchronization
done
trap - EXIT
wait "$train" || { echo "soak: FAILED: train exited non-zero" >&2; tail -20 "$out/train.log" >&2; exit 1; }
restarts=$(grep -c "restarting" "$out/train.log" || true)
n=${#rss[@]}
third=$((n / 3))
base=${rss[$third]}
max=$base
for ((i = third; i < n; i++)); do [ "${rss[$i]}" -gt "$max" ] && max=${rss[$i]}; done
echo "soak: $last_lines updates, $restarts worker restarts; learner RSS after warm-up ${base} MB -> max ${max} MB"
grep "accounting:" "$out/train.log" | sed 's/.*accounting:/soak: accounting:/'
python3 - "$run/accounting.json" <<'PY'
import json, sys
t = json.load(open(sys.argv[1]))["total"]
parts = ["used", "dropped_stale", "dropped_invalid", "dropped_incomplete", "dropped_buffer", "unused_at_stop", "pending_unused"]
ok = t["created"] == sum(t[k] for k in parts)
print("soak: created %d = %s -> %s" % (t["created"], " + ".join("%s %d" % (k, t[k]) for k in parts), "reconciles" if ok else "DOES NOT reconcile"))
sys.exit(0 if ok else 1)
PY
if [ $((max * 100)) -gt $((base * (100 + slack))) ]; then
  echo "soak: FAILED: learner RSS grew by more than ${slack}% after warm-up" >&2
  exit 1
fi
echo "soak: passed"
