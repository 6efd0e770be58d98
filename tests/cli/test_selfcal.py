#!/usr/bin/env python3
"""The sensor inside the estimate, end to end through the command line: virtual subjects whose gyros
have gain errors and whose zero posture is off, with motion before the zero window; `kincal run`
with and without the gyro self-calibration; the results read back with h5py and compared with the
simulator's truth. Run by ctest with Debian's python3: test_selfcal.py KINCAL SOURCE_DIR."""
import json
import os
import sys

import h5py
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from clitest import check, finish, run, scratch, text  # noqa: E402

TMP = scratch("kincal_test_selfcal_")


# Three subjects from the shipped simulate config's protocol (2 wrist-at-home + 12 calibration
# touches): ideal gyros except for the error terms named, touches exact (no touch imprecision).
with open("configs/simulate_demo.json") as f:
    sim = json.load(f)
base = {"profile": "ideal", "body": {"stature_mm": 1750, "sex": "male"}}
subjects = {
    # gains (Gaussian 3 %) and zero-posture offsets (±2°), 3 s of motion before the zero window
    "gains": {"sensor_errors": {"scale_factor": 0.03, "scale_distribution": "gaussian", "mount_offset_rad": 0.035,
                                "mount_offset_distribution": "uniform"},
              "timing": {"pre_motion_s": 3.0}},
    # ideal gyros, but 3 s of motion before the zero window: nothing to calibrate
    "premotion": {"timing": {"pre_motion_s": 3.0}},
    # gains and zero posture as above, and white rate noise of 0.05 deg/s/sqrt(Hz) (the analog profile's)
    "noisy": {"sensor_errors": {"scale_factor": 0.03, "scale_distribution": "gaussian", "mount_offset_rad": 0.035,
                                "mount_offset_distribution": "uniform", "noise_dps_per_sqrt_hz": 0.05}},
}
sim["subjects"] = []
for i, (sid, extra) in enumerate(subjects.items()):
    s = dict(base, id=sid, seed=100 + i)
    s.update(extra)
    sim["subjects"].append(s)
sim_path = os.path.join(TMP, "simulate.json")
with open(sim_path, "w") as f:
    json.dump(sim, f)
rc, so, se = run("simulate", sim_path, "-o", os.path.join(TMP, "data"))
check(rc == 0, f"simulate: rc {rc}: {se}")

touches = [t["id"] for t in sim["defaults"]["touches"] if t["id"].startswith("C")]
plain = {
    "schema_version": 1,
    "model": {"plugin": "dh6"},
    "sensor": {"plugin": "gyro_adc", "session": ""},
    "solver": {"plugin": "ceres_lm", "options": {"max_iterations": 200}},
    "calibrate": {"touches": touches, "noise": {"angle_sigma_rad": 1e-4, "position_sigma_mm": 0.01}},
    "trajectory": {"swing": "swing1", "impact": "ball"},
}
selfcal = json.loads(json.dumps(plain))
selfcal["calibrate"]["sensor"] = {"zero_posture": [1, 2, 3, 4, 5, 6], "gyro_scales": ["all"]}


def run_config(config, session, name):
    path = os.path.join(TMP, name + ".json")
    config = json.loads(json.dumps(config))
    config["sensor"]["session"] = os.path.join(TMP, "data", session, "session.json")
    with open(path, "w") as f:
        json.dump(config, f)
    out = os.path.join(TMP, name + ".h5")
    rc, so, se = run("run", path, "-o", out)
    check(rc == 0, f"{name}: rc {rc}: {se}")
    return out if rc == 0 else None, so


def errors(out):
    with h5py.File(out, "r") as f:
        names = [text(n) for n in f["calibrate/names"][()]]
        values, truth, sigma = f["calibrate/values"][()], f["calibrate/truth"][()], f["calibrate/sigma"][()]
        tr = dict(f["trajectory"].attrs)
        sensor = f["calibrate/sensor_parameters"][()] if "sensor_parameters" in f["calibrate"] else None
    return {n: (v - t, s) for n, v, t, s in zip(names, values, truth, sigma)}, tr, sensor


LENGTHS = ["shoulder_height", "shoulder_offset", "upper_arm", "forearm", "club"]

# Motion before the zero window: the angles are integrated from the zero posture, so ideal gyros
# give the exact lengths (integrating from the first sample put them tens of mm off).
out, so = run_config(plain, "premotion", "premotion_plain")
if out:
    e, tr, _ = errors(out)
    worst = max(abs(e[n][0]) for n in LENGTHS)
    print(f"pre-motion, ideal gyros: largest length error {worst:.2e} mm, miss error "
          f"{tr['miss_mm'] - tr['truth_miss_mm']:+.3f} mm")
    check(worst < 0.05, f"pre-motion: largest length error {worst} mm; expected < 0.05")
    check(abs(tr["impact_speed_mps"] - tr["truth_impact_speed_mps"]) < 0.05, f"pre-motion: speed {tr}")

# Gains and zero posture: without self-calibration the lengths are millimetres off; with it the
# truth comes back (gains to 1e-4, zero posture to 1e-4 rad, lengths to 0.1 mm).
out, so = run_config(plain, "gains", "gains_plain")
if out:
    e, tr, _ = errors(out)
    mean_plain = np.mean([abs(e[n][0]) for n in LENGTHS])
    print(f"gain errors, no self-calibration: mean length error {mean_plain:.3f} mm")
    check(mean_plain > 3.0, f"without self-calibration the mean length error is {mean_plain} mm; expected > 3")
out, so = run_config(selfcal, "gains", "gains_selfcal")
if out:
    e, tr, sensor = errors(out)
    mean_self = np.mean([abs(e[n][0]) for n in LENGTHS])
    worst_gain = max(abs(v[0]) for n, v in e.items() if n.startswith("gyro_scale_"))
    worst_zero = max(abs(v[0]) for n, v in e.items() if n.startswith("zero_"))
    print(f"gain errors, self-calibrated: mean length error {mean_self:.2e} mm, worst gain error {worst_gain:.2e}, "
          f"worst zero-posture error {worst_zero:.2e} rad, miss error {tr['miss_mm'] - tr['truth_miss_mm']:+.3f} mm, "
          f"speed error {tr['impact_speed_mps'] - tr['truth_impact_speed_mps']:+.4f} m/s")
    check(mean_self < 0.1, f"self-calibrated mean length error {mean_self} mm; expected < 0.1")
    check(worst_gain < 1e-3, f"worst gain error {worst_gain}; expected < 1e-3")
    check(worst_zero < 1e-3, f"worst zero-posture error {worst_zero} rad; expected < 1e-3")
    check(sensor is not None and len(sensor) == 6 + 4 * 6, f"sensor_parameters: {sensor}")
    check(abs(tr["impact_speed_mps"] - tr["truth_impact_speed_mps"]) < 0.05,
          f"self-calibrated: the swing is read with the calibrated gyros: speed {tr['impact_speed_mps']} vs "
          f"{tr['truth_impact_speed_mps']}")
    check("sensors self-calibrated" in so, f"summary: {so}")

# When the passes stop, on the demo (s02: MEMS gyros with gain, tilt and zero-posture errors, touch
# noise): at the default `tolerance_sigma` (every sensor parameter moved by at most 1e-3 of its
# sigma in the last pass) the calibration needs fewer re-integrations than to its fixed point at
# 1e-9 (`tolerance_sigma: 0`), and every value is within 1e-4 of its sigma of that fixed point (the
# passes converge linearly, each change a small fraction of the one before).
with open("configs/demo.json") as f:
    demo = json.load(f)
demo.pop("output")
apart_from = {}
for name, fraction in (("demo_default", None), ("demo_fixed_point", 0)):
    cfg = json.loads(json.dumps(demo))
    if fraction is not None:
        cfg["calibrate"]["sensor"]["tolerance_sigma"] = fraction
    path, h5 = os.path.join(TMP, name + ".json"), os.path.join(TMP, name + ".h5")
    with open(path, "w") as f:
        json.dump(cfg, f)
    rc, so, se = run("run", path, "-o", h5)
    check(rc == 0, f"{name}: rc {rc}: {se}")
    if rc == 0:
        with h5py.File(h5, "r") as f:
            apart_from[name] = (int(f["calibrate"].attrs["passes"]), [text(n) for n in f["calibrate/names"][()]],
                                f["calibrate/values"][()], f["calibrate/sigma"][()])
if len(apart_from) == 2:
    passes, names, values, _ = apart_from["demo_default"]
    passes_exact, _, values_exact, sigma_exact = apart_from["demo_fixed_point"]
    apart = np.abs(values - values_exact) / sigma_exact
    worst = int(np.argmax(apart))
    print(f"demo: {passes} passes at tolerance_sigma 1e-3, {passes_exact} to the fixed point; largest distance "
          f"from it {apart[worst]:.1e} sigma ({names[worst]})")
    check(passes < passes_exact, f"passes {passes} at tolerance_sigma 1e-3; expected fewer than {passes_exact}")
    check(apart[worst] <= 1e-4, f"{names[worst]}: {apart[worst]} sigma from the fixed point; expected <= 1e-4")

# Each touch's own rate noise in its angle sigma (calibrate.sensor.rate_noise): with white rate
# noise and a tiny angle floor, leaving it out makes the sigma too small (chi2 far above its
# degrees of freedom, errors of many sigma); with it the chi2 and the errors fit the sigma.
noisy = json.loads(json.dumps(selfcal))
noisy["calibrate"]["noise"] = {"angle_sigma_floor_rad": 1e-5, "position_sigma_mm": 0.01}
quiet = json.loads(json.dumps(noisy))
quiet["calibrate"]["sensor"]["rate_noise"] = False
fits = {}
for name, cfg in (("with", noisy), ("without", quiet)):
    out, so = run_config(cfg, "noisy", "noisy_" + name)
    if out:
        e, _, _ = errors(out)
        with h5py.File(out, "r") as f:
            a = f["calibrate"].attrs
            dof = int(a["equations"]) - int(a["unknowns"])
            fits[name] = (float(a["chi2"]) / dof, max(abs(e[n][0]) / e[n][1] for n in LENGTHS),
                          np.mean([e[n][1] for n in LENGTHS]))
if len(fits) == 2:
    print(f"rate noise in the touch sigma: chi2/dof {fits['with'][0]:.2f} with, {fits['without'][0]:.2f} without; "
          f"largest length error {fits['with'][1]:.2f} sigma with, {fits['without'][1]:.2f} without")
    check(fits["without"][0] > 3.0 * fits["with"][0], f"chi2/dof without the rate noise {fits}")
    check(fits["with"][0] < 3.0 and fits["with"][1] < 3.5, f"with the rate noise the sigma fit the errors {fits}")
    check(fits["with"][2] > fits["without"][2], f"length sigma with > without {fits}")

# A config that asks for self-calibration from a sensor without a gyro stream is refused.
bad = json.loads(json.dumps(selfcal))
bad["calibrate"]["sensor"] = {"zero_posture": [9], "gyro_scales": ["g9"]}
path = os.path.join(TMP, "bad.json")
bad["sensor"]["session"] = os.path.join(TMP, "data", "gains", "session.json")
with open(path, "w") as f:
    json.dump(bad, f)
rc, so, se = run("run", path, "-o", os.path.join(TMP, "bad.h5"))
check(rc == 2 and "/calibrate/sensor/zero_posture/0" in se and '/calibrate/sensor/gyro_scales/0: unknown gyro "g9"' in se,
      f"bad sensor names: rc {rc}: {se}")

finish()
