#!/usr/bin/env python3
"""Evaluates trained simple_spread weights under other macro-action settings, and where the agents are.

usage: commitment_probe.py --checkpoint DIR [--set KEY=VALUE ...] [--add KEY=VALUE ...] [--episodes N]
                           [--renders M] [--label L]

Copies the checkpoint (a run directory: its newest checkpoint), replaces run_config keys in the
copy's state.json (--add: adds a key that the checkpoint's binary did not write, e.g. a newer one) (e.g. max_macro_steps=1: the same weights re-planning every step) and rewrites
its manifest hash, then
  - `macmappo eval --checkpoint COPY --episodes N --json` (deterministic; N = 100 by default), and
  - M rendered episodes (`macmappo render --out X.html --seed 2000000001..`), from which it takes
    the sum over landmarks of the nearest agent's distance at steps 5, 10, 15, 20, 30, 50, 75, 100
    (the quantity simple_spread's shared reward penalizes), averaged over the episodes.
Prints one JSON object (label, checkpoint, settings, the eval JSON, the normalized score with the
spread_100 anchors of docs/data/anchors.json, the distance profile). MACMAPPO_BIN names the binary
(default build/bin/macmappo). Used for docs/data/spread100_commitment.json (docs/results_long_horizon.md).
"""
import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
STEPS = (5, 10, 15, 20, 30, 50, 75, 100)


def fnv1a64(data):
    h = 14695981039346656037
    for b in data:
        h = ((h ^ b) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


def newest_checkpoint(d):
    if os.path.exists(os.path.join(d, "manifest.json")):
        return d
    ck = sorted(x for x in os.listdir(os.path.join(d, "checkpoints")) if x.startswith("ckpt_"))
    if not ck:
        sys.exit("commitment_probe: %s has no checkpoint" % d)
    return os.path.join(d, "checkpoints", ck[-1])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--set", action="append", default=[], help="KEY=VALUE of the run config to replace")
    ap.add_argument("--add", action="append", default=[],
                    help="KEY=VALUE to add to the run config (a key the checkpoint's binary did not write)")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--renders", type=int, default=12)
    ap.add_argument("--label", default="")
    a = ap.parse_args()
    binary = os.environ.get("MACMAPPO_BIN", os.path.join(HERE, "..", "build", "bin", "macmappo"))
    src = newest_checkpoint(a.checkpoint)
    settings, added = {}, set()
    for kv in a.set + a.add:
        if "=" not in kv:
            sys.exit("commitment_probe: --set / --add want KEY=VALUE, got '%s'" % kv)
        k, v = kv.split("=", 1)
        settings[k] = v
        if kv in a.add:
            added.add(k)
    with tempfile.TemporaryDirectory() as tmp:
        dst = os.path.join(tmp, "ckpt")
        shutil.copytree(src, dst)
        state = json.load(open(os.path.join(dst, "state.json")))
        for k, v in settings.items():
            if k not in state["run_config"] and k not in added:
                sys.exit("commitment_probe: '%s' is not a run config key of %s" % (k, src))
            state["run_config"][k] = v
        data = json.dumps(state).encode()
        open(os.path.join(dst, "state.json"), "wb").write(data)
        man = json.load(open(os.path.join(dst, "manifest.json")))
        man["files"]["state.json"] = {"fnv1a64": fnv1a64(data), "size": len(data)}
        json.dump(man, open(os.path.join(dst, "manifest.json"), "w"))
        out = subprocess.run([binary, "eval", "--checkpoint", dst, "--episodes", str(a.episodes), "--json"],
                             capture_output=True, text=True)
        line = next((x for x in out.stdout.splitlines() if x.startswith("{")), None)
        if out.returncode != 0 or line is None:
            sys.exit("commitment_probe: eval failed: " + out.stderr.strip()[-500:])
        ev = json.loads(line)
        acc = {t: 0.0 for t in STEPS}
        for e in range(a.renders):
            html = os.path.join(tmp, "ep%d.html" % e)
            r = subprocess.run([binary, "render", "--checkpoint", dst, "--out", html, "--seed", str(2000000001 + e)],
                               capture_output=True, text=True)
            if r.returncode != 0:
                sys.exit("commitment_probe: render failed: " + r.stderr.strip()[-500:])
            rec = json.loads(re.search(r"const R = (\{.*?\});\n", open(html).read(), re.S).group(1))
            n = sum(1 for x in rec["entities"] if x["kind"] == "agent")
            for f in rec["frames"]:
                if f["t"] in acc:
                    agents, landmarks = f["pos"][:n], f["pos"][n:]
                    acc[f["t"]] += sum(min(math.dist(p, l) for p in agents) for l in landmarks) / a.renders
    anchors = json.load(open(os.path.join(HERE, "..", "docs", "data", "anchors.json")))["spread_100"]
    score = (ev["team_return_mean"] - anchors["random"]) / (anchors["scripted"] - anchors["random"])
    print(json.dumps({"label": a.label, "checkpoint": os.path.relpath(src), "settings": settings, "eval": ev,
                      "normalized": round(score, 4), "renders": a.renders,
                      "nearest_distance_sum_at_step": {str(t): round(v, 4) for t, v in acc.items()}}))


if __name__ == "__main__":
    main()
