#!/usr/bin/env python3
"""The five boundaries of the paper's phase diagram per beta, from the committed sweep tables
(docs/STUDIES.md, "Boundaries"): alpha_y,I (first yield under the service load applied
statically), alpha_u,I (the intact frame fails under its service load; decided only by an
equilibrium that converged), alpha_c,D (the first failure after the removal), the collapse
onset (DR > 0) and total collapse (DR >= 0.9).

The three bisected boundaries come from the bisections' runs: the bracket is the highest value
that fails below the lowest value that holds. Where several sources cover a beta the last one
listed wins (a refinement after the bisection it refines). The two final-state boundaries come
from the ensemble phase rows (`rubble sweep examples/sweep-phase-beta*.toml`): the onset lies
between the largest alpha with a mean DR > 0 and the next alpha, where every member has DR 0;
total collapse between the largest alpha where most members end total and the next alpha.

Usage: scripts/boundaries_table.py [--studies docs/studies] [--csv OUT] [--markdown]
"""
import argparse
import csv
import math
import os
import sys

# (boundary, runs or ensemble table, reading, sweep file) in priority order (later wins).
SOURCES = [
    ("alpha_y_I", "boundaries-yield-runs.csv", "static solve", "sweep-boundaries-yield.toml"),
    ("alpha_y_I", "boundaries-yield-refine-runs.csv", "static solve",
     "sweep-boundaries-yield-refine.toml"),
    ("alpha_u_I", "boundary-runs.csv", "exact; dynamic relaxation to 1 s",
     "sweep-boundaries.toml"),
    ("alpha_u_I", "boundaries-ultimate-runs.csv", "table; relaxed until converged",
     "sweep-boundaries-ultimate.toml"),
    ("alpha_c_D", "boundary-runs.csv", "exact", "sweep-boundaries.toml"),
    ("alpha_c_D", "reading-phi-th-runs.csv", "table", "sweep-reading-phi-th.toml"),
] + [
    # The final-state boundaries of each ensemble phase row.
    (kind, f"phase-beta{row}.csv", "table; ensemble", f"sweep-phase-beta{row}.toml")
    for kind in ("collapse_onset", "total_collapse") for row in ("0", "02", "04", "06", "08")
]
BOUNDARIES = ["alpha_y_I", "alpha_u_I", "alpha_c_D", "collapse_onset", "total_collapse"]
BETAS = [0.0, 0.2, 0.4, 0.6, 0.8]


def number(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def outcome(kind, row):
    """'fail', 'hold' or None (undecided) of one bisection run."""
    if row.get("status") != "completed":
        return None
    service, end = row.get("service_status"), row.get("end_phase")
    converged = row.get("equilibrium_converged")
    if kind == "alpha_y_I":
        if service == "intact" and converged != "false":
            return "hold"
        return "fail" if service in ("plasticised", "failed") else None
    if kind == "alpha_u_I":
        if service == "failed" or end == "service-failure":
            return "fail"
        # A run file of a sweep that did not record convergence counts as its sweep decided.
        return "hold" if converged != "false" else None
    if kind == "alpha_c_D":
        if service == "failed":
            return None
        after = number(row.get("failed_after_removal"))
        if math.isnan(after):
            return None
        return "fail" if after > 0 else "hold"
    raise ValueError(kind)


def bisected(kind, rows):
    """{beta: (low, high)} from a bisection's runs of `kind`."""
    by_beta = {}
    for r in rows:
        if r.get("boundary") != kind:
            continue
        o = outcome(kind, r)
        if o is None:
            continue
        b = round(number(r["frame.beta"]), 6)
        by_beta.setdefault(b, {"fail": [], "hold": []})[o].append(number(r["frame.alpha"]))
    out = {}
    for b, v in by_beta.items():
        low = max(v["fail"]) if v["fail"] else math.nan
        high = min(v["hold"]) if v["hold"] else math.nan
        if not math.isnan(low) and not math.isnan(high) and low >= high:
            sys.exit(f"boundaries_table.py: {kind} at beta = {b}: a failing value {low} "
                     f"above a holding value {high} in the same source")
        out[b] = (low, high)
    return out


def final_state(kind, rows):
    """{beta: (low, high, members)} from an ensemble phase row."""
    pts = sorted(rows, key=lambda r: number(r["frame.alpha"]))
    if not pts:
        return {}
    b = round(number(pts[0]["frame.beta"]), 6)
    alphas = [number(r["frame.alpha"]) for r in pts]
    if kind == "collapse_onset":
        inside = [i for i, r in enumerate(pts) if number(r["dr_mean"]) > 0]
    else:
        inside = [i for i, r in enumerate(pts) if number(r["p_total"]) > 0.5]
    if not inside:
        return {b: (math.nan, alphas[0], pts[0]["members"])}
    i = max(inside)
    low = alphas[i]
    high = math.nan
    if i + 1 < len(pts):
        nxt = pts[i + 1]
        settled = (number(nxt["dr_mean"]) == 0 and number(nxt["dr_sd"] or 0) == 0
                   if kind == "collapse_onset" else number(nxt["p_total"]) <= 0.5)
        if settled:
            high = alphas[i + 1]
    members = min(int(number(r["members"])) for r in pts)
    return {b: (low, high, members)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--studies", default=os.path.join(os.path.dirname(__file__), "..", "docs",
                                                      "studies"))
    ap.add_argument("--csv", help="write the table here")
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    a = ap.parse_args()

    result = {}  # (kind, beta) -> (low, high, reading, sweep, note)
    for kind, name, reading, sweep in SOURCES:
        path = os.path.join(a.studies, name)
        if not os.path.exists(path):
            continue
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        if kind in ("collapse_onset", "total_collapse"):
            for b, (low, high, members) in final_state(kind, rows).items():
                result[(kind, b)] = (low, high, reading, sweep, f"{members} members a point")
        else:
            for b, (low, high) in bisected(kind, rows).items():
                result[(kind, b)] = (low, high, reading, sweep, "")

    header = ["beta"]
    for k in BOUNDARIES:
        header += [k, k + "_low", k + "_high", k + "_source"]
    table = []
    for b in BETAS:
        row = [f"{b:g}"]
        for k in BOUNDARIES:
            low, high, reading, sweep, note = result.get((k, b), (math.nan,) * 2 + ("",) * 3)
            mid = (low + high) / 2
            fmt = lambda x: "" if math.isnan(x) else f"{x:.6g}"
            src = f"examples/{sweep} ({reading}{'; ' + note if note else ''})" if sweep else ""
            row += [fmt(mid), fmt(low), fmt(high), src]
        table.append(row)

    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(header)
            w.writerows(table)
    if a.markdown or not a.csv:
        print("| beta | " + " | ".join(BOUNDARIES) + " |")
        print("|---" * (len(BOUNDARIES) + 1) + "|")
        for row in table:
            cells = []
            for j in range(len(BOUNDARIES)):
                mid, low, high = row[1 + 4 * j:4 + 4 * j]
                if mid:
                    cells.append(f"**{float(mid):.3f}** [{float(low):.4g}, {float(high):.4g}]")
                elif low or high:
                    cells.append(f"[{low or '?'}, {high or '?'}]")
                else:
                    cells.append("")
            print(f"| {row[0]} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
