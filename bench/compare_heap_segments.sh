#!/usr/bin/env bash
# Steps per second of two or more builds (or binaries) in the collapse's heap, the phase where
# the example spends most of its time: each resumes a copy of one checkpoint of
# examples/frame-column-removal-contacts.toml under rotation_threshold = "exact", where it
# collapses totally (t ~ 4.9 s: the debris on the ground, ~26,000 intact elements, ~40,000
# listed contact pairs; under the default "table" it is at rest at t = 1.99 s) for SECS seconds of wall time, interleaved,
# REPS times; steps over wall time from the summary JSON (a run interrupted with SIGINT stops
# at the end of its current chunk of steps, and both numbers refer to that point). Median per
# build and its ratio to the first (docs/PERFORMANCE.md).
#
#   bench/compare_heap_segments.sh build /path/to/old/rubble
#   CHECKPOINT=late.h5 THREADS=1 SECS=30 REPS=5 bench/compare_heap_segments.sh A B
#
# Environment: CHECKPOINT (a run file of the example with a checkpoint; default: made by the
# first build into $WORK/heap.h5, which takes ~5 min on 2 cores, and kept for the next call),
# WORK (bench-heap: where it is kept), T_HEAP (4.88 s: the time at which it is made), THREADS (2),
# SECS (25), REPS (3). The builds must read the checkpoint (the same run-file format).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
threads=${THREADS:-2}
secs=${SECS:-25}
reps=${REPS:-3}
t_heap=${T_HEAP:-4.88}
work=${WORK:-bench-heap}
scene=$here/examples/frame-column-removal-contacts.toml
reading=(--set 'plasticity.rotation_threshold="exact"')
[[ $# -ge 2 ]] || { echo "usage: $0 BUILD_OR_BINARY BUILD_OR_BINARY [...]" >&2; exit 2; }
# shellcheck source=bench/rubble_binaries.sh
source "$here/bench/rubble_binaries.sh"
rubble_binaries "$@"
mkdir -p "$work"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
steps_per_s() {  # summary JSON -> steps since the resume / wall seconds
  python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); print((d["steps"] - (d.get("resumed_at_step") or 0)) / d["wall_time_s"])' "$1"
}

checkpoint=${CHECKPOINT:-$work/heap.h5}
if [[ ! -f $checkpoint ]]; then
  echo "making the heap checkpoint $checkpoint (the example to t >= $t_heap s)" >&2
  log=$tmp/make.log
  "${bins[0]}" run "$scene" "${reading[@]}" -o "$checkpoint" --threads "$threads" --checkpoint-interval 30 \
    2> >(stdbuf -o0 tr '\r' '\n' > "$log") &
  pid=$!
  while kill -0 "$pid" 2> /dev/null; do
    sleep 1
    t=$(grep -o 'progress: t = [0-9.e+-]*' "$log" | tail -1 | awk '{print $4}' || true)
    if [[ -n $t ]] && awk -v t="$t" -v h="$t_heap" 'BEGIN { exit !(t >= h) }'; then
      kill -INT "$pid"
      break
    fi
  done
  wait "$pid" || { echo "$0: making the checkpoint failed (see $log)" >&2; exit 1; }
fi

for ((r = 1; r <= reps; ++r)); do
  for i in "${!bins[@]}"; do
    cp "$checkpoint" "$tmp/seg.h5"
    rc=0
    timeout -s INT "$secs" "${bins[$i]}" run "$scene" "${reading[@]}" -o "$tmp/seg.h5" --resume \
      --threads "$threads" -q --summary-json "$tmp/seg.json" > /dev/null 2> "$tmp/err" || rc=$?
    if [[ ! -s $tmp/seg.json ]]; then
      echo "$0: ${bins[$i]} gave no summary (exit $rc): $(head -c 300 "$tmp/err")" >&2
      exit 1
    fi
    rate=$(steps_per_s "$tmp/seg.json")
    echo "$rate" >> "$tmp/rate.$i"
    printf 'round %d  %-40s %8.1f steps/s\n' "$r" "${bins[$i]}" "$rate"
    rm -f "$tmp/seg.json"
  done
done
base=$(median < "$tmp/rate.0")
echo "median steps/s over $reps rounds of ${secs} s, $threads thread(s), ratio to the first:"
for i in "${!bins[@]}"; do
  m=$(median < "$tmp/rate.$i")
  printf '  %-40s %8.1f  %.3f\n' "${bins[$i]}" "$m" "$(awk -v a="$m" -v b="$base" 'BEGIN { print a / b }')"
done
