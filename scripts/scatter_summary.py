#!/usr/bin/env python3
"""The spread of alpha_c,D over material realisations (docs/studies/scatter.md): from the
boundaries.csv of `rubble sweep examples/sweep-scatter.toml` (one row per correlation length and
seed) and that of the deterministic reference (examples/sweep-scatter-reference.toml), per
correlation length the realisations decided, their mean, sample standard deviation, min and max
of alpha_c,D (the bracket's middle), the mean's shift from the reference and how many
realisations lie below the reference's bracket, overlapping it and above it.

Usage: scripts/scatter_summary.py SCATTER/boundaries.csv REFERENCE/boundaries.csv [--csv OUT]
"""
import argparse
import csv
import math
import sys


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scatter")
    ap.add_argument("reference")
    ap.add_argument("--csv", help="write the summary table here too")
    a = ap.parse_args()
    with open(a.reference, newline="") as f:
        ref = next(csv.DictReader(f))
    r_mid, r_lo, r_hi = (float(ref[k]) for k in ("alpha_c_D", "alpha_c_D_low", "alpha_c_D_high"))
    groups = {}
    with open(a.scatter, newline="") as f:
        for row in csv.DictReader(f):
            groups.setdefault(float(row["correlation_length"]), []).append(row)
    out = []
    for length, rows in sorted(groups.items()):
        done = [float(r["alpha_c_D"]) for r in rows if r["alpha_c_D"]]
        n = len(done)
        mean = sum(done) / n if n else math.nan
        sd = math.sqrt(sum((x - mean) ** 2 for x in done) / (n - 1)) if n > 1 else math.nan
        below = sum(float(r["alpha_c_D_high"]) <= r_lo for r in rows if r["alpha_c_D"])
        above = sum(float(r["alpha_c_D_low"]) >= r_hi for r in rows if r["alpha_c_D"])
        out.append({
            "correlation_length": length, "realisations": len(rows), "decided": n,
            "mean": round(mean, 5), "sd": round(sd, 5), "cv": round(sd / mean, 4),
            "min": min(done) if done else "", "max": max(done) if done else "",
            "reference": r_mid, "mean_shift": round(mean - r_mid, 5),
            "below_reference": below, "overlapping_reference": n - below - above,
            "above_reference": above,
        })
    w = csv.DictWriter(sys.stdout, fieldnames=list(out[0]))
    w.writeheader()
    w.writerows(out)
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(out[0]))
            w.writeheader()
            w.writerows(out)


if __name__ == "__main__":
    main()
