#!/usr/bin/env python3
"""bench/make_lattice_pile.py writes one pile twice: the rubble scene and the LAMMPS data file
hold the same spheres (positions to the printed digits, radius, mass), and `rubble run` takes
the scene as the benchmark runs it (the fixed dt, the step count, no elements).

    test_lattice_pile.py --rubble BUILD/apps/rubble --source SOURCE_DIR
"""
import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rubble", required=True)
    ap.add_argument("--source", required=True)
    a = ap.parse_args()
    gen = os.path.join(a.source, "bench", "make_lattice_pile.py")
    n, steps, dt = 4, 300, 1e-5
    with tempfile.TemporaryDirectory() as d:
        toml, data = os.path.join(d, "pile.toml"), os.path.join(d, "pile.data")
        subprocess.run([sys.executable, gen, str(n), "--toml", toml, "--lammps", data,
                        "--dt", str(dt), "--steps", str(steps)], check=True)
        node = re.compile(r"id = (\d+), x = \[([^\]]*)\], radius = ([^,]+), mass = ([^ ]+) }")
        ours = {}
        for line in open(toml):
            m = node.search(line)
            if m:
                ours[int(m.group(1))] = ([float(v) for v in m.group(2).split(",")],
                                         float(m.group(3)), float(m.group(4)))
        text = open(data).read()
        assert re.search(r"^%d atoms$" % n ** 3, text, re.M), "atom count"
        atoms = text.split("Atoms # sphere")[1].split()
        theirs = {}
        for k in range(0, len(atoms), 7):
            i, _, diam, dens, x, y, z = atoms[k:k + 7]
            theirs[int(i) - 1] = ([float(x), float(y), float(z)], float(diam) / 2,
                                  float(dens) * 4 / 3 * math.pi * (float(diam) / 2) ** 3)
        assert len(ours) == n ** 3 and sorted(ours) == sorted(theirs), (len(ours), len(theirs))
        for i, (x, r, m) in ours.items():
            y, s, w = theirs[i]
            assert max(abs(p - q) for p, q in zip(x, y)) < 1e-6, (i, x, y)
            assert abs(r - s) < 1e-12 and abs(m - w) < 1e-6 * m, (i, r, s, m, w)
        zs = sorted(x[2] for x, _, _ in ours.values())
        assert abs(zs[0] - 0.1) < 1e-9, "the bottom layer touches the ground"
        js = os.path.join(d, "run.json")
        subprocess.run([a.rubble, "run", toml, "-o", os.path.join(d, "pile.h5"), "--threads", "1",
                        "-q", "--summary-json", js], check=True, stdout=subprocess.DEVNULL)
        j = json.load(open(js))
        assert j["status"] == "completed" and j["exit_code"] == 0, j
        assert j["nodes"] == n ** 3 and j["elements"] == 0, j
        assert j["steps"] == steps and abs(j["dt"] - dt) < 1e-15 and j["integrator"] == "verlet", j
    print("lattice pile: %d spheres, both files agree; rubble ran %d steps" % (n ** 3, steps))


if __name__ == "__main__":
    main()
