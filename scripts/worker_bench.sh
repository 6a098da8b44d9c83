#!/usr/bin/env bash
# Workers with and without LibTorch, side by side (issue 24 item 5): `bench pipeline` with two
# binaries alternated, N runs each per config, and the workers' peak RSS: VmHWM of every child
# process of the bench, read from /proc every 0.2 s while it runs (the same measure for both
# builds; getrusage's ru_maxrss would also count a child's forked copy of its parent before exec).
# Writes docs/data/worker_bench.json with every run and the medians and ratios. Run it alone on
# the machine.
#   bash scripts/worker_bench.sh --before OLD_MACMAPPO --after NEW_MACMAPPO [--runs N] [--seconds S] [--out FILE]
# NEW_MACMAPPO needs its macmappo-worker beside it (copy both into one directory).
set -euo pipefail
cd "$(dirname "$0")/.."
runs=3
seconds=10
out=docs/data/worker_bench.json
before=""
after=""
while [ $# -gt 0 ]; do
  case "$1" in
    --before) before="$2"; shift 2 ;;
    --after) after="$2"; shift 2 ;;
    --runs) runs="$2"; shift 2 ;;
    --seconds) seconds="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    *) echo "worker_bench: unknown argument '$1' (allowed: --before FILE, --after FILE, --runs N, --seconds S, --out FILE)" >&2; exit 2 ;;
  esac
done
[ -x "$before" ] && [ -x "$after" ] || { echo "worker_bench: --before and --after must name executables" >&2; exit 2; }
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
lines="$tmp/runs.jsonl"
for cfg in configs/simple_spread_macro.conf configs/simple_spread_primitive.conf; do
  for r in $(seq 1 "$runs"); do
    for which in before after; do
      bin="$before"; [ "$which" = after ] && bin="$after"
      echo "worker_bench: $which run $r: $cfg" >&2
      "$bin" bench pipeline --workers 2 --seconds "$seconds" --runs 1 --json --config "$cfg" \
        > "$tmp/out.json" 2> "$tmp/err.log" &
      pid=$!
      : > "$tmp/hwm"
      while kill -0 "$pid" 2> /dev/null; do
        for c in $(pgrep -P "$pid" || true); do
          awk '/^VmHWM:/ {print $2}' "/proc/$c/status" 2> /dev/null >> "$tmp/hwm" || true
        done
        sleep 0.2  # sampling period of the RSS probe
      done
      wait "$pid"
      python3 - "$which" "$cfg" "$bin" "$tmp/out.json" "$tmp/hwm" >> "$lines" <<'PY'
import json, sys
which, cfg, binary, out, hwm = sys.argv[1:]
res = json.loads([l for l in open(out) if l.startswith("{")][-1])
kib = [int(x) for x in open(hwm).read().split()]
print(json.dumps({"binary": which, "path": binary, "config": cfg, "result": res,
                  "worker_peak_rss_mb": max(kib) / 1024.0 if kib else 0.0}))
PY
    done
  done
done
python3 - "$lines" "$out" "$before" "$after" "$runs" "$seconds" <<'PY'
import json, statistics, sys
lines, out, before, after, runs, seconds = sys.argv[1:]
rows = [json.loads(l) for l in open(lines)]
summary = {}
for cfg in sorted({r["config"] for r in rows}):
    s = {}
    for which in ("before", "after"):
        rs = [r for r in rows if r["config"] == cfg and r["binary"] == which]
        s[which] = {
            "learning_off_env_steps_per_second": statistics.median(r["result"]["learning_off_env_steps_per_second"] for r in rs),
            "learning_on_env_steps_per_second": statistics.median(r["result"]["learning_on_env_steps_per_second"] for r in rs),
            "baseline_env_steps_per_second": statistics.median(r["result"]["baseline_env_steps_per_second"] for r in rs),
            "worker_peak_rss_mb_max": max(r["worker_peak_rss_mb"] for r in rs),
        }
    s["ratio_after_over_before"] = {k: s["after"][k] / s["before"][k] for k in s["after"] if s["before"][k]}
    summary[cfg] = s
json.dump({"command": f"bash scripts/worker_bench.sh --before {before} --after {after} --runs {runs} --seconds {seconds}",
           "note": "bench pipeline --workers 2 --runs 1 per run, binaries alternated; medians over runs",
           "summary": summary, "runs": rows}, open(out, "w"), indent=1)
print(json.dumps(summary, indent=1))
PY
