#!/usr/bin/env python3
"""Touch stillness with noisy gyros: a 90 s analog session (10-bit, 100 Hz, bias walk 0.05 deg/s/sqrt(s))
with six touches holds each for about 10 s. Over such a hold the integrated angles drift by the
gyros' own noise beyond the fixed 0.01 rad tolerance; gyro_adc allows 4 sigma of that noise (each
gyro's angle noise over the window through the mount model), so the holds read as still and the
session calibrates, while a window placed inside a move is still refused with its reason.
test_stillness.py KINCAL SOURCE_DIR."""
import json
import os
import sys

import h5py

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from clitest import check, finish, run, scratch  # noqa: E402

TMP = scratch("kincal_stillness_")

touches = [
    {"id": "I1", "point": "P1", "position_mm": [300, 850, 650], "time": "marker", "wrist_at_home": True},
    {"id": "I2", "point": "P2", "position_mm": [-250, 900, 800], "time": "marker", "wrist_at_home": True},
    {"id": "C1", "point": "P3", "position_mm": [600, 600, 600], "time": "window"},
    {"id": "C2", "point": "P4", "position_mm": [100, 900, 800], "time": "window"},
    {"id": "C3", "point": "P5", "position_mm": [600, 1000, 400], "time": "stillness"},
    {"id": "C4", "point": "P6", "position_mm": [-100, 800, 500], "time": "stillness"},
]
# The study's analog subject of seed 2715115410177810 (kincal study configs/study.json, cell
# analog_rate_gyro.k4, trial 0), with its stature for the prior.
subject = {
    "id": "long_holds", "model": "dh6", "profile": "analog_rate_gyro", "seed": 2715115410177810, "format": "lvm",
    "body": {"lengths_mm": {"shoulder_height": 1444.132, "shoulder_offset": 232.965, "upper_arm": 348.366,
                            "forearm": 369.605, "club": 851.611}},
    "sensor_errors": {"misalignment_rad": 0.01745, "mount_offset_distribution": "uniform", "mount_offset_rad": 0.0349,
                      "scale_distribution": "gaussian", "scale_factor": 0.03},
    "swing": {"follow_through": "full", "id": "swing1", "impact_speed_mps": 40},
    "timing": {"pre_motion_s": 1.5, "return_after_swing": True, "session_s": 90},
    "touches": touches,
}
sim = os.path.join(TMP, "sim.json")
with open(sim, "w") as f:
    json.dump({"subjects": [subject]}, f)
rc, so, se = run("simulate", sim, "-o", os.path.join(TMP, "sessions"))
check(rc == 0, f"simulate: {rc} {se}")
session = os.path.join(TMP, "sessions", "long_holds", "session.json")

with open("configs/demo.json") as f:
    cfg = json.load(f)
cfg["sensor"]["session"] = session
cfg["identify"]["touches"] = ["I1", "I2"]
cfg["calibrate"]["touches"] = ["C1", "C2", "C3", "C4"]
cfg["identify"]["prior"]["stature_mm"] = 1772.6
cpath = os.path.join(TMP, "cfg.json")
with open(cpath, "w") as f:
    json.dump(cfg, f)
out = os.path.join(TMP, "out.h5")
rc, so, se = run("run", cpath, "-o", out, "--fail-on", "none")
check(rc == 0 and "calibrate (ceres_lm, converged)" in so, f"the long holds calibrate: {rc}\n{so[-1500:]}{se[-1500:]}")
if os.path.exists(out):
    with h5py.File(out, "r") as f:
        flags = list(f["/input/flags"].asstr()[()])
        names = list(f["/calibrate/names"].asstr()[()])
        err = f["/calibrate/values"][()] - f["/calibrate/truth"][()]
        sig = f["/calibrate/sigma"][()]
    check(not [x for x in flags if "not still" in x], f"no hold flagged not still: {flags}")
    # The lengths come back within their sigma's reach (measured: -0.8, +4.9, +4.7, +11.6, -9.4 mm,
    # within 0.85 sigma).
    lengths = [i for i, n in enumerate(names) if n in ("shoulder_height", "shoulder_offset", "upper_arm", "forearm", "club")]
    check(all(abs(err[i]) < 3 * sig[i] for i in lengths), f"lengths within 3 sigma: {err[lengths]} {sig[lengths]}")

# A window inside the move after I1's hold is refused, and says so, with the allowance it used.
with open(session) as f:
    doc = json.load(f)
with open(os.path.join(TMP, "sessions", "long_holds", "truth.json")) as f:
    truth = json.load(f)
hold_i1, hold_i2 = truth["touches"][0]["hold_s"], truth["touches"][1]["hold_s"]
start = hold_i1[1] + 0.2
doc["touches"][0]["time"] = {"method": "window", "start_s": start, "end_s": start + 1.0}
moved = os.path.join(TMP, "sessions", "long_holds", "moved.json")
with open(moved, "w") as f:
    json.dump(doc, f)
cfg["sensor"]["session"] = moved
with open(cpath, "w") as f:
    json.dump(cfg, f)
rc, so, se = run("run", cpath, "-o", os.path.join(TMP, "moved.h5"), "--fail-on", "none")
check(rc == 0 and 'touch "I1" left out of identify and calibrate: not_still' in so, f"I1 left out: {rc}\n{so[-800:]}")
with h5py.File(os.path.join(TMP, "moved.h5"), "r") as f:
    flags = list(f["/input/flags"].asstr()[()])
said = [x for x in flags if x.startswith(f'touch "I1": the window {start:.6g}..{start + 1.0:.6g} s is not still: ')]
check(len(said) == 1, f"a window in a move is flagged with its reason: {flags}")
finish()
