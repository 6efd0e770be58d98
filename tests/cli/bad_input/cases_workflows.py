"""Rows: compare and check given bad options, tolerance files and solver lists."""
from bad_input.fixtures import Case

GOLDEN = "{src}/tests/golden/gyro_adc_ceres_lm/s02.h5"

CASES = [
    Case("check: --rtol not a number", ["check", GOLDEN, "--against", GOLDEN, "--rtol", "abc"], 2,
         'kincal check: --rtol: expected a number >= 0, got "abc"'),
    Case("check: --atol negative", ["check", GOLDEN, "--against", GOLDEN, "--atol", "-1"], 2,
         'kincal check: --atol: expected a number >= 0, got "-1"'),
    Case("check: tolerance file not JSON", ["check", GOLDEN, "--against", GOLDEN, "--tolerances", "{d}/t.json"], 2,
         ["t.json: not valid JSON"], files={"t.json": "{ nope"}),
    Case("check: tolerance file, every problem with its pointer",
         ["check", GOLDEN, "--against", GOLDEN, "--tolerances", "{d}/t.json"], 2,
         ["t.json: 4 problems:", "  /colour: unknown key; known: notes, only, ignore, tolerances",
          "  /tolerances/0/atl: unknown key; known: path, unit, atol, rtol",
          '  /tolerances/0: give "atol", "rtol" or both',
          "  /tolerances/1/atol: expected a number >= 0, got -1"],
         files={"t.json": '{"colour": 1, "tolerances": [{"path": "/x", "unit": "mm", "atl": 1},'
                          ' {"path": "/y", "unit": "mm", "atol": -1}]}'}),
    Case("check: tolerance without a unit", ["check", GOLDEN, "--against", GOLDEN, "--tolerances", "{d}/t.json"], 2,
         't.json: /tolerances/0: "unit" is required (mm, rad, m/s, 1, ...)',
         files={"t.json": '{"tolerances": [{"path": "/x", "atol": 1}]}'}),
    Case("compare: --repeat 0", ["compare", "{src}/configs/compare.json", "--solvers", "ceres_lm", "--repeat", "0"], 2,
         "kincal compare: --repeat: expected 1..1000, got 0"),
    Case("compare: empty solver item", ["compare", "{src}/configs/compare.json", "--solvers", "ceres_lm,,linear_qr"],
         2, "kincal compare: --solvers: item 2 is empty; expected NAME or NAME@{json}"),
    Case("design: no --model", ["design", "--touches", "4", "--baseline", "{src}/configs/simulate_demo.json", "-o",
                                "{d}/p.json"], 2, "kincal design: --model is required"),
    Case("design: --touches 0", ["design", "--model", "dh6", "--touches", "0", "--baseline",
                                 "{src}/configs/simulate_demo.json", "-o", "{d}/p.json"], 2,
         "kincal design: --touches: expected 1..100, got 0"),
    Case("design: --min-rcond 1", ["design", "--model", "dh6", "--touches", "4", "--baseline",
                                   "{src}/configs/simulate_demo.json", "-o", "{d}/p.json", "--min-rcond", "1"], 2,
         "kincal design: --min-rcond: expected 0..1, got 1"),
    Case("design: a baseline without touches", ["design", "--model", "dh6", "--touches", "4", "--baseline", "{d}/b.json",
                                                "-o", "{d}/p.json"], 2,
         "b.json: expected /touches or /defaults/touches: an array of touches {id, point, position_mm, time, wrist_at_home}",
         files={"b.json": '{"subjects": []}'}),
    Case("design: a baseline touch without a position", ["design", "--model", "dh6", "--touches", "4", "--baseline",
                                                         "{d}/b.json", "-o", "{d}/p.json"], 2,
         "b.json: touch 0/position_mm: expected [x, y, z] in mm",
         files={"b.json": '{"touches": [{"id": "I1", "point": "P1", "position_mm": [1, 2]}]}'}),
]
