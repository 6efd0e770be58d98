#!/usr/bin/env python3
"""kincal batch --shard I/N, kincal merge, --list-missing, --resume and kincal slurm-script, in
one process each (the real Slurm run is tests/slurm/). A generated dataset of 12 sessions in two
folders whose session folders share their names (g0/s001 and g1/s001): results are named by the
session's relative path. The merged summary equals the one-process batch's value by value
(kincal check --rtol 0 --atol 0); missing shards and sessions are named; inconsistent shards are
refused. The study: the merge of 3 shards equals the unsharded run bit for bit.
Run by ctest from the source folder: test_shard.py KINCAL SOURCE_DIR."""
import csv
import json
import os
import shutil
import subprocess
import sys

import h5py

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import clitest  # noqa: E402
from clitest import check, finish, run  # noqa: E402

TMP = clitest.scratch("kincal_test_shard_")
CONFIG = "configs/batch.json"  # file_replay + linear_qr: fast
N = 3


def fnv_shard(sid, count):
    """The shard of a session id: FNV-1a 64 of its UTF-8 bytes, modulo the count."""
    h = 0xcbf29ce484222325
    for b in sid.encode():
        h ^= b
        h = (h * 0x100000001b3) % (1 << 64)
    return h % count


def rows_of(path):
    with open(path) as f:
        return list(csv.DictReader(f))


# --- the dataset: g0/s001..s006, g1/s001..s006
ds = os.path.join(TMP, "ds")
subprocess.run(["/usr/bin/python3", "tests/slurm/make_dataset.py", TMP, "12", "2"], check=True)
for g in range(2):
    rc, so, se = run("simulate", os.path.join(TMP, f"simulate_g{g}.json"), "-o", os.path.join(ds, f"g{g}"))
    check(rc == 0, f"simulate g{g}: {rc} {se}")
IDS = sorted(f"g{g}/s{i:03d}" for g in range(2) for i in range(1, 7))

# --- one process: every session, results by relative path
ref = os.path.join(TMP, "ref")
rc, so, se = run("batch", ds, "--config", CONFIG, "-o", ref, "-j", "2")
check(rc == 0 and "batch: 12 sessions, 12 ok" in so, f"one-process batch: {rc} {so} {se}")
ref_rows = rows_of(os.path.join(ref, "summary.csv"))
check([r["session"] for r in ref_rows] == IDS, f"summary sessions {[r['session'] for r in ref_rows]}")
check(all(r["result"] == r["session"] + ".h5" for r in ref_rows), "result column = relative path + .h5")
check(all(os.path.isfile(os.path.join(ref, i + ".h5")) for i in IDS), "a result per session, by relative path")
with h5py.File(os.path.join(ref, "g0/s001.h5")) as a, h5py.File(os.path.join(ref, "g1/s001.h5")) as b:
    check(a["/input"].attrs["session"] != b["/input"].attrs["session"],
          "g0/s001 and g1/s001 keep results of their own")

# --- three shards, then the merge
out = os.path.join(TMP, "out")
per_shard = {}
for i in range(N):
    rc, so, se = run("batch", ds, "--config", CONFIG, "-o", out, "--shard", f"{i}/{N}")
    want = [s for s in IDS if fnv_shard(s, N) == i]
    per_shard[i] = want
    got = [r["session"] for r in rows_of(os.path.join(out, "shards", f"{i}-of-{N}.csv"))]
    check(rc == 0 and f"shard {i}/{N} ({len(want)} of the dataset's 12 sessions)" in so, f"shard {i}: {rc} {so} {se}")
    check(got == want, f"shard {i} sessions {got}, expected {want}")
    check(not os.path.exists(os.path.join(out, "summary.csv")), f"shard {i} wrote no summary.csv")
check(all(per_shard[i] for i in range(N)), f"every shard has sessions: {per_shard}")
rc, so, se = run("merge", out)
check(rc == 0 and "merge of 3 shards: 12 sessions, 12 ok" in so, f"merge: {rc} {so} {se}")
rc, so, se = run("check", os.path.join(out, "summary.h5"), "--against", os.path.join(ref, "summary.h5"),
                 "--rtol", "0", "--atol", "0")
check(rc == 0 and "1 compared, 0 differ" in so, f"merged summary.h5 = one-process summary.h5: {so}")
merged = rows_of(os.path.join(out, "summary.csv"))
strip = lambda rows: [{k: v for k, v in r.items() if k != "seconds"} for r in rows]  # noqa: E731
check(strip(merged) == strip(ref_rows), "merged summary.csv = one-process summary.csv but for the seconds")
rc, so, se = run("merge", out)
check(rc == 2 and "summary.csv: exists already" in se, f"merge again without --force: {rc} {se}")

# --- --shard slurm reads the job array's variables
env = dict(os.environ, SLURM_ARRAY_TASK_ID="1", SLURM_ARRAY_TASK_COUNT=str(N))
sl = os.path.join(TMP, "slurm_env")
p = subprocess.run([clitest.KINCAL, "batch", ds, "--config", CONFIG, "-o", sl, "--shard", "slurm"],
                   capture_output=True, text=True, env=env)
check(p.returncode == 0 and [r["session"] for r in rows_of(os.path.join(sl, "shards", f"1-of-{N}.csv"))] == per_shard[1],
      f"--shard slurm = shard 1/{N}: {p.returncode} {p.stderr}")
env = dict(os.environ, SLURM_ARRAY_TASK_ID="5", SLURM_ARRAY_TASK_MIN="4", SLURM_ARRAY_TASK_MAX="6")
sl2 = os.path.join(TMP, "slurm_env2")
p = subprocess.run([clitest.KINCAL, "batch", ds, "--config", CONFIG, "-o", sl2, "--shard", "slurm"],
                   capture_output=True, text=True, env=env)
check(p.returncode == 0 and os.path.isfile(os.path.join(sl2, "shards", f"1-of-{N}.csv")),
      f"--shard slurm from the array's min/max (task 5 of 4-6 = shard 1/3): {p.returncode} {p.stderr}")

# --- a shard that never ran and a session whose row is lost: named, listed, rerun alone
part = os.path.join(TMP, "part")
for i in (0, 1):
    run("batch", ds, "--config", CONFIG, "-o", part, "--shard", f"{i}/{N}")
lost = per_shard[0][0]
os.remove(os.path.join(part, "rows", lost + ".json"))  # what a task killed before it wrote the row leaves
rc, so, se = run("merge", part)
expected_missing = sorted([lost] + per_shard[2], key=IDS.index)
check(rc == 2 and f"{len(expected_missing)} of 12 sessions missing" in se and
      f"{lost} (shard 0/3: no row)" in se and f"{per_shard[2][0]} (shard 2/3: its shard never started)" in se and
      f"--shard 2/3 --resume ({len(per_shard[2])} sessions)" in se, f"merge names the missing: {rc} {se}")
check(not os.path.exists(os.path.join(part, "summary.csv")), "no summary while sessions are missing")
rc, so, se = run("merge", part, "--list-missing")
check(rc == 0 and so.split() == expected_missing, f"--list-missing: {rc} {so!r}")
rc, so, se = run("batch", ds, "--config", CONFIG, "-o", part, "--shard", f"0/{N}")
check(rc == 2 and "exists already" in se and "--resume" in se, f"shard again without --resume: {rc} {se}")
rc, so, se = run("batch", ds, "--config", CONFIG, "-o", part, "--shard", f"0/{N}", "--resume")
check(rc == 0 and f"{len(per_shard[0]) - 1} complete already (--resume), 1 run" in so and "[1/1] " + lost in se,
      f"--resume reruns the lost session only: {so} {se}")
rc, so, se = run("batch", ds, "--config", CONFIG, "-o", part, "--shard", f"2/{N}", "--resume")
check(rc == 0 and f"0 complete already (--resume), {len(per_shard[2])} run" in so, f"shard 2 run late: {so}")
rc, so, se = run("merge", part, "--list-missing")
check(rc == 0 and so == "", f"nothing missing: {so!r}")
rc, so, se = run("merge", part)
rc2, so2, _ = run("check", os.path.join(part, "summary.h5"), "--against", os.path.join(ref, "summary.h5"),
                  "--rtol", "0", "--atol", "0")
check(rc == 0 and rc2 == 0, f"completed set merges to the one-process summary: {rc} {se} {so2}")

# --- shards of several folders; inconsistent shards refused
a, b = os.path.join(TMP, "a"), os.path.join(TMP, "b")
run("batch", ds, "--config", CONFIG, "-o", a, "--shard", "0/2")
run("batch", ds, "--config", CONFIG, "-o", b, "--shard", "1/2")
merged_ab = os.path.join(TMP, "ab")
rc, so, se = run("merge", a, b, "-o", merged_ab)
rc2, so2, _ = run("check", os.path.join(merged_ab, "summary.h5"), "--against", os.path.join(ref, "summary.h5"),
                  "--rtol", "0", "--atol", "0")
check(rc == 0 and rc2 == 0, f"merge of two shard folders: {rc} {se} {so2}")
rc, so, se = run("merge", a, a)
check(rc == 2 and "shard 0 of 2 twice" in se, f"the same shard twice: {rc} {se}")
c = os.path.join(TMP, "c")
run("batch", ds, "--config", CONFIG, "-o", c, "--shard", "1/2", "--set", "/solver/plugin=\"ceres_lm\"")
rc, so, se = run("merge", a, c, "-o", os.path.join(TMP, "ac"))
check(rc == 2 and "the shards ran different configs" in se and "c/shards/1-of-2.json" in se,
      f"different configs refused: {rc} {se}")
d = os.path.join(TMP, "d")
run("batch", ds, "--config", CONFIG, "-o", d, "--shard", "1/3")
rc, so, se = run("merge", a, d, "-o", os.path.join(TMP, "ad"))
check(rc == 2 and "shard 1 of 3, but" in se and "is a shard of 2" in se, f"different shard counts: {rc} {se}")

# --- slurm-script: the two sbatch scripts and the submit script
sdir = os.path.join(TMP, "cluster")
rc, so, se = run("slurm-script", ds, "--config", CONFIG, "--array", "4", "-o", sdir, "--partition", "debug",
                 "--time", "00:10:00", "--mem", "1G", "-j", "2")
check(rc == 0 and "12 sessions in 4 shards" in so, f"slurm-script: {rc} {so} {se}")
batch_sh = open(os.path.join(sdir, "slurm", "batch.sbatch")).read()
merge_sh = open(os.path.join(sdir, "slurm", "merge.sbatch")).read()
submit_sh = open(os.path.join(sdir, "slurm", "submit.sh")).read()
for line in ("#SBATCH --array=0-3", "#SBATCH --partition=debug", "#SBATCH --time=00:10:00", "#SBATCH --mem=1G",
             "#SBATCH --cpus-per-task=2", f"batch '{os.path.abspath(ds)}' --config '{os.path.abspath(CONFIG)}' -o "
             f"'{os.path.abspath(sdir)}' --shard slurm --resume -j 2"):
    check(line in batch_sh, f"batch.sbatch has {line!r}:\n{batch_sh}")
check(f"merge '{os.path.abspath(sdir)}' --force" in merge_sh and "--mem" not in merge_sh, f"merge.sbatch:\n{merge_sh}")
check("--dependency=afterok:\"$array\"" in submit_sh, f"submit.sh chains the merge:\n{submit_sh}")
check(subprocess.run(["bash", "-n", os.path.join(sdir, "slurm", "submit.sh")]).returncode == 0, "submit.sh parses")
rc, so, se = run("slurm-script", ds, "--array", "4", "-o", sdir)
check(rc == 2 and "exists already" in se, f"slurm-script over existing scripts: {rc} {se}")

# --- the study: 3 shards merged = the unsharded run, bit for bit
study = "configs/study_smoke.json"
whole = os.path.join(TMP, "study_whole.h5")
rc, so, se = run("study", study, "-o", whole, "--subjects", "3", "-j", "2")
check(rc == 0, f"study unsharded: {rc} {se}")
shards = []
for i in range(N):
    path = os.path.join(TMP, f"study_{i}.h5")
    rc, so, se = run("study", study, "-o", path, "--subjects", "3", "--shard", f"{i}/{N}")
    check(rc == 0 and f"shard {i}/{N}: 2 of 6 trials" in so, f"study shard {i}: {rc} {so} {se}")
    shards.append(path)
merged_study = os.path.join(TMP, "study_merged.h5")
rc, so, se = run("study", study, "-o", merged_study, "--subjects", "3", "--merge", *shards)
check(rc == 0 and "2 cells x 3 subjects" in so, f"study merge: {rc} {so} {se}")
rc, so, se = run("check", merged_study, "--against", whole, "--rtol", "0", "--atol", "0")
check(rc == 0 and "1 compared, 0 differ" in so, f"merged study = unsharded, bit for bit: {so}")
with h5py.File(merged_study) as m, h5py.File(whole) as w:
    for cell in w["/cells"]:
        for name in ("calibrate_error", "calibrate_sigma", "seed", "crlb_sigma", "miss_mm"):
            x, y = m[f"/cells/{cell}/{name}"][()], w[f"/cells/{cell}/{name}"][()]
            check(x.tobytes() == y.tobytes(), f"{cell}/{name} byte for byte")
rc, so, se = run("study", study, "-o", os.path.join(TMP, "s2.h5"), "--subjects", "3", "--merge", shards[0], shards[2])
check(rc == 2 and "2 of 6 trials missing" in se and "shards not given: 1/3" in se, f"a shard left out: {rc} {se}")
rc, so, se = run("study", study, "-o", os.path.join(TMP, "s3.h5"), "--subjects", "4", "--merge", *shards)
check(rc == 2 and "a shard of another study" in se, f"shards of another subject count: {rc} {se}")

finish()
