"""The run files of an earlier rubble under tests/data/ (README.md there) read and analyse
through the module as they do through the CLI (tests/apps/committed_files_test.cpp)."""

import numpy as np

import rubble
from conftest import SOURCE_DIR

DATA = SOURCE_DIR / "tests" / "data"


def test_complete_format1_run_reads_and_analyses():
    path = DATA / "run-format1-complete.h5"
    with rubble.RunFile(path) as run:
        assert run.status == "completed" and len(run) == 12
        assert run.attributes["format_version"] == 1
        assert run.masses.shape == (143,) and run.connectivity.shape == (222, 2)
        last = run[-1]
        assert last["positions"].shape == (143, 3) and np.isfinite(last["positions"]).all()
        assert (~last["intact"]).sum() == 58 + 3  # failed + removed by the protocol
    report = rubble.analyze(path)
    assert report["frame"]["index"] == 11
    assert report["failures"]["failed"] == 58


def test_stopped_format1_run_reads_its_frames():
    with rubble.RunFile(DATA / "run-format1-stopped.h5") as run:
        assert run.status == "interrupted" and len(run) == 8
        assert run[-1]["time"] > 0.69
