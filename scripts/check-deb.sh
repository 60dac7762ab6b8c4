#!/usr/bin/env bash
# The Debian package end to end (docs/install.md, "Debian package"), on a built tree:
#   1. `cpack -G DEB` in BUILD makes rubble_VERSION_ARCH.deb;
#   2. its Depends name every package dpkg-shlibdeps finds the packaged binaries linking;
#   3. `apt-get install ./rubble_*.deb`; then, with no build tree on any path: `rubble --version`,
#      `python3 -c "import rubble"` (from /usr/lib/python3*), the demo from
#      /usr/share/rubble/examples (run to rest, analyze, render a frame) and the downstream
#      project built against /usr (find_package with no CMAKE_PREFIX_PATH) and run, its
#      physics-only program (rubble::physics) loading no library of the scene or run files;
#   4. `apt-get remove rubble`, and none of its files is left.
#   scripts/check-deb.sh [BUILD]          # BUILD: build (default); needs root or sudo
# It refuses to start when a package named rubble is installed already (step 4 would remove it).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=$(cd "${1:-build}" && pwd)
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
if dpkg-query -W -f='${Status}' rubble 2>/dev/null | grep -q "ok installed"; then
  echo "check-deb: a package rubble is installed already; remove it first" >&2
  exit 2
fi
start=$(date +%s)
work=$(mktemp -d)
installed=0
cleanup() {
  if [ "$installed" = 1 ]; then $SUDO apt-get remove -y -qq rubble > /dev/null || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "check-deb: FAIL: $*" >&2; exit 1; }

echo "check-deb: 1/4 cpack -G DEB"
rm -f "$BUILD_DIR"/rubble_*.deb
(cd "$BUILD_DIR" && cpack -G DEB > "$work/cpack.log") || { cat "$work/cpack.log"; fail "cpack"; }
deb=$(ls "$BUILD_DIR"/rubble_*.deb)
echo "check-deb: $deb, $(du -h "$deb" | cut -f1)"

echo "check-deb: 2/4 Depends against dpkg-shlibdeps"
depends=$(dpkg-deb -f "$deb" Depends)
mkdir -p "$work/root" "$work/shlibs/debian"
dpkg-deb -x "$deb" "$work/root"
printf 'Source: rubble\n\nPackage: rubble\nArchitecture: any\n' > "$work/shlibs/debian/control"
args=()
while read -r f; do args+=("-e$f"); done < <(find "$work/root" -type f \( -name rubble -o -name '*.so*' \))
# Its own libraries (librubble_*.so.*) are in the package: -l finds them there, and they name
# no other package.
needed=$(cd "$work/shlibs" && dpkg-shlibdeps -O --ignore-missing-info -l"$work/root/usr/lib" \
  -l"$work/root/usr/lib/$(dpkg-architecture -qDEB_HOST_MULTIARCH)" "${args[@]}" 2>/dev/null \
  | sed -n 's/^shlibs:Depends=//p' | tr ',' '\n' | sed 's/(.*//; s/ //g' | grep -v '^$' | sort -u)
for p in $needed; do
  echo "$depends" | tr ',' '\n' | sed 's/(.*//; s/ //g' | grep -qx "$p" \
    || fail "the binaries link $p, which Depends ($depends) does not name"
done
echo "check-deb: Depends: $depends"

echo "check-deb: 3/4 apt-get install, then the installed package alone"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get install -y -qq --no-install-recommends "$deb" > "$work/apt.log" \
  || { cat "$work/apt.log"; fail "apt-get install"; }
installed=1
cd "$work"
[ "$(command -v rubble)" = /usr/bin/rubble ] || fail "rubble on PATH is $(command -v rubble), not /usr/bin/rubble"
env -u LD_LIBRARY_PATH /usr/bin/rubble --version
env -u PYTHONPATH PYTHONNOUSERSITE=1 /usr/bin/python3 -c 'import rubble, sys
assert rubble.__file__.startswith("/usr/lib/python3"), rubble.__file__
print("python3: import rubble", rubble.__version__, "from", rubble.__file__)'
examples=/usr/share/rubble/examples
rubble run $examples/demo-collapse.toml -o demo.h5 -q --summary-json run.json
python3 -c 'import json, sys; p = json.load(open("run.json"))["end_phase"]
sys.exit(0 if p == "rest" else "the demo ended in phase " + p)'
rubble analyze demo.h5 --json report.json > /dev/null
python3 -c 'import json; r = json.load(open("report.json"))
print("demo:", r["classification"]["collapse"], "collapse, DR =", r["demolition"]["dr"])'
rubble render demo.h5 --out frames --frames 0 --size 320x180 > /dev/null
[ -n "$(ls frames/*.png 2>/dev/null)" ] || fail "rubble render wrote no PNG"
cmake -S $examples/downstream -B downstream -DCMAKE_BUILD_TYPE=Release > downstream.log \
  && cmake --build downstream >> downstream.log || { cat downstream.log; fail "downstream build"; }
grep -q "^rubble_DIR:PATH=/usr/lib" downstream/CMakeCache.txt || fail "downstream found another rubble"
downstream/downstream $examples/demo-collapse.toml | grep '^total '
# The physics alone (rubble::physics): it loads nothing of the scene or run files.
downstream/downstream_physics
if ldd downstream/downstream_physics | grep -E 'hdf5|toml|deflate|rubble_(scene|run)'; then
  fail "downstream_physics loads the libraries above, which the physics must not need"
fi

echo "check-deb: 4/4 apt-get remove"
files=$(dpkg -L rubble | while read -r f; do [ -f "$f" ] && echo "$f"; done)
$SUDO apt-get remove -y -qq rubble > /dev/null
installed=0
for f in $files; do [ ! -e "$f" ] || fail "$f is left after apt-get remove"; done
[ ! -e /usr/bin/rubble ] || fail "/usr/bin/rubble is left"
echo "check-deb: passed in $(( $(date +%s) - start )) s ($(echo "$files" | wc -w) files installed and removed)"
