#!/usr/bin/env python3
"""Reads rubble's XDMF sidecar with meshio and compares it with the HDF5 file.

Usage: test_meshio.py --rubble BIN --source SOURCE_DIR

Runs `rubble run` on examples/cantilever.toml and on a small frame column-removal scene (2 x 1
x 1 cells, short t_end, elements fail), reads each sidecar with meshio's
`meshio.xdmf.TimeSeriesReader` (python3-meshio, Debian 12: meshio 7.0) and checks, for the first
and the last frame, the positions, the connectivity and every attribute against the datasets
h5py reads. meshio reads the geometry once, from the first grid of the collection
(`read_points_cells`); the last frame's geometry is read by pointing the reader at the last
grid, through the same meshio code. Exit code 0 when all agree, 1 otherwise.
"""
import argparse
import os
import sys
import tempfile

import h5py
import numpy as np

try:
    import meshio
except ImportError:  # pragma: no cover - install-deps installs python3-meshio
    print("FAIL: meshio is not installed (Debian python3-meshio; scripts/install-deps.sh)")
    sys.exit(1)

# Sidecar attribute -> (dataset, per frame?, centre)
ATTRIBUTES = {
    "velocity": ("nodes/velocity", True, "point"),
    "angular_velocity": ("nodes/angular_velocity", True, "point"),
    "radius": ("nodes/radius", False, "point"),
    "mass": ("nodes/mass", False, "point"),
    "support": ("nodes/support", False, "point"),
    "intact": ("elements/intact", True, "cell"),
    "damage": ("elements/damage", True, "cell"),
    "plastic": ("elements/plastic", True, "cell"),
    "member_kind": ("elements/member_kind", False, "cell"),
    "storey": ("elements/storey", False, "cell"),
}

from sidecar_runs import fail, failures, make_runs, run  # noqa: F401


def same(a, b):
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        return False
    if a.dtype.kind == "f" or b.dtype.kind == "f":
        a, b = a.astype(np.float64), b.astype(np.float64)
        return bool(((a == b) | (np.isnan(a) & np.isnan(b))).all())
    return bool((a == b).all())


def check(label, h5_path):
    xmf = os.path.splitext(h5_path)[0] + ".xmf"
    with h5py.File(h5_path, "r") as f, meshio.xdmf.TimeSeriesReader(xmf) as reader:
        frames = len(f["time"])
        if reader.num_steps != frames:
            fail(f"{label}: meshio sees {reader.num_steps} steps, the run file {frames} frames")
        expected = {n: a for n, a in ATTRIBUTES.items() if a[0] in f}
        connectivity = f["elements/connectivity"][()]
        for k in (0, frames - 1):
            reader.mesh_grid = reader.collection[k]  # meshio reads the geometry of this grid
            points, cells = reader.read_points_cells()
            if not same(points, f["nodes/position"][k]):
                fail(f"{label}: frame {k}: meshio's points differ from /nodes/position[{k}]")
            if len(cells) != 1 or cells[0].type != "line" or not same(cells[0].data,
                                                                      connectivity):
                fail(f"{label}: frame {k}: meshio's cells differ from /elements/connectivity")
            t, point_data, cell_data = reader.read_data(k)
            if t != f["time"][k]:
                fail(f"{label}: frame {k}: time {t} != /time[{k}] {f['time'][k]}")
            got = {**{n: ("point", v) for n, v in point_data.items()},
                   **{n: ("cell", v[0]) for n, v in cell_data.items()}}
            if set(got) != set(expected):
                fail(f"{label}: frame {k}: attributes {sorted(got)}, expected {sorted(expected)}")
            for name, (centre, values) in got.items():
                if name not in expected:
                    continue
                path, per_frame, want_centre = expected[name]
                want = f[path][k] if per_frame else f[path][()]
                if centre != want_centre or not same(values, want):
                    fail(f"{label}: frame {k}: {name} ({centre} data) differs from /{path}"
                         + (f"[{k}]" if per_frame else ""))
        moved = float(np.abs(f["nodes/position"][frames - 1] - f["nodes/position"][0]).max())
        print(f"{label}: {frames} frames, {f['nodes/position'].shape[1]} nodes, "
              f"{len(connectivity)} elements, attributes {sorted(expected)}, "
              f"largest displacement {moved:.3g} m")
        if moved == 0.0:
            fail(f"{label}: nothing moved, so frame-by-frame geometry is not covered")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--rubble", required=True)
    parser.add_argument("--source", required=True)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="rubble-meshio-") as tmp:
        for label, path in make_runs(args.rubble, args.source, tmp).items():
            check(label, path)
    if failures:
        print(f"{len(failures)} failure(s)")
        return 1
    print("meshio reads the XDMF sidecars as the run files hold them")
    return 0


if __name__ == "__main__":
    sys.exit(main())
