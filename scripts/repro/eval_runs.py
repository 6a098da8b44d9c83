#!/usr/bin/env python3
"""Evaluates finished runs over many deterministic episodes and writes a summary with 95% intervals.

usage: eval_runs.py --out SUMMARY.json [--episodes N] [--seed S] [--task TASK] RUN_DIR [RUN_DIR ...]
Each run's newest checkpoint is evaluated with `macmappo eval --checkpoint RUN --episodes N --json`
(deterministic; seeds S..S+N-1, disjoint from training seeds). The summary holds every run's eval
JSON, and for collisions per episode and the simple_spread normalized score: the mean over runs of
the per-run means, and the pooled mean over all episodes with its 95% confidence interval
(normal approximation, 1.96 standard errors of the pooled episodes; per run: the run's own interval).
--task TASK (a key of docs/data/anchors.json, e.g. reference, speaker_listener, spread_100) adds the
score normalized with the project's anchors of that task, (R - random) / (scripted - random) on
the task's metric, per run and pooled the same way ("scripted_normalized").
MACMAPPO_BIN names the binary (default build/bin/macmappo).
"""
import argparse
import json
import math
import os
import subprocess
import sys

# the upstream anchors (Python MPE, 2,000 episodes each): simple_spread N=3 team return
_UPSTREAM = json.load(open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "docs", "data",
                                        "upstream_anchors.json")))["simple_spread"]
SPREAD_RANDOM, SPREAD_ORACLE = _UPSTREAM["random"], _UPSTREAM["oracle"]


def normalize(team_return):
    return (team_return - SPREAD_RANDOM) / (SPREAD_ORACLE - SPREAD_RANDOM)


def interval(mean, std, n):
    half = 1.96 * std / math.sqrt(n) if n > 1 else float("nan")
    return [mean - half, mean + half]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--task", default=None, help="anchors of docs/data/anchors.json for scripted_normalized")
    ap.add_argument("runs", nargs="+")
    a = ap.parse_args()
    anchor = None
    if a.task is not None:
        anchors = json.load(open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "docs", "data",
                                              "anchors.json")))
        if a.task not in anchors:
            sys.exit(f"eval_runs: --task {a.task} has no anchors (allowed: {', '.join(sorted(anchors))})")
        anchor = anchors[a.task]
    scaled = lambda v: (v - anchor["random"]) / (anchor["scripted"] - anchor["random"])
    if a.episodes < 2:
        sys.exit("eval_runs: --episodes must be >= 2 (an interval needs two episodes)")
    binary = os.environ.get("MACMAPPO_BIN", "build/bin/macmappo")
    per_run = []
    for run in a.runs:
        cmd = [binary, "eval", "--checkpoint", run, "--episodes", str(a.episodes), "--json"]
        if a.seed is not None:
            cmd += ["--seed", str(a.seed)]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=3600)
        if p.returncode != 0:
            sys.exit(f"eval_runs: {' '.join(cmd)} failed ({p.returncode}): {p.stderr.strip()[-500:]}")
        line = next((l for l in p.stdout.splitlines() if l.startswith("{")), None)
        if line is None:
            sys.exit(f"eval_runs: no JSON line from {' '.join(cmd)}")
        ev = json.loads(line)
        n = ev["episodes"]
        row = {"run": run, "eval": ev,
               "collisions_ci95": interval(ev["collisions_mean"], ev["collisions_std"], n)}
        if anchor is not None:
            key = anchor["metric"]
            row["scripted_normalized"] = scaled(ev[key + "_mean"])
            row["scripted_normalized_ci95"] = [scaled(x) for x in interval(ev[key + "_mean"], ev[key + "_std"], n)]
        if "team_return_mean" in ev and ev.get("scenario") == "simple_spread":
            row["normalized"] = normalize(ev["team_return_mean"])
            row["normalized_ci95"] = [normalize(x) for x in interval(ev["team_return_mean"], ev["team_return_std"], n)]
        per_run.append(row)
        print(f"eval_runs: {run}: collisions {ev['collisions_mean']:.3f} "
              f"[{row['collisions_ci95'][0]:.3f}, {row['collisions_ci95'][1]:.3f}]"
              + (f", normalized {row['normalized']:.3f}" if "normalized" in row else ""), file=sys.stderr)

    def pooled(mean_key, std_key):
        # all episodes of all runs as one sample: mean of means (equal n), variance by the law of
        # total variance (population std per run, as eval reports)
        ns = [r["eval"]["episodes"] for r in per_run]
        total = sum(ns)
        m = sum(r["eval"][mean_key] * n for r, n in zip(per_run, ns)) / total
        var = sum(n * (r["eval"][std_key] ** 2 + (r["eval"][mean_key] - m) ** 2) for r, n in zip(per_run, ns)) / total
        return m, math.sqrt(var), total

    cm, cs, total = pooled("collisions_mean", "collisions_std")
    summary = {"episodes_per_run": a.episodes, "runs": per_run,
               "collisions": {"mean_of_runs": sum(r["eval"]["collisions_mean"] for r in per_run) / len(per_run),
                              "pooled_mean": cm, "pooled_ci95": interval(cm, cs, total), "episodes": total}}
    if anchor is not None:
        key = anchor["metric"]
        sm, ss, _ = pooled(key + "_mean", key + "_std")
        summary["task"] = a.task
        summary["scripted_normalized"] = {
            "mean_of_runs": sum(r["scripted_normalized"] for r in per_run) / len(per_run),
            "pooled_mean": scaled(sm), "pooled_ci95": [scaled(x) for x in interval(sm, ss, total)]}
    if all("normalized" in r for r in per_run):
        tm, ts, _ = pooled("team_return_mean", "team_return_std")
        summary["normalized"] = {"mean_of_runs": sum(r["normalized"] for r in per_run) / len(per_run),
                                 "pooled_mean": normalize(tm),
                                 "pooled_ci95": [normalize(x) for x in interval(tm, ts, total)]}
    with open(a.out, "w") as f:
        json.dump(summary, f, indent=1)
        f.write("\n")
    print(json.dumps({k: v for k, v in summary.items() if k != "runs"}))


if __name__ == "__main__":
    main()
