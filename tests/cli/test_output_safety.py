#!/usr/bin/env python3
"""Output files under concurrency, signals and failures, driven from outside:
  - two `kincal run` writing one -o at once: exactly one complete file, the other a clear error
    (with --force and without), and no temporary left;
  - SIGINT / SIGTERM while a result is being written (held at the commit by a lock on the output
    folder, which every kincal writer takes to move its result into place): exit 130 / 143, the
    temporary removed, nothing written; in `run` and in `batch` (no summary either);
  - a file size limit during the write: exit 2, the cause first ("file too large"), the temporary
    removed, no crash at exit;
  - a result file another process holds open for writing: `inspect` says that another process
    holds the file lock, first;
  - a folder the user may not write in: "permission denied" first, before any work.
Run: python3 test_output_safety.py KINCAL SOURCE."""
import fcntl
import glob
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time

import h5py

sys.dont_write_bytecode = True
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import clitest  # noqa: E402  (sets the working folder to SOURCE)
from clitest import check  # noqa: E402

KINCAL = clitest.KINCAL
TIMEOUT = 300


def demo_config(folder, session="data/samples/s02/session.json"):
    with open("configs/demo.json") as f:
        doc = json.load(f)
    doc["sensor"]["session"] = os.path.join(clitest.SOURCE, session)
    path = os.path.join(folder, "cfg.json")
    with open(path, "w") as f:
        json.dump(doc, f)
    return path


def temporaries(folder):
    return sorted(glob.glob(os.path.join(folder, "**", "*.tmp"), recursive=True))


def complete_result(path):
    """None when `path` is a whole kincal result (h5py opens it; identify, calibrate and
    trajectory are there), else the problem."""
    try:
        with h5py.File(path, "r") as f:
            missing = [g for g in ("identify", "calibrate", "trajectory", "input", "model") if g not in f]
            if missing:
                return f"{path}: lacks {missing}"
            if f["calibrate/values"].shape[0] < 5:
                return f"{path}: calibrate/values has {f['calibrate/values'].shape}"
    except OSError as e:
        return f"{path}: {e}"
    return None


def start(*args, **kw):
    return subprocess.Popen([KINCAL, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


# --- two writers, one output ---------------------------------------------------------------------

def concurrent_runs(force):
    folder = clitest.scratch("kincal-race-")
    cfg = demo_config(folder)
    out = os.path.join(folder, "out.h5")
    extra = ["--force"] if force else []
    procs = [start("run", cfg, "-o", out, "-q", *extra) for _ in range(2)]
    results = [(p.wait(TIMEOUT), p.stderr.read()) for p in procs]
    codes = sorted(rc for rc, _ in results)
    label = "with --force" if force else "without --force"
    check(codes == [0, 2], f"two writers {label}: exit codes {codes}, expected one 0 and one 2: {results}")
    for rc, err in results:
        if rc == 2:
            check("out.h5: another process wrote it while this one ran; left as it is, this result was not written"
                  in err, f"two writers {label}: the loser's message: {err!r}")
    problem = complete_result(out)
    check(problem is None, f"two writers {label}: {problem}")
    check(temporaries(folder) == [], f"two writers {label}: temporaries left: {temporaries(folder)}")
    check(sorted(os.listdir(folder)) == ["cfg.json", "out.h5"], f"two writers {label}: {os.listdir(folder)}")
    print(f"ok   two writers {label}: exit {codes}, one complete file")


for force in (True, False):
    for trial in range(2):
        concurrent_runs(force)


# --- signals during the write ----------------------------------------------------------------------

def wait_for_temporary(proc, folder):
    deadline = time.monotonic() + TIMEOUT
    while time.monotonic() < deadline:
        if temporaries(folder):
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.02)
    return False


def signal_during_write(command, sig, expected):
    folder = clitest.scratch("kincal-signal-")
    cfg = demo_config(folder)
    out_dir = os.path.join(folder, "out")
    os.makedirs(out_dir)
    lock = os.open(out_dir, os.O_RDONLY)
    fcntl.flock(lock, fcntl.LOCK_EX)  # the writer's commit waits for it, its temporary complete
    try:
        if command == "run":
            proc = start("run", cfg, "-o", os.path.join(out_dir, "out.h5"), "-q")
        else:
            dataset = os.path.join(folder, "ds")
            for name in ("s01", "s02"):
                shutil.copytree(f"data/samples/s02", os.path.join(dataset, name))
            proc = start("batch", dataset, "-o", out_dir, "--config", cfg)
        seen = wait_for_temporary(proc, out_dir)
        check(seen, f"{command} {sig.name}: no temporary appeared (exit {proc.poll()})")
        held = temporaries(out_dir)
        proc.send_signal(sig)
        rc = proc.wait(TIMEOUT)
    finally:
        os.close(lock)
    check(rc == expected, f"{command} {sig.name}: exit {rc}, expected {expected}; {proc.stderr.read()[-500:]}")
    check(temporaries(folder) == [], f"{command} {sig.name}: temporaries left: {temporaries(folder)}")
    check(os.listdir(out_dir) == [], f"{command} {sig.name}: the output folder holds {os.listdir(out_dir)}")
    print(f"ok   {command}: {sig.name} while {[os.path.basename(t) for t in held]} was being written: "
          f"exit {rc}, nothing left")


signal_during_write("run", signal.SIGINT, 130)
signal_during_write("run", signal.SIGTERM, 143)
signal_during_write("batch", signal.SIGINT, 130)
signal_during_write("batch", signal.SIGTERM, 143)

# A signal while the run computes (no temporary yet): the same exit code, nothing written.
folder = clitest.scratch("kincal-signal-")
cfg = demo_config(folder)
proc = start("run", cfg, "-o", os.path.join(folder, "out.h5"), "-q")
time.sleep(0.3)
proc.send_signal(signal.SIGTERM)
rc = proc.wait(TIMEOUT)
check(rc == 143, f"run SIGTERM while computing: exit {rc}")
check(sorted(os.listdir(folder)) == ["cfg.json"], f"run SIGTERM while computing: {os.listdir(folder)}")
print(f"ok   run: SIGTERM while computing: exit {rc}")


# --- a file size limit during the write ----------------------------------------------------------

folder = clitest.scratch("kincal-fsize-")
cfg = demo_config(folder)
out = os.path.join(folder, "out.h5")


def limit_file_size():
    resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))


# restore_signals (the default) gives kincal SIGXFSZ at its default action; kincal ignores it
# itself, so the write fails with EFBIG and is reported.
p = subprocess.run([KINCAL, "run", cfg, "-o", out, "-q"], capture_output=True, text=True,
                   preexec_fn=limit_file_size, timeout=TIMEOUT)
check(p.returncode == 2, f"file size limit: exit {p.returncode}, expected 2: {p.stderr!r}")
check(p.stderr.startswith(f"kincal run: {out}: file too large: cannot write the temporary "),
      f"file size limit: the cause first: {p.stderr!r}")
check("nothing was written to" in p.stderr, f"file size limit: {p.stderr!r}")
check(sorted(os.listdir(folder)) == ["cfg.json"], f"file size limit: left {os.listdir(folder)}")
print(f"ok   file size limit: exit {p.returncode}: {p.stderr.strip()[:110]}")


# --- another process holds the HDF5 file lock ------------------------------------------------------

folder = clitest.scratch("kincal-lock-")
held = os.path.join(folder, "held.h5")
with h5py.File(held, "w") as f:
    f["x"] = [1.0, 2.0]
with h5py.File(held, "a") as f:  # h5py (HDF5) locks the file while it is open for writing
    p = subprocess.run([KINCAL, "inspect", held], capture_output=True, text=True, timeout=TIMEOUT)
check(p.returncode == 2, f"locked file: exit {p.returncode}: {p.stderr!r}")
check(p.stderr.startswith(f"kincal inspect: {held}: another process holds the file lock"),
      f"locked file: the cause first: {p.stderr!r}")
print(f"ok   locked file: {p.stderr.strip()[:100]}")


# --- a folder this user may not write in: refused before the work, the cause first -----------------

folder = clitest.scratch("kincal-perm-")
os.chmod(folder, 0o755)
cfg = demo_config(folder)
readonly = os.path.join(folder, "ro")
os.makedirs(readonly)
os.chmod(readonly, 0o555)
as_user = []
if os.geteuid() == 0:  # root writes anywhere: run as nobody
    as_user = [shutil.which("setpriv"), "--reuid=65534", "--regid=65534", "--clear-groups"]
if as_user and as_user[0] is None:
    print("skip read-only folder: running as root without setpriv")
else:
    out = os.path.join(readonly, "out.h5")
    p = subprocess.run([*as_user, KINCAL, "run", cfg, "-o", out, "-q"], capture_output=True, text=True,
                       timeout=TIMEOUT)
    check(p.returncode == 2 and p.stderr == f"kincal run: {out}: permission denied: cannot write in the folder "
          f"{readonly}\n", f"read-only folder: exit {p.returncode}: {p.stderr!r}")
    check(os.listdir(readonly) == [], f"read-only folder: {os.listdir(readonly)}")
    print(f"ok   read-only folder: {p.stderr.strip()}")

clitest.finish()
