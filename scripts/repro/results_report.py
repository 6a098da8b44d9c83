#!/usr/bin/env python3
"""Builds docs/results.md from the run directories of scripts/repro/experiments.sh.

usage: results_report.py RUNS_DIR OUT_MD IMG_DIR [SUMMARY_JSON]
Every number comes from the runs: eval.json (macmappo eval --episodes 100, deterministic),
metrics.csv (training curves, periodic deterministic evaluations), config.txt, accounting.json.
SUMMARY_JSON (committed beside the report) gets one entry per run: experiment, seed, config hash
(sha256 of the sorted resolved config without seeds), binary (sha256, from binary.sha256), the
final eval JSON and the eval curve (env steps the evaluated weights were trained on, value), so
every figure of the report can be checked without rerunning.
"""
import hashlib
import csv
import glob
import json
import math
import os
import re
import subprocess
import sys

# the upstream anchors (Python MPE, 2,000 episodes each, max_cycles 25; docs/data/upstream_anchors.json)
# with the metrics.csv columns of each task's metric
UPSTREAM_FILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "docs", "data", "upstream_anchors.json")
COLUMNS_OF_METRIC = {"team_return": {"curve": "eval_team_return", "train_curve": "team_return"},
                     "return": {"curve": "eval_return", "train_curve": "train_return"}}
ANCHORS = {scenario: dict(a, **COLUMNS_OF_METRIC[a["metric"]])
           for scenario, a in json.load(open(UPSTREAM_FILE)).items() if scenario != "about"}


# the metrics.csv column of the periodic evaluation for each anchors.json metric
CURVE_OF_METRIC = {"team_return": "eval_team_return", "return": "eval_return"}

# the project's own anchors (scripts/repro/anchors.sh): a uniformly random primitive policy and the
# scripted policy, per task; a run's task is its scenario with its episode length (and N)
ANCHORS_FILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "docs", "data", "anchors.json")
TASK_OF = {("simple", "25", None): "simple", ("simple_spread", "25", "3"): "spread",
           ("simple_reference", "25", None): "reference", ("simple_speaker_listener", "25", None): "speaker_listener",
           ("simple_spread", "100", "3"): "spread_100", ("simple_spread", "50", "6"): "spread_n6_50",
           ("simple_reference", "100", None): "reference_100"}



# The page's last section: where each run's config is, and where the hand-written reading of the
# figures is (a link, not a copy; no config dump: the hash and the config file are enough).
def CONFIGS_AND_NOTES(runs_json, notes_md, what="What the figures say against the targets, and what was tried"):
    return ["", "## Configs", "",
            "Every run's resolved config is named by its hash in `%s` (with its seed and binary); the settings are "
            "`configs/<scenario>_<mode>.conf` plus the keys `scripts/repro/experiments.sh` gives each experiment." % runs_json,
            "", "%s: `%s`." % (what, notes_md)]

def load_task_anchors():
    return json.load(open(ANCHORS_FILE)) if os.path.exists(ANCHORS_FILE) else {}


def task_of(kv):
    scenario = kv.get("scenario", "?")
    n = kv.get("N") if scenario == "simple_spread" else None
    return TASK_OF.get((scenario, kv.get("max_cycles", "25"), n))


def mean_std(xs):
    if not xs:
        return float("nan"), float("nan")
    m = sum(xs) / len(xs)
    return m, math.sqrt(sum((x - m) ** 2 for x in xs) / len(xs))


def read_kv(path):
    kv = {}
    if os.path.exists(path):
        for line in open(path):
            line = line.strip()
            if line and not line.startswith("#") and "=" in line:
                k, v = line.split("=", 1)
                kv[k] = v
    return kv


def random_return(scenario):
    """Mean return over agents of a uniformly random primitive policy on our env, 2,000 episodes
    (`macmappo rollout --policy random --mode primitive`), as a floor for scenarios without anchors."""
    binary = os.environ.get("MACMAPPO_BIN", "build/bin/macmappo")
    try:
        out = subprocess.run([binary, "rollout", "--scenario", scenario, "--mode", "primitive", "--policy", "random",
                              "--episodes", "2000", "--seed", "12345"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return float("nan")
    vals = [float(m.group(1)) for m in re.finditer(r"return (-?[0-9.]+) \(mean over agents\)", out)]
    return sum(vals) / len(vals) if vals else float("nan")


def normalize(v, anchor):
    return (v - anchor["random"]) / (anchor["oracle"] - anchor["random"])


def first_reach(curve, wall, norm, level):
    """(env steps, wall s) at the first point of an eval curve (eval_curve(..., with_wall=True))
    whose score, normalized by `norm`, reaches `level`: the env steps the evaluated weights were
    trained on (`eval_env_steps`; in runs written before that column, those of the update that
    logged the result, one batch later) and the run's wall-clock seconds when it was logged.
    (None, None) if none does."""
    for (steps, v), w in zip(curve, wall):
        if norm(v) >= level:
            return steps, w
    return None, None


def first_reach_train(metrics_path, column, anchor, level, window=10):
    """Env steps at the first update where the mean normalized training return (stochastic policy)
    of the last `window` updates reaches `level`: the training curve's finer grid."""
    recent = []
    with open(metrics_path) as f:
        for row in csv.DictReader(f):
            v = row.get(column, "")
            if v in ("", "nan"):
                continue
            recent = (recent + [normalize(float(v), anchor)])[-window:]
            if len(recent) == window and sum(recent) / window >= level:
                return int(float(row["env_steps"]))
    return None


# keys added after some of the runs, at their defaults: left out of the hash, so that runs of the
# binaries before and after them hash alike
LATER_DEFAULTS = {"comm_head": "gaussian", "decision_cost": "0"}


def config_hash(kv):
    """sha256 of the resolved config without the seeds: equal for the seeds of one experiment (and
    for runs of one config by binaries from before and after a key of LATER_DEFAULTS)."""
    body = "\n".join("%s=%s" % (k, v) for k, v in sorted(kv.items())
                     if k not in ("seed", "base_seed") and LATER_DEFAULTS.get(k) != v)
    return hashlib.sha256(body.encode()).hexdigest()[:16]


def eval_curve(metrics_path, column, with_wall=False):
    """(eval_env_steps, value) at every change of the reported periodic evaluation; with_wall: also
    the run's wall-clock seconds when each was logged, as a second list."""
    curve, wall, last = [], [], None
    with open(metrics_path) as f:
        for row in csv.DictReader(f):
            v = row.get(column, "")
            if v in ("", "nan"):
                continue
            point = (int(float(row.get("eval_env_steps") or row["env_steps"])), float(v))
            if point != last:
                curve.append(list(point))
                wall.append(round(float(row["wall_s"]), 2))
                last = point
    return (curve, wall) if with_wall else curve


def main():
    runs, out_md, img = sys.argv[1:4]
    summary_path = sys.argv[4] if len(sys.argv) > 4 else None
    summary = []
    rows = []
    task_anchors = load_task_anchors()
    configs = {}
    for exp_dir in sorted(glob.glob(os.path.join(runs, "*"))):
        if not os.path.isdir(exp_dir):
            continue
        name = os.path.basename(exp_dir)
        seeds = []
        for d in sorted(glob.glob(os.path.join(exp_dir, "seed_*"))):
            if not os.path.exists(os.path.join(d, "eval.json")):
                continue
            ev = json.load(open(os.path.join(d, "eval.json")))
            kv = read_kv(os.path.join(d, "config.txt"))
            acc = json.load(open(os.path.join(d, "accounting.json")))
            with open(os.path.join(d, "metrics.csv")) as f:
                last = list(csv.DictReader(f))[-1]
            seeds.append({"dir": d, "eval": ev, "kv": kv, "acc": acc, "last": last})
            binary = os.path.join(d, "binary.sha256")
            scen = kv.get("scenario", "?")
            column = ANCHORS[scen]["curve"] if scen in ANCHORS else "eval_return"
            curve, wall = eval_curve(os.path.join(d, "metrics.csv"), column, with_wall=True)
            seeds[-1]["curve"], seeds[-1]["wall"] = curve, wall
            summary.append({"experiment": name, "seed": int(kv.get("seed", "0")), "config_hash": config_hash(kv),
                            "binary_sha256": open(binary).read().strip() if os.path.exists(binary) else None,
                            "env_steps": acc.get("env_steps"), "eval": ev,
                            "eval_curve_column": column, "eval_curve": curve, "eval_curve_wall_s": wall})
        if not seeds:
            continue
        kv = seeds[0]["kv"]
        configs[name] = kv
        scenario = kv.get("scenario", "?")
        anchor = ANCHORS.get(scenario)
        metric = anchor["metric"] if anchor else "return"
        vals = [s["eval"][metric + "_mean"] for s in seeds]
        m, sd = mean_std(vals)
        row = {
            "name": name, "scenario": scenario, "mode": kv.get("mode", "?"), "seeds": len(seeds),
            "env_steps": int(mean_std([s["acc"]["env_steps"] for s in seeds])[0]),
            "metric": metric, "value": m, "std": sd,
            "collisions": mean_std([s["eval"].get("collisions_mean", float("nan")) for s in seeds])[0],
            "macro": mean_std([s["eval"].get("macro_actions_mean", float("nan")) for s in seeds])[0],
            "rate": mean_std([float(s["last"]["env_steps"]) / max(1e-9, float(s["last"]["wall_s"])) for s in seeds])[0],
            "teams": {t: mean_std([s["eval"]["team_returns"][t]["mean"] for s in seeds if t in s["eval"].get("team_returns", {})])[0]
                      for t in seeds[0]["eval"].get("team_returns", {})},
            "score": None, "scripted_score": None, "reach07": None, "reach07_train": None, "cost_limit": kv.get("cost_limit", "none") if kv.get("cost_limit", "none") in ("none", "off") else "%g" % float(kv["cost_limit"]),
            "lagrange": mean_std([float(s["last"].get("lagrange_multiplier") or 0) for s in seeds])[0],
            # the controller's avoidance (runs from before it existed: off), and its derivative
            # gain where it is not the default 1
            "avoid": ("off" if float(kv.get("avoid_radius", "0")) == 0 else
                      "radius %g gain %g" % (float(kv["avoid_radius"]), float(kv.get("avoid_gain", "2"))))
                     + ("" if float(kv.get("pd_kd", "1")) == 1 else ", pd_kd %g" % float(kv["pd_kd"])),
            "gamma": "%g" % float(kv.get("gamma", "0.99")),
            # env steps per update: constant, or growing (batch_size_end; runs from before it: constant)
            "batch": kv.get("batch_size", "3200") if int(kv.get("batch_size_end", "0")) == 0 else
                     "%s->%s" % (kv.get("batch_size"), kv.get("batch_size_end")),
        }
        task = task_of(kv)
        if task and task in task_anchors:
            t = task_anchors[task]
            tm = mean_std([s["eval"][t["metric"] + "_mean"] for s in seeds])[0]
            row["scripted_score"] = (tm - t["random"]) / (t["scripted"] - t["random"])
            # the eval curve's column is the anchors' metric (team or mean agent return)
            if (ANCHORS[scenario]["curve"] if scenario in ANCHORS else "eval_return") == CURVE_OF_METRIC[t["metric"]]:
                scripted = lambda v, t=t: (v - t["random"]) / (t["scripted"] - t["random"])
                row["seconds"] = {lv: [first_reach(sd["curve"], sd["wall"], scripted, lv)[1] for sd in seeds]
                                  for lv in (0.7, 0.9)}
        if anchor:
            row["score"] = normalize(m, anchor)
            # the eval curve is of anchor["curve"], the column of this scenario's anchors
            row["reach07"] = [first_reach(sd["curve"], sd["wall"], lambda v: normalize(v, anchor), 0.7)[0] for sd in seeds]
            row["reach07_train"] = [first_reach_train(os.path.join(s["dir"], "metrics.csv"), anchor["train_curve"], anchor, 0.7)
                                    for s in seeds]
        rows.append(row)

    def fmt_seconds(r, level):
        vals = (r.get("seconds") or {}).get(level)
        if vals is None:
            return ""
        done = [v for v in vals if v is not None]
        if not done:
            return "not reached"
        m = sum(done) / len(done)
        m = ("%.1f s" if m < 10 else "%.0f s") % m
        return m if len(done) == len(vals) else "%s (%d of %d seeds)" % (m, len(done), len(vals))

    def fmt_reach(r):
        if r is None:
            return ""
        done = [x for x in r if x is not None]
        if len(done) < len(r):
            return "%d of %d seeds: %s" % (len(done), len(r), ", ".join("%.2fM" % (x / 1e6) for x in done) or "-")
        return "%.2fM" % (sum(done) / len(done) / 1e6)

    lines = [
        "# Results: Macro-Action MAPPO vs primitive MAPPO on MPE",
        "",
        "Generated by `bash scripts/repro/experiments.sh` (this file is rewritten by it: do not edit by hand).",
        "Each experiment trains with `macmappo train --workers $(nproc) --config CONFIG seed=S "
        "base_seed=S*100000 env_steps=BUDGET` for seeds S = 1..N, then evaluates the final policy with "
        "`macmappo eval --checkpoint RUN --episodes 100 --json` (deterministic: means / argmax). Figures "
        "are the mean over seeds (± std over seeds). Normalized score = (R - R_random) / (R_oracle - "
        "R_random) with the upstream anchors (the Python MPE's, 2,000 episodes each; `docs/data/upstream_anchors.json`): simple_spread N=3 team distance return random "
        "%.2f, oracle %.2f; simple agent return random %.2f, oracle %.2f. " % (
            ANCHORS["simple_spread"]["random"], ANCHORS["simple_spread"]["oracle"], ANCHORS["simple"]["random"],
            ANCHORS["simple"]["oracle"]) +
        "Steps to 0.7 (eval): env steps at the first periodic "
        "deterministic evaluation (10 episodes every 5,000 training episodes, ~125k env steps, unless the "
        "experiment's overrides say otherwise) scoring at least 0.7 normalized; (train): the first update where the "
        "mean normalized training return (stochastic policy) of the last 10 updates (16k-96k env steps with the "
        "batches used here) reaches 0.7, a finer grid. Seconds to 0.7 / 0.9 (scripted): the run's wall-clock seconds "
        "when the first periodic evaluation whose scripted-normalized score (below) reaches the level was logged, mean "
        "over seeds (the runs had the machine alone, one at a time; each run's curve with its seconds is in "
        "`docs/data/results_runs.json`, `eval_curve` and `eval_curve_wall_s`).",
        "",
        "Scenarios without anchors show, in place of the normalized score, the mean return over agents of a "
        "uniformly random primitive policy on the same env (2,000 episodes, `macmappo rollout --policy random "
        "--mode primitive`) as \"random R\". Adversarial scenarios train one policy per team at once; their "
        "return per team is the mean over the team's agents (upstream rewards).",
        "",
        "The column \"scripted-normalized\" uses the project's own anchors instead (`docs/data/anchors.json`, "
        "`bash scripts/repro/anchors.sh`): (R - R_random) / (R_scripted - R_random), R_random a uniformly random "
        "primitive policy and R_scripted the scripted policy that reads the true state (`macmappo rollout "
        "--policy scripted`), 2,000 episodes each, with the metric of the task (simple_spread: team return; else "
        "the mean return over agents).",
        "",
        "| experiment | scenario | mode | seeds | env steps | eval metric | eval (mean ± std) | normalized | scripted-normalized | return per team | collisions / ep | macro-actions / ep | train env steps/s | steps to 0.7 (eval) | steps to 0.7 (train) | s to 0.7 (scripted) | s to 0.9 (scripted) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    randoms = {}
    for r in rows:
        teams = ", ".join("%s %.2f" % (t, v) for t, v in sorted(r["teams"].items())) if len(r["teams"]) > 1 else ""
        lines.append("| %s | %s | %s | %d | %.2fM | %s | %.2f ± %.2f | %s | %s | %s | %.2f | %.1f | %.0f | %s | %s | %s | %s |" % (
            r["name"], r["scenario"], r["mode"], r["seeds"], r["env_steps"] / 1e6, r["metric"], r["value"], r["std"],
            "%.3f" % r["score"] if r["score"] is not None else "random R %.2f" % randoms.setdefault(r["scenario"], random_return(r["scenario"])),
            "%.3f" % r["scripted_score"] if r["scripted_score"] is not None else "", teams, r["collisions"], r["macro"], r["rate"],
            fmt_reach(r["reach07"]), fmt_reach(r["reach07_train"]), fmt_seconds(r, 0.7), fmt_seconds(r, 0.9)))
    if task_anchors:
        lines += ["", "## Anchors of every task (`docs/data/anchors.json`)", "",
                  "Computed in the project, 2,000 episodes each from seed 12345 (`bash scripts/repro/anchors.sh`): a "
                  "uniformly random primitive policy, and the scripted policy with the true state driven through "
                  "macro-actions by the pd_continuous controller at its defaults. For the 25-step tasks the upstream anchors "
                  "(Python MPE) stand beside them.", "",
                  "| task | metric | random | scripted | upstream random | upstream oracle |", "|---|---|---|---|---|---|"]
        upstream = {"spread": ANCHORS["simple_spread"], "simple": ANCHORS["simple"]}
        for name, t in task_anchors.items():
            i8 = upstream.get(name)
            lines.append("| %s%s | %s | %.2f | %.2f | %s | %s |" % (
                name, " (%s)" % t["overrides"] if t["overrides"] else "", t["metric"], t["random"], t["scripted"],
                "%.2f" % i8["random"] if i8 else "", "%.2f" % i8["oracle"] if i8 else ""))
    # PPO-Lagrangian: reward / cost trade-off of simple_spread macro over cost limits
    trade = [r for r in rows if r["scenario"] == "simple_spread" and r["mode"] == "macro" and r["score"] is not None
             and r["name"].startswith("spread_macro") and "eval1000" not in r["name"]]
    cost_lines = []
    if any(r["cost_limit"] != "none" for r in trade):
        trade.sort(key=lambda r: (r["gamma"], r["batch"], r["avoid"] != "off", r["avoid"],
                                  float("inf") if r["cost_limit"] == "none" else float(r["cost_limit"])))
        cost_lines += ["", "## Cost as a constraint (PPO-Lagrangian), simple_spread macro", "",
                  "`cost_limit` = allowed collisions per episode; collisions and score from the same 100 "
                  "deterministic evaluation episodes per seed; gamma = the discount per primitive step; batch = env steps "
                  "per update (a->b: growing, batch_size_end); lambda = the "
                  "Lagrange multiplier at the last update; "
                  "avoidance: the PD controller steers clear of the other agents (avoid_radius, avoid_gain; docs/macro.md), "
                  "with its derivative gain pd_kd where it is not the default 1.",
                  "", "| experiment | gamma | batch | avoidance | cost_limit | seeds | collisions / ep | normalized score | final lambda |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for r in trade:
            cost_lines.append("| %s | %s | %s | %s | %s | %d | %.2f | %.3f | %.3f |" % (
                r["name"], r["gamma"], r["batch"], r["avoid"], r["cost_limit"], r["seeds"], r["collisions"], r["score"], r["lagrange"]))
        # one curve per controller setting and discount
        groups = sorted({(r["gamma"], r["avoid"], r["batch"]) for r in trade},
                        key=lambda g: (g[0], g[2], g[1] != "off", g[1]))
        dats, plots = [], []
        png = os.path.join(img, "results_spread_cost_tradeoff.png")
        for k, g in enumerate(groups):
            dat = os.path.join(img, "results_tradeoff_%d.dat" % k)
            with open(dat, "w") as f:
                for r in trade:
                    if (r["gamma"], r["avoid"], r["batch"]) == g:
                        f.write("%g %g %s\n" % (r["collisions"], r["score"], "none" if r["cost_limit"] == "none" else r["cost_limit"]))
            dats.append(dat)
            title = ("plain PD" if g[1] == "off" else "avoiding PD, " + g[1]) + ", gamma " + g[0] + ", batch " + g[2]
            color = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666"][k % 8]
            plots.append("'%s' using 1:2 with linespoints pt 7 lc rgb '%s' title '%s', '' using 1:2:3 with labels offset 1,1 notitle"
                         % (dat, color, title))
        script = ("set terminal pngcairo noenhanced size 800,500; set output '%s'; set title 'simple_spread macro: score vs "
                  "collisions over cost_limit (labels)'; set xlabel 'collisions / episode (eval)'; set ylabel "
                  "'normalized score (eval)'; set grid; set key bottom right; set offsets 0, 0.2, 0.02, 0.02; plot %s" % (png, ", ".join(plots)))
        if os.system("gnuplot -e \"%s\" 2>/dev/null" % script) != 0:
            print("results_report: gnuplot failed for the trade-off plot", file=sys.stderr)
        for dat in dats:
            os.remove(dat)
    lines += ["", "Plots (mean and band over seeds, against env steps):", ""]
    for f in sorted(glob.glob(os.path.join(img, "results_*.png"))):
        lines.append("![%s](%s)" % (os.path.basename(f)[:-4], os.path.relpath(f, os.path.dirname(out_md))))
    lines += cost_lines
    lines += CONFIGS_AND_NOTES("docs/data/results_runs.json", "docs/results_notes.md")
    if summary_path:
        os.makedirs(os.path.dirname(summary_path) or ".", exist_ok=True)
        with open(summary_path, "w") as f:
            json.dump(summary, f, indent=0, separators=(",", ":"))
            f.write("\n")
    with open(out_md, "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
