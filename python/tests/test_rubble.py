"""The Python module `rubble` (docs/python.md): scenes, simulations, zero-copy state views, run
files and the analysis."""

import gc
import json
import math
import re
import subprocess

import numpy as np
import pytest

import rubble
from conftest import rubble_binary

G = 9.81

# One free sphere, no ground, no elements: free fall from z0 (dt given: nothing to estimate it).
FREE_FALL = """
simulation.t_end = 1.0
simulation.dt = 1e-3
simulation.integrator = "{integrator}"
simulation.gravity = [0.0, 0.0, -9.81]
contact.ground = false
node = [ {{ id = 0, x = [0.0, 0.0, 10.0], radius = 0.1, mass = 2.0 }} ]
"""

# Free fall under constant gravity is a polynomial of degree 2: both integrators reproduce it
# to round-off (z ~ 10 m, 1000 steps).
FREE_FALL_TOLERANCE_M = 1e-9
# The cantilever's tip under its static load after 0.5 s of damped motion (damping ratio ~0.45,
# 8 lumped masses; examples/cantilever.toml): within 1 % of P L^3 / (3 E I).
CANTILEVER_TOLERANCE = 0.01


def free_fall(integrator="verlet"):
    return rubble.Simulation(rubble.parse_scene(FREE_FALL.format(integrator=integrator)))


def test_version():
    assert re.fullmatch(r"\d+\.\d+\.\d+", rubble.__version__)
    assert rubble.run_file_format_version >= 1


# ---- scenes ----------------------------------------------------------------------------


def test_scene_from_file(examples):
    scene = rubble.load_scene(examples / "cantilever.toml")
    assert (scene.num_nodes, scene.num_elements) == (9, 8)
    assert scene.source_path.endswith("cantilever.toml")
    assert scene.integrator == "gear5" and scene.t_end == 0.5 and scene.dt is None
    assert "[[element]]" in scene.text


def test_scene_from_string_and_overrides(examples):
    text = (examples / "demo-collapse.toml").read_text()
    full = rubble.parse_scene(text)
    assert full.has_frame and full.has_protocol
    smaller = rubble.parse_scene(text, overrides={"frame.cells": [1, 1, 1], "frame.alpha": 1.1})
    assert 0 < smaller.num_nodes < full.num_nodes
    # The CLI's --set spelling, and load_scene with the same overrides, agree.
    same = rubble.load_scene(examples / "demo-collapse.toml",
                             overrides=["frame.cells=[1,1,1]", "frame.alpha=1.1"])
    assert (same.num_nodes, same.num_elements) == (smaller.num_nodes, smaller.num_elements)
    assert rubble.parse_scene(text, overrides={"simulation.integrator": "gear5"}).integrator == "gear5"


@pytest.mark.parametrize("text, key", [
    ("simulation.t_end = -1.0\nnode = [ { id = 0, x = [0.0, 0.0, 1.0] } ]", "simulation.t_end"),
    ("[simulation]\nt_end = 1.0\n[frame]\ncells = [2, 2, 2]\nalpha = 'big'", "frame.alpha"),
    ("this is not TOML", None),
])
def test_bad_scene_raises_one_line(text, key):
    with pytest.raises(rubble.InputError) as err:
        rubble.parse_scene(text, name="bad.toml")
    message = str(err.value)
    assert isinstance(err.value, ValueError)
    assert "\n" not in message and message.startswith("bad.toml")
    if key:
        assert key in message


def test_bad_file_and_override(examples, tmp_path):
    with pytest.raises(rubble.InputError, match="missing.toml"):
        rubble.load_scene(tmp_path / "missing.toml")
    with pytest.raises(rubble.InputError, match="alphaa"):
        rubble.load_scene(examples / "demo-collapse.toml", overrides={"frame.alphaa": 1.0})


# ---- simulation -------------------------------------------------------------------------


@pytest.mark.parametrize("integrator", ["verlet", "gear5"])
def test_free_fall(integrator):
    sim = free_fall(integrator)
    assert sim.integrator == integrator and sim.dt == 1e-3 and sim.num_nodes == 1
    e0 = sim.energies()
    sim.advance(500)
    assert sim.steps == 500 and sim.time == pytest.approx(0.5, abs=1e-15)
    t = sim.time
    assert sim.positions[0, 2] == pytest.approx(10.0 - 0.5 * G * t * t, abs=FREE_FALL_TOLERANCE_M)
    assert sim.positions[0, :2].tolist() == [0.0, 0.0]
    assert sim.velocities[0, 2] == pytest.approx(-G * t, abs=FREE_FALL_TOLERANCE_M)
    e = sim.energies()
    assert set(e) == {"kinetic", "elastic", "gravitational", "external", "damping", "plastic",
                      "contact_elastic", "contact_dissipated", "removed", "total"}
    assert e["kinetic"] == pytest.approx(0.5 * 2.0 * (G * t) ** 2, rel=1e-9)
    assert e["total"] == pytest.approx(e0["total"], abs=1e-9 * abs(e0["gravitational"]))


def test_cantilever_static_deflection(examples):
    sim = rubble.Simulation(rubble.load_scene(examples / "cantilever.toml"))
    steps = math.ceil(0.5 / sim.dt)
    sim.advance(steps)
    exact = 10e3 * 4.0**3 / (3 * 30e9 * 0.3**4 / 12)  # P L^3 / (3 E I) = 0.010535 m
    tip = sim.positions[8]
    assert -tip[2] == pytest.approx(exact, rel=CANTILEVER_TOLERANCE)
    assert sim.energies()["damping"] > 0


def test_remove_columns(examples):
    scene = rubble.load_scene(examples / "demo-collapse.toml", overrides={"frame.cells": [2, 2, 1]})
    sim = rubble.Simulation(scene, threads=1)
    assert sim.intact.all() and sim.failures == []
    sim.remove_columns()
    removed = sim.removal_elements
    assert removed
    assert not sim.intact[removed].any() and sim.intact.sum() == sim.num_elements - len(removed)
    assert {cause for _, _, cause in sim.failures} == {"removed"}
    assert np.all(sim.failure_time[removed] == sim.time)
    assert np.isinf(np.delete(sim.failure_time, removed)).all()


# ---- zero-copy views --------------------------------------------------------------------


def test_views_share_the_state():
    sim = free_fall("verlet")
    x = sim.positions
    assert x.shape == (1, 3) and x.dtype == np.float64 and not x.flags.owndata
    sim.advance(10)
    assert x[0, 2] == sim.positions[0, 2] < 10.0  # the same memory, moved on
    assert np.shares_memory(x, sim.positions)
    with pytest.raises(ValueError):
        x[0, 2] = 0.0  # positions: read-only (set_positions restarts the integrator)
    for name, shape in [("orientations", (1, 4)), ("masses", (1,)), ("radii", (1,)),
                        ("angular_velocities", (1, 3))]:
        assert getattr(sim, name).shape == shape
    assert sim.orientations[0].tolist() == [0.0, 0.0, 0.0, 1.0]  # (x, y, z, w): identity
    assert sim.masses[0] == 2.0 and sim.radii[0] == 0.1


def test_writing_velocities_changes_the_simulation():
    sim = free_fall("verlet")
    v = sim.velocities
    assert v.flags.writeable
    v[0] = [1.0, 0.0, 2.0]  # thrown up and sideways
    assert sim.velocities[0].tolist() == [1.0, 0.0, 2.0]
    sim.advance(1000)
    t = sim.time
    assert sim.positions[0, 0] == pytest.approx(1.0 * t, abs=FREE_FALL_TOLERANCE_M)
    assert sim.positions[0, 2] == pytest.approx(10.0 + 2.0 * t - 0.5 * G * t * t,
                                                abs=FREE_FALL_TOLERANCE_M)


def test_gear_velocities_via_setter():
    sim = free_fall("gear5")
    assert not sim.velocities.flags.writeable  # gear5 keeps v in its history
    sim.set_velocities(np.array([[0.0, 0.0, 2.0]]))
    sim.advance(1000)
    t = sim.time
    assert sim.positions[0, 2] == pytest.approx(10.0 + 2.0 * t - 0.5 * G * t * t,
                                                abs=FREE_FALL_TOLERANCE_M)
    with pytest.raises(ValueError, match=r"\(1, 3\)"):
        sim.set_velocities(np.zeros((2, 3)))


def test_view_keeps_the_simulation_alive():
    sim = free_fall("verlet")
    sim.advance(100)
    z = sim.positions[0, 2]
    x = sim.positions
    assert isinstance(x.base, rubble.Simulation) and x.base is sim
    del sim
    gc.collect()
    assert x[0, 2] == z  # the simulation lives on as the view's base
    x.base.advance(1)
    assert x[0, 2] < z


# ---- run files --------------------------------------------------------------------------


def read_with_h5py(path):
    """Every dataset and root attribute of a run file, read with h5py (then closed: HDF5 does
    not open a file twice in one process with other locking flags than RunReader's)."""
    h5py = pytest.importorskip("h5py")
    data = {}
    with h5py.File(path, "r") as h5:
        h5.visititems(lambda name, obj: data.__setitem__(name, obj[()])
                      if isinstance(obj, h5py.Dataset) else None)
        attrs = dict(h5.attrs)
    return data, attrs


def test_run_file_equals_h5py(demo_run):
    path, result = demo_run
    h5, attrs = read_with_h5py(path)
    with rubble.RunFile(path) as run:
        assert len(run) == run.num_frames == h5["time"].shape[0] == result["frames"]
        assert run.status == attrs["status"] == "completed"
        np.testing.assert_array_equal(run.times, h5["time"])
        np.testing.assert_array_equal(run.masses, h5["nodes/mass"])
        np.testing.assert_array_equal(run.radii, h5["nodes/radius"])
        np.testing.assert_array_equal(run.node_id, h5["nodes/id"])
        np.testing.assert_array_equal(run.connectivity, h5["elements/connectivity"])
        np.testing.assert_array_equal(run.rest_length, h5["elements/rest_length"])
        np.testing.assert_array_equal(run.initial_positions, h5["nodes/initial_position"])
        assert run.attributes["removal_time"] == attrs["removal_time"] == result["removal_time"]
        for k in (0, len(run) // 2, -1):
            f = run[k]
            i = f["index"]
            assert f["time"] == h5["time"][i] and f["step"] == h5["step"][i]
            np.testing.assert_array_equal(f["positions"], h5["nodes/position"][i])
            np.testing.assert_array_equal(f["velocities"], h5["nodes/velocity"][i])
            np.testing.assert_array_equal(f["angular_velocities"], h5["nodes/angular_velocity"][i])
            # The file stores (w, x, y, z); the engine's and the module's order is (x, y, z, w).
            np.testing.assert_array_equal(f["orientations"],
                                          h5["nodes/orientation"][i][:, [1, 2, 3, 0]])
            np.testing.assert_array_equal(f["intact"], h5["elements/intact"][i] != 0)
            np.testing.assert_array_equal(f["failure_time"], h5["elements/failure_time"])
            np.testing.assert_array_equal(f["failure_cause"], h5["elements/failure_cause"])
            assert f["failure_cause"].dtype == np.int8
            np.testing.assert_array_equal(f["damage"], h5["elements/damage"][i])
            np.testing.assert_array_equal(f["plastic"], h5["elements/plastic"][i])
            for name, value in f["energies"].items():
                assert value == h5["energy/" + name][i], name
        for name, series in run.energies().items():
            np.testing.assert_array_equal(series, h5["energy/" + name], name)
        # The column went and some elements followed by the last frame.
        assert not run[-1]["intact"].all() and run[0]["intact"].all()


def test_frame_arrays_outlive_the_file(demo_run):
    path, _ = demo_run
    run = rubble.RunFile(path)
    f = run.frame(-1)
    run.close()
    assert np.isfinite(f["positions"]).all()
    with pytest.raises(ValueError, match="closed"):
        run.frame(0)
    with pytest.raises(IndexError):
        rubble.RunFile(path).frame(10**6)
    with pytest.raises(rubble.InputError):
        rubble.RunFile(path.parent / "none.h5")


def test_run_writer_from_python(tmp_path):
    sim = free_fall("verlet")
    path = tmp_path / "fall.h5"
    with rubble.RunWriter(path, sim) as writer:
        for _ in range(5):
            writer.append(sim)
            sim.advance(100)
        writer.set_attribute("note", "written from Python")
        assert writer.num_frames == 5
    with rubble.RunFile(path) as run:
        assert run.status == "completed" and run.attributes["note"] == "written from Python"
        np.testing.assert_allclose(run.times, [0.0, 0.1, 0.2, 0.3, 0.4], atol=1e-12)
        assert run[-1]["positions"][0, 2] == pytest.approx(10 - 0.5 * G * 0.4**2,
                                                           abs=FREE_FALL_TOLERANCE_M)


# ---- analysis ---------------------------------------------------------------------------


def test_analysis_dict_is_the_json_report(demo_run, tmp_path):
    path, _ = demo_run
    report = rubble.analyze(path)
    assert set(report) == {"format", "format_version", "run", "options", "frame", "fragments",
                           "mass_distribution", "demolition", "debris", "failures",
                           "classification", "mechanisms", "dr_history", "energy"}
    assert report["format"] == "rubble-analysis"
    assert len(report["dr_history"]["time"]) == len(report["dr_history"]["dr"]) > 0
    assert report["run"]["path"] == str(path)
    assert rubble.analyze(path, frame=0, history=False)["frame"]["index"] == 0
    assert report["debris"]["grid"]["cell_m"] == 0.5
    assert rubble.analyze(path, history=False, debris_cell=2.0)["debris"]["grid"]["cell_m"] == 2.0
    with pytest.raises(rubble.InputError):
        rubble.analyze(path, debris_cell=0.0)
    binary = rubble_binary()
    if binary is None:
        pytest.skip("no rubble binary (RUBBLE_BINARY) to compare with")
    out = tmp_path / "report.json"
    subprocess.run([binary, "analyze", str(path), "--json", str(out)], check=True,
                   stdout=subprocess.DEVNULL)
    assert report == json.loads(out.read_text())
    with pytest.raises(rubble.InputError):
        rubble.analyze(path, bins_per_decade=0)


# ---- the example ------------------------------------------------------------------------


def test_example_script_quick(examples, tmp_path):
    """examples/python_collapse.py --quick (one storey, ~3 s): runs, removes the column, ends at
    rest with the demo's partial collapse, and plots or prints DR(t)."""
    import os
    import sys

    out = subprocess.run([sys.executable, str(examples / "python_collapse.py"), "--quick",
                          "--out", str(tmp_path)], check=True, capture_output=True, text=True,
                         env=dict(os.environ, MPLBACKEND="Agg")).stdout
    assert "removed 8 elements of the column" in out
    assert "DR = 0.5" in out and "collapse: partial" in out
    assert (tmp_path / "collapse.h5").exists()
    assert "plot:" in out or "DR(t) as a table" in out


def _import_in_child(prelude):
    """`import rubble` in a fresh interpreter (this one, with this test's sys.path) after
    `prelude`; returns (exit code, stderr's last line)."""
    import os
    import sys
    code = prelude + "\nimport rubble\n"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env=dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p)))
    lines = r.stderr.strip().split("\n")
    return r.returncode, lines[-1]


def test_another_python_is_told_which_one_the_module_was_built_for():
    # Another minor version stands for another interpreter (its ABI): the module's check reads
    # sys.version_info before loading the extension.
    import sys
    from rubble import _build_info
    code, line = _import_in_child("import sys; sys.version_info = (3, 99, 0, 'final', 0)")
    assert code != 0
    assert line.startswith("ImportError: rubble: built for ")
    assert f"{_build_info.python_executable} (Python 3.{_build_info.python_version[1]})" in line
    assert f"imported by {sys.executable} (Python 3.99)" in line


def test_an_interpreter_without_numpy_is_told_so_naming_both():
    import sys
    from rubble import _build_info
    code, line = _import_in_child("import sys; sys.modules['numpy'] = None")
    assert code != 0
    assert line.startswith("ImportError: rubble needs numpy, which this interpreter lacks: ")
    assert f"built for {_build_info.python_executable} " in line
    assert f"imported by {sys.executable} " in line
