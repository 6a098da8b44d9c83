#!/usr/bin/env bash
# The main job: installs missing dependencies, builds, and trains Macro-Action MAPPO on
# simple_spread (N=3) with one learner and one worker process per core. Arguments are passed to
# `macmappo train` (for example `--workers 4` or `lr=5e-4`).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
# the tuned simple_spread macro config unless the caller names one
case " $* " in
  *" --config "* | *" --config="*) exec build/bin/macmappo train "$@" ;;
  *) exec build/bin/macmappo train --config configs/simple_spread_macro.conf "$@" ;;
esac
