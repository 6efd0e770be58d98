#!/usr/bin/python3
"""Drives `kincal identify` from outside, as a user would: touches made with `kincal fk`, then
every solver, the --json shape, the refusals and the exit codes."""
import json
import math
import os
import random
import subprocess
import sys
import tempfile

KINCAL = sys.argv[1]
FAILURES = []
TRUTH = {"shoulder_height": 1520.0, "shoulder_offset": 210.0, "upper_arm": 350.0, "forearm": 300.0, "club": 900.0}
PARAMS = list(TRUTH)


def run(*args):
    p = subprocess.run([KINCAL, *args], capture_output=True, text=True, timeout=120)
    return p.returncode, p.stdout, p.stderr


def check(condition, what):
    if not condition:
        FAILURES.append(what)
        print("FAIL:", what)


def fk(model, q, params):
    args = ["fk", "--model", model, "--q", ",".join(repr(v) for v in q), "--json"]
    for k, v in params.items():
        args += ["--param", f"{k}={v}"]
    code, out, err = run(*args)
    assert code == 0, err
    return json.loads(out)["end"]["position"]


def touches(model, n, seed, params=TRUTH):
    rng = random.Random(seed)
    dof = {"dh6": 6, "dh4": 4}[model]
    out = []
    for i in range(n):
        q = [rng.uniform(-0.6, 0.6) for _ in range(dof)]
        q[3] = rng.uniform(0.1, 1.2)  # elbow flexion range starts at -10° (dh6 and dh4)
        out.append({"id": f"I{i + 1}", "target": fk(model, q, params), "q": q})
    return out


def write(doc):
    f = tempfile.NamedTemporaryFile("w", suffix=".json", delete=False)
    json.dump(doc, f)
    f.close()
    return f.name


def identify(path, *extra):
    return run("identify", "--model", extra[0], "--touches", path, *extra[1:])


six = write({"touches": touches("dh6", 5, 1)})

# Every solver recovers the truth; --json is exactly one object of the documented shape.
for solver, tol in (("ceres_lm", 1e-6), ("linear_qr", 1e-6), ("nlopt_simplex", 1e-4)):
    code, out, err = identify(six, "dh6", "--solver", solver, "--json")
    check(code == 0, f"{solver}: exit {code}: {err}")
    if code != 0:
        continue
    doc = json.loads(out)
    check(list(doc) == ["model", "solver", "params", "singular_values", "at_bound", "noise_model_known", "chi2",
                        "dof", "covariance", "status", "reasons", "chi2_interval", "condition", "o1", "o3", "residuals_mm",
                        "report"],
          f"{solver}: keys {list(doc)}")
    check(doc["at_bound"] == {n: "no" for n in PARAMS}, f"{solver}: at_bound {doc['at_bound']}")
    check(doc["noise_model_known"] is False and doc["chi2"] is None and doc["dof"] == 10 and doc["status"] == "ok"
          and doc["reasons"] == [] and doc["chi2_interval"] is None,
          f"{solver}: noise {doc['noise_model_known']} chi2 {doc['chi2']} dof {doc['dof']} status {doc['status']}")
    check(len(doc["covariance"]) == 5 and all(len(r) == 5 for r in doc["covariance"]), f"{solver}: covariance shape")
    check(doc["model"] == "dh6" and doc["solver"] == solver, f"{solver}: model/solver {doc['model']} {doc['solver']}")
    check(sorted(doc["params"]) == sorted(PARAMS), f"{solver}: params {list(doc['params'])}")
    for name, value in TRUTH.items():
        p = doc["params"][name]
        check(list(p) == ["value", "sigma"], f"{solver}: {name} keys {list(p)}")
        check(abs(p["value"] - value) < tol, f"{solver}: {name} = {p['value']}, expected {value}")
    check(len(doc["singular_values"]) == 5, f"{solver}: singular values {doc['singular_values']}")
    check(doc["condition"] >= 1.0 and doc["o1"] > 0 and doc["o3"] > 0, f"{solver}: diagnostics")
    check(abs(doc["condition"] - doc["singular_values"][0] / doc["singular_values"][-1]) < 1e-6 * doc["condition"],
          f"{solver}: condition is not smax/smin")
    check(len(doc["residuals_mm"]) == 5 and max(doc["residuals_mm"]) < tol, f"{solver}: residuals {doc['residuals_mm']}")
    rep = doc["report"]
    check(list(rep) == ["converged", "termination", "iterations", "evaluations", "initial_cost", "final_cost",
                        "seconds"], f"{solver}: report keys {list(rep)}")
    check(rep["converged"] is True and isinstance(rep["termination"], str) and rep["termination"],
          f"{solver}: report {rep}")
    check(rep["iterations"] >= 1 and rep["evaluations"] >= 1 and rep["initial_cost"] > rep["final_cost"] >= 0
          and rep["seconds"] >= 0, f"{solver}: report counters {rep}")

# The noise model from the command line: σ in noise units, χ² reported, the estimate unchanged on exact touches.
code, out, err = identify(six, "dh6", "--angle-sigma", "0.01", "--position-sigma", "2", "--json")
doc = json.loads(out) if code == 0 else {}
check(code == 0 and doc.get("noise_model_known") is True and doc.get("chi2") is not None and doc["chi2"] < 1e-12,
      f"--angle-sigma/--position-sigma: {code} {err} {doc.get('chi2')}")
if code == 0:
    for name, value in TRUTH.items():
        check(abs(doc["params"][name]["value"] - value) < 1e-6, f"noise model: {name} {doc['params'][name]}")
code, out, err = identify(six, "dh6", "--angle-sigma", "0.01", "--position-sigma", "2", "--errors-in-variables", "--json")
doc = json.loads(out) if code == 0 else {}
check(code == 0 and doc.get("solver") == "ceres_lm" and doc.get("noise_model_known") is True,
      f"--errors-in-variables picks ceres_lm: {code} {err} {doc.get('solver')}")
code, out, err = identify(six, "dh6", "--prior-stature", "1780", "--json")
check(code == 2 and "a prior on the lengths needs the touches' noise model" in err,
      f"--prior-stature without a noise model is refused: {code} {err}")
code, out, err = identify(six, "dh6", "--angle-sigma", "-1")
check(code == 2 and "--angle-sigma: expected a number > 0 (rad), got -1" in err, f"--angle-sigma -1: {code} {err}")
initial = write({"lengths_mm": {"forarm": 300}})
code, out, err = identify(six, "dh6", "--initial", initial)
check(code == 2 and '/lengths_mm/forarm: unknown parameter "forarm" for dh6' in err, f"--initial bad name: {code} {err}")
initial = write({"lengths_mm": {"forearm": 300, "club": 900}})
code, out, err = identify(six, "dh6", "--initial", initial, "--json")
doc = json.loads(out) if code == 0 else {}
check(code == 0 and abs(doc["params"]["forearm"]["value"] - TRUTH["forearm"]) < 1e-6, f"--initial: {code} {err}")

# Text output names every parameter with ± and the report.
code, out, err = identify(six, "dh6")
check(code == 0 and "upper_arm" in out and "±" in out and "condition" in out and "linear_qr:" in out,
      f"text output: {code} {out} {err}")

# --free: only those; the others stay at the model's defaults (so the fit is not exact).
code, out, err = identify(six, "dh6", "--free", "upper_arm,forearm", "--json")
doc = json.loads(out) if code == 0 else {}
check(code == 0 and list(doc.get("params", {})) == ["upper_arm", "forearm"], f"--free: {code} {out} {err}")

# Options: KEY=VALUE, JSON values; unknown keys and bad values exit 2 naming the key.
code, out, err = identify(six, "dh6", "--solver", "ceres_lm", "--option", "strategy=dogleg", "--option",
                          "max_iterations=80", "--json")
check(code == 0, f"--option: {code} {err}")
code, out, err = identify(six, "dh6", "--solver", "ceres_lm", "--option", "max_iteration=80")
check(code == 2 and "--option/max_iteration: unknown option" in err, f"unknown option: {code} {err}")
code, out, err = identify(six, "dh6", "--solver", "nlopt_simplex", "--option", "xtol_rel=-1")
check(code == 2 and "--option/xtol_rel: expected a number in [0, 1], got -1" in err, f"bad value: {code} {err}")

# The default solver, auto: linear_qr for this linear problem, exact; ceres_lm when the exact solution
# leaves the parameter bounds (a club of 1500 mm, above dh6's 1300 mm: the bounded estimate sits on
# the bound); options need an explicit solver.
code, out, err = identify(six, "dh6", "--json")
check(code == 0 and json.loads(out)["solver"] == "linear_qr", f"auto: {code} {out[:80]} {err}")
if code == 0:
    doc = json.loads(out)
    check(max(abs(doc["params"][k]["value"] - v) for k, v in TRUTH.items()) < 1e-9, f"auto: {doc['params']}")
long_club = write({"touches": touches("dh6", 6, 9, dict(TRUTH, club=1500.0))})
code, out, err = identify(long_club, "dh6", "--json")
check(code == 0 and json.loads(out)["solver"] == "ceres_lm", f"auto fallback: {code} {out[:80]} {err}")
if code == 0:
    check(abs(json.loads(out)["params"]["club"]["value"] - 1300.0) < 1e-6, f"auto fallback: {out[:300]}")
code, out, err = identify(six, "dh6", "--option", "max_iterations=80")
check(code == 2 and "--option needs an explicit --solver (auto picks linear_qr, which takes no options)" in err,
      f"auto with options: {code} {err}")

# Not converged: exit 3, and the report says so.
code, out, err = identify(six, "dh6", "--solver", "nlopt_simplex", "--option", "maxeval=10", "--json")
check(code == 3, f"not converged: exit {code}")
if out.strip():
    check(json.loads(out)["report"]["converged"] is False, "not converged: report")

# Refusals (exit 3, exact messages).
four = write({"touches": touches("dh4", 4, 2)})
code, out, err = identify(four, "dh4", "--free", "forearm,club")
check(code == 3 and "forearm and club are identifiable only as their sum in dh4" in err, f"dh4 sum: {code} {err}")
code, out, err = identify(four, "dh4", "--free", "shoulder_height,shoulder_offset", "--json")
check(code == 0, f"dh4 shoulder: {code} {err}")
t = touches("dh6", 1, 3)
same = write({"touches": [t[0], dict(t[0], id="I2")]})
code, out, err = identify(same, "dh6", "--free", "upper_arm,forearm")
check(code == 3 and "identify: touches I1 and I2 are identical (same target and joint angles); expected distinct touches"
      in err, f"identical: {code} {err}")
code, out, err = identify(write({"touches": touches("dh6", 1, 4)}), "dh6")
check(code == 3 and "identify: 1 touches give 3 equations for 5 unknowns (shoulder_height, shoulder_offset, upper_arm, "
      "forearm and club); expected at least 5 equations" in err, f"too few: {code} {err}")

# Bad input: exit 2.
code, out, err = identify("/nonexistent.json", "dh6")
check(code == 2 and "cannot open" in err, f"missing file: {code} {err}")
bad = write({"touches": [{"id": "I1", "target": [0, 0], "q": [0] * 6}]})
code, out, err = identify(bad, "dh6")
check(code == 2 and "/touches/0/target: expected 3 numbers (mm), got 2" in err, f"bad target: {code} {err}")
bad = write({"touches": [{"id": "I1", "target": [0, 0, 0], "q": [0] * 5}]})
code, out, err = identify(bad, "dh6")
check(code == 2 and "/touches/0/q: expected 6 joint angles for dh6, got 5" in err, f"bad q: {code} {err}")
code, out, err = identify(six, "dh6", "--free", "forarm")
check(code == 2 and "unknown parameter \"forarm\"" in err, f"bad free: {code} {err}")
code, out, err = identify(six, "dh6", "--solver", "nope")
check(code == 2, f"bad solver: {code} {err}")
code, out, err = run("identify", "--touches", six)
check(code == 2 and "--model is required" in err, f"no model: {code} {err}")

print(f"{len(FAILURES)} failures")
sys.exit(1 if FAILURES else 0)
