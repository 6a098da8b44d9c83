#!/usr/bin/env bash
# Installs every system package macmappo needs from Debian 12's archive.
# Idempotent: packages already installed are left alone and apt is not touched when nothing is
# missing. Works as root, or through sudo for any other user.
set -euo pipefail

PACKAGES=(
  # toolchain
  cmake g++ make ccache pkg-config
  # libFuzzer targets (scripts/fuzz.sh)
  clang libclang-rt-14-dev
  # libraries
  libtorch-dev libopenblas0-pthread
  libzmq3-dev cppzmq-dev libsodium-dev
  libprotobuf-dev protobuf-compiler
  libeigen3-dev libspdlog-dev libgtest-dev libgmock-dev
  libcli11-dev nlohmann-json3-dev
  # deployment checks, plots, namespaces for the multi-host test
  docker-compose gnuplot-nox iproute2
  # the HTML replay test opens the replay in a real headless browser
  chromium
  # a one-node Slurm for the batch script's tests (tests/slurm; root only)
  slurmctld slurmd slurm-client munge
  # experiment reports (scripts/results_report.py) and the soak check
  python3
)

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
