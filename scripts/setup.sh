#!/usr/bin/env bash
# One-command set-up on a fresh Debian 12 machine: install the packages, configure and build
# (Release) into ./build, then run the demo (scripts/demo.sh): a column removal with collisions
# on a small frame (examples/demo-collapse.toml), run to rest, analysed and rendered into
# out/demo/ (collapse.mp4, plots/*.png, report.json), in well under a minute after the build.
#   scripts/setup.sh            # everything
#   BUILD_DIR=... JOBS=... scripts/setup.sh
#   scripts/demo.sh             # the demo alone, once built
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
JOBS=${JOBS:-$(nproc)}
bash scripts/install-deps.sh
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release
cmake --build "$BUILD_DIR" -j "$JOBS"
BUILD_DIR="$BUILD_DIR" bash scripts/demo.sh
