#!/usr/bin/env python3
"""Held-out validation end to end: virtual subjects (consumer MEMS gyros, the demo's protocol) with
eight more touches, held out of identify and calibrate by `validate` and predicted with the final
estimate. With the right estimate the normalised residuals are N(0, 1): their chi2 lies inside its
99.8 % interval, where the same residuals with the sigma 1.5 or 0.7 times the predicted fall outside.
A club fixed 40 mm off gives a warning and, with --fail-on warning,
exit 4; a failed status exits 4 by default. Also the provenance's resolved config
and LabVIEW header fields. Run by ctest with Debian's python3: test_validate.py KINCAL SOURCE_DIR."""
import json
import os
import sys

import h5py
import numpy as np
from scipy import stats

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from clitest import check, finish, run, scratch, text  # noqa: E402

TMP = scratch("kincal_test_validate_")

HELD_OUT = [
    ("V1", [400, 800, 700], "window"), ("V2", [200, 950, 600], "stillness"), ("V3", [700, 850, 900], "window"),
    ("V4", [0, 900, 700], "stillness"), ("V5", [550, 700, 500], "window"), ("V6", [650, 950, 700], "stillness"),
    ("V7", [350, 850, 1000], "window"), ("V8", [-150, 950, 700], "stillness"),
]
with open("configs/simulate_demo.json") as f:
    sim = json.load(f)
for i, (tid, pos, time) in enumerate(HELD_OUT):
    sim["defaults"]["touches"].append({"id": tid, "point": f"Q{i + 1}", "position_mm": pos, "time": time})
SUBJECTS = [f"m{i}" for i in range(5)]
sim["subjects"] = [{"id": sid, "seed": 300 + i, "profile": "mems_consumer",
                    "body": {"stature_mm": 1600 + 60 * i, "sex": "female" if i % 2 else "male"}}
                   for i, sid in enumerate(SUBJECTS)]
sim_path = os.path.join(TMP, "simulate.json")
with open(sim_path, "w") as f:
    json.dump(sim, f)
rc, so, se = run("simulate", sim_path, "-o", os.path.join(TMP, "data"))
check(rc == 0, f"simulate: rc {rc}: {se}")

with open("configs/demo.json") as f:
    demo = json.load(f)
demo.pop("output")
demo["validate"] = {"touches": [t for t, _, _ in HELD_OUT]}
config = os.path.join(TMP, "validate.json")
with open(config, "w") as f:
    json.dump(demo, f)


def run_session(sid, *extra, name=None):
    out = os.path.join(TMP, (name or sid) + ".h5")
    rc, so, se = run("run", config, "-o", out, "--set", f"/sensor/session={TMP}/data/{sid}/session.json", *extra)
    return rc, so, se, out


# --- the right estimate: normalised residuals N(0, 1) over 5 sessions x 8 touches x 3 axes
z, r, cov = [], [], []
for sid in SUBJECTS:
    rc, so, se, out = run_session(sid)
    check(rc == 0, f"{sid}: rc {rc}: {se}")
    if rc != 0:
        continue
    check("validate (8 held-out touches, predicted with calibrate):" in so, f"{sid}: no validate summary:\n{so}")
    with h5py.File(out, "r") as f:
        v = f["validate"]
        ids = [text(s) for s in v["touch_ids"][()]]
        check(ids == [t for t, _, _ in HELD_OUT], f"{sid}: touch_ids {ids}")
        check(text(v["residuals"].attrs["units"]) == "mm", "residuals units")
        check(v.attrs["dof"] == 24, f"{sid}: dof {v.attrs['dof']}")
        check(v.attrs["sensors_reintegrated"] == 1 and v.attrs["noise_model_known"] == 1, f"{sid}: attrs")
        # the held-out touches are in neither stage
        used = [text(s) for s in f["calibrate/touch_ids"][()]] + [text(s) for s in f["identify/touch_ids"][()]]
        check(not set(used) & set(ids), f"{sid}: held-out touches used: {set(used) & set(ids)}")
        z.append(v["normalised"][()])
        r.append(v["residuals"][()])
        cov.append(v["covariance"][()].reshape(-1, 3, 3))
        # the normalised residuals are L^-1 r of the covariance stored beside them
        for k in range(len(ids)):
            L = np.linalg.cholesky(cov[-1][k])
            check(np.allclose(np.linalg.solve(L, r[-1][k]), z[-1][k], rtol=1e-9, atol=1e-9), f"{sid}: z of {ids[k]}")
        status = [text(s) for s in f["status/stages"][()]]
        check("validate" in status, f"{sid}: no validate stage in /status: {status}")

z, r, cov = (np.concatenate(a) for a in (z, r, cov))
dof = z.size
lo, hi = stats.chi2.ppf([0.001, 0.999], dof)
chi2 = float((z ** 2).sum())
print(f"held-out touches: {len(r)}, chi2 {chi2:.1f} for {dof} dof (99.8 % interval {lo:.1f}..{hi:.1f}), "
      f"mean z {z.mean():+.3f}, sd {z.std():.3f}, residual RMS {np.sqrt((r ** 2).sum(1).mean()):.2f} mm")
check(lo < chi2 < hi, f"chi2 {chi2:.1f} outside {lo:.1f}..{hi:.1f}")
check(abs(z.mean()) < 3.0 / np.sqrt(dof), f"mean of z {z.mean():.3f}")
# The bound is tight enough to catch a wrong sigma: the same residuals with every sigma 1.5 times
# or 0.7 times what was predicted fall outside it.
print(f"chi2 with 1.5x sigma {chi2 / 2.25:.1f}, with 0.7x sigma {chi2 / 0.49:.1f}")
check(chi2 / 2.25 < lo, f"chi2 with 1.5x the sigma {chi2 / 2.25:.1f} not below {lo:.1f}")
check(chi2 / 0.49 > hi, f"chi2 with 0.7x the sigma {chi2 / 0.49:.1f} not above {hi:.1f}")

# --- a wrong length: the club fixed 40 mm off its truth, the other lengths free
with open(os.path.join(TMP, "data", SUBJECTS[0], "truth.json")) as f:
    truth = json.load(f)
club = truth["lengths_mm"]["club"]
four = '["shoulder_height","shoulder_offset","upper_arm","forearm"]'
wrong = ("--set", f"/identify/free={four}", "--set", f"/calibrate/free={four}",
         "--set", f'/identify/initial={{"source": "stature", "stature_mm": 1600, "values_mm": {{"club": {club + 40}}}}}')
rc, so, se, out = run_session(SUBJECTS[0], *wrong, name="wrong")
check(rc == 0, f"wrong club: rc {rc} (a warning exits 0 by default): {se}")
# A club 40 mm off is absorbed on the held-out touches by the gyros' gains and tilts (their
# residuals stay within 3 sigma); calibrate's chi2 is where it shows.
check("status: warning" in so and "WARNING calibrate: chi2" in so, f"wrong club: status:\n{so[-600:]}")
rc, so, se, _ = run_session(SUBJECTS[0], *wrong, "--fail-on", "warning", name="wrong2")
check(rc == 4, f"wrong club with --fail-on warning: rc {rc}")
check("kincal run: the run's quality status is warning (the result is written); --fail-on warning" in se, se)
check(os.path.exists(os.path.join(TMP, "wrong2.h5")), "--fail-on warning: the result is written")

# --- a failed status exits 4 (the analog sample session saturates before impact), 0 with --fail-on none
s01 = ("--set", "/sensor/session=data/samples/s01/session.json", "--set", "/validate=false")
rc, so, se = run("run", config, "-o", os.path.join(TMP, "s01.h5"), *s01)
check(rc == 4, f"s01: rc {rc}")
check("status: failed" in so and "the run's quality status is failed (the result is written); --fail-on failed" in se,
      f"s01: {so[-300:]} {se}")
check(os.path.exists(os.path.join(TMP, "s01.h5")), "s01: the result is written")
rc, so, se = run("run", config, "-o", os.path.join(TMP, "s01b.h5"), *s01, "--fail-on", "none")
check(rc == 0, f"s01 --fail-on none: rc {rc}")
rc, so, se = run("run", config, *s01, "--fail-on", "bad")
check(rc == 2 and '--fail-on: expected none, warning or failed, got "bad"' in se, f"--fail-on bad: {rc} {se}")

# --- provenance: the resolved config (what config --defaults prints), the LabVIEW header, relative paths
rc, defaults, se = run("config", "--defaults", config, "--set", f"/sensor/session={TMP}/data/{SUBJECTS[0]}/session.json")
check(rc == 0, f"config --defaults: {se}")
with h5py.File(os.path.join(TMP, SUBJECTS[0] + ".h5"), "r") as f:
    p = f["provenance"]
    check(json.loads(text(p.attrs["config_resolved"])) == json.loads(defaults), "config_resolved != config --defaults")
    check(json.loads(defaults)["validate"] == {"touches": [t for t, _, _ in HELD_OUT]}, "validate in --defaults")
    rec = p["recordings"]
    files = [text(s) for s in rec["files"][()]]
    lvm = [i for i, name in enumerate(files) if name.endswith(".lvm")]
    check(len(lvm) == 1, f"recordings: {files}")
    if lvm:
        i = lvm[0]
        check(text(rec["operator"][i]) == "kincal virtual_subject", f"operator {rec['operator'][i]}")
        check(text(rec["description"][i]) == f"simulated session {SUBJECTS[0]} (profile mems_consumer)",
              f"description {rec['description'][i]}")
        check(text(rec["date"][i]) == "2011/06/01" and text(rec["time"][i]) == "12:00:00.000000",
              f"date/time {rec['date'][i]} {rec['time'][i]}")
        check(text(rec["operator"][0 if i else 1]) == "", "a JSON file has no operator")
    rel = [text(s) for s in f["input/files_relative"][()]]
    check(rel[0] == f"data/{SUBJECTS[0]}/session.json", f"files_relative {rel}")
    check(text(p.attrs["config_file_relative"]) == "validate.json", f"config_file_relative {p.attrs['config_file_relative']}")
    check(text(p.attrs["config_file"]) == os.path.realpath(config) or text(p.attrs["config_file"]) == config,
          f"config_file {p.attrs['config_file']}")

finish()
