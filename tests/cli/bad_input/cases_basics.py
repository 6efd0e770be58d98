"""Rows: the command line itself and missing files."""
from bad_input.fixtures import Case, directory, session, demo_config

CASES = [
    Case("unknown command", ["frobnicate"], 2, "frobnicate"),
    Case("run: missing config", ["run", "{d}/nope.json", "-o", "{d}/out.h5"], 2, "nope.json"),
    Case("run: config is a directory", ["run", "{d}/cfg", "-o", "{d}/out.h5"], 2, "cfg",
         files={"cfg": directory()}),
]
