#!/usr/bin/env bash
# One-command set-up on a fresh Debian 12 machine: install the packages, configure and build
# (Release) into ./build, then run the demo (scripts/demo.sh): a column removal with collisions
# on a small frame (examples/demo-collapse.toml), run to rest, analysed and rendered into
# out/demo/ (collapse.mp4, plots/*.png, report.json), in well under a minute after the build.
# The Python module is built into $BUILD_DIR/python; the set-up puts that folder on the
# interpreter's path with a .pth file in its user site-packages (an editable install: a rebuild
# is seen at once), so `python3 -c "import rubble"` works afterwards (docs/python.md).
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
# The interpreter CMake built the module for (Debian's /usr/bin/python3 on a fresh machine).
PY=$(sed -n 's/^Python3_EXECUTABLE:FILEPATH=//p' "$BUILD_DIR/CMakeCache.txt")
if [ -d "$BUILD_DIR/python/rubble" ] && [ -n "$PY" ]; then
  SITE=$("$PY" -c 'import site; print(site.getusersitepackages())')
  mkdir -p "$SITE"
  echo "$(cd "$BUILD_DIR/python" && pwd)" > "$SITE/rubble-build.pth"
  env -u PYTHONPATH "$PY" -c 'import rubble, sys
print("python:", sys.executable, "-c \"import rubble\":", rubble.__version__, "from", rubble.__file__)'
  echo "python: (the build's python/ folder is on its path through $SITE/rubble-build.pth)"
fi
