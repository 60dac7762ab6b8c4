#!/usr/bin/env python3
"""The collapse mechanisms of a set of runs, one row a run, from `rubble analyze`'s reports.

    scripts/mechanisms_table.py --rubble build/apps/rubble out/ensemble-beta08/runs/p*.h5 --markdown
    scripts/mechanisms_table.py REPORT.json ... --csv mechanisms.csv

An input is a report (`rubble analyze RUN.h5 --json REPORT.json`) or a run file, which is
analysed with --rubble into RUN.report.json beside it (kept, and used again while it is newer
than the run file). A row holds the run's class, DR and failures, and each detector of
docs/analysis.md, "Mechanisms": where and when the primary collapse started and how far it
reached, the hammers (floors and times, with the elastic waves they sent), the catastrophic
wave, base cutting, progressive punching, drag and the slabs' tilt in free fall. --markdown
prints the rows and, under them, in how many runs each mechanism was found.
"""

import argparse
import csv
import json
import os
import subprocess
import sys

COLUMNS = [
    "run", "collapse", "dr", "failed_after_removal",
    "primary_point", "primary_time", "primary_extent",
    "hammers", "first_hammer_time", "hammer_floors", "elastic_waves",
    "wave", "wave_start", "wave_end", "wave_floors",
    "base_cut_columns", "punched_floors", "dragged_panels",
    "falling_slabs", "tilted_slabs", "median_tilt_deg",
]


def fail(message):
    sys.exit(f"mechanisms_table.py: {message}")


def report_of(path, rubble):
    """The report of `path`: read, or made by `rubble analyze` for a run file."""
    if path.endswith(".json"):
        try:
            with open(path) as f:
                return json.load(f)
        except (OSError, ValueError) as e:
            fail(f"{path}: cannot read the report: {e}")
    if not os.path.isfile(path):
        fail(f"{path}: no such run file")
    cached = path[: -len(".h5")] + ".report.json" if path.endswith(".h5") else path + ".report.json"
    if not (os.path.isfile(cached) and os.path.getmtime(cached) >= os.path.getmtime(path)):
        done = subprocess.run([rubble, "analyze", path, "--json", cached],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if done.returncode != 0:
            last = (done.stderr.strip().splitlines() or ["no message"])[-1]
            fail(f"{path}: rubble analyze failed (exit {done.returncode}): {last}")
    return report_of(cached, rubble)


def rounded(x, digits=3):
    return "" if x is None else round(float(x), digits)


def row_of(name, report):
    m = report.get("mechanisms") or {}
    if not m.get("available"):
        fail(f"{name}: the report has no mechanisms (a run without the frame's layout?)")
    primary = m.get("primary_collapse") or {}
    hammers = m.get("hammer_events") or []
    wave = m.get("catastrophic_wave_event") or {}
    tilt = m.get("slab_tilt") or {}
    punched = m.get("punched_floors") or []
    return {
        "run": name,
        "collapse": (report.get("classification") or {}).get("collapse", ""),
        "dr": rounded((report.get("demolition") or {}).get("dr"), 4),
        "failed_after_removal": (report.get("failures") or {}).get("failed_after_removal", ""),
        "primary_point": primary.get("point") or "",
        "primary_time": rounded(primary.get("time")),
        "primary_extent": primary.get("extent") or "",
        "hammers": len(hammers),
        "first_hammer_time": rounded(min((h["time"] for h in hammers), default=None)),
        "hammer_floors": " ".join(f"{h['floor_from']}->{h['floor_hit']}" for h in hammers),
        "elastic_waves": sum(1 for h in hammers if h.get("elastic_wave")),
        "wave": bool(m.get("catastrophic_wave")),
        "wave_start": rounded(wave.get("start")) if m.get("catastrophic_wave") else "",
        "wave_end": rounded(wave.get("end")) if m.get("catastrophic_wave") else "",
        "wave_floors": " ".join(str(f) for f in wave.get("floors", [])) if m.get("catastrophic_wave") else "",
        "base_cut_columns": m.get("base_cut_columns", 0),
        "punched_floors": " ".join(f"{p['floor']}@{p['time']:.2f}" for p in punched),
        "dragged_panels": m.get("dragged_panels", 0),
        "falling_slabs": tilt.get("falling_panels", 0),
        "tilted_slabs": tilt.get("tilted_panels", 0),
        "median_tilt_deg": rounded(tilt.get("median_tilt_deg"), 1),
    }


def found_counts(rows):
    """In how many rows each mechanism was found."""
    return {
        "primary at A": sum(r["primary_point"] == "A" for r in rows),
        "local primary collapse": sum(r["primary_extent"] == "local" for r in rows),
        "hammer": sum(r["hammers"] > 0 for r in rows),
        "elastic wave after a hammer": sum(r["elastic_waves"] > 0 for r in rows),
        "catastrophic wave": sum(bool(r["wave"]) for r in rows),
        "base cutting": sum(r["base_cut_columns"] > 0 for r in rows),
        "progressive punching": sum(bool(r["punched_floors"]) for r in rows),
        "drag": sum(r["dragged_panels"] > 0 for r in rows),
    }


def markdown(rows):
    shown = ["run", "collapse", "dr", "failed_after_removal", "primary_point", "primary_time",
             "primary_extent", "first_hammer_time", "hammer_floors", "wave_start",
             "base_cut_columns", "punched_floors", "dragged_panels", "median_tilt_deg"]
    lines = ["| " + " | ".join(shown) + " |", "|" + "---|" * len(shown)]
    for r in rows:
        lines.append("| " + " | ".join(str(r[c]) for c in shown) + " |")
    n = len(rows)
    lines.append("")
    lines.append("Found in: " + "; ".join(f"{k} {v} of {n}" for k, v in found_counts(rows).items()))
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("inputs", nargs="+", help="report JSON files or run files")
    parser.add_argument("--rubble", default="rubble", help="the rubble binary for run files")
    parser.add_argument("--csv", help="write the rows to this CSV file")
    parser.add_argument("--markdown", action="store_true", help="print a markdown table")
    args = parser.parse_args()
    rows = [row_of(path, report_of(path, args.rubble)) for path in args.inputs]
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=COLUMNS, lineterminator="\n")
            writer.writeheader()
            writer.writerows(rows)
    if args.markdown or not args.csv:
        print(markdown(rows))


if __name__ == "__main__":
    main()
