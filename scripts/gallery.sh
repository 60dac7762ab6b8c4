#!/usr/bin/env bash
# The README's gallery: four stills of the demo collapse (standing after the column removal,
# first failures, mid-collapse, at rest) and the three plots of its analysis, as small PNGs in
# docs/images/. Reuses the demo's run (out/demo, scripts/demo.sh) when it is there, else runs it.
#   scripts/gallery.sh              # BUILD_DIR=build, OUT_DIR=out/demo, IMAGES=docs/images
#   FRESH=1 scripts/gallery.sh      # rerun the demo first
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
OUT_DIR=${OUT_DIR:-out/demo}
IMAGES=${IMAGES:-docs/images}
RUBBLE="$BUILD_DIR"/apps/rubble
if [ "${FRESH:-0}" = 1 ] || [ ! -f "$OUT_DIR"/report.json ] || [ ! -f "$OUT_DIR"/demo.h5 ]; then
  BUILD_DIR="$BUILD_DIR" OUT_DIR="$OUT_DIR" bash scripts/demo.sh
fi

# The four instants, as frame indices of the run file, from the analysis report (DR(t) has one
# value per frame): "standing", the last frame at or before the column removal; "first
# failures", the first frame with DR > 0 (the floors beside the removed column have broken
# away and dropped by the drop threshold), or the first frame after the first failure when DR
# stays 0; "mid-collapse", halfway between that frame and the last; "rest", the last frame.
frames=$(python3 - "$OUT_DIR"/report.json <<'EOF'
import json, sys
r = json.load(open(sys.argv[1]))
t, dr = r["dr_history"]["time"], r["dr_history"]["dr"]
t_rm = r["run"]["removal_time"]
t_ff = r["classification"]["first_failure_after_removal"]
last = len(t) - 1
standing = max((k for k in range(len(t)) if t_rm is not None and t[k] <= t_rm + 1e-9), default=0)
after = [k for k in range(len(t)) if t[k] > t_ff] if t_ff is not None else []
first = next((k for k in range(len(t)) if dr[k] > 0), after[0] if after else last)
mid = (first + last) // 2
print(standing, first, mid, last)
EOF
)
read -r -a frame <<<"$frames"
names=(standing first-failures mid-collapse rest)
echo "gallery: frames standing=${frame[0]} first-failures=${frame[1]} mid-collapse=${frame[2]}" \
  "rest=${frame[3]} of $OUT_DIR/demo.h5"

mkdir -p "$IMAGES" "$OUT_DIR"/stills
"$RUBBLE" render "$OUT_DIR"/demo.h5 --out "$OUT_DIR"/stills --size 640x360 \
  --frames "${frame[0]},${frame[1]},${frame[2]},${frame[3]}"
for i in 0 1 2 3; do
  cp "$OUT_DIR"/stills/frame_"$(printf %06d "${frame[$i]}")".png \
    "$IMAGES"/demo-$((i + 1))-"${names[$i]}".png
done
# The plots as `rubble analyze --plots` writes them (900x600, 20-50 kB each).
for plot in demolition_ratio energy mass_distribution; do
  cp "$OUT_DIR"/plots/$plot.png "$IMAGES"/demo-$plot.png
done
echo "gallery: $(du -ch "$IMAGES"/demo-*.png | tail -1 | cut -f1) in $IMAGES:"
ls -l "$IMAGES"/demo-*.png
