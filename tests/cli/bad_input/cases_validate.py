"""Rows: the validate stage's config (held-out touches) and run's --fail-on given what they cannot use."""
import os

from bad_input.fixtures import SOURCE, Case, demo_config

RUN = ["run", "{d}/cfg.json", "-o", "{d}/out.h5"]
S02 = os.path.join(SOURCE, "data/samples/s02/session.json")


def validate(value):
    """configs/demo.json on the shipped session s02 with `validate` set to `value`."""
    def edit(c):
        c["validate"] = value
    return {"cfg.json": demo_config(S02, edit)}


def without_calibrate_touches(c):
    c["calibrate"].pop("touches")
    c["validate"] = {}


def twice(c):
    c["calibrate"]["touches"] = c["calibrate"]["touches"][:10]
    c["validate"] = {"touches": ["C12", "C12"]}


def no_estimate(c):
    c.pop("identify")
    c.pop("calibrate")
    c["validate"] = {"touches": ["C1"]}


CASES = [
    Case("validate: a touch calibrate uses", RUN, 2,
         '/validate/touches/0: touch "C3" is used by calibrate; expected a touch that neither identify nor calibrate '
         'uses (hint: take it out of /calibrate/touches)', files=validate({"touches": ["C3"]})),
    Case("validate: a touch identify uses", RUN, 2, '/validate/touches/0: touch "I1" is used by identify',
         files=validate({"touches": ["I1"]})),
    Case("validate: unknown touch", RUN, 2, '/validate/touches/0: unknown touch "X9"; known: I1, I2, C1',
         files=validate({"touches": ["X9"]})),
    Case("validate: a touch listed twice", RUN, 2, '/validate/touches/1: touch "C12" is listed twice',
         files={"cfg.json": demo_config(S02, twice)}),
    Case("validate: every touch used", RUN, 2,
         "/validate: no touch is left to validate with: identify and calibrate use every touch of the session "
         "(hint: list the held-out touches in /validate/touches", files=validate({})),
    Case("validate: calibrate takes every other touch", RUN, 2,
         "/validate: no touch is left to validate with: calibrate takes every touch it is given",
         files={"cfg.json": demo_config(S02, without_calibrate_touches)}),
    Case("validate: not an object", RUN, 2, "/validate: expected an object, or false to leave the stage out, got true",
         files=validate(True)),
    Case("validate: unknown key", RUN, 2, '/validate/touch: unknown key', files=validate({"touch": ["C1"]})),
    Case("validate: touches not a list", RUN, 2, "/validate/touches", files=validate({"touches": "C1"})),
    Case("validate: nothing to predict with", RUN, 2,
         "/validate: needs an estimate to predict with; expected identify or calibrate",
         files={"cfg.json": demo_config(S02, no_estimate)}),
    Case("run: unknown --fail-on", ["run", "{src}/configs/demo.json", "-o", "{d}/out.h5", "--fail-on", "often"], 2,
         '--fail-on: expected none, warning or failed, got "often"'),
]
