#!/usr/bin/env python3
"""The ensemble phase diagram of every committed phase row in one figure, as the paper's Fig.
figPhases b, with the five boundaries of docs/studies/boundaries.csv, and DR against alpha per
beta with the members' spread, as its Fig. figCol-Alp (docs/STUDIES.md, "The ensemble phase
diagram").

    scripts/phase_figures.py [--studies docs/studies] [--out docs/studies]

Reads `phase-beta*.csv` (a row a grid point: p_total, p_partial, p_none, dr_mean, dr_sd; from
`rubble sweep examples/sweep-phase-beta*.toml`) and `boundaries.csv` (from
scripts/boundaries_table.py), and writes `phase-ensemble.png` (each point's members by class,
the boundaries with their brackets, the paper's alpha_c,D) and `phase-dr_alpha.png`. Needs
matplotlib (Debian: python3-matplotlib).
"""
import argparse
import csv
import glob
import math
import os
import re
import sys

# The paper's simulated alpha_c,D (Table DYN_omega through Eq. alfac_sym:
# scripts/paper_boundaries.py).
PAPER_ALPHA_C_D = {0.0: 1.423, 0.2: 0.726, 0.4: 0.656, 0.6: 0.606, 0.8: 0.568}
BOUNDARIES = [  # column of boundaries.csv, label, line style, colour
    ("alpha_y_I", "alpha_y,I (first yield, static)", ":", "tab:gray"),
    ("alpha_u_I", "alpha_u,I (fails in service)", "-.", "tab:purple"),
    ("alpha_c_D", "alpha_c,D (first failure after the removal)", "-", "black"),
    ("collapse_onset", "collapse onset (DR > 0)", "--", "tab:blue"),
    ("total_collapse", "total collapse (DR >= 0.9)", "--", "tab:brown"),
]
CLASSES = [("p_total", "total", "tab:red"), ("p_partial", "partial", "tab:orange"),
           ("p_none", "none", "tab:green")]


def number(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def phase_rows(studies):
    """{beta: [row, ...]} of every phase-beta*.csv, rows by alpha."""
    rows = {}
    for path in sorted(glob.glob(os.path.join(studies, "phase-beta*.csv"))):
        if not re.fullmatch(r"phase-beta\d+\.csv", os.path.basename(path)):
            continue  # a row's members (-runs.csv) or mechanisms
        for r in read_csv(path):
            beta, alpha = number(r.get("frame.beta")), number(r.get("frame.alpha"))
            if math.isnan(beta) or math.isnan(alpha):
                sys.exit(f"phase_figures.py: {path}: a row without frame.alpha and frame.beta")
            r["alpha"], r["beta"] = alpha, beta
            rows.setdefault(beta, []).append(r)
    for beta in rows:
        rows[beta].sort(key=lambda r: r["alpha"])
    return rows


def draw_phase(plt, rows, bounds, path):
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    width = 0.1  # of a point's bar of members, in beta
    labelled = set()
    for beta, points in rows.items():
        for r in points:
            left = beta - width / 2
            for key, name, colour in CLASSES:
                share = number(r.get(key))
                if math.isnan(share) or share <= 0:
                    continue
                ax.barh(r["alpha"], share * width, left=left, height=0.035, color=colour,
                        edgecolor="black", linewidth=0.3,
                        label=None if name in labelled else f"members {name}")
                labelled.add(name)
                left += share * width
    for column, label, style, colour in BOUNDARIES:
        # A beta without the boundary breaks the line (NaN): no value is drawn between rows.
        xs, ys, lows, highs = [], [], [], []
        for b in sorted(bounds, key=lambda b: number(b["beta"])):
            v = number(b.get(column))
            lo, hi = number(b.get(column + "_low")), number(b.get(column + "_high"))
            xs.append(number(b["beta"]))
            ys.append(v)
            lows.append(0 if math.isnan(v) or math.isnan(lo) else v - lo)
            highs.append(0 if math.isnan(v) or math.isnan(hi) else hi - v)
        if any(not math.isnan(y) for y in ys):
            ax.errorbar(xs, ys, yerr=[lows, highs], linestyle=style, marker=".", capsize=3,
                        color=colour, linewidth=1.2, label=label)
    ax.plot(list(PAPER_ALPHA_C_D), list(PAPER_ALPHA_C_D.values()), "s", color="tab:blue",
            markerfacecolor="none", label="paper alpha_c,D (Table DYN_omega)")
    ax.set_xlabel("beta")
    ax.set_ylabel("alpha")
    ax.set_xlim(-0.1, 0.9)
    ax.set_title("Ensemble phase diagram: each point's members by final class")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_dr(plt, rows, path):
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for beta, points in sorted(rows.items()):
        alphas = [r["alpha"] for r in points]
        means = [number(r.get("dr_mean")) for r in points]
        sds = [0 if math.isnan(number(r.get("dr_sd"))) else number(r.get("dr_sd")) for r in points]
        ax.errorbar(alphas, means, yerr=sds, marker="o", capsize=3, label=f"beta = {beta:g}")
    ax.set_xlabel("alpha")
    ax.set_ylabel("DR (members' mean +- sd)")
    ax.set_ylim(-0.03, 1.05)
    ax.set_title("Demolition ratio against alpha")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--studies", default="docs/studies", help="the committed tables")
    parser.add_argument("--out", default=None, help="where the figures go (default: --studies)")
    args = parser.parse_args()
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        sys.exit("phase_figures.py: needs matplotlib (Debian: apt-get install python3-matplotlib)")
    rows = phase_rows(args.studies)
    if not rows:
        sys.exit(f"phase_figures.py: {args.studies}: no phase-beta*.csv")
    bounds_path = os.path.join(args.studies, "boundaries.csv")
    bounds = read_csv(bounds_path) if os.path.exists(bounds_path) else []
    out = args.out or args.studies
    draw_phase(plt, rows, bounds, os.path.join(out, "phase-ensemble.png"))
    draw_dr(plt, rows, os.path.join(out, "phase-dr_alpha.png"))
    print(f"{out}/phase-ensemble.png, {out}/phase-dr_alpha.png: {len(rows)} rows, "
          f"{sum(len(p) for p in rows.values())} points")


if __name__ == "__main__":
    main()
