"""Run files, analysis reports and rubble's CSV tables as pandas DataFrames (docs/python.md,
"Tables for pandas").

pandas is optional: the rest of the module works without it, and each function here says in
one ImportError line that it needs pandas (Debian: python3-pandas). Column names are those of
the sources: the run file's energy terms (rubble.RunFile.energies()), the analysis report's
keys, the CSV files' headers; categorical columns take their categories from the engine's
words (rubble.words).
"""

import io as _io
import os as _os
import sys as _sys

import numpy as _np

from . import _rubble

# The words the engine writes for its outcomes and its run-file codes (outcomes.hpp):
# run_status, end_phase, service_status, collapse_class, stability_mode (tuples), failure_cause
# and member_kind ({code: word}).
words = _rubble._words

# Columns of rubble's tables whose cells are one of the engine's words: categorical columns
# with those words as categories (a word the engine does not know, from another version, is
# added to them rather than lost).
_CATEGORIES = {
    "end_phase": words["end_phase"],
    "service_status": words["service_status"],
    "collapse_class": words["collapse_class"],
    "cause": tuple(words["failure_cause"].values()),
    "kind": tuple(words["member_kind"].values()),
}


def _pandas(what):
    """pandas, or one ImportError line naming what needed it and the package that has it."""
    try:
        import pandas
    except ImportError:
        raise ImportError(f"rubble.{what} needs pandas, which {_sys.executable} lacks: install "
                          "python3-pandas (Debian) or pandas for this interpreter") from None
    return pandas


def _categorical(pd, values, categories):
    """values as a categorical over `categories`, then any other value in order of appearance."""
    values = pd.Series(values, dtype=object)
    extra = [v for v in pd.unique(values.dropna()) if v not in categories]
    return pd.Categorical(values, categories=list(categories) + extra)


def _typed(pd, df):
    """The engine's word columns as categoricals; flag columns that hold missing cells (object
    columns of True/False/NaN after read_csv) as pandas' nullable boolean."""
    for name in df.columns:
        if name in _CATEGORIES:
            df[name] = _categorical(pd, df[name], _CATEGORIES[name])
        elif df[name].dtype == object:
            present = df[name].dropna()
            if len(present) and all(isinstance(v, (bool, _np.bool_)) for v in present):
                df[name] = df[name].astype("boolean")
    return df


def read_table(path, index=None):
    """One of rubble's CSV tables (the sweep's table, ensemble and boundaries, `rubble analyze
    --csv`'s fragments, the accuracy study: engine/runfile/include/rubble/engine/csv.hpp) as a
    DataFrame: an empty cell is NaN (only that: a word like "none" stays a word), inf and -inf
    are floats, true/false flags bool (pandas' nullable "boolean" when some are missing), and
    end_phase, service_status, collapse_class, cause and kind categoricals of the engine's
    words. `path`: a file or a file-like object; `index`: a column to index by."""
    pd = _pandas("read_table")
    df = pd.read_csv(path, keep_default_na=False, na_values=[""])
    df = _typed(pd, df)
    return df.set_index(index) if index is not None else df


def sweep_table(path, table="table"):
    """A sweep's table (`rubble sweep ... -o DIR`, docs/sweeps.md) as a DataFrame, read as
    read_table reads: `path` is DIR or a CSV file in it; `table` is "table" (one row per point,
    indexed by its id), "ensemble" or "boundaries" (DIR/TABLE.csv) when `path` is a folder."""
    _pandas("sweep_table")
    path = _os.fspath(path)
    if _os.path.isdir(path):
        path = _os.path.join(path, table + ".csv")
    df = read_table(path)
    return df.set_index("id") if "id" in df.columns else df


def _report(report):
    """A report dict as given, or the analysis of the run file at a path."""
    if isinstance(report, dict):
        return report
    from . import analyze
    return analyze(report)


def dr_frame(report):
    """DR(t) of an analysis report (rubble.analyze, or the path of a run file to analyse):
    indexed by time [s], a column "dr" (the whole structure) and "dr_storey_K" per floor K."""
    pd = _pandas("dr_frame")
    h = _report(report)["dr_history"]
    data = {"dr": h["dr"]}
    for storey, series in zip(h["storeys"], h["dr_per_storey"]):
        data[f"dr_storey_{storey}"] = series
    # JSON null (a non-finite number) is NaN here.
    return pd.DataFrame(data, index=pd.Index(h["time"], name="time"), dtype=float)


def mass_distribution_frame(report):
    """The log-binned fragment-mass distribution p(m / M_tot) of an analysis report (or of the
    run file at a path), docs/analysis.md: one row per bin, indexed by the bin's centre, with
    its edges ("low", "high"), "count" and "density". The ML power law is
    report["mass_distribution"]["ml_fit"]."""
    pd = _pandas("mass_distribution_frame")
    m = _report(report)["mass_distribution"]
    edges = _np.asarray(m["edges"], dtype=float)
    return pd.DataFrame({"low": edges[:-1], "high": edges[1:],
                         "count": _np.asarray(m["counts"], dtype=_np.int64),
                         "density": _np.asarray(m["density"], dtype=float)},
                        index=pd.Index(_np.asarray(m["centres"], dtype=float), name=m["variable"]))


def fragments_frame(path, frame=-1, rest_speed=None, ground_tolerance=None):
    """The fragments of a run file's frame, heaviest first: the table of `rubble analyze
    --csv` (docs/analysis.md, "Outputs"), indexed by "fragment"; the flags (touches_ground,
    at_rest, resting) are 0 / 1 as written."""
    _pandas("fragments_frame")
    text = _rubble._analyze_text(_os.fspath(path), frame, False, None, rest_speed,
                                 ground_tolerance, 5, False)
    return read_table(_io.StringIO(text), index="fragment")


class RunFile(_rubble.RunFile):
    """A run file read through the engine's RunReader (docs/python.md, "Run files"), with its
    time series as DataFrames when pandas is installed."""

    def energies_frame(self):
        """Every frame's energy terms and their total [J] (/energy/*), indexed by time [s]."""
        pd = _pandas("RunFile.energies_frame")
        return pd.DataFrame(self.energies(), index=pd.Index(self.times, name="time"))

    def _final_failure_times(self):
        if len(self) == 0:
            return _np.full(self.num_elements, _np.inf)
        return _np.asarray(self.frame(-1)["failure_time"])

    def failures_frame(self):
        """One row per element that failed or was removed, in order of time (then element):
        "time" [s], "element", "cause" (tension, compression, rotation, removed; missing in
        files of the elastic law, which do not store it) and, for generated frames, the
        element's "kind" (column, beam, slab) and "storey". As Simulation.failures. The failure
        times are the file's final ones (a killed run's may be later than its last frame)."""
        pd = _pandas("RunFile.failures_frame")
        failure_time = self._final_failure_times()
        element = _np.flatnonzero(_np.isfinite(failure_time))
        element = element[_np.lexsort((element, failure_time[element]))]
        codes = self.failure_cause
        cause_words = words["failure_cause"]
        causes = ([cause_words.get(int(c)) for c in codes[element]] if codes is not None
                  else [None] * len(element))
        data = {"time": failure_time[element], "element": element.astype(_np.int64),
                "cause": _categorical(pd, causes, _CATEGORIES["cause"])}
        kind, storey = self.element_kind, self.element_storey
        if kind is not None:
            kind_words = words["member_kind"]
            data["kind"] = _categorical(pd, [kind_words.get(int(k)) for k in kind[element]],
                                        _CATEGORIES["kind"])
            data["storey"] = storey[element]
        return pd.DataFrame(data)

    def series_frame(self, dr=True):
        """Per-frame scalars, indexed by time [s]: "failed_elements" (failed by then, removed
        columns not counted; every element gone when the file has no failure causes: the
        elastic law), "removed_elements" (removed by the protocol; only with causes), then
        with dr=True the demolition ratio of the analysis ("dr", "dr_storey_K": dr_frame),
        then the energies (energies_frame)."""
        pd = _pandas("RunFile.series_frame")
        times = _np.asarray(self.times)
        failure_time = self._final_failure_times()
        codes = self.failure_cause
        removed_code = next(c for c, w in words["failure_cause"].items() if w == "removed")
        removed = (codes == removed_code) if codes is not None else _np.zeros(len(failure_time),
                                                                                bool)
        # Elements gone by each frame: failure_time <= t (as /elements/intact).
        def gone_by(mask):
            return _np.searchsorted(_np.sort(failure_time[mask]), times, side="right")
        data = {"failed_elements": gone_by(~removed)}
        if codes is not None:
            data["removed_elements"] = gone_by(removed)
        df = pd.DataFrame(data, index=pd.Index(times, name="time"))
        if dr:
            df = df.join(dr_frame(self.path))
        return df.join(self.energies_frame())
