#!/usr/bin/env python3
"""Run the hostile-input corpus against every subcommand of `rubble` and check its guarantees.

    run_corpus.py --rubble BUILD/apps/rubble/rubble [--jobs N] [--timeout S] [--filter TEXT]
                  [--keep DIR] [-v]

The inputs: the text files committed in tests/hostile/{scenes,sweeps,studies}/ (the first
comment line of each says what is expected: `# expect: exit=2; names=KEY,VALUE`), and the
binary and HDF5 files `make_corpus.py` writes into a temporary directory (damaged copies of a
real small run file, foreign HDF5 files, random bytes, ...). Each input runs against every
subcommand that takes it, each case in its own empty working directory, and every case is
checked for the guarantees of docs/RELIABILITY.md:

- the exit status is one of those expected (2 for bad input, 1 for a run that fails at run
  time, 0 for a valid input); never a signal;
- exit 2: exactly one line on stderr, `rubble: error: ...`, naming the input file (or the
  option) and the expected key and value; exit 1: exactly one `rubble: error:` line;
- nothing on stderr or stdout that looks like a crash: `terminate called`, `Segmentation
  fault`, a sanitizer report, HDF5's error stack (`HDF5-DIAG`), a bare `std::bad_alloc`, a
  Python traceback;
- a rejected input (exit 2) creates no file and changes none: the working directory (with its
  sentinel outputs, which --force or --json would overwrite) and the input are as before;
- no hang: each case ends within --timeout seconds.

It prints one row per case and a summary, and exits 1 on any violation. Cases in KNOWN (below)
are known failures: reported as XFAIL, not counted (and XPASS when they pass: take them off
the list). Registered with ctest as `hostile_corpus` (label `hostile`):
`ctest -L hostile --output-on-failure`.
"""

import argparse
import concurrent.futures
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))

# Known failures: case name -> why (with the issue it belongs to). Keep this list short and
# honest; a case here still runs, and passes as XPASS once the bug is fixed.
KNOWN = {
}

CRASH_PATTERNS = [
    "terminate called", "Segmentation fault", "core dumped", "AddressSanitizer",
    "LeakSanitizer", "UndefinedBehaviorSanitizer", "runtime error:", "HDF5-DIAG",
    "Traceback (most recent call last)", "Assertion", "Aborted", "what():",
]
BARE_BAD_ALLOC = re.compile(r"(^|[^\w])std::bad_alloc\s*$")

# The run files that also go through `info --json`, plain `analyze` and `render` (every run
# file goes through `info` and `analyze --json`): one of each way of damage, to keep the
# corpus under a minute (each rubble start costs ~0.3 s of CPU: VTK, MPI, HDF5).
FEW_RUNS = {"base", "zero", "trunc_half", "random_with_signature", "foreign", "position_2d",
            "connectivity_out_of_range", "nan_positions", "nan_time", "huge_extent",
            "huge_static", "no_attributes"}

SENTINEL = b"sentinel: must survive a rejected input\n"


def sha(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        h.update(f.read())
    return h.hexdigest()


def snapshot(root):
    """Every path under root with its type and content hash: what a rejected input must not change."""
    state = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for d in dirnames:
            state[os.path.relpath(os.path.join(dirpath, d), root)] = "dir"
        for f in filenames:
            p = os.path.join(dirpath, f)
            try:
                state[os.path.relpath(p, root)] = sha(p)
            except OSError:
                state[os.path.relpath(p, root)] = "unreadable"
    return state


def input_state(path):
    import stat
    try:
        mode = os.stat(path).st_mode
        if not stat.S_ISREG(mode):
            return f"special {stat.S_IFMT(mode)}"  # a directory, FIFO or device: not read
        return sha(path)
    except OSError as e:
        return f"unreadable ({e.errno})"


class Case:
    """One command line: argv (strings; {in} is the input, {w} the case's working directory),
    the allowed exit codes, the substrings the error line must hold, and what to prepare."""

    def __init__(self, name, sub, argv, expect, names=(), inputs=(), sentinels=(), what="",
                 after=None, names_file=None):
        self.name, self.sub, self.argv, self.expect = name, sub, argv, set(expect)
        self.names, self.inputs, self.sentinels, self.what = list(names), list(inputs), \
            list(sentinels), what
        self.after = after  # extra check of an exit-0/1 result: fn(workdir) -> problem or None
        # Exit 2 must name this file (the input's name); None for the option cases, whose
        # error names the option instead.
        self.names_file = names_file


def parse_header(path):
    """`# expect: exit=2|1; names=a,b` from a committed text file's first lines."""
    expect, names, what = {2}, [], ""
    with open(path, encoding="utf-8", errors="replace") as f:
        lines = [f.readline() for _ in range(3)]
    for line in lines:
        m = re.match(r"#\s*expect:\s*(.*)", line)
        if m:
            for part in m.group(1).split(";"):
                k, _, v = part.strip().partition("=")
                if k == "exit":
                    expect = {int(x) for x in v.split("|")}
                elif k == "names":
                    names = [x for x in v.split(",") if x]
        elif line.startswith("#") and not what:
            what = line[1:].strip()
    return expect, names, what


def check(case, proc_rc, out, err, elapsed, timeout, before, after, inputs_before, inputs_after):
    problems = []
    if proc_rc is None:
        return [f"hang: no exit within {timeout} s"]
    if proc_rc < 0:
        problems.append(f"killed by signal {-proc_rc}")
    elif proc_rc not in case.expect:
        problems.append(f"exit {proc_rc}, expected {'|'.join(map(str, sorted(case.expect)))}")
    text = out + "\n" + err
    for pat in CRASH_PATTERNS:
        if pat in text:
            problems.append(f"crash-like output: {pat!r}")
    if any(BARE_BAD_ALLOC.search(l) for l in err.splitlines()):
        problems.append("a bare std::bad_alloc")
    lines = [l for l in err.splitlines() if l.strip()]
    errors = [l for l in lines if l.startswith("rubble: error:")]
    if proc_rc == 2:
        if len(lines) != 1:
            problems.append(f"{len(lines)} lines on stderr, expected 1")
        if not errors:
            problems.append("no 'rubble: error:' line")
    elif proc_rc == 1 and len(errors) != 1:
        problems.append(f"{len(errors)} 'rubble: error:' lines, expected 1")
    elif proc_rc == 0 and errors:
        problems.append("exit 0 with an error line")
    if proc_rc == 2 and errors and case.names_file and case.names_file not in errors[0]:
        problems.append(f"the error line does not name the file {case.names_file!r}")
    if proc_rc in (1, 2) and errors:
        line = errors[0]
        for n in case.names:
            if n not in line:
                problems.append(f"the error line does not name {n!r}")
    if proc_rc == 2 and before != after:
        added = sorted(set(after) - set(before))
        changed = sorted(k for k in before if k in after and before[k] != after[k])
        removed = sorted(set(before) - set(after))
        problems.append("rejected, yet the outputs changed: " + ", ".join(
            [f"+{a}" for a in added] + [f"~{c}" for c in changed] + [f"-{r}" for r in removed]))
    if inputs_before != inputs_after:
        problems.append("the input file changed")
    return problems


def run_case(case, rubble, root, timeout, env):
    work = os.path.join(root, "cases", case.name)
    os.makedirs(work)
    for rel, content in case.sentinels:
        path = os.path.join(work, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "wb") as f:
            f.write(content)
    argv = [rubble] + [a.replace("{w}", work) for a in case.argv]
    before = snapshot(work)
    inputs_before = [input_state(p) for p in case.inputs]
    t0 = time.monotonic()
    try:
        proc = subprocess.run(argv, cwd=work, capture_output=True, timeout=timeout, env=env,
                              stdin=subprocess.DEVNULL)
        rc, out, err = proc.returncode, proc.stdout.decode("utf-8", "replace"), \
            proc.stderr.decode("utf-8", "replace")
    except subprocess.TimeoutExpired as e:
        rc, out, err = None, (e.stdout or b"").decode("utf-8", "replace"), \
            (e.stderr or b"").decode("utf-8", "replace")
    elapsed = time.monotonic() - t0
    after = snapshot(work)
    inputs_after = [input_state(p) for p in case.inputs]
    problems = check(case, rc, out, err, elapsed, timeout, before, after, inputs_before,
                     inputs_after)
    if case.after and rc in (0, 1) and not problems:
        p = case.after(work)
        if p:
            problems.append(p)
    first = next((l for l in err.splitlines() if l.startswith("rubble: error:")),
                 err.strip().splitlines()[-1] if err.strip() else "")
    return {"case": case, "rc": rc, "elapsed": elapsed, "problems": problems, "line": first,
            "argv": argv, "err": err}


def has_file(rel, what):
    def after(work):
        return None if os.path.exists(os.path.join(work, rel)) else f"exit 0 but no {what}"
    return after


def frames_kept(rubble, rel):
    """A run that failed at run time keeps its frames: `rubble info` reads the file."""
    def after(work):
        p = subprocess.run([rubble, "info", os.path.join(work, rel)], capture_output=True,
                           text=True, timeout=30)
        if p.returncode != 0:
            return f"the failed run's file does not read back: {p.stderr.strip()}"
        if not re.search(r"^frames\s+[1-9]", p.stdout, re.M):
            return "the failed run's file holds no frame"
        return None
    return after


def json_rewritten(rel):
    def after(work):
        p = os.path.join(work, rel)
        try:
            with open(p) as f:
                json.load(f)
        except (OSError, ValueError) as e:
            return f"exit 0 but {rel} is not a JSON report ({e})"
        return None
    return after


def build_cases(corpus, has_render, rubble):
    cases = []
    src = lambda *p: os.path.join(HERE, *p)
    with open(os.path.join(corpus, "manifest.json")) as f:
        manifest = json.load(f)

    def inputs(kind):
        """(name, path, expect, names, what) of committed and generated inputs of a kind."""
        sub = {"scene": "scenes", "sweep": "sweeps", "study": "studies"}.get(kind)
        items = []
        if sub:
            for fn in sorted(os.listdir(src(sub))):
                if fn.endswith(".toml"):
                    e, n, w = parse_header(src(sub, fn))
                    items.append((fn[:-5], src(sub, fn), e, n, w, {}))
        for m in manifest:
            if m["kind"] == kind:
                stem = os.path.splitext(os.path.basename(m["path"]))[0]
                if m["path"].startswith("/dev/"):
                    stem = "dev_" + stem
                items.append((stem + "~gen",
                              m["path"], set(m["expect"]), m["names"], m["what"],
                              {k: set(v) for k, v in m.get("expect_by", {}).items()}))
        return items

    root_user = os.geteuid() == 0
    skipped = []

    def unreadable_skip(name, path):
        if root_user and "unreadable" in name:
            skipped.append(f"{name}: running as root, file permissions do not apply")
            return True
        return False

    # --- scenes: rubble run SCENE -o OUT ---
    for name, path, expect, names, what, _ in inputs("scene"):
        if unreadable_skip(name, path):
            continue
        base = os.path.basename(path)
        named = names
        cases.append(Case(f"run/{name}", "run", ["run", path, "-o", "{w}/out.h5", "-q"], expect,
                          named, [path], what=what,
                          after=has_file("out.h5", "run file") if expect == {0} else None))
    # A rejected scene with --force onto an existing run file: the file must survive.
    for name in ("absurd_t_end_1e300", "huge_cells", "syntax_unclosed_table", "nan_position",
                 "element_missing_node"):
        path = src("scenes", name + ".toml")
        cases.append(Case(f"run-force/{name}", "run",
                          ["run", path, "-o", "{w}/old.h5", "-q", "--force"], {2},
                          [], [path], sentinels=[("old.h5", SENTINEL)],
                          what="rejected scene onto an existing output with --force"))

    # --- options of `run`, on valid scenes ---
    spheres, frame = src("scenes", "ok_spheres.toml"), src("scenes", "ok_frame.toml")
    run_opts = [
        ("set-t_end-1e300", spheres, ["--set", "simulation.t_end=1e300"], ["simulation.t_end"]),
        ("set-t_end-nan", spheres, ["--set", "simulation.t_end=nan"], ["simulation.t_end", "nan"]),
        ("set-t_end-inf", spheres, ["--set", "simulation.t_end=inf"], ["simulation.t_end", "inf"]),
        ("set-t_end-string", spheres, ["--set", 'simulation.t_end="1"'], ["simulation.t_end"]),
        ("set-t_end-empty", spheres, ["--set", "simulation.t_end="], ["simulation.t_end"]),
        ("set-t_end-bad-toml", spheres, ["--set", "simulation.t_end=[1,"], ["simulation.t_end"]),
        ("set-dt-negative", spheres, ["--set", "simulation.dt=-1"], ["simulation.dt", "-1"]),
        ("set-dt-1e-300", spheres, ["--set", "simulation.dt=1e-300"], ["simulation.dt"]),
        ("set-no-equals", spheres, ["--set", "simulation.t_end"], ["--set", "simulation.t_end"]),
        ("set-no-key", spheres, ["--set", "=1"], ["--set"]),
        ("set-unknown-key", spheres, ["--set", "simulation.bogus=1"], ["simulation.bogus"]),
        ("set-table-to-scalar", spheres, ["--set", "simulation=1"], ["simulation"]),
        ("set-deep-unknown", spheres, ["--set", "a.b.c.d=1"], ["a"]),
        ("set-index-syntax", spheres, ["--set", "node[0].mass=1"], ["node[0]"]),
        ("set-huge-cells", frame, ["--set", "frame.cells=[100000,100000,100000]"], ["frame"]),
        ("set-alpha-zero", frame, ["--set", "frame.alpha=0"], ["frame.alpha", "0"]),
        ("set-remove-interior-one-bay", frame, ["--set", 'protocol.remove=["interior"]'],
         ["protocol.remove[0]", '"interior"']),
        ("set-remove-bare-scenario", frame, ["--set", 'protocol.remove="corner"'],
         ["protocol.remove", '"corner"']),
        ("set-mass-negative", spheres, ["--set", "contact.Y=-1"], ["contact.Y", "-1"]),
        ("t-end-zero", spheres, ["--t-end", "0"], ["--t-end", "0"]),
        ("t-end-negative", spheres, ["--t-end", "-1"], ["--t-end", "-1"]),
        ("t-end-nan", spheres, ["--t-end", "nan"], ["--t-end", "nan"]),
        ("t-end-1e300", spheres, ["--t-end", "1e300"], ["--t-end"]),
        ("t-end-text", spheres, ["--t-end", "soon"], ["--t-end", "soon"]),
        ("dt-zero", spheres, ["--dt", "0"], ["--dt", "0"]),
        ("dt-1e-300", spheres, ["--dt", "1e-300"], ["--dt"]),
        ("dt-inf", spheres, ["--dt", "inf"], ["--dt", "inf"]),
        ("threads-zero", spheres, ["--threads", "0"], ["--threads", "0"]),
        ("threads-negative", spheres, ["--threads", "-3"], ["--threads", "-3"]),
        ("threads-huge", spheres, ["--threads", "99999999999999999999"], ["--threads"]),
        ("integrator-rk4", spheres, ["--integrator", "rk4"], ["--integrator", "rk4"]),
        ("unknown-option", spheres, ["--bogus"], ["--bogus"]),
        ("summary-json-missing-dir", spheres, ["--summary-json", "{w}/nodir/s.json"],
         ["--summary-json"]),
        ("summary-json-is-dir", spheres, ["--summary-json", "{w}"], ["--summary-json"]),
    ]
    for name, scene, extra, names in run_opts:
        cases.append(Case(f"run-opt/{name}", "run", ["run", scene, "-o", "{w}/out.h5", "-q"] + extra,
                          {2}, names, [scene]))
    for name, out, names in (("o-missing-dir", "{w}/nodir/out.h5", ["--output"]),
                             ("o-directory", "{w}", ["--output"]),
                             ("o-empty", "", ["--output"])):
        cases.append(Case(f"run-opt/{name}", "run", ["run", spheres, "-o", out, "-q"], {2}, names,
                          [spheres]))
    cases.append(Case("run-opt/o-missing", "run", ["run", spheres, "-q"], {2}, ["--output"],
                      [spheres]))
    cases.append(Case("run-opt/o-exists", "run", ["run", spheres, "-o", "{w}/old.h5", "-q"], {2},
                      ["--output", "--force"], [spheres], sentinels=[("old.h5", SENTINEL)]))
    # The output is the scene itself, even with --force: refused, the scene untouched.
    cases.append(Case("run-opt/o-is-scene", "run",
                      ["run", "{w}/scene.toml", "-o", "{w}/scene.toml", "-q", "--force"], {2},
                      ["--output"], sentinels=[("scene.toml", open(spheres, "rb").read())]))

    # A run that fails at run time (dt 10x the stability limit: the energy check ends it after
    # a few steps): exit 1, one error line, and the frames written before are kept.
    cases.append(Case("run-fail/blow-up", "run",
                      ["run", frame, "-o", "{w}/out.h5", "-q", "--dt", "4e-4", "--t-end", "0.02"],
                      {1}, ["run failed", "blew up"], [frame], after=frames_kept(rubble, "out.h5")))
    cases.append(Case("run-fail/blow-up-force", "run",
                      ["run", frame, "-o", "{w}/old.h5", "-q", "--dt", "4e-4", "--t-end", "0.02",
                       "--force"], {1}, ["run failed"], [frame], sentinels=[("old.h5", SENTINEL)],
                      after=frames_kept(rubble, "old.h5")))

    # --- run files: info, info --json, analyze, analyze --json, render ---
    base_run = os.path.join(corpus, "runs", "base.h5")
    for name, path, expect, names, what, expect_by in inputs("run"):
        if unreadable_skip(name, path):
            continue
        named = ana_named = names
        ana_expect = expect_by.get("analyze", expect)
        cases.append(Case(f"info/{name}", "info", ["info", path], expect, named, [path], what=what))
        few = name.split("~")[0] in FEW_RUNS
        if few:
            cases.append(Case(f"info-json/{name}", "info", ["info", path, "--json"], expect, named,
                              [path], what=what))
        if 0 in expect and few:
            cases.append(Case(f"analyze/{name}", "analyze", ["analyze", path], ana_expect,
                              ana_named, [path], what=what))
        # analyze --json over an existing report: rewritten on success, untouched on rejection.
        cases.append(Case(f"analyze-json/{name}", "analyze",
                          ["analyze", path, "--json", "{w}/report.json"], ana_expect, ana_named,
                          [path], sentinels=[("report.json", SENTINEL)], what=what,
                          after=json_rewritten("report.json") if 0 in ana_expect else None))
        if has_render and few:
            cases.append(Case(f"render/{name}", "render",
                              ["render", path, "--out", "{w}/frames", "--frames", "-1", "--size",
                               "32x24", "-q"], expect, named, [path], what=what))
    ana_opts = [
        # (the frame is checked against the run file: the message names the file and the frame)
        ("frame-beyond", ["--frame", "999999"], ["frame 999999"]),
        ("frame-before", ["--frame", "-999999"], ["frame -999999"]),
        ("frame-huge", ["--frame", "99999999999999999999"], ["frame"]),
        ("bins-zero", ["--bins-per-decade", "0"], ["--bins-per-decade", "0"]),
        ("bins-negative", ["--bins-per-decade", "-1"], ["--bins-per-decade", "-1"]),
        ("bins-huge", ["--bins-per-decade", "2000000000"], ["--bins-per-decade"]),
        ("rest-speed-negative", ["--rest-speed", "-1"], ["--rest-speed", "-1"]),
        ("rest-speed-nan", ["--rest-speed", "nan"], ["--rest-speed", "nan"]),
        ("drop-threshold-zero", ["--drop-threshold", "0"], ["--drop-threshold", "0"]),
        ("drop-threshold-nan", ["--drop-threshold", "nan"], ["--drop-threshold", "nan"]),
        ("ground-tolerance-negative", ["--ground-tolerance", "-1"], ["--ground-tolerance", "-1"]),
        ("ground-tolerance-inf", ["--ground-tolerance", "inf"], ["--ground-tolerance", "inf"]),
        ("json-missing-dir", ["--json", "{w}/nodir/r.json"], ["--json"]),
        ("csv-is-run", ["--csv", base_run], ["--csv"]),
        ("plots-is-file", ["--plots", "{w}/old.h5"], ["--plots"]),
    ]
    for name, extra, names in ana_opts:
        cases.append(Case(f"analyze-opt/{name}", "analyze", ["analyze", base_run] + extra, {2},
                          names, [base_run], sentinels=[("old.h5", SENTINEL)]))
    if has_render:
        ren_opts = [
            ("size-zero", ["--size", "0x0"], ["--size", "0x0"]),
            ("size-huge", ["--size", "100000x100000"], ["--size", "100000x100000"]),
            ("size-overflow", ["--size", "99999999999x2"], ["--size"]),
            ("size-text", ["--size", "big"], ["--size", "big"]),
            ("size-negative", ["--size", "-5x5"], ["--size", "-5x5"]),
            ("frames-beyond", ["--frames", "99999"], ["--frames", "99999"]),
            ("frames-open-range", ["--frames", "1-"], ["--frames", "1-"]),
            ("frames-text", ["--frames", "abc"], ["--frames", "abc"]),
            ("frames-reversed", ["--frames", "2-1"], ["--frames", "2-1"]),
            ("frames-huge", ["--frames", "0-99999999999999999999"], ["--frames"]),
            ("every-zero", ["--every", "0"], ["--every", "0"]),
            ("fps-zero", ["--fps", "0"], ["--fps", "0"]),
            ("color-unknown", ["--color", "pink"], ["--color", "pink"]),
            ("camera-unknown", ["--camera", "fisheye"], ["--camera", "fisheye"]),
            ("out-is-file", ["--out", "{w}/old.h5"], ["--out"]),
            ("movie-bad-ext", ["--movie", "{w}/m.avi"], ["--movie"]),
            ("movie-missing-dir", ["--movie", "{w}/nodir/m.mp4"], ["--movie"]),
        ]
        for name, extra, names in ren_opts:
            argv = ["render", base_run, "-q"] + extra
            if "--out" not in extra:
                argv += ["--out", "{w}/frames"]
            cases.append(Case(f"render-opt/{name}", "render", argv, {2}, names, [base_run],
                              sentinels=[("old.h5", SENTINEL)]))
    cases.append(Case("info-opt/unknown-option", "info", ["info", base_run, "--bogus"], {2},
                      ["--bogus"], [base_run]))
    cases.append(Case("info-opt/no-file", "info", ["info"], {2}, []))

    # --- sweeps: dry run; the valid one also for real ---
    for name, path, expect, names, what, _ in inputs("sweep"):
        named = names
        cases.append(Case(f"sweep/{name}", "sweep", ["sweep", path, "-o", "{w}/out", "--dry-run",
                                                     "-q"], expect, named, [path], what=what))
    ok_sweep = src("sweeps", "ok_two_points.toml")
    cases.append(Case("sweep-real/ok_two_points", "sweep",
                      ["sweep", ok_sweep, "-o", "{w}/out", "-q", "--jobs", "1", "--no-plots"], {0},
                      [], [ok_sweep], after=has_file("out/table.csv", "table.csv")))
    for name, extra, names in (("jobs-zero", ["--jobs", "0"], ["--jobs", "0"]),
                               ("boundary-unknown", ["--boundary", "alpha_x"], ["alpha_x"]),
                               ("o-is-file", [], ["old.h5"])):
        out = "{w}/old.h5" if name == "o-is-file" else "{w}/out"
        dry = [] if name == "o-is-file" else ["--dry-run"]  # a dry run writes nothing
        cases.append(Case(f"sweep-opt/{name}", "sweep",
                          ["sweep", ok_sweep, "-o", out, "-q", "--no-plots"] + dry + extra, {2}, names,
                          [ok_sweep], sentinels=[("old.h5", SENTINEL)]))

    # --- studies: dry run ---
    for name, path, expect, names, what, _ in inputs("study"):
        named = names
        cases.append(Case(f"study/{name}", "study",
                          ["study", "accuracy", path, "-o", "{w}/out", "--dry-run", "-q"], expect,
                          named, [path], what=what))
    ok_study = src("studies", "ok_one_problem.toml")
    cases.append(Case("study-opt/kind-unknown", "study",
                      ["study", "bogus", ok_study, "-o", "{w}/out", "--dry-run"], {2}, ["bogus"],
                      [ok_study]))
    cases.append(Case("study-opt/jobs-zero", "study",
                      ["study", "accuracy", ok_study, "-o", "{w}/out", "--dry-run", "--jobs", "0"],
                      {2}, ["--jobs", "0"], [ok_study]))
    cases.append(Case("cli/unknown-subcommand", "-", ["explode"], {2}, ["explode"]))
    # The cases of an input file (not of an option): exit 2 must name the file.
    for c in cases:
        if c.name.split("/")[0] in ("run", "run-force", "info", "info-json", "analyze",
                                    "analyze-json", "render", "sweep", "study") and c.inputs:
            c.names_file = os.path.basename(c.inputs[0])
    return cases, skipped


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rubble", required=True, help="the rubble binary")
    ap.add_argument("--jobs", type=int, default=max(2, min(8, os.cpu_count() or 2)),
                    help="cases at once (default: cores, 2 to 8)")
    ap.add_argument("--timeout", type=float, default=20.0, help="seconds per case (default 20)")
    ap.add_argument("--filter", default="", help="run only the cases whose name contains this")
    ap.add_argument("--keep", help="keep the corpus and the cases' directories here")
    ap.add_argument("-v", "--verbose", action="store_true", help="print every case's error line")
    ap.add_argument("--list", action="store_true", help="list the cases and run none")
    args = ap.parse_args()
    rubble = os.path.abspath(args.rubble)
    if not os.access(rubble, os.X_OK):
        sys.exit(f"run_corpus.py: not an executable: {rubble}")
    t_start = time.monotonic()
    root = os.path.abspath(args.keep) if args.keep else tempfile.mkdtemp(prefix="rubble-hostile-")
    if args.keep:
        shutil.rmtree(root, ignore_errors=True)
        os.makedirs(root)
    corpus = os.path.join(root, "corpus")
    gen = subprocess.run([sys.executable, os.path.join(HERE, "make_corpus.py"), "--rubble", rubble,
                          "--out", corpus], capture_output=True, text=True)
    if gen.returncode != 0:
        sys.exit(f"run_corpus.py: make_corpus.py failed:\n{gen.stdout}{gen.stderr}")
    # The subcommands this build has (render, analyze, sweep and study are optional).
    helptext = subprocess.run([rubble, "--help"], capture_output=True, text=True).stdout
    subs = set(re.findall(r"^\s{2}(\w+)\s{2,}", helptext.split("Subcommands:")[-1], re.M))
    cases, skipped = build_cases(corpus, "render" in subs, rubble)
    for sub in ("info", "analyze", "render", "sweep", "study"):
        if sub not in subs:
            n = sum(c.sub == sub for c in cases)
            skipped.append(f"{sub}: this rubble was built without it ({n} cases)")
    cases = [c for c in cases if c.sub in subs or c.sub in ("-", "run")]
    if args.filter:
        cases = [c for c in cases if args.filter in c.name]
    if args.list:
        for c in cases:
            print(f"{c.name}: {' '.join(c.argv)}")
        print(f"{len(cases)} cases")
        if not args.keep:
            shutil.rmtree(root, ignore_errors=True)
        return 0
    # GOMP_SPINCOUNT set: rubble would otherwise start itself a second time to set it (main.cpp),
    # and a start is most of a case's cost.
    env = dict(os.environ, OMP_NUM_THREADS="1", LC_ALL="C", GOMP_SPINCOUNT="1000")
    results = []
    with concurrent.futures.ThreadPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(run_case, c, rubble, root, args.timeout, env) for c in cases]
        for fut in futures:
            results.append(fut.result())

    counts = {"pass": 0, "FAIL": 0, "xfail": 0, "XPASS": 0}
    width = max(len(r["case"].name) for r in results)
    for r in results:
        c = r["case"]
        known = KNOWN.get(c.name)
        if r["problems"]:
            verdict = "xfail" if known else "FAIL"
        else:
            verdict = "XPASS" if known else "pass"
        counts[verdict] += 1
        rc = "hang" if r["rc"] is None else str(r["rc"])
        if verdict != "pass" or args.verbose:
            print(f"{verdict:5} {c.name:{width}} rc={rc:4} {r['elapsed']:5.1f}s  {r['line'][:160]}")
        else:
            print(f"{verdict:5} {c.name:{width}} rc={rc:4} {r['elapsed']:5.1f}s")
        if verdict == "FAIL":
            for p in r["problems"]:
                print(f"        problem: {p}")
            print(f"        command: {' '.join(r['argv'])}")
            for l in r["err"].strip().splitlines()[:6]:
                print(f"        stderr: {l[:200]}")
        elif verdict == "xfail":
            print(f"        known: {known}; now: {'; '.join(r['problems'])}")
        elif verdict == "XPASS":
            print(f"        passes now: take it off KNOWN ({known})")
    for s in skipped:
        print(f"skip  {s}")
    by_sub = {}
    for r in results:
        by_sub[r["case"].sub] = by_sub.get(r["case"].sub, 0) + 1
    print(f"\nhostile corpus: {len(results)} cases ({', '.join(f'{k} {v}' for k, v in sorted(by_sub.items()))}); "
          f"{counts['pass']} pass, {counts['FAIL']} FAIL, {counts['xfail']} known failures, "
          f"{counts['XPASS']} XPASS, {len(skipped)} skipped; {time.monotonic() - t_start:.0f} s")
    if not args.keep:
        for dirpath, dirnames, filenames in os.walk(root):
            for n in dirnames + filenames:
                try:
                    os.chmod(os.path.join(dirpath, n), 0o700)
                except OSError:
                    pass
        shutil.rmtree(root, ignore_errors=True)
    return 1 if counts["FAIL"] else 0


if __name__ == "__main__":
    sys.exit(main())
