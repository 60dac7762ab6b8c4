#!/usr/bin/env bash
# Contact throughput of rubble and LAMMPS on the same settled block of spheres, run in the same
# session, interleaved, with the ratio (docs/PERFORMANCE.md, "Contacts").
#
#   bench/run_contact_comparison.sh [BUILD_DIR]      (default build-contact)
#
# Environment: SIZES (default "10000 50000 100000"), THREADS ("1 2"), REPS (5), STEPS (300),
# LMP (lmp), MPIRUN (mpirun).
# Both codes read the same positions (contact_bench --lammps-data), use the same dt
# (contact_bench --dt), skin (0.025 m) and step counts: 200 warm-up steps, then STEPS timed.
# rubble: `contact_bench --run N STEPS THREADS` (velocity Verlet, the paper's contact law, T
# OpenMP threads). LAMMPS: bench/lammps/pile.in (gran/hertz/history, wall/gran, nve/sphere,
# gravity; T MPI ranks). Each repetition runs rubble then LAMMPS, so both see the same machine
# load; the table gives medians over REPS of million particle-steps per wall second, and of the
# per-repetition ratio.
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

echo "load average: $(cut -d' ' -f1-3 /proc/loadavg); $(nproc) cores"
printf '%-8s %-8s %-12s %-12s %-8s %-10s %s\n' N threads rubble_Mps lammps_Mps ratio contacts \
  "lammps pair/neigh/modify %"
for n in $sizes; do
  "$bench" --lammps-data "$n" "$work/pile.data" > /dev/null
  dt=$("$bench" --dt "$n")
  atoms=$(awk '/ atoms$/ {print $1; exit}' "$work/pile.data")
  for t in $threads; do
    ours=() theirs=() ratios=() split="" contacts=""
    for ((r = 0; r < reps; ++r)); do
      line=$("$bench" --run "$n" "$steps" "$t")
      wall=$(awk '{print $1}' <<< "$line")
      contacts=$(awk '{print $9}' <<< "$line")
      cmd=("$lmp" -in "$here/lammps/pile.in" -var data "$work/pile.data" -var dt "$dt"
           -var steps "$steps" -log "$work/lammps.log" -screen none)
      if [[ $t -gt 1 ]]; then
        "$mpirun" --allow-run-as-root --oversubscribe -np "$t" "${cmd[@]}" > /dev/null
      else
        "${cmd[@]}" > /dev/null
      fi
      loop=$(awk '/^Loop time of/ {t = $4} END {print t}' "$work/lammps.log")
      split=$(awk '/^(Pair|Neigh|Modify) +\|/ {p[$1] = $NF} END {printf "%s/%s/%s", p["Pair"], p["Neigh"], p["Modify"]}' "$work/lammps.log")
      a=$(python3 -c "print($atoms * $steps / $wall / 1e6)")
      b=$(python3 -c "print($atoms * $steps / $loop / 1e6)")
      ours+=("$a") theirs+=("$b") ratios+=("$(python3 -c "print($a / $b)")")
    done
    printf '%-8s %-8s %-12.4g %-12.4g %-8.3f %-10s %s\n' "$atoms" "$t" "$(median "${ours[@]}")" \
      "$(median "${theirs[@]}")" "$(median "${ratios[@]}")" "$contacts" "$split"
  done
done
echo "(Mps = million particle-steps per wall second; medians of $reps interleaved runs;"
echo " ratio = median of rubble/LAMMPS per repetition, > 1: rubble faster)"
