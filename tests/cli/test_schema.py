#!/usr/bin/env python3
"""kincal schema: the built-in schemas are docs/schema/'s; every shipped run config, session and touch
file validates against them with a real validator (Debian's python3-jsonschema); and bad files fail
both the schema and kincal's own parser. test_schema.py KINCAL SOURCE_DIR."""
import copy
import glob
import json
import os
import shutil
import sys

import jsonschema

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from clitest import check, finish, run, scratch  # noqa: E402

TMP = scratch("kincal_schema_")
SCHEMAS = {}
for name in ["config", "session", "touches"]:
    path = f"docs/schema/{name}.schema.json"
    with open(path, encoding="utf-8") as f:
        text = f.read()
    rc, so, se = run("schema", name)
    check(rc == 0 and so == text, f"kincal schema {name} is not {path}")
    SCHEMAS[name] = json.loads(text)
    jsonschema.Draft7Validator.check_schema(SCHEMAS[name])
rc, so, se = run("schema", "recording")
check(rc == 2 and se.startswith('kincal schema: unknown format "recording"; expected config, session or touches\n'),
      f"schema recording: {rc} {se!r}")


def errors(kind, doc):
    return [e.message for e in jsonschema.Draft7Validator(SCHEMAS[kind]).iter_errors(doc)]


def load(path):
    with open(path, encoding="utf-8") as f:
        return json.load(f)


# --- every shipped file validates
OTHER_FORMATS = {"configs/simulate_demo.json", "configs/study.json", "configs/study_smoke.json",
                 "configs/study_designed.json"}  # not run configs (configs/protocols/: protocol files)
run_configs = sorted(set(glob.glob("configs/*.json")) - OTHER_FORMATS) + sorted(glob.glob("tests/golden/*/config.json"))
check(len(run_configs) >= 7, f"run configs: {run_configs}")
for path in run_configs:
    e = errors("config", load(path))
    check(not e, f"{path}: {e}")
sessions = sorted(glob.glob("data/samples/*/session.json"))
check(len(sessions) == 3, f"sessions: {sessions}")
for path in sessions:
    e = errors("session", load(path))
    check(not e, f"{path}: {e}")
touch_files = sorted(glob.glob("examples/touches/*.json"))
check(touch_files, "no shipped touch file")
for path in touch_files:
    e = errors("touches", load(path))
    check(not e, f"{path}: {e}")
    rc, so, se = run("identify", "--model", "dh6", "--touches", path)
    check(rc == 0 and "shoulder_height       1449.99" in so, f"identify {path}: {rc} {se}")

# --- bad files fail the schema and kincal's parser, each with its JSON pointer
base = load("configs/compare.json")


def bad_config(name, change, message):
    doc = copy.deepcopy(base)
    change(doc)
    path = os.path.join(TMP, name + ".json")
    with open(path, "w") as f:
        json.dump(doc, f)
    check(errors("config", doc), f"the schema takes the bad config {name}")
    rc, so, se = run("run", path, "-o", os.path.join(TMP, name + ".h5"))
    check(rc == 2 and message in se, f"kincal takes the bad config {name}: {rc} {se!r}")


bad_config("method", lambda d: d["identify"].update(method="drect"), '/identify/method: unknown method "drect"')
bad_config("min_touches", lambda d: d["calibrate"].update(min_touches=0), "/calibrate/min_touches: expected an integer in 1..1000000, got 0")
bad_config("colour", lambda d: d.update(colour=1), "/colour: unknown key")
bad_config("stature", lambda d: d["identify"]["prior"].update(stature_mm=500),
           "/identify/prior/stature_mm: expected 1000..2500 mm, got 500")
bad_config("impact", lambda d: d["trajectory"].update(impact="nearest"), '/trajectory/impact: unknown impact rule "nearest"')

session = load("data/samples/s02/session.json")


def bad_session(name, change, message):
    folder = os.path.join(TMP, name)
    shutil.copytree("data/samples/s02", folder)
    doc = copy.deepcopy(session)
    change(doc)
    with open(os.path.join(folder, "session.json"), "w") as f:
        json.dump(doc, f)
    check(errors("session", doc), f"the schema takes the bad session {name}")
    cfg = copy.deepcopy(base)
    cfg["sensor"] = {"plugin": "gyro_adc", "session": os.path.join(folder, "session.json")}
    cfg_path = os.path.join(folder, "config.json")
    with open(cfg_path, "w") as f:
        json.dump(cfg, f)
    rc, so, se = run("run", cfg_path, "-o", os.path.join(folder, "out.h5"))
    check(rc == 2 and message in se, f"kincal takes the bad session {name}: {rc} {se!r}")


bad_session("position", lambda d: d["touches"][0].update(position_mm=[1, 2]), "/touches/0/position_mm")
bad_session("colour", lambda d: d.update(colour=1), "/colour")
bad_session("values", lambda d: d["channels"]["ai0"].update(values="amps"), "/channels/ai0/values")
bad_session("version", lambda d: d.update(schema_version=2), "/schema_version")


def bad_touches(name, doc, message):
    path = os.path.join(TMP, name + ".touches.json")
    with open(path, "w") as f:
        json.dump(doc, f)
    check(errors("touches", doc), f"the schema takes the bad touch file {name}")
    rc, so, se = run("identify", "--model", "dh6", "--touches", path)
    check(rc == 2 and message in se, f"kincal takes the bad touch file {name}: {rc} {se!r}")


q = [0, 0, 0, 0, 0, 0]
bad_touches("target", {"touches": [{"id": "T1", "target": [1, 2], "q": q}]}, "/touches/0/target: expected 3 numbers")
bad_touches("no_q", {"touches": [{"id": "T1", "target": [1, 2, 3]}]}, "/touches/0/q: missing")
bad_touches("key", {"touches": [{"id": "T1", "target": [1, 2, 3], "q": q, "colour": 1}]}, "/touches/0/colour: unknown key")
bad_touches("top", {"touch": []}, 'expected {"touches": [...]}')

# --- kincal config --defaults: every default filled in, valid, and the same run
rc, so, se = run("config", "--defaults", "configs/compare.json")
check(rc == 0, f"config --defaults: {rc} {se}")
d = json.loads(so)
check(list(d) == ["schema_version", "notes", "model", "sensor", "solver", "identify", "calibrate", "trajectory"],
      f"keys {list(d)}")
check(d["sensor"] == {"plugin": "file_replay", "session": "data/samples/s01/session.json"}, f"sensor {d['sensor']}")
check(d["identify"]["max_passes"] == 500 and d["identify"]["pass_tolerance_mm"] == 1e-9
      and d["identify"]["initial"] == {"source": "defaults", "values_mm": {}, "stature_mm": 0.0, "club_mm": 720.0}
      and d["identify"]["prior"] == {"enabled": True, "stature_mm": 1780.0, "club_mm": 720.0, "sigma_scale": 1.0}
      and d["identify"]["noise"] == {"position_sigma_mm": 0.0, "angle_sigma_rad": 0.0, "angle_sigma_floor_rad": 0.0,
                                     "errors_in_variables": False, "weight_touches": True}
      and d["identify"]["loss"] == "none" and d["identify"]["loss_scale"] == 1.0, f"identify {d['identify']}")
check(d["calibrate"]["min_touches"] == 4 and d["calibrate"]["touches"] == ["C1", "C2", "C3", "C4"]
      and "sensor" not in d["calibrate"], f"calibrate {d['calibrate']}")
check(d["trajectory"] == {"swing": "", "impact": "ball"}, f"trajectory {d['trajectory']}")
check(not errors("config", d), f"config --defaults is not a valid config: {errors('config', d)}")
full = os.path.join(TMP, "full.json")
with open(full, "w") as f:
    f.write(so)
for name, cfg in [("full", full), ("given", "configs/compare.json")]:
    rc, _, se = run("run", cfg, "-o", os.path.join(TMP, name + ".h5"))
    check(rc == 0, f"run {name}: {se}")
rc, so, se = run("check", os.path.join(TMP, "full.h5"), "--against", os.path.join(TMP, "given.h5"), "--ignore", "/@config")
check(rc == 0, f"the filled-in config runs differently:\n{so}")
rc, so, se = run("config", "--defaults", "configs/demo.json")
sensor = json.loads(so)["calibrate"]["sensor"] if rc == 0 else {}
check(sensor.get("max_iterations") == 30 and sensor.get("zero_return_sigma_rad") == 0.01
      and sensor.get("gyro_tilts") == ["all"] and sensor.get("tilt_prior_sigma_rad") == 0.0123, f"demo sensor {sensor}")
rc, so, se = run("config", "configs/demo.json")
check(rc == 2 and se.startswith("kincal config: --defaults is required"), f"config without --defaults: {se!r}")
rc, so, se = run("config", "--defaults", "configs/compare.json", "--set", "/identify/method=drect")
check(rc == 2 and '/identify/method: unknown method "drect"' in se, f"config bad: {se!r}")

finish()
