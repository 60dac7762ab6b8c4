#!/usr/bin/env bash
# Contact throughput of rubble and LAMMPS on the same settled block of spheres, run in the same
# session, with the ratio (docs/PERFORMANCE.md, "Contacts").
#
#   bench/run_contact_comparison.sh [BUILD_DIR]      (default build-contact)
#
# Environment: SIZES (default "10000 50000 100000"), THREADS ("1 2"), REPS (5), STEPS (300,
# LAMMPS steps per run after its 200 warm-up steps), LMP (lmp), MPIRUN (mpirun).
# rubble: contact_bench PileSteps/<N>/<threads> (velocity Verlet, the paper's contact law),
# median of REPS repetitions of the wall-clock rate. LAMMPS: bench/lammps/pile.in
# (gran/hertz/history, wall/gran, nve/sphere; 1 thread = serial run, T threads = T MPI ranks),
# median of REPS runs of atoms x steps / "Loop time". Both read the same positions
# (contact_bench --lammps-data) and use the same dt (contact_bench --dt) and skin.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
build=${1:-build-contact}
bench=$build/bench/contact_bench
sizes=${SIZES:-10000 50000 100000}
threads=${THREADS:-1 2}
reps=${REPS:-5}
steps=${STEPS:-300}
lmp=${LMP:-lmp}
mpirun=${MPIRUN:-mpirun}
[[ -x $bench ]] || { echo "no $bench: build the contact_bench target first" >&2; exit 2; }
command -v "$lmp" > /dev/null || { echo "no LAMMPS ($lmp): apt-get install -y lammps" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

median() { python3 -c 'import sys, statistics; print(statistics.median(float(x) for x in sys.argv[1:]))' "$@"; }

printf '%-8s %-8s %-16s %-16s %-8s %s\n' N threads rubble_Mps lammps_Mps ratio "lammps pair/neigh/modify %"
for n in $sizes; do
  "$bench" --lammps-data "$n" "$work/pile.data" > /dev/null
  dt=$("$bench" --dt "$n")
  atoms=$(awk '/ atoms$/ {print $1; exit}' "$work/pile.data")
  for t in $threads; do
    "$bench" --benchmark_filter="^PileSteps/N:$n/threads:$t/" --benchmark_repetitions="$reps" \
      --benchmark_format=json --benchmark_min_time=1 > "$work/rubble.json" 2> /dev/null
    rubble=$(python3 - "$work/rubble.json" <<'EOF'
import json, statistics, sys
runs = [b for b in json.load(open(sys.argv[1]))["benchmarks"] if b.get("run_type") == "iteration"]
print(statistics.median(b["particle_steps"] for b in runs) / 1e6)
EOF
)
    rates=() split=""
    for ((r = 0; r < reps; ++r)); do
      cmd=("$lmp" -in "$here/lammps/pile.in" -var data "$work/pile.data" -var dt "$dt"
           -var steps "$steps" -log "$work/lammps.log" -screen none)
      if [[ $t -gt 1 ]]; then
        "$mpirun" --allow-run-as-root --oversubscribe -np "$t" "${cmd[@]}" > /dev/null
      else
        "${cmd[@]}" > /dev/null
      fi
      loop=$(awk '/^Loop time of/ {t = $4} END {print t}' "$work/lammps.log")
      rates+=("$(python3 -c "print($atoms * $steps / $loop / 1e6)")")
      split=$(awk '/^(Pair|Neigh|Modify) +\|/ {p[$1] = $NF} END {printf "%s/%s/%s", p["Pair"], p["Neigh"], p["Modify"]}' "$work/lammps.log")
    done
    lammps=$(median "${rates[@]}")
    ratio=$(python3 -c "print(round($rubble / $lammps, 3))")
    printf '%-8s %-8s %-16.4g %-16.4g %-8s %s\n' "$atoms" "$t" "$rubble" "$lammps" "$ratio" "$split"
  done
done
echo "(Mps = million particle-steps per wall second, medians of $reps; ratio > 1: rubble faster)"
