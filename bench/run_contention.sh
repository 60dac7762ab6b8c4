#!/usr/bin/env bash
# `rubble run` on 1 and 2 threads beside one competing CPU-bound process (a shared machine),
# and on a quiet one, interleaved: medians of REPS runs of the whole process (docs/PERFORMANCE.md,
# "Shared machines"). The target: with a competitor, --threads 2 is never slower than 1.
#
#   bench/run_contention.sh [BUILD_DIR]       (default build)
#
# Environment: SCENE (examples/frame-4x4x4.toml), T_END (0.004 s, ~1400 Gear steps), REPS (5),
# SPIN (unset: rubble's own default; else GOMP_SPINCOUNT for both runs, e.g. 300000 = libgomp's
# default, to compare).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-build}
rubble=$build/apps/rubble
scene=${SCENE:-$here/examples/frame-4x4x4.toml}
t_end=${T_END:-0.004}
reps=${REPS:-5}
[[ -x $rubble ]] || { echo "no $rubble: build the rubble target first" >&2; exit 2; }
work=$(mktemp -d)
competitor=""
cleanup() { [[ -n $competitor ]] && kill "$competitor" 2> /dev/null; rm -rf "$work"; }
trap cleanup EXIT
env_spin=()
[[ -n ${SPIN:-} ]] && env_spin=(env GOMP_SPINCOUNT="$SPIN")

one_run() {  # threads -> wall seconds of the whole process
  local start end
  start=$(date +%s.%N)
  "${env_spin[@]}" "$rubble" run "$scene" -o "$work/out.h5" --force --t-end "$t_end" --threads "$1" -q \
    > /dev/null 2>&1
  end=$(date +%s.%N)
  awk -v a="$start" -v b="$end" 'BEGIN {print b - a}'
}
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }

for load in quiet contended; do
  if [[ $load == contended ]]; then
    # One busy process, as a user's other job: a shell loop that never sleeps.
    bash -c 'while :; do :; done' &
    competitor=$!
    sleep 1
  fi
  : > "$work/t1"; : > "$work/t2"
  for ((r = 0; r < reps; ++r)); do
    one_run 1 >> "$work/t1"
    one_run 2 >> "$work/t2"
  done
  m1=$(median < "$work/t1"); m2=$(median < "$work/t2")
  printf "%-10s threads 1: %8.3f s   threads 2: %8.3f s   t2/t1 = %.3f   (median of %d, %s, t_end %s)\n" \
    "$load" "$m1" "$m2" "$(awk -v a="$m1" -v b="$m2" 'BEGIN {print b / a}')" "$reps" "${SPIN:+GOMP_SPINCOUNT=$SPIN}" "$t_end"
  if [[ $load == contended ]]; then kill "$competitor"; wait "$competitor" 2> /dev/null || true; competitor=""; fi
done
