#!/usr/bin/env python3
"""The reproduction scripts' one Python helper: turns what the benchmarks and experiments print
into the committed summaries (docs/data/*.json). Each subcommand is one step of a script in
scripts/repro/; its arguments are positional, as that script passes them.

  summarize.py record COMMAND JSON             one {"command", "result"} line (JSON: a bench's --json output)
  summarize.py train-rate METRICS_CSV [K=V ..] a training run's env steps/s between its 10th and last
                                               update, its median update time (and K=V fields), as a line
  summarize.py anchors OUT                     docs/data/anchors.json from "name|scenario|extra|keys|random|scripted"
                                               lines on stdin (the two rollouts' "mean over" lines)
  summarize.py benchmarks LINES OUT SHA COMMIT docs/data/benchmarks.json from the recorded lines
  summarize.py roofline LINES OUT COMMIT       docs/data/update_roofline.json from the recorded lines
  summarize.py train-ab LINES OUT BEFORE AFTER RUNS
                                               docs/data/train_ab.json: every run, medians and the ratio
  summarize.py group-bench LINES OUT LEARNERS WORKERS RUNS SECONDS CONFIG CORES
                                               docs/data/group_scaling.json: every run and the medians
  summarize.py group-model DIR OUT LATENCY_US GBIT CONFIG
                                               docs/data/group_model.json: the scaling projection
"""
import csv
import datetime
import glob
import json
import os
import re
import statistics
import subprocess
import sys


def write_json(doc, path):
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


def lines_of(path):
    return [json.loads(l) for l in open(path) if l.strip()]


def record(command, result):
    print(json.dumps({"command": command, "result": json.loads(result)}))


def train_rate(metrics_csv, *extra):
    # the rate between the 10th and the last update: the first updates include start-up
    rows = list(csv.DictReader(open(metrics_csv)))
    if len(rows) < 11:
        sys.exit("summarize: %s has %d updates; the rate needs at least 11" % (metrics_csv, len(rows)))
    a, b = rows[9], rows[-1]
    rate = (float(b["env_steps"]) - float(a["env_steps"])) / (float(b["wall_s"]) - float(a["wall_s"]))
    out = dict(kv.split("=", 1) for kv in extra)
    out.update({"env_steps_per_second": rate, "updates": len(rows),
                "median_update_s": sorted(float(r["update_s"]) for r in rows)[len(rows) // 2]})
    print(json.dumps(out))


MEAN_LINE = re.compile(r"mean over (\d+) episodes: return (\S+) \(mean over agents\), team return (\S+), "
                       r"collisions (\S+), macro-actions (\S+)")


def anchors(out):
    def parse(line):
        m = MEAN_LINE.match(line)
        if not m:
            sys.exit("anchors: no mean line in: " + line)
        return {"episodes": int(m.group(1)), "return": float(m.group(2)), "team_return": float(m.group(3)),
                "collisions": float(m.group(4)), "macro_actions": float(m.group(5))}
    tasks = {}
    for row in sys.stdin.read().splitlines():
        name, scenario, extra, keys, random, scripted = row.split("|")
        r, s = parse(random), parse(scripted)
        metric = "team_return" if scenario == "simple_spread" else "return"
        tasks[name] = {"scenario": scenario, "overrides": extra.strip(), "metric": metric,
                       "random": r[metric], "scripted": s[metric], "random_policy": r, "scripted_policy": s,
                       "scripted_macro_keys": keys.strip(),
                       "random_command": "macmappo rollout --scenario %s --mode primitive --policy random --episodes %d "
                                         "--seed 12345 %s" % (scenario, r["episodes"], extra),
                       "scripted_command": "macmappo rollout --scenario %s --mode macro --policy scripted --episodes %d "
                                           "--seed 12345 %s %s" % (scenario, s["episodes"], keys.strip(), extra)}
    write_json(tasks, out)
    for n, t in tasks.items():
        print("%-18s random %9.3f  scripted %9.3f  (%s)" % (n, t["random"], t["scripted"], t["metric"]))


def benchmarks(lines, out, sha, commit):
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
    flags = next((l.split(":", 1)[1].split() for l in open("/proc/cpuinfo") if l.startswith("flags")), [])
    write_json({"date": datetime.date.today().isoformat(), "commit": commit, "binary_sha256": sha, "cpu": cpu,
                "cores": subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip(), "avx512f": "avx512f" in flags, "benchmarks": lines_of(lines)}, out)
    print("benchmarks: wrote", out)


def roofline(lines, out, commit):
    rows = lines_of(lines)
    write_json({"script": "bash scripts/repro/roofline.sh", "commit": commit, "runs": rows}, out)
    for r in rows:
        x = r["result"]
        print(f'{x["scenario"]} {x["mode"]}: {x["update_s"]:.3f} s/update, {x["achieved_gflops"]:.1f} GFLOP/s, '
              f'mm {x["gemm_same_shapes_gflops"]:.1f}, peak {x["fma_peak"]["gflops"]:.0f}, '
              + " ".join(f'{k} {v["share"]:.0%}' for k, v in x.get("op_kinds", {}).get("by_kind", {}).items()))


def train_ab(lines, out, before, after, runs):
    rows = lines_of(lines)
    summary = {}
    for mode in ("macro", "primitive"):
        med = {w: statistics.median(r["env_steps_per_second"] for r in rows if r["mode"] == mode and r["binary"] == w)
               for w in ("before", "after")}
        upd = {w: statistics.median(r["median_update_s"] for r in rows if r["mode"] == mode and r["binary"] == w)
               for w in ("before", "after")}
        summary[mode] = {"env_steps_per_second": med, "median_update_s": upd,
                         "ratio_after_over_before": med["after"] / med["before"]}
    write_json({"command": f"bash scripts/repro/train_ab.sh --before {before} --after {after} --runs {runs}",
                "note": "macmappo train --workers 2 --config configs/simple_spread_MODE.conf env_steps=E "
                        "eval_every_episodes=0 (E = 2,000,000 macro, 640,000 primitive); rate between the 10th and "
                        "the last update; medians",
                "summary": summary, "runs": rows}, out)
    print(json.dumps(summary, indent=1))


def group_bench(lines, out, learners, workers, runs, seconds, config, cores):
    rows = lines_of(lines)
    summary = {}
    for w in learners.split():
        rs = [r for r in rows if r["learners"] == int(w)]
        summary[w] = {k: statistics.median(r[k] for r in rs)
                      for k in ("learning_on_trained_env_steps_per_second", "allreduce_share_of_update",
                                "allreduce_thread_s_per_update", "update_s", "learner_update_share_of_wall")}
        summary[w]["runs"] = [r["learning_on_trained_env_steps_per_second"] for r in rs]
    base = summary[learners.split()[0]]["learning_on_trained_env_steps_per_second"]
    for w in summary:
        summary[w]["speedup_vs_first"] = summary[w]["learning_on_trained_env_steps_per_second"] / base
    first = rows[0]
    write_json({"command": f"bash scripts/repro/group_bench.sh --learners \"{learners}\" --workers {workers} "
                           f"--runs {runs} --seconds {seconds}",
                "config": config, "cores": int(cores), "workers_per_learner": int(workers),
                "allreduce_bytes_per_update": first["allreduce_bytes_per_update"],
                "allreduces_per_update": first["allreduces_per_update"], "parameters": first["parameters"],
                "networks": first["networks"], "buckets_per_step": first["buckets_per_step"], "summary": summary,
                "runs": rows}, out)
    print(json.dumps(summary, indent=1))


def group_model(tmp, out, latency_us, gbit, config):
    latency_us, gbit = float(latency_us), float(gbit)
    upd = {}
    for f in glob.glob(os.path.join(tmp, "update_*.json")):
        upd[int(os.path.basename(f)[7:-5])] = json.load(open(f))["update_s"]
    ar = json.load(open(os.path.join(tmp, "allreduce.json")))
    scal = json.load(open("docs/data/group_scaling.json"))
    per_update = scal["allreduces_per_update"]
    bytes_update = scal["allreduce_bytes_per_update"]
    grad_allreduces = per_update - 1  # one agreed-statistics all-reduce besides the gradients
    msg_bytes = bytes_update / grad_allreduces
    # one bucket all-reduce per update thread per minibatch step (the thread's networks together);
    # the threads' buckets go side by side, each thread's one after another
    sequential = grad_allreduces / scal.get("buckets_per_step", 1) + 1
    # T_c(b): the update's compute at b env steps per rank, interpolated between the measured batches
    xs = sorted(upd)

    def t_compute(b):
        if b <= xs[0]:
            return upd[xs[0]]
        for lo, hi in zip(xs, xs[1:]):
            if b <= hi:
                return upd[lo] + (upd[hi] - upd[lo]) * (b - lo) / (hi - lo)
        return upd[xs[-1]] * b / xs[-1]
    # per message: Gloo's own cost, measured (a 4-byte all-reduce of 2 ranks over loopback is 2 ring
    # messages), plus the assumed network's latency; ring all-reduce
    alpha_software = min(ar["sizes"], key=lambda x: x["bytes"])["median_s"] / 2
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
    write_json({"command": f"bash scripts/repro/group_model.sh --latency-us {latency_us:g} --gbit {gbit:g}",
                "config": config,
                "assumed_network": {"latency_us_per_message": latency_us, "gbit_per_s": gbit, "all_reduce": "ring"},
                "alpha_s_per_message": alpha, "alpha_software_s_measured": alpha_software,
                "measured": {"update_s_by_batch_env_steps": {str(k): upd[k] for k in xs},
                             "allreduce_loopback_2_ranks": ar["sizes"], "networks": scal["networks"],
                             "allreduces_per_update": per_update, "allreduce_bytes_per_update": bytes_update,
                             "bytes_per_allreduce": msg_bytes, "sequential_allreduces_per_update": sequential,
                             "group_scaling_summary": scal["summary"]},
                "projection": rows}, out)
    for r in rows:
        print(f"W={r['W']:3d}: all-reduce {1e3*r['allreduce_s_per_update']:7.2f} ms/update; "
              f"strong {r['strong']['env_steps_per_second']:9.0f} env steps/s; "
              f"weak {r['weak']['env_steps_per_second']:9.0f}")


COMMANDS = {"record": (record, 2), "train-rate": (train_rate, None), "anchors": (anchors, 1),
            "benchmarks": (benchmarks, 4), "roofline": (roofline, 3), "train-ab": (train_ab, 5),
            "group-bench": (group_bench, 8), "group-model": (group_model, 5)}

if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] not in COMMANDS:
        sys.exit("summarize: a subcommand (allowed: %s); see the docstring" % ", ".join(COMMANDS))
    fn, n = COMMANDS[sys.argv[1]]
    args = sys.argv[2:]
    if n is not None and len(args) != n:
        sys.exit("summarize %s: %d arguments, %d given (see the docstring)" % (sys.argv[1], n, len(args)))
    if n is None and not args:
        sys.exit("summarize %s: needs METRICS_CSV" % sys.argv[1])
    fn(*args)
