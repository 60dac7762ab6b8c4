#!/usr/bin/env bash
# Contact throughput of rubble and LAMMPS on the same spheres, run in the same session,
# interleaved, with the ratio (docs/performance/contacts.md). Two modes:
#   settled: the settled block of contact_bench, its inner loop against LAMMPS' loop time;
#   lattice: an unsettled simple cubic lattice pile compressing under gravity
#            (bench/make_lattice_pile.py), the whole `rubble run` process against the whole
#            `lmp` process, both pinned to the same cores (taskset), as a user runs them.
#
#   bench/run_contact_comparison.sh [BUILD_DIR]      (default build-contact)
#
# Environment: MODES ("settled lattice"), SIZES (settled: "10000 50000 100000"), EDGES
# (lattice: spheres per edge, "22 27 37 47" = 10,648 / 19,683 / 50,653 / 103,823 spheres),
# THREADS ("1 2"), REPS (5), STEPS (settled: 300 timed; lattice: LATTICE_STEPS 2000 at
# LATTICE_DT 1e-5 s), LMP (lmp), MPIRUN (mpirun).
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
modes=${MODES:-settled lattice}
sizes=${SIZES:-10000 50000 100000}
edges=${EDGES:-22 27 37 47}
lattice_steps=${LATTICE_STEPS:-2000}
lattice_dt=${LATTICE_DT:-1e-5}
threads=${THREADS:-1 2}
reps=${REPS:-5}
steps=${STEPS:-300}
lmp=${LMP:-lmp}
mpirun=${MPIRUN:-mpirun}
rubble=$build/apps/rubble
[[ $modes != *settled* || -x $bench ]] || { echo "no $bench: build the contact_bench target first" >&2; exit 2; }
[[ $modes != *lattice* || -x $rubble ]] || { echo "no $rubble: build the rubble target first" >&2; exit 2; }
command -v "$lmp" > /dev/null || { echo "no LAMMPS ($lmp): apt-get install -y lammps" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

median() { python3 -c 'import sys, statistics; print(statistics.median(float(x) for x in sys.argv[1:]))' "$@"; }

cores_for() { seq -s, 0 $(($1 - 1)); }  # threads -> the cores both codes are pinned to
lmp_cmd() {  # ranks input data dt steps [cores]: runs LAMMPS (pinned to cores if given), its
             # log in $work/lammps.log
  local cmd=("$lmp" -in "$2" -var data "$3" -var dt "$4" -var steps "$5" -log "$work/lammps.log"
             -screen none)
  local pin=()
  [[ -n ${6:-} ]] && pin=(taskset -c "$6")
  if [[ $1 -gt 1 ]]; then
    "${pin[@]}" "$mpirun" --allow-run-as-root --oversubscribe -np "$1" "${cmd[@]}" > /dev/null
  elif [[ ${#pin[@]} -gt 0 ]]; then
    OMP_NUM_THREADS=1 "${pin[@]}" "${cmd[@]}" > /dev/null
  else
    "${cmd[@]}" > /dev/null
  fi
}

echo "load average: $(cut -d' ' -f1-3 /proc/loadavg); $(nproc) cores"
if [[ $modes == *settled* ]]; then
echo "== settled block: inner loops (contact_bench --run against LAMMPS' loop time)"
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
      lmp_cmd "$t" "$here/lammps/pile.in" "$work/pile.data" "$dt" "$steps"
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
fi

if [[ $modes == *lattice* ]]; then
echo "== unsettled lattice pile: whole processes, $lattice_steps steps at dt $lattice_dt s"
printf '%-8s %-8s %-10s %-10s %-10s %-8s %s\n' N threads rubble_s loop_s lammps_s ratio \
  "rubble steps"
for e in $edges; do
  python3 "$here/make_lattice_pile.py" "$e" --toml "$work/lattice.toml" --lammps "$work/lattice.data" \
    --dt "$lattice_dt" --steps "$lattice_steps"
  atoms=$((e * e * e))
  for t in $threads; do
    ours=() loops=() theirs=() ratios=() info=""
    for ((r = 0; r < reps; ++r)); do
      start=$(date +%s.%N)
      taskset -c "$(cores_for "$t")" "$rubble" run "$work/lattice.toml" -o "$work/lattice.h5" \
        --force -q --threads "$t" --summary-json "$work/lattice.json" > /dev/null 2> "$work/rubble.err" ||
        { cat "$work/rubble.err" >&2; exit 1; }
      mid=$(date +%s.%N)
      lmp_cmd "$t" "$here/lammps/lattice.in" "$work/lattice.data" "$lattice_dt" "$lattice_steps" \
        "$(cores_for "$t")"
      end=$(date +%s.%N)
      a=$(python3 -c "print($mid - $start)") b=$(python3 -c "print($end - $mid)")
      ours+=("$a") theirs+=("$b") ratios+=("$(python3 -c "print($b / $a)")")
      loops+=("$(python3 -c "import json; print(json.load(open('$work/lattice.json'))['wall_time_s'])")")
      info=$(python3 -c "import json; print(json.load(open('$work/lattice.json'))['steps'])")
    done
    printf '%-8s %-8s %-10.4g %-10.4g %-10.4g %-8.3f %s\n' "$atoms" "$t" "$(median "${ours[@]}")" \
      "$(median "${loops[@]}")" "$(median "${theirs[@]}")" "$(median "${ratios[@]}")" "$info"
  done
done
echo "(wall seconds of the whole process, medians of $reps interleaved runs; loop_s = rubble's run"
echo " loop, its summary's wall_time_s; ratio = median of LAMMPS/rubble per repetition, > 1: rubble faster)"
fi
