"""The bad-input suite: one row per case, table-driven.

Every module `tests/cli/bad_input/cases_*.py` holds a list `CASES` of `Case` rows. A row names
the files it needs (built fresh in the case's own scratch folder), the command line (`{d}` is the
case folder, `{src}` the repository root), the exit code and a fragment of the message expected,
and the runner checks for every row:
  - the exit code is the one expected;
  - the fragment occurs in stderr (or stdout when `stream="stdout"`);
  - no file of the case folder changed, appeared or disappeared, except those the row lists in
    `may_create` (a bad input never damages an input or leaves a half result or a temporary);
  - the process did not end on a signal (a crash) and did not print "internal error".
Run: python3 test_bad_input.py KINCAL SOURCE [NAME-SUBSTRING]."""
import glob
import hashlib
import importlib.util
import os
import stat
import subprocess
import sys
import time

sys.dont_write_bytecode = True

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import clitest  # noqa: E402  (sets the working folder to SOURCE)
from bad_input.fixtures import Case  # noqa: E402,F401

SELECT = sys.argv[3] if len(sys.argv) > 3 else ""


def snapshot(folder):
    """What the case folder holds: path -> (kind, digest) without following links or opening
    anything that is not a regular file (FIFOs, devices)."""
    state = {}
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            path = os.path.join(root, name)
            rel = os.path.relpath(path, folder)
            st = os.lstat(path)
            if stat.S_ISREG(st.st_mode):
                h = hashlib.sha256()
                with open(path, "rb") as f:
                    for block in iter(lambda: f.read(1 << 20), b""):
                        h.update(block)
                state[rel] = ("file", h.hexdigest())
            elif stat.S_ISDIR(st.st_mode):
                state[rel] = ("dir", "")
            elif stat.S_ISLNK(st.st_mode):
                state[rel] = ("link", os.readlink(path))
            elif stat.S_ISFIFO(st.st_mode):
                state[rel] = ("fifo", "")
            else:
                state[rel] = ("other", str(st.st_mode))
    return state


def load_cases():
    cases = []
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "bad_input")
    for path in sorted(glob.glob(os.path.join(here, "cases_*.py"))):
        spec = importlib.util.spec_from_file_location(os.path.basename(path)[:-3], path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        for case in module.CASES:
            case.module = os.path.basename(path)
            cases.append(case)
    return cases


def run_case(case):
    folder = clitest.scratch("kincal-bad-")
    case.build(folder)
    before = snapshot(folder)
    args = [a.format(d=folder, src=clitest.SOURCE) for a in case.args]
    env = dict(os.environ)
    env.update({k: v.format(d=folder, src=clitest.SOURCE) for k, v in (case.env or {}).items()})
    started = time.monotonic()
    try:
        p = subprocess.run([clitest.KINCAL, *args], capture_output=True, text=True, env=env,
                           cwd=case.cwd.format(d=folder, src=clitest.SOURCE) if case.cwd else None,
                           timeout=case.timeout, input=case.stdin, errors="replace")
    except subprocess.TimeoutExpired:
        clitest.check(False, f"{case.name}: no answer within {case.timeout} s (a hang)")
        return
    seconds = time.monotonic() - started
    where = f"{case.name} [{case.module}]"
    out = p.stderr if case.stream == "stderr" else p.stdout
    clitest.check(p.returncode >= 0, f"{where}: ended on signal {-p.returncode}\n{p.stderr}")
    clitest.check(p.returncode == case.exit,
                  f"{where}: exit {p.returncode}, expected {case.exit}\nstderr: {p.stderr[-2000:]}")
    for fragment in case.fragments():
        clitest.check(fragment in out,
                      f"{where}: {fragment!r} not in {case.stream}:\n{out[-2000:]}")
    clitest.check("internal error" not in p.stderr, f"{where}: internal error\n{p.stderr}")
    after = snapshot(folder)
    allowed = set(case.may_create)
    for rel in sorted(set(before) | set(after)):
        if rel in allowed or any(rel.startswith(a.rstrip("/") + "/") for a in allowed):
            continue
        clitest.check(before.get(rel) == after.get(rel),
                      f"{where}: {rel} changed: {before.get(rel)} -> {after.get(rel)}")
    if case.after:
        problem = case.after(folder, p)
        clitest.check(problem is None, f"{where}: {problem}")
    print(f"ok   {case.name}  (exit {p.returncode}, {seconds:.2f} s)")


def main():
    cases = load_cases()
    names = [c.name for c in cases]
    duplicated = sorted({n for n in names if names.count(n) > 1})
    clitest.check(not duplicated, f"case names used twice: {duplicated}")
    chosen = [c for c in cases if SELECT in c.name]
    for case in chosen:
        run_case(case)
    print(f"{len(chosen)} cases")
    clitest.finish()


main()
