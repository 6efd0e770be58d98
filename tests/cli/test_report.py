"""kincal report in a real browser: Debian's headless Chromium opens the report of the demo and of
a batch; no console errors (a page with a deliberate console.error proves the check sees one),
every figure is present with data, the 3-D view turns, and a screenshot is not blank."""
import os
import re
import subprocess
import shutil

import h5py
import numpy as np
import matplotlib.image

from clitest import check, finish, run, scratch

TMP = scratch("kincal_report_")
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--enable-logging=stderr", "--v=0", "--hide-scrollbars"]


def chromium(page, *extra):
    profile = os.path.join(TMP, "profile")
    shutil.rmtree(profile, ignore_errors=True)
    p = subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *extra, "file://" + os.path.abspath(page)],
                       capture_output=True, text=True, timeout=180)
    return p


def console_errors(stderr):
    """Console messages of level warning or error, and uncaught exceptions, as Chromium logs them."""
    return [l for l in stderr.splitlines() if "CONSOLE" in l and ("ERROR" in l or "WARNING" in l or "Uncaught" in l)]


def look(page, figures, label, height):
    """Opens the page: its DOM after the scripts ran, the console, a screenshot."""
    p = chromium(page, "--virtual-time-budget=5000", "--dump-dom")
    dom = p.stdout
    errors = console_errors(p.stderr)
    check(p.returncode == 0 and "<body" in dom, f"{label}: chromium --dump-dom: {p.returncode} {p.stderr[-500:]}")
    check(not errors, f"{label}: console errors {errors}")
    m = re.search(r'<body[^>]*data-figures="(\d+)"[^>]*data-figures-with-data="(\d+)"', dom)
    check(m is not None and int(m.group(1)) == len(figures) and int(m.group(2)) == len(figures),
          f"{label}: the page's own count of figures {m.groups() if m else None}, expected {len(figures)}")
    for name in figures:
        block = re.search(rf'<figure class="kincal-figure" data-figure="{name}">(.*?)</figure>', dom, re.S)
        check(block is not None and block.group(1).count("<path") >= 10, f"{label}: figure {name} with data")
    shot = os.path.join(TMP, label + ".png")
    p = chromium(page, f"--window-size=1280,{height}", f"--screenshot={shot}")
    check(p.returncode == 0 and os.path.exists(shot), f"{label}: screenshot {p.stderr[-300:]}")
    if os.path.exists(shot):
        img = matplotlib.image.imread(shot)[..., :3]
        not_white = float(np.mean(np.any(img < 0.9, axis=2)))
        colours = len(np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0))
        check(img.shape[0] == height and not_white > 0.02 and colours > 50,
              f"{label}: screenshot blank? {not_white:.3f} non-white, {colours} colours")
    return dom


# the console check sees an error when there is one
bad = os.path.join(TMP, "bad.html")
with open(bad, "w") as f:
    f.write("<!DOCTYPE html><html><body><script>console.error('deliberate'); undefinedFunction();</script></body></html>")
p = chromium(bad, "--virtual-time-budget=2000", "--dump-dom")
check(len(console_errors(p.stderr)) >= 1, f"the console check sees a console.error: {p.stderr[-800:]}")

# --- the demo's report
demo = os.path.join(TMP, "demo.h5")
rc, so, se = run("run", "configs/demo.json", "-o", demo)
check(rc == 0, f"run: {se}")
page = os.path.join(TMP, "demo.html")
rc, so, se = run("report", demo, "-o", page)
check(rc == 0 and so.strip() == f"wrote {page}", f"report: {rc} {so} {se}")
with open(page, encoding="utf-8") as f:
    html = f.read()
check(not re.search(r'(src|href)="(https?:)?//', html) and "<link" not in html, "self-contained: no external resource")
with h5py.File(demo, "r") as f:
    status = f["status"].attrs["status"]
    status = status.decode() if isinstance(status, bytes) else status
check(f'id="status" style="background:' in html and f">{status}</span>" in html, "status at the top")
dom = look(page, ["path3d", "views", "speed", "angles", "estimates", "residuals", "correlation"], "demo", 2400)
check(len(re.findall(r'<div class="frame" data-azimuth="-?\d+"', dom)) == 24 and
      len(re.findall(r'<div class="frame" data-azimuth="-?\d+">', dom)) == 1, "one 3-D view shown, 23 hidden")
rc, so, se = run("report", demo, "-o", page)
check(rc == 2 and "exists already" in se, f"report again without --force: {rc} {se}")

# --- a batch's report
bdir = os.path.join(TMP, "batch")
rc, so, se = run("batch", "data/samples", "--config", "configs/batch.json", "-o", bdir, "-j", "2")
check(rc == 0, f"batch: {se}")
rc, so, se = run("report", bdir)
check(rc == 0 and so.strip() == f"wrote {os.path.join(bdir, 'report.html')}", f"batch report: {rc} {so} {se}")
dom = look(os.path.join(bdir, "report.html"), ["length_errors", "miss"], "batch", 1300)
rows = re.findall(r"<tr><td[^>]*>(s0\d)</td>", dom)
check(rows == ["s01", "s02", "s03"], f"batch table rows {rows}")
check("analog_rate_gyro" in dom and "mems_consumer" in dom, "batch: sensor profiles")

finish()
