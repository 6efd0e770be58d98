#!/usr/bin/python3
"""Prints the benchmark table: each kincal figure beside its peer's (same run) and the ratio.

Inputs: Google Benchmark JSON files (medians of repetitions) and bench/reference/identify_scipy.py's
output in the same shape. A target is a ratio (peer / kincal, "x") or an absolute bound ("<=").
"""
import json
import platform
import sys

# (what, kincal benchmark, peer benchmark, peer name, target ratio, target time ns)
PAIRS = [
    ("FK dh6, one posture (full pose)", "kincalFk/dh6", "kdlFk/dh6", "KDL", 3.0, None),
    ("FK dh12, one posture (full pose)", "kincalFk/dh12", "kdlFk/dh12", "KDL", 2.8, None),
    ("FK + body-param. Jacobian dh6", "kincalFkJacobian/dh6", None, None, None, None),
    ("FK + body-param. Jacobian dh12", "kincalFkJacobian/dh12", None, None, None, None),
    ("FK + joint Jacobian dh6", "kincalFkJointJacobian/dh6", "kdlFkJointJacobian/dh6", "KDL 6xn", None, None),
    ("FK + joint Jacobian dh12", "kincalFkJointJacobian/dh12", "kdlFkJointJacobian/dh12", "KDL 6xn", None, None),
    ("swing 2000, FK per sample dh6", "kincalSwing/dh6", "kdlSwing/dh6", "KDL", None, None),
    ("swing 2000, FK per sample dh12", "kincalSwing/dh12", "kdlSwing/dh12", "KDL", None, None),
    ("swing 2000, batch positions dh6", "kincalSwingBatch/dh6", "kdlSwing/dh6", "KDL", 5.0, None),
    ("swing 2000, batch positions dh12", "kincalSwingBatch/dh12", "kdlSwing/dh12", "KDL", 5.0, None),
    ("swing 2000, batch pos+speed dh6", "kincalSwingSpeed/dh6", "kdlSwingSpeed/dh6", "KDL vel", 5.0, None),
    ("swing 2000, batch pos+speed dh12", "kincalSwingSpeed/dh12", "kdlSwingSpeed/dh12", "KDL vel", 5.0, None),
]
# The identification targets: the solve (the problem built: what the "≈ 1.1 µs as one QR"
# and "≈ 14.6 µs in Ceres LM" measure) within 2 µs (linear_qr) and 20 µs (ceres_lm); the whole
# stage as a user calls it (refusal checks, covariance, singular values, the Estimate) through
# ceres_lm within 20 µs too; kincal's default path — `kincal identify`'s auto, linear_qr for this
# linear problem — 300× scipy's default lm and 50× scipy trf with an analytic Jacobian.
for n in (2, 4, 8):
    PAIRS += [
        (f"identify 5 lengths, {n} t., default (linear_qr)", f"identifyBench/linear_qr_{n}",
         f"scipy_lm/identify/{n}", "scipy lm", 300.0, None),
        (f"  same, vs scipy trf+jac", f"identifyBench/linear_qr_{n}",
         f"scipy_trf/identify/{n}", "scipy trf", 50.0, None),
        (f"  solve alone (problem built), linear_qr", f"solveBench/linear_qr_{n}",
         f"scipy_lm/identify/{n}", "scipy lm", None, 2000.0),
        (f"identify 5 lengths, {n} t., ceres_lm", f"identifyBench/ceres_lm_{n}",
         f"scipy_lm/identify/{n}", "scipy lm", None, 20000.0),
        (f"  solve alone (problem built), ceres_lm", f"solveBench/ceres_lm_{n}",
         f"scipy_lm/identify/{n}", "scipy lm", None, 20000.0),
        (f"identify 5 lengths, {n} t., nlopt", f"identifyBench/nlopt_simplex_{n}",
         f"scipy_lm/identify/{n}", "scipy lm", None, None),
    ]
PAIRS += [
    ("  solve alone (problem built), 4 t., nlopt", "solveBench/nlopt_simplex_4", "scipy_lm/identify/4", "scipy lm",
     None, None),
    ("calibrate +5 offsets, 8 touches, ceres_lm", "calibrateBench/ceres_lm_8", "scipy_lm/calibrate/8",
     "scipy lm", None, None),
    ("  same, ceres_lm vs scipy trf+jac", "calibrateBench/ceres_lm_8", "scipy_trf/calibrate/8",
     "scipy trf", None, None),
    ("calibrate +5 offsets, 8 touches, nlopt", "calibrateBench/nlopt_simplex_8", "scipy_lm/calibrate/8",
     "scipy lm", None, None),
]
# The session read's integration alone (MountSolver::integrate, 180 001 solves).
PAIRS += [("mount-model integration alone, 60 s dh6", "mountIntegrate", None, None, None, None),
          ("  same, no condition estimates (calibrate)", "mountIntegrateNoRcond", "mountIntegrate", "with rcond",
           None, None)]

# Hand-written kernels beside Eigen's decompositions (bench_linalg; ratio = Eigen's time / ours).
for what, key in (("thin SVD of J*D, 6x5 (identify, 2 t.)", "t2"), ("thin SVD of J*D, 12x5 (4 t.)", "t4"),
                  ("thin SVD of J*D, 24x5 (8 t.)", "t8"), ("thin SVD of J*D, 36x10 (calibrate)", "calibrate_t12")):
    PAIRS += [(what, f"svdOwn/{key}", f"svdJacobi/{key}", "JacobiSVD", None, None)]
PAIRS += [
    ("  24x5, vs fixed-size JacobiSVD", "svdOwn/t8", "svdJacobiFixed24x5", "Jacobi 24x5", None, None),
    ("  24x5, vs BDCSVD", "svdOwn/t8", "svdBdc/t8", "BDCSVD", None, None),
    ("  36x10, vs BDCSVD", "svdOwn/calibrate_t12", "svdBdc/calibrate_t12", "BDCSVD", None, None),
    ("mount-model QR 6x6, Eigen ColPivHouseholderQR", "mountQrEigenDynamic", "mountQrOwn", "own (old)", None, None),
    ("  same, fixed-size 6x6", "mountQrEigenFixed", "mountQrOwn", "own (old)", None, None),
]


def fmt(ns):
    if ns >= 1e6:
        return f"{ns / 1e6:.2f} ms"
    if ns >= 1e3:
        return f"{ns / 1e3:.2f} us"
    return f"{ns:.0f} ns"


# (what, benchmark, target MB/s): throughput rows, MB = 10^6 bytes of .lvm text.
THROUGHPUT = [
    ("gyro_adc: .lvm parse alone (60 s, 6 ch, 1 kHz)", "lvmParse", 100.0),
    ("gyro_adc: whole session read (parse..relative)", "gyroAdcSession", None),
    ("  same, glibc's default malloc (as before)", "gyroAdcSessionDefaultMalloc", None),
    ("SHA-256 of the .lvm, OpenSSL EVP (sha256Hex)", "sha256Evp", None),
    ("  same, the hand-written code it replaced", "sha256Own", None),
]
# (what, bench_startup.py key, bound ms CPU): whole processes, beside the baseline of the same run.
STARTUP = [
    ("kincal fk --model dh6 (process, CPU)", "fk", 8.0),
    ("kincal identify, 4 touches (process, CPU)", "identify", 12.0),
    ("  fk, libhdf5 + libmatio preloaded (linked)", "fk_linked", None),
    ("  identify, the same preloaded (linked)", "identify_linked", None),
    ("  kincal --version (process floor, CPU)", "version", None),
    ("  kincal plugins (every plugin, CPU)", "plugins", None),
    ("  C++ hello, iostream (machine floor, CPU)", "cxx_floor", None),
]

medians = {}
rates = {}
context = {}
batch = None
startup = None
for path in sorted(sys.argv[1:], key=lambda p: p.endswith("problems.json")):
    if path.endswith("problems.json"):
        continue
    with open(path) as f:
        doc = json.load(f)
    context = doc.get("context") or context
    batch = doc.get("batch", batch)
    startup = doc.get("startup", startup)
    for b in doc["benchmarks"]:
        if b.get("aggregate_name") == "median":
            # CPU time: the machine is shared, so wall time includes other jobs' slices.
            medians[b["run_name"]] = b.get("cpu_time", b["real_time"]) * {"ns": 1, "us": 1e3, "ms": 1e6}[b["time_unit"]]
            if "bytes_per_second" in b:
                rates[b["run_name"]] = b["bytes_per_second"] / 1e6

print(f"machine: {platform.node()} {context.get('num_cpus', '?')} cpus, {context.get('date', '')}")
print(f"{'what':42} {'kincal':>10} {'peer':>10} {'peer name':>10} {'ratio':>8} {'target':>9}")
missing = []
for what, mine, peer, peer_name, target, bound in PAIRS:
    if mine not in medians:
        missing.append(mine)
        continue
    line = f"{what:42} {fmt(medians[mine]):>10}"
    status = []
    if peer and peer in medians:
        ratio = medians[peer] / medians[mine]
        line += f" {fmt(medians[peer]):>10} {peer_name:>10} {ratio:7.2f}x"
        if target:
            line += f" {target:7.1f}x"
            status.append("ok" if ratio >= target else f"MISSED ({ratio / target:.2f} of it)")
    else:
        line += " " * 39
    if bound:
        line += f" <={fmt(bound)}"
        status.append("ok" if medians[mine] <= bound else f"MISSED ({medians[mine] / bound:.1f}x over)")
    print(line + (" " + ", ".join(status) if status else ""))
for what, mine, target in THROUGHPUT:
    if mine not in medians:
        continue
    line = f"{what:42} {fmt(medians[mine]):>10} {rates.get(mine, 0):8.1f} MB/s"
    if target:
        line += f" {'':18} >={target:.0f} MB/s " + ("ok" if rates.get(mine, 0) >= target else
                                                 f"MISSED ({rates.get(mine, 0) / target:.2f} of it)")
    print(line)
if "gyroAdcSession" in medians:
    bound = 15e6
    ok = "ok" if medians["gyroAdcSession"] <= bound else f"MISSED ({medians['gyroAdcSession'] / bound:.1f}x over)"
    print(f"{'  whole session read: target':42} {fmt(medians['gyroAdcSession']):>10} <={fmt(bound)} {ok}")
if startup:
    base = startup["baseline"]["cpu_ms"]
    for what, key, bound in STARTUP:
        if key not in startup:
            continue
        ms = startup[key]["cpu_ms"]
        line = f"{what:42} {ms:7.2f} ms {base:7.2f} ms   baseline {base / ms:7.2f}x"
        if key == "cxx_floor":  # not kincal: no ratio
            line = f"{what:42} {ms:7.2f} ms"
        if bound:
            line += f"  <={bound:.0f} ms " + ("ok" if ms <= bound else f"MISSED ({ms / bound:.1f}x over)")
        print(line)
    print(f"{'  (baseline: every plugin + libhdf5 + libmatio, as before; median of ' + str(startup['fk']['runs']) + ' runs)':42}")
if batch:
    j1, j2, small = batch["j1_200"], batch["j2_200"], batch["j1_50"]
    def rate(run):
        per_s = 200 / run["seconds"]
        return f"{per_s:8.1f} sessions/s (>=100 " + ("ok" if per_s >= 100 else f"MISSED ({per_s / 100:.2f} of it)") + ")"
    print(f"{'kincal batch, 200 sessions, -j 1':42} {j1['seconds']:8.2f} s {rate(j1)}"
          f"  peak {j1['peak_rss_kb'] / 1024:.0f} MB")
    if "j1_200_no_sensor" in batch:
        plain = batch["j1_200_no_sensor"]
        print(f"{'  same, no gyro self-calibration, -j 1':42} {plain['seconds']:8.2f} s {rate(plain)}"
              f"  peak {plain['peak_rss_kb'] / 1024:.0f} MB")
    speedup = j1["seconds"] / j2["seconds"]
    print(f"{'kincal batch, 200 sessions, -j 2':42} {j2['seconds']:8.2f} s {200 / j2['seconds']:8.1f} sessions/s"
          f"  peak {j2['peak_rss_kb'] / 1024:.0f} MB  speed-up {speedup:.2f}x (>=1.8x "
          + ("ok" if speedup >= 1.8 else f"MISSED ({speedup / 1.8:.2f} of it)") + ")")
    growth = j1["peak_rss_kb"] / small["peak_rss_kb"]
    print(f"{'  peak memory, 200 vs 50 sessions (-j 1)':42} {j1['peak_rss_kb'] / 1024:6.0f} MB vs "
          f"{small['peak_rss_kb'] / 1024:.0f} MB: x{growth:.2f} "
          + ("ok (does not grow)" if growth < 1.1 else "GROWS"))
if missing:
    print("not measured in this run: " + ", ".join(missing))
