"""Rows: a session's subject_info block (stature, body mass, handedness, club length) refused with
its JSON pointer, range and unit, and a prior that asks for the session's stature of a session
that gives none."""
from bad_input.fixtures import Case, demo_config, edited_json, session

S02 = "data/samples/s02/session.json"
RUN = ["run", "{d}/c.json", "-o", "{d}/out.h5"]


def subject_info(value):
    """s02's session.json with `subject_info` set to `value` (None: without the block)."""
    def edit(d):
        d.pop("subject_info", None)
        if value is not None:
            d["subject_info"] = value
    return edited_json(S02, edit)


def files(value, config_edit=None):
    return {"c.json": demo_config(edit=config_edit), "s": session(), "s/session.json": subject_info(value)}


def prior(stature):
    def edit(c):
        c["identify"]["prior"]["stature_mm"] = stature
    return edit


CASES = [
    Case("session: stature below the range", RUN, 2,
         "session.json: /subject_info/stature_mm: expected a finite number in 1000..2500 mm, got 250",
         files=files({"stature_mm": 250})),
    Case("session: body mass as text", RUN, 2,
         'session.json: /subject_info/body_mass_kg: expected a finite number in 20..300 kg, got string "70kg"',
         files=files({"body_mass_kg": "70kg"})),
    Case("session: club length above the range", RUN, 2,
         "session.json: /subject_info/club_length_mm: expected a finite number in 300..1400 mm, got 2000",
         files=files({"club_length_mm": 2000})),
    Case("session: unknown handedness", RUN, 2,
         'session.json: /subject_info/handedness: expected "right" or "left", got "both"',
         files=files({"handedness": "both"})),
    Case("session: unknown key in subject_info", RUN, 2,
         "session.json: /subject_info/height_mm: unknown key; known: stature_mm, body_mass_kg, handedness, "
         "club_length_mm", files=files({"height_mm": 1700})),
    Case("session: subject_info not an object", RUN, 2,
         "session.json: /subject_info: expected an object, got array", files=files([1650])),
    Case("run: the prior asks for the session's stature, the session has none", RUN, 2,
         ["session.json: /subject_info/stature_mm: missing (the prior's stature comes from the session: "
          '/identify/prior/stature_mm is "session" or not given; hint: add "subject_info"'],
         files=files(None, prior("session"))),
    Case("run: the prior's stature a word other than session", RUN, 2,
         '/identify/prior/stature_mm: expected a stature in mm (1000..2500) or "session" (the session\'s '
         'subject_info.stature_mm), got "sesion"',
         files=files({"stature_mm": 1650}, prior("sesion"))),
]
