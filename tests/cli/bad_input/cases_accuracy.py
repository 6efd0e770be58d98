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


def instructed(held, wrist_at_home=False):
    """A one-subject simulate config whose calibration touch C1 carries the posture instruction `held`."""
    touch = {"id": "C1", "point": "P3", "position_mm": [600, 600, 600], "time": "window", "held_rad": held}
    if wrist_at_home:
        touch["wrist_at_home"] = True
    return json_file({"subjects": [{"id": "h1", "model": "dh6", "profile": "mems_consumer", "seed": 5,
                                    "body": {"stature_mm": 1750}, "touches": [
                                        {"id": "I1", "point": "P1", "position_mm": [300, 850, 650], "time": "marker",
                                         "wrist_at_home": True}, touch]}]})


CASES += [
    Case("simulate: posture instruction names no joint of the model", ["simulate", "{d}/sim.json", "-o", "{d}/out"], 2,
         ['/subjects/0/touches/1/held_rad/elbow: unknown joint of model "dh6"; known: waist_rotation, shoulder_abduction, '
          'shoulder_flexion, elbow_flexion, wrist_hinge, club_roll'],
         files={"sim.json": instructed({"elbow": 1.0})}),
    Case("simulate: posture instruction outside the joint's range", ["simulate", "{d}/sim.json", "-o", "{d}/out"], 2,
         ["/subjects/0/touches/1/held_rad/elbow_flexion: expected an angle inside the joint's range of motion "
          "-0.1745..2.6180 rad, got 3"],
         files={"sim.json": instructed({"elbow_flexion": 3.0})}),
    Case("simulate: posture instruction holds a wrist already at home", ["simulate", "{d}/sim.json", "-o", "{d}/out"], 2,
         ["/subjects/0/touches/1/held_rad/wrist_hinge: the touch has wrist_at_home: true, which holds this joint at 0 "
          "already"],
         files={"sim.json": instructed({"wrist_hinge": 0.2}, wrist_at_home=True)}),
    Case("simulate: posture instruction not an object", ["simulate", "{d}/sim.json", "-o", "{d}/out"], 2,
         ["/subjects/0/touches/1/held_rad: expected an object {joint name: angle in rad}, got 1.0"],
         files={"sim.json": instructed(1.0)}),
]
