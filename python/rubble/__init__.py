"""rubble: DEM progressive-collapse simulator for RC frames, from Python.

The engine, run files and analysis of the C++ toolkit (docs/python.md):

    import rubble
    scene = rubble.load_scene("examples/demo-collapse.toml", overrides={"frame.alpha": 1.1})
    sim = rubble.Simulation(scene)
    sim.advance(100)                 # steps of sim.dt
    sim.positions                    # (N, 3) numpy view onto the engine's state, no copy
    sim.energies()                   # dict of the energy budget's terms [J]
    sim.run("out.h5")                # what `rubble run` does, with the scene's [protocol]
    with rubble.RunFile("out.h5") as run:
        last = run[-1]               # dict: time, positions, velocities, ... as numpy arrays
        table = run.series_frame()   # DR(t), failures, energies per frame: a pandas DataFrame
    report = rubble.analyze("out.h5")  # the JSON report of `rubble analyze --json`, as a dict
    result = rubble.sweep("sweep.toml", "out/sweep", jobs=2)  # `rubble sweep`: result["rows"]
"""

import json as _json
import math as _math
import sys as _sys

from ._build_info import python_executable as _built_for, python_version as _built_version


def _interpreters():
    here = ".".join(map(str, _sys.version_info[:2]))
    built = ".".join(map(str, _built_version))
    return (f"built for {_built_for} (Python {built}), imported by {_sys.executable} "
            f"(Python {here})")


# The extension module fits one interpreter's ABI and needs numpy there: say which, in one line,
# rather than "No module named 'rubble._rubble'" or "'numpy'" (docs/python.md, "Another
# Python").
if tuple(_sys.version_info[:2]) != tuple(_built_version):
    raise ImportError(f"rubble: {_interpreters()}; build it for this one "
                      "(docs/python.md, \"Another Python\")")
try:
    import numpy as _numpy  # noqa: F401  (the module's arrays are numpy arrays)
except ImportError:
    raise ImportError(f"rubble needs numpy, which this interpreter lacks: {_interpreters()}; "
                      f"install numpy for this one or run {_built_for} (docs/python.md, "
                      "\"Another Python\")") from None

from ._rubble import (  # noqa: F401  (re-exported)
    InputError,
    RunWriter,
    Scene,
    Simulation,
    WriteError,
    __version__,
    run_file_format_version,
)
from . import _rubble
# RunFile: the engine's reader with its DataFrames (pandas optional); the other tables.
from .tables import (  # noqa: F401  (re-exported)
    RunFile,
    dr_frame,
    fragments_frame,
    mass_distribution_frame,
    read_table,
    sweep_table,
    words,
)
# Sweeps and the accuracy study (the studies library), each point a `rubble run`.
from .studies import rubble_executable, study, sweep  # noqa: F401  (re-exported)

__all__ = [
    "InputError",
    "RunFile",
    "RunWriter",
    "Scene",
    "Simulation",
    "WriteError",
    "__version__",
    "analyze",
    "dr_frame",
    "fragments_frame",
    "load_scene",
    "mass_distribution_frame",
    "parse_scene",
    "read_table",
    "rubble_executable",
    "run_file_format_version",
    "study",
    "sweep",
    "sweep_table",
    "toml_value",
    "words",
]


def toml_value(value):
    """The TOML spelling of a Python value for an override: numbers, bools, strings, lists."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if _math.isnan(value):
            return "nan"
        if _math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _json.dumps(value)  # a TOML basic string (JSON escapes are TOML escapes)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return toml_value(value.tolist())
    raise TypeError(f"no TOML spelling for {type(value).__name__} {value!r}")


def _overrides(overrides):
    """Overrides as the engine takes them, "dotted.key=VALUE" (VALUE a TOML value), from a
    dict {key: Python value} or an iterable of such strings (the CLI's --set)."""
    if overrides is None:
        return []
    if isinstance(overrides, str):
        return [overrides]
    if isinstance(overrides, dict):
        return [f"{k}={toml_value(v)}" for k, v in overrides.items()]
    return [str(o) for o in overrides]


def load_scene(path, overrides=None):
    """Reads and validates a scene file (docs/scene-format.md). `overrides`: a dict
    {"frame.alpha": 0.7, "simulation.t_end": 2} or a list of "key=VALUE" strings, applied
    like `rubble run --set`. Raises rubble.InputError (a ValueError) with the engine's one-line
    message ("FILE: key 'KEY': value 'VALUE': what is wrong")."""
    return _rubble._load_scene(str(path), _overrides(overrides))


def parse_scene(text, overrides=None, name="<string>"):
    """Like load_scene, from TOML text; `name` stands for the file in messages."""
    return _rubble._parse_scene(text, name, _overrides(overrides))


def analyze(path, frame=-1, history=True, drop_threshold=None, rest_speed=None,
            ground_tolerance=None, bins_per_decade=5, debris_cell=0.5):
    """The analysis of a run file at `frame` (negative: from the end), as `rubble analyze
    --json` writes it (docs/analysis.md, "JSON report"), parsed into a dict. history=False
    analyses the one frame only (no DR(t), no mechanisms), like --no-history."""
    text = _rubble._analyze_text(str(path), frame, history, drop_threshold, rest_speed,
                                 ground_tolerance, bins_per_decade, True, debris_cell)
    return _json.loads(text)
