#!/usr/bin/env bash
# Sets everything up and runs the main job: generate the paper's artificial vessel, prep it into a
# package, inspect the package, and run its default scene with the speed/error report.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
export CMAKE_ARGS="${CMAKE_ARGS:--DVESSEL_BUILD_TESTS=OFF}"
source tools/setup.sh
BIN="${BUILD_DIR:-build}/tools"
OUT="${OUT:-out}"
mkdir -p "$OUT"
"$BIN/vessel-datasets" write paper-artificial -o "$OUT/artificial.stl"
# --keep-surface keeps the paper vessel's 1,142 surface points as the simulation surface.
"$BIN/vessel-prep" "$OUT/artificial.stl" -o "$OUT/artificial.vpkg" --keep-surface --tet-size 1.2 --report "$OUT/artificial-prep.json"
"$BIN/vessel-inspect" "$OUT/artificial.vpkg" --export "$OUT/artificial-vtk" --svg "$OUT/artificial.svg"
# Its default scene (GF(200) press and release, LF(10) poke) with every model: speed against error.
"$BIN/vessel-run" "$OUT/artificial.vpkg" --json "$OUT/artificial-run.json"
echo "outputs in $OUT/"
