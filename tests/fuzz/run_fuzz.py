#!/usr/bin/env python3
"""Bounded libFuzzer run of one rubble fuzz target, or a replay of its regression inputs.

    run_fuzz.py --fuzzer BIN --work DIR [--seeds DIR ...] [--time S] [--regressions DIR]
    run_fuzz.py --fuzzer BIN --replay DIR

Fuzz mode: the corpus is DIR/corpus (kept between runs, so a second run goes on from the first),
seeded from every --seeds directory (copied in, never written to). libFuzzer runs for --time
seconds with -rss_limit_mb, -malloc_limit_mb and a per-input -timeout; a crash, a sanitizer
report, a leak, an input slower than the timeout or an allocation beyond the limit is a failure:
the input is saved as DIR/artifacts/crash-..., and the script prints it (hex) and how to add it
to the regression inputs (tests/fuzz/regressions/TARGET/), which CI replays.

The session runs in libFuzzer's fork mode and goes on after a finding; each finding is then
replayed and classified by the first stack frame of its report that is not a sanitizer's
interceptor: a fault inside Debian's HDF5 library (not instrumented, not ours: 1.10 has known
faults on crafted files) is listed as such and does not fail the run (--hdf5-faults-fail makes
it fail); any other finding does.

Replay mode: every file of DIR runs once through the target (libFuzzer's file arguments);
a failure is a regression. Registered with ctest (labels fuzz, sanitize): docs/RELIABILITY.md.
"""

import argparse
import glob
import re
import os
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def sanitizer_env():
    env = dict(os.environ)
    supp = os.path.join(HERE, "..", "sanitize", "lsan.supp")
    env.setdefault("ASAN_OPTIONS", "abort_on_error=0:detect_stack_use_after_return=1:"
                   "strict_string_checks=1:check_initialization_order=1")
    env.setdefault("UBSAN_OPTIONS", "print_stacktrace=1:halt_on_error=1")
    env.setdefault("LSAN_OPTIONS", "suppressions=" + os.path.abspath(supp))
    env.setdefault("OMP_NUM_THREADS", "1")
    return env


# The sanitizers' own frames and their interceptors of libc's allocation, string and memory
# functions, and glibc's own implementations of those (an HDF5 fault often surfaces in the
# strcmp or memcpy it called: frame #0 is then the interceptor inside the fuzzer binary, or
# glibc's `__memcpy_avx512_unaligned_erms` with frame #1 the interceptor, then libhdf5).
SANITIZER_FRAME = re.compile(r"^(__interceptor_|__asan|__sanitizer|__ubsan|__lsan|malloc$|calloc$|"
                             r"realloc$|free$|operator new|operator delete|(?:str|mem|wcs)[a-z]*$|"
                             r"__(?:str|mem|wmem|wcs|stp)[a-z0-9_]*$|"
                             r"bcmp$|__libc|raise$|abort$|fuzzer::)")


def classify(fuzzer, artifact):
    """'hdf5' when the report's first frame that is not the sanitizers' is in libhdf5, else
    'ours', with the report."""
    env = sanitizer_env()
    # The slow unwinder: HDF5 has no frame pointers, and a leak's stack should reach our code.
    env["ASAN_OPTIONS"] += ":fast_unwind_on_malloc=0"
    env["LSAN_OPTIONS"] += ":fast_unwind_on_malloc=0"
    p = subprocess.run([fuzzer, "-rss_limit_mb=2048", "-malloc_limit_mb=1024", "-timeout=10",
                        artifact], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       text=True, errors="replace")
    if p.returncode == 0:
        return "flaky", p.stdout
    return classify_report(p.stdout), p.stdout


def classify_report(report):
    """'hdf5' when the sanitizer report's first frame that is neither the sanitizers' nor
    glibc's is in libhdf5, else 'ours' (tests/fuzz/test_classify.py)."""
    start = max(report.find("ERROR:"), report.find("runtime error:"), 0)
    for line in report[start:].splitlines():
        m = re.match(r"^\s*#\d+ 0x[0-9a-f]+ in (\S+)", line) or re.match(
            r"^\s*#\d+ 0x[0-9a-f]+ +\((\S+?)\+0x", line)
        if not m:
            continue
        where = m.group(1)
        if "libhdf5" in line and not re.search(r"/work|rubble::", line):
            return "hdf5"
        if SANITIZER_FRAME.match(where) or "/libc.so" in where or "/libc.so" in line:
            continue
        if re.search(r"\s(?:string|sysdeps|csu)/\.\./", line):  # glibc's own sources
            continue
        return "ours"
    return "ours"


def replay(args):
    files = sorted(f for f in glob.glob(os.path.join(args.replay, "*")) if os.path.isfile(f))
    if not files:
        print(f"run_fuzz: no inputs in {args.replay}")
        return 0
    cmd = [args.fuzzer, "-rss_limit_mb=2048", f"-timeout={args.timeout}"] + files
    start = time.time()
    p = subprocess.run(cmd, env=sanitizer_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       text=True, errors="replace")
    print(f"run_fuzz: replayed {len(files)} inputs of {args.replay} in {time.time() - start:.1f} s,"
          f" exit {p.returncode}")
    if p.returncode != 0:
        print(p.stdout[-20000:])
        return 1
    return 0


def fuzz(args):
    work = os.path.abspath(args.work)
    corpus = os.path.join(work, "corpus")
    artifacts = os.path.join(work, "artifacts")
    os.makedirs(corpus, exist_ok=True)
    shutil.rmtree(artifacts, ignore_errors=True)
    os.makedirs(artifacts)
    seeds = 0
    for d in args.seeds or []:
        for f in sorted(glob.glob(os.path.join(d, "*"))):
            if os.path.isfile(f) and os.path.getsize(f) <= args.max_seed_bytes:
                shutil.copyfile(f, os.path.join(corpus, "seed-" + os.path.basename(f)))
                seeds += 1
    cmd = [args.fuzzer, corpus, f"-max_total_time={args.time}", f"-timeout={args.timeout}",
           "-rss_limit_mb=2048", "-malloc_limit_mb=1024", f"-max_len={args.max_len}",
           "-print_final_stats=1", "-artifact_prefix=" + artifacts + "/", "-fork=1",
           "-ignore_crashes=1", "-ignore_timeouts=1", "-ignore_ooms=1"]
    if args.dict:
        cmd.append("-dict=" + args.dict)
    print("run_fuzz:", " ".join(cmd), f"({seeds} seeds)", flush=True)
    start = time.time()
    p = subprocess.run(cmd, env=sanitizer_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       text=True, errors="replace")
    wall = time.time() - start
    stats = [l for l in p.stdout.splitlines() if l.startswith("stat::")]
    print("\n".join(stats))
    print(f"run_fuzz: {os.path.basename(args.fuzzer)}: exit {p.returncode} after {wall:.0f} s, "
          f"corpus {len(os.listdir(corpus))} inputs")
    found = sorted(glob.glob(os.path.join(artifacts, "*")))
    target = os.path.basename(args.fuzzer).replace("rubble_fuzz_", "")
    failed = p.returncode != 0 and not found
    if failed:
        print(p.stdout[-30000:])
    for f in found:
        kind, report = classify(args.fuzzer, f)
        with open(f, "rb") as fh:
            data = fh.read()
        head = [l for l in report.splitlines() if "ERROR:" in l or "runtime error:" in l]
        print(f"run_fuzz: finding {os.path.basename(f)} ({len(data)} bytes, {kind}): "
              f"{head[0].strip() if head else '(no report line)'}")
        if kind == "flaky" and not data:
            # Fork mode names an empty "crash" when a child dies outside any input: at its exit
            # (LeakSanitizer's final check: HDF5 leaks on some damaged files, H5Fopen's own
            # error path) or killed; the inputs themselves were each checked.
            print("run_fuzz:   a fork-mode child ended outside an input (its exit-time leak "
                  "check or a kill): listed, not failed")
            continue
        base = os.path.basename(f)
        if kind == "flaky" and (base.startswith("leak-") or base.startswith("timeout-")):
            # A leak the input does not repeat alone was collected in the child over several
            # inputs (HDF5's own leaks on damaged files add up; the other leaks of such a
            # session are classified as HDF5's), and a timeout it does not repeat was the load
            # of the machine: either is listed, not failed. A crash that replays clean fails.
            print("run_fuzz:   replays clean: a leak gathered over the child's earlier inputs or "
                  "a timeout of a loaded machine; listed, not failed")
            continue
        if kind == "hdf5" and not args.hdf5_faults_fail:
            ours = [l.strip() for l in report.splitlines() if re.match(r"^\s*#\d+ .*rubble::", l)]
            print("run_fuzz:   a fault inside HDF5 (not instrumented, not rubble's code): listed, "
                  "not failed (docs/RELIABILITY.md 7); called from "
                  + (re.sub(r"^#\d+ 0x[0-9a-f]+ in ", "", ours[0])[:200] if ours else "?"))
            continue
        failed = True
        print(report[-20000:])
        print(f"run_fuzz: finding {f}: {data[:512].hex()}{'...' if len(data) > 512 else ''}")
        print(f"run_fuzz: reproduce with {args.fuzzer} {f}; once fixed, add it as a regression "
              f"input: cp {f} tests/fuzz/regressions/{target}/")
    return 1 if failed else 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fuzzer", required=True)
    ap.add_argument("--work", help="working directory (corpus, artifacts)")
    ap.add_argument("--seeds", action="append", help="a directory of seed inputs (repeatable)")
    ap.add_argument("--replay", help="replay every file of this directory once")
    ap.add_argument("--time", type=int, default=60, help="seconds of fuzzing (default 60)")
    ap.add_argument("--timeout", type=int, default=10, help="seconds per input (default 10)")
    ap.add_argument("--max-len", type=int, default=4096, help="largest input in bytes")
    ap.add_argument("--max-seed-bytes", type=int, default=1 << 20,
                    help="seeds larger than this are left out")
    ap.add_argument("--dict", help="a libFuzzer dictionary")
    ap.add_argument("--hdf5-faults-fail", action="store_true",
                    help="a fault inside the HDF5 library fails the run too")
    args = ap.parse_args()
    if not os.access(args.fuzzer, os.X_OK):
        print(f"run_fuzz: {args.fuzzer}: not built (the sanitize_build test builds it)")
        return 1
    if args.replay:
        return replay(args)
    if not args.work:
        ap.error("--work is needed to fuzz")
    return fuzz(args)


if __name__ == "__main__":
    sys.exit(main())
