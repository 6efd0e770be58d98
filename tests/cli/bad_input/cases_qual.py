"""Rows: configs of the commands that write summaries (batch, compare). A batch config with a
structural problem is refused once, before any session runs and before the output folder is made;
a comparison whose config is bad writes no file."""
from bad_input.fixtures import Case, edited_json, session


def misspelt(doc):
    doc["identify"]["methd"] = doc["identify"].pop("touches")


def bad_loss(doc):
    doc["calibrate"]["loss"] = "hubber"


def both(doc):
    misspelt(doc)
    bad_loss(doc)


CASES = [
    Case("batch: a misspelt key in --config, refused before any session",
         ["batch", "{d}/ds", "-o", "{d}/out", "--config", "{d}/cfg.json"], 2,
         ["cfg.json: /identify/methd: unknown key"],
         files={"ds/s02": session("s02"), "cfg.json": edited_json("configs/batch.json", misspelt)}),
    Case("batch: two problems in --config, listed together",
         ["batch", "{d}/ds", "-o", "{d}/out", "--config", "{d}/cfg.json"], 2,
         ["cfg.json: 2 problems:", "/identify/methd: unknown key", "/calibrate/loss"],
         files={"ds/s02": session("s02"),
                "cfg.json": edited_json("configs/batch.json", both)}),
    Case("batch: a bad --set, refused before any session",
         ["batch", "{d}/ds", "-o", "{d}/out", "--set", "/calibrate/min_touches=-1"], 2,
         "/calibrate/min_touches", files={"ds/s02": session("s02")}),
    Case("batch: --config is a JSON array, not an object",
         ["batch", "{d}/ds", "-o", "{d}/out", "--config", "{d}/cfg.json"], 2,
         ["cfg.json: /: expected an object"],
         files={"ds/s02": session("s02"), "cfg.json": "[1, 2]\n"}),
    Case("compare: a misspelt key, no -o written",
         ["compare", "{d}/cfg.json", "--solvers", "ceres_lm,linear_qr", "-o", "{d}/cmp.h5"], 2,
         ["/identify/methd: unknown key"],
         files={"cfg.json": edited_json("configs/compare.json", misspelt)}, cwd="{src}"),
]
