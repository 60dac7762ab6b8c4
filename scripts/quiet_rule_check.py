#!/usr/bin/env python3
"""Would the quiet rule (`[protocol] quiet_duration`) have ended these runs early, and where
their answers were already final?

For each run file of a collapse run to t_end (or to rest), applies the engine's quiet rule to
the frames: after the removal, the first time from which, for D seconds, no element has failed,
the plastic work has not changed, the largest failure index of the intact elements (the frames'
`damage`) stayed below the margin, and neither it nor the kinetic energy grew (peaks over the
last half of those D seconds at most those over the half before; engine/run/src/simulation.cpp,
QuietDetector). `--margin 1` leaves the index out (the kinetic energy alone).
Prints, per run and per D, the time the rule fires (or "-"), the failures after it, and the
failures and plastic work at the run's end against those at the stop. A rule that is safe on
these runs has no failure after its stop.

  /usr/bin/python3 scripts/quiet_rule_check.py RUN.h5 [RUN.h5 ...] [--durations 0.5,1.0]
      [--margin 0.8] [--markdown]

The rule is applied at frame resolution (the engine checks every <= 200 steps), so a stop here
can fall up to one output interval after the engine's. docs/PERFORMANCE.md, "Holding frames
that stop early", shows what it measured.
"""
import argparse
import math
import sys

import h5py
import numpy as np

REMOVED = 4  # FailureCause::kRemoved


def quiet_time(time, kinetic, index, plastic, failure_times, removal, duration, margin):
    """Time at which the quiet rule fires at frame resolution, or None."""
    since = window = None
    kb = ib = math.inf
    kp = ip = 0.0
    last_plastic = last_failures = None
    for t, k, i, p in zip(time, kinetic, index, plastic):
        if t < removal:
            continue
        failures = int(np.searchsorted(failure_times, t, side="right"))
        if since is None or p != last_plastic or failures != last_failures:
            since = window = t
            kb = ib = math.inf
            kp = ip = 0.0
            last_plastic, last_failures = p, failures
            continue
        kp, ip = max(kp, k), max(ip, i)
        if t - window < 0.5 * duration:
            continue
        if t - since >= duration and kp <= kb and ip <= ib and ib < margin:
            return t
        kb, ib, kp, ip, window = kp, ip, 0.0, 0.0, t
    return None


def check(path, durations, margin):
    with h5py.File(path, "r") as f:
        removal = float(f.attrs.get("removal_time", math.nan))
        end = f.attrs.get("end_phase", b"")
        end = end.decode() if isinstance(end, bytes) else str(end)
        time = f["time"][:]
        kinetic = f["energy/kinetic"][:]
        plastic = f["energy/plastic"][:]
        cause = f["elements/failure_cause"][:]
        ft = f["elements/failure_time"][:]
        if margin < 1:
            dmg, intact = f["elements/damage"], f["elements/intact"]
            index = np.array([dmg[k][intact[k][:] != 0].max(initial=0.0)
                              for k in range(len(time))])
        else:
            index = np.zeros(len(time))
    failed = np.sort(ft[(cause != 0) & (cause != REMOVED)])
    rows = []
    for d in durations:
        tq = None if math.isnan(removal) else quiet_time(time, kinetic, index, plastic, failed,
                                                        removal, d, margin)
        if tq is None:
            rows.append((path, end, time[-1], d, None, None, len(failed), None))
            continue
        after = int(np.sum(failed > tq))
        at_stop = int(np.sum(failed <= tq))
        rows.append((path, end, time[-1], d, tq, after, len(failed), at_stop))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--durations", default="0.5,1.0")
    ap.add_argument("--margin", type=float, default=0.8)
    ap.add_argument("--markdown", action="store_true")
    a = ap.parse_args()
    durations = [float(x) for x in a.durations.split(",")]
    head = ("run", "end_phase", "t_last", "D [s]", "quiet at [s]", "failures after",
            "failed (end)", "failed (stop)")
    if a.markdown:
        print("| " + " | ".join(head) + " |")
        print("|" + "---|" * len(head))
    else:
        print("  ".join(head))
    unsafe = 0
    for path in a.runs:
        for r in check(path, durations, a.margin):
            cells = [r[0], r[1], f"{r[2]:.2f}", f"{r[3]:g}",
                     "-" if r[4] is None else f"{r[4]:.2f}",
                     "-" if r[5] is None else str(r[5]), str(r[6]),
                     "-" if r[7] is None else str(r[7])]
            unsafe += bool(r[5])
            print(("| " + " | ".join(cells) + " |") if a.markdown else "  ".join(cells))
    return 1 if unsafe else 0


if __name__ == "__main__":
    sys.exit(main())
