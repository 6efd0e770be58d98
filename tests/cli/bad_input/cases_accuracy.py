"""Rows: estimation refused because the sensor found every listed touch untrustworthy, with its reasons."""
import json
import os

from bad_input.fixtures import SOURCE, Case, demo_config, json_file, session


def swing_windows():
    """s02's session.json with touches I1 and I2 timed inside the moves after their holds
    (5.2..6.2 s and 8.2..9.2 s; the holds are 3.5..5 s and 6.5..8 s): not still."""
    with open(os.path.join(SOURCE, "data/samples/s02/session.json")) as f:
        value = json.load(f)
    windows = {"I1": (5.2, 6.2), "I2": (8.2, 9.2)}
    for t in value["touches"]:
        if t["id"] in windows:
            t["time"] = {"method": "window", "start_s": windows[t["id"]][0], "end_s": windows[t["id"]][1]}
    return json_file(value)


CASES = [
    Case("identify_touches_all_not_still", ["run", "{d}/cfg.json", "-o", "{d}/out.h5"], 3,
         ['identify: every touch listed was left out as untrustworthy; touch "I1": the window 5.2..6.2 s is not '
          'still: ', '; touch "I2": the window 8.2..9.2 s is not still: '],
         files={"s": session(), "s/session.json": swing_windows(), "cfg.json": demo_config()}),
]
