#!/usr/bin/env bash
# Instructions per time step of two or more builds (or binaries) on the same scene, counted by
# valgrind's callgrind inside the integrator's Step (its whole step: kinematics, laws, contacts,
# the update), one thread: the ratio to the first build and the instructions per node and step.
# Unlike wall time, the count is the same whatever else the machine does (a virtual machine's
# cores here ran the same segment 0.9-1.4x apart minute to minute, docs/PERFORMANCE.md), so a
# change of a few per cent shows in one run. It is a count, not a time: it does not see cache
# misses, latency chains or threads (a kernel in SIMD lanes may do the same instructions in
# less time), and valgrind runs no AVX-512 (a build's widest kernel on it is AVX's). Time the
# whole process too (bench/compare_builds.sh); this says which way a change goes and by how
# much of the work.
#
#   bench/count_instructions.sh build OLD_BINARY            # build dirs or rubble binaries
#   T_END=0.05 bench/count_instructions.sh A B              # the example's equilibrium phase
#   ARGS="--set frame.cells=[4,4,2] --set frame.n_column=8 --set frame.n_beam=8 \
#     --set frame.alpha=0.55" T_END=2.0 bench/count_instructions.sh A B   # a reduced collapse
#
# Environment: SCENE (examples/frame-column-removal-contacts.toml), T_END (0.02 s), ARGS (more
# `rubble run` options). The builds run at once (the counts do not depend on it), each ~10x
# slower than natively.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
scene=${SCENE:-$here/examples/frame-column-removal-contacts.toml}
t_end=${T_END:-0.02}
read -r -a extra <<< "${ARGS:-}"
[[ $# -ge 1 ]] || { echo "usage: $0 BUILD_OR_BINARY [...]" >&2; exit 2; }
command -v valgrind > /dev/null || { echo "$0: valgrind not found (Debian: apt-get install valgrind)" >&2; exit 2; }
# shellcheck source=bench/rubble_binaries.sh
source "$here/bench/rubble_binaries.sh"
rubble_binaries "$@"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

for i in "${!bins[@]}"; do
  # GOMP_SPINCOUNT set: rubble would otherwise start itself again to set it (apps/rubble/main.cpp),
  # outside valgrind.
  GOMP_SPINCOUNT=1000 valgrind --tool=callgrind --toggle-collect='rubble::*::Step(rubble::Model&)' \
    --callgrind-out-file="$work/cg.$i" "${bins[$i]}" run "$scene" -o "$work/out.$i.h5" --force \
    --t-end "$t_end" --threads 1 -q --summary-json "$work/run.$i.json" "${extra[@]}" \
    > "$work/log.$i" 2>&1 &
done
status=0
for i in "${!bins[@]}"; do
  wait -n || status=1
done
[[ $status == 0 ]] || { echo "$0: a run failed:" >&2; tail -n 5 "$work"/log.* >&2; exit 1; }

echo "scene $(basename "$scene"), t_end $t_end s, 1 thread, instructions in the integrator's steps (callgrind)"
printf '%-40s %8s %16s %12s %14s %8s\n' build steps instructions per_step per_node_step ratio
base=""
for i in "${!bins[@]}"; do
  ir=$(awk '/Collected :/ {print $NF}' "$work/log.$i")
  read -r steps nodes < <(python3 -c "
import json, sys
d = json.load(open(sys.argv[1]))
print(d['steps'], d['nodes'])" "$work/run.$i.json")
  [[ -n $ir && $ir != 0 ]] || { echo "$0: no instructions collected for ${bins[$i]}" >&2; exit 1; }
  per_step=$(awk -v a="$ir" -v s="$steps" 'BEGIN {printf "%.4g", a / s}')
  per_node=$(awk -v a="$ir" -v s="$steps" -v n="$nodes" 'BEGIN {printf "%.1f", a / s / n}')
  [[ -n $base ]] || base=$per_step
  ratio=$(awk -v a="$per_step" -v b="$base" 'BEGIN {printf "%.3f", a / b}')
  printf '%-40s %8s %16s %12s %14s %8s\n' "${bins[$i]}" "$steps" "$ir" "$per_step" "$per_node" "$ratio"
done
