#!/usr/bin/python3
"""The error-vs-touches curve of docs/accuracy.md from two `kincal study` result files.

usage: scripts/accuracy_curve.py STUDY.h5 DESIGNED.h5 PROTOCOL_DIR -o OUT.svg

STUDY.h5 is `kincal study configs/study.json` (cells PROFILE.k4/k8/k12: the thesis rig's first K
points), DESIGNED.h5 is `kincal study configs/study_designed.json` (cells PROFILE.designed_kK),
PROTOCOL_DIR holds designed_kK.json (`kincal design` output: the predicted bound and the median
random set's). Plots the mean link error after calibrate against K per profile (and the true-angle
floor, cells true_angles.designed_kK, when DESIGNED.h5 has them), with the standard
error of the mean over the subjects that calibrated, and the design's predicted bounds. Matplotlib
(Debian's python3-matplotlib), SVG with fixed metadata so the same inputs give the same bytes.
"""
import argparse
import json
import os

import h5py
import matplotlib

matplotlib.use("svg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

K = [4, 8, 12]
PROFILES = [("mems_consumer", "consumer MEMS"), ("analog_rate_gyro", "analog (±300 °/s)")]
FLOOR = "true_angles"  # the study configs' profile with ideal gyros and the touches' imprecision alone


def curve(path, profile, protocol_of_k):
    """Mean link error (mm), its standard error and the subjects counted, per K."""
    mean, sem, count = [], [], []
    with h5py.File(path, "r") as f:
        for k in K:
            name = f"{profile}.{protocol_of_k(k)}"
            if name not in f["cells"]:
                raise SystemExit(f"{path}: no cell {name}")
            err = f["cells"][name]["calibrate_error"][()]
            ok = np.all(np.isfinite(err), axis=1)
            link = np.abs(err[ok]).mean(axis=1)
            count.append(int(ok.sum()))
            mean.append(link.mean() if link.size else np.nan)
            sem.append(link.std(ddof=1) / np.sqrt(link.size) if link.size > 1 else np.nan)
    return np.array(mean), np.array(sem), count


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study")
    ap.add_argument("designed")
    ap.add_argument("protocols")
    ap.add_argument("-o", "--output", required=True)
    a = ap.parse_args()
    bound, random_median = [], []
    for k in K:
        with open(os.path.join(a.protocols, f"designed_k{k}.json")) as f:
            d = json.load(f)["design"]
        bound.append(d["criterion_mm"])
        rig_bound = d["baseline_criterion_mm"]
        random_median.append(d["random_median_mm"])

    plt.rcParams["svg.hashsalt"] = "kincal"
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), sharey=True)
    for ax, (profile, label) in zip(axes, PROFILES):
        for path, of_k, style, text in [(a.study, lambda k: f"k{k}", "o-", "thesis rig, first K points"),
                                        (a.designed, lambda k: f"designed_k{k}", "s-", "designed (kincal design)")]:
            m, s, n = curve(path, profile, of_k)
            ax.errorbar(K, m, yerr=s, fmt=style, capsize=3, label=text)
            for k, y, c in zip(K, m, n):
                if np.isfinite(y):
                    ax.annotate(f"{c}/40", (k, y), textcoords="offset points", xytext=(6, 4), fontsize=7)
        # The true-angle floor (ideal gyros, the touches' own imprecision): what the touches alone leave.
        if all(f"{FLOOR}.designed_k{k}" in h5py.File(a.designed, "r")["cells"] for k in K):
            m, _, _ = curve(a.designed, FLOOR, lambda k: f"designed_k{k}")
            ax.plot(K, m, "-.", color="tab:green", lw=1, label="designed, true angles (the floor)")
        ax.plot(K, bound, "k--", lw=1, label="designed, predicted RMS σ (bound)")
        ax.plot(K, random_median, ":", color="grey", lw=1, label="median random set, predicted")
        ax.plot([12], [rig_bound], "kx", label="thesis rig's 12 points, predicted")
        ax.set_title(label)
        ax.set_xlabel("calibration touches K (plus 2 identify touches)")
        ax.set_xticks(K)
        ax.set_yscale("log")
        ax.set_yticks([1, 2, 3, 5, 10, 20])
        ax.yaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("mean link error after calibrate (mm)")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(a.output, metadata={"Date": None, "Creator": "kincal scripts/accuracy_curve.py"})


if __name__ == "__main__":
    main()
