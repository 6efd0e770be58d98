#!/usr/bin/python3
"""Prints the benchmark table: each kincal figure beside its peer's (same run) and the ratio."""
import json
import platform
import sys

PAIRS = [  # (what, kincal benchmark, peer benchmark, peer name, target ratio)
    ("forward kinematics dh6, one posture", "kincalFk/dh6", "kdlFk/dh6", "KDL", 3.0),
    ("forward kinematics dh12, one posture", "kincalFk/dh12", "kdlFk/dh12", "KDL", 2.8),
    ("FK + body-parameter Jacobian dh6", "kincalFkJacobian/dh6", None, None, None),
    ("FK + body-parameter Jacobian dh12", "kincalFkJacobian/dh12", None, None, None),
    ("swing 2000 samples dh6", "kincalSwing/dh6", "kdlSwing/dh6", "KDL", 5.0),
    ("swing 2000 samples dh12", "kincalSwing/dh12", "kdlSwing/dh12", "KDL", 5.0),
]


def fmt(ns):
    if ns >= 1e6:
        return f"{ns / 1e6:.2f} ms"
    if ns >= 1e3:
        return f"{ns / 1e3:.2f} us"
    return f"{ns:.0f} ns"


medians = {}
context = {}
for path in sys.argv[1:]:
    with open(path) as f:
        doc = json.load(f)
    context = doc.get("context", context)
    for b in doc["benchmarks"]:
        if b.get("aggregate_name") == "median":
            medians[b["run_name"]] = b["real_time"] * {"ns": 1, "us": 1e3, "ms": 1e6}[b["time_unit"]]

print(f"machine: {platform.node()} {context.get('num_cpus', '?')} cpus, {context.get('date', '')}")
print(f"{'what':40} {'kincal':>10} {'peer':>10} {'peer name':>10} {'ratio':>7} {'target':>7}")
for what, mine, peer, peer_name, target in PAIRS:
    if mine not in medians:
        continue
    line = f"{what:40} {fmt(medians[mine]):>10}"
    if peer and peer in medians:
        ratio = medians[peer] / medians[mine]
        status = "ok" if ratio >= target else "MISSED"
        line += f" {fmt(medians[peer]):>10} {peer_name:>10} {ratio:6.2f}x {target:5.1f}x {status}"
    print(line)
