#!/usr/bin/python3
"""The peer of bench_identify: the same dh6 problems solved with scipy.optimize.least_squares, as
a researcher would write it — numpy forward kinematics, method="lm" with its default
finite-difference Jacobian, and method="trf" with an analytic Jacobian.

Usage: identify_scipy.py PROBLEMS.json OUT.json  (OUT in Google Benchmark's JSON shape, medians
only, so scripts/bench_table.py merges it into the table).
"""
import json
import sys
import time
import timeit

import numpy as np
from scipy.optimize import least_squares

H = np.pi / 2
# dh6 (thesis Table 6): per row (d parameter index or None, a parameter index or None, alpha, home).
# Parameters: shoulder_height, shoulder_offset, upper_arm, forearm, club.
ROWS = [(0, 1, H, 0.0), (None, None, H, H), (None, 2, 0.0, np.pi), (None, 3, 0.0, 0.0),
        (None, None, H, H), (4, None, 0.0, 0.0)]


def frames(lengths, offsets, Q):
    """Every frame of every touch: origins o (n, 7, 3), z axes (n, 7, 3), x axes (n, 7, 3)."""
    n = Q.shape[0]
    R = np.tile(np.eye(3), (n, 1, 1))
    p = np.zeros((n, 3))
    os_, zs, xs = [p.copy()], [R[:, :, 2].copy()], [R[:, :, 0].copy()]
    for k, (di, ai, alpha, home) in enumerate(ROWS):
        d = lengths[di] if di is not None else 0.0
        a = lengths[ai] if ai is not None else 0.0
        th = home + offsets[k] + Q[:, k]
        c, s = np.cos(th), np.sin(th)
        ca, sa = np.cos(alpha), np.sin(alpha)
        A = np.zeros((n, 3, 3))
        A[:, 0, 0], A[:, 0, 1], A[:, 0, 2] = c, -s * ca, s * sa
        A[:, 1, 0], A[:, 1, 1], A[:, 1, 2] = s, c * ca, -c * sa
        A[:, 2, 1], A[:, 2, 2] = sa, ca
        t = np.stack([a * c, a * s, np.full(n, d)], axis=1)
        p = p + np.einsum("nij,nj->ni", R, t)
        R = R @ A
        os_.append(p.copy())
        zs.append(R[:, :, 2].copy())
        xs.append(R[:, :, 0].copy())
    return np.stack(os_, 1), np.stack(zs, 1), np.stack(xs, 1)


def make(problem, start):
    Q = np.array([t["q"] for t in problem["touches"]])
    T = np.array([t["target_mm"] for t in problem["touches"]])
    with_offsets = problem["offsets"]
    x0 = np.concatenate([start, np.zeros(5)]) if with_offsets else np.array(start)

    def split(x):
        return x[:5], (np.concatenate([x[5:], [0.0]]) if with_offsets else np.zeros(6))

    def residuals(x):
        lengths, offsets = split(x)
        o, _, _ = frames(lengths, offsets, Q)
        return (o[:, -1, :] - T).ravel()

    def jacobian(x):
        # dp/dd_k = z_{k-1}, dp/da_k = x_k, dp/doffset_k = z_{k-1} x (p_end - o_{k-1}).
        lengths, offsets = split(x)
        o, z, xa = frames(lengths, offsets, Q)
        n = Q.shape[0]
        J = np.zeros((n, 3, x.size))
        for k, (di, ai, _, _) in enumerate(ROWS):
            if di is not None:
                J[:, :, di] += z[:, k, :]
            if ai is not None:
                J[:, :, ai] += xa[:, k + 1, :]
        if with_offsets:
            for k in range(5):
                J[:, :, 5 + k] = np.cross(z[:, k, :], o[:, -1, :] - o[:, k, :])
        return J.reshape(n * 3, x.size)

    return x0, residuals, jacobian


def median_ns(fn, budget_s=0.4):
    fn()
    once = timeit.timeit(fn, number=1, timer=time.process_time)
    number = max(1, int(0.05 / max(once, 1e-9)))
    repeats = max(3, min(15, int(budget_s / max(once * number, 1e-9))))
    times = timeit.repeat(fn, number=number, repeat=repeats, timer=time.process_time)  # CPU time, as the C++ side
    return float(np.median(times)) / number * 1e9


def main():
    doc = json.load(open(sys.argv[1]))
    out = []
    for problem in doc["problems"]:
        start = problem.get("start_mm", doc["start_mm"])
        x0, fun, jac = make(problem, start)
        for method, kwargs in (("lm", {}), ("trf", {"jac": jac})):
            result = least_squares(fun, x0, method=method, **kwargs)
            ns = median_ns(lambda: least_squares(fun, x0, method=method, **kwargs))
            out.append({"run_name": f"scipy_{method}/{problem['name']}", "aggregate_name": "median",
                        "real_time": ns, "cpu_time": ns, "time_unit": "ns",
                        "nfev": int(result.nfev), "cost": float(result.cost)})
    json.dump({"context": {}, "benchmarks": out}, open(sys.argv[2], "w"), indent=1)


if __name__ == "__main__":
    main()
