"""Shared fixtures of the Python module's tests (run by ctest as `python_module`, or by hand:
PYTHONPATH=build/python python3 -m pytest python/tests)."""

import csv
import os
import pathlib

import pytest

SOURCE_DIR = pathlib.Path(os.environ.get("RUBBLE_SOURCE_DIR",
                                         pathlib.Path(__file__).resolve().parents[2]))
EXAMPLES = SOURCE_DIR / "examples"


def write_csv(path, columns, rows):
    """A CSV file of a header and rows, as the sweeps' tables are (the scripts' test inputs)."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        w.writerows(rows)


def rubble_binary():
    """The CLI (ctest sets RUBBLE_BINARY), else build/apps/rubble beside the sources."""
    path = os.environ.get("RUBBLE_BINARY", str(SOURCE_DIR / "build" / "apps" / "rubble"))
    return path if os.path.exists(path) else None


@pytest.fixture(scope="session")
def examples():
    return EXAMPLES


# A short column removal on the demo's frame, cut to one storey and 0.3 s (equilibrium at
# ~0.18 s, the removal, the first failures): a frame run file with every dataset, in seconds.
DEMO_SHORT = {"frame.cells": [2, 2, 1], "simulation.t_end": 0.3}


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory):
    import rubble

    path = tmp_path_factory.mktemp("demo") / "demo.h5"
    scene = rubble.load_scene(EXAMPLES / "demo-collapse.toml", overrides=DEMO_SHORT)
    sim = rubble.Simulation(scene, threads=1)
    result = sim.run(path)
    assert result["status"] == "completed", result
    return path, result
