"""scripts/boundaries_table.py: the five boundaries read off bisection runs and ensemble rows
(docs/STUDIES.md, "Boundaries")."""

import csv
import subprocess
import sys

import pytest

from conftest import SOURCE_DIR, write_csv as write

SCRIPT = SOURCE_DIR / "scripts" / "boundaries_table.py"
RUN_COLUMNS = ["id", "frame.beta", "boundary", "frame.alpha", "status", "service_status",
               "end_phase", "equilibrium_converged", "failed_after_removal"]
PHASE_COLUMNS = ["frame.alpha", "frame.beta", "members", "p_total", "dr_mean", "dr_sd"]


def table(studies):
    out = studies / "five.csv"
    subprocess.run([sys.executable, str(SCRIPT), "--studies", str(studies), "--csv", str(out)],
                   check=True, capture_output=True, text=True)
    with open(out, newline="") as f:
        return {r["beta"]: r for r in csv.DictReader(f)}


def test_brackets_from_runs_and_ensembles(tmp_path):
    # alpha_u_I at beta = 0.4: 0.36 fails, 0.56 holds, 0.46 undecided at 1 s then holds
    # relaxed longer, 0.41 fails; an unconverged hold never narrows the bracket.
    write(tmp_path / "boundaries-ultimate-runs.csv", RUN_COLUMNS, [
        ["a", 0.4, "alpha_u_I", 0.36, "completed", "failed", "service-failure", "false", 0],
        ["b", 0.4, "alpha_u_I", 0.56, "completed", "plasticised", "equilibrium", "true", 0],
        ["c", 0.4, "alpha_u_I", 0.46, "completed", "plasticised", "equilibrium", "false", 0],
        ["c-r1", 0.4, "alpha_u_I", 0.46, "completed", "plasticised", "equilibrium", "true", 0],
        ["d", 0.4, "alpha_u_I", 0.41, "completed", "failed", "service-failure", "false", 0],
        ["e", 0.6, "alpha_u_I", 0.36, "completed", "failed", "service-failure", "false", 0],
        ["f", 0.6, "alpha_u_I", 0.41, "completed", "plasticised", "equilibrium", "false", 0],
        ["g", 0.6, "alpha_u_I", 0.56, "completed", "plasticised", "equilibrium", "true", 0],
    ])
    # alpha_c_D at beta = 0.2: failures after the removal below 0.7, none above.
    write(tmp_path / "reading-phi-th-runs.csv", RUN_COLUMNS, [
        ["a", 0.2, "alpha_c_D", 0.6, "completed", "plasticised", "rest", "true", 3000],
        ["b", 0.2, "alpha_c_D", 0.8, "completed", "plasticised", "t_end", "true", 0],
        ["c", 0.2, "alpha_c_D", 0.7, "completed", "plasticised", "rest", "true", 12],
        ["d", 0.2, "alpha_c_D", 0.75, "completed", "plasticised", "t_end", "true", 0],
    ])
    write(tmp_path / "phase-beta02.csv", PHASE_COLUMNS, [
        [0.5, 0.2, 3, 1, 1, 0], [0.55, 0.2, 3, 0, 0.16, 0], [0.6, 0.2, 3, 0, 0.1, 0.05],
        [0.65, 0.2, 3, 0, 0, 0],
    ])
    t = table(tmp_path)
    assert (t["0.4"]["alpha_u_I_low"], t["0.4"]["alpha_u_I_high"]) == ("0.41", "0.46")
    assert (t["0.6"]["alpha_u_I_low"], t["0.6"]["alpha_u_I_high"]) == ("0.36", "0.56")
    assert "sweep-boundaries-ultimate.toml" in t["0.4"]["alpha_u_I_source"]
    assert (t["0.2"]["alpha_c_D_low"], t["0.2"]["alpha_c_D_high"]) == ("0.7", "0.75")
    assert float(t["0.2"]["alpha_c_D"]) == pytest.approx(0.725)
    assert (t["0.2"]["collapse_onset_low"], t["0.2"]["collapse_onset_high"]) == ("0.6", "0.65")
    assert (t["0.2"]["total_collapse_low"], t["0.2"]["total_collapse_high"]) == ("0.5", "0.55")
    assert "3 members a point" in t["0.2"]["total_collapse_source"]
    assert t["0"]["alpha_c_D"] == "" and t["0.8"]["collapse_onset"] == ""


def test_a_failure_above_a_hold_is_refused(tmp_path):
    write(tmp_path / "reading-phi-th-runs.csv", RUN_COLUMNS, [
        ["a", 0.2, "alpha_c_D", 0.8, "completed", "plasticised", "rest", "true", 5],
        ["b", 0.2, "alpha_c_D", 0.7, "completed", "plasticised", "t_end", "true", 0],
    ])
    r = subprocess.run([sys.executable, str(SCRIPT), "--studies", str(tmp_path)],
                       capture_output=True, text=True)
    assert r.returncode != 0
    assert "alpha_c_D at beta = 0.2" in r.stderr and len(r.stderr.strip().splitlines()) == 1
