"""The tables for pandas (python/rubble/tables.py, docs/python.md "Tables for pandas"): the
DataFrames of a run file against h5py's reading of the same file, of the analysis against its
report, the CSV reader against tables of known cells and a real sweep's table.json, and
examples/analysis.py. Tests that need pandas or matplotlib are skipped without them."""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import rubble
from conftest import EXAMPLES, rubble_binary
from test_rubble import read_with_h5py


@pytest.fixture(scope="module")
def pd():
    return pytest.importorskip("pandas", reason="python3-pandas is not installed")


# The run file's codes (docs/hdf5-schema.md), written out here as the schema's tables give them.
CAUSES = {0: "intact", 1: "tension", 2: "compression", 3: "rotation", 4: "removed"}
KINDS = {-1: "none", 0: "column", 1: "beam", 2: "slab"}


def test_words_are_the_schemas_codes_and_the_engines_outcomes():
    assert rubble.words["failure_cause"] == CAUSES
    assert rubble.words["member_kind"] == KINDS
    assert rubble.words["collapse_class"] == ("unknown", "none", "partial", "total")
    assert {"t_end", "rest", "quiet", "service-failure", "blow-up"} <= set(
        rubble.words["end_phase"])
    # ServiceStatus::kNone is written as nothing, so it is no word.
    assert "" not in rubble.words["service_status"]
    assert {"intact", "plasticised", "not converged"} <= set(rubble.words["service_status"])


def test_run_file_causes_kinds_and_total_energy_equal_h5py(demo_run):
    path, _ = demo_run
    h5, _ = read_with_h5py(path)
    with rubble.RunFile(path) as run:
        np.testing.assert_array_equal(run.failure_cause, h5["elements/failure_cause"])
        assert run.failure_cause.dtype == np.int8
        np.testing.assert_array_equal(run.element_kind, h5["elements/member_kind"])
        np.testing.assert_array_equal(run.element_storey, h5["elements/storey"])
        np.testing.assert_array_equal(run.energies()["total"], h5["energy/total"])


@pytest.fixture(scope="module")
def cantilever_run(tmp_path_factory):
    """An explicit scene of the elastic law, 0.01 s: no failure causes, no member kinds."""
    scene = rubble.load_scene(EXAMPLES / "cantilever.toml", overrides={"simulation.t_end": 0.01})
    path = tmp_path_factory.mktemp("cantilever") / "cantilever.h5"
    rubble.Simulation(scene, threads=1).run(path)
    return path


def test_an_explicit_elastic_scene_has_no_causes_or_kinds(cantilever_run):
    with rubble.RunFile(cantilever_run) as run:
        assert run.failure_cause is None and run.element_kind is None
        assert run.element_storey is None


def test_frames_of_an_explicit_elastic_scene(cantilever_run, pd):
    with rubble.RunFile(cantilever_run) as run:
        failures = run.failures_frame()
        series = run.series_frame(dr=False)
        frames = len(run)
    assert list(failures.columns) == ["time", "element", "cause"] and len(failures) == 0
    assert list(series.columns[:2]) == ["failed_elements", "kinetic"] and len(series) == frames
    assert (series["failed_elements"] == 0).all()


def test_energies_frame_equals_h5py(demo_run, pd):
    path, _ = demo_run
    h5, _ = read_with_h5py(path)
    with rubble.RunFile(path) as run:
        df = run.energies_frame()
        assert list(df.columns) == list(run.energies())
    assert df.index.name == "time"
    np.testing.assert_array_equal(df.index.to_numpy(), h5["time"])
    assert "total" in df.columns and len(df.columns) == 10
    for name in df.columns:
        np.testing.assert_array_equal(df[name].to_numpy(), h5["energy/" + name], name)


def test_failures_frame_equals_h5py(demo_run, pd):
    path, _ = demo_run
    h5, _ = read_with_h5py(path)
    with rubble.RunFile(path) as run:
        df = run.failures_frame()
    t = h5["elements/failure_time"]
    gone = np.flatnonzero(np.isfinite(t))
    gone = gone[np.lexsort((gone, t[gone]))]
    assert list(df.columns) == ["time", "element", "cause", "kind", "storey"]
    np.testing.assert_array_equal(df["element"].to_numpy(), gone)
    np.testing.assert_array_equal(df["time"].to_numpy(), t[gone])
    assert list(df["cause"]) == [CAUSES[c] for c in h5["elements/failure_cause"][gone]]
    assert list(df["kind"]) == [KINDS[k] for k in h5["elements/member_kind"][gone]]
    np.testing.assert_array_equal(df["storey"].to_numpy(), h5["elements/storey"][gone])
    assert df["cause"].dtype == "category" and df["kind"].dtype == "category"
    # The column went (8 elements "removed", all at once), then elements failed.
    causes = df["cause"].value_counts()
    assert causes["removed"] == 8 and causes.drop("removed").sum() > 0
    assert df.loc[df["cause"] == "removed", "time"].nunique() == 1


def test_series_frame_equals_h5py_and_the_analysis(demo_run, pd):
    path, result = demo_run
    h5, attrs = read_with_h5py(path)
    with rubble.RunFile(path) as run:
        df = run.series_frame()
        energies = run.energies_frame()
        assert list(run.series_frame(dr=False).columns) == (
            ["failed_elements", "removed_elements"] + list(energies.columns))
    np.testing.assert_array_equal(df.index.to_numpy(), h5["time"])
    gone = h5["elements/intact"] == 0                       # [F, E]
    removed = h5["elements/failure_cause"] == 4
    np.testing.assert_array_equal(df["failed_elements"], (gone & ~removed).sum(axis=1))
    np.testing.assert_array_equal(df["removed_elements"], (gone & removed).sum(axis=1))
    assert df["failed_elements"].iloc[-1] == attrs["failed_elements"] == result["failed_elements"]
    h = rubble.analyze(path)["dr_history"]
    np.testing.assert_array_equal(df["dr"], np.array(h["dr"], dtype=float))
    for storey, series in zip(h["storeys"], h["dr_per_storey"]):
        np.testing.assert_array_equal(df[f"dr_storey_{storey}"], np.array(series, dtype=float))
    for name in energies.columns:
        np.testing.assert_array_equal(df[name], energies[name])


def test_dr_and_mass_distribution_frames_equal_the_report(demo_run, pd):
    path, _ = demo_run
    report = rubble.analyze(path)
    dr = rubble.dr_frame(report)
    np.testing.assert_array_equal(dr.index.to_numpy(), report["dr_history"]["time"])
    np.testing.assert_array_equal(dr["dr"], report["dr_history"]["dr"])
    assert list(dr.columns) == ["dr"] + [f"dr_storey_{k}" for k in report["dr_history"]["storeys"]]
    pd.testing.assert_frame_equal(rubble.dr_frame(path), dr)  # a path: analysed here
    m = report["mass_distribution"]
    bins = rubble.mass_distribution_frame(report)
    assert bins.index.name == "m / M_tot" and len(bins) == len(m["counts"]) > 0
    np.testing.assert_array_equal(bins.index.to_numpy(), m["centres"])
    np.testing.assert_array_equal(bins["low"], m["edges"][:-1])
    np.testing.assert_array_equal(bins["high"], m["edges"][1:])
    np.testing.assert_array_equal(bins["count"], m["counts"])
    np.testing.assert_array_equal(bins["density"], m["density"])


def test_fragments_frame_equals_the_cli_csv(demo_run, pd, tmp_path):
    import csv
    path, _ = demo_run
    df = rubble.fragments_frame(path)
    report = rubble.analyze(path, history=False)
    assert len(df) == report["fragments"]["count"] > 0
    assert df.index.name == "fragment" and df["mass"].is_monotonic_decreasing
    assert df["mass"].sum() == pytest.approx(report["fragments"]["fragment_mass"], rel=1e-8)
    binary = rubble_binary()
    if binary is None:
        pytest.skip("no rubble binary (RUBBLE_BINARY) to compare with")
    out = tmp_path / "fragments.csv"
    subprocess.run([binary, "analyze", str(path), "--csv", str(out)], check=True,
                   stdout=subprocess.DEVNULL)
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(df)
    for name in df.columns:
        cells = [r[name] for r in rows]
        expected = [float(c) if c != "" else math.nan for c in cells]
        np.testing.assert_array_equal(df[name].to_numpy(dtype=float), expected, name)


# A table in rubble's CSV format (csv.hpp) with every kind of cell: NaN as an empty cell,
# infinities, flags with and without missing cells, the engine's words ("none" among them: a
# word, not a missing value), a word the engine does not know, a quoted text with a comma, a
# text that pandas would take for a missing value by default ("NA").
KNOWN_TABLE = """\
id,frame.alpha,frame.beta,status,service_status,end_phase,equilibrium_converged,collapse_class,robust,dr,failed,ml_exponent,energy_closure,error
p000,0.6,0,completed,intact,rest,true,total,true,1,120,1.75,0.0125,
p001,0.8,0,completed,plasticised,quiet,false,partial,,0.5,40,,inf,
p002,1,0,completed,intact,t_end,true,none,false,0,0,,-inf,NA
p003,1.2,0,"failed: blow-up, dt too large",not converged,future-phase,true,unknown,,,,,,"one, two"
"""


def test_read_table_known_cells(pd, tmp_path):
    (tmp_path / "table.csv").write_text(KNOWN_TABLE)
    df = rubble.sweep_table(tmp_path)
    pd.testing.assert_frame_equal(df, rubble.sweep_table(tmp_path / "table.csv"))
    assert list(df.index) == ["p000", "p001", "p002", "p003"] and df.index.name == "id"
    np.testing.assert_array_equal(df["frame.alpha"], [0.6, 0.8, 1.0, 1.2])
    assert df["frame.alpha"].dtype == np.float64
    np.testing.assert_array_equal(df["dr"], [1.0, 0.5, 0.0, np.nan])
    np.testing.assert_array_equal(df["energy_closure"], [0.0125, np.inf, -np.inf, np.nan])
    np.testing.assert_array_equal(df["ml_exponent"], [1.75, np.nan, np.nan, np.nan])
    np.testing.assert_array_equal(df["failed"], [120, 40, 0, np.nan])
    # Flags: bool when every cell is there, pandas' nullable boolean when one is missing.
    assert df["equilibrium_converged"].dtype == bool
    assert list(df["equilibrium_converged"]) == [True, False, True, True]
    assert str(df["robust"].dtype) == "boolean"
    assert df["robust"].tolist() == [True, pd.NA, False, pd.NA]
    # The engine's words: categoricals over every word, then those it does not know.
    cc = df["collapse_class"]
    assert cc.dtype == "category" and list(cc.cat.categories) == list(
        rubble.words["collapse_class"])
    assert list(cc) == ["total", "partial", "none", "unknown"]
    ep = df["end_phase"]
    assert list(ep.cat.categories) == list(rubble.words["end_phase"]) + ["future-phase"]
    assert list(ep) == ["rest", "quiet", "t_end", "future-phase"]
    assert list(df["service_status"]) == ["intact", "plasticised", "intact", "not converged"]
    assert df["service_status"].dtype == "category"
    # Text: as written (quotes undone), a missing cell NaN.
    assert df.loc["p003", "status"] == "failed: blow-up, dt too large"
    assert df["error"].isna().tolist() == [True, True, False, False]
    assert df.loc["p002", "error"] == "NA" and df.loc["p003", "error"] == "one, two"
    # A table without ids keeps its row numbers; read_table indexes by any column.
    (tmp_path / "boundaries.csv").write_text("beta,alpha_u_I,alpha_u_I_low,alpha_u_I_high\n"
                                             "0,0.41,0.4,0.42\n0.2,,0.3,\n")
    b = rubble.sweep_table(tmp_path, table="boundaries")
    assert list(b.index) == [0, 1]
    np.testing.assert_array_equal(b["alpha_u_I"], [0.41, np.nan])
    assert rubble.read_table(tmp_path / "boundaries.csv", index="beta").index.tolist() == [0, 0.2]


def test_sweep_table_equals_the_sweeps_table_json(pd, tmp_path):
    """A real two-point sweep of the short demo: its table.csv read here holds the values of
    its table.json (JSON null: NaN or missing)."""
    binary = rubble_binary()
    if binary is None:
        pytest.skip("no rubble binary (RUBBLE_BINARY) to run the sweep")
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'base = "{EXAMPLES / "demo-collapse.toml"}"\nthreads = 1\n'
                     '[grid]\n"frame.alpha" = [1.0, 1.2]\n'
                     '[set]\n"frame.cells" = [2, 2, 1]\n"simulation.t_end" = 0.3\n')
    out = tmp_path / "out"
    subprocess.run([binary, "sweep", str(sweep), "-o", str(out), "--no-plots", "-q"],
                   check=True, stdout=subprocess.DEVNULL, env=dict(os.environ, OMP_NUM_THREADS="1"))
    df = rubble.sweep_table(out)
    table = json.loads((out / "table.json").read_text())
    assert [c for c in table["columns"] if c != "id"] == list(df.columns)
    assert list(df.index) == [r["id"] for r in table["rows"]] == ["p000", "p001"]
    assert df["end_phase"].dtype == "category" and df["collapse_class"].dtype == "category"
    for row in table["rows"]:
        for name in df.columns:
            cell, value = df.loc[row["id"], name], row.get(name)
            if value is None:
                assert pd.isna(cell), (row["id"], name, cell)
            elif isinstance(value, float):
                assert cell == pytest.approx(value, rel=1e-8), (row["id"], name)
            else:
                assert cell == value, (row["id"], name, cell, value)


def test_without_pandas_one_line_names_the_package():
    code = ("import sys; sys.modules['pandas'] = None\n"
            "import rubble\n"
            "try:\n"
            "    rubble.read_table('table.csv')\n"
            "except ImportError as e:\n"
            "    print(e)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                       env=dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p)))
    assert r.stdout.count("\n") == 1, r.stdout
    assert r.stdout.startswith("rubble.read_table needs pandas, which ")
    assert "python3-pandas" in r.stdout


def test_analysis_example_writes_its_plots(demo_run, pd, tmp_path):
    """examples/analysis.py on the short demo run and a sweep table: the tables printed, the
    four PNG files written."""
    pytest.importorskip("matplotlib", reason="python3-matplotlib is not installed")
    path, _ = demo_run
    (tmp_path / "table.csv").write_text(KNOWN_TABLE)
    out = tmp_path / "plots"
    r = subprocess.run([sys.executable, str(EXAMPLES / "analysis.py"), str(path), "--out",
                        str(out), "--sweep", str(tmp_path / "table.csv")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    with rubble.RunFile(path) as run:
        frames, gone = len(run), len(run.failures_frame())
    assert f"{frames} frames" in r.stdout and f"{gone} elements gone" in r.stdout
    assert "removed" in r.stdout and "fragments; heaviest" in r.stdout
    assert "4 points" in r.stdout
    for name in ("dr.png", "energies.png", "mass_distribution.png", "sweep_dr.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000, name
