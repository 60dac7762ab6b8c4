#!/usr/bin/env python3
"""The installed tree (cmake/install.cmake, docs/install.md), checked from outside the build.

    test_install.py install    --build BUILD --prefix PREFIX --pythondir REL
    test_install.py downstream --prefix PREFIX --pythondir REL --python PY --work DIR
                               --generator G --cxx CXX --cc CC
    test_install.py python     --prefix PREFIX --pythondir REL --python PY

install: `cmake --install BUILD --prefix PREFIX` into an emptied PREFIX; the layout's files are
there, none names the build folder, the installed CLI runs. downstream: examples/downstream as
installed, configured against PREFIX alone (find_package(rubble)), built and run on the
installed demo scene for 100 steps; its energies equal those of the installed Python module
after the same 100 steps; its renderer (rubble_link_render) draws a frame of a short run; its
physics-only program (rubble::physics) matches the cantilever's closed form and loads no library
of the scene or run files (ldd). python: `import rubble` from PREFIX with the user's site-packages
(where scripts/setup.sh puts its .pth into the build) and the build folder off the path, and
rubble.sweep of the installed examples/sweep-portal-small.toml run by the installed bin/rubble
(found beside the package, RUBBLE_BINARY unset).
The last two need the first (ctest fixture rubble_installed).
"""
import argparse
import glob
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile

SCENE = "share/rubble/examples/demo-collapse.toml"
# The engine's parts (engine/CMakeLists.txt), each a shared library librubble_PART.so.0.1.
ENGINE_PARTS = ["records", "physics", "scenefile", "runfile", "run"]
SONAME_VERSION = "0.1"
# Relative, the damped cantilever at rest against P L^3 / (3 E I) (examples/downstream/physics.cpp;
# tests/physics/physics_only_test.cpp holds the same scene to the same tolerance).
CANTILEVER_TOL = 1e-3
PYTHON = sys.executable  # --python: the interpreter the module was built for


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def python_env(prefix, pythondir):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.path.join(prefix, pythondir)
    env["PYTHONNOUSERSITE"] = "1"
    env["OMP_NUM_THREADS"] = "1"
    return env


def installed_python(prefix, pythondir, code, args=()):
    """Runs `code` with the installed module, in an empty folder; returns its stdout."""
    env = python_env(prefix, pythondir)
    env.pop("RUBBLE_BINARY", None)  # rubble.sweep finds the installed CLI itself
    with tempfile.TemporaryDirectory() as cwd:
        r = subprocess.run([PYTHON, "-c", code, *args], cwd=cwd, text=True,
                           capture_output=True, env=env)
    if r.returncode != 0:
        fail(f"python -c {code!r}: exit {r.returncode}\n{r.stdout}{r.stderr}")
    return r.stdout


def cmd_install(a):
    shutil.rmtree(a.prefix, ignore_errors=True)
    subprocess.run(["cmake", "--install", a.build, "--prefix", a.prefix], check=True,
                   stdout=subprocess.DEVNULL)
    expect = ["bin/rubble", "share/man/man1/rubble.1", "include/rubble/engine/simulation.hpp",
              "lib*/cmake/rubble/rubbleConfig.cmake", "lib*/cmake/rubble/rubbleConfigVersion.cmake",
              "lib*/cmake/rubble/rubbleTargets.cmake", SCENE,
              "share/rubble/examples/downstream/CMakeLists.txt", "share/rubble/docs/install.md",
              "share/rubble/README.md"]
    if a.pythondir:
        expect += [a.pythondir + "/rubble/__init__.py", a.pythondir + "/rubble/_build_info.py",
                   a.pythondir + "/rubble/_rubble*.so"]
    expect += [f"lib*/librubble_{p}.so.{SONAME_VERSION}"
               for p in ENGINE_PARTS + ["analysis", "studies"]]
    expect += ["include/rubble/studies/sweep.hpp", "include/rubble/studies/accuracy.hpp"]
    expect += [f"include/rubble/engine/{h}.hpp" for h in
               ["run_records", "model", "scene_io", "run_file", "simulation"]]
    for pattern in expect:
        if not glob.glob(os.path.join(a.prefix, pattern)):
            fail(f"not installed: {pattern}")
    for p in ENGINE_PARTS:
        lib = glob.glob(os.path.join(a.prefix, f"lib*/librubble_{p}.so.{SONAME_VERSION}"))[0]
        r = subprocess.run(["readelf", "-d", lib], text=True, capture_output=True, check=True)
        if f"[librubble_{p}.so.{SONAME_VERSION}]" not in r.stdout:
            fail(f"{lib}: SONAME is not librubble_{p}.so.{SONAME_VERSION}")
    build = os.path.realpath(a.build).encode()
    size, named = 0, []
    for root, _, files in os.walk(a.prefix):
        for f in files:
            p = os.path.join(root, f)
            size += os.path.getsize(p)
            if build in open(p, "rb").read():
                named.append(os.path.relpath(p, a.prefix))
    if named:
        fail(f"installed files name the build folder {build.decode()}: {', '.join(named)}")
    man = open(os.path.join(a.prefix, "share/man/man1/rubble.1")).read()
    if not man.startswith(".TH RUBBLE 1") or '.SH "rubble run"' not in man:
        fail("rubble.1 lacks its title or the section of `rubble run`")
    r = subprocess.run([os.path.join(a.prefix, "bin/rubble"), "--version"], text=True,
                       capture_output=True)
    if r.returncode != 0 or not r.stdout.startswith("rubble "):
        fail(f"installed rubble --version: exit {r.returncode}: {r.stdout}{r.stderr}")
    print(f"installed {size / 1e6:.1f} MB into {a.prefix}; {r.stdout.strip()}")


def cmd_downstream(a):
    src = os.path.join(a.prefix, "share/rubble/examples/downstream")
    shutil.rmtree(a.work, ignore_errors=True)
    subprocess.run(["cmake", "-S", src, "-B", a.work, "-G", a.generator,
                    "-DCMAKE_BUILD_TYPE=Release", f"-DCMAKE_PREFIX_PATH={a.prefix}",
                    f"-DCMAKE_CXX_COMPILER={a.cxx}", f"-DCMAKE_C_COMPILER={a.cc}"],
                   check=True, stdout=subprocess.DEVNULL)
    subprocess.run(["cmake", "--build", a.work], check=True, stdout=subprocess.DEVNULL)
    found = [ln.split("=", 1)[1] for ln in open(os.path.join(a.work, "CMakeCache.txt"))
             if ln.startswith("rubble_DIR:")]
    if not found or not os.path.realpath(found[0]).startswith(os.path.realpath(a.prefix) + "/"):
        fail(f"the downstream project found rubble elsewhere: rubble_DIR {found}")
    r = subprocess.run([os.path.join(a.work, "downstream"), os.path.join(a.prefix, SCENE)],
                       text=True, capture_output=True)
    print(r.stdout, end="")
    if r.returncode != 0:
        fail(f"downstream: exit {r.returncode}: {r.stderr}")
    lines = r.stdout.split("\n")
    words = lines[0].split()
    if words[4:6] != ["steps", "100"] or float(words[7]) <= 0:
        fail(f"downstream did not run 100 steps: {lines[0]!r}")
    energy = {k: float(v) for k, v in (ln.split() for ln in lines[1:] if ln)}
    if not all(math.isfinite(v) for v in energy.values()) or energy["kinetic"] <= 0:
        fail(f"energies not finite, or nothing moving after 100 steps: {energy}")
    check_physics_only(a.prefix, os.path.join(a.work, "downstream_physics"))
    render = os.path.join(a.work, "downstream_render")
    if glob.glob(os.path.join(a.prefix, "lib*/cmake/rubble/rubbleRenderTargets.cmake")):
        # rubble_link_render() from the package: a frame of a short run of the installed CLI.
        if not os.path.exists(render):
            fail("the installation has rubble::render but downstream_render was not built")
        with tempfile.TemporaryDirectory() as d:
            run = os.path.join(d, "short.h5")
            subprocess.run([os.path.join(a.prefix, "bin/rubble"), "run",
                            os.path.join(a.prefix, SCENE), "-o", run, "--t-end", "0.01", "-q"],
                           check=True)
            r = subprocess.run([render, run, d, "0"], text=True, capture_output=True)
            print(r.stdout, end="")
            pngs = glob.glob(os.path.join(d, "*.png"))
            if r.returncode != 0 or len(pngs) != 1 or os.path.getsize(pngs[0]) < 1000:
                fail(f"downstream_render: exit {r.returncode}, {pngs}: {r.stderr}")
    if not a.pythondir:
        return
    code = ("import json, sys, rubble; s = rubble.Simulation(rubble.load_scene(sys.argv[1]), 1)"
            "; s.advance(100); print(json.dumps(s.energies()))")
    py = json.loads(installed_python(a.prefix, a.pythondir, code.replace(
        "sys.argv[1]", repr(os.path.join(a.prefix, SCENE)))))
    for k, v in energy.items():
        if not math.isclose(v, py[k], rel_tol=1e-12, abs_tol=1e-12):
            fail(f"{k}: downstream {v!r}, installed Python module {py[k]!r}")
    print("downstream: the same energies as the installed Python module")


def check_physics_only(prefix, program):
    """The program linked with rubble::physics alone: it loads the physics and its records from
    the prefix, nothing of the scene or run files, and its cantilever meets the closed form."""
    env = {k: v for k, v in os.environ.items() if k != "LD_LIBRARY_PATH"}
    r = subprocess.run(["ldd", program], text=True, capture_output=True, env=env)
    if r.returncode != 0:
        fail(f"ldd {program}: exit {r.returncode}: {r.stderr}")
    loaded = {ln.split()[0]: ln for ln in r.stdout.splitlines() if ln.strip()}
    for p in ["records", "physics"]:
        ln = loaded.get(f"librubble_{p}.so.{SONAME_VERSION}", "")
        if os.path.realpath(prefix) not in ln and prefix not in ln:
            fail(f"downstream_physics does not load librubble_{p} from the prefix: {ln!r}")
    forbidden = ["hdf5", "toml", "deflate", "rubble_scenefile", "rubble_runfile", "rubble_run.",
                 "rubble_analysis"]
    bad = [n for n in loaded if any(w in n for w in forbidden)]
    if bad:
        fail(f"downstream_physics loads {bad}, which the physics must not need")
    r = subprocess.run([program], text=True, capture_output=True, env=env)
    print(r.stdout, end="")
    if r.returncode != 0:
        fail(f"downstream_physics: exit {r.returncode}: {r.stderr}")
    words = r.stdout.split()
    tip, exact = float(words[3]), float(words[5])
    if not math.isclose(tip, exact, rel_tol=CANTILEVER_TOL):
        fail(f"downstream_physics: tip {tip!r}, closed form {exact!r}")
    print("downstream_physics: the physics alone, no scene or run file libraries")


def cmd_python(a):
    out = installed_python(a.prefix, a.pythondir, "import rubble, rubble._rubble as m; "
                           "print(rubble.__file__); print(m.__file__); print(rubble.__version__)")
    init, ext, version = out.split("\n")[:3]
    root = os.path.realpath(os.path.join(a.prefix, a.pythondir))
    for f in (init, ext):
        if not os.path.realpath(f).startswith(root + os.sep):
            fail(f"imported {f}, not from {root}")
    print(f"import rubble {version}: {init}")
    # A sweep from the installed module: its points run the installed bin/rubble.
    code = ("import json, sys, rubble; print(rubble.rubble_executable()); "
            "r = rubble.sweep(sys.argv[1], 'out', jobs=2); "
            "print(json.dumps([(p['id'], p['status']) for p in r['rows']]))")
    out = installed_python(a.prefix, a.pythondir, code,
                           [os.path.join(a.prefix, "share/rubble/examples/sweep-portal-small.toml")])
    exe, rows = out.split("\n")[:2]
    if os.path.realpath(exe) != os.path.realpath(os.path.join(a.prefix, "bin/rubble")):
        fail(f"rubble.rubble_executable() is {exe}, not the installed bin/rubble")
    if json.loads(rows) != [["p000", "completed"], ["p001", "completed"]]:
        fail(f"rubble.sweep from the installed module: {rows}")
    print(f"rubble.sweep with {exe}: {rows}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["install", "downstream", "python"])
    ap.add_argument("--build")
    ap.add_argument("--prefix", required=True)
    ap.add_argument("--pythondir", default="")
    ap.add_argument("--work")
    ap.add_argument("--generator")
    ap.add_argument("--cxx")
    ap.add_argument("--cc")
    ap.add_argument("--python")
    a = ap.parse_args()
    global PYTHON
    PYTHON = a.python or PYTHON
    {"install": cmd_install, "downstream": cmd_downstream, "python": cmd_python}[a.what](a)


if __name__ == "__main__":
    main()
