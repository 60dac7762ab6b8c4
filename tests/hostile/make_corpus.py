#!/usr/bin/env python3
"""Generate the binary and HDF5 part of the hostile-input corpus into a directory.

    make_corpus.py --rubble BUILD/apps/rubble/rubble --out DIR

The text inputs (scenes, sweep and study files) are committed beside this script; what is
binary, large or derived from a real run file is made here at test time, so that no binary
goes into git. DIR/manifest.json lists every generated input with what `run_corpus.py` expects
of it:

    {"kind": "scene" | "run" | "sweep" | "study", "path": ..., "expect": [2], "names": [...],
     "what": "one line", "expect_by": {"analyze": [2]}}

`expect` is the set of allowed exit codes (`expect_by`: per subcommand, where it differs),
`names` substrings the one error line must hold
(besides the file's name). Needs h5py and numpy. Deterministic (fixed seeds).
"""

import argparse
import json
import os
import shutil
import subprocess
import sys

import h5py
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rubble", required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    out = os.path.abspath(args.out)
    for sub in ("scenes", "runs", "sweeps", "studies"):
        os.makedirs(os.path.join(out, sub), exist_ok=True)
    rng = np.random.default_rng(20261216)
    manifest = []

    def add(kind, path, expect, what, names=(), expect_by=None):
        manifest.append({"kind": kind, "path": path, "expect": list(expect), "names": list(names),
                         "what": what, "expect_by": expect_by or {}})

    def write(rel, data):
        path = os.path.join(out, rel)
        with open(path, "wb") as f:
            f.write(data)
        return path

    # ---- scenes that cannot be committed as text ----
    add("scene", write("scenes/empty.toml", b""), [2], "empty file", ["simulation"])
    add("scene", write("scenes/garbage.toml", rng.integers(0, 256, 4096, dtype=np.uint8).tobytes()),
        [2], "4 kB of random bytes")
    add("scene", write("scenes/nul_byte.toml", b"[simulation]\nt_end = 0.01\x00\n"), [2],
        "a NUL byte in the text")
    add("scene", write("scenes/utf16.toml", "[simulation]\nt_end = 0.01\n".encode("utf-16")), [2],
        "UTF-16 text (TOML is UTF-8)")
    add("scene", write("scenes/invalid_utf8.toml", b"[simulation]\nt_end = 0.01\nx = \"\xff\xfe\"\n"),
        [2], "a string with invalid UTF-8")
    depth = 100000
    add("scene", write("scenes/deep_nesting.toml",
                       b"[simulation]\nt_end = 0.01\nx = " + b"[" * depth + b"]" * depth + b"\n"),
        [2], f"arrays nested {depth} deep (a recursive parser's stack)")
    add("scene", write("scenes/deep_tables.toml",
                       b"[" + b".".join(b"a" for _ in range(20000)) + b"]\n"),
        [2], "a table header 20000 keys deep")
    add("scene", write("scenes/long_key.toml",
                       b"[simulation]\nt_end = 0.01\n" + b"k" * 1000000 + b" = 1\n"),
        [2], "an unknown key 1 MB long (the message cuts it)")
    big = ", ".join("0.0" for _ in range(300000))
    add("scene", write("scenes/huge_array.toml",
                       f"[simulation]\nt_end = 0.01\ngravity = [{big}]\n".encode()),
        [2], "gravity as an array of 300000 numbers", ["simulation.gravity"])
    os.makedirs(os.path.join(out, "scenes/directory.toml"), exist_ok=True)
    add("scene", os.path.join(out, "scenes/directory.toml"), [2], "a directory, not a file")
    add("scene", os.path.join(out, "scenes/does_not_exist.toml"), [2], "a missing file")
    os.mkfifo(os.path.join(out, "scenes/fifo.toml"), 0o600)
    add("scene", os.path.join(out, "scenes/fifo.toml"), [2], "a FIFO nobody writes (a read blocks)")
    add("scene", "/dev/zero", [2], "/dev/zero (a read never ends)")
    unreadable = write("scenes/unreadable.toml", b"[simulation]\nt_end = 0.01\n")
    os.chmod(unreadable, 0)
    add("scene", unreadable, [2], "a file without read permission (not testable as root)",
        ["Permission denied"])

    # ---- a real small run file, and damaged copies of it ----
    base_scene = os.path.join(HERE, "scenes", "ok_frame.toml")
    base = os.path.join(out, "runs", "base.h5")
    proc = subprocess.run([args.rubble, "run", base_scene, "-o", base, "-q", "--force",
                           "--threads", "1"], capture_output=True, text=True, timeout=120)
    if proc.returncode != 0:
        sys.exit(f"make_corpus.py: cannot make the base run file: {proc.stderr.strip()}")
    os.remove(os.path.join(out, "runs", "base.xmf"))
    add("run", base, [0], "a real small run file (28 nodes, 36 elements, 3 frames)")
    shutil.copy(base, os.path.join(out, "scenes", "hdf5_as_scene.toml"))
    add("scene", os.path.join(out, "scenes", "hdf5_as_scene.toml"), [2],
        "a run file given as the scene")
    data = open(base, "rb").read()
    n = len(data)

    add("run", write("runs/zero.h5", b""), [2], "zero bytes")
    for label, cut in (("8B", 8), ("superblock", 96), ("2k", 2048), ("10pc", n // 10),
                       ("half", n // 2), ("90pc", n * 9 // 10), ("minus1", n - 1)):
        add("run", write(f"runs/trunc_{label}.h5", data[:cut]), [2],
            f"the real run file cut to {cut} of {n} bytes")
    add("run", write("runs/random.h5", rng.integers(0, 256, 65536, dtype=np.uint8).tobytes()),
        [2], "64 kB of random bytes")
    sig = bytearray(rng.integers(0, 256, 65536, dtype=np.uint8).tobytes())
    sig[0:8] = b"\x89HDF\r\n\x1a\n"
    add("run", write("runs/random_with_signature.h5", bytes(sig)), [2],
        "random bytes behind an HDF5 signature")
    flipped = bytearray(data)
    for pos in rng.integers(1024, n, 64):
        flipped[pos] ^= 0xFF
    add("run", write("runs/bitflips.h5", bytes(flipped)), [0, 1, 2],
        "the real run file with 64 bytes flipped past the superblock (may still read)")
    add("run", write("runs/text_as_run.h5", open(base_scene, "rb").read()), [2],
        "a scene (TOML) given as the run file")
    os.makedirs(os.path.join(out, "runs/directory.h5"), exist_ok=True)
    add("run", os.path.join(out, "runs/directory.h5"), [2], "a directory, not a file")
    add("run", os.path.join(out, "runs/does_not_exist.h5"), [2], "a missing file")
    os.mkfifo(os.path.join(out, "runs/fifo.h5"), 0o600)
    add("run", os.path.join(out, "runs/fifo.h5"), [2], "a FIFO nobody writes (a read blocks)")
    unreadable = write("runs/unreadable.h5", data)
    os.chmod(unreadable, 0)
    add("run", unreadable, [2], "a run file without read permission (not testable as root)",
        ["Permission denied"])

    def h5(rel):
        return h5py.File(os.path.join(out, rel), "w")

    with h5("runs/foreign.h5") as f:
        f["x"] = np.arange(10.0)
        f.attrs["creator"] = "h5py"
    add("run", os.path.join(out, "runs/foreign.h5"), [2], "a foreign HDF5 file (made by h5py)")
    with h5("runs/groups_only.h5") as f:
        for g in ("nodes", "elements", "energy"):
            f.create_group(g)
        f.attrs["format_version"] = np.int64(1)
    add("run", os.path.join(out, "runs/groups_only.h5"), [2],
        "the right groups and format_version, no datasets")

    def variant(rel, what, edit, expect=(2,), names=(), expect_by=None):
        path = os.path.join(out, rel)
        shutil.copy(base, path)
        with h5py.File(path, "r+") as f:
            edit(f)
        add("run", path, expect, what, names, expect_by)

    def replace(f, name, value, **kw):
        del f[name]
        f.create_dataset(name, data=value, **kw)

    with h5py.File(base, "r") as f:
        F, N = f["nodes/position"].shape[:2]
        E = f["elements/connectivity"].shape[0]
    variant("runs/position_2d.h5", "nodes/position of shape [F,N,2]",
            lambda f: replace(f, "nodes/position", np.zeros((F, N, 2))), names=["position"])
    variant("runs/position_scalar.h5", "nodes/position a scalar",
            lambda f: replace(f, "nodes/position", 1.0), names=["position"])
    variant("runs/position_int.h5", "nodes/position of integers",
            lambda f: replace(f, "nodes/position", np.zeros((F, N, 3), dtype=np.int32)),
            expect=(0, 2))
    variant("runs/position_string.h5", "nodes/position of strings",
            lambda f: replace(f, "nodes/position", np.array([b"x"] * (F * N * 3)).reshape(F, N, 3)),
            names=["position"])
    variant("runs/time_string.h5", "time as strings",
            lambda f: replace(f, "time", np.array([b"t"] * F)), names=["time"])
    variant("runs/time_group.h5", "time a group, not a dataset",
            lambda f: (f.__delitem__("time"), f.create_group("time")), names=["time"])
    variant("runs/no_position.h5", "nodes/position missing",
            lambda f: f.__delitem__("nodes/position"), names=["position"])
    variant("runs/no_nodes.h5", "the nodes group missing",
            lambda f: f.__delitem__("nodes"), names=["nodes"])
    variant("runs/mass_short.h5", "nodes/mass shorter than N",
            lambda f: replace(f, "nodes/mass", np.ones(N - 3)), names=["mass"])
    variant("runs/position_fewer_nodes.h5", "nodes/position with N-1 nodes",
            lambda f: replace(f, "nodes/position", np.zeros((F, N - 1, 3))), names=["position"])
    variant("runs/connectivity_out_of_range.h5", "an element naming node 10^9",
            lambda f: f["elements/connectivity"].__setitem__((0, 1), 10 ** 9),
            names=["connectivity"])
    variant("runs/connectivity_negative.h5", "an element naming node -1",
            lambda f: f["elements/connectivity"].__setitem__((1, 0), -1), names=["connectivity"])
    variant("runs/connectivity_3cols.h5", "elements/connectivity of shape [E,3]",
            lambda f: replace(f, "elements/connectivity", np.zeros((E, 3), dtype=np.int32)),
            names=["connectivity"])
    variant("runs/nan_positions.h5", "NaN in every position of the last frame",
            lambda f: f["nodes/position"].__setitem__(F - 1, np.full((N, 3), np.nan)),
            expect=(0, 2), expect_by={"analyze": [2]})
    variant("runs/inf_mass.h5", "an infinite and a negative node mass",
            lambda f: f["nodes/mass"].__setitem__(slice(0, 2), [np.inf, -1.0]), expect=(0, 2),
            expect_by={"analyze": [2]})
    variant("runs/nan_time.h5", "every time NaN (no complete frame: info describes it)",
            lambda f: f["time"].__setitem__(slice(None), np.nan), expect=(0, 2))
    variant("runs/format_version_999.h5", "format_version 999",
            lambda f: f.attrs.__setitem__("format_version", np.int64(999)),
            names=["format_version", "999"])
    variant("runs/format_version_string.h5", "format_version a string",
            lambda f: f.attrs.__setitem__("format_version", "one"), names=["format_version"])
    variant("runs/no_attributes.h5", "every root attribute removed",
            lambda f: [f.attrs.__delitem__(k) for k in list(f.attrs)], expect=(0, 2))
    variant("runs/scene_attr_garbage.h5", "the scene attribute replaced by binary garbage",
            lambda f: f.attrs.__setitem__("scene", np.void(rng.integers(0, 256, 64, dtype=np.uint8)
                                                           .tobytes())), expect=(0, 2))

    def huge_extent(f):
        # Every series claims 10^9 frames, none of them written: the reader must not allocate
        # F x N x 3 doubles to find that out.
        for name, ds in list(f.items()) + list(f["nodes"].items()) + list(f["energy"].items()) \
                + list(f["elements"].items()):
            if isinstance(ds, h5py.Dataset) and ds.maxshape and ds.maxshape[0] is None:
                ds.resize(10 ** 9, axis=0)
    variant("runs/huge_extent.h5", "every series resized to 10^9 frames (unwritten)", huge_extent,
            expect=(0, 2))

    def huge_static(f):
        # /nodes/mass claims 10^9 nodes, never written (8 GB of fill value if read).
        del f["nodes/mass"]
        f.create_dataset("nodes/mass", shape=(10 ** 9,), dtype="f8")
    variant("runs/huge_static.h5", "nodes/mass of 10^9 unwritten rows", huge_static,
            names=["/nodes/mass"])

    # ---- sweep and study files that are generated ----
    scenes_dir = os.path.join(HERE, "scenes")
    add("sweep", write("sweeps/empty.toml", b""), [2], "empty sweep file")
    os.mkfifo(os.path.join(out, "sweeps/fifo.toml"), 0o600)
    add("sweep", os.path.join(out, "sweeps/fifo.toml"), [2], "a FIFO nobody writes (a read blocks)")
    add("sweep", "/dev/zero", [2], "/dev/zero (a read never ends)")
    add("sweep", write("sweeps/garbage.toml", rng.integers(0, 256, 2048, dtype=np.uint8).tobytes()),
        [2], "random bytes as a sweep file")
    vals = ", ".join(str(0.01 + 1e-6 * i) for i in range(1000))
    add("sweep", write("sweeps/huge_grid.toml",
                       (f'base = "{os.path.join(scenes_dir, "ok_spheres.toml")}"\n[grid]\n'
                        f'"simulation.t_end" = [{vals}]\n"simulation.output_interval" = [{vals}]\n'
                        f'"simulation.dt_safety" = [{vals}]\n').encode()),
        [2], "a grid of 10^9 points (1000 x 1000 x 1000)", ["grid", "1000 x 1000 x 1000"])
    add("study", write("studies/empty.toml", b""), [2], "empty study file")
    os.mkfifo(os.path.join(out, "studies/fifo.toml"), 0o600)
    add("study", os.path.join(out, "studies/fifo.toml"), [2], "a FIFO nobody writes (a read blocks)")
    add("study", write("studies/garbage.toml", rng.integers(0, 256, 2048, dtype=np.uint8).tobytes()),
        [2], "random bytes as a study file")

    with open(os.path.join(out, "manifest.json"), "w") as f:
        json.dump(manifest, f, indent=1)
    print(f"make_corpus.py: {len(manifest)} inputs in {out}")


if __name__ == "__main__":
    main()
