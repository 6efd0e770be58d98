#!/usr/bin/env python3
"""kincal run / inspect / check / compare / batch end to end on data/samples/, the HDF5 layout read
back with h5py, and the error cases. Run by ctest from the source folder with Debian's python3:
test_run.py KINCAL SOURCE_DIR."""
import csv
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile

import h5py
import numpy as np

KINCAL, SOURCE = sys.argv[1], sys.argv[2]
os.chdir(SOURCE)
TMP = tempfile.mkdtemp(prefix="kincal_test_run_")
failures = []


def run(*args):
    p = subprocess.run([KINCAL, *args], capture_output=True, text=True)
    return p.returncode, p.stdout, p.stderr


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL:", what)


def truth(session):
    with open(f"data/samples/{session}/truth.json") as f:
        return json.load(f)["lengths_mm"]


# --- end to end, each solver: calibrated lengths within the noise bounds, miss and speed vs truth
# The samples' touches are 1.34 mm (1 sigma per axis) imprecise and the replayed angles noisy; the
# calibrated lengths' 1 sigma is 1-10 mm, so 4 sigma (and at most 12 mm) bounds every length.
for solver in ["ceres_lm", "nlopt_simplex", "linear_qr"]:
    for session in ["s01", "s03"]:
        out = os.path.join(TMP, f"{session}_{solver}.h5")
        rc, so, se = run("run", "configs/compare.json", "-o", out, "--set", f"/solver/plugin={solver}",
                         "--set", f"/sensor/session=data/samples/{session}/session.json")
        check(rc == 0, f"run {session} {solver}: rc {rc}: {se}")
        if rc != 0:
            continue
        with h5py.File(out, "r") as f:
            names = [n.decode() if isinstance(n, bytes) else n for n in f["calibrate/names"][()]]
            values, sigma = f["calibrate/values"][()], f["calibrate/sigma"][()]
            t = truth(session)
            for n, v, s in zip(names, values, sigma):
                err = abs(v - t[n])
                check(err < min(4 * s, 12.0), f"{session} {solver} {n}: error {err:.3f} mm, sigma {s:.3f}")
            tr = f["trajectory"].attrs
            # The true impact speed is the simulator's own (at the true impact time); the reconstruction
            # is within 2 % of it: the speed scales with the reach, and the calibrated lengths are off by
            # their σ of 1-10 mm (about 1 % of the 1.1 m from shoulder to club head).
            check(abs(tr["impact_speed_mps"] - tr["truth_impact_speed_mps"]) < 0.02 * tr["truth_impact_speed_mps"],
                  f"{session} {solver}: impact speed {tr['impact_speed_mps']} vs truth {tr['truth_impact_speed_mps']}")
            check(abs(tr["miss_mm"] - tr["truth_miss_mm"]) < 10, f"{session} {solver}: miss {tr['miss_mm']}")
            check(30 < tr["truth_impact_speed_mps"] < 50, f"{session}: truth speed {tr['truth_impact_speed_mps']}")
            check(abs(tr["impact_speed_mph"] - tr["impact_speed_mps"] * 2.2369362920544) < 1e-9, "mph")

# --- the demo: gyro_adc on s02; the layout read with h5py
demo = os.path.join(TMP, "demo.h5")
rc, so, se = run("run", "configs/demo.json", "-o", demo)
check(rc == 0, f"demo rc {rc}: {se}")
for needle in ["identify (ceres_lm, converged)", "calibrate (ceres_lm, converged)", "miss at the ball", "impact speed",
               "truth", "wrote " + demo]:
    check(needle in so, f"demo summary lacks {needle!r}:\n{so}")
LAYOUT = {
    "/": ["kincal_version", "schema_version", "created_utc", "config"],
    "/input": ["session", "sensor_plugin", "sensor_version"],
    "/model": ["name", "version"],
    "/identify": ["solver", "solver_version", "converged", "termination", "iterations", "evaluations",
                  "initial_cost", "final_cost", "seconds", "condition", "o1", "o3"],
    "/trajectory": ["impact_index", "impact_position", "ball", "miss_mm", "impact_speed_mps", "impact_speed_mph",
                    "swing_plane_deg", "truth_miss_mm", "truth_impact_speed_mps"],
}
LAYOUT["/calibrate"] = LAYOUT["/identify"]
DATASETS = {
    "/input/files": None, "/input/sha256": None, "/input/touches/ids": None, "/input/touches/targets": (14, 3),
    "/input/touches/q": (14, 6), "/input/touches/q_spread": (14, 6), "/input/touches/t": (14,),
    "/model/dh": (6, 5), "/model/parameter_names": (5,),
    "/trajectory/t": None, "/trajectory/q": None, "/trajectory/club_head": None, "/trajectory/speed": None,
    "/trajectory/truth_club_head": None, "/trajectory/errors": None,
}
# identify: the five lengths; calibrate: the five lengths, the zero posture of the six joints and the
# gains and axis tilts of the six gyros (the gyros' self-calibration)
# (less the waist gyro's two tilts: it turns with the first joint alone, so a tilt of its axis only
# scales what it reads, which its gain already does; calibrate names them "not observed")
for stage, n in [("identify", 5), ("calibrate", 27)]:
    for d, shape in [("names", (n,)), ("values", (n,)), ("sigma", (n,)), ("initial", (n,)), ("truth", (n,)),
                     ("covariance", (n, n)), ("correlation", (n, n)), ("singular_values", (n,)), ("residuals", None),
                     ("at_bound", (n,))]:
        DATASETS[f"/{stage}/{d}"] = shape
with h5py.File(demo, "r") as f:
    for group, attrs in LAYOUT.items():
        for a in attrs:
            check(a in f[group].attrs, f"{group} lacks attribute {a}")
    for path, shape in DATASETS.items():
        check(path in f, f"missing {path}")
        if path not in f:
            continue
        d = f[path]
        check("units" in d.attrs, f"{path} has no units")
        units = d.attrs.get("units")
        check(isinstance(units, str), f"{path} units is not a UTF-8 str: {units!r}")
        if shape is not None:
            check(d.shape == shape, f"{path}: shape {d.shape}, expected {shape}")
    # every dataset anywhere carries units
    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            check("units" in obj.attrs, f"/{name} has no units")
    f.visititems(visit)
    ids = f["/input/touches/ids"].asstr()[()].tolist()
    check(ids == ["I1", "I2"] + [f"C{k}" for k in range(1, 13)], f"touch ids {ids}")
    check(f["/model"].attrs["name"] == "dh6", "model name")
    check(json.loads(f.attrs["config"])["sensor"]["plugin"] == "gyro_adc", "config text")
    check(len(f["/input/sha256"].asstr()[0]) == 64, "sha256")
    check(f["/trajectory/t"].attrs["units"] == "s" and f["/trajectory/speed"].attrs["units"] == "m/s", "units")
    n = f["/trajectory/t"].shape[0]
    check(f["/trajectory/club_head"].shape == (n, 3) and f["/trajectory/q"].shape == (n, 6), "trajectory shapes")
    # row-major: /input/touches/targets row 0 is touch I1's point
    check(np.allclose(f["/input/touches/targets"][0], [300, 850, 650]), "targets row-major")
    check(f["/identify"].attrs["converged"] == 1, "converged attr")
    # the speed (from the joint rates through the Jacobian) agrees with central differences of the
    # path to their chord error, where the club head moves fast
    p, t = f["/trajectory/club_head"][()], f["/trajectory/t"][()]
    speed = f["/trajectory/speed"][()]
    fast = [k for k in range(1, n - 1) if speed[k] > 10]
    cd = [np.linalg.norm(p[k + 1] - p[k - 1]) / (t[k + 1] - t[k - 1]) / 1000 for k in fast]
    check(len(fast) > 10 and max(abs(c / speed[k] - 1) for c, k in zip(cd, fast)) < 0.02,
          "speed against central differences of the path")

# h5dump reads it (when installed)
if shutil.which("h5dump"):
    p = subprocess.run(["h5dump", "-a", "/input/sensor_plugin", demo], capture_output=True, text=True)
    check(p.returncode == 0 and "gyro_adc" in p.stdout, f"h5dump: {p.stdout[-300:]} {p.stderr[-300:]}")

# the demo's calibration (lengths + joint offsets 1-5 on C1..C12) is honest: every calibrated length
# within 3 sigma of the truth, nothing on a bound, and the summary says so
demo2 = os.path.join(TMP, "demo2.h5")
rc, so, se = run("run", "configs/demo.json", "-o", demo2)
check(rc == 0, f"demo2 rc {rc}: {se}")
if rc == 0:
    with h5py.File(demo2, "r") as f:
        names = list(f["calibrate/names"].asstr()[()])
        values, sigma = f["calibrate/values"][()], f["calibrate/sigma"][()]
        joints = ["waist_rotation", "shoulder_abduction", "shoulder_flexion", "elbow_flexion", "wrist_hinge", "club_roll"]
        gyros = ["g1_waist", "g2_upper_arm_x1", "g3_upper_arm_z1", "g4_forearm", "g5_club_axis", "g6_club_z4"]
        check(names[5:] == [f"zero_{j}" for j in joints] + [f"gyro_scale_{g}" for g in gyros]
              + [f"gyro_tilt1_{g}" for g in gyros[1:]] + [f"gyro_tilt2_{g}" for g in gyros[1:]], f"demo sensors {names}")
        check(list(f["calibrate/sensor_unobserved"].asstr()[()]) == ["gyro_tilt1_g1_waist", "gyro_tilt2_g1_waist"],
              "demo: the waist gyro's tilts are not observed")
        check(f["calibrate/sensor_parameters"].shape == (30,), "sensor_parameters: zero posture, gains, biases, tilts")
        t = truth("s02")
        for n, v, sg in zip(names[:5], values[:5], sigma[:5]):
            check(abs(v - t[n]) < 3 * sg and sg < 40, f"demo {n}: error {v - t[n]:.3f} mm, sigma {sg:.3f}")
        check(list(f["calibrate/at_bound"][()]) == [0] * len(names) and f["calibrate"].attrs["any_at_bound"] == 0,
              "demo at_bound")
        check(f["identify/at_bound"].shape == (5,), "identify/at_bound")
    check("consistent (every error within 3 σ)" in so.split("calibrate (")[1] and "AT BOUND" not in so,
          f"demo consistency line:\n{so}")
# lengths only on four touches (the old demo): forearm ends on its 180 mm lower bound; run and inspect say so
atb = os.path.join(TMP, "at_bound.h5")
rc, so, se = run("run", "configs/demo.json", "-o", atb, "--set", '/calibrate={"touches":["C1","C2","C3","C4"]}')
check(rc == 0 and "AT BOUND (lower; σ not valid)" in so and "NOT consistent" in so, f"at bound run: {rc} {so} {se}")
if rc == 0:
    with h5py.File(atb, "r") as f:
        names = list(f["calibrate/names"].asstr()[()])
        ab = list(f["calibrate/at_bound"][()])
        check(ab[names.index("forearm")] == -1 and sum(abs(x) for x in ab) == 1 and f["calibrate"].attrs["any_at_bound"] == 1,
              f"at_bound {names} {ab}")
    rc, so, se = run("inspect", atb)
    check(rc == 0 and [l for l in so.splitlines() if "AT BOUND" in l and "forearm" in l], f"inspect at bound: {so}")

# --- dh12 on a perfect recording (virtual_subject): identified lengths equal the truth
dh12 = os.path.join(TMP, "dh12.h5")
rc, so, se = run("run", "configs/dh12.json", "-o", dh12)
check(rc == 0 and "identify (ceres_lm, converged)" in so and "calibrate (ceres_lm, converged)" in so, f"dh12: {rc} {so} {se}")
if rc == 0:
    with h5py.File(dh12, "r") as f:
        check(f["model"].attrs["name"] == "dh12", "dh12 model")
        names = list(f["identify/names"].asstr()[()])
        check(len(names) == 5, f"dh12 names {names}")
        for stage in ["identify", "calibrate"]:
            err = np.abs(f[f"{stage}/values"][()] - f[f"{stage}/truth"][()])
            check(np.all(err < 1e-3), f"dh12 {stage}: errors {err} mm")

# --- kincal's own reader: inspect, check
rc, so, se = run("inspect", demo)
check(rc == 0 and "calibrate: solver ceres_lm" in so and "trajectory: swing swing1" in so, f"inspect: {rc} {so} {se}")
rc, so, se = run("check", demo, "--against", demo)
check(rc == 0 and "1 compared, 0 differ" in so, f"check self: {rc} {so}")
other = os.path.join(TMP, "other.h5")
run("run", "configs/demo.json", "-o", other, "--set", "/calibrate/touches=" + json.dumps([f"C{k}" for k in range(1, 12)]))
rc, so, se = run("check", other, "--against", demo)
check(rc == 1 and "/calibrate/values[shoulder_height]" in so and "1 differ" in so, f"check differs: {rc} {so[:2000]}")

# --- error cases, exact messages
rc, so, se = run("run", "configs/demo.json", "-o", demo)
check(rc == 2 and se == f"kincal run: {demo}: exists already; expected a new file (hint: --force to overwrite)\n",
      f"no --force: {rc} {se!r}")
bad = os.path.join(TMP, "bad.json")
with open(bad, "w") as f:
    json.dump({
        "model": {"plugin": "dh7"},
        "sensor": {"plugin": "gyro_adc", "session": "data/samples/s01/session.json"},
        "solver": {"plugin": "ceres_lm", "options": {"max_iterations": "many"}},
        "identify": {"method": "drect", "touches": ["I1", "I2"], "colour": 1},
        "calibrate": {"min_touches": 2.5},
        "trajectory": {"impact": "nearest"},
    }, f)
rc, so, se = run("run", bad, "-o", os.path.join(TMP, "bad.h5"))
expected = f"""kincal run: {bad}: 6 problems:
  /model/plugin: unknown model plugin "dh7"; known: dh11, dh12, dh4, dh6, dh_table
  /identify/colour: unknown key; known: method, touches, free, stages, passes, max_passes, pass_tolerance_mm, initial, prior, noise, loss, loss_scale
  /identify/method: unknown method "drect"; expected direct, staged
  /calibrate/min_touches: expected an integer in 1..1000000, got 2.5
  /trajectory/impact: unknown impact rule "nearest"; expected auto, ball, marker
  /solver/options/max_iterations: expected an integer in 1..1000000, got "many"
"""
check(rc == 2 and se == expected, f"bad config: {rc}\n{se}")
rc, so, se = run("run", "configs/demo.json", "-o", os.path.join(TMP, "names.h5"), "--set",
                 '/calibrate/free=["forarm","club"]', "--set", '/calibrate/touches=["C1","C19"]', "--set",
                 "/trajectory/swing=swing2")
expected = """kincal run: configs/demo.json: 3 problems:
  /calibrate/free/0: unknown parameter "forarm"; known: shoulder_height (d1), shoulder_offset (a1), upper_arm (a3), forearm (a4), club (d6)
  /calibrate/touches/1: unknown touch "C19"; known: I1, I2, C1, C2, C3, C4, C5, C6, C7, C8, C9, C10, C11, C12
  /trajectory/swing: unknown swing "swing2"; known: swing1
"""
check(rc == 2 and se == expected, f"names: {rc}\n{se}")
rc, so, se = run("run", "configs/demo.json", "-o", os.path.join(TMP, "x.h5"), "--set", "/output=3")
check(rc == 2 and se == "kincal run: configs/demo.json: /output: expected a string, got 3\n", f"output type: {se!r}")
# a failed run leaves no file (and no temporary)
failed = os.path.join(TMP, "failed.h5")
rc, so, se = run("run", "configs/demo.json", "-o", failed, "--set", "/trajectory/impact=marker")
check(rc == 2 and not os.path.exists(failed) and not os.path.exists(failed + ".tmp"), f"failed run: {rc} {se}")
# not identifiable: exit 3, no file
rc, so, se = run("run", "configs/demo.json", "-o", failed, "--set", '/identify/touches=["I1"]', "--set",
                 "/identify/prior/enabled=false")
check(rc == 3 and not os.path.exists(failed), f"not identifiable: {rc} {se}")

# --- the other configs
for cfg in ["configs/staged.json", "configs/eiv.json"]:
    rc, so, se = run("run", cfg, "-o", os.path.join(TMP, os.path.basename(cfg) + ".h5"))
    check(rc == 0 and "converged" in so and "miss at the ball" in so, f"{cfg}: {rc} {se}")
cmp_out = os.path.join(TMP, "compare.h5")
rc, so, se = run("compare", "configs/compare.json", "--solvers",
                 'ceres_lm,nlopt_simplex,linear_qr,ceres_lm@{"strategy":"dogleg"}', "-o", cmp_out)
check(rc == 0 and "linear_qr" in so and "final cost" in so, f"compare: {rc} {so} {se}")
if rc == 0:
    with h5py.File(cmp_out, "r") as f:
        v = f["/compare/values"][()]
        check(v.shape == (4, 5) and np.allclose(v, v[2], rtol=0, atol=1e-3), f"compare values agree with linear_qr: {v}")

# --- batch: the goldens, and a broken session failing alone
bdir = os.path.join(TMP, "batch")
rc, so, se = run("batch", "data/samples", "--config", "configs/batch.json", "-o", bdir, "-j", "2")
check(rc == 0 and "3 ok" in so and "[3/3]" in se, f"batch: {rc} {so} {se}")
rc, so, se = run("check", bdir, "--against", "tests/golden")
check(rc == 0 and "4 compared, 0 differ" in so, f"goldens: {rc} {so}")
broken = os.path.join(TMP, "broken_ds")
os.makedirs(broken)
shutil.copytree("data/samples/s01", os.path.join(broken, "s01"))
os.makedirs(os.path.join(broken, "s99"))
with open(os.path.join(broken, "s99", "session.json"), "w") as f:
    f.write("{ not json")
rc, so, se = run("batch", broken, "--config", "configs/batch.json", "-o", os.path.join(TMP, "bb"))
check(rc == 2 and "1 ok, 1 failed" in so and "s99: error" in so, f"broken batch: {rc} {so} {se}")
with open(os.path.join(TMP, "bb", "summary.csv")) as f:
    rows = {r["session"]: r for r in csv.DictReader(f)}
check(rows["s01"]["status"] == "ok" and rows["s99"]["status"] == "error" and "not valid JSON" in rows["s99"]["message"],
      f"summary rows {rows}")
check(os.path.exists(os.path.join(TMP, "bb", "s01.h5")) and not os.path.exists(os.path.join(TMP, "bb", "s99.h5")),
      "broken batch files")

shutil.rmtree(TMP)
if failures:
    print(f"{len(failures)} failures")
    sys.exit(1)
print("all passed")
