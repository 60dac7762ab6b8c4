#!/usr/bin/env python3
"""Reads rubble's XDMF sidecar with a real XDMF reader and compares it with the HDF5 file.

Usage: test_xdmf_sidecar.py --rubble BIN --dump XDMF3_DUMP --source SOURCE_DIR

Runs `rubble run` on examples/cantilever.toml and on a small frame column-removal scene (2 x 1
x 1 cells, short t_end, elements fail), reads each sidecar with the Xdmf 3 library (through
tests/xdmf/xdmf3_dump, the library ParaView's Xdmf3 readers are built on) and checks, for every
grid, the time, the Polyline topology and its connectivity, the positions and every attribute
against the datasets h5py reads. Exit code 0 when all agree, 1 otherwise (also when the dump
tool was not built: libxdmf-dev missing, see scripts/install-deps.sh).

meshio reads the same sidecars in test_meshio.py.
"""
import argparse
import os
import sys
import tempfile

import h5py
import numpy as np

# Sidecar array name -> (dataset, per frame?)
ARRAYS = {
    "connectivity": ("elements/connectivity", False),
    "position": ("nodes/position", True),
    "velocity": ("nodes/velocity", True),
    "angular_velocity": ("nodes/angular_velocity", True),
    "radius": ("nodes/radius", False),
    "mass": ("nodes/mass", False),
    "support": ("nodes/support", False),
    "intact": ("elements/intact", True),
    "damage": ("elements/damage", True),
    "plastic": ("elements/plastic", True),
    "member_kind": ("elements/member_kind", False),
    "storey": ("elements/storey", False),
}
CENTERS = {"nodes": "Node", "elements": "Cell"}

from sidecar_runs import fail, failures, make_runs, run  # noqa: F401


def parse_dump(text):
    grids = []
    for line in text.splitlines():
        words = line.split()
        if words[0] == "grid":
            grids.append({"time": float(words[2]), "arrays": {}})
        elif words[0] == "topology":
            grids[-1]["topology"] = (words[1], int(words[2]))
        else:
            name, center, size = words[0], words[1], int(words[2])
            values = np.array([float(v) for v in words[3:]])
            if values.size != size:
                fail(f"dump of {name}: {values.size} values, size {size}")
            grids[-1]["arrays"][name] = (center, values)
    return grids


def check(label, h5_path, dump):
    xmf = os.path.splitext(h5_path)[0] + ".xmf"
    grids = parse_dump(run([dump, xmf]))
    with h5py.File(h5_path, "r") as f:
        times = f["time"][:]
        frames = len(times)
        expected = {n: a for n, a in ARRAYS.items() if a[0] in f}
        if len(grids) != frames:
            fail(f"{label}: {len(grids)} grids, {frames} frames")
        for k, grid in enumerate(grids):
            if grid["time"] != times[k]:
                fail(f"{label}: grid {k} time {grid['time']} != /time[{k}] {times[k]}")
            if grid.get("topology") != ("Polyline", 2):
                fail(f"{label}: grid {k} topology {grid.get('topology')}")
            if set(grid["arrays"]) != set(expected):
                fail(f"{label}: grid {k} arrays {sorted(grid['arrays'])}, "
                     f"expected {sorted(expected)}")
            for name, (center, values) in grid["arrays"].items():
                if name not in expected:
                    continue
                path, per_frame = expected[name]
                want = f[path][k] if per_frame else f[path][()]
                if center != CENTERS[path.split("/")[0]]:
                    fail(f"{label}: grid {k} {name} centred on {center}")
                want = want.astype(np.float64).ravel()
                if want.shape != values.shape or not np.array_equal(want, values):
                    bad = np.flatnonzero(want != values) if want.shape == values.shape else []
                    fail(f"{label}: grid {k} {name} differs from /{path}"
                         + (f"[{k}]" if per_frame else "")
                         + (f" at {len(bad)} of {want.size} values, first at {bad[0]}: "
                            f"{values[bad[0]]} != {want[bad[0]]}" if len(bad) else
                            f": {values.size} values, {want.size} in the file"))
        intact_last = f["elements/intact"][frames - 1]
        print(f"{label}: {len(grids)} grids, {f['nodes/position'].shape[1]} nodes, "
              f"{len(intact_last)} elements ({int((intact_last == 0).sum())} failed at the end), "
              f"arrays {sorted(expected)}")
        return int((intact_last == 0).sum())


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--rubble", required=True)
    parser.add_argument("--dump", required=True)
    parser.add_argument("--source", required=True)
    args = parser.parse_args()
    if not args.dump or not os.path.exists(args.dump):
        print(f"FAIL: xdmf3_dump not built ('{args.dump}'): libxdmf-dev (the Xdmf 3 library) "
              "was not found when CMake configured; run scripts/install-deps.sh and reconfigure")
        return 1
    with tempfile.TemporaryDirectory(prefix="rubble-xdmf-") as tmp:
        runs = make_runs(args.rubble, args.source, tmp)
        check("cantilever", runs["cantilever"], args.dump)
        if check("frame", runs["frame"], args.dump) == 0:
            fail("frame: no element failed, so failed elements are not covered")
    if failures:
        print(f"{len(failures)} failure(s)")
        return 1
    print("XDMF sidecars agree with the run files")
    return 0


if __name__ == "__main__":
    sys.exit(main())
