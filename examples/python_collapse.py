#!/usr/bin/env python3
"""A column removal on a small RC frame, scripted from Python (docs/python.md).

The demo's 2 x 2 x 2 frame (examples/demo-collapse.toml: alpha = 1.2, brittle, contacts on) is
equilibrated under its service load, a ground-storey column is removed and the collapse runs to
rest; the loop is written out here in Python (what `rubble run` does with the scene's
[protocol]), every frame goes to a run file, and the analysis gives the demolition ratio DR(t),
plotted with matplotlib when it is installed (else printed).

    PYTHONPATH=build/python python3 examples/python_collapse.py            # ~5-10 s
    PYTHONPATH=build/python python3 examples/python_collapse.py --set frame.alpha=1.0
    PYTHONPATH=build/python python3 examples/python_collapse.py --quick    # one storey, ~5 s

Cells start with `# %%` (Jupyter, VS Code and Spyder run them one by one).
"""

# %% Setup: the module and the example's options
import argparse
import pathlib
import sys

import numpy as np

import rubble

HERE = pathlib.Path(__file__).resolve().parent
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", default="out/python", help="output folder (run file, plot)")
parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="scene override, as rubble run --set (repeatable)")
parser.add_argument("--quick", action="store_true", help="one storey (2 x 2 x 1 cells)")
parser.add_argument("--threads", type=int, default=0, help="0: as rubble run")
args = parser.parse_args() if __name__ == "__main__" else parser.parse_args([])
out = pathlib.Path(args.out)
out.mkdir(parents=True, exist_ok=True)
print(f"rubble {rubble.__version__}")

# %% 1. The scene: the demo frame, with overrides like the CLI's --set
overrides = (["frame.cells=[2,2,1]"] if args.quick else []) + args.set
scene = rubble.load_scene(HERE / "demo-collapse.toml", overrides=overrides)
print(scene)

# %% 2. The simulation: model, integrator (verlet here) and clock
sim = rubble.Simulation(scene, threads=args.threads)
steps_per_frame = max(1, round(scene.output_interval / sim.dt))
print(sim, f"dt = {sim.dt:.3g} s, a frame every {steps_per_frame} steps")

# The node state is numpy views onto the engine's arrays (no copies): they follow the run.
z = sim.positions[:, 2]          # a view: it will show the heights of later instants
z0 = z.copy()                    # a copy: the heights now
print(f"{sim.num_nodes} nodes, {sim.masses.sum():.0f} kg, top at z = {z0.max():.2f} m")

# The [protocol]'s thresholds of the scene (docs/scene-format.md), as numbers here.
RELAX_DAMPING = 40.0      # [1/s] protocol.relax_damping
RELAX_T_MAX = 1.0         # [s] protocol.relax_t_max
REST_KE = 1.0             # [J] protocol.rest_kinetic_energy
REST_DURATION = 0.05      # [s] protocol.rest_duration
REST_RELATIVE = 0.01      # protocol.rest_relative (of the peak since the removal)
T_MAX = 6.0               # [s] simulation.t_end

run_path = out / "collapse.h5"
writer = rubble.RunWriter(run_path, sim)
writer.append(sim)  # frame 0: the initial state


def advance_frame():
    """One output interval, then a frame in the run file; the kinetic energy after it."""
    sim.advance(steps_per_frame)
    writer.append(sim)
    return sim.energies()["kinetic"]


# %% 3. Equilibrium under the service load: damped dynamic relaxation until at rest
sim.global_damping = RELAX_DAMPING
quiet_since = None
while sim.time < RELAX_T_MAX:
    ke = advance_frame()
    if sim.failures:
        sys.exit(f"an element failed under the service load at t = {sim.time:.3f} s")
    quiet_since = (quiet_since or sim.time) if ke < REST_KE else None
    if quiet_since is not None and sim.time - quiet_since >= REST_DURATION:
        break
sim.global_damping = 0.0   # the collapse runs undamped (the elements damp internally)
sim.record_service_moments()
print(f"equilibrium at t = {sim.time:.3f} s: largest sag {(z0 - z).max() * 1e3:.1f} mm")

# %% 4. Remove the column: its elements go (cause "removed") at this instant
sim.remove_columns()
writer.set_attribute("removal_time", sim.time)  # the analysis measures DR from here
print(f"removed {len(sim.removal_elements)} elements of the column at t = {sim.time:.3f} s")

# %% 5. The collapse, frame by frame, until the rubble is at rest
peak, quiet_since = 0.0, None
while sim.time < T_MAX:
    ke = advance_frame()
    peak = max(peak, ke)
    at_rest = ke < REST_KE or ke < REST_RELATIVE * peak
    quiet_since = (quiet_since or sim.time) if at_rest else None
    if quiet_since is not None and sim.time - quiet_since >= REST_DURATION:
        break
failed = sum(1 for _, _, cause in sim.failures if cause != "removed")
writer.set_attribute("end_phase", "rest" if sim.time < T_MAX else "t_end")
frames = writer.num_frames
writer.close("completed")
print(f"at rest at t = {sim.time:.3f} s: {failed} elements failed, {frames} frames in {run_path}")

# %% 6. Read the run back frame by frame (numpy arrays, through the engine's RunReader)
with rubble.RunFile(run_path) as run:
    heights = [(run[k]["time"], run[k]["positions"][:, 2].mean()) for k in range(0, len(run), 20)]
print("mean node height [m]:", ", ".join(f"{h:.2f} (t = {t:.2f} s)" for t, h in heights))

# %% 7. The analysis (the report of `rubble analyze --json`, as a dict) and DR(t)
report = rubble.analyze(run_path)
t = np.array(report["dr_history"]["time"])
dr = np.array(report["dr_history"]["dr"])
print(f"DR = {report['demolition']['dr']}, {report['fragments']['count']} fragments, "
      f"collapse: {report['classification']['collapse']}")
try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    print("matplotlib not installed: DR(t) as a table")
    for ti, d in zip(t[::10], dr[::10]):
        print(f"  t = {ti:5.2f} s   DR = {d:.3f}")
else:
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(t, dr, label="total")
    for storey, series in zip(report["dr_history"]["storeys"], report["dr_history"]["dr_per_storey"]):
        ax.plot(t, series, "--", label=f"floor {storey}")
    ax.axvline(report["run"]["removal_time"], color="grey", lw=0.8, label="column removed")
    ax.set(xlabel="t [s]", ylabel="DR", title="Demolition ratio", ylim=(-0.02, 1.02))
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "demolition_ratio.png", dpi=120)
    print(f"plot: {out / 'demolition_ratio.png'}")
