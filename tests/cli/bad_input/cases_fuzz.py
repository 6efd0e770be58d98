"""Rows: inputs the fuzz harnesses (fuzz/) found that ended badly, each as the command line meets it."""
import json
import os

from bad_input.fixtures import Case, copy, demo_config, edited_text, session

# A JSON number outside the range of a double (nlohmann's out_of_range, not its parse_error): the
# bounded JSON parser names the file, the pointer and the position (it used to escape as a bare
# library message).
OVERFLOW_TOUCHES = '{"touches": [{"id": "I1", "target": [1e999, 0, 0], "q": [0, 0, 0, 0.5, 0, 0]}]}'

CASES = [
    Case("fuzz: config number out of range", ["run", "{d}/cfg.json", "-o", "{d}/out.h5"], 2,
         ["cfg.json: /schema_version (line 2, column 21): the number 1e999 is out of range"],
         files={"cfg.json": edited_text("configs/demo.json",
                                        lambda t: t.replace('"schema_version": 1', '"schema_version": 1e999', 1))}),
    Case("fuzz: session.json number out of range", ["run", "{d}/cfg.json", "-o", "{d}/out.h5"], 2,
         ["s/session.json: /sample_rate_hz (line 140, column 21): the number 1e999 is out of range"],
         files={"cfg.json": demo_config(), "s": session(),
                "s/session.json": edited_text("data/samples/s02/session.json",
                                              lambda t: t.replace('"sample_rate_hz": 1000.0', '"sample_rate_hz": 1e999', 1))}),
    Case("fuzz: touch file number out of range", ["identify", "--model", "dh6", "--touches", "{d}/t.json"], 2,
         ["t.json: /touches/0/target/0 (line 1, column 38): the number 1e999 is out of range"],
         files={"t.json": OVERFLOW_TOUCHES}),
]

# ---- variable-length strings whose global heap is damaged -------------------------------------
# libhdf5 1.10.8 trusted a string's global heap reference and its collection: the two result files
# below (bytes changed by fuzz_hdf5) crashed it with SIGSEGV and made it loop without end. kincal
# now resolves each reference itself and refuses what does not fit (kincal/hdf5_strings.hpp).
SEGV = "fuzz/regressions/hdf5/heap-object-index-segv.h5"
HANG = "fuzz/regressions/hdf5/heap-free-space-0-hang.h5"


def touches_with_damaged_heap(edit):
    """A result file for file_replay (touch joint angles, ids, targets; h5py writes the ids as
    variable-length strings) whose first global heap collection is changed by `edit(bytes, at)`,
    `at` being where the collection starts."""
    def make(path):
        import h5py
        import numpy
        with h5py.File(path, "w") as f:
            f["input/touches/q"] = numpy.zeros((2, 6))
            f["input/touches/ids"] = ["I1", "I2"]
            f["input/touches/targets"] = numpy.zeros((2, 3))
            f["trajectory/t"] = [0.0, 0.01]
            f["trajectory/q"] = numpy.zeros((2, 6))
        data = bytearray(open(path, "rb").read())
        edit(data, data.index(b"GCOL"))
        open(path, "wb").write(bytes(data))
    return make


def version_2(data, at):
    data[at + 4] = 2


def object_1_renumbered(data, at):
    data[at + 16] = 7  # the first object's index (after the 16-byte collection header)


def size_beyond_the_file(data, at):
    data[at + 8:at + 16] = (1 << 40).to_bytes(8, "little")


def replay(edit):
    return {"r.h5": touches_with_damaged_heap(edit), "c.json": lambda p: open(p, "w").write(
        json.dumps({"schema_version": 1, "model": {"plugin": "dh6"},
                    "sensor": {"plugin": "file_replay", "file": os.path.join(os.path.dirname(p), "r.h5")},
                    "trajectory": {"swing": "trajectory"}}))}


CASES += [
    Case("fuzz: inspect HDF5 string heap (libhdf5 SIGSEGV)", ["inspect", "{d}/r.h5"], 2,
         ["r.h5: /input/joint_names: string 6 of 6: its global heap reference names object 4294967231, which the collection at byte 2048 does not hold (a damaged or forged file?)"], files={"r.h5": copy(SEGV)}),
    Case("fuzz: check HDF5 string heap (libhdf5 SIGSEGV)", ["check", "{d}/r.h5", "--against", "{src}/tests/golden/s02.h5"],
         2, ["r.h5: /input/joint_names: string 6 of 6: its global heap reference names object 4294967231, which the collection at byte 2048 does not hold (a damaged or forged file?)"], files={"r.h5": copy(SEGV)}),
    Case("fuzz: inspect HDF5 string heap (libhdf5 endless loop)", ["inspect", "{d}/r.h5"], 2,
         ["r.h5: / @config: string 1 of 1: its global heap collection at byte 2048 declares free space of 0 bytes at byte 1704 of the collection; expected 2392, the rest of it"], files={"r.h5": copy(HANG)}),
    Case("run: file_replay HDF5 string heap version 2", ["run", "{d}/c.json", "-o", "{d}/out.h5"], 2,
         ["r.h5: /input/touches/ids: string 1 of 2: its global heap collection at byte ", " has version 2; expected 1"],
         files=replay(version_2)),
    Case("run: file_replay HDF5 string heap object missing", ["run", "{d}/c.json", "-o", "{d}/out.h5"], 2,
         ["r.h5: /input/touches/ids: string 2 of 2: its global heap reference names object 1, which the collection at byte 6144 does not hold"],
         files=replay(object_1_renumbered)),
    Case("inspect: HDF5 string heap larger than the file", ["inspect", "{d}/r.h5"], 2,
         ["r.h5: /input/touches/ids: string 1 of 2: its global heap collection at byte ",
          " declares 1099511627776 bytes; expected 16 to 5784, the rest of the file"],
         files={"r.h5": touches_with_damaged_heap(size_beyond_the_file)}),
]

# ---- result files that still fail inside libhdf5 1.10.8 (fuzz/known/README.md) -----------------
# Found by fuzz_hdf5 on 2026-12-16 (22:29-22:40 UTC), one per distinct libhdf5 stack. The reading
# child (kincal/isolated.hpp) turns the two crashes into exit 2; the third overreads a buffer of
# libhdf5's only under ASan, and kincal's own string reader refuses the reference it yields.
KNOWN_BUS = "fuzz/known/libhdf5-H5T__bit_copy-sigbus.h5"
KNOWN_FREE = "fuzz/known/libhdf5-H5O__msg_free_real-segv.h5"
KNOWN_READ = "fuzz/known/libhdf5-H5A__read-overflow.h5"

CASES += [
    Case("fuzz: inspect libhdf5 H5T__bit_copy SIGBUS", ["inspect", "{d}/r.h5"], 2,
         ["r.h5: not a readable kincal result (libhdf5 crashed while reading it: SIGBUS)"], files={"r.h5": copy(KNOWN_BUS)}),
    Case("fuzz: inspect libhdf5 H5O__msg_free_real SIGSEGV", ["inspect", "{d}/r.h5"], 2,
         ["r.h5: not a readable kincal result (libhdf5 crashed while reading it: SIGSEGV)"], files={"r.h5": copy(KNOWN_FREE)}),
    # Under AddressSanitizer (`make asan`: KINCAL_SANITIZED=1) the child stops at ASan's report of
    # libhdf5's overread, before kincal's reader sees the reference.
    Case("fuzz: inspect libhdf5 H5A__read overflow", ["inspect", "{d}/r.h5"], 2,
         ["r.h5: not a readable kincal result (libhdf5 ended while reading it with exit status 1 and no answer)",
          "AddressSanitizer: heap-buffer-overflow"] if os.environ.get("KINCAL_SANITIZED") == "1" else
         ["r.h5: /calibrate/correlation @units: string 1 of 1: its global heap reference names object 8, "
          "which the collection at byte 2048 does not hold (a damaged or forged file?)"], files={"r.h5": copy(KNOWN_READ)}),
]
