#!/usr/bin/env bash
# Builds everything with -fsanitize=address,undefined -fno-sanitize-recover=all and runs the whole
# test suite under it (issue 6). Expects the Debian packages of tools/setup.sh to be installed.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
export VESSEL_SKIP_APT="${VESSEL_SKIP_APT:-1}"
export BUILD_DIR="${BUILD_DIR:-build-asan}"
export BUILD_TYPE="${BUILD_TYPE:-RelWithDebInfo}"
export CMAKE_ARGS="-DVESSEL_SANITIZE=ON -DVESSEL_BUILD_BENCHMARKS=OFF ${CMAKE_ARGS:-}"
source tools/setup.sh
# Leak checking stays on; TBB's and OpenVDB's process-lifetime singletons are reported as
# "still reachable", not as leaks.
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:strict_string_checks=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
ctest --test-dir "$BUILD_DIR" --output-on-failure -j"$(nproc)" --timeout 1800
