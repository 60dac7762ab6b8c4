#!/usr/bin/env python3
"""Does a rest rule stop a collapse where its answers are final?

For each run file (a collapse run on past its rest, e.g. with --set protocol.stop_at_rest=false
and a t_end a second or more beyond), applies the protocol's collapse rest rule to the frames'
kinetic energy for each relative threshold: the first frame after the removal from which the
kinetic energy stays below max(rest_kinetic_energy, r x its peak so far) for rest_duration.
Then `rubble analyze --frame` at that frame and at the frame `--later` seconds after, and
prints DR, collapse class, failed elements, fragments, ML exponent and M1/MF of both.

  scripts/rest_rule_check.py --rubble build/apps/rubble RUN.h5 [RUN.h5 ...] \\
      [--thresholds 0.01,0.03,0.1] [--later 1.0 | --later last] [--markdown]

`--later last` compares the stop with the run's last frame (a run to t_end, where a stop
less than a second before it has no frame 1 s later).

The rule is applied at frame resolution (the engine checks every <= 200 steps), so a stop
here can fall up to one output interval after the engine's. docs/PERFORMANCE.md, "A run that
ends", shows what it measured.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import h5py
import numpy as np


def rest_frame(time, kinetic, removal, threshold, floor, duration):
    """Index of the frame where the rule says "at rest", or None."""
    peak = 0.0
    below_since = None
    for i, (t, k) in enumerate(zip(time, kinetic)):
        if t < removal:
            continue
        peak = max(peak, k)
        if k < max(floor, threshold * peak):
            if below_since is None:
                below_since = t
            if t - below_since >= duration - 1e-9:
                return i
        else:
            below_since = None
    return None


def analyse(rubble, path, frame):
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "a.json")
        subprocess.run([rubble, "analyze", path, "--frame", str(frame), "--json", out],
                       check=True, stdout=subprocess.DEVNULL)
        with open(out) as f:
            a = json.load(f)
    ml = a.get("mass_distribution", {}).get("ml_fit", {})
    return {
        "t": a["frame"]["time"],
        "dr": a["demolition"].get("dr"),
        "class": a["classification"].get("collapse"),
        "failed": a["failures"].get("failed"),
        "fragments": a["fragments"].get("count"),
        "ml": ml.get("alpha") if ml.get("valid") else None,
        "m1_mf": a["fragments"].get("M1_over_MF"),
    }


def fmt(x):
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--rubble", default="build/apps/rubble")
    ap.add_argument("--thresholds", default="0.01,0.03,0.1")
    ap.add_argument("--later", default="1.0",
                    help="seconds after the stop [s], or 'last' (the run's last frame)")
    ap.add_argument("--floor", type=float, default=1.0,
                    help="rest_kinetic_energy [J] (default 1, the examples' value)")
    ap.add_argument("--duration", type=float, default=0.05, help="rest_duration [s]")
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args()
    thresholds = [float(x) for x in args.thresholds.split(",")]
    to_last = args.later == "last"
    if not to_last:
        try:
            later = float(args.later)
        except ValueError:
            ap.error(f"--later: '{args.later}' is neither a number of seconds nor 'last'")
    keys = ["dr", "class", "failed", "fragments", "ml", "m1_mf"]
    later_name = "last frame" if to_last else f"+{later:g} s"
    header = ["run", "r", "stop t [s]"] + [f"{k} (stop / {later_name})" for k in keys] + ["same"]
    rows = []
    for path in args.runs:
        with h5py.File(path, "r") as f:
            time = f["time"][:]
            kinetic = f["energy/kinetic"][:]
            removal = float(f.attrs.get("removal_time", np.nan))
        # A killed run's trailing frames may read NaN (docs/hdf5-schema.md): left out.
        finite = int(np.argmin(np.isfinite(time))) if not np.all(np.isfinite(time)) else len(time)
        time, kinetic = time[:finite], kinetic[:finite]
        if not np.isfinite(removal):
            print(f"{path}: no removal recorded; skipped", file=sys.stderr)
            continue
        for r in thresholds:
            i = rest_frame(time, kinetic, removal, r, args.floor, args.duration)
            if i is None:
                rows.append([os.path.basename(path), fmt(r), "not at rest"] + ["-"] * (len(keys) + 1))
                continue
            j = len(time) - 1 if to_last else int(np.searchsorted(time, time[i] + later - 1e-9))
            if j >= len(time):
                rows.append([os.path.basename(path), fmt(r), fmt(float(time[i])),
                             *(["run too short"] + ["-"] * len(keys))])
                continue
            a, b = analyse(args.rubble, path, i), analyse(args.rubble, path, j)
            same = all(a[k] == b[k] for k in ("dr", "class", "failed", "fragments"))
            rows.append([os.path.basename(path), fmt(r), fmt(a["t"])] +
                        [f"{fmt(a[k])} / {fmt(b[k])}" for k in keys] + ["yes" if same else "no"])
    if args.markdown:
        print("| " + " | ".join(header) + " |")
        print("|" + "---|" * len(header))
        for row in rows:
            print("| " + " | ".join(row) + " |")
    else:
        for row in [header] + rows:
            print("\t".join(row))


if __name__ == "__main__":
    main()
