#!/usr/bin/python3
"""Writes the simulate configs of a test dataset: COUNT virtual dh6 golfers with the touches and
swing of configs/simulate_demo.json, split into GROUPS folders whose session folders share their
names (g0/s001, g1/s001, ...), so that results must be named by the session's relative path.
Usage: make_dataset.py OUT_DIR COUNT GROUPS -> OUT_DIR/simulate_gK.json, one per group; then
`kincal simulate OUT_DIR/simulate_gK.json -o DATASET/gK` for each."""
import json
import os
import sys

here = os.path.dirname(os.path.abspath(__file__))
demo = json.load(open(os.path.join(here, "..", "..", "configs", "simulate_demo.json")))
out, count, groups = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
os.makedirs(out, exist_ok=True)
for g in range(groups):
    subjects = []
    for i in range(g, count, groups):
        subjects.append({"id": f"s{i // groups + 1:03d}", "seed": 5000 + i, "format": "csv",
                         "profile": "analog_rate_gyro" if i % 2 == 0 else "mems_consumer",
                         "body": {"stature_mm": 1700 + (i * 37) % 250, "sex": "male" if i % 3 else "female",
                                  "variation": False}})
    json.dump({"notes": "tests/slurm/make_dataset.py: a test dataset", "sensor": demo["sensor"],
               "defaults": demo["defaults"], "subjects": subjects},
              open(os.path.join(out, f"simulate_g{g}.json"), "w"), indent=1)
