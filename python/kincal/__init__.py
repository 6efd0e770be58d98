"""Read kincal result files.

    >>> import kincal
    >>> r = kincal.load("results/demo.h5")
    >>> r.status, r.reasons                      # "ok" | "warning" | "failed", list of str
    >>> r["trajectory"]["club_head"].units       # "mm"; an (N, 3) numpy array, rows = samples
    >>> r["calibrate"].table()                   # {name: (value, sigma, units)}

Every dataset becomes a numpy array (a ``kincal.Array``: an ``ndarray`` with ``.units``) or, for
strings, a list of ``str``; attributes become Python numbers, numpy arrays or ``str``. Matrices are
as the file stores them: row-major, one row per sample or touch.
"""

from __future__ import annotations

import json
from typing import Any, Dict, List

import h5py
import numpy as np

__all__ = ["Array", "Group", "Result", "load"]
__version__ = "0.1.0"


class Array(np.ndarray):
    """A numpy array with the ``units`` attribute of its dataset ("" when the file has none)."""

    def __new__(cls, data, units: str = ""):
        obj = np.asarray(data).view(cls)
        obj.units = units
        return obj

    def __array_finalize__(self, obj):
        self.units = getattr(obj, "units", "")


def _text(v: Any) -> Any:
    if isinstance(v, bytes):
        return v.decode("utf-8")
    if isinstance(v, np.ndarray) and v.dtype.kind in ("O", "S"):
        return [_text(x) for x in v.tolist()]
    if isinstance(v, np.generic):
        return v.item()
    return v


class Group(dict):
    """A group: its datasets and sub-groups by name (a dict), its attributes in ``attrs``."""

    def __init__(self, name: str = "/"):
        super().__init__()
        self.name = name
        self.attrs: Dict[str, Any] = {}

    def table(self) -> Dict[str, tuple]:
        """An estimate group (/identify, /calibrate) as {name: (value, sigma, units)}."""
        names = self["names"]
        units = self.get("units")
        out = {}
        for i, n in enumerate(names):
            u = units[i] if isinstance(units, list) and i < len(units) else ""
            out[n] = (float(self["values"][i]), float(self["sigma"][i]), u)
        return out


def _read(g: h5py.Group, name: str) -> Group:
    out = Group(name)
    for k, v in g.attrs.items():
        out.attrs[k] = _text(v)
    for k, item in g.items():
        if isinstance(item, h5py.Group):
            out[k] = _read(item, (name.rstrip("/") + "/" + k))
            continue
        data = item[()]
        if item.dtype.kind in ("O", "S") or h5py.check_string_dtype(item.dtype) is not None:
            out[k] = _text(np.asarray(data, dtype=object)) if np.ndim(data) else _text(data)
        else:
            out[k] = Array(data, _text(item.attrs.get("units", "")))
    return out


class Result(Group):
    """A whole result file: the root group, with the quality status at hand."""

    path: str

    @property
    def status(self) -> str:
        """The run's quality status ("ok", "warning", "failed"), or "unknown" for a file without one."""
        s = self.get("status")
        return s.attrs.get("status", "unknown") if isinstance(s, Group) else "unknown"

    @property
    def reasons(self) -> List[str]:
        """The status's reasons as "stage: level: text"."""
        s = self.get("status")
        if not isinstance(s, Group):
            return []
        return [f"{st}: {lv}: {tx}" for st, lv, tx in zip(s.get("reason_stage", []), s.get("reason_level", []),
                                                          s.get("reasons", []))]

    @property
    def config(self) -> Dict[str, Any]:
        """The run's config (JSON) as a dict."""
        return json.loads(self.attrs.get("config", "{}"))


def load(path: str) -> Result:
    """Reads a kincal result file (or a batch's summary.h5) into memory."""
    with h5py.File(path, "r") as f:
        g = _read(f, "/")
    r = Result("/")
    r.update(g)
    r.attrs = g.attrs
    r.path = str(path)
    return r
