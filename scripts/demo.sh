#!/usr/bin/env bash
# The demo that scripts/setup.sh ends with: the toolkit's main job on a small frame, run, analysed
# and rendered. examples/demo-collapse.toml (a 2x2x2 RC frame, brittle, contacts on) is
# equilibrated, a ground-storey column is removed and the collapse runs to rest; then
#   out/demo/demo.h5 (+ .xmf)     the run file          out/demo/run.json     rubble run's summary
#   out/demo/report.json          rubble analyze        out/demo/plots/*.png  the analysis plots
#   out/demo/collapse.mp4         the movie (rubble render --movie)
# Reruns overwrite (--force). Needs a build (scripts/setup.sh makes one).
#   scripts/demo.sh                     # BUILD_DIR=build, OUT_DIR=out/demo
#   BUILD_DIR=... OUT_DIR=... scripts/demo.sh
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
OUT_DIR=${OUT_DIR:-out/demo}
RUBBLE="$BUILD_DIR"/apps/rubble
if [ ! -x "$RUBBLE" ]; then
  echo "demo: $RUBBLE not found: build first (scripts/setup.sh)" >&2
  exit 2
fi
mkdir -p "$OUT_DIR"
start=$(date +%s)

echo "demo: 1/3 rubble run examples/demo-collapse.toml (equilibrium, column removal, collapse to rest)"
"$RUBBLE" run examples/demo-collapse.toml -o "$OUT_DIR"/demo.h5 --force -q \
  --summary-json "$OUT_DIR"/run.json
end_phase=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["end_phase"])' \
  "$OUT_DIR"/run.json)
if [ "$end_phase" != "rest" ]; then
  echo "demo: the run ended in phase '$end_phase', not 'rest' ($OUT_DIR/run.json)" >&2
  exit 1
fi

echo "demo: 2/3 rubble analyze (fragments, demolition ratio, energy)"
"$RUBBLE" analyze "$OUT_DIR"/demo.h5 --json "$OUT_DIR"/report.json --plots "$OUT_DIR"/plots

echo "demo: 3/3 rubble render (MP4)"
"$RUBBLE" render "$OUT_DIR"/demo.h5 --movie "$OUT_DIR"/collapse.mp4 --size 960x540 --fps 30
collapse=$(python3 -c 'import json, sys; c = json.load(open(sys.argv[1]))
print(c["classification"]["collapse"], "collapse, DR =", c["demolition"]["dr"])' "$OUT_DIR"/report.json)

echo "demo: done in $(($(date +%s) - start)) s: $collapse"
echo "  movie:  $OUT_DIR/collapse.mp4"
echo "  plots:  $OUT_DIR/plots/ (demolition_ratio.png, energy.png, mass_distribution.png, debris_map.png)"
echo "  report: $OUT_DIR/report.json (run summary: $OUT_DIR/run.json; run file: $OUT_DIR/demo.h5)"
