#!/usr/bin/env python3
"""Writes an unsettled lattice pile twice: as a rubble scene and as a LAMMPS data file.

The pile of issue 10's comparison: n^3 loose spheres (r = 0.1 m, m = 10 kg) on a simple cubic
lattice of pitch 2 r (neighbours just touching, the bottom layer touching the ground z = 0),
at rest, with gravity: the block compresses under its own weight, every contact loading from
zero overlap, so the list rebuilds and the pairs change as in a moving heap (the settled block
of `contact_bench` barely moves). The paper's contact coefficients (rubble's defaults), velocity
Verlet at a fixed dt. bench/run_contact_comparison.sh runs both files, the whole process each.
Standard library only.

With --gap and --jitter the lattice is loose and uneven instead (pitch 2 r + gap, each sphere
moved by up to `jitter` in x and y, seeded): the spheres fall, rearrange and settle into a heap
(bench/run_sleeping.sh).

    bench/make_lattice_pile.py N_PER_SIDE --toml pile.toml --lammps pile.data [--dt 1e-5] [--steps 2000]
        [--gap 0] [--jitter 0] [--seed 1] [--frames 1]
"""
import argparse
import math
import random

RADIUS = 0.1  # [m]
MASS = 10.0   # [kg]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n", type=int, help="spheres per lattice edge (n^3 spheres)")
    ap.add_argument("--toml", required=True, help="rubble scene to write")
    ap.add_argument("--lammps", required=True, help="LAMMPS data file (atom_style sphere) to write")
    ap.add_argument("--dt", type=float, default=1e-5, help="[s] time step of both codes")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--gap", type=float, default=0.0, help="[m] pitch beyond 2 r")
    ap.add_argument("--jitter", type=float, default=0.0, help="[m] largest move in x and y")
    ap.add_argument("--seed", type=int, default=1, help="seed of the jitter")
    ap.add_argument("--frames", type=int, default=1, help="frames after the first")
    a = ap.parse_args()
    if a.n < 1 or a.dt <= 0 or a.steps < 1 or a.frames < 1:
        ap.error("n, dt, steps and frames must be positive")
    if a.gap < 0 or a.jitter < 0 or a.jitter > 0.5 * a.gap:
        ap.error("gap and jitter must be >= 0, jitter <= gap / 2 (no overlaps at the start)")
    pitch = 2.0 * RADIUS + a.gap
    rng = random.Random(a.seed)
    pos = []
    for k in range(a.n):
        for j in range(a.n):
            for i in range(a.n):
                dx, dy = ((rng.uniform(-a.jitter, a.jitter), rng.uniform(-a.jitter, a.jitter))
                          if a.jitter > 0 else (0.0, 0.0))
                pos.append(((i - (a.n - 1) / 2.0) * pitch + dx, (j - (a.n - 1) / 2.0) * pitch + dy,
                            RADIUS + k * pitch))
    t_end = a.steps * a.dt
    with open(a.toml, "w") as f:
        f.write("# Unsettled lattice pile: %d spheres (r = %g m, m = %g kg) on a simple cubic lattice,\n"
                "# compressing under gravity. Written by bench/make_lattice_pile.py.\n" %
                (len(pos), RADIUS, MASS))
        f.write("simulation.t_end = %.17g\n" % t_end)
        f.write("simulation.dt = %.17g\n" % a.dt)
        f.write('simulation.integrator = "verlet"\n')
        f.write("simulation.output_interval = %.17g  # the first frame and %d more\n" %
                (t_end / a.frames, a.frames))
        f.write("simulation.gravity = [0.0, 0.0, -9.81]\n")
        f.write("contact.ground = true\n")
        f.write("node = [\n")
        for i, (x, y, z) in enumerate(pos):
            f.write("  { id = %d, x = [%.6f, %.6f, %.6f], radius = %g, mass = %g },\n" %
                    (i, x, y, z, RADIUS, MASS))
        f.write("]\n")
    density = MASS / (4.0 / 3.0 * math.pi * RADIUS ** 3)
    half = (a.n / 2.0 + 1.0) * pitch
    with open(a.lammps, "w") as f:
        f.write("LAMMPS data file: unsettled lattice pile, %d spheres (bench/make_lattice_pile.py)\n\n"
                % len(pos))
        f.write("%d atoms\n1 atom types\n\n" % len(pos))
        f.write("%.6f %.6f xlo xhi\n%.6f %.6f ylo yhi\n0.0 %.6f zlo zhi\n\n" %
                (-half, half, -half, half, a.n * pitch + 1.0))
        f.write("Atoms # sphere\n\n")
        for i, (x, y, z) in enumerate(pos):
            f.write("%d 1 %g %.10g %.6f %.6f %.6f\n" % (i + 1, 2 * RADIUS, density, x, y, z))


if __name__ == "__main__":
    main()
