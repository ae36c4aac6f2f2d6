#!/usr/bin/env bash
# Builds the libFuzzer targets with Debian's clang 14 and runs each for SECONDS seconds
# (issue 6: "CI runs each target for 60 seconds").
#   [FUZZ_PARALLEL=1] tools/fuzz.sh [SECONDS] [TARGET...]   TARGET in: package mesh tet_mesh (default: all)
# Installs clang-14 and libclang-rt-14-dev (libFuzzer and the sanitizer runtimes for clang)
# with apt-get unless VESSEL_SKIP_APT=1; the other packages come from tools/setup.sh.
# Build dir: build-fuzz (override with FUZZ_BUILD_DIR). Only the readers under test are compiled
# (tests/fuzz/fuzz.cmake): never CGAL Mesh_3 or OpenVDB. New interesting inputs go to
# $FUZZ_BUILD_DIR/corpus/<target>/ (the committed seeds in tests/fuzz/corpus/ are read only);
# a crashing input is written to $FUZZ_BUILD_DIR/findings/<target>/ and the script exits
# non-zero. Once fixed, copy it to tests/fuzz/regressions/<target>/ (replayed by the
# fuzz_<target>_regression_test of the normal suite).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
SECONDS_PER_TARGET="${1:-60}"
shift || true
TARGETS=("$@")
[ ${#TARGETS[@]} -eq 0 ] && TARGETS=(package mesh tet_mesh)
BUILD="${FUZZ_BUILD_DIR:-build-fuzz}"
JOBS="${JOBS:-$(nproc)}"

bash tools/install_packages.sh clang-14 libclang-rt-14-dev

SAN="-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g -O1"
cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_COMPILER=clang++-14 -DCMAKE_CXX_FLAGS="$SAN" \
  -DVESSEL_FUZZ=ON -DVESSEL_BUILD_TESTS=ON -DVESSEL_BUILD_PREP=OFF -DVESSEL_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build "$BUILD" -j"$JOBS" --target $(printf 'fuzz_%s ' "${TARGETS[@]}")

export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}"
# Third-party leaks only (see the file); ours stay findings.
export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$PWD/tests/fuzz/lsan.supp:print_suppressions=0}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
# One target: replays seeds and regressions, then fuzzes for SECONDS_PER_TARGET; its one-line
# summary goes to $BUILD/fuzz_<target>.summary.
fuzz_one() {
  local t="$1"
  mkdir -p "$BUILD/corpus/$t" "$BUILD/findings/$t"
  # -timeout: an input taking over 10 s is a hang (a finding); -rss_limit_mb: so is one
  # needing over 2 GB. Seeds and regressions are replayed first. -seed (FUZZ_SEED, default 1):
  # the same mutations in every run, so a CI finding can be reproduced here; set another seed
  # to explore further.
  local ok=1
  if ! "$BUILD/tests/fuzz_$t" "$BUILD/corpus/$t" "tests/fuzz/corpus/$t" "tests/fuzz/regressions/$t" \
      -max_total_time="$SECONDS_PER_TARGET" -seed="${FUZZ_SEED:-1}" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
      -artifact_prefix="$BUILD/findings/$t/" -print_final_stats=1 2>"$BUILD/fuzz_$t.log"; then
    echo "fuzz_$t: FINDING, see $BUILD/fuzz_$t.log and $BUILD/findings/$t/" >&2
    grep -E "ERROR|SUMMARY|Test unit written" "$BUILD/fuzz_$t.log" | head -5 >&2 || true
    ok=0
  fi
  local execs cov
  execs=$(grep -E "stat::number_of_executed_units" "$BUILD/fuzz_$t.log" | awk '{print $2}' | tail -1)
  cov=$(grep -E "^#[0-9]+.*cov:" "$BUILD/fuzz_$t.log" | tail -1 | sed -E 's/.*cov: ([0-9]+).*/\1/')
  echo "fuzz_$t: ${execs:-?} executions in ${SECONDS_PER_TARGET} s, coverage ${cov:-?} edges, corpus $(ls "$BUILD/corpus/$t" | wc -l) new inputs" \
    >"$BUILD/fuzz_$t.summary"
  [ "$ok" = 1 ]
}

# FUZZ_PARALLEL=1 (CI): every target at once, so the stage takes SECONDS_PER_TARGET of wall
# time whatever the number of targets (each gets a share of the cores: fewer executions).
status=0
if [ "${FUZZ_PARALLEL:-0}" = 1 ]; then
  pids=()
  for t in "${TARGETS[@]}"; do
    echo "== fuzz_$t for ${SECONDS_PER_TARGET}s (in parallel)"
    fuzz_one "$t" & pids+=($!)
  done
  for pid in "${pids[@]}"; do wait "$pid" || status=1; done
else
  for t in "${TARGETS[@]}"; do
    echo "== fuzz_$t for ${SECONDS_PER_TARGET}s"
    fuzz_one "$t" || status=1
  done
fi
for t in "${TARGETS[@]}"; do cat "$BUILD/fuzz_$t.summary"; done
exit $status
