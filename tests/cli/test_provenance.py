"""The provenance of every kind of result file, read back with h5py and h5dump: a run, a batch
summary (and its shard summary), a solver comparison and a study each carry created_utc,
schema_version, the command line, the host, the git commit and dirty flag, the library versions,
each plugin file's SHA-256 and the resolved config (JSON, defaults the user did not write filled
in). Then the clean-up the output-safety code promises: `kincal study` removes its private
temporary session folders on SIGINT/SIGTERM (exit 130/143), and the quality columns' rewrite of
summary.csv leaves a file named like a fixed temporary (summary.csv.tmp) alone. And every
command's --help gives an example and its exit codes.
Run: python3 test_provenance.py KINCAL SOURCE."""
import glob
import hashlib
import json
import os
import re
import signal
import socket
import subprocess
import time

import h5py

from clitest import KINCAL, check, finish, run, scratch, text

TMP = scratch("kincal_provenance_")


def strings(ds):
    return [text(x) for x in ds[()]]


def load(path):
    with open(path) as f:
        return json.load(f)


def check_provenance(label, path, command_tail, kinds, user_config):
    """The root attributes and /provenance of `path`; returns the resolved config."""
    resolved = None
    with h5py.File(path, "r") as f:
        check(re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", text(f.attrs.get("created_utc", ""))) is not None,
              f"{label}: created_utc {f.attrs.get('created_utc')}")
        check(int(f.attrs.get("schema_version", -1)) == 1, f"{label}: schema_version {f.attrs.get('schema_version')}")
        check(text(f.attrs.get("kincal_version", "")) != "", f"{label}: kincal_version")
        if "provenance" not in f:
            check(False, f"{label}: no /provenance")
            return None
        p = f["provenance"]
        line = text(p.attrs.get("command_line", ""))
        check(line.endswith(command_tail), f"{label}: command line {line!r}, expected it to end {command_tail!r}")
        check(text(p.attrs.get("host", "")) == socket.gethostname(), f"{label}: host {p.attrs.get('host')}")
        check(re.fullmatch(r"[0-9a-f]{40}|unknown", text(p.attrs.get("git_commit", ""))) is not None,
              f"{label}: git_commit {p.attrs.get('git_commit')}")
        check(int(p.attrs.get("git_dirty", 9)) in (-1, 0, 1), f"{label}: git_dirty")
        libs = text(p.attrs.get("library_versions", ""))
        for lib in ("Ceres 2.", "Eigen 3.", "HDF5 1.", "NLopt 2.", "Boost 1."):
            check(lib in libs, f"{label}: library versions {libs!r} lack {lib}")
        check(sorted(strings(p["plugin_kinds"])) == sorted(kinds), f"{label}: plugin kinds {strings(p['plugin_kinds'])}")
        files, digests = strings(p["plugin_files"]), strings(p["plugin_sha256"])
        check(len(files) == len(kinds) == len(digests), f"{label}: {len(files)} plugin files, {len(digests)} digests")
        for file, digest in zip(files, digests):
            with open(file, "rb") as g:
                check(hashlib.sha256(g.read()).hexdigest() == digest, f"{label}: the SHA-256 of {file}")
        if "plugin_files_relative" in p:
            for file, rel in zip(files, strings(p["plugin_files_relative"])):
                check(os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(path)), rel)) == file,
                      f"{label}: {rel} relative to {path} is not {file}")
        check(text(p.attrs.get("result_file", "")) == os.path.abspath(path), f"{label}: result_file {p.attrs.get('result_file')}")
        check("config_resolved_problems" not in p.attrs, f"{label}: {p.attrs.get('config_resolved_problems')}")
        try:
            resolved = json.loads(text(p.attrs["config_resolved"]))
        except (KeyError, ValueError) as e:
            check(False, f"{label}: config_resolved: {e!r}")
            return None
    # Defaults the user did not write are there.
    check("max_passes" not in user_config["identify"] and isinstance(resolved["identify"]["max_passes"], int),
          f"{label}: identify.max_passes {resolved.get('identify', {}).get('max_passes')}")
    check("loss" not in user_config["calibrate"] and resolved["calibrate"]["loss"] == "none",
          f"{label}: calibrate.loss {resolved.get('calibrate', {}).get('loss')}")
    check("min_touches" not in user_config["calibrate"] and isinstance(resolved["calibrate"]["min_touches"], int),
          f"{label}: calibrate.min_touches {resolved.get('calibrate', {}).get('min_touches')}")
    check(resolved["model"]["plugin"] == user_config["model"]["plugin"], f"{label}: model {resolved['model']}")
    # h5dump reads the file and lists the attribute.
    p = subprocess.run(["h5dump", "-A", path], capture_output=True, text=True)
    check(p.returncode == 0 and 'ATTRIBUTE "config_resolved"' in p.stdout,
          f"{label}: h5dump -A: exit {p.returncode} {p.stderr[-300:]}")
    print(f"ok   {label}: provenance, config_resolved ({len(json.dumps(resolved))} bytes), h5dump -A")
    return resolved


BATCH = load("configs/batch.json")

# --- a run -------------------------------------------------------------------------------------
out = os.path.join(TMP, "run.h5")
rc, so, se = run("run", "configs/batch.json", "--set", "/sensor/session=data/samples/s02/session.json", "-o", out, "-q")
check(rc == 0, f"run: exit {rc} {se}")
check_provenance("run", out, "-o " + out + " -q", ["model", "sensor", "solver"], BATCH)

# --- a batch summary -------------------------------------------------------------------------
bdir = os.path.join(TMP, "batch")
os.makedirs(bdir)
# Someone's file named as the quality rewrite's temporary used to be (summary.csv.tmp): left alone.
mine = os.path.join(bdir, "summary.csv.tmp")
with open(mine, "w") as f:
    f.write("not kincal's\n")
rc, so, se = run("batch", "data/samples", "--config", "configs/batch.json", "-o", bdir)
check(rc == 0, f"batch: exit {rc} {so} {se}")
resolved = check_provenance("batch summary", os.path.join(bdir, "summary.h5"), "-o " + bdir,
                            ["model", "sensor", "solver"], BATCH)
if resolved:
    check("session" not in resolved["sensor"], f"batch summary: the session is per row, not {resolved['sensor']}")
with h5py.File(os.path.join(bdir, "summary.h5"), "r") as f:
    p = f["provenance"]
    config_abs = os.path.join(os.getcwd(), "configs/batch.json")
    check(text(p.attrs["config_file"]) == config_abs and
          text(p.attrs["config_file_relative"]) == os.path.relpath(config_abs, bdir),
          f"batch summary: config_file {p.attrs.get('config_file')} {p.attrs.get('config_file_relative')}")
    check(strings(f["summary/sessions"]) == ["s01", "s02", "s03"] and len(strings(f["summary/quality"])) == 3,
          f"batch summary: quality {strings(f['summary/quality'])}")
with open(mine) as f:
    check(f.read() == "not kincal's\n", "batch: summary.csv.tmp (not kincal's) was overwritten or moved")
with open(os.path.join(bdir, "summary.csv")) as f:
    header = f.readline().strip().split(",")
check(header[-6:] == ["quality", "quality_reasons", "saturated_samples", "at_bound", "chi2_dof_identify",
                      "chi2_dof_calibrate"], f"batch: summary.csv header {header}")
left = sorted(os.path.basename(x) for x in glob.glob(os.path.join(bdir, "**", "*.tmp*"), recursive=True))
check(left == ["summary.csv.tmp"], f"batch: temporaries left {left}")

# A shard's summary carries the same.
sdir = os.path.join(TMP, "shard")
rc, so, se = run("batch", "data/samples", "--config", "configs/batch.json", "-o", sdir, "--shard", "0/1")
check(rc == 0, f"batch --shard 0/1: exit {rc} {se}")
check_provenance("shard summary", os.path.join(sdir, "shards", "0-of-1.h5"), "--shard 0/1",
                 ["model", "sensor", "solver"], BATCH)

# --- a comparison --------------------------------------------------------------------------------
COMPARE = load("configs/compare.json")
cmp_out = os.path.join(TMP, "compare.h5")
rc, so, se = run("compare", "configs/compare.json", "--solvers", "ceres_lm,linear_qr", "-o", cmp_out)
check(rc == 0, f"compare: exit {rc} {se}")
resolved = check_provenance("compare", cmp_out, "-o " + cmp_out, ["model", "sensor", "solver", "solver"], COMPARE)
with h5py.File(cmp_out, "r") as f:
    p = f["provenance"]
    check(strings(p["plugins"])[2].startswith("ceres_lm ") and strings(p["plugins"])[3].startswith("linear_qr "),
          f"compare: plugins {strings(p['plugins'])}")
    per_solver = [json.loads(x) for x in strings(p["configs_resolved"])]
    check([c["solver"]["plugin"] for c in per_solver] == ["ceres_lm", "linear_qr"] and
          all(c["identify"]["method"] == "direct" and "min_touches" in c["calibrate"] for c in per_solver),
          f"compare: configs_resolved {[c.get('solver') for c in per_solver]}")
    names = strings(f["compare/calibrate/names"])
    units = strings(f["compare/calibrate/units"])
    check(len(units) == len(names) and units[names.index("club")] == "mm" and units == strings(f["compare/units"]),
          f"compare: per-element units {list(zip(names, units))}")
    for run_name in f["runs"]:
        check("config_resolved" in f["runs"][run_name]["provenance"].attrs, f"compare: /runs/{run_name} lacks config_resolved")

# --- a study -------------------------------------------------------------------------------------
SMOKE = load("configs/study_smoke.json")
study_tmp = os.path.join(TMP, "study_tmpdir")
os.makedirs(study_tmp)
env = dict(os.environ, TMPDIR=study_tmp)
st_out = os.path.join(TMP, "study.h5")
rc, so, se = run("study", "configs/study_smoke.json", "-o", st_out, env=env)
check(rc == 0, f"study: exit {rc} {se}")
study_run = SMOKE["run"] if "file" not in SMOKE["run"] else load(SMOKE["run"]["file"])
check_provenance("study", st_out, "-o " + st_out, ["model", "sensor", "solver"], study_run)
check(os.listdir(study_tmp) == [], f"study: left in TMPDIR {os.listdir(study_tmp)}")

# --- a signal during a study: its temporary session folders go too --------------------------------

def study_signal(sig, expected):
    tmpdir = scratch("kincal_study_signal_")
    folder = os.path.join(TMP, f"signal_{sig.name}")
    os.makedirs(folder)
    target = os.path.join(folder, "study.h5")
    proc = subprocess.Popen([KINCAL, "study", "configs/study_smoke.json", "-o", target, "-j", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, TMPDIR=tmpdir))
    seen = []
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        seen = [x for x in os.listdir(tmpdir) if x.startswith("kincal_study_") and os.listdir(os.path.join(tmpdir, x))]
        if seen:
            break
        time.sleep(0.005)
    check(seen, f"study {sig.name}: no temporary session folder appeared (exit {proc.poll()})")
    proc.send_signal(sig)
    rc = proc.wait(300)
    _, err = proc.communicate()
    check(rc == expected, f"study {sig.name}: exit {rc}, expected {expected}; {err[-300:]}")
    check(os.listdir(tmpdir) == [], f"study {sig.name}: left in TMPDIR {os.listdir(tmpdir)} (the folder had been {seen})")
    check(os.listdir(folder) == [], f"study {sig.name}: the output folder holds {os.listdir(folder)}")
    print(f"ok   study: {sig.name} while {seen} held a session: exit {rc}, TMPDIR empty")


study_signal(signal.SIGINT, 130)
study_signal(signal.SIGTERM, 143)

# --- every command's --help says what it does, an example and its exit codes (as the README says)
rc, so, se = run("--help")
commands = re.findall(r"^  ([a-z][a-z-]+) ", so, re.M)
check(len(commands) >= 18 and "merge" in commands and "report" in commands, f"kincal --help commands {commands}")
for c in commands:
    rc, so, se = run(c, "--help")
    check(rc == 0 and so.startswith(f"usage: kincal {c}") and "\nexample:\n  kincal " + c in so and "\nexit codes:\n  0 " in so,
          f"kincal {c} --help: exit {rc}, lacks usage, example or exit codes:\n{so[:400]}")

finish()
