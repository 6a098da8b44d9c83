#!/usr/bin/env bash
# Installs missing dependencies, then configures and builds macmappo into build/.
# The CLI ends up at build/bin/macmappo.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
jobs="${MACMAPPO_JOBS:-$(nproc)}"
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DMACMAPPO_WERROR=ON
cmake --build build -j "$jobs"
