#!/usr/bin/env python3
"""A run file and a sweep's table with pandas and matplotlib (docs/python.md, "Tables for pandas").

Loads a run file, tabulates its frames (DR(t), failed elements, energies) and its failures,
plots DR(t), the energy terms' changes and the fragment-mass distribution p(m / M_tot) to PNG
files, and, given a sweep's folder or table, tabulates and plots DR against alpha:

    python3 examples/python_collapse.py                   # writes out/python/collapse.h5
    python3 examples/analysis.py out/python/collapse.h5 --out out/analysis
    python3 examples/analysis.py RUN.h5 --sweep out/sweep-dir    # or --sweep DIR/table.csv

Needs pandas and matplotlib (Debian: python3-pandas, python3-matplotlib). Cells start with
`# %%` (Jupyter, VS Code and Spyder run them one by one; there the defaults below are used).
"""

# %% Setup: the module, pandas, matplotlib without a display
import argparse
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import rubble  # noqa: E402

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("run_file", nargs="?", default="out/python/collapse.h5",
                    help="a run file (default: the one examples/python_collapse.py writes)")
parser.add_argument("--out", default="out/analysis", help="folder of the PNG files")
parser.add_argument("--sweep", help="a sweep's output folder or one of its CSV tables")
# A notebook kernel's argv is its own: the defaults there.
in_kernel = "ipykernel" in sys.modules or __name__ != "__main__"
args = parser.parse_args([] if in_kernel else sys.argv[1:])
out = pathlib.Path(args.out)
out.mkdir(parents=True, exist_ok=True)
pd.set_option("display.width", 120)
print(f"rubble {rubble.__version__}, pandas {pd.__version__}, matplotlib {matplotlib.__version__}")

# %% 1. The run: one row per frame, one row per failed element
with rubble.RunFile(args.run_file) as run:
    series = run.series_frame()       # failed/removed elements, DR, energies; index time [s]
    failures = run.failures_frame()   # time, element, cause (, kind, storey)
    energies = run.energies_frame()   # the energy terms and their total [J]; index time [s]
    attributes = run.attributes
print(f"{args.run_file}: {len(series)} frames, t = {series.index[0]:.3f} .. "
      f"{series.index[-1]:.3f} s, {len(failures)} elements gone")
print(series[["failed_elements", "dr", "kinetic", "total"]].iloc[:: max(1, len(series) // 8)])
removal_time = attributes.get("removal_time", float("nan"))

# %% 2. Failures by cause (and member kind where the run is a generated frame)
by = ["cause", "kind"] if "kind" in failures else ["cause"]
print(failures.groupby(by, observed=True).size().rename("elements").to_string())

# %% 3. DR(t), total and per floor, with the failed elements on a second axis
fig, ax = plt.subplots(figsize=(6.5, 3.8))
ax.plot(series.index, series["dr"], label="DR (total)")
for name in series.columns[series.columns.str.startswith("dr_storey_")]:
    ax.plot(series.index, series[name], "--", label="floor " + name.rsplit("_", 1)[1])
if np.isfinite(removal_time):
    ax.axvline(removal_time, color="tab:red", ls=":", lw=1, label="column removed")
ax.set(xlabel="t [s]", ylabel="demolition ratio DR", ylim=(-0.02, 1.02))
ax2 = ax.twinx()
ax2.plot(series.index, series["failed_elements"], color="black", lw=0.8, alpha=0.5)
ax2.set_ylabel("failed elements (thin black line)")
ax.legend(loc="upper left", fontsize=8)
fig.tight_layout()
fig.savefig(out / "dr.png", dpi=110)
plt.close(fig)
print(f"wrote {out / 'dr.png'}")

# %% 4. Energies: each term's change since the first frame, and the total's drift
change = energies - energies.iloc[0]
fig, ax = plt.subplots(figsize=(6.5, 3.8))
for name in change.columns:
    if name != "total" and change[name].abs().max() > 0:
        ax.plot(change.index, change[name] / 1e3, label=name)
ax.plot(change.index, change["total"] / 1e3, "k", lw=1.5, label="total")
ax.set(xlabel="t [s]", ylabel="change since t0 [kJ]", title="Energy budget")
ax.legend(fontsize=7, ncol=2)
fig.tight_layout()
fig.savefig(out / "energies.png", dpi=110)
plt.close(fig)
print(f"wrote {out / 'energies.png'}; total drift {change['total'].abs().max():.3g} J")

# %% 5. p(m): the last frame's fragments, log-binned, and the maximum-likelihood power law
report = rubble.analyze(args.run_file, history=False)
bins = rubble.mass_distribution_frame(report)
fragments = rubble.fragments_frame(args.run_file)
fit = report["mass_distribution"]["ml_fit"]
print(f"{len(fragments)} fragments; heaviest:")
print(fragments[["nodes", "mass", "mass_fraction", "resting"]].head(5).to_string())
fig, ax = plt.subplots(figsize=(5.5, 4))
filled = bins[bins["count"] > 0]
if len(filled):
    ax.loglog(filled.index, filled["density"], "o", label="log-binned")
    if fit["valid"]:
        # p(x) = (alpha - 1) / x_min (x / x_min)^-alpha above x_min, scaled by n_tail / n.
        x = np.geomspace(fit["x_min"], filled["high"].max(), 50)
        scale = fit["n_tail"] / fit["n_total"] * (fit["alpha"] - 1) / fit["x_min"]
        ax.loglog(x, scale * (x / fit["x_min"]) ** -fit["alpha"],
                  label=f"ML fit, exponent {fit['alpha']:.2f}")
    ax.legend()
else:
    ax.text(0.5, 0.5, "no fragments", ha="center", transform=ax.transAxes)
ax.set(xlabel=bins.index.name, ylabel="p(m / M_tot)", title="Fragment masses")
fig.tight_layout()
fig.savefig(out / "mass_distribution.png", dpi=110)
plt.close(fig)
print(f"wrote {out / 'mass_distribution.png'}")

# %% 6. A sweep's table: outcomes per point, DR against alpha per beta
if args.sweep:
    table = rubble.sweep_table(args.sweep)
    print(f"{args.sweep}: {len(table)} points")
    print(table.groupby("collapse_class", observed=True).size().rename("points").to_string())
    if {"frame.alpha", "dr"} <= set(table.columns):
        fig, ax = plt.subplots(figsize=(5.5, 4))
        groups = table.groupby("frame.beta") if "frame.beta" in table else [("", table)]
        for beta, rows in groups:
            rows = rows.sort_values("frame.alpha")
            ax.plot(rows["frame.alpha"], rows["dr"], "o-", label=f"beta = {beta}")
        ax.set(xlabel="alpha", ylabel="DR", ylim=(-0.02, 1.02), title="DR at the end of each run")
        ax.legend()
        fig.tight_layout()
        fig.savefig(out / "sweep_dr.png", dpi=110)
        plt.close(fig)
        print(f"wrote {out / 'sweep_dr.png'}")
