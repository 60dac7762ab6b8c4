#!/usr/bin/env python3
"""Independent check of a rubble run file (docs/hdf5-schema.md) with h5py.

Usage: check_run_file.py RUN.h5 [--xdmf]

Opens the file the way a user would (h5py.File(path, "r")), checks that every dataset of the
schema is there with the right dtype and shape, takes the frame count as the smallest extent of
the time series, checks that the orientations of the frames are unit quaternions, and prints a
JSON summary on stdout: {"frames": F, "nodes": N, "elements": E, "status": ..., "t_last": ...}.
With --xdmf it also parses the sidecar (RUN.xmf) and checks that its grids reference datasets
and hyperslabs that exist. Exit code 0 when everything holds, 1 with a message otherwise.
"""
import json
import math
import os
import sys
import xml.etree.ElementTree as ET

import h5py
import numpy as np

ENERGIES = ["kinetic", "elastic", "gravitational", "external", "damping", "plastic",
            "contact_elastic", "contact_dissipated", "removed", "total"]


def fail(msg):
    print(f"check_run_file: {msg}", file=sys.stderr)
    sys.exit(1)


def need(f, path, dtype, shape):
    if path not in f:
        fail(f"{path}: missing")
    d = f[path]
    if not isinstance(d, h5py.Dataset):
        fail(f"{path}: not a dataset")
    if d.dtype != np.dtype(dtype):
        fail(f"{path}: dtype {d.dtype}, expected {dtype}")
    if len(d.shape) != len(shape):
        fail(f"{path}: shape {d.shape}, expected rank {len(shape)}")
    for got, want in zip(d.shape, shape):
        if want is not None and got != want:
            fail(f"{path}: shape {d.shape}, expected {shape}")
    return d


def attr_text(v):
    return v.decode() if isinstance(v, bytes) else v


def check_xdmf(xmf_path, f, frames):
    root = ET.parse(xmf_path).getroot()
    if root.tag != "Xdmf":
        fail(f"{xmf_path}: root element {root.tag}")
    collection = root.find("Domain/Grid")
    if collection is None or collection.get("CollectionType") != "Temporal":
        fail(f"{xmf_path}: no temporal collection")
    grids = collection.findall("Grid")
    if len(grids) > frames:
        fail(f"{xmf_path}: {len(grids)} grids but {frames} frames in the run file")
    here = os.path.dirname(os.path.abspath(xmf_path))
    times = f["time"][:frames]
    for k, grid in enumerate(grids):
        t = float(grid.find("Time").get("Value"))
        if t != times[k]:
            fail(f"{xmf_path}: grid {k} time {t} != /time[{k}] = {times[k]}")
        for item in grid.iter("DataItem"):
            if item.get("Format") != "HDF":
                continue
            # "FILE:/path": a static dataset, or /xdmf/frame_K/NAME, a virtual view of frame K.
            name, path = item.text.strip().split(":", 1)
            with h5py.File(os.path.join(here, name), "r") as g:
                if path not in g:
                    fail(f"{xmf_path}: grid {k} references missing {path}")
                shape = g[path].shape
                dims = [int(v) for v in item.get("Dimensions").split()]
                if list(shape) != dims:
                    fail(f"{xmf_path}: grid {k}: {path} has shape {shape}, sidecar says {dims}")
                if path.startswith("/xdmf/"):
                    view = g[path]
                    frame_group, series = path.split("/")[2], path.split("/")[3]
                    if frame_group != f"frame_{k:06d}":
                        fail(f"{xmf_path}: grid {k} references {path}")
                    if not view.is_virtual:
                        fail(f"{xmf_path}: {path} is not a virtual dataset")
                    sources = view.virtual_sources()
                    if len(sources) != 1 or sources[0].file_name != ".":
                        fail(f"{xmf_path}: {path} maps onto {sources}")
                    source = sources[0].dset_name
                    # Values of the first and the last grid against the series' row.
                    if k in (0, len(grids) - 1):
                        a, b = view[()], g[source][k]
                        if a.shape != b.shape or not (
                                (a == b) | (np.isnan(a) & np.isnan(b)) if a.dtype.kind == "f"
                                else a == b).all():
                            fail(f"{xmf_path}: grid {k}: {path} differs from {source}[{k}]")
    return len(grids)


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    if len(args) != 1:
        fail("usage: check_run_file.py RUN.h5 [--xdmf]")
    path = args[0]
    with h5py.File(path, "r") as f:
        version = f.attrs.get("format_version")
        if version is None:
            fail("root attribute format_version missing")
        for a in ["scene", "scene_path", "rubble_version", "integrator", "dt", "dt_estimate",
                  "status"]:
            if a not in f.attrs:
                fail(f"root attribute {a} missing")
        n = need(f, "nodes/mass", "f8", [None]).shape[0]
        e = need(f, "elements/rest_length", "f8", [None]).shape[0]
        for p in ["nodes/radius", "nodes/inertia"]:
            need(f, p, "f8", [n])
        need(f, "nodes/support", "i1", [n])
        need(f, "nodes/id", "i8", [n])
        need(f, "nodes/initial_position", "f8", [n, 3])
        need(f, "elements/connectivity", "i4", [e, 2])
        need(f, "elements/failure_time", "f8", [e])
        # [scatter]'s per-element strengths: all three or none.
        strengths = [p for p in ["elements/f_y", "elements/f_c", "elements/eps_us"] if p in f]
        if strengths and len(strengths) != 3:
            fail(f"only {', '.join('/' + p for p in strengths)} of the scatter strengths")
        for p in strengths:
            need(f, p, "f8", [e])
        series = [need(f, "time", "f8", [None]), need(f, "step", "i8", [None]),
                  need(f, "nodes/position", "f8", [None, n, 3]),
                  need(f, "nodes/orientation", "f8", [None, n, 4]),
                  need(f, "nodes/velocity", "f8", [None, n, 3]),
                  need(f, "nodes/angular_velocity", "f8", [None, n, 3]),
                  need(f, "elements/intact", "u1", [None, e])]
        series += [need(f, "energy/" + name, "f8", [None]) for name in ENERGIES]
        # Any other account is one added after run-file format 1 (EnergyField::optional, which
        # the files of an older rubble lack): a series like these.
        series += [need(f, "energy/" + name, "f8", [None]) for name in f["energy"]
                   if name not in ENERGIES]
        if "frame" in f:
            need(f, "nodes/member_kind", "i1", [n])
            need(f, "nodes/storey", "i4", [n])
            need(f, "nodes/panel", "i4", [n])
            need(f, "elements/member_kind", "i1", [e])
            need(f, "elements/storey", "i4", [e])
            for a in ["cells_x", "cells_y", "storeys", "L", "H", "alpha", "beta", "n_column",
                      "n_beam", "dead_load", "live_load"]:
                if a not in f["frame"].attrs:
                    fail(f"/frame attribute {a} missing")
        per_frame = [s for s in series if s.ndim > 1]
        per_frame += [f[p] for p in ["elements/damage", "elements/plastic"] if p in f]
        frames = min(s.shape[0] for s in series + per_frame)
        times = f["time"][:frames]

        def readable(k):
            try:
                rows = [s[k] for s in per_frame]
            except OSError:
                return False
            # A chunk not in the index on disk reads as the fill value NaN; the writer never
            # writes a non-finite node state.
            return n == 0 or all(np.isfinite(r).all() for r in rows[:4])

        # Trailing frames a killed writer did not finish: their time is still the fill value
        # NaN, or a row of theirs does not read (its chunk's index entry reached the disk
        # before the file's new end did: "addr overflow") or reads as the fill value (the
        # extents reached the disk, the chunk's index entry did not), as RunReader drops them.
        while frames > 0 and not (math.isfinite(times[frames - 1]) and readable(frames - 1)):
            frames -= 1
        if frames > 0:
            q = f["nodes/orientation"][frames - 1]
            if n > 0 and not np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-9):
                fail("orientations of the last frame are not unit quaternions")
            if np.any(np.diff(times[:frames]) < 0):
                fail("/time decreases")
        summary = {"frames": int(frames), "nodes": int(n), "elements": int(e),
                   "status": attr_text(f.attrs["status"]),
                   "t_last": float(times[frames - 1]) if frames > 0 else None,
                   "has_frame": "frame" in f}
        if "--xdmf" in sys.argv:
            xmf = os.path.splitext(path)[0] + ".xmf"
            summary["xdmf_grids"] = check_xdmf(xmf, f, frames)
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
