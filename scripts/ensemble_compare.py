#!/usr/bin/env python3
"""Compare method variants of a chaotic collapse against a reference ensemble.

Each run is a pair NAME-sSEED.json (rubble run --summary-json) and NAME-sSEED.analysis.json
(rubble analyze --json) in DIR. For every measure the reference ensemble gives mean and
spread (sample standard deviation); a variant's error is |variant mean - reference mean| in
units of the reference spread (the "z" column; the spread is floored at 1 % of the reference
mean), alongside its own spread, steps and wall time.

  scripts/ensemble_compare.py DIR --reference ref [--csv out.csv] [--markdown]
"""
import argparse
import collections
import csv
import glob
import json
import math
import os
import re
import statistics
import sys

RESOLUTION = 0.01  # smallest yardstick, as a fraction of the reference mean

MEASURES = [
    ("dr", "demolition ratio DR"),
    ("failed", "failed elements"),
    ("first_failure", "first failure after the removal [s]"),
    ("fragments", "fragments"),
    ("ml_exponent", "fragment-mass ML exponent"),
    ("m1_mf", "M1/MF"),
    ("end_time", "end time (at rest) [s]"),
]


def measures(summary, analysis):
    removal = summary.get("removal_time") or 0.0
    first = analysis["failures"].get("first_failure_after_removal")
    ml = analysis["mass_distribution"].get("ml_fit") or {}
    return {
        "dr": analysis["demolition"].get("dr"),
        "failed": summary.get("failed_elements"),
        "first_failure": None if first is None else first - removal,
        "fragments": analysis["fragments"].get("count"),
        "ml_exponent": ml.get("alpha") if isinstance(ml, dict) and ml.get("valid") else None,
        "m1_mf": analysis["fragments"].get("M1_over_MF"),
        "end_time": summary.get("time", 0.0) - removal,
        "collapse": analysis["classification"].get("collapse"),
        "steps": summary.get("steps"),
        "wall_s": summary.get("wall_time_s"),
        "dt": summary.get("dt"),
        "end_phase": summary.get("end_phase"),
    }


def load(directory):
    runs = collections.defaultdict(list)
    for path in sorted(glob.glob(os.path.join(directory, "*-s*.json"))):
        if path.endswith(".analysis.json"):
            continue
        m = re.match(r"(.+)-s(\d+)\.json$", os.path.basename(path))
        apath = path[: -len(".json")] + ".analysis.json"
        if not m or not os.path.exists(apath):
            continue
        with open(path) as f, open(apath) as g:
            runs[m.group(1)].append(measures(json.load(f), json.load(g)))
    return runs


def stats(values):
    values = [v for v in values if isinstance(v, (int, float)) and math.isfinite(v)]
    if not values:
        return None, None, 0
    mean = statistics.fmean(values)
    spread = statistics.stdev(values) if len(values) > 1 else 0.0
    return mean, spread, len(values)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir")
    ap.add_argument("--reference", default="ref")
    ap.add_argument("--csv")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--only", nargs="*", help="variant names to show (default: all)")
    a = ap.parse_args()
    runs = load(a.dir)
    if a.reference not in runs:
        sys.exit(f"ensemble_compare: no runs named {a.reference}-sN in {a.dir}")
    ref = runs[a.reference]
    rows = []
    names = [a.reference] + sorted(n for n in runs if n != a.reference)
    if a.only:
        names = [n for n in names if n in a.only or n == a.reference]
    for name in names:
        rs = runs[name]
        steps, _, _ = stats([r["steps"] for r in rs])
        wall, _, _ = stats([r["wall_s"] for r in rs])
        classes = collections.Counter(r["collapse"] for r in rs)
        for key, label in MEASURES:
            rmean, rspread, _ = stats([r[key] for r in ref])
            mean, spread, count = stats([r[key] for r in rs])
            if mean is None or rmean is None:
                z = None
            else:
                # The yardstick is the ensemble's spread, but never below 1 % of the mean:
                # a measure the perturbation does not move (the first failure, DR = 1) is
                # not resolved finer than that.
                scale = max(rspread or 0.0, RESOLUTION * abs(rmean))
                z = abs(mean - rmean) / scale if scale > 0 else (0.0 if mean == rmean else math.inf)
            rows.append({
                "variant": name, "runs": count, "measure": key, "mean": mean, "spread": spread,
                "ref_mean": rmean, "ref_spread": rspread, "z": z, "dt": rs[0]["dt"],
                "steps": steps, "wall_s": wall,
                "collapse": " ".join(f"{k}:{v}" for k, v in sorted(classes.items())),
            })
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
            w.writeheader()
            w.writerows(rows)
    fmt = lambda v: "n/a" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))
    if a.markdown:
        print("| variant | dt [s] | steps | wall [s] | collapse | " +
              " | ".join(k for k, _ in MEASURES) + " |")
        print("|---" * (5 + len(MEASURES)) + "|")
        for name in names:
            mine = [r for r in rows if r["variant"] == name]
            cells = []
            for r in mine:
                cell = f"{fmt(r['mean'])} ± {fmt(r['spread'])}"
                if name != a.reference:
                    cell += f" (z {fmt(r['z'])})"
                cells.append(cell)
            print(f"| {name} | {fmt(mine[0]['dt'])} | {fmt(mine[0]['steps'])} | "
                  f"{fmt(mine[0]['wall_s'])} | {mine[0]['collapse']} | " + " | ".join(cells) + " |")
    else:
        for r in rows:
            print(" ".join(f"{k}={fmt(v)}" for k, v in r.items()))


if __name__ == "__main__":
    main()
