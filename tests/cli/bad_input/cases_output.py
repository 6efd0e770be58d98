"""Rows: output files. An output is never an input of the same run (by file identity: another
spelling or a hard link of the input is caught), never replaces anything but a regular file,
names a file in a folder, leaves someone else's temporaries alone; bad output paths are exit 2
with a clear message, never "internal error"."""
import os

from bad_input.fixtures import Case, directory, fifo, session, symlink, demo_config


def hardlink(target):
    """A hard link to `target` (a path relative to the case folder, made earlier in `files`)."""
    return lambda path: os.link(os.path.join(os.path.dirname(path), target), path)


RUN = {"cfg.json": demo_config(), "s": session()}
RUN_ARGS = ["run", "{d}/cfg.json", "-q"]


def with_files(**more):
    files = dict(RUN)
    files.update(more)
    return files


def untouched(rel, content):
    def after(folder, proc):
        with open(os.path.join(folder, rel), "rb") as f:
            have = f.read()
        return None if have == content else f"{rel} changed: {have[:60]!r}"
    return after


CASES = [
    # an output that is an input of the run, with --force
    Case("run: -o is the config (--force)", [*RUN_ARGS, "-o", "{d}/cfg.json", "--force"], 2,
         ["cfg.json: is the same file as the input", "an output never replaces an input"], files=RUN),
    Case("run: -o is the config spelt another way (--force)",
         [*RUN_ARGS, "-o", "{d}/./s/../cfg.json", "--force"], 2, "is the same file as the input",
         files=RUN),
    Case("run: -o is a hard link of the config (--force)", [*RUN_ARGS, "-o", "{d}/link.json", "--force"],
         2, "is the same file as the input", files=with_files(**{"link.json": hardlink("cfg.json")})),
    Case("run: -o is the session.json (--force)", [*RUN_ARGS, "-o", "{d}/s/session.json", "--force"], 2,
         "s/session.json: is the same file as the input", files=RUN),
    Case("run: -o is the recording (--force)", [*RUN_ARGS, "-o", "{d}/s/recording.lvm", "--force"], 2,
         "s/recording.lvm: is the same file as the input", files=RUN),
    Case("run: -o is the truth file (--force)", [*RUN_ARGS, "-o", "{d}/s/truth.json", "--force"], 2,
         "s/truth.json: is the same file as the input", files=RUN),
    # nothing but a regular file is replaced
    Case("run: -o is a FIFO (--force)", [*RUN_ARGS, "-o", "{d}/out.h5", "--force"], 2,
         ["out.h5: is a FIFO; refused", "an output replaces only a regular file"],
         files=with_files(**{"out.h5": fifo()})),
    Case("run: -o is a symbolic link (--force)", [*RUN_ARGS, "-o", "{d}/out.h5", "--force"], 2,
         "out.h5: is a symbolic link; refused", files=with_files(**{"out.h5": symlink("cfg.json")})),
    Case("run: -o is a folder (--force)", [*RUN_ARGS, "-o", "{d}/out", "--force"], 2,
         "out: is a folder; expected a file name", files=with_files(out=directory())),
    Case("run: -o is a device (--force)", [*RUN_ARGS, "-o", "/dev/null", "--force"], 2,
         "/dev/null: is a character device; refused", files=RUN),
    # the path itself
    Case("run: -o dir/ names a folder", [*RUN_ARGS, "-o", "{d}/newdir/"], 2,
         "newdir/: names a folder; expected a file name", files=RUN),
    Case("run: -o under a file", [*RUN_ARGS, "-o", "{d}/afile/out.h5"], 2,
         "afile is a file, not a folder; expected the folder to write in",
         files=with_files(afile="not a folder\n")),
    Case("run: -o two levels under a file", [*RUN_ARGS, "-o", "{d}/afile/sub/out.h5"], 2,
         "afile is a file, not a folder", files=with_files(afile="not a folder\n")),
    Case("run: -o exists, no --force", [*RUN_ARGS, "-o", "{d}/out.h5"], 2,
         "out.h5: exists already; expected a new file (hint: --force to overwrite)",
         files=with_files(**{"out.h5": "an earlier result\n"})),
    # someone else's temporary
    Case("run: someone else's OUT.h5.tmp is left alone", [*RUN_ARGS[:-1], "-o", "{d}/out.h5"], 0, "wrote",
         stream="stdout", files=with_files(**{"out.h5.tmp": "someone else's temporary\n"}),
         may_create=["out.h5"], after=untouched("out.h5.tmp", b"someone else's temporary\n")),
    Case("run: someone else's OUT.h5.tmp survives a refused run", [*RUN_ARGS, "-o", "{d}/out.h5"], 2,
         "exists already", files=with_files(**{"out.h5": "an earlier result\n",
                                               "out.h5.tmp": "someone else's temporary\n"})),
    # the other writers
    Case("compare: -o under a file", ["compare", "{d}/cfg.json", "--solvers", "ceres_lm", "-o", "{d}/afile/c.h5"],
         2, "afile is a file, not a folder", files=with_files(afile="x\n")),
    Case("compare: -o is the config (--force)",
         ["compare", "{d}/cfg.json", "--solvers", "ceres_lm", "-o", "{d}/cfg.json", "--force"], 2,
         "cfg.json: is the same file as the input", files=RUN),
    Case("batch: -o names a file", ["batch", "{d}/ds", "-o", "{d}/afile"], 2,
         "afile: exists and is not a folder; expected the folder for the results",
         files={"ds/s02": session(), "afile": "x\n"}),
    Case("batch: -o under a file", ["batch", "{d}/ds", "-o", "{d}/afile/out"], 2,
         "afile is a file, not a folder", files={"ds/s02": session(), "afile": "x\n"}),
    Case("simulate: -o names a file", ["simulate", "{src}/configs/simulate_demo.json", "-o", "{d}/afile",
                                       "--only", "s01"], 2,
         "afile is a file, not a folder", files={"afile": "x\n"}),
    Case("simulate: a session file is a FIFO (--force)",
         ["simulate", "{src}/configs/simulate_demo.json", "-o", "{d}/out", "--only", "s01", "--force"], 2,
         "s01/session.json: is a FIFO; refused", files={"out/s01/session.json": fifo()}),
    # a folder where a file is read: exit 2, not an internal error
    Case("fk: --table is a folder", ["fk", "--model", "dh_table", "--q", "0", "--table", "{d}/table"], 2,
         "directory", files={"table": directory()}),
]
