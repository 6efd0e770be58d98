#!/usr/bin/env python3
"""A swing cut off before its downswing, and touches made under posture instructions.

An analog session (10-bit, 100 Hz, +-300 deg/s) of the designed 12-touch protocol whose swing crosses
a near-singular posture of the gyros' mount model in the downswing: the angles can be integrated
only up to there, and the closest approach among those samples (0.75 s before the swing's fastest
moment) gave a "miss" of 1033 mm and an impact speed of 5 m/s with a warning. The trajectory must
fail, saying why. The same subject's touches are made under the protocol's posture instructions
(held_rad: the elbow held at a told angle): the truth's posture keeps each held angle and reaches
the touch's contact point; told them within the profile's 0.05 rad, it keeps each within that of the
told angle. test_cut_off_swing.py KINCAL SOURCE_DIR."""
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from clitest import check, finish, run, scratch  # noqa: E402

TMP = scratch("kincal_cutoff_")

# kincal study configs/study_designed.json, cell analog_rate_gyro.designed_k12, trial 22 (the
# designed protocol with posture instructions of that run, written out here).
touches = [
    {"id": "I1", "point": "P1", "position_mm": [300, 850, 650], "time": "marker", "wrist_at_home": True},
    {"id": "I2", "point": "P2", "position_mm": [-250, 900, 800], "time": "marker", "wrist_at_home": True},
    {"id": "D1", "point": "R1", "position_mm": [674.064, 786.235, 1625.539], "time": "window"},
    {"id": "D2", "point": "R2", "position_mm": [806.492, -702.552, 1387.628], "time": "window"},
    {"id": "D3", "point": "R3", "position_mm": [-43.838, 671.506, 1956.922], "time": "window",
     "held_rad": {"elbow_flexion": 2.1816615649929116}},
    {"id": "D4", "point": "R4", "position_mm": [69.104, 677.919, 1675.902], "time": "window",
     "held_rad": {"elbow_flexion": 1.658062789394613}},
    {"id": "D5", "point": "R5", "position_mm": [294.08, 528.157, 1789.679], "time": "window",
     "held_rad": {"elbow_flexion": 1.7453292519943295}},
    {"id": "D6", "point": "R6", "position_mm": [58.894, 859.915, 1325.756], "time": "window",
     "held_rad": {"elbow_flexion": 0.9599310885968813}},
    {"id": "D7", "point": "R7", "position_mm": [-991.018, 686.506, 1438.265], "time": "window",
     "held_rad": {"elbow_flexion": 1.0471975511965976}},
    {"id": "D8", "point": "R8", "position_mm": [-785.529, -359.52, 1357.224], "time": "window",
     "held_rad": {"elbow_flexion": 0.6108652381980153}},
    {"id": "D9", "point": "R9", "position_mm": [-487.275, 825.876, 619.809], "time": "window",
     "held_rad": {"elbow_flexion": 1.3089969389957472}},
    {"id": "D10", "point": "R10", "position_mm": [-318.049, 932.003, 724.78], "time": "window",
     "held_rad": {"elbow_flexion": 2.007128639793479}},
    {"id": "D11", "point": "R11", "position_mm": [9.318, -983.541, 392.138], "time": "window"},
    {"id": "D12", "point": "R12", "position_mm": [1154.605, -248.552, 584.961], "time": "window",
     "held_rad": {"elbow_flexion": 0.3490658503988659}},
]
subject = {
    "id": "cut_off", "model": "dh6", "profile": "analog_rate_gyro", "seed": 1608033375667005, "format": "lvm",
    "body": {"lengths_mm": {"club": 779.9211370339447, "forearm": 309.1880706126537,
                            "shoulder_height": 1368.2036009389453, "shoulder_offset": 219.43071414836567,
                            "upper_arm": 306.91805850094534}},
    "sensor_errors": {"misalignment_rad": 0.01745, "mount_offset_distribution": "uniform", "mount_offset_rad": 0.0349,
                      "scale_distribution": "gaussian", "scale_factor": 0.03, "instruction_sigma_rad": 0.0},
    "swing": {"follow_through": "full", "id": "swing1", "impact_speed_mps": 40},
    "timing": {"pre_motion_s": 1.5, "return_after_swing": True, "session_s": 90},
    "touches": touches,
}
sim = os.path.join(TMP, "sim.json")
with open(sim, "w") as f:
    json.dump({"subjects": [subject]}, f)
rc, so, se = run("simulate", sim, "-o", os.path.join(TMP, "sessions"))
check(rc == 0, f"simulate: {rc} {se}")
folder = os.path.join(TMP, "sessions", "cut_off")

# The posture instructions: each held joint at its angle, the contact point reached.
with open(os.path.join(folder, "truth.json")) as f:
    truth = json.load(f)
lengths = subject["body"]["lengths_mm"]
names = ["waist_rotation", "shoulder_abduction", "shoulder_flexion", "elbow_flexion", "wrist_hinge", "club_roll"]
for t, spec in zip(truth["touches"], touches):
    q = np.array(t["q"])
    for joint, angle in spec.get("held_rad", {}).items():
        check(q[names.index(joint)] == angle, f"{spec['id']}: {joint} held at {angle}, got {q[names.index(joint)]}")
    check(t.get("held_rad", {}) == spec.get("held_rad", {}), f"{spec['id']}: truth.json names the instruction: {t.get('held_rad')}")
    check(q[5] == 0.0, f"{spec['id']}: the club's roll at home")
# Followed within the profile's precision (0.05 rad): near the told angle, not on it.
loose = dict(subject, id="loose", sensor_errors={k: v for k, v in subject["sensor_errors"].items()
                                                 if k != "instruction_sigma_rad"})
with open(sim, "w") as f:
    json.dump({"subjects": [loose]}, f)
rc, so, se = run("simulate", sim, "-o", os.path.join(TMP, "loose"))
check(rc == 0, f"simulate loose: {rc} {se}")
with open(os.path.join(TMP, "loose", "loose", "truth.json")) as f:
    taken = json.load(f)
deviations = [taken["touches"][k]["q"][names.index(j)] - a for k, spec in enumerate(touches)
              for j, a in spec.get("held_rad", {}).items()]
check(len(deviations) == 9 and all(0 < abs(d) < 4 * 0.05 for d in deviations) and
      0.02 < float(np.std(deviations)) < 0.1, f"held within the subject's precision: {deviations}")
check(all(t.get("held_rad", {}) == spec.get("held_rad", {}) for t, spec in zip(taken["touches"], touches)),
      "truth.json names the instructions as told")
rc, so, se = run("fk", "--model", "dh6", "--q", ",".join(repr(v) for v in truth["touches"][4]["q"]),
                 *sum((["--param", f"{k}={v!r}"] for k, v in lengths.items()), []), "--json")
check(rc == 0, f"fk: {rc} {se}")
end = np.array(json.loads(so)["end"]["position"])
check(np.linalg.norm(end - np.array(truth["touches"][4]["contact_mm"])) < 1e-6,
      f"D3's posture reaches its contact point: {end} vs {truth['touches'][4]['contact_mm']}")

# The swing: cut off before its fastest moment, so the trajectory fails and says why.
with open("configs/demo.json") as f:
    cfg = json.load(f)
cfg["sensor"]["session"] = os.path.join(folder, "session.json")
cfg["identify"]["touches"] = ["I1", "I2"]
cfg["calibrate"]["touches"] = [t["id"] for t in touches[2:]]
cfg["identify"]["prior"]["stature_mm"] = 1650
cpath = os.path.join(TMP, "cfg.json")
with open(cpath, "w") as f:
    json.dump(cfg, f)
rc, so, se = run("run", cpath, "-o", os.path.join(TMP, "out.h5"))
check(rc == 4, f"the quality status fails (exit 4): {rc}\n{so[-1500:]}{se[-800:]}")
check("status: failed (sensor ok, identify ok, calibrate ok, trajectory failed)" in so, f"status: {so[-1500:]}")
check("FAILED trajectory: the mount model is near-singular from t = 83.060 s, before the swing's fastest moment "
      "(t = 83.470 s, where the impact is): the impact found at t = 82.720 s is another moment of the swing, so the "
      "miss and the impact speed are not measured" in so, f"the reason: {so[-1500:]}")
check("samples after impact are saturated" not in so, f"the clipped downswing is not called a follow-through: {so[-1500:]}")
finish()
