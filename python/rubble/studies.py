"""Sweeps and the accuracy study from Python (docs/python.md, "Sweeps and studies"): what
`rubble sweep` and `rubble study accuracy` run, through the same library (rubble::studies).
Each point is a `rubble run` child process of the executable that rubble_executable() names.
"""

import json as _json
import os as _os
import shutil as _shutil

from . import _rubble
from ._build_info import bin_from_package as _bin_from_package
from ._build_info import package_in_prefix as _package_in_prefix

# The environment variable that names the `rubble` executable of the points (the build's,
# say: RUBBLE_BINARY=build/apps/rubble).
BINARY_VARIABLE = "RUBBLE_BINARY"


def rubble_executable(rubble_exe=None):
    """The `rubble` executable whose `rubble run` each point of a sweep or study is: the
    argument when given, else $RUBBLE_BINARY when set, else the installed one beside this
    package (PREFIX/bin/rubble when this package is PREFIX/lib/python3.X/.../rubble, where
    `cmake --install` put both), else `rubble` on PATH. Raises FileNotFoundError in one line
    when none is there."""
    if rubble_exe is None:
        rubble_exe = _os.environ.get(BINARY_VARIABLE) or None
        if rubble_exe is None:
            here = _os.path.dirname(_os.path.abspath(__file__))
            installed = _os.path.normpath(_os.path.join(here, _bin_from_package, "rubble"))
            if (here.endswith(_os.sep + _os.path.normpath(_package_in_prefix))
                    and _os.path.isfile(installed) and _os.access(installed, _os.X_OK)):
                return installed
            rubble_exe = _shutil.which("rubble")
            if rubble_exe is None:
                raise FileNotFoundError(
                    f"rubble: no rubble executable to run the points: pass rubble_exe=, set "
                    f"{BINARY_VARIABLE} (e.g. {BINARY_VARIABLE}=build/apps/rubble) or put rubble "
                    "on PATH")
    rubble_exe = _os.fspath(rubble_exe)
    if not (_os.path.isfile(rubble_exe) and _os.access(rubble_exe, _os.X_OK)):
        raise FileNotFoundError(f"rubble_exe: value '{rubble_exe}': not an executable file")
    return _os.path.abspath(rubble_exe)


def _jobs(jobs):
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise _rubble.InputError(f"jobs: value '{jobs}': must be an integer >= 1")
    return jobs


def sweep(sweep_file, out_dir, jobs=1, rubble_exe=None, boundary="", quiet=True):
    """Runs the sweep file `sweep_file` (docs/sweeps.md) into `out_dir`, as `rubble sweep
    SWEEP_FILE -o OUT_DIR --jobs JOBS [--boundary BOUNDARY] --no-plots` does: the same points,
    run files and tables (OUT_DIR/table.csv, table.json, and boundaries.csv, ensemble.csv where
    the sweep has them); resumable (points done before are not run again). No figures.
    `rubble_exe`: see rubble_executable(). quiet=False writes the CLI's progress lines to
    sys.stderr. Ctrl-C stops the runs (left unfinished, as in the CLI) and raises
    KeyboardInterrupt.

    Returns a dict: "rows" (a dict per point as in table.json, sorted by id), "boundaries" (as
    in boundaries.json, unsorted), "interrupted" (bool) and "exit_status" (what the CLI would
    exit with: 1 when a point's run refused its input). rubble.sweep_table(out_dir) reads the
    table as a DataFrame. Bad input raises rubble.InputError (one line: file, key, value)."""
    text = _rubble._sweep_text(_os.fspath(sweep_file), _os.fspath(out_dir), _jobs(jobs),
                               rubble_executable(rubble_exe), boundary, quiet)
    return _json.loads(text)


def study(study_file, out_dir, jobs=1, quick=False, rubble_exe=None, quiet=True):
    """Runs the accuracy study `study_file` (docs/ACCURACY.md) into `out_dir`, as `rubble
    study accuracy STUDY_FILE -o OUT_DIR --jobs JOBS [--quick]` does (the charts need the CLI's
    renderer and are drawn there only). Returns a dict: "table" (the path of accuracy.csv;
    rubble.read_table reads it), "summary" (summary.txt's lines) and "exit_status"."""
    return _rubble._study(_os.fspath(study_file), _os.fspath(out_dir), _jobs(jobs), bool(quick),
                          rubble_executable(rubble_exe), quiet)
