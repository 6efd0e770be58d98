"""Rows: HDF5 files that crash libhdf5 (or once did), read through the child process every HDF5
reader runs in (kincal/isolated.hpp): exit 2 naming the file and what happened, never a signal.

The files of fuzz/known/ still fail inside Debian 12's libhdf5 1.10.8 (fuzz/known/README.md); the
files of fuzz/regressions/hdf5/ once did and are refused by kincal's own string reader."""
import json
import os

from bad_input.fixtures import Case, copy

KNOWN = "fuzz/known/"
SEGV = KNOWN + "libhdf5-H5A__attr_release_table-segv.h5"
HUGE = KNOWN + "libhdf5-H5C_protect-huge-allocation.h5"
OVERFLOW = KNOWN + "libhdf5-H5O__msg_iterate_real-overflow.h5"
HEAP_SEGV = "fuzz/regressions/hdf5/heap-object-index-segv.h5"
HEAP_HANG = "fuzz/regressions/hdf5/heap-free-space-0-hang.h5"

CRASHED = "r.h5: not a readable kincal result (libhdf5 crashed while reading it: SIGSEGV)"
# A build with AddressSanitizer (`make asan`; tests/CMakeLists.txt sets KINCAL_SANITIZED=1 for this
# suite there) stops the reading child at ASan's report on the two files below: the child exits 1
# without an answer, and the parent says so.
SANITIZED = os.environ.get("KINCAL_SANITIZED") == "1"
SANITIZER_STOPPED = "r.h5: not a readable kincal result (libhdf5 ended while reading it with exit status 1 and no answer)"
# Without a sanitizer these two do not crash: libhdf5 reports the allocation it could not make, and
# kincal's size check refuses the dataset the damaged header declares.
HUGE_MESSAGE = ([SANITIZER_STOPPED, "AddressSanitizer: requested allocation size 0xffffffffffffffff"] if SANITIZED else
                ["r.h5: /: cannot open the file (HDF5: #0 H5Fopen(): unable to open file; ",
                 "#7 H5C_load_entry(): memory allocation failed for on disk image buffer)"])
OVERFLOW_MESSAGE = ([SANITIZER_STOPPED, "AddressSanitizer: heap-buffer-overflow"] if SANITIZED else
                    ["r.h5: /input/touches/q: declares 14 x 6 values (108192 bytes), more than the whole file holds "
                     "(78328 bytes); expected a dataset the file contains (a damaged or forged file?)"])
HEAP_SEGV_MESSAGE = ("r.h5: /input/joint_names: string 6 of 6: its global heap reference names object 4294967231, "
                     "which the collection at byte 2048 does not hold (a damaged or forged file?)")
HEAP_HANG_MESSAGE = ("r.h5: / @config: string 1 of 1: its global heap collection at byte 2048 declares free space "
                     "of 0 bytes at byte 1704 of the collection; expected 2392, the rest of it")


def replay_config(path):
    """A run config whose sensor is file_replay on r.h5 beside it."""
    with open(path, "w") as f:
        json.dump({"schema_version": 1, "model": {"plugin": "dh6"},
                   "sensor": {"plugin": "file_replay", "file": os.path.join(os.path.dirname(path), "r.h5")},
                   "trajectory": {"swing": "trajectory"}}, f)


def rows(label, source, message):
    message = message if isinstance(message, list) else [message]
    return [
        Case(f"hdf5 child: inspect {label}", ["inspect", "{d}/r.h5"], 2, message, files={"r.h5": copy(source)}),
        Case(f"hdf5 child: export json {label}", ["export", "{d}/r.h5", "--format", "json"], 2, message,
             files={"r.h5": copy(source)}),
        Case(f"hdf5 child: export csv {label}", ["export", "{d}/r.h5", "--format", "csv"], 2, message,
             files={"r.h5": copy(source)}),
    ]


CASES = (rows("H5A__attr_release_table SIGSEGV", SEGV, CRASHED)
         + rows("H5C_protect huge allocation", HUGE, HUGE_MESSAGE)
         + rows("H5O__msg_iterate_real overflow", OVERFLOW, OVERFLOW_MESSAGE)
         # inspect of these two is a row of cases_fuzz.py
         + rows("global heap object index", HEAP_SEGV, HEAP_SEGV_MESSAGE)[1:]
         + rows("global heap free space 0", HEAP_HANG, HEAP_HANG_MESSAGE)[1:])

CASES += [
    Case("hdf5 child: check a result that crashes libhdf5", ["check", "{d}/r.h5", "--against", "{src}/tests/golden/s02.h5"],
         2, [CRASHED], files={"r.h5": copy(SEGV)}),
    Case("hdf5 child: check against a golden that crashes libhdf5",
         ["check", "{src}/tests/golden/s02.h5", "--against", "{d}/r.h5"], 2, [CRASHED], files={"r.h5": copy(SEGV)}),
    Case("hdf5 child: report on a result that crashes libhdf5", ["report", "{d}/r.h5", "-o", "{d}/r.html"], 2, [CRASHED],
         files={"r.h5": copy(SEGV)}),
    # file_replay opens only the datasets it reads (no attribute listing): the damaged root group
    # holds none of them for it.
    Case("hdf5 child: file_replay on a file that crashes libhdf5's attribute listing",
         ["run", "{d}/c.json", "-o", "{d}/out.h5"], 2,
         ["r.h5: neither /input/touches/q nor /trajectory/q; expected kincal's layout"],
         files={"r.h5": copy(SEGV), "c.json": replay_config}),
    Case("hdf5 child: file_replay on a file whose header asks for 2^64 - 1 bytes",
         ["run", "{d}/c.json", "-o", "{d}/out.h5"], 2,
         ["r.h5: not a readable HDF5 recording (libhdf5 ended while reading it with exit status 1 and no answer)",
          "AddressSanitizer: requested allocation size 0xffffffffffffffff"] if SANITIZED else
         ["r.h5: cannot open: #0 H5Fopen(): unable to open file; ",
          "#7 H5C_load_entry(): memory allocation failed for on disk image buffer"],
         files={"r.h5": copy(HUGE), "c.json": replay_config}),
]
