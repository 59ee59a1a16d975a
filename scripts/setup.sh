#!/usr/bin/env bash
# Installs every Debian package reflpose uses (idempotent) and builds it (Release).
# After it, the CLI is at build/reflpose. Usage: scripts/setup.sh [extra cmake args]
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  # toolchain
  build-essential cmake pkg-config git
  # core, solver, io, CLI
  libeigen3-dev libceres-dev nlohmann-json3-dev libcli11-dev
  libopencv-dev
  # networks (LibTorch, CPU)
  libtorch-dev
  # render
  libembree-dev libassimp-dev libopenexr-dev libtbb-dev
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  # registry-installed assets for the demo and tests (HDRIs, bunny)
  blender-data glmark2-data
  # analysis script scripts/solver_upper_bound.py
  python3-numpy
  # baseline of `reflpose bench pairs --method colmap` (run, not linked)
  colmap
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "[setup] installing: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends "${missing[@]}"
else
  echo "[setup] all ${#PACKAGES[@]} Debian packages present"
fi

JOBS=$(nproc 2>/dev/null || echo 2)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release "$@"
cmake --build build -j"$JOBS"
echo "[setup] built: build/reflpose ($(build/reflpose --version))"
