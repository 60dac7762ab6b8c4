"""What the XDMF sidecar tests share: their failure list, a command runner and the two runs
whose sidecars they read (test_xdmf_sidecar.py with the Xdmf 3 library, test_meshio.py with
meshio)."""
import os
import subprocess
import sys

failures = []


def fail(message):
    failures.append(message)
    print("FAIL: " + message)


def run(cmd):
    print("+ " + " ".join(cmd), flush=True)
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        sys.stdout.write(done.stdout[-4000:] + done.stderr[-4000:])
        raise SystemExit(f"FAIL: exit code {done.returncode} from {cmd[0]}")
    return done.stdout


def make_runs(rubble, source, tmp):
    """Runs examples/cantilever.toml and a small frame column removal (2 x 1 x 1 cells, short
    t_end, elements fail) into `tmp`; returns {label: run file}."""
    cantilever = os.path.join(tmp, "c.h5")
    run([rubble, "run", os.path.join(source, "examples/cantilever.toml"), "-o", cantilever, "-q"])
    frame = os.path.join(tmp, "f.h5")
    run([rubble, "run", os.path.join(source, "examples/frame-column-removal.toml"),
         "-o", frame, "-q", "--threads", "1", "--t-end", "0.3",
         "--set", "frame.cells=[2,1,1]", "--set", "protocol.remove=[[1,0,1]]",
         "--set", "protocol.relax_t_max=0.05", "--set", "simulation.output_interval=0.02"])
    return {"cantilever": cantilever, "frame": frame}
