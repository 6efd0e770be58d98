"""Rows: inputs the fuzz harnesses (fuzz/) found that ended badly, each as the command line meets it."""
from bad_input.fixtures import Case, demo_config, edited_text, session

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
