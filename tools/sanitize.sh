#!/usr/bin/env bash
# Builds the project with -fsanitize=address,undefined -fno-sanitize-recover=all (VESSEL_SANITIZE)
# and runs the whole test suite under it (issue 6). Run by .ci/run after tools/test.sh, whose
# setup installs the other Debian packages (or run tools/setup.sh first). Installs clang-14 and
# its sanitizer runtimes (libclang-rt-14-dev) with apt-get unless VESSEL_SKIP_APT=1.
#   BUILD_DIR (default build-asan), SANITIZE_CC / SANITIZE_CXX (default clang-14 / clang++-14)
# Compiler: Debian's clang 14, the fuzzers' compiler. Measured on the whole project (tests/README.md):
# it builds the sanitized tree in about half the CPU time of g++ 12 (1101 s vs 2063 s), the
# CGAL Mesh_3 translation unit in 126 s vs 204 s. Flags chosen for CI time: -O1 (ASan's recommended level; -O0
# makes the suite several times slower, -O2 compiles CGAL/OpenVDB markedly slower), -g0 (no
# DWARF: the CGAL translation units' debug info dominates compile and link time; reports still
# name the functions, from the symbol table), assertions on (no NDEBUG, so Eigen's bounds checks
# run too), no benchmarks (vessel-bench is not part of the suite).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
BUILD_DIR="${BUILD_DIR:-build-asan}"
JOBS="${JOBS:-$(nproc)}"
bash tools/install_packages.sh clang-14 libclang-rt-14-dev
CC="${SANITIZE_CC:-clang-14}" CXX="${SANITIZE_CXX:-clang++-14}" cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g0" \
  -DVESSEL_SANITIZE=ON -DVESSEL_BUILD_BENCHMARKS=OFF -DVESSEL_BUILD_TESTS=ON ${CMAKE_ARGS:-}
cmake --build "$BUILD_DIR" -j"$JOBS"
# Leaks are errors too. detect_stack_use_after_return stays off (the default): it doubles the
# stack use of the deep CGAL recursion. UBSan prints the stack of any report and stops.
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:strict_string_checks=1:check_initialization_order=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
# Leaks wholly inside third-party libraries (assimp's glTF importer, replayed by the fuzz
# regression test) are suppressed; see the file. Ours stay errors.
export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$PWD/tests/fuzz/lsan.supp:print_suppressions=0}"
ctest --test-dir "$BUILD_DIR" --output-on-failure -j"$JOBS" --timeout 1800
