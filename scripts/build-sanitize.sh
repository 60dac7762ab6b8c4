#!/usr/bin/env bash
# Configures and builds the instrumented tree of docs/RELIABILITY.md 7 with clang-14:
# AddressSanitizer + UndefinedBehaviorSanitizer (every report fatal) and libFuzzer coverage on
# the engine, the reduced engine suite (rubble_engine_sanitize_tests) and the two fuzz targets
# (rubble_fuzz_scene, rubble_fuzz_run_file). Run by ctest's sanitize_build (the fixture of the
# sanitize and fuzz labels) into BUILD/sanitize; by hand:
#   scripts/build-sanitize.sh [DIR]      # default build/sanitize; JOBS=N to set -j
# -O1 keeps the sanitized tests quick to build and to run; -g1 gives the reports file:line.
set -euo pipefail
SRC=$(cd "$(dirname "$0")/.." && pwd)
OUT=${1:-$SRC/build/sanitize}
JOBS=${JOBS:-$(nproc)}
CC=${RUBBLE_SANITIZE_CC:-clang-14}
CXX=${RUBBLE_SANITIZE_CXX:-clang++-14}
if ! command -v "$CXX" >/dev/null; then
  echo "build-sanitize: $CXX not found: install clang-14 libclang-rt-14-dev libomp-14-dev" \
       "(scripts/install-deps.sh)" >&2
  exit 1
fi
mkdir -p "$OUT"
cmake -S "$SRC" -B "$OUT" -DCMAKE_C_COMPILER="$CC" -DCMAKE_CXX_COMPILER="$CXX" \
  -DCMAKE_BUILD_TYPE=Sanitize -DCMAKE_CXX_FLAGS_SANITIZE="-O1 -g1" -DCMAKE_C_FLAGS_SANITIZE="-O1 -g1" \
  -DRUBBLE_SANITIZE=ON -DRUBBLE_FUZZ=ON -DRUBBLE_SANITIZE_CHECKS=OFF -DRUBBLE_WITH_RENDER=OFF \
  -DRUBBLE_BUILD_BENCH=OFF -DRUBBLE_WITH_PYTHON=OFF -DRUBBLE_WITH_MPI=OFF >"$OUT/configure.log" 2>&1 ||
  { cat "$OUT/configure.log"; exit 1; }
cmake --build "$OUT" -j "$JOBS" --target rubble_engine_sanitize_tests rubble_fuzz_scene \
  rubble_fuzz_run_file
