#!/usr/bin/env python3
"""A session's subject_info: written by simulate, read with every field, stored in the result, and
the prior's stature taken from it: a batch of two sessions with different statures gets two
different priors, a config number one prior for both. test_subject.py KINCAL SOURCE_DIR."""
import json
import os
import shutil
import sys

import h5py

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from clitest import check, finish, run, scratch  # noqa: E402

TMP = scratch("kincal_subject_")

# --- simulate writes the virtual subject's stature and its true club length
for name, stature in [("s01", 1780), ("s02", 1650), ("s03", 1880)]:
    with open(f"data/samples/{name}/session.json") as f:
        info = json.load(f).get("subject_info")
    with open(f"data/samples/{name}/truth.json") as f:
        club = json.load(f)["lengths_mm"]["club"]
    check(info == {"stature_mm": stature, "club_length_mm": club}, f"{name}: subject_info {info}, club {club}")


def session_with(folder, info):
    shutil.copytree("data/samples/s02", folder)
    path = os.path.join(folder, "session.json")
    with open(path) as f:
        doc = json.load(f)
    doc["subject_info"] = info
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
    return path


def config(session, stature=None):
    with open("configs/demo.json") as f:
        doc = json.load(f)
    doc["sensor"]["session"] = session
    doc["calibrate"] = False
    doc["trajectory"] = False
    if stature is not None:
        doc["identify"]["prior"]["stature_mm"] = stature
    path = os.path.join(TMP, f"config_{stature}.json")
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
    return path


# --- every field read and stored in the result
full = session_with(os.path.join(TMP, "full"), {"stature_mm": 1712.5, "body_mass_kg": 64.25, "handedness": "left",
                                                "club_length_mm": 905})
out = os.path.join(TMP, "full.h5")
rc, so, se = run("run", config(full), "-o", out)
check(rc == 0 and "  anthropometric prior at stature 1712.5 mm (the session's subject_info)\n" in so, f"run: {rc} {so} {se}")
with h5py.File(out, "r") as f:
    si = f["/input/subject_info"]
    got = {k: (float(si[k][()]), si[k].attrs["units"].decode() if isinstance(si[k].attrs["units"], bytes)
               else si[k].attrs["units"]) for k in si}
    check(got == {"stature": (1712.5, "mm"), "body_mass": (64.25, "kg"), "club_length": (905.0, "mm")},
          f"/input/subject_info: {got}")
    hand = si.attrs["handedness"]
    check((hand.decode() if isinstance(hand, bytes) else hand) == "left", f"handedness {hand}")
    check(float(f["/identify/prior_stature"][()]) == 1712.5, "prior_stature")

# --- a batch of two sessions with different statures: two priors from the sessions, one from a number
data = os.path.join(TMP, "data")
session_with(os.path.join(data, "short"), {"stature_mm": 1550})
session_with(os.path.join(data, "tall"), {"stature_mm": 1850})


def batch(stature, label):
    folder = os.path.join(TMP, "batch_" + label)
    rc, so, se = run("batch", data, "--config", config("unused", stature), "-o", folder)
    check(rc == 0, f"batch {label}: {rc} {so} {se}")
    got = {}
    for name in ["short", "tall"]:
        with h5py.File(os.path.join(folder, name + ".h5"), "r") as f:
            source = f["/identify"].attrs["prior_stature_from"]
            got[name] = (float(f["/identify/prior_stature"][()]),
                         source.decode() if isinstance(source, bytes) else source,
                         float(f["/identify/values"][0]))
    return got


from_session = batch("session", "session")
check(from_session["short"][:2] == (1550.0, "session") and from_session["tall"][:2] == (1850.0, "session"),
      f"priors from the sessions: {from_session}")
check(from_session["tall"][2] - from_session["short"][2] > 10,
      f"the taller prior gives a higher shoulder: {from_session}")
from_config = batch(1700, "config")
check(from_config["short"] == (1700.0, "config", from_config["tall"][2]) and from_config["tall"][:2] == (1700.0, "config"),
      f"one prior from the config: {from_config}")
print("from the sessions:", from_session, "from the config:", from_config)
finish()
