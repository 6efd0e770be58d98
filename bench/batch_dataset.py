#!/usr/bin/python3
"""Writes the simulate config of the batch benchmark: 200 virtual dh6 golfers with the demo's
touches and swing (configs/simulate_demo.json's defaults), statures 1700..1950 mm, alternating the
two gyro profiles. Usage: batch_dataset.py OUT.json [COUNT]"""
import json
import os
import sys

here = os.path.dirname(os.path.abspath(__file__))
demo = json.load(open(os.path.join(here, "..", "configs", "simulate_demo.json")))
count = int(sys.argv[2]) if len(sys.argv) > 2 else 200
subjects = []
for i in range(count):
    subjects.append({"id": f"b{i + 1:03d}", "seed": 1000 + i,
                     "profile": "analog_rate_gyro" if i % 2 == 0 else "mems_consumer",
                     "body": {"stature_mm": 1700 + (i * 37) % 250, "sex": "male" if i % 3 else "female",
                              "variation": False}})
json.dump({"notes": "bench/batch_dataset.py: the batch benchmark's dataset", "sensor": demo["sensor"],
           "defaults": demo["defaults"], "subjects": subjects}, open(sys.argv[1], "w"), indent=1)
