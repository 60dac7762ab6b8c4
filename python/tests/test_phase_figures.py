"""scripts/phase_figures.py: the ensemble phase diagram of every committed row with the five
boundaries, and DR against alpha (docs/STUDIES.md, "The ensemble phase diagram")."""

import subprocess
import sys

import pytest

from conftest import SOURCE_DIR, write_csv as write

SCRIPT = SOURCE_DIR / "scripts" / "phase_figures.py"
pytest.importorskip("matplotlib")


def test_figures_from_rows_and_boundaries(tmp_path):
    cols = ["frame.alpha", "frame.beta", "members", "p_total", "p_partial", "p_none", "dr_mean",
            "dr_sd"]
    write(tmp_path / "phase-beta02.csv", cols, [[0.5, 0.2, 3, 1, 0, 0, 1, 0],
                                                [0.6, 0.2, 3, 0, 1, 0, 0.16, 0.01]])
    write(tmp_path / "phase-beta02-runs.csv", ["id"], [["p000"]])  # members: not a row
    write(tmp_path / "phase-beta02-mechanisms.csv", ["run"], [["p000"]])  # neither
    write(tmp_path / "phase-beta08.csv", cols, [[0.55, 0.8, 3, 1 / 3, 2 / 3, 0, 0.43, 0.5]])
    write(tmp_path / "boundaries.csv", ["beta", "alpha_c_D", "alpha_c_D_low", "alpha_c_D_high"],
          [[0.2, 0.707, 0.703, 0.711], [0.4, "", "", ""], [0.8, 0.559, 0.555, 0.563]])
    done = subprocess.run([sys.executable, str(SCRIPT), "--studies", str(tmp_path)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "2 rows, 3 points" in done.stdout
    for name in ("phase-ensemble.png", "phase-dr_alpha.png"):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_no_rows_is_one_line(tmp_path):
    done = subprocess.run([sys.executable, str(SCRIPT), "--studies", str(tmp_path)],
                          capture_output=True, text=True)
    assert done.returncode != 0 and "no phase-beta*.csv" in done.stderr
    assert done.stderr.strip().count("\n") == 0
