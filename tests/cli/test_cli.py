#!/usr/bin/python3
"""The kincal command line driven from outside, as a user or an external check would.

Usage: test_cli.py PATH/TO/kincal. Forward kinematics is checked against an independent numpy
implementation of the digest's DH tables. Prints 'N passed, M failed'; exit 1 on any failure.
"""
import json
import math
import os
import subprocess
import sys
import tempfile

import numpy as np

KINCAL = sys.argv[1]
passed = 0
failed = 0


def run(*args):
    proc = subprocess.run([KINCAL, *args], capture_output=True, text=True)
    return proc.returncode, proc.stdout, proc.stderr


def check(name, condition, detail=""):
    global passed, failed
    if condition:
        passed += 1
    else:
        failed += 1
        print(f"FAIL {name}: {detail}")


def dh(theta, d, a, alpha):
    c, s, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[c, -s * ca, s * sa, a * c], [s, c * ca, -c * sa, a * s], [0, sa, ca, d], [0, 0, 0, 1]])


H = math.pi / 2


def table(model, p):
    """The digest's DH tables: rows (d, a, alpha, home) for the named model."""
    sh, so, ua, fa, cl = p
    if model == "dh6":
        return [(sh, so, H, 0), (0, 0, H, H), (0, ua, 0, math.pi), (0, fa, 0, 0), (0, 0, H, H), (cl, 0, 0, 0)]
    if model == "dh4":
        return [(sh, so, H, 0), (0, 0, H, H), (0, ua, 0, math.pi), (0, fa + cl, 0, 0)]
    if model == "dh12":
        return [(0, 0, H, H), (0, sh, H, H), (0, so, 0, H), (0, 0, H, 0), (0, 0, H, H), (0, ua, 0, 0),
                (0, 0, H, H), (0, 0, H, H), (0, fa, 0, H), (0, 0, H, 0), (0, 0, H, H), (cl, 0, 0, 0)]
    raise ValueError(model)


def reference_fk(model, q, p):
    T = np.eye(4)
    frames = []
    for (d, a, alpha, home), qk in zip(table(model, p), q):
        T = T @ dh(home + qk, d, a, alpha)
        frames.append(T[:3, 3].copy())
    return T, frames


# --version, --help, no arguments, unknown command
rc, out, err = run("--version")
check("version", rc == 0 and out.strip() == "kincal 0.1.0", out + err)
rc, out, err = run("--help")
check("help", rc == 0 and "plugins" in out and "fk" in out and "exit codes" in out, out)
rc, out, err = run()
check("no arguments", rc == 2 and "usage: kincal COMMAND" in err, err)
rc, out, err = run("frobnicate")
check("unknown command", rc == 2 and err.startswith('kincal: unknown command "frobnicate"; known: plugins fk'), err)

# plugins
rc, out, err = run("plugins")
check("plugins", rc == 0 and all(f"  {m} " in out for m in ["dh12", "dh11", "dh6", "dh4", "dh_table"]), out + err)
rc, out, err = run("plugins", "--json")
listing = json.loads(out)
models = sorted(p["name"] for p in listing["plugins"] if p["kind"] == "model")
check("plugins --json", rc == 0 and models == ["dh11", "dh12", "dh4", "dh6", "dh_table"], out)
check("plugins --json api", listing["api_version"] == 3, out)
rc, out, err = run("plugins", "--plugin-dir", "/nonexistent/dir")
check("plugins bad dir", rc == 2 and "/nonexistent/dir: plugin folder does not exist" in err, err)

# fk --json at home: the thesis closed form (thesis 2.3.3)
rc, out, err = run("fk", "--model", "dh6", "--q", "0,0,0,0,0,0", "--json")
check("fk json rc", rc == 0, err)
doc = json.loads(out)
check("fk json one line", out.count("\n") == 1, out)
check("fk json keys", list(doc.keys()) == ["model", "q", "params", "end", "frames"], list(doc.keys()))
check("fk json params", doc["params"] == {"shoulder_height": 1450, "shoulder_offset": 230, "upper_arm": 330,
                                          "forearm": 340, "club": 820}, doc["params"])
check("fk home position", doc["end"]["position"] == [230, 0, 1450 - 330 - 340 - 820], doc["end"])
check("fk home rotation", doc["end"]["rotation"] == [[0, 1, 0], [1, 0, 0], [0, 0, -1]], doc["end"])
check("fk frames", [f["joint"] for f in doc["frames"]] == [1, 2, 3, 4, 5, 6], doc["frames"])
check("fk frame 4 (elbow)", doc["frames"][3]["position"] == [230, 0, 1450 - 330 - 340], doc["frames"])

# fk at random postures and parameters against the numpy reference
rng = np.random.default_rng(7)
worst = 0.0
for model, dof in [("dh6", 6), ("dh4", 4), ("dh12", 12)]:
    for _ in range(10):
        q = rng.uniform(-1.5, 1.5, dof)
        p = [1450, 230, 330, 340, 820] * rng.uniform(0.8, 1.2, 5)
        args = ["fk", "--model", model, "--q", ",".join(repr(float(v)) for v in q), "--json"]
        names = ["shoulder_height", "shoulder_offset", "upper_arm", "forearm", "club"]
        for name, value in zip(names, p):
            args += ["--param", f"{name}={float(value)!r}"]
        rc, out, err = run(*args)
        doc = json.loads(out)
        T, frames = reference_fk(model, q, p)
        worst = max(worst, np.abs(np.array(doc["end"]["position"]) - T[:3, 3]).max(),
                    np.abs(np.array(doc["end"]["rotation"]) - T[:3, :3]).max() * 1000,
                    max(np.abs(np.array(f["position"]) - r).max() for f, r in zip(doc["frames"], frames)))
check("fk against numpy reference", worst < 1e-9, worst)

# thesis aliases for parameters
rc, out, err = run("fk", "--model", "dh12", "--q", ",".join(["0"] * 12), "--param", "a9=300", "--json")
doc = json.loads(out)
check("alias a9", rc == 0 and doc["end"]["position"] == [230, 330 + 300 + 820, 1450], out + err)

# human-readable output
rc, out, err = run("fk", "--model", "dh6", "--q", "0,0,0,0,0,0")
check("fk text", rc == 0 and "[ 0.000000  1.000000  0.000000 |     230.000]" in out and "elbow_flexion" in out, out)

# errors: exit 2 with a clear message
cases = [
    (["fk", "--model", "dh6", "--q", "0,0,0,0,0"],
     "kincal fk: --q: wrong number of joint values for dh6; expected 6, got 5\n"),
    (["fk", "--model", "dh6", "--q", "0,0,zero,0,0,0"],
     'kincal fk: --q: value 3 "zero" is not an angle; expected rad, or 90deg, pi/2, -3*pi/4\n'),
    (["fk", "--model", "dh6", "--q", "0,0,nan,0,0,0"],
     'kincal fk: --q: value 3 "nan" is not an angle; expected rad, or 90deg, pi/2, -3*pi/4\n'),
    (["fk", "--model", "dh6", "--q", "0,0,0,0,0,0", "--param", "forarm=300"],
     'kincal fk: --param: unknown parameter "forarm" for dh6; known: shoulder_height (d1), shoulder_offset (a1), '
     'upper_arm (a3), forearm (a4), club (d6)\n'),
    (["fk", "--model", "dh6", "--q", "0,0,0,0,0,0", "--param", "club=long"],
     'kincal fk: --param club: "long" is not a number; expected a length in mm\n'),
    (["fk", "--model", "dh6", "--q", "0,0,0,0,0,0", "--param", "club"],
     'kincal fk: --param: expected NAME=VALUE (mm), got "club"\n'),
    (["fk", "--model", "dh7", "--q", "0"],
     'kincal fk: unknown model plugin "dh7"; known: dh11, dh12, dh4, dh6, dh_table\n'),
    (["fk", "--q", "0"], "kincal fk: --model is required\nusage: kincal fk --model NAME --q Q1,Q2,... "
                         "[--param NAME=VALUE]... [--table FILE] [--plugin-dir DIR]... [--json]\n"),
]
for args, expected in cases:
    rc, out, err = run(*args)
    check("error " + " ".join(args), rc == 2 and err == expected and out == "", f"rc={rc} err={err!r}")
rc, out, err = run("fk", "--model", "dh6", "--bogus")
check("unknown option", rc == 2 and "unrecognised option '--bogus'" in err, err)

# dh_table from a file
with tempfile.TemporaryDirectory() as tmp:
    path = os.path.join(tmp, "arm.json")
    with open(path, "w") as f:
        json.dump({"name": "arm", "parameters": [{"name": "upper", "default": 300, "min": 0, "max": 500}],
                   "joints": [{"a": "upper", "alpha": 0}, {"a": 200, "alpha": 0}]}, f)
    rc, out, err = run("fk", "--model", "dh_table", "--table", path, "--q", "0,1.5707963267948966", "--json")
    doc = json.loads(out) if rc == 0 else {}
    check("dh_table fk", rc == 0 and abs(doc["end"]["position"][0] - 300) < 1e-9
          and abs(doc["end"]["position"][1] - 200) < 1e-9, out + err)
    with open(path, "w") as f:
        f.write('{"name": "arm",\n "joints": [}')
    rc, out, err = run("fk", "--model", "dh_table", "--table", path, "--q", "0")
    check("dh_table bad json", rc == 2 and f"{path}: not valid JSON" in err and "line 2" in err, err)

print(f"{passed} passed, {failed} failed")
sys.exit(1 if failed else 0)
