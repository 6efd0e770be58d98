"""Rows: export, report and batch --fail-on given what they cannot use."""
from bad_input.fixtures import Case, copy, directory

CASES = [
    Case("export: unknown format", ["export", "{d}/r.h5", "--format", "xlsx"], 2,
         '--format: expected csv, json, mat or dh_table, got "xlsx"', files={"r.h5": copy("tests/golden/s02.h5")}),
    Case("export: no format", ["export", "{d}/r.h5"], 2, "--format is required", files={"r.h5": copy("tests/golden/s02.h5")}),
    Case("export: not an HDF5 file", ["export", "{d}/r.h5", "--format", "json", "-o", "{d}/r.json"], 2, "r.h5",
         files={"r.h5": "not hdf5\n"}),
    Case("export: missing result", ["export", "{d}/none.h5", "--format", "csv", "-o", "{d}/csv"], 2, "none.h5"),
    Case("export: output exists", ["export", "{d}/r.h5", "--format", "json", "-o", "{d}/r.json"], 2,
         "r.json: exists already", files={"r.h5": copy("tests/golden/s02.h5"), "r.json": "{}\n"}),
    Case("export: a summary has nothing to make a model of", ["export", "{d}/summary.h5", "--format", "dh_table",
                                                              "-o", "{d}/m.json"], 2, "/model@name: missing",
         files={"summary.h5": copy("tests/golden/summary.h5")}),
    Case("report: missing input", ["report", "{d}/none.h5", "-o", "{d}/r.html"], 2, "none.h5: no such file or folder"),
    Case("report: a folder without summary.h5", ["report", "{d}/empty"], 2, "no summary.h5",
         files={"empty": directory()}),
    Case("report: not an HDF5 file", ["report", "{d}/r.h5", "-o", "{d}/r.html"], 2, "r.h5: not an HDF5 file",
         files={"r.h5": "not hdf5\n"}),
    Case("batch: unknown --fail-on", ["batch", "{d}/ds", "-o", "{d}/out", "--fail-on", "sometimes"], 2,
         '--fail-on: expected none, warning or failed, got "sometimes"', files={"ds": directory()}),
]
