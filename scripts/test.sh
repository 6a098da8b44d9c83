#!/usr/bin/env bash
# The test command: installs missing dependencies, configures, builds and runs every test.
# MACMAPPO_CTEST_ARGS (e.g. "-L setup") narrows the ctest run; the build and the fuzzers are
# the same either way.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
# shellcheck disable=SC2086  # word splitting of the optional ctest arguments is intended
ctest --test-dir build --output-on-failure -j "${MACMAPPO_JOBS:-$(nproc)}" ${MACMAPPO_CTEST_ARGS:-}
# every decoder of network input under libFuzzer (ASan + UBSan), bounded in time
FUZZ_SECONDS="${FUZZ_SECONDS:-30}" bash scripts/fuzz.sh
