#!/usr/bin/env bash
# The test command: installs missing dependencies, configures, builds and runs every test.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
ctest --test-dir build --output-on-failure -j "${MACMAPPO_JOBS:-$(nproc)}"
# every decoder of network input under libFuzzer (ASan + UBSan), bounded in time
FUZZ_SECONDS="${FUZZ_SECONDS:-30}" bash scripts/fuzz.sh
