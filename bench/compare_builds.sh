#!/usr/bin/env bash
# The whole `rubble run` process of two or more builds (or binaries) on the same scene,
# interleaved, REPS times each: median wall and CPU seconds per build and the ratio to the first
# (docs/PERFORMANCE.md). For compiler flags, build options and engine changes:
#
#   bench/compare_builds.sh build build-native             # build dirs or rubble binaries
#   SCENE=examples/frame-column-removal-contacts.toml T_END=0.3 THREADS=2 bench/compare_builds.sh A B
#   ARGS="--set frame.cells=[4,4,2] --set frame.alpha=0.55" bench/compare_builds.sh A B
#
# Environment: SCENE (examples/frame-4x4x4.toml), T_END (0.004 s: ~1,400 Gear steps of the
# elastic frame), THREADS (1), REPS (5), ARGS (more `rubble run` options).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
scene=${SCENE:-$here/examples/frame-4x4x4.toml}
t_end=${T_END:-0.004}
threads=${THREADS:-1}
reps=${REPS:-5}
read -r -a extra <<< "${ARGS:-}"
[[ $# -ge 2 ]] || { echo "usage: $0 BUILD_OR_BINARY BUILD_OR_BINARY [...]" >&2; exit 2; }
# shellcheck source=bench/rubble_binaries.sh
source "$here/bench/rubble_binaries.sh"
rubble_binaries "$@"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }

for ((r = 1; r <= reps; ++r)); do
  for i in "${!bins[@]}"; do
    /usr/bin/time -f "%e %U %S" -o "$work/t" "${bins[$i]}" run "$scene" -o "$work/out.h5" --force \
      --t-end "$t_end" --threads "$threads" -q "${extra[@]}" > /dev/null 2> "$work/err" ||
      { echo "$0: ${bins[$i]} failed:" >&2; cat "$work/err" >&2; exit 1; }
    read -r wall user sys < "$work/t"
    echo "$wall" >> "$work/wall.$i"
    awk -v u="$user" -v s="$sys" 'BEGIN {print u + s}' >> "$work/cpu.$i"
  done
done
echo "scene $(basename "$scene"), t_end $t_end s, $threads thread(s), $reps interleaved runs each;" \
  "load $(cut -d' ' -f1-3 /proc/loadavg)"
printf '%-40s %10s %10s %8s %8s\n' build "wall [s]" "cpu [s]" "wall/1st" "cpu/1st"
for i in "${!bins[@]}"; do
  w=$(median < "$work/wall.$i")
  c=$(median < "$work/cpu.$i")
  [[ $i -eq 0 ]] && { w0=$w; c0=$c; }
  printf '%-40s %10.3f %10.3f %8.3f %8.3f\n' "${bins[$i]}" "$w" "$c" \
    "$(awk -v a="$w" -v b="$w0" 'BEGIN {print a / b}')" "$(awk -v a="$c" -v b="$c0" 'BEGIN {print a / b}')"
done
