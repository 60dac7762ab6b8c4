#!/usr/bin/env bash
# What sleeping ([contact] sleep_velocity) buys on a heap that settles, and what it changes:
# a loose, jittered lattice of spheres (bench/make_lattice_pile.py --gap --jitter) falls,
# rearranges and comes to rest under the spring friction law; the whole `rubble run` process
# with sleeping off and on, interleaved, the same scene, steps and threads
# (docs/performance/contacts.md, "Sleeping spheres"). Prints each run's wall time, the medians
# and their ratio, and the final states against each other (python/rubble's RunFile): the
# largest and mean distance of a sphere between the two, the mean height, the contacts' elastic
# energy, the spheres asleep at the end. A heap is chaotic, so the same distances are printed for
# a reference pair: the awake run against itself at dt x (1 + 1e-6) (the spread of trajectories
# that differ by round-off).
#
#   bench/run_sleeping.sh [BUILD_DIR]      (default build)
#
# Environment: EDGE (spheres per edge, 22 = 10,648), T_END (s, 1.0), DT (1e-5), REPS (3),
# THREADS (1), SLEEP (sleep_velocity, m/s, 1e-3), SLEEP_TIME (s, 0.1), GAP (m, 0.02),
# JITTER (m, 0.01); SCENE (a scene file to run instead of the generated pile, e.g.
# examples/sphere-pile.toml; its own t_end and dt).
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
build=${1:-build}
rubble=$build/apps/rubble
edge=${EDGE:-22}
t_end=${T_END:-1.0}
dt=${DT:-1e-5}
reps=${REPS:-3}
threads=${THREADS:-1}
sleep_v=${SLEEP:-1e-3}
sleep_t=${SLEEP_TIME:-0.1}
gap=${GAP:-0.02}
jitter=${JITTER:-0.01}
[[ -x $rubble ]] || { echo "no $rubble: build the rubble target first" >&2; exit 2; }
python3 -c 'import rubble' 2> /dev/null ||
  { echo "no python module rubble (PYTHONPATH=$build/python)" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

scene=${SCENE:-}
if [[ -z $scene ]]; then
  steps=$(python3 -c "print(round($t_end / $dt))")
  python3 "$here/make_lattice_pile.py" "$edge" --gap "$gap" --jitter "$jitter" --dt "$dt" \
    --steps "$steps" --toml "$work/pile.toml" --lammps "$work/pile.data"
  scene=$work/pile.toml
  echo "pile: $((edge * edge * edge)) spheres, gap $gap m, jitter $jitter m, t_end $t_end s," \
    "dt $dt s ($steps steps)"
else
  echo "scene: $scene"
fi
common=(--set 'contact.friction="spring"' --threads "$threads" --force)
sleeping=(--set "contact.sleep_velocity=$sleep_v" --set "contact.sleep_time=$sleep_t")

echo "$threads thread(s); sleeping: $sleep_v m/s for $sleep_t s"
off=() on=()
for rep in $(seq "$reps"); do
  for variant in off on; do
    extra=()
    [[ $variant == on ]] && extra=("${sleeping[@]}")
    start=$(date +%s.%N)
    "$rubble" run "$scene" "${common[@]}" "${extra[@]}" -o "$work/$variant.h5" \
      --summary-json "$work/$variant.json" > "$work/$variant.log" 2>&1 ||
      { cat "$work/$variant.log" >&2; exit 1; }
    wall=$(python3 -c "print(f'{$(date +%s.%N) - $start:.2f}')")
    if [[ $variant == off ]]; then off+=("$wall"); else on+=("$wall"); fi
    echo "rep $rep, sleeping $variant: $wall s"
  done
done
ref_dt=$(python3 -c "import json; print(repr(json.load(open('$work/off.json'))['dt'] * (1 + 1e-6)))")
"$rubble" run "$scene" "${common[@]}" --set "simulation.dt=$ref_dt" -o "$work/ref.h5" \
  > "$work/ref.log" 2>&1 || { cat "$work/ref.log" >&2; exit 1; }

python3 - "$work" "${off[*]}" "${on[*]}" <<'EOF'
import statistics, sys
import numpy as np
import rubble

work, off, on = sys.argv[1], [float(x) for x in sys.argv[2].split()], [float(x) for x in sys.argv[3].split()]
m_off, m_on = statistics.median(off), statistics.median(on)
print(f"median wall: off {m_off:.2f} s, on {m_on:.2f} s, off / on {m_off / m_on:.2f}")
a = rubble.RunFile(f"{work}/off.h5")[-1]
b = rubble.RunFile(f"{work}/on.h5")[-1]
r = rubble.RunFile(f"{work}/ref.h5")[-1]
vb = np.linalg.norm(b["velocities"], axis=1)
print(f"spheres at rest (|v| = 0) with sleeping: {int((vb == 0).sum())} of {len(vb)}; the awake "
      f"pile's fastest sphere {np.linalg.norm(a['velocities'], axis=1).max():.2e} m/s")
for name, c in (("sleeping on", b), ("reference (dt x (1 + 1e-6))", r)):
    d = np.linalg.norm(c["positions"] - a["positions"], axis=1)
    print(f"{name} against off: distance max {d.max():.3e} m, mean {d.mean():.3e} m, median "
          f"{np.median(d):.3e} m; mean height {c['positions'][:, 2].mean():.6f} / "
          f"{a['positions'][:, 2].mean():.6f} m; contact elastic "
          f"{c['energies']['contact_elastic']:.6g} / {a['energies']['contact_elastic']:.6g} J")
e0 = rubble.RunFile(f"{work}/on.h5")[0]["energies"]["total"]
print(f"budget with sleeping: total - initial {b['energies']['total'] - e0:.3g} J")
EOF
