"""Sweeps and the accuracy study from Python (rubble.sweep, rubble.study; docs/python.md,
"Sweeps and studies"): the same library as `rubble sweep` and `rubble study`, so the same
tables."""

import csv
import json
import os
import subprocess

import pytest

import rubble
from conftest import EXAMPLES, rubble_binary

# Two points of the small portal frame (2 x 1 x 1 cells, a column removed), 0.3 s each: the
# sweep of tests/apps/sweep_test.cpp's grids, cut to one axis; a few seconds. The same points
# as examples/sweep-portal-small.toml.
SMALL_SWEEP = """base = "{base}"
[grid]
"frame.alpha" = [0.6, 1.2]
[set]
"frame.beta" = 0.2
"frame.cells" = [2, 1, 1]
"protocol.remove" = [[1, 0, 1]]
"protocol.relax_t_max" = 0.05
"simulation.t_end" = 0.3
"""
# What differs between two runs of one point: its cost.
TIMING_COLUMNS = {"wall_s", "cpu_s", "node_steps_per_s", "threads"}  # how, not what


@pytest.fixture
def binary():
    path = rubble_binary()
    if path is None:
        pytest.skip("no rubble binary (RUBBLE_BINARY) to run the points")
    return path


def small_sweep(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL_SWEEP.format(base=EXAMPLES / "frame-column-removal.toml"))
    return path


def table_without_timing(path, ignore=TIMING_COLUMNS):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [{k: v for k, v in r.items() if k not in ignore} for r in rows]


def test_sweep_table_equals_the_cli_sweep(tmp_path, binary):
    sweep_file = EXAMPLES / "sweep-portal-small.toml"  # SMALL_SWEEP, shipped
    result = rubble.sweep(sweep_file, tmp_path / "py", jobs=2, rubble_exe=binary)
    assert result["exit_status"] == 0 and not result["interrupted"], result
    assert [r["id"] for r in result["rows"]] == ["p000", "p001"]
    assert [r["frame.alpha"] for r in result["rows"]] == [0.6, 1.2]
    assert all(r["status"] == "completed" for r in result["rows"]), result["rows"]
    assert result["rows"] == json.loads((tmp_path / "py" / "table.json").read_text())["rows"]
    subprocess.run([binary, "sweep", str(sweep_file), "-o", str(tmp_path / "cli"), "--jobs", "2",
                    "--no-plots", "-q"], check=True)
    py_table = table_without_timing(tmp_path / "py" / "table.csv")
    assert len(py_table) == 2
    assert py_table == table_without_timing(tmp_path / "cli" / "table.csv")
    assert not list((tmp_path / "py").glob("*.png"))  # no figures from Python


def test_sweep_resumes_and_refuses_another_sweep(tmp_path, binary):
    sweep_file = small_sweep(tmp_path)
    first = rubble.sweep(sweep_file, tmp_path / "out", rubble_exe=binary)
    stamp = os.stat(tmp_path / "out" / "runs" / "p000.h5").st_mtime_ns
    again = rubble.sweep(sweep_file, tmp_path / "out", rubble_exe=binary)
    assert os.stat(tmp_path / "out" / "runs" / "p000.h5").st_mtime_ns == stamp  # not run again
    assert [r["dr"] for r in again["rows"]] == [r["dr"] for r in first["rows"]]
    other = tmp_path / "other.toml"
    other.write_text(sweep_file.read_text().replace("0.3\n", "0.2\n"))
    with pytest.raises(rubble.InputError, match="holds another sweep"):
        rubble.sweep(other, tmp_path / "out", rubble_exe=binary)


def test_bad_sweep_file_is_one_line(tmp_path, binary):
    bad = tmp_path / "bad.toml"
    bad.write_text(SMALL_SWEEP.format(base=EXAMPLES / "frame-column-removal.toml")
                   .replace('"frame.alpha" = [0.6, 1.2]', '"frame.alfa" = [0.6]'))
    with pytest.raises(rubble.InputError) as e:
        rubble.sweep(bad, tmp_path / "out", rubble_exe=binary)
    assert "\n" not in str(e.value) and "frame.alfa" in str(e.value)
    assert not (tmp_path / "out" / "runs").exists()  # refused before any run
    with pytest.raises(rubble.InputError, match="jobs"):
        rubble.sweep(bad, tmp_path / "out", jobs=0, rubble_exe=binary)


def test_executable_rule(tmp_path, monkeypatch, binary):
    assert rubble.rubble_executable(binary) == os.path.abspath(binary)
    monkeypatch.setenv("RUBBLE_BINARY", binary)
    assert rubble.rubble_executable() == os.path.abspath(binary)
    with pytest.raises(FileNotFoundError, match="rubble_exe: value"):
        rubble.rubble_executable(tmp_path / "missing")
    monkeypatch.delenv("RUBBLE_BINARY")
    monkeypatch.setenv("PATH", str(tmp_path))  # no rubble on PATH, none installed beside
    with pytest.raises(FileNotFoundError, match="RUBBLE_BINARY"):
        rubble.rubble_executable()
    (tmp_path / "rubble").symlink_to(os.path.abspath(binary))
    assert rubble.rubble_executable() == str(tmp_path / "rubble")


def test_study_equals_the_cli_study(tmp_path, binary):
    study_file = tmp_path / "pair.toml"
    study_file.write_text(f"""[[problem]]
name = "pair"
base = "{EXAMPLES / 'head-on-pair.toml'}"
contacts = true
[problem.choices]
"simulation.integrator" = ["gear5", "verlet"]
"simulation.dt_safety" = [0.05]
[[problem.measure]]
name = "rebound"
node = 0
component = "x"
quantity = "velocity"
exact = -0.5
""")
    result = rubble.study(study_file, tmp_path / "py", jobs=2, rubble_exe=binary)
    assert result["exit_status"] == 0, result
    assert result["table"] == str(tmp_path / "py" / "accuracy.csv")
    assert result["summary"] == (tmp_path / "py" / "summary.txt").read_text()
    subprocess.run([binary, "study", "accuracy", str(study_file), "-o", str(tmp_path / "cli"),
                    "--jobs", "2", "-q"], check=True)
    # The Pareto front is drawn on the cost (CPU seconds) too, which differs between the runs.
    ignore = {"wall_s", "cpu_s", "pareto"}
    py_rows = table_without_timing(result["table"], ignore)
    assert len(py_rows) == 2
    assert py_rows == table_without_timing(tmp_path / "cli" / "accuracy.csv", ignore)
