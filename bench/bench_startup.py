#!/usr/bin/python3
"""Whole-process CPU time of short kincal commands (user + system, the counters /usr/bin/time reads,
here from wait4() with microsecond resolution instead of /usr/bin/time's 10 ms), median of N runs,
the commands interleaved at random so that a busy spell of the shared machine falls on all alike.

The baseline, measured in the same run: `kincal plugins` (every plugin loaded, as every command
did before it loaded only the plugins it names) with libhdf5 and libmatio preloaded (the core
library linked HDF5, and with it ~30 libraries, before the result file code became a module opened
at the first result file; the command line linked matio, which links HDF5 too). fk and identify
are also run with the two preloaded ("linked"): what this change alone saves. CXX_FLOOR, when
given, is a C++ program that prints one line through iostream (bench_cxx_floor): what any C++
process costs on this machine (exec, the loader, libstdc++'s relocations and start-up).

Usage: bench_startup.py KINCAL WORK_DIR OUT.json [RUNS] [CXX_FLOOR]
"""
import json
import os
import random
import statistics
import subprocess
import sys

kincal, work, out = sys.argv[1], sys.argv[2], sys.argv[3]
runs = int(sys.argv[4]) if len(sys.argv) > 4 else 30
os.makedirs(work, exist_ok=True)


def run_json(*args):
    p = subprocess.run([kincal, *args], capture_output=True, text=True, check=True)
    return json.loads(p.stdout)


# Four dh6 touches made with `kincal fk` (the thesis subject), as a user's script would.
rng = random.Random(4)
touches = []
for i in range(4):
    q = [rng.uniform(-0.6, 0.6) for _ in range(6)]
    q[3] = rng.uniform(0.1, 1.2)
    end = run_json("fk", "--model", "dh6", "--q", ",".join(repr(v) for v in q), "--json")["end"]
    touches.append({"id": f"T{i + 1}", "target": end["position"], "q": q})
touches_path = os.path.join(work, "touches4.json")
with open(touches_path, "w") as f:
    json.dump({"touches": touches}, f)

# Debian 12's libhdf5 and matio, which libkincal and the command line linked before.
linked = [f for f in ("/usr/lib/x86_64-linux-gnu/libhdf5_serial.so.103", "/usr/lib/x86_64-linux-gnu/libmatio.so.11")
          if os.path.exists(f)]
preload = {"LD_PRELOAD": ":".join(linked)} if linked else {}
fk = [kincal, "fk", "--model", "dh6", "--q", "0,0,0,0,0,0"]
identify = [kincal, "identify", "--model", "dh6", "--touches", touches_path]
commands = {
    "version": ([kincal, "--version"], {}),
    "fk": (fk, {}),
    "identify": (identify, {}),
    "fk_linked": (fk, preload),
    "identify_linked": (identify, preload),
    "plugins": ([kincal, "plugins"], {}),
    "baseline": ([kincal, "plugins"], preload),
}
if len(sys.argv) > 5:
    commands["cxx_floor"] = ([sys.argv[5]], {})
cpu = {name: [] for name in commands}
order = [name for name in commands for _ in range(runs)]
random.Random(1).shuffle(order)
for name in order:
    argv, extra = commands[name]
    p = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env={**os.environ, **extra})
    _, status, usage = os.wait4(p.pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"bench_startup: {' '.join(argv)} failed")
    cpu[name].append((usage.ru_utime + usage.ru_stime) * 1e3)
with open(out, "w") as f:
    json.dump({"startup": {name: {"cpu_ms": statistics.median(v), "min_ms": min(v), "runs": len(v)}
                           for name, v in cpu.items()}, "benchmarks": []}, f)
