"""Rows: every read is bounded and every file is what it claims to be — regular files only, the
input size limit, the JSON nesting limit, and HDF5 files whose links loop, nest too deep or
declare more data than they hold."""
import json
import os

from bad_input.fixtures import (Case, copy, demo_config, directory, edited_json, fifo,
                                nested_json, session)

S02 = "data/samples/s02/session.json"


def recording_at(path):
    """s02's session.json with its recording at `path` (the sha256 left out)."""
    def edit(d):
        d["files"] = [{"path": path, "format": "lvm"}]
    return edited_json(S02, edit)


def nested_objects(prefix, depth):
    """A JSON text `prefix` + {"a": {"a": ... }} nested `depth` deep + the closing of prefix."""
    def make(path):
        with open(path, "w") as f:
            f.write(prefix + '{"a":' * depth + "1" + "}" * depth + "}" * prefix.count("{"))
    return make


def touch_file_nested(depth):
    def make(path):
        with open(path, "w") as f:
            f.write('{"touches": [' + "[" * depth + "]" * depth + "]}")
    return make


def h5(build):
    """An HDF5 file made by `build(h5py.File)` (h5py of /usr/bin/python3)."""
    def make(path):
        import h5py
        with h5py.File(path, "w") as f:
            build(f)
    return make


def soft_cycle(f):
    f.create_group("a/b")
    f["a/b/loop"] = __import__("h5py").SoftLink("/a")


def hard_cycle(f):
    f.create_group("a/b")
    f["a/b/up"] = f["a"]


def external_link(f):
    f.create_group("a")
    f["a/outside"] = __import__("h5py").ExternalLink("/etc/other.h5", "/")


def deep_groups(f):
    g = f
    for _ in range(5000):
        g = g.create_group("g")


def huge_dataset(f):
    f["trajectory/t"] = [0.0, 0.01]
    f.create_dataset("trajectory/q", shape=(1000000000, 6), dtype="f8")


def replay_config(h5_path):
    """A run config reading an HDF5 file through file_replay, the trajectory stage alone."""
    return json.dumps({"schema_version": 1, "model": {"plugin": "dh6"},
                       "sensor": {"plugin": "file_replay", "file": h5_path},
                       "trajectory": {"swing": "trajectory"}})


def now_a_directory(path):
    """Replaces the file just copied to `path` by an empty folder."""
    os.remove(path)
    os.makedirs(path)


def limit(n):
    return {"KINCAL_MAX_INPUT_BYTES": str(n)}


RUN = ["run", "{d}/c.json", "-o", "{d}/out.h5"]

CASES = [
    # --- regular files only
    Case("run: config is /dev/zero", ["run", "/dev/zero", "-o", "{d}/out.h5"], 2,
         "/dev/zero: is not a regular file (a character device); expected a run config", timeout=20),
    Case("run: config is a directory (named so)", ["run", "{d}/cfg", "-o", "{d}/out.h5"], 2,
         "cfg: is a directory; expected a run config", files={"cfg": directory()}),
    Case("run: config is a FIFO", ["run", "{d}/cfg", "-o", "{d}/out.h5"], 2,
         "cfg: is not a regular file (a FIFO)", files={"cfg": fifo()}, timeout=20),
    Case("run: session.json is a directory", RUN, 2, "session.json: is a directory; expected a session.json",
         files={"c.json": demo_config(), "s/session.json": directory()}),
    Case("run: session.json is /dev/zero", RUN, 2, "/dev/zero: is not a regular file (a character device)",
         files={"c.json": demo_config(session_path="/dev/zero")}, timeout=20),
    Case("run: files.path is /dev/zero", RUN, 2, "/dev/zero: is not a regular file (a character device)",
         files={"c.json": demo_config(), "s": session(), "s/session.json": recording_at("/dev/zero")},
         timeout=20),
    Case("run: files.path is a directory", RUN, 2, "rec.lvm: is a directory",
         files={"c.json": demo_config(), "s": session(), "s/rec.lvm": directory(),
                "s/session.json": recording_at("rec.lvm")}),
    Case("run: files.path is a FIFO", RUN, 2, "rec.lvm: is not a regular file (a FIFO)",
         files={"c.json": demo_config(), "s": session(), "s/rec.lvm": fifo(),
                "s/session.json": recording_at("rec.lvm")}, timeout=20),
    Case("run: truth.json is a directory", RUN, 2, "truth.json: is a directory",
         files={"c.json": demo_config(), "s": session(), "s/truth.json": now_a_directory}),
    Case("read-sensor: /dev/zero", ["read-sensor", "/dev/zero"], 2,
         "/dev/zero: is not a regular file (a character device)", timeout=20),
    Case("read-sensor: a directory", ["read-sensor", "{d}/x.lvm"], 2, "x.lvm: is a directory",
         files={"x.lvm": directory()}),
    Case("read-sensor: a FIFO", ["read-sensor", "{d}/x.lvm"], 2, "x.lvm: is not a regular file (a FIFO)",
         files={"x.lvm": fifo()}, timeout=20),
    Case("identify: touch file is /dev/zero", ["identify", "--model", "dh6", "--touches", "/dev/zero"], 2,
         "/dev/zero: is not a regular file (a character device); expected a touch file", timeout=20),
    Case("identify: touch file is a directory", ["identify", "--model", "dh6", "--touches", "{d}/t"], 2,
         "t: is a directory; expected a touch file", files={"t": directory()}),
    Case("simulate: config is /dev/zero", ["simulate", "/dev/zero", "-o", "{d}/out"], 2,
         "/dev/zero: is not a regular file (a character device)", timeout=20),
    Case("inspect: a directory", ["inspect", "{d}/r.h5"], 2, "r.h5: is a directory", files={"r.h5": directory()}),
    Case("inspect: /dev/zero", ["inspect", "/dev/zero"], 2, "/dev/zero: is not a regular file", timeout=20),
    Case("fk: --table is a directory", ["fk", "--model", "dh_table", "--table", "{d}/t", "--q", "0"], 2,
         "t: is a directory; expected a model description", files={"t": directory()}),
    Case("fk: --table nested 60,000 deep", ["fk", "--model", "dh_table", "--table", "{d}/t.json", "--q", "0"], 2,
         ["t.json: /0/0/0/0/0/0/0/0/0/0/", "nested deeper than 100 arrays and objects"],
         files={"t.json": nested_json(60000)}),
    # --- the input size limit
    Case("run: config larger than KINCAL_MAX_INPUT_BYTES", RUN, 2,
         "bytes is larger than the input size limit of 100 bytes (hint: set KINCAL_MAX_INPUT_BYTES",
         files={"c.json": demo_config()}, env=limit(100)),
    Case("run: recording larger than KINCAL_MAX_INPUT_BYTES", RUN, 2,
         ["recording.lvm: ", "bytes is larger than the input size limit of 200000 bytes"],
         files={"c.json": demo_config(), "s": session()}, env=limit(200000)),
    Case("KINCAL_MAX_INPUT_BYTES not a number", RUN, 2,
         "KINCAL_MAX_INPUT_BYTES: expected a whole number of bytes >= 1, got \"lots\"",
         files={"c.json": demo_config()}, env={"KINCAL_MAX_INPUT_BYTES": "lots"}),
    Case("KINCAL_MAX_INPUT_BYTES zero", RUN, 2, "KINCAL_MAX_INPUT_BYTES: expected a whole number of bytes >= 1",
         files={"c.json": demo_config()}, env=limit(0)),
    # --- the JSON nesting limit
    Case("run: config nested 60,000 deep", RUN, 2,
         "c.json: /0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/",
         files={"c.json": nested_json(60000)}),
    Case("run: config nested deep under a key", RUN, 2,
         ["c.json: /model/options/a/a/a/", "nested deeper than 100 arrays and objects; expected at most 100 levels"],
         files={"c.json": nested_objects('{"model": {"options": ', 60000)}),
    Case("run: session.json nested 60,000 deep", RUN, 2,
         ["session.json: /a/a/a/a", "nested deeper than 100 arrays and objects"],
         files={"c.json": demo_config(), "s/session.json": nested_objects("", 60000)}),
    Case("run: truth.json nested 60,000 deep", RUN, 2,
         ["truth.json: /notes/a/a/a/a", "nested deeper than 100 arrays and objects"],
         files={"c.json": demo_config(), "s": session(),
                "s/truth.json": nested_objects('{"schema_version": 1, "notes": ', 60000)}),
    Case("run: truth.json 1e999", RUN, 2,
         "truth.json: /lengths_mm/club (line 1, column 46): the number 1e999 is out of range",
         files={"c.json": demo_config(), "s": session(),
                "s/truth.json": lambda p: open(p, "w").write('{"schema_version": 1, "lengths_mm": {"club": 1e999}}')}),
    Case("identify: touch file nested 60,000 deep", ["identify", "--model", "dh6", "--touches", "{d}/t.json"], 2,
         ["t.json: /touches/0/0/0/0", "nested deeper than 100 arrays and objects"],
         files={"t.json": touch_file_nested(60000)}),
    Case("run: --set value nested 60,000 deep", RUN + ["--set", "/notes=" + "[" * 60000 + "]" * 60000], 2,
         ["--set /notes: /0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/", "nested deeper than 100 arrays and objects"],
         files={"c.json": demo_config()}),
    Case("simulate: config nested 60,000 deep", ["simulate", "{d}/c.json", "-o", "{d}/out"], 2,
         "c.json: /0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/",
         files={"c.json": nested_json(60000)}),
    # --- HDF5: link cycles, depth, declared sizes
    Case("inspect: HDF5 soft link cycle", ["inspect", "{d}/r.h5"], 2,
         "r.h5: /a/b/loop: links to a group read already (a link cycle or a second link to one group)",
         files={"r.h5": h5(soft_cycle)}),
    Case("inspect: HDF5 hard link cycle", ["inspect", "{d}/r.h5"], 2,
         "r.h5: /a/b/up: links to a group read already", files={"r.h5": h5(hard_cycle)}),
    Case("check: HDF5 soft link cycle", ["check", "{d}/r.h5", "--against", "{src}/tests/golden/s02.h5"], 2,
         "r.h5: /a/b/loop: links to a group read already", files={"r.h5": h5(soft_cycle)}),
    Case("inspect: HDF5 external link", ["inspect", "{d}/r.h5"], 2,
         "r.h5: /a/outside: an external or user-defined link; expected groups and datasets of this file only",
         files={"r.h5": h5(external_link)}),
    Case("check: HDF5 dataset declares 1e9 x 6", ["check", "{d}/r.h5", "--against", "{src}/tests/golden/s02.h5"], 2,
         "r.h5: /trajectory/q: declares 1000000000 x 6 values", files={"r.h5": h5(huge_dataset)}),
    Case("inspect: HDF5 5,000 nested groups", ["inspect", "{d}/r.h5"], 2,
         "groups nested deeper than 64; expected at most 64 levels", files={"r.h5": h5(deep_groups)}),
    Case("inspect: HDF5 dataset declares 1e9 x 6", ["inspect", "{d}/r.h5"], 2,
         "r.h5: /trajectory/q: declares 1000000000 x 6 values (48000000000 bytes), more than the whole file holds",
         files={"r.h5": h5(huge_dataset)}),
    Case("run: file_replay HDF5 dataset declares 1e9 x 6", ["run", "{d}/c.json", "-o", "{d}/out.h5"], 2,
         "r.h5: /trajectory/q: declares 1000000000 x 6 values (48000000000 bytes), more than the whole file holds",
         files={"r.h5": h5(huge_dataset), "c.json": lambda p: open(p, "w").write(
             replay_config(os.path.join(os.path.dirname(p), "r.h5")))}),
    Case("run: file_replay HDF5 is a directory", ["run", "{d}/c.json", "-o", "{d}/out.h5"], 2,
         "r.h5: is a directory", files={"r.h5": directory(), "c.json": lambda p: open(p, "w").write(
             replay_config(os.path.join(os.path.dirname(p), "r.h5")))}),
]
