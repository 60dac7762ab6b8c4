#!/usr/bin/env python3
"""Cache misses of the contact pair pass (pass 1) at a run file's checkpoint, by simulation.

Replays the memory accesses of one pass 1 over the checkpoint's Verlet list (one thread, owners
in the list's order, the loads of every pair as contact.cpp's SumOwnerPairsLanes makes them:
the owner's state and loads, each listed pair's receiver position and radius, and for the
pairs that touch both spheres' velocities and the receiver's 72-byte accumulator) through a
fully associative LRU cache of 64-byte lines, starting empty (the element loop between two
passes streams more than a core's L2). Prints misses against accesses for the node order the
engine uses; for the receivers' per-sphere arrays laid out in cell order (z, y, x) or Morton
order of the list's cells, owners still in node order ("receivers": a cell-ordered copy that
keeps the sums' order, bit for bit); and for the spheres renumbered in that order, owners
visited in it too ("renumbered": the sums' order changes). Whether a spatial sort of the
spheres would cut the misses (CHANGELOG.md, 2026-12-17).

  scripts/pair_pass_cache.py RUN.h5 [--cache-kb 512,1024]
"""
import argparse
import sys
from collections import OrderedDict

import h5py
import numpy as np

LINE = 64
ARRAYS = ["x", "radius", "v", "w", "acc", "out_f", "out_t", "node_fd", "node_t", "other"]
SIZE = {"x": 24, "radius": 8, "v": 24, "w": 24, "acc": 72, "out_f": 24, "out_t": 24,
        "node_fd": 24, "node_t": 24, "other": 4}


def newest_slot(f, path):
    slots = [f["/checkpoint"][k] for k in f["/checkpoint"] if "sequence" in f["/checkpoint"][k].attrs]
    if not slots:
        sys.exit(f"{path}: no valid checkpoint slot (/checkpoint/slot*/@sequence)")
    return max(slots, key=lambda g: int(g.attrs["sequence"]))


def simulate(list_, touch, layout, cap_bytes, renumbered=False):
    """renumbered: every per-sphere array in `layout` and the owners visited in its order (a
    renumbering of the spheres), not only the receivers' copies."""
    owner_order, fwd, other = list_
    if renumbered:
        owner_order = owner_order[np.argsort(layout[owner_order], kind="stable")]
    cap = cap_bytes // LINE
    lru = OrderedDict()
    misses = accesses = 0
    base = {name: i << 40 for i, name in enumerate(ARRAYS)}

    def load(name, index):
        nonlocal misses, accesses
        start = base[name] + index * SIZE[name]
        for line in range(start // LINE, (start + SIZE[name] - 1) // LINE + 1):
            accesses += 1
            if line in lru:
                lru.move_to_end(line)
            else:
                misses += 1
                lru[line] = None
                if len(lru) > cap:
                    lru.popitem(last=False)

    for a in owner_order:
        la = layout[a]
        for name in ("node_fd", "node_t", "out_f", "out_t"):  # node order but when renumbered
            load(name, la if renumbered else a)
        load("x", la)
        load("radius", la)
        for k in range(fwd[a], fwd[a + 1]):
            b = other[k]
            lb = layout[b]
            load("other", k)
            load("x", lb)
            load("radius", lb)
            if touch[k]:
                for name in ("v", "w"):
                    load(name, la)
                    load(name, lb)
                load("acc", lb)
    return misses, accesses


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", help="run file with a checkpoint of a contact scene")
    ap.add_argument("--cache-kb", default="512,1024", help="cache sizes [KiB], comma-separated")
    args = ap.parse_args()
    with h5py.File(args.run, "r") as f:
        slot = newest_slot(f, args.run)
        if "contact/list/owner" not in slot:
            sys.exit(f"{args.run}: the checkpoint has no contact list (contact/list/owner)")
        owner = slot["contact/list/owner"][:]
        other = slot["contact/list/other"][:]
        fwd = slot["contact/list/fwd_offset"][:]
        active = slot["contact/list/active"][:]
        cell = float(slot["contact/list/cell"][0])
        time = float(slot.attrs["time"])
        x = slot["model/x"][:]
        radius = f["/nodes/radius"][:]
    n = len(x)
    touch = np.linalg.norm(x[other] - x[owner], axis=1) < radius[owner] + radius[other]
    print(f"{args.run}: t = {time:.4g} s, {len(owner)} listed pairs, "
          f"{int(touch.sum())} touching, {len(active)} active spheres, cell {cell:.4g} m")
    keys = np.floor(x / cell).astype(np.int64)

    def layout_of(order):
        lay = np.full(n, -1, dtype=np.int64)
        lay[active[order]] = np.arange(len(active))
        rest = np.where(lay < 0)[0]
        lay[rest] = len(active) + np.arange(len(rest))
        return lay

    k = keys[active] - keys[active].min(axis=0)
    morton = np.zeros(len(active), dtype=np.int64)
    for bit in range(20):
        for dim in range(3):
            morton |= ((k[:, dim] >> bit) & 1) << (3 * bit + dim)
    layouts = [("node order", np.arange(n)),
               ("cell order (z, y, x)", layout_of(np.lexsort((k[:, 0], k[:, 1], k[:, 2])))),
               ("Morton order", layout_of(np.argsort(morton, kind="stable")))]
    for kb in (int(s) for s in args.cache_kb.split(",")):
        for name, lay in layouts:
            for renumbered in (False, True) if name != "node order" else (False,):
                m, a = simulate((active, fwd, other), touch, lay, kb << 10, renumbered)
                what = name + (", renumbered" if renumbered else ", receivers")
                if name == "node order":
                    what = name
                print(f"cache {kb:5d} KiB  {what:34s} misses {m:8d} of {a:8d} loads "
                      f"({100.0 * m / a:.1f} %)")


if __name__ == "__main__":
    main()
