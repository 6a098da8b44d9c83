#!/usr/bin/env python3
"""Builds docs/results_long_horizon.md from the runs of `bash scripts/repro/experiments.sh --long-horizon`.

usage: long_horizon_report.py RUNS_DIR OUT_MD SUMMARY_JSON
Every number comes from the runs: eval.json (`macmappo eval --episodes 100`, deterministic),
metrics.csv (periodic deterministic evaluations with the env steps their weights were trained on
and the wall-clock seconds since the start, the realized macro-action durations), config.txt and
accounting.json. Scores are normalized with the project's anchors (docs/data/anchors.json):
(R - R_random) / (R_scripted - R_random). SUMMARY_JSON gets every run: experiment, seed, config
hash, binary, final eval JSON, the eval curve as (env steps, wall s, raw, normalized).
"""
import csv
import glob
import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from results_report import CONFIGS_AND_NOTES, CURVE_OF_METRIC as CURVE, config_hash, read_kv  # noqa: E402  (shared with docs/results.md)

ANCHORS = json.load(open(os.path.join(HERE, "..", "..", "docs", "data", "anchors.json")))
TASK_OF = {("simple_spread", "100", "3"): "spread_100", ("simple_spread", "50", "6"): "spread_n6_50",
           ("simple_reference", "100", None): "reference_100",
           ("simple_reference", "25", None): "reference", ("simple_speaker_listener", "25", None): "speaker_listener"}
LONG = ("spread_100", "spread_n6_50", "reference_100")
# the 25-step comm tasks: the primitive and shipped macro runs of docs/results.md
RESULTS_RUNS = os.path.join(HERE, "..", "..", "docs", "data", "results_runs.json")
SHORT = {"reference": ("reference_primitive", "reference_macro"),
         "speaker_listener": ("speaker_listener_primitive", "speaker_listener_macro")}
LEVELS = (0.7, 0.9)


def mean_std(xs):
    xs = [x for x in xs if x is not None and not math.isnan(x)]
    if not xs:
        return float("nan"), float("nan")
    m = sum(xs) / len(xs)
    return m, math.sqrt(sum((x - m) ** 2 for x in xs) / len(xs))


def one_run(d):
    kv = read_kv(os.path.join(d, "config.txt"))
    n = kv.get("N") if kv.get("scenario") == "simple_spread" else None
    task = TASK_OF.get((kv.get("scenario"), kv.get("max_cycles", "25"), n))
    if task is None:
        return None
    a = ANCHORS[task]
    norm = lambda v: (v - a["random"]) / (a["scripted"] - a["random"])
    ev = json.load(open(os.path.join(d, "eval.json")))
    acc = json.load(open(os.path.join(d, "accounting.json")))
    rows = list(csv.DictReader(open(os.path.join(d, "metrics.csv"))))
    curve, last = [], None
    for r in rows:
        v = r.get(CURVE[a["metric"]], "")
        if v in ("", "nan"):
            continue
        point = (int(float(r.get("eval_env_steps") or r["env_steps"])), float(v))
        if point != last:
            curve.append([point[0], round(float(r["wall_s"]), 2), point[1], round(norm(point[1]), 4)])
            last = point
    reach = {}
    for level in LEVELS:
        hit = next((c for c in curve if c[3] >= level), None)
        reach[level] = (hit[0], hit[1]) if hit else (None, None)
    durations = [float(r["macro_duration_mean"]) for r in rows[-10:] if r.get("macro_duration_mean") not in (None, "", "nan")]
    # the evaluation's realized duration: agent-steps per macro-action of the deterministic policy
    # (every agent of these scenarios decides macro-actions)
    agents = int(n) if n else 2
    eval_duration = ev["length_mean"] * agents / ev["macro_actions_mean"] if ev.get("macro_actions_mean") else float("nan")
    # 1,000 deterministic episodes (scripts/repro/eval1000.sh) where a claim is near its threshold
    p1000 = os.path.join(d, "eval1000.json")
    ev1000 = json.load(open(p1000)) if os.path.exists(p1000) else None
    created = acc.get("created", {}) if isinstance(acc.get("created"), dict) else {}
    last_row = rows[-1]
    return {
        "dir": d, "task": task, "kv": kv, "eval": ev, "acc": acc, "curve": curve, "reach": reach,
        "final": ev[a["metric"] + "_mean"], "score": norm(ev[a["metric"] + "_mean"]),
        "duration": sum(durations) / len(durations) if durations else float("nan"), "eval_duration": eval_duration,
        "eval1000": ev1000, "score1000": norm(ev1000[a["metric"] + "_mean"]) if ev1000 else None,
        "macro": ev.get("macro_actions_mean", float("nan")), "collisions": ev.get("collisions_mean", float("nan")),
        "rate": float(last_row["env_steps"]) / max(1e-9, float(last_row["wall_s"])), "wall": float(last_row["wall_s"]),
        "env_steps": acc.get("env_steps"), "trained": ev.get("env_steps_trained"),
    }


def fmt_reach(runs, level, k, unit):
    vals = [r["reach"][level][k] for r in runs]
    done = [v for v in vals if v is not None]
    if not done:
        return "not reached"
    m = sum(done) / len(done)
    s = ("%.2fM" % (m / 1e6)) if unit == "M" else ("%.0f s" % m)
    return s if len(done) == len(vals) else "%s (%d of %d seeds)" % (s, len(done), len(vals))


def mean_reach(runs, level, k):
    vals = [r["reach"][level][k] for r in runs]
    if any(v is None for v in vals):
        return None
    return sum(vals) / len(vals)


def main():
    runs_dir, out_md, summary_path = sys.argv[1:4]
    exps = {}
    summary = []
    for exp_dir in sorted(glob.glob(os.path.join(runs_dir, "*"))):
        name = os.path.basename(exp_dir)
        for d in sorted(glob.glob(os.path.join(exp_dir, "seed_*"))):
            if not os.path.exists(os.path.join(d, "eval.json")):
                continue
            r = one_run(d)
            if r is None:
                continue
            exps.setdefault(name, []).append(r)
            b = os.path.join(d, "binary.sha256")
            summary.append({"experiment": name, "task": r["task"], "seed": int(r["kv"].get("seed", "0")),
                            "config_hash": config_hash(r["kv"]),
                            "binary_sha256": open(b).read().strip() if os.path.exists(b) else None,
                            "env_steps": r["env_steps"], "wall_s": r["wall"], "macro_duration_mean": r["duration"],
                            "eval": r["eval"], "eval1000": r["eval1000"], "eval_curve_columns": ["env_steps_trained", "wall_s", "raw", "normalized"],
                            "eval_curve": r["curve"]})
    lines = [
        "# Long-horizon tasks: macro-actions of real length vs primitive MAPPO",
        "",
        "Generated by `bash scripts/repro/experiments.sh --long-horizon` (rewritten by it: do not edit by hand); every run "
        "is in `docs/data/long_horizon_runs.json` (config hash, seed, binary, final eval JSON, the eval curve). Each "
        "run: `macmappo train --workers $(nproc) --config CONFIG seed=S base_seed=S*100000 env_steps=BUDGET [variant "
        "keys]`, then `macmappo eval --checkpoint RUN --episodes 100 --json` (deterministic). Normalized = (R - "
        "R_random) / (R_scripted - R_random) with the task's anchors (docs/data/anchors.json: a uniformly random "
        "primitive policy and the scripted policy that reads the true state, 2,000 episodes each). Steps and seconds "
        "to a level: the first periodic deterministic evaluation (100 episodes every 500 training episodes, 1,000 for "
        "N=6) whose normalized score reaches it: the env steps its weights were trained on, and the run's wall-clock "
        "seconds when its result was logged (the runs had the machine alone, one at a time). Duration = the realized "
        "mean macro-action length in primitive steps (metrics.csv `macro_duration_mean`, mean of the last 10 "
        "updates); eval duration = the same for the deterministic evaluation episodes (agent-steps per macro-action: "
        "reaching a waypoint within reach_tolerance ends a macro-action early, which the deterministic policy does "
        "more often). Means over seeds (± std over seeds).",
        "",
        "Tuning budget: the table \"Tuning budget\" below counts the runs each mode got per task; CHANGELOG.md says what was tried.",
        "",
        "| experiment | task | mode | seeds | env steps | eval (mean ± std) | normalized (mean ± std) | duration | "
        "eval duration | macro-actions / ep | collisions / ep | env steps to 0.7 | s to 0.7 | s to 0.9 | train env steps/s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    order = sorted(exps, key=lambda n: (exps[n][0]["task"], exps[n][0]["kv"].get("mode"), len(n)))
    for name in order:
        rs = exps[name]
        m, sd = mean_std([r["final"] for r in rs])
        sm, ssd = mean_std([r["score"] for r in rs])
        lines.append("| %s | %s | %s | %d | %.2fM | %.2f ± %.2f | %.3f ± %.3f | %.2f | %.2f | %.1f | %.2f | %s | %s | %s | %.0f |" % (
            name, rs[0]["task"], rs[0]["kv"].get("mode"), len(rs), mean_std([r["env_steps"] for r in rs])[0] / 1e6,
            m, sd, sm, ssd, mean_std([r["duration"] for r in rs])[0], mean_std([r["eval_duration"] for r in rs])[0],
            mean_std([r["macro"] for r in rs])[0],
            mean_std([r["collisions"] for r in rs])[0], fmt_reach(rs, 0.7, 0, "M"), fmt_reach(rs, 0.7, 1, "s"),
            fmt_reach(rs, 0.9, 1, "s"), mean_std([r["rate"] for r in rs])[0]))
    # the targets, shipped macro vs shipped primitive per task
    lines += ["", "## Targets: shipped macro vs shipped primitive", "",
              "| task | macro duration >= 4 | final: macro - primitive (>= -0.02) | env steps to 0.7: macro / primitive "
              "(<= 0.5) | seconds to 0.7: macro / primitive (<= 0.25) |", "|---|---|---|---|---|"]
    tasks = sorted({rs[0]["task"] for rs in exps.values() if rs[0]["task"] in LONG})
    for t in tasks:
        prim = [n for n in exps if exps[n][0]["task"] == t and exps[n][0]["kv"].get("mode") == "primitive" and len(exps[n]) >= 3]
        mac = [n for n in exps if exps[n][0]["task"] == t and exps[n][0]["kv"].get("mode") == "macro" and len(exps[n]) >= 3]
        if not prim or not mac:
            continue
        p, q = exps[min(prim, key=len)], exps[min(mac, key=len)]
        dur = mean_std([r["duration"] for r in q])[0]
        edur = mean_std([r["eval_duration"] for r in q])[0]
        key, episodes = ("score1000", "1,000") if all(r["score1000"] is not None for r in p + q) else ("score", "100")
        diff = mean_std([r[key] for r in q])[0] - mean_std([r[key] for r in p])[0]
        cells = ["%.2f, eval %.2f (%s)" % (dur, edur, "met" if min(dur, edur) >= 4 else "not met"),
                 "%+.3f, %s episodes per seed (%s)" % (diff, episodes, "met" if diff >= -0.02 else "not met")]
        for k, limit in ((0, 0.5), (1, 0.25)):
            a, b = mean_reach(q, 0.7, k), mean_reach(p, 0.7, k)
            if a is None and b is None:
                cells.append("neither reaches 0.7 on every seed within the budget (not evaluated)")
            elif a is None:
                cells.append("macro does not reach 0.7 on every seed (not met)")
            elif b is None:
                cells.append("primitive does not reach 0.7 on every seed (met: macro does)")
            else:
                cells.append("%.2f (%s)" % (a / b, "met" if a / b <= limit else "not met"))
        lines.append("| %s (%s vs %s) | %s |" % (t, min(mac, key=len), min(prim, key=len), " | ".join(cells)))
    # the 25-step comm tasks: macro within 0.03 of primitive's final score
    old = json.load(open(RESULTS_RUNS)) if os.path.exists(RESULTS_RUNS) else []
    short_lines = []
    for t, (prim_name, macro_name) in SHORT.items():
        a = ANCHORS[t]
        norm = lambda v: (v - a["random"]) / (a["scripted"] - a["random"])
        prim = [norm(r["eval"][a["metric"] + "_mean"]) for r in old if r["experiment"] == prim_name]
        shipped = [norm(r["eval"][a["metric"] + "_mean"]) for r in old if r["experiment"] == macro_name]
        ours = [n for n in exps if exps[n][0]["task"] == t and exps[n][0]["kv"].get("mode") == "macro"]
        if not prim or not ours:
            continue
        pm = mean_std(prim)
        for n in ours:
            qm = mean_std([r["score"] for r in exps[n]])
            short_lines.append("| %s | %s (%d seeds) %.3f ± %.3f | %s %.3f ± %.3f | %s %.3f | %+.3f (%s) |" % (
                t, n, len(exps[n]), qm[0], qm[1], prim_name, pm[0], pm[1], macro_name, mean_std(shipped)[0],
                qm[0] - pm[0], "met" if qm[0] - pm[0] >= -0.03 else "not met"))
    if short_lines:
        lines += ["", "## The 25-step comm tasks (target: macro within 0.03 of primitive)", "",
                  "Primitive and the shipped macro config: the 3-seed runs of docs/results.md "
                  "(`docs/data/results_runs.json`, each with its binary_sha256); normalized with the same anchors. "
                  "A variant row that names no change is the shipped config run by the binary that chose it.", "",
                  "| task | macro | primitive | shipped macro (docs/results.md) | macro - primitive (>= -0.03) |",
                  "|---|---|---|---|---|"] + short_lines
    # every run each mode got per task (the sweep and the seeds of what shipped)
    lines += ["", "## Tuning budget: runs per task and mode", "",
              "Every trained run of the tables above, counted from the runs themselves (`docs/data/long_horizon_runs.json`): "
              "runs = trained seeds, configs = distinct resolved configs (config hash, seeds aside); for the 25-step comm "
              "tasks the 3-seed runs of docs/results.md (`docs/data/results_runs.json`) are added to both modes.", "",
              "| task | macro runs | macro configs | primitive runs | primitive configs | primitive - macro runs |",
              "|---|---|---|---|---|---|"]
    count = {}
    for row in summary:
        key = (row["task"], row["eval"].get("mode"))
        count.setdefault(key, []).append(row["config_hash"])
    for t, names in SHORT.items():
        for r in old:
            if r["experiment"] in names:
                count.setdefault((t, "primitive" if r["experiment"] == names[0] else "macro"), []).append(
                    r["config_hash"])
    for t in LONG + tuple(SHORT):
        mac, pri = count.get((t, "macro"), []), count.get((t, "primitive"), [])
        if mac or pri:
            lines.append("| %s | %d | %d | %d | %d | %+d |" % (t, len(mac), len(set(mac)), len(pri), len(set(pri)),
                                                           len(pri) - len(mac)))
    lines += CONFIGS_AND_NOTES("docs/data/long_horizon_runs.json", "CHANGELOG.md",
                               "What was tried for each task, run by run, and what it showed")
    with open(out_md, "w") as f:
        f.write("\n".join(lines) + "\n")
    with open(summary_path, "w") as f:
        json.dump(summary, f, indent=0, separators=(",", ":"))
        f.write("\n")


if __name__ == "__main__":
    main()
