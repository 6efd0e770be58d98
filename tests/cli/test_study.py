#!/usr/bin/env python3
"""kincal study end to end: the smoke study (configs/study_smoke.json) through the command line, its
table, JSON and HDF5 read back with h5py; one trial checked against `kincal simulate` + `kincal run`
on the same subject; the Cramér–Rao bound against the calibration's own sigma; determinism (two
runs, -j 1 and -j 2, and one cell rerun alone); a failing trial that is not fatal; the config errors
with their JSON pointers. Run by ctest from the source folder with Debian's python3:
test_study.py KINCAL SOURCE_DIR."""
import json
import math
import os
import sys

import h5py
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import clitest  # noqa: E402
from clitest import check, finish, text  # noqa: E402

TMP = clitest.scratch("kincal_test_study_")
# The study's private session folders go under $TMPDIR: one of our own, to see that they are removed.
STUDY_TMP = os.path.join(TMP, "tmpdir")
os.makedirs(STUDY_TMP)
ENV = dict(os.environ, TMPDIR=STUDY_TMP)


def run(*args):
    return clitest.run(*args, env=ENV)


def write_json(name, doc):
    path = os.path.join(TMP, name)
    with open(path, "w") as f:
        json.dump(doc, f)
    return path


NAMES = ["shoulder_height", "shoulder_offset", "upper_arm", "forearm", "club"]
DEFAULTS = [1450, 230, 330, 340, 820]  # dh6's defaults, the thesis subject
CELLS = ["ideal.thesis_rig", "mems_consumer.thesis_rig"]

# --- the smoke study: table, files
out1 = os.path.join(TMP, "smoke1.h5")
rc, so, se = run("study", "configs/study_smoke.json", "-o", out1)
check(rc == 0, f"smoke study rc {rc}: {se}")
lines = so.splitlines()
check(all(len(l) <= 120 for l in lines), f"table wider than 120 columns:\n{so}")
header = [l for l in lines if l.startswith("cell ")]
check(len(header) == 1 and header[0].split() == ["cell", "ok", "fail", "bnd", "link", "cover", "sh", "so", "ua", "f", "c",
                                                 "RMS/CRLB", "miss", "max", "|dv|"], f"table header: {header}")
ball = [l for l in lines if l.startswith("at the ball ")]
check(len(ball) == 1 and ball[0].split() == ["at", "the", "ball", "sdmiss", "across", "bcov", "sdv", "vcov", "tfail"],
      f"error-at-the-ball header: {ball}")
# The first table (the lengths) and the second (the error at the ball) each have a row per cell.
first = lines[:next((i for i, l in enumerate(lines) if l.startswith("at the ball ")), len(lines))]
rows = {l.split()[0]: l.split() for l in first if l.split() and l.split()[0] in CELLS}
ball_rows = {l.split()[0]: l.split() for l in lines[len(first):] if l.split() and l.split()[0] in CELLS}
check(sorted(ball_rows) == sorted(CELLS), f"error-at-the-ball rows: {so}")
check(sorted(rows) == sorted(CELLS), f"table rows: {so}")
check(f"wrote {out1}" in so and "2 cells x 2 subjects, seed 2026, model dh6, errors after calibrate" in so, so)
check(os.listdir(STUDY_TMP) == [], f"temporary session folders left behind: {os.listdir(STUDY_TMP)}")

# The HDF5 layout.
with open("configs/study_smoke.json") as f:
    smoke_doc = json.load(f)
PER_TRIAL = {"seed": ("1", (2,)), "scale": ("1", (2,)), "stature_mm": ("mm", (2,)), "truth_lengths": ("mm", (2, 5)),
             "identify_error": ("mm", (2, 5)), "identify_sigma": ("mm", (2, 5)), "calibrate_error": ("mm", (2, 5)),
             "calibrate_sigma": ("mm", (2, 5)), "crlb_sigma": ("mm", (2, 5)), "covered": ("1", (2, 5)),
             "miss_mm": ("mm", (2,)), "truth_miss_mm": ("mm", (2,)), "impact_speed": ("m/s", (2,)),
             "truth_impact_speed": ("m/s", (2,)), "speed_error": ("m/s", (2,)), "path_rms_error_mm": ("mm", (2,)),
             "converged": ("1", (2,)), "at_bound": ("1", (2,)), "chi2": ("1", (2,)),
             "residual_rms_mm": ("mm", (2,)), "seconds": ("s", (2,))}
SUMMARY = ["index", "profile", "protocol", "noise_level", "trials", "ok", "failed", "not_converged", "trajectory_failed", "at_bound",
           "mean_link_error_mm", "median_link_error_mm", "rms_error_mm", "crlb_rms_mm", "rms_over_crlb", "identify_rms_error_mm", "coverage",
           "identify_coverage", "mean_miss_mm", "max_miss_mm", "mean_abs_speed_error_mps"]
trial_check = None
with h5py.File(out1, "r") as f:
    for a in ["seed", "kincal_version", "study", "run_config", "subjects", "model"]:
        check(a in f.attrs, f"root attribute {a} missing")
    check(int(f.attrs["seed"]) == 2026 and int(f.attrs["subjects"]) == 2, "root seed / subjects")
    check(json.loads(f.attrs["study"]) == smoke_doc, "the study config as JSON text")
    check(json.loads(f.attrs["run_config"])["sensor"]["plugin"] == "gyro_adc", "the run config as JSON text")
    check([text(n) for n in f["length_names"][()]] == NAMES, "length names")
    check(sorted(f["cells"].keys()) == sorted(CELLS), f"cells {list(f['cells'].keys())}")
    for cell in CELLS:
        g = f["cells"][cell]
        for name, (units, shape) in PER_TRIAL.items():
            check(name in g and g[name].shape == shape and g[name].attrs["units"] == units,
                  f"{cell}/{name}: {g[name].shape if name in g else 'missing'}")
        for name in ["status", "messages", "subject"]:
            check(name in g and g[name].shape == (2,), f"{cell}/{name}")
        for a in SUMMARY:
            check(a in g.attrs, f"{cell}: summary attribute {a} missing")
        # Trials may fail (the pipeline refuses what it cannot determine): counted, not fatal. The
        # table's row says what the file says.
        status = [text(x) for x in g["status"][()]]
        ok = g["converged"][()] == 1
        check(g.attrs["trials"] == 2 and g.attrs["ok"] == sum(ok) == status.count("ok") and
              g.attrs["failed"] == status.count("failed") and g.attrs["not_converged"] == status.count("not converged"),
              f"{cell}: counts {status}")
        check(g.attrs["ok"] >= 1, f"{cell}: no trial ran through: {[text(m) for m in g['messages'][()]]}")
        # A failed trial says why; so does an ok one whose trajectory the run fails (not at the ball).
        messages = [text(m) for m in g["messages"][()]]
        for k, st in enumerate(status):
            check((st == "failed") == (messages[k] != "" and not messages[k].startswith("trajectory failed: ")),
                  f"{cell} trial {k}: status {st}, message {messages[k]}")
        check(g.attrs["trajectory_failed"] == sum(m.startswith("trajectory failed: ") for m in messages),
              f"{cell}: trajectory_failed {g.attrs['trajectory_failed']}")
        row = rows.get(cell, [""] * 4)
        check(row[1:4] == [str(g.attrs["ok"]), str(2 - g.attrs["ok"]), str(g.attrs["at_bound"])], f"{cell}: row {row}")
        # Bodies: f in 0.9..1.1, stature = 1772.6 f (1450 / 0.818, the thesis subject's assumed
        # stature), each length f · default · (1 ± a few %).
        scale, truth = g["scale"][()], g["truth_lengths"][()]
        check(np.all((scale >= 0.9) & (scale <= 1.1)), f"{cell}: scale {scale}")
        check(np.allclose(g["stature_mm"][()], 1450 / 0.818 * scale, rtol=1e-12, atol=0), f"{cell}: stature")
        ratio = truth / (np.outer(scale, DEFAULTS))
        check(np.all(np.abs(ratio - 1) < 0.15), f"{cell}: lengths around f x defaults: {ratio}")
        # The summary from the per-trial arrays, over the trials that ran and converged.
        err, sig = g["calibrate_error"][()][ok], g["calibrate_sigma"][()][ok]
        check(math.isclose(g.attrs["mean_link_error_mm"], np.mean(np.mean(np.abs(err), axis=1)), rel_tol=1e-12),
              f"{cell}: mean link error")
        check(np.allclose(g.attrs["rms_error_mm"], np.sqrt(np.mean(err ** 2, axis=0)), rtol=1e-12, atol=0), f"{cell}: RMS")
        check(math.isclose(g.attrs["coverage"], np.mean(np.abs(err) <= 1.96 * sig), rel_tol=1e-12), f"{cell}: coverage")
        check(np.allclose(g.attrs["rms_over_crlb"],
                          g.attrs["rms_error_mm"] / np.sqrt(np.mean(g["crlb_sigma"][()][ok] ** 2, axis=0)), rtol=1e-12, atol=0),
              f"{cell}: RMS/CRLB")
        check(math.isclose(g.attrs["max_miss_mm"], np.max(g["miss_mm"][()][ok]), rel_tol=1e-12), f"{cell}: max miss")
        # The error at the ball: its coverage from the per-trial squared Mahalanobis distances
        # (chi2 with 2 dof at 95 %: 5.991), and the speed's from its errors and sigmas.
        m2 = g["across_mahalanobis2"][()][ok]
        check(np.all(np.isfinite(m2)) and math.isclose(g.attrs["ball_coverage"], np.mean(m2 <= 5.991464547107979),
                                                       rel_tol=1e-12), f"{cell}: ball coverage {m2}")
        dv, sdv = g["speed_error"][()][ok], g["impact_speed_sigma"][()][ok]
        check(math.isclose(g.attrs["speed_coverage"], np.mean(np.abs(dv) <= 1.96 * sdv), rel_tol=1e-12),
              f"{cell}: speed coverage")
        check(np.all(g["miss_sigma_mm"][()][ok] > 0) and np.all(g["across_error_mm"][()][ok] >= 0), f"{cell}: ball sigma")
        # The Cramér–Rao bound at the truth against the calibration's sigma at its estimate: the same
        # noise model and touches at nearby points, so within a few per cent (measured: 1-13 %).
        crlb = g["crlb_sigma"][()][ok]
        check(np.all(np.isfinite(crlb)) and np.all(np.abs(crlb / sig - 1) < 0.3), f"{cell}: CRLB {crlb} vs sigma {sig}")
    ideal, mems = f["cells/ideal.thesis_rig"], f["cells/mems_consumer.thesis_rig"]
    # Ideal sensors: the touches and angles are exact, the calibration recovers the lengths (measured
    # 0.0007 mm mean; estimated against the defaults instead of the truth it would be tens of mm).
    check(ideal.attrs["mean_link_error_mm"] < 0.1, f"ideal link error {ideal.attrs['mean_link_error_mm']}")
    ideal_ok = ideal["converged"][()] == 1
    check(np.all(np.abs(ideal["calibrate_error"][()][ideal_ok]) < 0.05), f"ideal errors {ideal['calibrate_error'][()]}")
    check(np.all(np.abs(ideal["speed_error"][()][ideal_ok]) < 0.05), f"ideal speed errors {ideal['speed_error'][()]}")
    # Consumer MEMS: errors of the order of the reported sigma, not zero (measured 0.99 mm mean on
    # the smoke study's one MEMS subject that ran, |error|/sigma 0.29 on average), far above the
    # ideal sensors'.
    check(0.3 < mems.attrs["mean_link_error_mm"] < 60, f"mems link error {mems.attrs['mean_link_error_mm']}")
    mems_ok = mems["converged"][()] == 1
    z = np.abs(mems["calibrate_error"][()][mems_ok] / mems["calibrate_sigma"][()][mems_ok])
    check(0.1 < z.mean() < 2.0, f"mems |error|/sigma {z.mean()}")
    # The trial to redo by hand: the first MEMS trial that ran through.
    k = int(np.argmax(mems["converged"][()] == 1))
    trial_check = {"subject": json.loads(text(mems["subject"][k])), "stature": float(mems["stature_mm"][k]),
                   "error": mems["calibrate_error"][k], "identify_error": mems["identify_error"][k],
                   "sigma": mems["calibrate_sigma"][k], "miss": float(mems["miss_mm"][k]),
                   "speed_error": float(mems["speed_error"][k]), "seed": int(mems["seed"][k])}

# --- one trial against kincal simulate + kincal run on the same subject
if trial_check:
    subject = trial_check["subject"]
    check(subject["seed"] == trial_check["seed"] and subject["profile"] == "mems_consumer", f"subject {subject}")
    sim_cfg = write_json("one_subject.json", {"sensor": {"plugin": "virtual_subject"}, "subjects": [subject]})
    ds = os.path.join(TMP, "one_ds")
    rc, so, se = run("simulate", sim_cfg, "-o", ds)
    check(rc == 0, f"simulate one subject: {rc} {se}")
    protocol = smoke_doc["protocols"]["thesis_rig"]
    one = os.path.join(TMP, "one.h5")
    rc, so, se = run("run", "configs/demo.json", "-o", one,
                     "--set", f"/sensor/session={ds}/{subject['id']}/session.json",
                     "--set", f"/identify/prior/stature_mm={trial_check['stature']!r}",
                     "--set", "/identify/touches=" + json.dumps(protocol["identify"]),
                     "--set", "/calibrate/touches=" + json.dumps(protocol["calibrate"]))
    check(rc == 0, f"run one subject: {rc} {se}")
    if rc == 0:
        with h5py.File(one, "r") as f:
            names = [text(n) for n in f["calibrate/names"][()]]
            err = [f["calibrate/values"][names.index(n)] - f["calibrate/truth"][names.index(n)] for n in NAMES]
            sig = [f["calibrate/sigma"][names.index(n)] for n in NAMES]
            id_names = [text(n) for n in f["identify/names"][()]]
            id_err = [f["identify/values"][id_names.index(n)] - f["identify/truth"][id_names.index(n)] for n in NAMES]
            tr = f["trajectory"].attrs
            check(np.allclose(err, trial_check["error"], rtol=0, atol=1e-9),
                  f"calibrate errors: run {err} vs study {trial_check['error']}")
            check(np.allclose(id_err, trial_check["identify_error"], rtol=0, atol=1e-9),
                  f"identify errors: run {id_err} vs study {trial_check['identify_error']}")
            check(np.allclose(sig, trial_check["sigma"], rtol=1e-12, atol=0), "calibrate sigma")
            check(math.isclose(tr["miss_mm"], trial_check["miss"], rel_tol=1e-12), "miss")
            check(math.isclose(tr["impact_speed_mps"] - tr["truth_impact_speed_mps"], trial_check["speed_error"],
                               rel_tol=1e-9), "speed error")

# --- determinism: a second run (two threads) gives the same datasets; one cell rerun alone too
out2 = os.path.join(TMP, "smoke2.h5")
rc, so, se = run("study", "configs/study_smoke.json", "-o", out2, "-j", "2")
check(rc == 0, f"second run rc {rc}: {se}")


def datasets(path):
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset) and not name.endswith("seconds"):
                out[name] = obj[()]
        f.visititems(visit)
        for g in f["cells"].values():
            for a in SUMMARY:
                out[g.name + "@" + a] = g.attrs[a]
    return out


def same(a, b):
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        return False
    if a.dtype.kind == "f":
        return np.array_equal(a, b, equal_nan=True)
    return np.array_equal(a, b)


if rc == 0:
    d1, d2 = datasets(out1), datasets(out2)
    check(sorted(d1) == sorted(d2), "same objects")
    differ = [k for k in d1 if k in d2 and not same(d1[k], d2[k])]
    check(not differ, f"two runs differ in {differ}")
alone = os.path.join(TMP, "alone.h5")
rc, so, se = run("study", "configs/study_smoke.json", "-o", alone, "--only-cell", "mems_consumer.thesis_rig")
check(rc == 0 and "1 cells x 2 subjects" in so, f"one cell alone: {rc} {so} {se}")
if rc == 0:
    with h5py.File(alone, "r") as a, h5py.File(out1, "r") as f:
        check(list(a["cells"].keys()) == ["mems_consumer.thesis_rig"], "only the cell asked")
        ga, gf = a["cells/mems_consumer.thesis_rig"], f["cells/mems_consumer.thesis_rig"]
        check(ga.attrs["index"] == gf.attrs["index"] == 1, "the cell keeps its index")
        for name in ["seed", "truth_lengths", "calibrate_error", "crlb_sigma", "miss_mm", "status", "messages"]:
            check(same(ga[name][()], gf[name][()]), f"the cell alone differs in {name}")
rc, so, se = run("study", "configs/study_smoke.json", "-o", os.path.join(TMP, "seed.h5"), "--seed", "7",
                 "--only-cell", "ideal.thesis_rig", "--subjects", "1")
check(rc == 0, f"--seed: {rc} {se}")
if rc == 0:
    with h5py.File(os.path.join(TMP, "seed.h5"), "r") as a, h5py.File(out1, "r") as f:
        check(int(a.attrs["seed"]) == 7 and a["cells/ideal.thesis_rig/seed"][0] != f["cells/ideal.thesis_rig/seed"][0],
              "another base seed, other trial seeds")

# --- --json: exactly one object
rc, so, se = run("study", "configs/study_smoke.json", "-o", os.path.join(TMP, "j.h5"), "--json")
check(rc == 0, f"--json rc {rc}: {se}")
try:
    doc = json.loads(so)
    check(doc["seed"] == 2026 and doc["length_names"] == NAMES and [c["name"] for c in doc["cells"]] == CELLS,
          f"json: {so[:300]}")
    for key in ["trials", "ok", "failed", "not_converged", "mean_link_error_mm", "rms_error_mm", "crlb_rms_mm",
                "rms_over_crlb", "coverage", "mean_miss_mm", "max_miss_mm", "mean_abs_speed_error_mps", "failures"]:
        check(key in doc["cells"][0], f"json cell lacks {key}")
    check(set(doc["cells"][0]["rms_error_mm"]) == set(NAMES), "json rms per name")
except (ValueError, KeyError, IndexError) as e:
    check(False, f"--json output: {e}: {so[:300]}")

# --- the result file: never overwritten without --force
rc, so, se = run("study", "configs/study_smoke.json", "-o", out1)
check(rc == 2 and f"{out1}: exists already; expected a new file (hint: --force to overwrite)" in se, f"no --force: {se}")

# --- a trial that throws fails alone (a touch no subject can reach)
with open("configs/study_smoke.json") as f:
    doc = json.load(f)
doc["subjects"] = 1
del doc["profiles"]["mems_consumer"]
good = doc["protocols"]["thesis_rig"]
# Cell 0 with the smoke study's touches is its trial 0 again (ran through there).
doc["protocols"] = {"good": good,
                    "far": {"touches": good["touches"][:13] + [{"id": "C12", "position_mm": [3000, 3000, 3000]}],
                            "identify": good["identify"], "calibrate": good["calibrate"]}}
far = write_json("far.json", doc)
out_far = os.path.join(TMP, "far.h5")
rc, so, se = run("study", far, "-o", out_far)
check(rc == 0 and "cell ideal.far trial 0" in se and "cannot be made by this subject" in se, f"far: {rc} {so} {se}")
with h5py.File(out1, "r") as f:
    smoke_ideal_ok = int(f["cells/ideal.thesis_rig/converged"][0])
if rc == 0:
    with h5py.File(out_far, "r") as f:
        g = f["cells/ideal.far"]
        check(g.attrs["failed"] == 1 and text(g["status"][0]) == "failed" and "C12" in text(g["messages"][0]),
              f"far cell: {text(g['messages'][0])}")
        check(f["cells/ideal.good"].attrs["ok"] == smoke_ideal_ok, "the good cell still ran")
check(os.listdir(STUDY_TMP) == [], f"temporary session folders left behind: {os.listdir(STUDY_TMP)}")

# --- config errors: every problem at once, each with its JSON pointer
bad = write_json("bad.json", {
    "seed": -1, "subjects": 0, "subjectz": 3, "run": {"file": "configs/demo.json"},
    "profiles": {"ideal": {"touches": []}, "mems consumer": {"body": {"lengths_mm": {}}}},
    "protocols": {"p": {"touches": [{"id": "I1", "position_mm": [1, 2]},
                                    {"id": "I1", "position_mm": [0, 0, 0], "time": "soon"}],
                        "identify": ["I1"], "calibrate": ["C99"]}}})
rc, so, se = run("study", bad, "-o", os.path.join(TMP, "bad.h5"))
expected = f"""kincal study: {bad}: 10 problems:
  /subjectz: unknown key; known: schema_version, notes, seed, subjects, run, subject, bodies, profiles, protocols, noise_levels, output
  /seed: expected an integer 0..9200000000000000000, got -1
  /subjects: expected an integer 1..100000, got 0
  /profiles/ideal/touches: set per trial by the study; expected it left out (hint: touches come from /protocols)
  /profiles/mems consumer: expected a plain name (letters, digits, _ and -; cell names join them with '.'), got "mems consumer"
  /profiles/mems consumer/body/lengths_mm: the study draws each trial's body; expected it left out (hint: see /bodies)
  /protocols/p/touches/0/position_mm: expected [x, y, z] (mm, base frame), got [1,2]
  /protocols/p/touches/1/id: duplicate touch id "I1"
  /protocols/p/touches/1/time: expected marker, window or stillness, got "soon"
  /protocols/p/calibrate/0: touch "C99" is not among this protocol's touches
"""
check(rc == 2 and se == expected, f"bad config: {rc}\n{se}")
check(not os.path.exists(os.path.join(TMP, "bad.h5")), "bad config wrote a file")
bad2 = write_json("bad2.json", {
    "seed": 1, "subjects": 1,
    "run": {"model": {"plugin": "dh6"}, "sensor": {"plugin": "gyro_adc"}, "solver": {"plugin": "ceres_lm"},
            "identify": {"method": "drect"}, "calibrate": {"free": ["forarm"]}},
    "profiles": {"ideal": {}},
    "protocols": {"p": {"touches": [{"id": "I1", "position_mm": [300, 800, 700]}], "identify": ["I1"], "calibrate": []}}})
rc, so, se = run("study", bad2, "-o", os.path.join(TMP, "bad2.h5"))
expected = f"""kincal study: {bad2}: 3 problems:
  /protocols/p/calibrate: expected the touch ids of the run's calibrate stage, got none
  /run/identify/method: unknown method "drect"; expected direct, staged
  /run/calibrate/free/0: unknown parameter "forarm"; known: shoulder_height (d1), shoulder_offset (a1), upper_arm (a3), forearm (a4), club (d6)
"""
check(rc == 2 and se == expected, f"bad run config: {rc}\n{se}")
bad3 = write_json("bad3.json", {"seed": 1, "subjects": 1, "run": {"file": "configs/nope.json"}, "profiles": {"ideal": {}},
                                "protocols": {"p": {"touches": [{"id": "I1", "position_mm": [300, 800, 700]}]}}})
rc, so, se = run("study", bad3, "-o", os.path.join(TMP, "bad3.h5"))
check(rc == 2 and se.startswith(f"kincal study: {bad3}: /run/file: configs/nope.json"), f"missing run file: {rc} {se}")
# A subject field the simulator refuses is the study's config at fault: it stops the study, no file.
with open("configs/study_smoke.json") as f:
    doc = json.load(f)
doc["profiles"] = {"bogus": {}}
bogus = write_json("bogus.json", doc)
rc, so, se = run("study", bogus, "-o", os.path.join(TMP, "bogus.h5"))
check(rc == 2 and se.startswith(f"kincal study: {bogus}: cell bogus.thesis_rig trial 0: subject/profile: ") and
      'unknown profile "bogus"' in se, f"bogus profile: {rc} {se}")
check(not os.path.exists(os.path.join(TMP, "bogus.h5")), "a stopped study wrote a file")
rc, so, se = run("study", "configs/study_smoke.json", "-o", os.path.join(TMP, "x.h5"), "--only-cell", "nope")
check(rc == 2 and 'kincal study: --only-cell: no cell "nope"; known: ideal.thesis_rig, mems_consumer.thesis_rig' in se,
      f"--only-cell nope: {rc} {se}")
rc, so, se = run("study", "configs/study_smoke.json", "-o", os.path.join(TMP, "x.h5"), "--subjects", "0")
check(rc == 2 and "--subjects: expected 1..100000, got 0" in se, f"--subjects 0: {rc} {se}")

# Analog gyros clip in every downswing; without a return to the zero posture after the swing the
# repair cannot be made, every run fails its trajectory, and the study keeps those figures out of
# the ball's columns and counts them (tfail), each trial saying why.
with open("configs/study_smoke.json") as f:
    doc = json.load(f)
doc["profiles"] = {"analog_rate_gyro": {}}
clipped = write_json("clipped.json", doc)
out_clipped = os.path.join(TMP, "clipped.h5")
rc, so, se = run("study", clipped, "-o", out_clipped)
check(rc == 0, f"clipped study: {rc} {se}")
row = [l.split() for l in so.splitlines() if l.startswith("analog_rate_gyro.thesis_rig ")]
check(len(row) == 2 and row[1][1:] == ["-", "-", "-", "-", "-", "2"], f"the ball's row: {row}\n{so}")
with h5py.File(out_clipped, "r") as f:
    g = f["cells/analog_rate_gyro.thesis_rig"]
    messages = [text(m) for m in g["messages"][()]]
    check(g.attrs["trajectory_failed"] == 2 and all(
        m.startswith("trajectory failed: ") and "not repaired: no return to the zero posture after the saturated samples"
        in m for m in messages), f"trial messages: {messages}")
    check(all(math.isnan(v) for v in g["miss_mm"][()]), f"no miss from clipped data: {g['miss_mm'][()]}")

finish()
