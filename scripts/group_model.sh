#!/usr/bin/env bash
# The learner group's scaling model (docs/distributed.md), from figures measured here: one PPO
# update of the spread macro config at shrinking per-rank batches (`bench update`), the group's
# all-reduce at the sizes it sends (`bench allreduce`, loopback), the bytes and all-reduces per
# update and the measured W=1/W=2 rates (docs/data/group_scaling.json, scripts/group_bench.sh).
# Projects the group's env steps/s for W = 1..64 machines on an assumed network (ring
# all-reduce: 2(W-1) message costs (Gloo's, measured on loopback, + the network's latency) +
# 2(W-1)/W x bytes / bandwidth per all-reduce), for a fixed group
# batch (strong scaling) and a fixed batch per rank (weak scaling). Writes docs/data/group_model.json.
#   bash scripts/group_model.sh [--latency-us 30] [--gbit 10] [--bin B] [--out FILE]
set -euo pipefail
cd "$(dirname "$0")/.."
latency_us=30
gbit=10
bin=build/bin/macmappo
out=docs/data/group_model.json
config=configs/simple_spread_macro.conf
while [ $# -gt 0 ]; do
  case "$1" in
    --latency-us) latency_us="$2"; shift 2 ;;
    --gbit) gbit="$2"; shift 2 ;;
    --bin) bin="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    *) echo "group_model: unknown argument '$1' (allowed: --latency-us US, --gbit G, --bin B, --out FILE)" >&2; exit 2 ;;
  esac
done
[ -x "$bin" ] || { echo "group_model: $bin is not an executable" >&2; exit 2; }
[ -f docs/data/group_scaling.json ] || { echo "group_model: run scripts/group_bench.sh first" >&2; exit 2; }
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
for b in 1600 800 400 200 100 50; do
  echo "group_model: bench update, batch_size=$b" >&2
  "$bin" bench update --config "$config" --updates 15 --no-profile --json batch_size="$b" batch_size_end=0 \
    2> /dev/null | tail -1 > "$tmp/update_$b.json"
done
echo "group_model: bench allreduce" >&2
"$bin" bench allreduce --learners 2 --floats 1 1024 7682 15364 30000 --iters 300 --json 2> /dev/null | tail -1 > "$tmp/allreduce.json"
python3 - "$tmp" "$out" "$latency_us" "$gbit" "$config" <<'PY'
import glob, json, os, sys
tmp, out, latency_us, gbit, config = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), sys.argv[5]
upd = {}
for f in glob.glob(os.path.join(tmp, "update_*.json")):
    j = json.load(open(f))
    upd[int(os.path.basename(f)[7:-5])] = j["update_s"]
ar = json.load(open(os.path.join(tmp, "allreduce.json")))
scal = json.load(open("docs/data/group_scaling.json"))
nets = scal["networks"]
per_update = scal["allreduces_per_update"]
bytes_update = scal["allreduce_bytes_per_update"]
grad_allreduces = per_update - 1  # one agreed-statistics all-reduce besides the gradients
msg_bytes = bytes_update / grad_allreduces
# one bucket all-reduce per update thread per minibatch step (the thread's networks together);
# the threads' buckets go side by side, each thread's one after another
buckets = scal.get("buckets_per_step", 1)
sequential = grad_allreduces / buckets + 1
# T_c(b): the update's compute at b env steps per rank, interpolated between the measured batches
xs = sorted(upd)
def t_compute(b):
    if b <= xs[0]:
        return upd[xs[0]]
    for lo, hi in zip(xs, xs[1:]):
        if b <= hi:
            return upd[lo] + (upd[hi] - upd[lo]) * (b - lo) / (hi - lo)
    return upd[xs[-1]] * b / xs[-1]
# per message: Gloo's own cost, measured (a 4-byte all-reduce of 2 ranks over loopback is 2
# ring messages), plus the assumed network's latency
small = min(ar["sizes"], key=lambda x: x["bytes"])["median_s"]
alpha_software = small / 2
alpha = alpha_software + latency_us * 1e-6
beta = gbit * 1e9 / 8
def t_allreduce(w):
    return 0.0 if w == 1 else 2 * (w - 1) * alpha + 2 * (w - 1) / w * msg_bytes / beta
batch = 1600
rows = []
for w in [1, 2, 4, 8, 16, 32, 64]:
    ar_s = sequential * t_allreduce(w)
    strong = t_compute(batch / w) + ar_s
    weak = t_compute(batch) + ar_s
    rows.append({"W": w, "allreduce_s_per_update": ar_s,
                 "strong": {"batch_per_rank": batch / w, "compute_s": t_compute(batch / w), "update_s": strong,
                            "env_steps_per_second": batch / strong},
                 "weak": {"batch": batch * w, "compute_s": t_compute(batch), "update_s": weak,
                          "env_steps_per_second": batch * w / weak}})
json.dump({"command": f"bash scripts/group_model.sh --latency-us {latency_us:g} --gbit {gbit:g}", "config": config,
           "assumed_network": {"latency_us_per_message": latency_us, "gbit_per_s": gbit, "all_reduce": "ring"},
           "alpha_s_per_message": alpha, "alpha_software_s_measured": alpha_software,
           "measured": {"update_s_by_batch_env_steps": {str(k): upd[k] for k in xs},
                        "allreduce_loopback_2_ranks": ar["sizes"],
                        "networks": nets, "allreduces_per_update": per_update,
                        "allreduce_bytes_per_update": bytes_update, "bytes_per_allreduce": msg_bytes,
                        "sequential_allreduces_per_update": sequential,
                        "group_scaling_summary": scal["summary"]},
           "projection": rows}, open(out, "w"), indent=1)
for r in rows:
    print(f"W={r['W']:3d}: all-reduce {1e3*r['allreduce_s_per_update']:7.2f} ms/update; strong {r['strong']['env_steps_per_second']:9.0f} env steps/s; weak {r['weak']['env_steps_per_second']:9.0f}")
PY
