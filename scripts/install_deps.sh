#!/usr/bin/env bash
# Installs every system package macmappo needs from Debian 12's archive.
# Idempotent: packages already installed are left alone and apt is not touched when nothing is
# missing. Works as root, or through sudo for any other user.
#   bash scripts/install_deps.sh            everything: build, tests, tools
#   bash scripts/install_deps.sh --build    only what building macmappo needs (the image's build stage)
#   bash scripts/install_deps.sh --runtime  only what the built binaries load (the image's runtime stage)
set -euo pipefail

# Every package is named that the build, the tests or the main command use directly (-dev
# packages included), never left to another package's dependencies or recommendations:
# scripts/fresh_check.sh proves the list on a minimal Debian 12 root.

# what the binaries load at run time (their libraries pull in the rest): the runtime image
RUNTIME=(libtorch1.13 libopenblas0-pthread libzmq5 libprotobuf32 libsodium23 libspdlog1.10 libtcmalloc-minimal4)
BUILD=(
  cmake g++ make ccache pkg-config git
  libtorch-dev libopenblas-dev libopenblas-pthread-dev libopenblas0-pthread
  libzmq3-dev cppzmq-dev libsodium-dev
  libprotobuf-dev protobuf-compiler
  libeigen3-dev libspdlog-dev libfmt-dev libgtest-dev libgmock-dev
  libcli11-dev nlohmann-json3-dev libgloo-dev libxsmm-dev libgoogle-perftools-dev
  pybind11-dev python3-dev
)

PACKAGES=(
  # toolchain and the build (cmake/build_info.cmake reads the commit with git)
  "${BUILD[@]}"
  # libFuzzer targets (scripts/fuzz.sh)
  clang libclang-rt-14-dev
  # deployment checks, plots, namespaces for the multi-host test, pkill for the crash tests
  docker-compose gnuplot-nox iproute2 procps
  # the HTML replay test opens the replay in a real headless browser
  chromium
  # a one-node Slurm for the batch script's tests (tests/slurm; root only)
  slurmctld slurmd slurm-client munge
  # experiment reports (scripts/repro/results_report.py), the soak check, the compose test's YAML
  python3 python3-yaml
  # the Python module's dependency and its tests (tests/python)
  python3-numpy python3-pytest
  # the fresh-machine check (scripts/fresh_check.sh, run by .ci/run as root)
  debootstrap
)
case "${1:-}" in
  "") ;;
  --build) PACKAGES=("${BUILD[@]}") ;;
  --runtime) PACKAGES=("${RUNTIME[@]}") ;;
  *) echo "install_deps: unknown argument '$1' (allowed: --build, --runtime, or nothing for everything)" >&2; exit 2 ;;
esac

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install_deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
    echo "install_deps: need root or sudo to install: ${missing[*]}" >&2; exit 1
  fi
fi

echo "install_deps: installing ${missing[*]}"
$SUDO apt-get update -q
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
