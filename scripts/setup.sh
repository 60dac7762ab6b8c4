#!/usr/bin/env bash
# One-command set-up on a fresh Debian 12 machine: install the packages, configure and build
# (Release) into ./build, then run the example frame and print what its run file holds.
#   scripts/setup.sh            # everything
#   BUILD_DIR=... JOBS=... scripts/setup.sh
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
JOBS=${JOBS:-$(nproc)}
bash scripts/install-deps.sh
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release
cmake --build "$BUILD_DIR" -j "$JOBS"
mkdir -p out
"$BUILD_DIR"/apps/rubble run examples/frame-4x4x4.toml -o out/frame-4x4x4.h5 --force \
  --summary-json out/frame-4x4x4.json
"$BUILD_DIR"/apps/rubble info out/frame-4x4x4.h5
