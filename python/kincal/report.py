"""kincal report: one self-contained HTML page of a result file or a batch folder.

    python3 -m kincal.report RESULT.h5|BATCH_DIR [-o report.html] [--force]

Every figure is drawn by matplotlib as SVG and put inline in the page; the page needs no network
and no file beside it. The 3-D club-head path turns with a slider over views rendered at 15°
steps. A little script at the end of the page sorts the batch table, turns the 3-D view and
counts the figures into ``document.body.dataset`` (what the browser test reads).
"""

from __future__ import annotations

import argparse
import html
import io
import json
import os
import re
import sys
from typing import Dict, List, Optional

import numpy as np

from . import Group, Result, load

plt = None  # matplotlib.pyplot, imported once the input is known to be good (it takes a while)


def _matplotlib() -> None:
    global plt
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as pyplot

    pyplot.rcParams.update({
        "svg.fonttype": "path",   # text as paths: no font needed where the page is opened
        "svg.hashsalt": "kincal",  # the same input gives the same page
        "figure.dpi": 96,
        "font.size": 9,
        "axes.grid": True,
        "grid.alpha": 0.3,
    })
    plt = pyplot

STATUS_COLOURS = {"ok": "#2e7d32", "warning": "#ef6c00", "failed": "#c62828", "unknown": "#616161"}


# --- figures ----------------------------------------------------------------------------------

class Figures:
    """Collects the SVG of each figure with a unique id prefix (ids inside SVGs do not clash)."""

    def __init__(self) -> None:
        self.count = 0

    def svg(self, fig, name: str) -> str:
        buf = io.StringIO()
        fig.savefig(buf, format="svg", bbox_inches="tight")
        plt.close(fig)
        self.count += 1
        text = buf.getvalue()
        text = text[text.index("<svg"):]
        prefix = f"f{self.count}_"
        text = re.sub(r'id="([^"]+)"', lambda m: f'id="{prefix}{m.group(1)}"', text)
        text = re.sub(r'url\(#([^)]+)\)', lambda m: f"url(#{prefix}{m.group(1)})", text)
        text = re.sub(r'((?:xlink:)?href)="#([^"]+)"', lambda m: f'{m.group(1)}="#{prefix}{m.group(2)}"', text)
        return text

    def figure(self, fig, name: str, caption: str) -> str:
        return (f'<figure class="kincal-figure" data-figure="{name}">{self.svg(fig, name)}'
                f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _m(v) -> np.ndarray:
    return np.asarray(v, dtype=float)


def path_3d_frames(figs: Figures, tr: Group, ball: Optional[np.ndarray]) -> str:
    """The club-head path in 3-D, one frame per azimuth, with the ball, impact and swing plane."""
    p = _m(tr["club_head"])
    step = max(1, len(p) // 600)
    ps = p[::step]
    truth = _m(tr["truth_club_head"])[::step] if "truth_club_head" in tr else None
    impact = _m(tr.attrs.get("impact_position", p[int(tr.attrs.get("impact_index", 0))]))
    normal = _m(tr.attrs.get("swing_plane_normal", [0, 0, 1]))
    # The swing plane: a square through the impact point, spanning the path's extent.
    u = np.cross(normal, [1.0, 0, 0])
    if np.linalg.norm(u) < 1e-6:
        u = np.cross(normal, [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    half = 0.5 * float(np.max(np.ptp(p, axis=0)))
    corners = np.array([impact + half * (a * u + b * v) for a, b in [(-1, -1), (1, -1), (1, 1), (-1, 1)]])
    frames = []
    azimuths = list(range(-60, 300, 15))
    lim_lo, lim_hi = p.min(axis=0), p.max(axis=0)
    centre, span = (lim_lo + lim_hi) / 2, float(np.max(lim_hi - lim_lo)) / 2 * 1.05
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    for k, az in enumerate(azimuths):
        fig = plt.figure(figsize=(6.2, 5.2))
        ax = fig.add_subplot(111, projection="3d")
        ax.plot(ps[:, 0], ps[:, 1], ps[:, 2], color="#1565c0", lw=1.4, label="club head (kincal)")
        if truth is not None:
            ax.plot(truth[:, 0], truth[:, 1], truth[:, 2], color="#9e9e9e", lw=1.0, ls="--", label="truth")
        ax.add_collection3d(Poly3DCollection([corners], alpha=0.12, facecolor="#ffb300", edgecolor="#ff8f00"))
        if ball is not None:
            ax.scatter(*ball, color="white", edgecolor="black", s=60, depthshade=False, label="ball")
        ax.scatter(*impact, color="#c62828", s=40, depthshade=False, label="impact")
        ax.set_xlim(centre[0] - span, centre[0] + span)
        ax.set_ylim(centre[1] - span, centre[1] + span)
        ax.set_zlim(centre[2] - span, centre[2] + span)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm), towards the ball")
        ax.set_zlabel("z (mm), up")
        ax.view_init(elev=20, azim=az)
        ax.legend(loc="upper left", fontsize=7)
        frames.append(f'<div class="frame" data-azimuth="{az}"{"" if k == 4 else " hidden"}>{figs.svg(fig, "path3d")}</div>')
    figs.count -= len(azimuths) - 1  # one figure, many views
    return ('<figure class="kincal-figure" data-figure="path3d"><div class="turn">' + "".join(frames) + "</div>"
            f'<label>azimuth <input type="range" class="turner" min="0" max="{len(azimuths) - 1}" value="4"> '
            '<span class="azimuth">0°</span></label>'
            "<figcaption>Club-head path in 3-D (drag the slider to turn it): ball, impact point, swing plane"
            + (", true path dashed" if truth is not None else "") + "</figcaption></figure>")


def path_views(figs: Figures, tr: Group, ball) -> str:
    p = _m(tr["club_head"])
    truth = _m(tr["truth_club_head"]) if "truth_club_head" in tr else None
    i = int(tr.attrs.get("impact_index", 0))
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for ax, (a, b, title) in zip(axes, [(0, 1, "top view (x, y)"), (1, 2, "side view (y, z)")]):
        ax.plot(p[:, a], p[:, b], color="#1565c0", lw=1.2, label="kincal")
        if truth is not None:
            ax.plot(truth[:, a], truth[:, b], color="#9e9e9e", ls="--", lw=1.0, label="truth")
        if ball is not None:
            ax.plot(ball[a], ball[b], "o", mfc="white", mec="black", ms=8, label="ball")
        ax.plot(p[i, a], p[i, b], "o", color="#c62828", ms=5, label="impact")
        ax.set_title(title)
        ax.set_xlabel("xyz"[a] + " (mm)")
        ax.set_ylabel("xyz"[b] + " (mm)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(fontsize=7)
    return figs.figure(fig, "views", "The path from above and from the side")


def speed_figure(figs: Figures, tr: Group) -> str:
    t = _m(tr["t"])
    v = _m(tr["speed"])
    i = int(tr.attrs.get("impact_index", 0))
    fig, ax = plt.subplots(figsize=(10, 3.4))
    ax.plot(t, v, color="#1565c0", lw=1.2, label="kincal")
    if "truth_speed" in tr:
        ax.plot(t, _m(tr["truth_speed"]), color="#9e9e9e", ls="--", lw=1.0, label="truth")
    ax.axvline(t[i], color="#c62828", lw=1, label=f"impact, {float(tr.attrs.get('impact_speed_mps', v[i])):.2f} m/s")
    _shade_saturated(ax, t, tr)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("club-head speed (m/s)")
    ax.legend(fontsize=7)
    return figs.figure(fig, "speed", "Club-head speed over the swing; impact marked, saturated samples shaded")


def _shade_saturated(ax, t, tr: Group) -> None:
    if "saturated" not in tr:
        return
    sat = np.asarray(tr["saturated"]).astype(bool)
    first = True
    k = 0
    while k < len(sat):
        if sat[k]:
            j = k
            while j + 1 < len(sat) and sat[j + 1]:
                j += 1
            ax.axvspan(t[k], t[min(j + 1, len(t) - 1)], color="#c62828", alpha=0.18, lw=0,
                       label="saturated" if first else None)
            first = False
            k = j + 1
        else:
            k += 1


def angles_figure(figs: Figures, r: Result) -> str:
    tr = r.get("trajectory")
    touches = r.get("input", Group()).get("touches")
    names = r.get("input", Group()).get("joint_names", [])
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), gridspec_kw={"width_ratios": [1.3, 1]})
    if touches is not None and len(touches.get("ids", [])):
        q = _m(touches["q"])
        t = _m(touches["t"])
        for k in range(q.shape[1]):
            axes[0].plot(t, q[:, k], "o-", ms=3, lw=0.8, label=names[k] if k < len(names) else f"q{k + 1}")
        if "t_start" in touches:
            for a, b in zip(_m(touches["t_start"]), _m(touches["t_end"])):
                axes[0].axvspan(a, b, color="#43a047", alpha=0.15, lw=0)
        for tid, tt in zip(touches["ids"], t):
            axes[0].annotate(tid, (tt, axes[0].get_ylim()[1]), fontsize=6, ha="center", va="top")
        axes[0].set_title("at the touches (still windows shaded)")
        axes[0].set_xlabel("t (s)")
        axes[0].set_ylabel("joint angle (rad)")
    if tr is not None:
        t = _m(tr["t"])
        q = _m(tr["q"])
        for k in range(q.shape[1]):
            axes[1].plot(t, q[:, k], lw=1.0, label=names[k] if k < len(names) else f"q{k + 1}")
        _shade_saturated(axes[1], t, tr)
        axes[1].axvline(t[int(tr.attrs.get("impact_index", 0))], color="#c62828", lw=1)
        axes[1].set_title("over the swing (saturated stretches shaded)")
        axes[1].set_xlabel("t (s)")
    axes[1].legend(fontsize=6, loc="best")
    return figs.figure(fig, "angles", "Joint angles: at each touch with its still window, and over the swing")


def residuals_figure(figs: Figures, r: Result) -> Optional[str]:
    stages = [s for s in ("identify", "calibrate") if s in r and "residuals" in r[s]]
    if not stages:
        return None
    ids = list(r["input"]["touches"]["ids"]) if "input" in r and "touches" in r["input"] else []
    fig, ax = plt.subplots(figsize=(10, 3.4))
    width = 0.8 / len(stages)
    colours = {"identify": "#8e24aa", "calibrate": "#1565c0"}
    for k, s in enumerate(stages):
        res = np.linalg.norm(_m(r[s]["residuals"]), axis=1)
        labels = list(r[s].get("touch_ids", []))  # the residuals in the order of the stage's touches
        for l in labels:
            if l not in ids:
                ids.append(l)
        x = np.array([ids.index(l) for l in labels], dtype=float)
        ax.bar(x + (k - (len(stages) - 1) / 2) * width, res, width, color=colours[s], label=f"{s} ({len(res)} touches)")
    ax.set_xticks(range(len(ids)))
    ax.set_xticklabels(ids, fontsize=7)
    ax.set_ylabel("|residual| (mm)")
    ax.legend(fontsize=7)
    return figs.figure(fig, "residuals", "Residual of each touch, identify beside calibrate")


def validation_figure(figs: Figures, r: Result) -> Optional[str]:
    """The held-out touches: each residual's components ± their predicted 1σ (mm), and the
    normalised residuals against the ±3σ band of the warning."""
    if "validate" not in r or "residuals" not in r["validate"]:
        return None
    v = r["validate"]
    ids = list(v["touch_ids"])
    res, sig, z = _m(v["residuals"]), _m(v["sigma"]), _m(v["normalised"])
    if res.size == 0:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
    x = np.arange(len(ids), dtype=float)
    colours = ("#c62828", "#2e7d32", "#1565c0")
    for k, axis in enumerate("xyz"):
        axes[0].errorbar(x + (k - 1) * 0.22, res[:, k], yerr=sig[:, k], fmt="o", ms=3, lw=1, capsize=2,
                         color=colours[k], label=f"{axis} ± 1σ")
        axes[1].plot(x + (k - 1) * 0.22, z[:, k], "o", ms=4, color=colours[k], label=axis)
    axes[0].axhline(0, color="#555", lw=0.8)
    axes[0].set_ylabel("residual (mm)")
    axes[0].set_title("residual ± its predicted 1σ")
    axes[1].axhspan(-3, 3, color="#e8f5e9", zorder=0)
    for y in (-3, 3):
        axes[1].axhline(y, color="#c62828", lw=0.8, ls="--")
    axes[1].set_ylabel("normalised residual (σ)")
    axes[1].set_title("normalised (N(0, 1) when the σ are right); ±3σ dashed")
    for ax in axes:
        ax.set_xticks(x)
        ax.set_xticklabels(ids, fontsize=7)
        ax.legend(fontsize=6, loc="best")
    return figs.figure(fig, "validation", "Held-out touches predicted with the final estimate: residuals and their σ")


def estimates_figure(figs: Figures, r: Result) -> Optional[str]:
    stages = [s for s in ("identify", "calibrate") if s in r]
    if not stages:
        return None
    lengths = list(r["model"]["parameter_names"]) if "model" in r else []
    fig, ax = plt.subplots(figsize=(10, 3.6))
    colours = {"identify": "#8e24aa", "calibrate": "#1565c0"}
    for k, s in enumerate(stages):
        g = r[s]
        names = list(g["names"])
        idx = [names.index(n) for n in lengths if n in names]
        if not idx:
            continue
        truth = _m(g["truth"]) if "truth" in g else None
        vals = _m(g["values"])[idx]
        sig = _m(g["sigma"])[idx]
        ref = truth[idx] if truth is not None else vals * 0
        x = np.arange(len(idx)) + (k - 0.5) * 0.25
        ax.errorbar(x, vals - ref, yerr=sig, fmt="o", capsize=4, color=colours[s], label=f"{s} ± 1σ")
    ax.axhline(0, color="black", lw=0.8)
    ax.set_xticks(range(len(lengths)))
    ax.set_xticklabels(lengths)
    has_truth = any("truth" in r[s] for s in stages)
    ax.set_ylabel("estimate − truth (mm)" if has_truth else "estimate (mm)")
    ax.legend(fontsize=7)
    return figs.figure(fig, "estimates", "Lengths ± 1σ" + (" against the truth (0 = the true length)" if has_truth else ""))


def correlation_figure(figs: Figures, r: Result) -> Optional[str]:
    stages = [s for s in ("identify", "calibrate") if s in r and "correlation" in r[s]]
    if not stages:
        return None
    fig, axes = plt.subplots(1, len(stages), figsize=(5.5 * len(stages) + 1, 5.2), squeeze=False)
    im = None
    for ax, s in zip(axes[0], stages):
        c = _m(r[s]["correlation"])
        names = list(r[s]["names"])
        im = ax.imshow(c, cmap="RdBu_r", vmin=-1, vmax=1)
        ax.set_xticks(range(len(names)))
        ax.set_yticks(range(len(names)))
        ax.set_xticklabels(names, rotation=90, fontsize=5 if len(names) > 10 else 7)
        ax.set_yticklabels(names, fontsize=5 if len(names) > 10 else 7)
        ax.set_title(s)
        ax.grid(False)
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.8, label="ρ")
    return figs.figure(fig, "correlation", "Correlation of the estimates (|ρ| > 0.95 is a warning)")


# --- page -------------------------------------------------------------------------------------

STYLE = """
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1200px; color: #212121; }
h1 { font-size: 1.5em; } h2 { font-size: 1.15em; margin-top: 1.6em; border-bottom: 1px solid #ddd; }
.status { display: inline-block; padding: 0.2em 0.7em; border-radius: 0.3em; color: white; font-weight: bold; }
ul.reasons li { margin: 0.2em 0; }
table { border-collapse: collapse; font-size: 0.85em; }
td, th { border: 1px solid #ddd; padding: 0.25em 0.5em; text-align: right; }
th { background: #f5f5f5; cursor: pointer; } td.text, th.text { text-align: left; }
figure { margin: 1em 0; } figure svg { max-width: 100%; height: auto; }
figcaption { font-size: 0.85em; color: #555; }
.frame[hidden] { display: none; }
"""

SCRIPT = """
(function () {
  document.querySelectorAll('figure[data-figure="path3d"]').forEach(function (f) {
    var frames = f.querySelectorAll('.frame'), turner = f.querySelector('.turner'), label = f.querySelector('.azimuth');
    function show() {
      frames.forEach(function (fr, i) { fr.hidden = i !== Number(turner.value); });
      label.textContent = frames[Number(turner.value)].dataset.azimuth + '°';
    }
    turner.addEventListener('input', show);
    show();
  });
  document.querySelectorAll('table.sortable').forEach(function (table) {
    table.querySelectorAll('th').forEach(function (th, col) {
      th.addEventListener('click', function () {
        var body = table.tBodies[0], rows = Array.prototype.slice.call(body.rows);
        var dir = th.dataset.dir === 'asc' ? -1 : 1;
        th.dataset.dir = dir === 1 ? 'asc' : 'desc';
        rows.sort(function (a, b) {
          var x = a.cells[col].dataset.value || a.cells[col].textContent, y = b.cells[col].dataset.value || b.cells[col].textContent;
          var nx = parseFloat(x), ny = parseFloat(y);
          if (!isNaN(nx) && !isNaN(ny)) return dir * (nx - ny);
          return dir * x.localeCompare(y);
        });
        rows.forEach(function (r) { body.appendChild(r); });
      });
    });
  });
  var figures = document.querySelectorAll('figure.kincal-figure');
  var withData = 0;
  figures.forEach(function (f) { if (f.querySelector('svg path, svg use')) withData += 1; });
  document.body.dataset.figures = String(figures.length);
  document.body.dataset.figuresWithData = String(withData);
})();
"""


def _page(title: str, status: str, reasons: List[str], body: str) -> str:
    colour = STATUS_COLOURS.get(status, STATUS_COLOURS["unknown"])
    items = "".join(f"<li>{html.escape(x)}</li>" for x in reasons) or "<li>no finding of any rule</li>"
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{STYLE}</style></head><body>"
            f"<h1>{html.escape(title)}</h1>"
            f'<p>status <span class="status" id="status" style="background:{colour}">{html.escape(status)}</span> '
            '<small>(rules: docs/quality.md)</small></p>'
            f'<ul class="reasons">{items}</ul>{body}<script>{SCRIPT}</script></body></html>\n')


def _table(headers: List[str], rows: List[List], sortable: bool = False, text_cols=()) -> str:
    head = "".join(f'<th class="{"text" if i in text_cols else ""}">{html.escape(h)}</th>' for i, h in enumerate(headers))
    body = []
    for row in rows:
        cells = []
        for i, c in enumerate(row):
            if isinstance(c, tuple):  # (shown, sort value)
                cells.append(f'<td data-value="{c[1]}">{html.escape(str(c[0]))}</td>')
            else:
                cells.append(f'<td class="{"text" if i in text_cols else ""}">{html.escape(str(c))}</td>')
        body.append("<tr>" + "".join(cells) + "</tr>")
    return (f'<table class="{"sortable" if sortable else ""}"><thead><tr>{head}</tr></thead>'
            f'<tbody>{"".join(body)}</tbody></table>')


def _fmt(v, digits=2) -> str:
    try:
        v = float(v)
    except (TypeError, ValueError):
        return str(v)
    return "" if not np.isfinite(v) else f"{v:.{digits}f}"


def result_page(path: str) -> str:
    r = load(path)
    figs = Figures()
    parts = []
    inp = r.get("input", Group())
    ball = _m(inp.attrs["ball"]) if "ball" in inp.attrs else None
    tr = r.get("trajectory")
    if tr is not None:
        f = tr.attrs
        parts.append("<h2>Swing</h2>")
        parts.append(_table(["", "kincal", "truth"], [
            ["miss at the ball (mm)", _fmt(f.get("miss_mm")), _fmt(f.get("truth_miss_mm", float("nan")))],
            ["impact speed (m/s)", _fmt(f.get("impact_speed_mps")), _fmt(f.get("truth_impact_speed_mps", float("nan")))],
            ["swing plane (deg)", _fmt(f.get("swing_plane_deg")), _fmt(f.get("truth_swing_plane_deg", float("nan")))],
            ["path error RMS (mm)", _fmt(f.get("rms_error_mm", float("nan"))), ""],
        ], text_cols=(0,)))
        parts.append(path_3d_frames(figs, tr, ball))
        parts.append(path_views(figs, tr, ball))
        parts.append(speed_figure(figs, tr))
    parts.append("<h2>Joint angles</h2>")
    parts.append(angles_figure(figs, r))
    parts.append("<h2>Estimates</h2>")
    for make in (estimates_figure, residuals_figure, correlation_figure):
        out = make(figs, r)
        if out:
            parts.append(out)
    for s in ("identify", "calibrate"):
        if s not in r:
            continue
        g = r[s]
        truth = _m(g["truth"]) if "truth" in g else None
        units = g.get("units", [])
        rows = []
        for i, n in enumerate(g["names"]):
            rows.append([n, _fmt(g["values"][i], 4), _fmt(g["sigma"][i], 4), units[i] if i < len(units) else "",
                         _fmt(truth[i], 4) if truth is not None else ""])
        parts.append(f"<h3>{s} ({html.escape(str(g.attrs.get('solver', '')))}, "
                     f"{'converged' if g.attrs.get('converged') else 'NOT converged'}, χ² {_fmt(g.attrs.get('chi2'))})</h3>")
        parts.append(_table(["name", "value", "1σ", "units", "truth"], rows, text_cols=(0, 3)))
    out = validation_figure(figs, r)
    if out:
        v = r["validate"]
        parts.append("<h2>Held-out validation</h2>")
        parts.append(f"<p>{len(v['touch_ids'])} touches that neither identify nor calibrate used, predicted with "
                     f"{html.escape(str(v.attrs.get('estimate', '')))}: residual RMS {_fmt(v.attrs.get('rms_mm'))} mm, "
                     f"χ² {_fmt(v.attrs.get('chi2'))} for {v.attrs.get('dof', '')} degrees of freedom.</p>")
        parts.append(out)
        sig_eq, chi2, norm = _m(v["sigma_equivalent"]), _m(v["chi2"]), _m(v["residual_norm"])
        rows = [[t, _fmt(norm[i]), _fmt(chi2[i]), _fmt(sig_eq[i]), "beyond 3σ" if sig_eq[i] > 3 else ""]
                for i, t in enumerate(v["touch_ids"])]
        parts.append(_table(["touch", "|residual| (mm)", "χ² (3 dof)", "σ", ""], rows, text_cols=(0, 4)))
    flags = list(inp.get("flags", [])) + list(tr.get("flags", []) if tr is not None else [])
    if flags:
        parts.append("<h2>Flags</h2><ul>" + "".join(f"<li>{html.escape(x)}</li>" for x in flags) + "</ul>")
    parts.append("<h2>Provenance</h2>")
    prov = r.get("provenance", Group())
    rows = [[k, str(r.attrs.get(k, ""))] for k in ("kincal_version", "schema_version", "created_utc", "frame")]
    rows += [[k, str(v)] for k, v in prov.attrs.items()]
    rows += [["session", str(inp.attrs.get("session", ""))], ["sensor", f"{inp.attrs.get('sensor_plugin', '')} {inp.attrs.get('sensor_version', '')}"]]
    for name, digest in zip(prov.get("plugins", []), prov.get("plugin_sha256", [])):
        rows.append([f"plugin {name}", f"sha256 {digest}"])
    for name, digest in zip(inp.get("files", []), inp.get("sha256", [])):
        rows.append([f"file {name}", f"sha256 {digest}"])
    parts.append(_table(["", ""], rows, text_cols=(0, 1)))
    title = f"kincal report: {inp.attrs.get('session', os.path.basename(path))}"
    return _page(title, r.status, r.reasons, "".join(parts))


def _profile(session: str) -> str:
    try:
        with open(session, encoding="utf-8") as f:
            return str(json.load(f).get("profile", "unknown"))
    except (OSError, ValueError):
        return "unknown"


def batch_page(folder: str) -> str:
    s = load(os.path.join(folder, "summary.h5"))["summary"]
    sessions = list(s["sessions"])
    names = list(s["length_names"])
    lengths = _m(s["lengths"])
    errors = _m(s["length_errors"])
    quality = list(s.get("quality", ["unknown"] * len(sessions)))
    reasons = list(s.get("quality_reasons", [""] * len(sessions)))
    profiles, sigmas = [], []
    for i, name in enumerate(sessions):
        res = s["results"][i]
        prof, sig = "unknown", np.full(len(names), np.nan)
        if res and os.path.exists(os.path.join(folder, res)):
            r = load(os.path.join(folder, res))
            prof = _profile(str(r.get("input", Group()).attrs.get("session", "")))
            stage = r.get("calibrate") or r.get("identify")
            if stage is not None:
                nm = list(stage["names"])
                sig = np.array([float(stage["sigma"][nm.index(n)]) if n in nm else np.nan for n in names])
        profiles.append(prof)
        sigmas.append(sig)
    figs = Figures()
    rows = []
    for i, name in enumerate(sessions):
        row = [name, s["status"][i], quality[i]]
        for k in range(len(names)):
            row.append((f"{_fmt(lengths[i, k], 1)} ± {_fmt(sigmas[i][k], 1)}", _fmt(lengths[i, k], 3)))
        row += [_fmt(s["miss_mm"][i]), _fmt(s["impact_speed"][i]), profiles[i], reasons[i]]
        rows.append(row)
    headers = ["session", "run", "quality"] + [f"{n} (mm)" for n in names] + ["miss (mm)", "impact speed (m/s)", "profile", "reasons"]
    parts = ["<h2>Sessions</h2><p>Click a column's head to sort by it.</p>",
             _table(headers, rows, sortable=True, text_cols=(0, 1, 2, len(headers) - 2, len(headers) - 1))]
    groups = sorted(set(profiles))
    if np.isfinite(errors).any():
        fig, ax = plt.subplots(figsize=(10, 3.8))
        width = 0.8 / max(1, len(groups))
        for g_i, g in enumerate(groups):
            rows_g = [i for i, p in enumerate(profiles) if p == g]
            for k in range(len(names)):
                vals = errors[rows_g, k]
                vals = vals[np.isfinite(vals)]
                x = k + (g_i - (len(groups) - 1) / 2) * width
                ax.scatter(np.full(len(vals), x), vals, s=14, color=f"C{g_i}", label=g if k == 0 else None)
                if len(vals):
                    ax.hlines(np.mean(vals), x - width / 2, x + width / 2, color=f"C{g_i}")
        ax.axhline(0, color="black", lw=0.8)
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels(names)
        ax.set_ylabel("length error (mm)")
        ax.legend(fontsize=7, title="sensor profile")
        parts.append("<h2>Distributions</h2>" + figs.figure(fig, "length_errors", "Length errors by sensor profile (bar: mean)"))
    miss = _m(s["miss_mm"])
    if np.isfinite(miss).any():
        fig, ax = plt.subplots(figsize=(6, 3.4))
        data = [miss[[i for i, p in enumerate(profiles) if p == g]] for g in groups]
        data = [d[np.isfinite(d)] for d in data]
        for g_i, d in enumerate(data):
            ax.scatter(np.full(len(d), g_i), d, color=f"C{g_i}", s=16)
            if len(d):
                ax.hlines(np.mean(d), g_i - 0.3, g_i + 0.3, color=f"C{g_i}")
        ax.set_xticks(range(len(groups)))
        ax.set_xticklabels(groups)
        ax.set_yscale("symlog", linthresh=10)
        top = max([float(np.max(d)) for d in data if len(d)] + [10.0])
        ax.set_ylim(0, top * 2)
        ax.set_ylabel("miss at the ball (mm)")
        parts.append(figs.figure(fig, "miss", "Miss at the ball by sensor profile (bar: mean; log scale above 10 mm)"))
    worst = "failed" if "failed" in quality else "warning" if "warning" in quality else "ok" if quality else "unknown"
    counts = {q: quality.count(q) for q in ("ok", "warning", "failed")}
    summary = [f"{len(sessions)} sessions: {counts['ok']} ok, {counts['warning']} warning, {counts['failed']} failed"]
    return _page(f"kincal batch report: {os.path.basename(os.path.abspath(folder))}", worst, summary, "".join(parts))


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="kincal report", description=__doc__.splitlines()[0])
    ap.add_argument("input", help="result file (HDF5) or batch folder (with summary.h5)")
    ap.add_argument("-o", "--output", help="HTML file; default: report.html beside the input")
    ap.add_argument("--force", action="store_true", help="overwrite an existing report")
    a = ap.parse_args(argv)
    if os.path.isdir(a.input):
        if not os.path.exists(os.path.join(a.input, "summary.h5")):
            print(f"kincal report: {a.input}: no summary.h5 (expected a folder written by kincal batch)", file=sys.stderr)
            return 2
        default = os.path.join(a.input, "report.html")
    else:
        default = os.path.splitext(a.input)[0] + "_report.html"
    out = a.output or default
    if os.path.exists(out) and not a.force:
        print(f"kincal report: {out}: exists already; expected a new file (hint: --force to overwrite)", file=sys.stderr)
        return 2
    try:
        if not os.path.isdir(a.input):
            load(a.input)  # a readable result file before anything else
        _matplotlib()
        page = batch_page(a.input) if os.path.isdir(a.input) else result_page(a.input)
    except OSError as e:
        print(f"kincal report: {a.input}: cannot read: {e}", file=sys.stderr)
        return 2
    except KeyError as e:
        print(f"kincal report: {a.input}: missing {e} (expected a kincal result file)", file=sys.stderr)
        return 2
    tmp = out + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(page)
    os.replace(tmp, out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
