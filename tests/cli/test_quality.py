"""The quality status, the exports, the provenance and the Python reader, end to end.

The status rules (docs/quality.md) are re-derived here from the numbers in the result file with
numpy and scipy (χ² quantiles), so a wrong rule or threshold in core/src/status.cpp fails."""
import csv
import hashlib
import json
import os
import re
import subprocess
import sys

import h5py
import numpy as np
import scipy.io
from scipy.stats import chi2 as chi2_dist

from clitest import KINCAL, SOURCE, check, finish, run, scratch, text

sys.path.insert(0, os.path.join(SOURCE, "python"))
import kincal  # noqa: E402

TMP = scratch("kincal_quality_")


def strings(ds):
    return [text(x) for x in ds[()]]


def expected_estimate_reasons(g, lengths):
    """The rules on one estimate group, as (level, text) in the order status.cpp applies them."""
    names = strings(g["names"])
    values, sigma = g["values"][()], g["sigma"][()]
    out = []
    if not g.attrs["converged"]:
        out.append(("failed", "the solve did not converge: " + text(g.attrs["termination"])))
    bound = g["at_bound"][()] if "at_bound" in g else np.zeros(len(names))
    for i, n in enumerate(names):
        if bound[i] != 0:
            side = "lower" if bound[i] < 0 else "upper"
            out.append(("warning", f"{n} ended on its {side} bound"))
    for i, n in enumerate(names):
        if n in lengths and np.isfinite(sigma[i]) and sigma[i] / abs(values[i]) > 0.10:
            out.append(("warning", f"{n} = "))
    c = g["correlation"][()]
    pairs = sorted(((abs(c[i, j]), names[i], names[j]) for i in range(len(names)) for j in range(i + 1, len(names))
                    if abs(c[i, j]) > 0.95), reverse=True)
    for _, a, b in pairs[:3]:
        out.append(("warning", f"{a} and {b} are correlated at"))
    if len(pairs) > 3:
        out.append(("warning", f"{len(pairs) - 3} more pairs"))
    dof = int(g.attrs["equations"] - g.attrs["unknowns"])
    x2 = float(g.attrs["chi2"])
    if g.attrs["noise_model_known"] and x2 >= 0 and dof > 0:
        lo, hi = chi2_dist.ppf([0.001, 0.999], dof)
        if x2 > hi:
            out.append(("warning", f"chi2 {x2:.2f} above its 99.8 % interval {lo:.2f}..{hi:.2f} for {dof} degrees of freedom"))
        elif x2 < lo:
            out.append(("warning", f"chi2 {x2:.2f} below its 99.8 % interval {lo:.2f}..{hi:.2f} for {dof} degrees of freedom"))
    return out


def check_status_against_rules(path, label):
    """The stored /status equals the rules applied to the file's own numbers."""
    with h5py.File(path, "r") as f:
        st = f["status"]
        lengths = strings(f["model/parameter_names"])
        stages = strings(st["stages"])
        reasons = list(zip(strings(st["reason_stage"]), strings(st["reason_level"]), strings(st["reasons"])))
        for stage in ("identify", "calibrate"):
            if stage not in f:
                continue
            want = expected_estimate_reasons(f[stage], lengths)
            got = [(lv, tx) for s, lv, tx in reasons if s == stage]
            check(len(got) == len(want) and all(g[0] == w[0] and g[1].startswith(w[1]) for g, w in zip(got, want)),
                  f"{label} {stage}: reasons {got} vs the rules {want}")
        if "trajectory" in f:
            tr = f["trajectory"]
            sat = tr["saturated"][()] if "saturated" in tr else np.zeros(len(tr["t"]), dtype=int)
            impact = int(tr.attrs["impact_index"])
            before = int(np.sum(sat[: impact + 1]))
            got = [(lv, tx) for s, lv, tx in reasons if s == "trajectory"]
            if before:
                check(got and got[0] == ("failed", f"{before} of the {impact + 1} samples up to impact are saturated: the "
                                         "gyro rates were clipped, so the angles, the path, the miss and the impact "
                                         "speed are computed from saturated data and cannot be trusted (not repaired: "
                                         "no return to the zero posture after the saturated samples (session.json "
                                         "zero_returns; the protocol's return after the swing) to tell how far the "
                                         "gyros turned)"),
                      f"{label}: trajectory reason {got}")
            else:
                check(not [g for g in got if g[0] == "failed"], f"{label}: no trajectory failure expected: {got}")
            check(int(st.attrs["saturated_before_impact"]) == before, f"{label}: saturated_before_impact")
        levels = {"ok": 0, "warning": 1, "failed": 2}
        worst = max([levels[lv] for _, lv, _ in reasons], default=0)
        check(text(st.attrs["status"]) == ["ok", "warning", "failed"][worst], f"{label}: status is the worst reason")
        for s, ss in zip(stages, strings(st["stage_status"])):
            w = max([levels[lv] for st_, lv, _ in reasons if st_ == s], default=0)
            check(ss == ["ok", "warning", "failed"][w], f"{label}: stage {s} status {ss}")
        return text(st.attrs["status"]), reasons


# --- the demo: its status, printed and stored --------------------------------------------------
demo = os.path.join(TMP, "demo.h5")
rc, so, se = run("run", "configs/demo.json", "-o", demo)
check(rc == 0, f"demo run: {rc} {se}")
status, reasons = check_status_against_rules(demo, "demo")
line = next((l for l in so.splitlines() if l.startswith("status: ")), "")
with h5py.File(demo, "r") as f:
    stage_list = ", ".join(f"{s} {x}" for s, x in zip(strings(f["status/stages"]), strings(f["status/stage_status"])))
check(line == f"status: {status} ({stage_list})", f"printed status line {line!r}")
for s, lv, tx in reasons:
    check(f"  {'FAILED' if lv == 'failed' else 'WARNING'} {s}: {tx}" in so, f"printed reason {tx}")
# On s02 every stage is ok with the demo's sensor priors: the calibration's χ² is inside its interval
# (README, docs/quality.md); the rules were worked out again above from the file's own numbers.
check(status == "ok" and reasons == [], f"demo status {status} {reasons}")
rc, so, se = run("inspect", demo)
check(rc == 0 and f"status: {status} ({stage_list})" in so and "calibrate: chi2 " in so, f"inspect: {so}")

# --- s01: analog gyros saturate before impact: failed ------------------------------------------
s01 = os.path.join(TMP, "s01.h5")
rc, so, se = run("run", "configs/demo.json", "--set", "/sensor/session=data/samples/s01/session.json", "-o", s01)
check(rc == 4 and "kincal run: the run's quality status is failed (the result is written); --fail-on failed" in se,
      f"s01 run: {rc} {se}")
status, reasons = check_status_against_rules(s01, "s01")
check(status == "failed" and "FAILED trajectory: " in so, f"s01 status {status}: {so[-800:]}")
rc, so, se = run("inspect", s01)
check("status: failed" in so and "sensor flags:" in so and "saturated: channel" in so, f"inspect s01: {so}")

# --- identify --json: two touches, forearm on its bound -----------------------------------------
with h5py.File(demo, "r") as f:
    ids = strings(f["input/touches/ids"])
    targets, q = f["input/touches/targets"][()], f["input/touches/q"][()]
touches = os.path.join(TMP, "two.json")
with open(touches, "w") as f:
    json.dump({"touches": [{"id": ids[i], "target": targets[i].tolist(), "q": q[i].tolist()} for i in (0, 1)]}, f)
rc, so, se = run("identify", "--model", "dh6", "--touches", touches, "--json")
j = json.loads(so) if so.strip().startswith("{") else {}
bound = [n for n, b in j.get("at_bound", {}).items() if b != "no"]
check(rc == 0 and bound and j["status"] == "warning", f"identify two touches: {rc} {so} {se}")
for n in bound:
    check(any(r.startswith(f"warning: {n} ended on its {j['at_bound'][n]} bound (") for r in j["reasons"]),
          f"identify reasons name {n}: {j.get('reasons')}")
check("chi2" in j and "chi2_interval" in j and j["dof"] == 1, f"identify chi2 keys: {j}")

# --- batch: the quality columns and --fail-on ----------------------------------------------------
bdir = os.path.join(TMP, "batch")
rc, so, se = run("batch", "data/samples", "--config", "configs/batch.json", "-o", bdir, "-j", "2", "--fail-on", "warning")
with open(os.path.join(bdir, "summary.csv")) as f:
    rows = {r["session"]: r for r in csv.DictReader(f)}
quality = {}
for name, r in rows.items():
    st, rs = check_status_against_rules(os.path.join(bdir, r["result"]), f"batch {name}")
    quality[name] = st
    check(r["quality"] == st and r["quality_reasons"] == "; ".join(f"{a}: {b}: {c}" for a, b, c in rs),
          f"summary.csv quality of {name}: {r['quality']} {r['quality_reasons']!r}")
    with h5py.File(os.path.join(bdir, r["result"]), "r") as f:
        sat = int(f["status"].attrs["saturated_touch_samples"] + f["status"].attrs["saturated_swing_samples"])
        chi2c = f["status"].attrs["chi2_dof_calibrate"]
    check(int(r["saturated_samples"]) == sat and abs(float(r["chi2_dof_calibrate"]) - chi2c) < 1e-9 * abs(chi2c),
          f"summary.csv counts of {name}")
counts = {q: list(quality.values()).count(q) for q in ("ok", "warning", "failed")}
check(f"quality: {counts['ok']} ok, {counts['warning']} warning, {counts['failed']} failed (--fail-on warning)" in so,
      f"batch quality line: {so}")
check(rc == (1 if counts["ok"] < len(quality) else 0), f"batch --fail-on warning exit {rc}: {so} {se}")
with h5py.File(os.path.join(bdir, "summary.h5"), "r") as f:
    check(strings(f["summary/quality"]) == [quality[s] for s in strings(f["summary/sessions"])], "summary.h5 quality")
rc, so, se = run("batch", "data/samples", "--config", "configs/batch.json", "-o", bdir, "--force", "--fail-on", "failed")
check(rc == (1 if counts["failed"] else 0), f"--fail-on failed: {rc}")
# gyro_adc on the analog sessions: s01 and s03 saturate before impact, so --fail-on failed fails
gdir = os.path.join(TMP, "batch_adc")
rc, so, se = run("batch", "data/samples", "--config", "configs/demo.json", "-o", gdir, "--fail-on", "failed")
with open(os.path.join(gdir, "summary.csv")) as f:
    q_adc = {r["session"]: r["quality"] for r in csv.DictReader(f)}
check(rc == 1 and q_adc["s01"] == "failed" and q_adc["s03"] == "failed" and q_adc["s02"] != "failed",
      f"gyro_adc batch --fail-on failed: {rc} {q_adc} {so}")
rc, so, se = run("batch", "data/samples", "--config", "configs/batch.json", "-o", bdir, "--force")
check(rc == 0 and "quality: " in so, f"batch without --fail-on: {rc}")

# --- provenance ---------------------------------------------------------------------------------
with h5py.File(demo, "r") as f:
    p = f["provenance"]
    commit = text(p.attrs["git_commit"])
    check(re.fullmatch(r"[0-9a-f]{40}|unknown", commit) is not None, f"git_commit {commit}")
    check(int(p.attrs["git_dirty"]) in (-1, 0, 1), "git_dirty")
    check(text(p.attrs["command_line"]).endswith("run configs/demo.json -o " + demo), f"command line {p.attrs['command_line']}")
    libs = text(p.attrs["library_versions"])
    for lib in ("Ceres 2.", "Eigen 3.", "HDF5 1.", "NLopt 2.", "Boost 1.", "matio 1."):
        check(lib in libs, f"library versions {libs}: {lib}")
    for file, digest in zip(strings(p["plugin_files"]), strings(p["plugin_sha256"])):
        with open(file, "rb") as g:
            check(hashlib.sha256(g.read()).hexdigest() == digest, f"plugin digest {file}")
    check(sorted(strings(p["plugin_kinds"])) == ["model", "sensor", "solver"], "the three plugins")
    check(text(f.attrs["frame"]).startswith("base frame: the foot/floor frame, z up, +y forward"), "frame")
    units = json.loads(text(f.attrs["attribute_units"]))
    check(units["/trajectory"]["miss_mm"] == "mm" and units["/trajectory"]["impact_speed_mps"] == "m/s", "attribute units")
    cal_units = strings(f["calibrate/units"])
    names = strings(f["calibrate/names"])
    check(len(cal_units) == len(names) and cal_units[names.index("club")] == "mm" and
          cal_units[names.index("gyro_scale_g1_waist")] == "1" and cal_units[names.index("zero_waist_rotation")] == "rad",
          f"per-element units {list(zip(names, cal_units))}")
    check(strings(f["trajectory/club_head_columns"]) == ["x", "y", "z"] and
          strings(f["trajectory/q_columns"]) == strings(f["input/joint_names"]), "column labels")
    files_abs = strings(f["input/files_absolute"])
    check(all(os.path.isabs(x) and os.path.exists(x) for x in files_abs) and len(files_abs) == len(f["input/files"]),
          f"absolute input paths {files_abs}")

# --- the Python reader ---------------------------------------------------------------------------
r = kincal.load(demo)
check(r.status == status_demo if (status_demo := text(h5py.File(demo, "r")["status"].attrs["status"])) else False,
      "reader status")
ch = r["trajectory"]["club_head"]
check(isinstance(ch, kincal.Array) and ch.units == "mm" and ch.shape[1] == 3, f"reader club_head {type(ch)} {ch.units}")
check(r["trajectory"]["speed"].units == "m/s" and isinstance(r["input"].attrs["session"], str), "reader units / str")
check(r["calibrate"]["names"][0] == "shoulder_height" and isinstance(r["calibrate"]["names"][0], str), "reader strings")
tab = r["calibrate"].table()
with h5py.File(demo, "r") as f:
    k = strings(f["calibrate/names"]).index("club")
    check(tab["club"] == (f["calibrate/values"][k], f["calibrate/sigma"][k], "mm"), f"reader table {tab['club']}")
with h5py.File(demo, "r") as f:
    file_reasons = strings(f["status/reasons"]) if "status/reasons" in f else []
check(len(r.reasons) == len(file_reasons) and all(x.count(": ") >= 2 for x in r.reasons), f"reader reasons {r.reasons}")
# pip-installable from the repository (no network: no build isolation, no index)
target = os.path.join(TMP, "site")
src_copy = os.path.join(TMP, "python_src")
subprocess.run(["cp", "-r", os.path.join(SOURCE, "python"), src_copy], check=True)
p = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation", "--no-index",
                    "--target", target, src_copy], capture_output=True, text=True)
check(p.returncode == 0 and os.path.exists(os.path.join(target, "kincal", "__init__.py")), f"pip install: {p.stderr[-400:]}")
p = subprocess.run([sys.executable, "-c", f"import sys; sys.path.insert(0, {target!r}); import kincal; "
                    f"print(kincal.__file__, kincal.load({demo!r}).status)"], capture_output=True, text=True)
check(p.returncode == 0 and p.stdout.startswith(target) and p.stdout.split()[-1] == status_demo, f"installed reader: {p.stdout} {p.stderr}")

# --- exports ---------------------------------------------------------------------------------------
with h5py.File(demo, "r") as f:
    t_h5, ch_h5, sp_h5 = f["trajectory/t"][()], f["trajectory/club_head"][()], f["trajectory/speed"][()]
    cal_names, cal_values, cal_sigma = strings(f["calibrate/names"]), f["calibrate/values"][()], f["calibrate/sigma"][()]
    tq = f["input/touches/q"][()]
csvdir = os.path.join(TMP, "csv")
rc, so, se = run("export", demo, "--format", "csv", "-o", csvdir)
check(rc == 0 and so.strip() == f"wrote {csvdir}", f"export csv: {rc} {so} {se}")
with open(os.path.join(csvdir, "trajectory.csv")) as f:
    head = f.readline().strip()
    data = np.loadtxt(f, delimiter=",")
check(head.startswith("t_s,x_mm,y_mm,z_mm,speed_m/s"), f"trajectory.csv header {head}")
check(data.shape[0] == len(t_h5) and np.array_equal(data[:, 0], t_h5) and np.array_equal(data[:, 1:4], ch_h5) and
      np.array_equal(data[:, 4], sp_h5), "trajectory.csv equals the HDF5 bit for bit (%.17g)")
with open(os.path.join(csvdir, "estimates.csv")) as f:
    est = [r for r in csv.DictReader(f) if r["stage"] == "calibrate"]
check([r["name"] for r in est] == cal_names and all(float(r["value"]) == v for r, v in zip(est, cal_values)) and
      all(float(r["sigma"]) == s for r, s in zip(est, cal_sigma)), "estimates.csv")
with open(os.path.join(csvdir, "touches.csv")) as f:
    th = f.readline().strip().split(",")
check(th[:5] == ["id", "t_s", "target_x_mm", "target_y_mm", "target_z_mm"] and th[5] == "q_waist_rotation_rad", f"touches.csv {th}")
rc, so, se = run("export", demo, "--format", "csv", "-o", csvdir)
check(rc == 2 and "exists already" in se, f"export csv again: {rc} {se}")

js = os.path.join(TMP, "demo.json")
rc, so, se = run("export", demo, "--format", "json", "-o", js)
with open(js) as f:
    doc = json.load(f)
check(rc == 0 and doc["status"] == status_demo and doc["trajectory"]["units"]["x"] == "mm" and
      np.array_equal(np.array(doc["trajectory"]["x"]), ch_h5[:, 0]) and
      np.array_equal(np.array(doc["correlation"]["calibrate"]), h5py.File(demo, "r")["calibrate/correlation"][()]),
      "export json")

mat = os.path.join(TMP, "demo.mat")
rc, so, se = run("export", demo, "--format", "mat", "-o", mat)
check(rc == 0, f"export mat: {rc} {se}")
m = scipy.io.loadmat(mat, squeeze_me=False, struct_as_record=True)
trm = m["trajectory"][0, 0]
check(trm["club_head"].shape == ch_h5.shape and np.array_equal(trm["club_head"], ch_h5), "mat club_head rows = samples")
check(trm["q"].shape == (len(t_h5), tq.shape[1]) and np.array_equal(trm["t"][:, 0], t_h5), "mat q and t")
check(int(trm["impact_index"][0, 0]) == int(h5py.File(demo, "r")["trajectory"].attrs["impact_index"]) + 1, "mat impact 1-based")
cm = m["calibrate"][0, 0]
check([str(x[0]) for x in cm["names"][:, 0]] == cal_names and np.array_equal(cm["values"][:, 0], cal_values), "mat names/values")
check(np.array_equal(m["touches"][0, 0]["q"], tq), "mat touches q (touches × joints)")
check(str(m["status"][0]) == status_demo, "mat status")
# A result whose reasons hold "ρ" (two UTF-8 bytes, tests/golden/s02.h5): each char array of the .mat
# is 1 x its characters, not its bytes (matio reads that many characters; numpy's strings would hide
# the bytes read past the end, so the sizes are checked).
golden_mat, golden_json = os.path.join(TMP, "s02.mat"), os.path.join(TMP, "s02.json")
rc1, _, se1 = run("export", "tests/golden/s02.h5", "--format", "mat", "-o", golden_mat)
rc2, _, se2 = run("export", "tests/golden/s02.h5", "--format", "json", "-o", golden_json)
check(rc1 == 0 and rc2 == 0, f"export s02: {rc1} {se1} {rc2} {se2}")
with open(golden_json) as f:
    golden_reasons = json.load(f)["reasons"]
cells = scipy.io.loadmat(golden_mat, chars_as_strings=False)["status_reasons"][:, 0]
check(any("ρ" in r for r in golden_reasons) and
      [c.shape for c in cells] == [(1, len(r)) for r in golden_reasons] and
      ["".join(c[0]) for c in cells] == golden_reasons,
      f"mat status_reasons sizes: {[c.shape for c in cells]}, characters {[len(r) for r in golden_reasons]}")

# Octave 7 (Debian's) loads it with the same numbers, matrices the right way round
script = ("s = load('%s'); printf('%%d %%d\\n', size(s.trajectory.club_head)); printf('%%.17g\\n', s.trajectory.club_head(2, :)); "
          "printf('%%d %%d\\n', size(s.touches.q)); printf('%%s\\n', s.calibrate.names{end}); printf('%%s\\n', s.status);" % mat)
p = subprocess.run(["octave-cli", "--no-gui", "--quiet", "--no-window-system", "--eval", script], capture_output=True, text=True,
                   timeout=120)
lines = p.stdout.split("\n")
check(p.returncode == 0 and lines[0] == f"{ch_h5.shape[0]} 3" and [float(x) for x in lines[1:4]] == list(ch_h5[1]) and
      lines[4] == f"{tq.shape[0]} {tq.shape[1]}" and lines[5] == cal_names[-1] and lines[6] == status_demo,
      f"octave load: {p.returncode} {p.stdout} {p.stderr[-300:]}")

model = os.path.join(TMP, "subject.json")
rc, so, se = run("export", demo, "--format", "dh_table", "-o", model)
check(rc == 0, f"export dh_table: {rc} {se}")
with open(model) as f:
    table = json.load(f)
sig = {p["name"]: p.get("sigma") for p in table["parameters"]}
check(sig["club"] == cal_sigma[cal_names.index("club")], f"dh_table sigma {sig}")
qs = "0.1,-0.2,0.3,0.4,-0.5,0.6"
rc, so_t, se = run("fk", "--model", "dh_table", "--table", model, "--q", qs, "--json")
params = [f"{n}={repr(float(cal_values[cal_names.index(n)]))}" for n in
          ("shoulder_height", "shoulder_offset", "upper_arm", "forearm", "club")]
with h5py.File(demo, "r") as f:
    offsets = f["calibrate/joint_offsets"][()] if "calibrate/joint_offsets" in f else np.zeros(6)
q_shift = ",".join(repr(float(a) + b) for a, b in zip(qs.split(","), offsets))
args = ["fk", "--model", "dh6", "--q", q_shift, "--json"]
for p_ in params:
    args += ["--param", p_]
rc2, so_d, se2 = run(*args)
if rc == 0 and rc2 == 0:
    a, b = json.loads(so_t), json.loads(so_d)
    check(np.allclose(a["end"]["position"], b["end"]["position"], rtol=0, atol=1e-9) and
          np.allclose(a["end"]["rotation"], b["end"]["rotation"], rtol=0, atol=1e-12), f"fk dh_table vs dh6 {a['end']} {b['end']}")
else:
    check(False, f"fk --table: {rc} {se} / {rc2} {se2}")
# a later run with the exported subject as its model
cfg = os.path.join(TMP, "again.json")
with open("configs/demo.json") as f:
    c = json.load(f)
c["model"] = {"plugin": "dh_table", "options": {"file": model}}
c.pop("output", None)
with open(cfg, "w") as f:
    json.dump(c, f)
rc, so, se = run("run", cfg, "-o", os.path.join(TMP, "again.h5"))
check(rc == 0 and "calibrate (" in so, f"run with the exported model: {rc} {se[-500:]}")

# --- a saturated analog swing with a return to the zero posture after it: repaired, the status
# warns instead of failing, the figures come close to the truth and carry the repair's σ
simcfg = os.path.join(TMP, "sat_sim.json")
with open("configs/simulate_demo.json") as f:
    sd = json.load(f)
sd["defaults"]["timing"] = {"return_after_swing": True}
sd["subjects"] = [{"id": "r01", "seed": 1, "profile": "analog_rate_gyro", "body": {"stature_mm": 1780, "sex": "male"}}]
with open(simcfg, "w") as f:
    json.dump(sd, f)
rc, so, se = run("simulate", simcfg, "-o", os.path.join(TMP, "sat"))
check(rc == 0, f"simulate with a return after the swing: {rc} {se[-500:]}")
with open("configs/demo.json") as f:
    c = json.load(f)
c["sensor"]["session"] = os.path.join(TMP, "sat", "r01", "session.json")
c["identify"]["prior"]["stature_mm"] = 1780
c.pop("output", None)
cfg = os.path.join(TMP, "sat_run.json")
with open(cfg, "w") as f:
    json.dump(c, f)
out = os.path.join(TMP, "sat_run.h5")
rc, so, se = run("run", cfg, "-o", out)
check(rc == 0 and "saturation repair  " in so and "status: warning" in so, f"repaired run: {rc}\n{so[-1500:]}\n{se[-500:]}")
with h5py.File(out, "r") as f:
    r = f["/trajectory/saturation_repair"]
    tr = f["/trajectory"]
    ie = f["/trajectory/impact_error"]
    check(int(r.attrs["repaired"]) == 1 and text(r.attrs["reason"]) == "", "repaired flag")
    # the posture at the return: far off with the clipped rates, back within the repeatability
    before, after = r["return_residual_before"][()], r["return_residual"][()]
    check(np.linalg.norm(before) > 1.0 and np.max(np.abs(after)) < 3 * r.attrs["return_sigma_rad"],
          f"return residual {before} -> {after}")
    check(len(r["gyro"]) >= 6 and np.all(r["peak"][()] >= 300 * np.pi / 180 - 1e-9), "stretches and peaks")
    # against the truth: the impact speed within its predicted 3σ (27-35 m/s low without repair)
    dv = tr.attrs["impact_speed_mps"] - tr.attrs["truth_impact_speed_mps"]
    sv = ie.attrs["speed_sigma_mps"]
    check(abs(dv) < 10 and abs(dv) <= 3 * sv, f"impact speed error {dv} m/s, sigma {sv}")
    names = strings(ie["source_names"])
    check("saturation repair" in names and "repair slopes" in names and "repair shape" in names, f"repair sources {names}")
    reasons = [text(x) for x in f["/status/reasons"][()]]
    check(any("saturated and repaired from the return to the zero posture after the swing" in x for x in reasons),
          f"status reason {reasons}")

finish()
