"""Rows: numbers are checked before they are used — integers in range before they are narrowed,
physical quantities finite and in their documented range with the unit, numbers beyond a double
named with file and position — and what a session or touch file says is consistent: the truth
file it names exists, the recording's Samples header agrees with its rows, touches come in time
order without overlapping, swing ids are unique, a stage frees something."""
import json
import os

from bad_input.fixtures import Case, demo_config, edited_json, edited_text, json_file, session

S02 = "data/samples/s02/session.json"
REC = "data/samples/s02/recording.lvm"
RUN = ["run", "{d}/c.json", "-o", "{d}/out.h5"]


def with_session(edit):
    """The files of a run on a copy of s02 whose session.json is edited by `edit(dict)`."""
    return {"c.json": demo_config(), "s": session(), "s/session.json": edited_json(S02, edit)}


def with_recording(edit_text):
    """The files of a run on a copy of s02 whose recording is edited (and its sha256 dropped)."""
    def drop_sha(d):
        d["files"][0].pop("sha256", None)
    return {"c.json": demo_config(), "s": session(), "s/session.json": edited_json(S02, drop_sha),
            "s/recording.lvm": edited_text(REC, edit_text)}


def with_config(edit):
    return {"c.json": demo_config(edit=edit), "s": session()}


def text(content):
    return lambda path: open(path, "w").write(content)


def session_with_raw(pointer_edit, raw):
    """s02's session.json where the value set by `pointer_edit(d)` to the marker "RAW" is replaced
    by the raw JSON text `raw` (a number Python cannot write, like 1e999)."""
    def make(path):
        with open(os.path.join(os.getcwd(), S02)) as f:
            d = json.load(f)
        pointer_edit(d)
        with open(path, "w") as f:
            f.write(json.dumps(d, indent=1).replace('"RAW"', raw))
    return make


def without(rel):
    """Removes the file just copied to `rel`."""
    return lambda path: os.remove(path)


def set_touch(k, **time):
    def edit(d):
        d["touches"][k]["time"].update(time)
    return edit


def marker(k, value):
    def edit(d):
        d["touches"][k]["time"]["value"] = value
    return edit


def swap_markers(d):
    d["touches"][0]["time"]["value"], d["touches"][1]["time"]["value"] = 2, 1


def duplicate_swing(d):
    d["swings"].append(dict(d["swings"][0], start_s=d["swings"][0]["end_s"] + 0.1,
                            end_s=d["swings"][0]["end_s"] + 0.5))


def touches(*items):
    return json_file({"touches": list(items)})


def touch(**fields):
    t = {"id": "A", "target": [500, 500, 500], "q": [0, 0, 0, 0, 0, 0]}
    t.update(fields)
    return t


IDENTIFY = ["identify", "--model", "dh6", "--touches", "{d}/t.json"]


def simulate_with(edit):
    return edited_json("configs/simulate_demo.json", edit)


def first_data_count(t):
    """The recording's first ADC count of channel ai0 made 1e308."""
    return t.replace("0.000000\t32643\t", "0.000000\t1e308\t", 1)


def samples_header(t):
    return t.replace("Samples\t48777\t", "Samples\t48000\t", 1)


CASES = [
    # --- integers in range before they are narrowed
    Case("config: schema_version 4294967297", RUN, 2, "/schema_version: unsupported version 4294967297; expected 1",
         files=with_config(lambda c: c.update(schema_version=4294967297))),
    Case("session: schema_version 4294967297", RUN, 2,
         "session.json: /schema_version: unsupported schema version; expected 1, got 4294967297",
         files=with_session(lambda d: d.update(schema_version=4294967297))),
    Case("session: marker value 4294967297", RUN, 2,
         "session.json: /touches/0/time/value: expected an integer in -2147483647..2147483647, got 4294967297",
         files=with_session(marker(0, 4294967297))),
    Case("session: adc_bits 4294967306", RUN, 2,
         "session.json: /channels/ai0/adc_bits: expected an integer in 1..32, got 4294967306",
         files=with_session(lambda d: d["channels"]["ai0"].update(adc_bits=4294967306))),
    Case("session: adc_bits 16.5", RUN, 2, "/channels/ai0/adc_bits: expected an integer in 1..32, got 16.5",
         files=with_session(lambda d: d["channels"]["ai0"].update(adc_bits=16.5))),
    Case("session: duplicate marker values", RUN, 2,
         "/touches/1/time/value: marker value 1 is touch \"I1\"'s (/touches/0) already",
         files=with_session(marker(1, 1))),
    Case("simulate: adc_bits 1e300", ["simulate", "{d}/c.json", "-o", "{d}/out"], 2,
         "/sensor/adc_bits: expected an integer in 4..30, got 1e+300",
         files={"c.json": simulate_with(lambda d: d["defaults"].update(sensor={"adc_bits": 1e300}))}),
    Case("simulate: seed 1e300", ["simulate", "{d}/c.json", "-o", "{d}/out"], 2,
         "/seed: expected an integer in 0..9007199254740992, got 1e+300",
         files={"c.json": simulate_with(lambda d: d["subjects"][1].update(seed=1e300))}),
    Case("simulate: a hold of 1e7 s", ["simulate", "{d}/c.json", "-o", "{d}/out"], 2,
         "/subjects/1/timing: the session as planned lasts 1.4e+08 s; expected at most 3600 s",
         files={"c.json": simulate_with(lambda d: d["subjects"][1].update(timing={"hold_s": 1e7}))}),
    Case("simulate: 3600 s at 1 MHz", ["simulate", "{d}/c.json", "-o", "{d}/out"], 2,
         "/sensor/sample_rate_hz: 3600 s at 1e+06 Hz are 3.6e+09 samples; expected at most 1e+08 per session",
         files={"c.json": simulate_with(lambda d: d["subjects"][1].update(
             timing={"session_s": 3600}, sensor={"sample_rate_hz": 1e6}))}),
    Case("config: identify passes 4294967297", RUN, 2,
         "/identify/passes: expected an integer in 0..1000000, got 4294967297",
         files=with_config(lambda c: c["identify"].update(passes=4294967297))),
    Case("config: calibrate joint_offsets 4294967297", RUN, 2,
         "/calibrate/joint_offsets/0: expected an integer in -2147483648..2147483647, got 4294967297",
         files=with_config(lambda c: c["calibrate"].update(joint_offsets=[4294967297]))),
    # --- physical quantities: finite, in range, with the unit
    Case("session: negative position_sigma_mm", RUN, 2,
         "session.json: /touches/0/position_sigma_mm: expected a finite number in 0..10000 mm, got -1",
         files=with_session(lambda d: d["touches"][0].update(position_sigma_mm=-1))),
    Case("session: rig coordinate 1e19 mm", RUN, 2,
         "session.json: /touches/0/position_mm/0: expected a finite number in -100000..100000 mm, got 1e+19",
         files=with_session(lambda d: d["touches"][0]["position_mm"].__setitem__(0, 1e19))),
    Case("session: ball_mm 1.8e19", RUN, 2,
         "session.json: /ball_mm/1: expected a finite number in -100000..100000 mm, got 1.8e+19",
         files=with_session(lambda d: d["ball_mm"].__setitem__(1, 1.8e19))),
    Case("session: swing end_s 4294967297", RUN, 2,
         "session.json: /swings/0/end_s: expected a finite number in 0..1000000 s, got 4294967297",
         files=with_session(lambda d: d["swings"][0].update(end_s=4294967297))),
    Case("session: sample_rate_hz 1e300", RUN, 2,
         "session.json: /sample_rate_hz: expected a rate in (0, 1000000] Hz, got 1.0000000000000001e+300",
         files=with_session(lambda d: d.update(sample_rate_hz=1e300))),
    Case("config: initial length 1e19 mm", RUN, 2,
         "/identify/initial/values_mm/club: expected a finite number in -100000..100000 mm, got 1e+19",
         files=with_config(lambda c: c["identify"].update(
             initial={"source": "config", "values_mm": {"club": 1e19}}))),
    Case("config: noise position_sigma_mm -1", RUN, 2,
         "/calibrate/noise/position_sigma_mm: expected a finite number in 0..10000 mm, got -1",
         files=with_config(lambda c: c["calibrate"]["noise"].update(position_sigma_mm=-1))),
    Case("config: calibrate sensor tolerance_sigma -0.5", RUN, 2,
         "/calibrate/sensor/tolerance_sigma: expected a number >= 0, got -0.5",
         files=with_config(lambda c: c["calibrate"]["sensor"].update(tolerance_sigma=-0.5))),
    Case("recording: ADC count 1e308", RUN, 2,
         "recording.lvm: channel \"ai0\", data row 1 (t = 0 s): count 1e+308 outside the ADC's range; "
         "expected 0..65535 (16 bits)", files=with_recording(first_data_count)),
    Case("fk: --param club=1e308", ["fk", "--model", "dh6", "--q", "0,0,0,0,0,0", "--param", "club=1e308"], 2,
         "--param club: expected a finite number in -100000..100000 mm, got \"1e308\""),
    # --- numbers beyond a double, named with the file and position
    Case("config: 1e999", ["run", "{d}/c.json", "-o", "{d}/out.h5"], 2,
         "c.json: /schema_version (line 1, column 20): the number 1e999 is out of range; expected a finite number",
         files={"c.json": text('{"schema_version": 1e999}')}),
    Case("session: 1e999", RUN, 2,
         ["session.json: /ball_mm/2 (line ", "the number 1e999 is out of range"],
         files={"c.json": demo_config(), "s": session(),
                "s/session.json": session_with_raw(lambda d: d["ball_mm"].__setitem__(2, "RAW"), "1e999")}),
    Case("identify: touch file 1e999", IDENTIFY, 2,
         "t.json: /touches/0/target/1 (line 1, column 31): the number -1e999 is out of range",
         files={"t.json": text('{"touches": [{"target": [500, -1e999, 500]}]}')}),
    # --- the touch file gets the checks of a session
    Case("identify: touch target 1e19 mm", IDENTIFY, 2,
         "t.json: /touches/0/target/0: expected a finite number in -100000..100000 mm, got 1e+19",
         files={"t.json": touches(touch(target=[1e19, 0, 0]))}),
    Case("identify: touch position_sigma_mm -1", IDENTIFY, 2,
         "t.json: /touches/0/position_sigma_mm: expected a finite number in 0..10000 mm, got -1",
         files={"t.json": touches(touch(position_sigma_mm=-1))}),
    Case("identify: touch angle outside the range of motion", IDENTIFY, 2,
         "t.json: /touches/1/q/0: joint 1 (", files={"t.json": touches(touch(), touch(id="B", q=[7, 0, 0, 0, 0, 0]))}),
    Case("identify: touch q_spread negative", IDENTIFY, 2,
         "t.json: /touches/0/q_spread/2: expected a finite number in 0..1000 rad, got -0.1",
         files={"t.json": touches(touch(q_spread=[0, 0, -0.1, 0, 0, 0]))}),
    Case("identify: touch id empty", IDENTIFY, 2, "t.json: /touches/0/id: expected a non-empty string",
         files={"t.json": touches(touch(id=""))}),
    Case("identify: initial length 1e19 mm", IDENTIFY + ["--initial", "{d}/i.json"], 2,
         "i.json: /lengths_mm/club: expected a length in (0, 100000] mm, got 1e+19",
         files={"t.json": touches(touch(), touch(id="B")), "i.json": json_file({"lengths_mm": {"club": 1e19}})}),
    # --- consistency of what a session says
    Case("session: truth file missing", RUN, 2,
         "session.json: /truth: the truth file \"truth.json\" is missing",
         files={"c.json": demo_config(), "s": session(), "s/truth.json": without("s/truth.json")}),
    Case("recording: Samples header disagrees with the rows", RUN, 2,
         "recording.lvm: channel \"ai0\": the header's Samples says 48000, the file holds 48777 data rows",
         files=with_recording(samples_header)),
    Case("session: touch windows out of time order", RUN, 2,
         "session.json: /touches/3/time/start_s: touch windows must follow each other in time and not overlap; "
         "expected start_s > 10.75 (the end of touch \"C1\", /touches/2), got 5",
         files=with_session(set_touch(3, start_s=5, end_s=6))),
    Case("session: overlapping touch windows", RUN, 2,
         "expected start_s > 10.75 (the end of touch \"C1\", /touches/2), got 10.5",
         files=with_session(set_touch(3, start_s=10.5))),
    Case("session: marker touches out of time order", RUN, 2,
         ["session.json: /touches/1/time: touch \"I2\"", "begins before touch \"I1\" ends",
          "expected the touches in time order"], files=with_session(swap_markers)),
    Case("session: duplicate swing ids", RUN, 2, "session.json: /swings/1/id: duplicate swing id \"swing1\" (/swings/0)",
         files=with_session(duplicate_swing)),
    Case("config: identify free []", RUN, 2, "/identify/free: frees nothing",
         files=with_config(lambda c: c["identify"].update(free=[]))),
]
