#!/usr/bin/env bash
# Installs vessel-sim's Debian dependencies and builds it. Sourced by tools/demo.sh and tools/test.sh.
#   BUILD_DIR (default build), BUILD_TYPE (default Release), CMAKE_ARGS (extra configure flags)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

VESSEL_PACKAGES=(
  build-essential cmake ninja-build ccache pkg-config
  libeigen3-dev zlib1g-dev nlohmann-json3-dev libcli11-dev
  libcgal-dev libgmp-dev libmpfr-dev libboost-dev
  libopenvdb-dev libtbb-dev libassimp-dev libfcl-dev
  libboost-iostreams-dev
  libgtest-dev libgmock-dev libbenchmark-dev
)

bash tools/install_packages.sh --update "${VESSEL_PACKAGES[@]}"

BUILD_DIR="${BUILD_DIR:-build}"
BUILD_TYPE="${BUILD_TYPE:-Release}"
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE="$BUILD_TYPE" ${CMAKE_ARGS:-}
cmake --build "$BUILD_DIR" -j"$(nproc)"
