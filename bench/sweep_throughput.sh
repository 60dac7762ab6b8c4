#!/usr/bin/env bash
# Sweep throughput: runs per hour of a bisection and of an ensemble grid, whole `rubble sweep`
# processes, with the runs' threads pinned to 1 and with threads = "auto" (rubble sweep gives
# a run the cores the running points leave), interleaved, REPS times; the median runs/hour of
# each and the ratio auto / 1 (docs/PERFORMANCE.md, "Sweeps").
#
#   bench/sweep_throughput.sh build                # a build dir or a rubble binary
#   CELLS='[3, 3, 2]' REPS=5 bench/sweep_throughput.sh build
#
# The sweeps: the column-removal frame with contacts (examples/frame-column-removal-contacts.toml)
# reduced to CELLS (default [2, 2, 2]) and T_END (1.5 s) of simulated time; the bisection of
# alpha_c,D at beta = 0.2 (tolerance 0.05, about 6 runs, one after another), and an ensemble
# grid of 4 alphas x 2 members at beta = 0.2 (8 runs). JOBS (default: the cores) runs at once.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
cells=${CELLS:-[2, 2, 2]}
t_end=${T_END:-1.5}
reps=${REPS:-3}
jobs=${JOBS:-$(nproc)}
[[ $# -eq 1 ]] || { echo "usage: $0 BUILD_OR_BINARY" >&2; exit 2; }
# shellcheck source=bench/rubble_binaries.sh
source "$here/bench/rubble_binaries.sh"
rubble_binaries "$1"
bin=${bins[0]}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }

common="base = \"$here/examples/frame-column-removal-contacts.toml\"
[set]
\"frame.cells\" = $cells
\"simulation.t_end\" = $t_end
\"protocol.quiet_duration\" = 0.5"
write() {  # NAME THREADS BODY
  printf 'threads = %s\n%s\n%s\n' "$2" "$common" "$3" > "$work/$1.toml"
}
bisection='"frame.beta" = 0.2
[boundary]
key = "frame.alpha"
tolerance = 0.05
find = ["alpha_c_D"]
[boundary.bracket]
alpha_c_D = [0.4, 1.2]'
grid='[grid]
"frame.alpha" = [0.5, 0.6, 0.7, 0.8]
"frame.beta" = [0.2]
[ensemble]
members = 2
perturbation = 1e-3'
write bisection-1 1 "$bisection"
write bisection-auto '"auto"' "$bisection"
write grid-1 1 "$grid"
write grid-auto '"auto"' "$grid"

for ((r = 1; r <= reps; ++r)); do
  for s in bisection-1 bisection-auto grid-1 grid-auto; do
    rm -rf "$work/out"
    start=$(date +%s.%N)
    "$bin" sweep "$work/$s.toml" -o "$work/out" --jobs "$jobs" --no-plots -q > /dev/null 2> "$work/err" ||
      { echo "$0: the $s sweep failed:" >&2; cat "$work/err" >&2; exit 1; }
    end=$(date +%s.%N)
    runs=$(($(wc -l < "$work/out/table.csv") - 1))
    rate=$(awk -v n="$runs" -v a="$start" -v b="$end" 'BEGIN { print n * 3600 / (b - a) }')
    echo "$rate" >> "$work/rate.$s"
    printf 'round %d  %-15s %3d runs  %7.1f s  %7.0f runs/h\n' "$r" "$s" "$runs" \
      "$(awk -v a="$start" -v b="$end" 'BEGIN { print b - a }')" "$rate"
  done
done
echo "cells $cells, t_end $t_end s, --jobs $jobs, $reps interleaved rounds; load $(cut -d' ' -f1-3 /proc/loadavg)"
for kind in bisection grid; do
  one=$(median < "$work/rate.$kind-1")
  auto=$(median < "$work/rate.$kind-auto")
  printf '%-10s threads 1: %7.0f runs/h   auto: %7.0f runs/h   auto / 1: %.2f\n' "$kind" "$one" \
    "$auto" "$(awk -v a="$auto" -v b="$one" 'BEGIN { print a / b }')"
done
