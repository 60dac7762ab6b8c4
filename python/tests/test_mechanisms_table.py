"""scripts/mechanisms_table.py: the mechanisms of a set of runs from `rubble analyze`'s reports
(docs/STUDIES.md, "The paper's caption points")."""

import csv
import json
import shutil
import subprocess
import sys

import pytest

from conftest import SOURCE_DIR, rubble_binary

SCRIPT = SOURCE_DIR / "scripts" / "mechanisms_table.py"
COMMITTED_RUN = SOURCE_DIR / "tests" / "data" / "run-format1-complete.h5"


def run_script(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)],
                          capture_output=True, text=True)


def report(collapse, dr, hammers=(), wave=None, base_cut=0, punched=(), point="A"):
    return {
        "classification": {"collapse": collapse},
        "demolition": {"dr": dr},
        "failures": {"failed_after_removal": 10},
        "mechanisms": {
            "available": True,
            "primary_collapse": {"point": point, "time": 0.5, "extent": "local"},
            "hammer_events": [{"floor_from": f, "floor_hit": f - 1, "time": t,
                               "elastic_wave": w} for f, t, w in hammers],
            "catastrophic_wave": wave is not None,
            "catastrophic_wave_event": wave or {},
            "base_cut_columns": base_cut,
            "punched_floors": [{"floor": f, "time": t} for f, t in punched],
            "dragged_panels": 0,
            "slab_tilt": {"falling_panels": 4, "tilted_panels": 1, "median_tilt_deg": 4.04},
        },
    }


def test_rows_and_counts_from_reports(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(report("total", 1.0, hammers=[(2, 1.4, False), (3, 1.3, True)],
                                   wave={"start": 3.5, "end": 3.6, "floors": [1, 3]},
                                   base_cut=5, punched=[(3, 3.96), (2, 4.26)])))
    b.write_text(json.dumps(report("partial", 0.15625, point="B")))
    out = tmp_path / "m.csv"
    done = run_script(a, b, "--csv", out, "--markdown")
    assert done.returncode == 0, done.stderr
    rows = list(csv.DictReader(open(out)))
    assert [r["collapse"] for r in rows] == ["total", "partial"]
    assert rows[0]["first_hammer_time"] == "1.3" and rows[0]["hammer_floors"] == "2->1 3->2"
    assert rows[0]["elastic_waves"] == "1" and rows[1]["hammers"] == "0"
    assert rows[0]["wave_start"] == "3.5" and rows[1]["wave_start"] == ""
    assert rows[0]["punched_floors"] == "3@3.96 2@4.26" and rows[1]["punched_floors"] == ""
    assert rows[1]["dr"] == "0.1562" and rows[0]["median_tilt_deg"] == "4.0"
    counts = done.stdout.strip().splitlines()[-1]
    assert "primary at A 1 of 2" in counts and "base cutting 1 of 2" in counts
    assert "catastrophic wave 1 of 2" in counts and "elastic wave after a hammer 1 of 2" in counts


def test_a_report_without_mechanisms_is_refused_in_one_line(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"mechanisms": {"available": False}}))
    done = run_script(bad)
    assert done.returncode != 0
    assert done.stderr.strip().count("\n") == 0 and str(bad) in done.stderr


@pytest.mark.skipif(rubble_binary() is None, reason="no rubble binary")
def test_a_run_file_is_analysed_once_and_agrees_with_the_cli(tmp_path):
    run = tmp_path / "run.h5"
    shutil.copy(COMMITTED_RUN, run)
    out = tmp_path / "m.csv"
    done = run_script("--rubble", rubble_binary(), run, "--csv", out)
    assert done.returncode == 0, done.stderr
    cached = tmp_path / "run.report.json"
    reference = tmp_path / "cli.json"
    subprocess.run([rubble_binary(), "analyze", run, "--json", reference], check=True,
                   capture_output=True)
    ref = json.load(open(reference))
    row = next(csv.DictReader(open(out)))
    assert row["collapse"] == ref["classification"]["collapse"]
    assert row["failed_after_removal"] == str(ref["failures"]["failed_after_removal"])
    assert row["primary_point"] == (ref["mechanisms"]["primary_collapse"].get("point") or "")
    # The second call reads the kept report instead of analysing again.
    stamp = cached.stat().st_mtime_ns
    assert run_script("--rubble", rubble_binary(), run, "--csv", out).returncode == 0
    assert cached.stat().st_mtime_ns == stamp
