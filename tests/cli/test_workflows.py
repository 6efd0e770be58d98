#!/usr/bin/env python3
"""The everyday workflows through the command line: compare (a stage a solver cannot do, per-stage
counters, repeats, aligned columns) and check (named elements, @config by JSON pointer, path
patterns, tolerance files with units, metadata apart, the gyro_adc + ceres_lm goldens).
test_workflows.py KINCAL SOURCE_DIR, run from the source folder with Debian's python3."""
import json
import math
import os
import re
import sys

import h5py

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from clitest import check, finish, run, scratch  # noqa: E402

TMP = scratch("kincal_workflows_")


def table_lines(out):
    """The table of a compare: from the column header to the first note (or the end)."""
    lines = out.splitlines()[1:]
    end = next((i for i, l in enumerate(lines) if l.startswith("[a] ") or l.startswith("wrote ")), len(lines))
    return lines[:end]


# --- compare: the README's example; linear_qr cannot do the nonlinear calibration
rc, so, se = run("compare", "configs/demo.json", "--solvers", "ceres_lm,nlopt_simplex,linear_qr")
# nlopt_simplex stops at its evaluation limit in the calibration: a solver that ran and failed.
check(rc == 3, f"demo compare rc {rc}: {se}")
check(so.startswith("compare configs/demo.json: 3 solvers; seconds: one timed run after a warm-up\n"), so[:200])
for fragment in [
    "\nidentify                                                converged           converged           converged\n",
    "\ncalibrate                                               converged       NOT CONVERGED  not applicable [a]\n",
    # angles to 1e-5 rad (the truth too), lengths to 0.01 mm with their 1σ
    "\n  zero_waist_rotation          rad    0.04321   0.04301 ± 0.00348",
    "\n  shoulder_height              mm     1374.14     1380.53 ± 13.31     1380.53 ± 13.31     1380.53 ± 13.31\n",
    "\ntrajectory                                                                                        not run\n",
    "\n[a] linear_qr, calibrate: not applicable: calibrate: linear_qr solves only linear problems; this one is "
    "nonlinear (joint\n    offsets, scale factors, errors-in-variables or a robust loss) (hint: use ceres_lm or "
    "nlopt_simplex)\n",
]:
    check(fragment in so, f"demo compare lacks {fragment!r}:\n{so}")
# identify's own counters: ceres_lm two steps and linear_qr one, not identify + calibrate summed
# (nlopt simplex's count moves with the touch angles' last digits, so any count of it)
check(re.search(r"\n  iterations {52}2 +\d+ {19}1\n", so), f"demo compare identify iterations:\n{so}")
check(all(len(l) <= 120 for l in so.splitlines()), "demo compare: a line wider than 120 columns")

# --- compare: long labels, --repeat, aligned by display width (every cell holds a 2-byte "±")
out = os.path.join(TMP, "cmp.h5")
rc, so, se = run("compare", "configs/compare.json", "--set", "/calibrate/joint_offsets=[1,2]", "--solvers",
                 'ceres_lm,linear_qr,ceres_lm@{"strategy":"dogleg"}', "--repeat", "3", "-o", out)
check(rc == 0, f"repeat compare rc {rc}: {se}")
check(so.startswith("compare configs/compare.json: 3 solvers; seconds: median of 3 timed runs after a warm-up\n"
                    "  [1] ceres_lm\n  [2] linear_qr\n  [3] ceres_lm@{\"strategy\":\"dogleg\"}\n"), so[:400])
check("\n  seconds (median)" in so, f"no median row:\n{so}")
check("\n[a] linear_qr, calibrate: not applicable: calibrate: linear_qr solves only linear problems" in so, so)
rows = [l for l in table_lines(so)[3:] if "±" in l]
header = table_lines(so)[3]
check(len(rows) == 5 + 7 and all(len(r) == len(header) for r in rows),
      f"columns not aligned (header {len(header)}):\n" + "\n".join(f"{len(r)} {r}" for r in rows))
with h5py.File(out, "r") as f:
    status = list(f["/compare/calibrate/status"].asstr()[()])
    check(status[0] == "ran" and status[2] == "ran" and status[1].startswith(
        "not applicable: calibrate: linear_qr solves only linear problems"), f"status {status}")
    check(f["/compare"].attrs["repeat"] == 3, "repeat attribute")
    check(list(f["/compare/identify/iterations"][()])[1] == 1, "linear_qr identify iterations")
    check(list(f["/compare/calibrate/iterations"][()])[1] == -1, "linear_qr calibrate did not run")
    check("01_linear_qr" in f["/runs"] and "identify" in f["/runs/01_linear_qr"]
          and "calibrate" not in f["/runs/01_linear_qr"], "linear_qr's run: identify alone")

# --- compare: a stage no solver can do is the config's problem; usage
rc, so, se = run("compare", "configs/compare.json", "--set", "/calibrate/joint_offsets=[1]", "--solvers", "linear_qr")
check(rc == 2 and se.startswith("kincal compare: calibrate: linear_qr solves only linear problems")
      and se.endswith("(no solver of --solvers could run this stage)\n"), f"no solver: {rc} {se!r}")
rc, so, se = run("compare", "configs/compare.json", "--solvers", "ceres_lm", "--repeat", "0")
check(rc == 2 and se.startswith("kincal compare: --repeat: expected 1..1000, got 0\n"), f"repeat 0: {se!r}")

# --- check: named elements, @config by JSON pointer
a, b = os.path.join(TMP, "a.h5"), os.path.join(TMP, "b.h5")
rc, _, se = run("run", "configs/compare.json", "-o", a)
check(rc == 0, f"run a: {se}")
rc, _, se = run("run", "configs/compare.json", "-o", b, "--set", "/identify/prior/stature_mm=1650")
check(rc == 0, f"run b: {se}")
rc, so, se = run("check", b, "--against", a)
check(rc == 1, f"check b a: {rc} {se}")
for fragment in ["\n  /@config /identify/prior/stature_mm: 1650 vs 1780\n",
                 "\n  /identify/values[shoulder_height]: ", "\n  /identify/residuals[touch I1, axis x]: ",
                 "\n  /identify/covariance[shoulder_height, shoulder_offset]: ",
                 "\n1 compared, 1 differ (rtol 1e-6, atol 1e-9)\n"]:
    check(fragment in so, f"check b a lacks {fragment!r}:\n{so}")
check("/identify/residuals[" + "1" not in so and "/identify/values[0]" not in so, "numbered elements")

# --only / --ignore
rc, so, se = run("check", b, "--against", a, "--only", "/identify/values")
check(rc == 1 and all(l.startswith("  /identify/values[") for l in so.splitlines()[1:-1]), f"--only:\n{so}")
rc, so, se = run("check", b, "--against", a, "--ignore", "/@config", "--ignore", "/identify", "--ignore",
                 "/calibrate", "--ignore", "/trajectory", "--ignore", "/model", "--ignore", "/@converged", "--ignore", "/status", "--ignore", "/provenance")
check(rc == 0 and so.endswith("1 compared, 0 differ (rtol 1e-6, atol 1e-9)\n"), f"--ignore: {rc}\n{so}")

# metadata apart: linear_qr and ceres_lm reach the same identify values by different routes
c = os.path.join(TMP, "c.h5")
rc, _, se = run("run", "configs/compare.json", "-o", c, "--set", "/solver/plugin=linear_qr")
check(rc == 0, f"run c: {se}")
rc, so, se = run("check", c, "--against", a, "--only", "/identify/values", "--only", "/identify/@iterations",
                 "--only", "/identify/@termination", "--atol", "1e-3")
check(rc == 0, f"metadata: {rc}\n{so}")
check(f"{c}: agrees with {a}\n  metadata (how the values were reached; not counted):\n    /identify/@iterations: 1 vs "
      in so and "\n    /identify/@termination: \"exact linear least-squares solution (column-pivoted QR)\" vs " in so
      and so.endswith("1 compared, 0 differ (rtol 1e-6, atol 1e-3); 1 differ in metadata alone\n"), f"metadata:\n{so}")

# --- the gyro_adc + ceres_lm goldens with joint-offset calibration, and their tolerance file
golden = "tests/golden/gyro_adc_ceres_lm"
with h5py.File(os.path.join(golden, "s02.h5"), "r") as f:
    names = list(f["/calibrate/names"].asstr()[()])
    check(f["/input"].attrs["sensor_plugin"] == "gyro_adc" and f["/calibrate"].attrs["solver"] == "ceres_lm",
          "golden: plugins")
    check([n for n in names if n.startswith("offset_")] == [
        "offset_waist_rotation", "offset_shoulder_abduction", "offset_shoulder_flexion", "offset_elbow_flexion",
        "offset_wrist_hinge"], f"golden: offsets {names}")
bdir = os.path.join(TMP, "gyro_batch")
rc, so, se = run("batch", "data/samples", "--config", os.path.join(golden, "config.json"), "-o", bdir)
check(rc == 0, f"golden batch: {rc} {so} {se}")
rc, so, se = run("check", bdir, "--against", golden, "--tolerances", os.path.join(golden, "tolerances.json"))
check(rc == 0 and so.endswith(
    f"4 compared, 0 differ (rtol 1e-6, atol 1e-9, tolerances {golden}/tolerances.json)\n"), f"goldens: {rc}\n{so}")
# a tolerance in the wrong unit is refused, naming the rule
tol = os.path.join(TMP, "tol.json")
with open(tol, "w") as f:
    json.dump({"tolerances": [{"path": "/calibrate/values", "unit": "mm", "atol": 0.1}]}, f)
rc, so, se = run("check", os.path.join(golden, "s02.h5"), "--against", os.path.join(golden, "s02.h5"),
                 "--tolerances", tol)
check(rc == 2 and se == f"kincal check: {tol}: /tolerances/0: the tolerance is in mm, but "
      "/calibrate/values[offset_waist_rotation] is in rad\n", f"unit: {rc} {se!r}")
# a tolerance does loosen what it matches, and only that
with open(tol, "w") as f:
    json.dump({"tolerances": [{"path": "/identify/values[shoulder_height]", "unit": "mm", "atol": 100}]}, f)
rc, so, se = run("check", b, "--against", a, "--only", "/identify/values", "--tolerances", tol)
check(rc == 1 and "/identify/values[shoulder_height]" not in so and "/identify/values[upper_arm]" in so,
      f"tolerance applies: {rc}\n{so}")

# --- batch progress: elapsed and what remains
rc, so, se = run("batch", "data/samples", "--config", os.path.join(golden, "config.json"), "-o",
                 os.path.join(TMP, "gyro_batch2"))
lines = se.splitlines()
pattern = re.compile(r"^\[([123])/3\] s0[123]: ok \(\d+\.\d\d s; elapsed \d+\.\d s, about \d+\.\d s left\)$")
check(rc == 0 and len(lines) == 3 and all(pattern.match(l) for l in lines) and lines[-1].endswith(
    "about 0.0 s left)"), f"batch progress: {rc} {se!r}")

# --- simulate -j: progress lines, and the same bytes as the shipped samples
sim = os.path.join(TMP, "sim")
rc, so, se = run("simulate", "configs/simulate_demo.json", "-o", sim, "-j", "2")
lines = se.splitlines()
pattern = re.compile(r"^\[[123]/3\] s0[123]: ok \(\d+\.\d\d s; elapsed \d+\.\d s, about \d+\.\d s left\)$")
check(rc == 0 and len(lines) == 3 and all(pattern.match(l) for l in lines), f"simulate -j 2: {rc} {se!r}")
for name in ["dataset.json"] + [f"s0{k}/{f}" for k in (1, 2, 3) for f in ("session.json", "truth.json", "joint_angles.csv")] + [
        "s01/recording.lvm", "s02/recording.lvm", "s03/recording.csv"]:
    with open(os.path.join(sim, name), "rb") as f1, open(os.path.join("data/samples", name), "rb") as f2:
        check(f1.read() == f2.read(), f"simulate -j 2: {name} differs from data/samples")
rc, so, se = run("simulate", "configs/simulate_demo.json", "-o", sim, "-j", "0")
check(rc == 2 and se.startswith("kincal simulate: -j: expected 1..256, got 0\n"), f"simulate -j 0: {se!r}")

# --- fk --q takes angles as the DH tables write them
rc, rad, se = run("fk", "--model", "dh6", "--q", "0,0,0,1.5707963267948966,0,-0.7853981633974483", "--json")
for q in ["0,0,0,90deg,0,-45deg", "0,0,0,pi/2,0,-pi/4", "0,0,0,0.5*pi,0,-1*pi/4"]:
    rc2, so, se = run("fk", "--model", "dh6", "--q", q, "--json")
    check(rc == 0 and rc2 == 0 and so == rad, f"fk --q {q}: {rc2} {se}")
rc, so, se = run("fk", "--model", "dh6", "--q", "0,0,0,90degs,0,0")
check(rc == 2 and se == 'kincal fk: --q: value 4 "90degs" is not an angle; expected rad, or 90deg, pi/2, -3*pi/4\n',
      f"fk bad angle: {se!r}")

# --- help: what, example, exit codes, defaults as written
with open("README.md", encoding="utf-8") as f:
    readme = f.read()
block = readme[readme.index("## Command line"):]
block = block[block.index("```\n") + 4:]
block = block[:block.index("```")]
SYNOPSIS_LINES = []
for l in block.splitlines():
    if l.startswith("kincal "):
        SYNOPSIS_LINES.append(l.strip())
    elif SYNOPSIS_LINES:
        SYNOPSIS_LINES[-1] += " " + l.strip()
SYNOPSIS = "\n".join(" ".join(l.split()) for l in SYNOPSIS_LINES)
for command in ["plugins", "fk", "identify", "simulate", "read-sensor", "run", "compare", "batch", "study", "check",
                "inspect", "schema", "config"]:
    for flag in ["--help", "-h"]:
        rc, so, se = run(command, flag)
        check(rc == 0 and "\nexample:\n  kincal " + command in so and "\nexit codes:\n  0 " in so, f"{command} {flag}")
        if flag == "-h":
            continue
        # The README's synopsis agrees with --help: the same usage, every option listed.
        usage = " ".join(so.splitlines()[0].split()[1:])
        check(usage in SYNOPSIS, f"README synopsis lacks the usage of {command}: {usage}")
        options = re.findall(r"^  (?:(-\w) \[ )?(--[\w-]+)", so, re.M)
        line = next((l for l in SYNOPSIS_LINES if l.startswith(f"kincal {command} ")), "")
        for short, o in options:
            # positional options appear as their upper-case name (CONFIG, RESULT, DATASET, FILE, STUDY)
            listed = [x for x in (o, short) if x and re.search(re.escape(x) + r"(?![\w-])", line)]
            check(o == "--help" or listed or o[2:].upper() in line or (command, o) == ("schema", "--format"),
                  f"README synopsis of {command} lacks {o}")
rc, so, se = run("check", "--help")
check("--rtol arg (=1e-6)" in so and "--atol arg (=1e-9)" in so and "e-07" not in so, f"check defaults:\n{so}")

# --- kincal design: a protocol file, and a study that takes it as {"file": PATH}
proto = os.path.join(TMP, "designed_k6.json")
rc, so, se = run("design", "--model", "dh6", "--touches", "6", "--baseline", "configs/simulate_demo.json", "-o", proto,
                 "--bodies", "6", "--candidates", "300", "--random-sets", "20")
check(rc == 0 and "  designed  " in so and "baseline (12 pts)" in so and "random sets (20)" in so, f"design: {rc}\n{so}{se}")
if rc == 0:
    with open(proto) as f:
        p = json.load(f)
    d = p["design"]
    check(p["identify"] == ["I1", "I2"] and p["calibrate"] == [f"D{k}" for k in range(1, 7)], f"design ids {p}")
    check([t["id"] for t in p["touches"]] == ["I1", "I2"] + [f"D{k}" for k in range(1, 7)], "design touches")
    # The session order as a subject is told it: one line per touch, its instruction in degrees.
    listed = [l for l in so.splitlines() if l.startswith("  D")]
    check([l.split()[0] for l in listed] == [f"D{k}" for k in range(1, 7)], f"design's touch list:\n{so}")
    for t, l in zip(p["touches"][2:], listed):
        held = t.get("held_rad", {})
        said = l.split("] mm  ", 1)[-1]
        expected = "reach it freely" if not held else "hold " + ", ".join(
            f"{j} {round(math.degrees(v)):.0f} deg" for j, v in held.items())
        check(said == expected, f"{t['id']}: {said!r} vs {expected!r}")
    # the design beats the thesis rig's points and the median random set, by its own bound
    check(0 < d["criterion_mm"] < d["random_median_mm"] and d["criterion_mm"] < d["baseline_criterion_mm"],
          f"design criteria {d['criterion_mm']} {d['random_median_mm']} {d['baseline_criterion_mm']}")
    rc2, so2, se2 = run("design", "--model", "dh6", "--touches", "6", "--baseline", "configs/simulate_demo.json", "-o",
                        proto, "--bodies", "6", "--candidates", "300", "--random-sets", "20")
    check(rc2 == 2 and "exists" in se2, f"design refuses to overwrite: {rc2} {se2}")
    with open("configs/study_smoke.json") as f:
        st = json.load(f)
    st["profiles"] = {"mems_consumer": {}}
    st["protocols"] = {"designed": {"file": proto}}
    st["subjects"] = 1
    scfg = os.path.join(TMP, "study_designed.json")
    with open(scfg, "w") as f:
        json.dump(st, f)
    sout = os.path.join(TMP, "study_designed.h5")
    rc3, so3, se3 = run("study", scfg, "-o", sout)
    check(rc3 == 0 and "mems_consumer.designed" in so3, f"study with a protocol file: {rc3}\n{so3}{se3[-800:]}")
    st["protocols"] = {"designed": {"file": os.path.join(TMP, "nope.json")}}
    with open(scfg, "w") as f:
        json.dump(st, f)
    rc4, so4, se4 = run("study", scfg, "-o", sout, "--force")
    check(rc4 == 2 and "/protocols/designed/file: " in se4 and "nope.json" in se4, f"study, missing protocol file: {rc4} {se4}")

finish()
