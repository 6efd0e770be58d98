"""What a kincal process loads: fk and identify start without libhdf5, matio, libcrypto, Ceres or
NLopt (the loader's own list, LD_DEBUG=files); the first result file opens the HDF5 module next
to libkincal, the first .mat export matio; a libkincal without its module says so, exit 2."""
import json
import os
import re
import shutil

from clitest import KINCAL, check, finish, run, scratch

HEAVY = ["libhdf5", "libmatio", "libcrypto", "libceres", "libnlopt", "libcurl", "libkincal_hdf5"]


def loaded(*args, env=None):
    """Exit code and the shared objects the loader opened (file names), from LD_DEBUG=files."""
    e = dict(os.environ if env is None else env)
    e["LD_DEBUG"] = "files"
    rc, so, se = run(*args, env=e)
    files = set()
    for line in se.splitlines():
        m = re.search(r"file=(\S+) \[\d+\];\s+(needed|dynamically loaded) by", line)
        if m:
            files.add(os.path.basename(m.group(1)))
    return rc, so, se, files


def heavy(files):
    return sorted(f for f in files if any(f.startswith(h) for h in HEAVY))


tmp = scratch("kincal_startup_")

rc, so, se, files = loaded("--version")
check(rc == 0 and heavy(files) == [], f"--version: rc {rc}, loaded {heavy(files)}")
check("libkincal.so.0" in files, f"--version: libkincal not in the loader's list {sorted(files)}")

rc, so, se, files = loaded("fk", "--model", "dh6", "--q", "0,0,0,0,0,0", "--json")
check(rc == 0, f"fk: rc {rc} {se[-500:]}")
check(heavy(files) == [], f"fk loaded {heavy(files)}")
check("libkincal_model_dh6.so" in files, f"fk: the dh6 plugin not loaded: {sorted(files)}")

# The loader never looks for a library in the current directory: no relative "trying file=" in
# LD_DEBUG=libs (a build RPATH padded with ':' for install has an empty entry, which means ".").
# fk loads the CLI's libraries and the dh6 plugin; inspect the HDF5 module and libhdf5 through it.
for args in (["fk", "--model", "dh6", "--q", "0,0,0,0,0,0"], ["inspect", "tests/golden/s01.h5"]):
    rc, so, se = run(*args, env=dict(os.environ, LD_DEBUG="libs"))
    tried = re.findall(r"trying file=(\S+)", se)
    check(rc == 0 and tried and all(os.path.isabs(f) for f in tried),
          f"{args[0]}: the loader tried relative paths {[f for f in tried if not os.path.isabs(f)][:3]}")

# identify with two touches made by fk: the model and the default solver, nothing heavy.
touches = []
for i, q in enumerate([[0.1, 0.2, -0.3, 0.5, 0.1, -0.2], [-0.4, 0.1, 0.2, 0.9, -0.3, 0.4],
                       [0.3, -0.2, 0.4, 0.3, 0.2, 0.1], [0.0, 0.5, -0.1, 1.1, -0.2, -0.4]]):
    rc, so, se = run("fk", "--model", "dh6", "--q", ",".join(map(repr, q)), "--json")
    touches.append({"id": f"T{i + 1}", "target": json.loads(so)["end"]["position"], "q": q})
touches_path = os.path.join(tmp, "touches.json")
with open(touches_path, "w") as f:
    json.dump({"touches": touches}, f)
rc, so, se, files = loaded("identify", "--model", "dh6", "--touches", touches_path)
check(rc == 0, f"identify: rc {rc} {se[-500:]}")
check(heavy(files) == [], f"identify loaded {heavy(files)}")

# Reading a result file opens the module (and libhdf5 through it), from libkincal's folder.
golden = "tests/golden/s01.h5"
rc, so, se, files = loaded("inspect", golden)
check(rc == 0, f"inspect: rc {rc} {se[-500:]}")
check("libkincal_hdf5.so" in files, f"inspect: the HDF5 module not loaded: {heavy(files)}")
check(any(f.startswith("libhdf5") for f in files), f"inspect: libhdf5 not loaded: {heavy(files)}")
check(not any(f.startswith("libmatio") for f in files), f"inspect loaded matio: {heavy(files)}")

# The .mat export opens matio.
mat = os.path.join(tmp, "s01.mat")
rc, so, se, files = loaded("export", golden, "--format", "mat", "-o", mat)
check(rc == 0 and os.path.getsize(mat) > 0, f"export mat: rc {rc} {se[-500:]}")
check(any(f.startswith("libmatio") for f in files), f"export mat: matio not loaded: {heavy(files)}")

# A libkincal whose folder has no HDF5 module: the result file is refused naming the module, exit 2;
# fk still runs.
lib_dir = os.path.join(os.path.dirname(os.path.realpath(KINCAL)), "lib")
alone = os.path.join(tmp, "lib")
os.makedirs(alone)
for name in os.listdir(lib_dir):
    if name.startswith("libkincal.so"):
        shutil.copy(os.path.join(lib_dir, name), os.path.join(alone, name), follow_symlinks=True)
# (this copy finds no plugin folder next to it: the build's is named)
env = dict(os.environ, LD_LIBRARY_PATH=alone,
           KINCAL_PLUGIN_PATH=os.path.join(os.path.dirname(os.path.realpath(KINCAL)), "plugins"))
rc, so, se = run("inspect", golden, env=env)
want = os.path.join(alone, "libkincal_hdf5.so") + ": cannot load the HDF5 module (HDF5 result files): "
check(rc == 2 and se.startswith("kincal inspect: " + want) and "hint: reinstall kincal" in se,
      f"inspect without the module: rc {rc}, stderr {se!r}")
rc, so, se = run("fk", "--model", "dh6", "--q", "0,0,0,0,0,0", env=env)
check(rc == 0, f"fk without the module: rc {rc} {se}")

finish()
