"""A measurement case: the TOML file of ``docs/case-format.md`` and the CSV it names.

:func:`load_case` reads both and checks everything that can be checked without the netlist:
TOML syntax, unknown keys (named, with the allowed ones), value types, roles, derivative
methods, the compare window against the record, and that every column used exists.  Errors are
:class:`~mechanet.measure.data.MeasurementError` at the TOML file and line of the key (found by
scanning the text: tomllib gives positions only for syntax errors).  What needs the netlist
(probe names, units of probes and sources) is checked by the caller with
:func:`~mechanet.measure.data.check_unit` and :func:`~mechanet.measure.data.check_rate`.

A compared column must carry a signal in the compare window (:func:`check_channels`): a dead
channel (all zero), or one whose RMS is not finite, has no fitness term (the term divides by
the measured RMS) and is refused when the case is loaded, naming the case file's line and
the CSV column.  A Savitzky-Golay derivative window must fit the record in samples; one
spanning fewer samples than its polynomial order needs is widened, with a warning.
"""
from __future__ import annotations

import math
import re
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, InputWarning, Loc
from ..netlist.values import fmt, read_value
from .data import (MIN_SAMPLES, Measurement, MeasurementError, load_csv, read_unit,
                   require_columns)
from .derivative import FilterInfo, differentiate, savgol_plan
from .metrics import rms

ROLES = ("force", "voltage", "other")
DERIVATIVES = ("savgol", "spline", "none")

_TOP_KEYS = ("name", "data", "params", "drive", "compare", "window", "offset")
_DRIVE_KEYS = ("column", "derivative", "window", "order")
_COMPARE_KEYS = ("probe", "role")
_WINDOW_KEYS = ("from", "to")
_OFFSET_KEYS = ("estimate", "value")


@dataclass
class Drive:
    """Netlist source element ``source`` is driven by CSV column ``column``.

    ``derivative``: how the imposed signal is made from the column: ``"savgol"`` or
    ``"spline"`` (the source imposes d/dt of the column, filtered; ``window`` [s] and ``order``
    set the filter, see :mod:`~mechanet.measure.derivative`) or ``"none"`` (the column is
    imposed as it is, e.g. it already is the velocity).  ``loc``: the ``[drive.X]`` header."""

    source: str
    column: str
    derivative: str = "savgol"
    window: float = 0.02
    order: int = 3
    loc: Loc | None = None


@dataclass
class Signal:
    """Measured column ``column`` is compared with simulated probe ``probe``.

    ``role``: ``"force"`` (eq. 8's waveform term, weight b1), ``"voltage"`` (eq. 8's RMS
    term, weight b2) or ``"other"`` (reported, not in the fitness).  ``unit``: the unit written
    in the CSV header (None when none).  ``loc``: the ``[compare.X]`` header."""

    column: str
    probe: str
    role: str
    unit: str | None = None
    loc: Loc | None = None


@dataclass
class Case:
    """A loaded, checked measurement case.

    ``window``: the compare window (from, to) [s], the whole record by default.
    ``offset_estimate``: estimate a constant time offset between measurement and model;
    ``offset_value``: a given offset [s] (the model is evaluated at t - value), else None.
    ``key_locs``: TOML location of every key and table, by key path (``("drive", "Xx",
    "column")``); :meth:`loc` looks one up."""

    name: str
    path: Path
    meas: Measurement = field(repr=False)
    params: dict[str, float]
    drives: list[Drive]
    signals: list[Signal]
    window: tuple[float, float]
    offset_estimate: bool = False
    offset_value: float | None = None
    key_locs: dict[tuple[str, ...], Loc] = field(default_factory=dict, repr=False)

    def loc(self, *keys: str) -> Loc:
        """Location of the key path ``keys`` in the TOML file (its nearest written parent)."""
        return _nearest(self.key_locs, tuple(keys), str(self.path))

    def window_mask(self, t: np.ndarray | None = None) -> np.ndarray:
        """Boolean mask of the samples of ``t`` (default: the measurement's) in the window."""
        t = self.meas.t if t is None else np.asarray(t)
        return (t >= self.window[0]) & (t <= self.window[1])

    def drive_values(self, drive: Drive) -> tuple[np.ndarray, FilterInfo | None]:
        """The signal the source imposes, on the measurement's time grid: the column itself
        (``derivative = "none"``, info None) or its filtered derivative [column unit / s]."""
        y = self.meas.columns[drive.column]
        if drive.derivative == "none":
            return y.copy(), None
        return differentiate(self.meas.t, y, drive.derivative, drive.window, drive.order)


# ------------------------------------------------------------------------- key locations

_BARE = r"[A-Za-z0-9_-]+"
_PART = rf'(?:"(?:[^"\\]|\\.)*"|\'[^\']*\'|{_BARE})'
_DOTTED = rf"{_PART}(?:\s*\.\s*{_PART})*"
_TABLE_LINE = re.compile(rf"^\s*\[\[?\s*({_DOTTED})\s*\]\]?")
_KEY_LINE = re.compile(rf"^\s*({_DOTTED})\s*=")
_INLINE_KEY = re.compile(rf"[{{,]\s*({_DOTTED})\s*=")


def _parts(dotted: str) -> tuple[str, ...]:
    out = []
    for m in re.finditer(_PART, dotted):
        p = m.group(0)
        out.append(p[1:-1] if p[:1] in "\"'" else p)
    return tuple(out)


def key_locations(text: str, file: str) -> dict[tuple[str, ...], Loc]:
    """Where each table and key of a TOML text is written, by key path.  A line scanner: good
    for the plain files of the case format (tables, ``key = value``, one-line inline tables)."""
    locs: dict[tuple[str, ...], Loc] = {}
    table: tuple[str, ...] = ()
    for n, line in enumerate(text.splitlines(), 1):
        m = _TABLE_LINE.match(line)
        if m:
            table = _parts(m.group(1))
            last = list(re.finditer(_PART, m.group(1)))[-1]     # point at the table's own name
            locs.setdefault(table, Loc(file, n, m.start(1) + last.start() + 1))
            continue
        m = _KEY_LINE.match(line)
        if not m:
            continue
        key = table + _parts(m.group(1))
        locs.setdefault(key, Loc(file, n, m.start(1) + 1))
        brace = line.find("{", m.end())
        if brace >= 0:
            for sub in _INLINE_KEY.finditer(line, brace):
                locs.setdefault(key + _parts(sub.group(1)), Loc(file, n, sub.start(1) + 1))
    return locs


def _nearest(locs: dict[tuple[str, ...], Loc], keys: tuple[str, ...], file: str) -> Loc:
    for k in range(len(keys), 0, -1):
        if keys[:k] in locs:
            return locs[keys[:k]]
    return Loc(file, 1)


# --------------------------------------------------------------------------------- reading

class _Reader:
    """Typed access to the parsed TOML with errors at the key's line."""

    def __init__(self, path: Path, text: str):
        self.path = path
        self.locs = key_locations(text, str(path))

    def loc(self, *keys: str) -> Loc:
        return _nearest(self.locs, keys, str(self.path))

    def error(self, keys: tuple[str, ...], message: str, hint: str | None = None):
        return MeasurementError(message, self.loc(*keys), hint)

    def keys(self, table: Any, keys: tuple[str, ...], allowed: tuple[str, ...]) -> dict:
        where = "in [" + ".".join(keys) + "]" if keys else "at the top level"
        if not isinstance(table, dict):
            name = ".".join(keys)
            raise self.error(keys, f"'{name}' must be a table", f"write [{name}]")
        for k in table:
            if k not in allowed:
                raise self.error(keys + (k,), f"unknown key '{k}' {where}",
                                 "allowed keys: " + ", ".join(allowed))
        return table

    def typed(self, table: dict, keys: tuple[str, ...], key: str, kind: str,
              default: Any = None, required: bool = False) -> Any:
        full = keys + (key,)
        name = ".".join(full)
        if key not in table:
            if required:
                raise self.error(keys, f"missing key '{key}' in [{'.'.join(keys)}]"
                                 if keys else f"missing key '{key}'", _EXAMPLES.get(key))
            return default
        v = table[key]
        ok = {"str": isinstance(v, str),
              "bool": isinstance(v, bool),
              "number": isinstance(v, (int, float)) and not isinstance(v, bool),
              "int": isinstance(v, int) and not isinstance(v, bool)}[kind]
        if not ok:
            words = {"str": "a string", "bool": "true or false", "number": "a number",
                     "int": "an integer"}
            raise self.error(full, f"'{name}' must be {words[kind]}, got {_show(v)}",
                             _EXAMPLES.get(key))
        if kind == "number" and not math.isfinite(v):
            raise self.error(full, f"'{name}' must be finite, got {v}")
        return float(v) if kind == "number" else v


_EXAMPLES = {
    "data": 'data = "case1.csv" (relative to the case file)',
    "column": 'column = "x"',
    "probe": 'probe = "F(Xx)"',
    "role": 'role = "force", "voltage" or "other"',
    "derivative": 'derivative = "savgol", "spline" or "none"',
    "window": "window = 0.02 (seconds)",
    "order": "order = 3",
    "from": "from = 1.5 (seconds)",
    "to": "to = 3.0 (seconds)",
    "estimate": "estimate = true",
    "value": "value = 0.002 (seconds)",
    "name": 'name = "case1"',
}


def _show(v: Any) -> str:
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return "an array"
    return repr(v) if isinstance(v, str) else str(v).lower() if isinstance(v, bool) else str(v)


_VELOCITY_DIMS = ((0, 1, -1, 0, 0), (0, 0, -1, 0, 0))   # m/s, rad/s


def _default_derivative(unit: str | None) -> str:
    """A velocity column is imposed as it is; anything else is a displacement to differentiate."""
    u = read_unit(unit)
    return "none" if u is not None and u.dim in _VELOCITY_DIMS else "savgol"


def load_case(path: str | Path, min_samples: int | None = None) -> Case:
    """Read and check a case file (TOML) and its CSV file; see ``docs/case-format.md``."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise MeasurementError(f"case file '{path}' not found", Loc(str(path), 1)) from None
    except (OSError, UnicodeDecodeError) as e:
        raise MeasurementError(f"cannot read case file '{path}': {e}", Loc(str(path), 1)) from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        msg = str(e)
        m = re.search(r"\(at line (\d+), column (\d+)\)", msg)
        loc = Loc(str(path), int(m.group(1)), int(m.group(2))) if m else Loc(str(path), 1)
        if not m and "end of document" in msg:
            loc = Loc(str(path), max(1, text.count("\n") + (not text.endswith("\n"))))
        cause = re.sub(r"\s*\(at (line \d+, column \d+|end of document)\)", "", msg)
        raise MeasurementError(f"TOML syntax: {cause}", loc,
                               "see docs/case-format.md for the format") from None
    r = _Reader(path, text)
    r.keys(doc, (), _TOP_KEYS)

    name = r.typed(doc, (), "name", "str", default=path.stem)
    data = r.typed(doc, (), "data", "str", required=True)
    csv_path = (path.parent / data) if not Path(data).is_absolute() else Path(data)
    if not csv_path.is_file():
        raise r.error(("data",), f"measurement file '{csv_path}' not found",
                      "the path is relative to the case file")
    meas = load_csv(csv_path) if min_samples is None else load_csv(csv_path, min_samples)
    least = MIN_SAMPLES if min_samples is None else min(MIN_SAMPLES, min_samples)

    params = _params(r, doc.get("params", {}))
    drives = _drives(r, doc.get("drive", {}), meas)
    signals = _signals(r, doc.get("compare", None), meas)
    window = _window(r, doc.get("window", None), meas, least)
    estimate, value = _offset(r, doc.get("offset", None), meas, window, least)
    case = Case(name, path, meas, params, drives, signals, window, estimate, value, r.locs)
    check_channels(case)
    return case


def check_channels(case: Case) -> None:
    """Refuse a compared column that cannot give a finite fitness term, at the case file's
    ``[compare.COLUMN]`` line, naming the CSV file and column: in the compare window a sample
    that is NaN or infinite, an RMS of 0 (a dead channel: every term divides by the measured
    RMS, so it would be inf, or, summed as finite terms only, vanish) or an RMS that is not
    finite.  The RMS is computed scaled (``metrics.rms``), so large values are fine."""
    meas = case.meas
    mask = case.window_mask()
    span = f"the compare window {fmt(case.window[0])} to {fmt(case.window[1])} s"
    for s in case.signals:
        y = meas.columns[s.column][mask]
        where = f"column '{s.column}' of {meas.path} (header at {meas.loc(s.column)})"
        bad = np.flatnonzero(~np.isfinite(y))
        if bad.size:
            t_bad = meas.t[mask][bad[0]]
            raise MeasurementError(
                f"compared {where} has {bad.size} NaN or infinite sample(s) in {span}, the "
                f"first at t = {fmt(t_bad)} s", case.loc("compare", s.column),
                "fill or cut the record: a fitness term needs finite samples")
        value = rms(y)
        if value == 0:
            raise MeasurementError(
                f"compared {where} is 0 at every sample in {span}: a dead channel (RMS 0) has "
                f"no {s.role} term, every term divides by the measured RMS",
                case.loc("compare", s.column),
                f"check the sensor and the column, or remove [compare.{s.column}] from "
                f"{case.path.name}")
        if not math.isfinite(value):
            raise MeasurementError(
                f"compared {where}: its RMS in {span} is not a finite number ({value})",
                case.loc("compare", s.column), "check the column's values and units")


def _params(r: _Reader, table: Any) -> dict[str, float]:
    r.keys(table, ("params",), tuple(table) if isinstance(table, dict) else ())
    out: dict[str, float] = {}
    for k, v in table.items():
        if isinstance(v, str):
            try:
                out[k] = read_value(v.strip(), r.loc("params", k), None, "param").value
            except InputError as e:
                raise r.error(("params", k), f"params.{k}: {e.message}", e.hint) from None
        elif isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            out[k] = float(v)
        else:
            raise r.error(("params", k), f"'params.{k}' must be a number, got {_show(v)}",
                          f'write {k} = 8 or {k} = "8ohm"')
    return out


def _drives(r: _Reader, table: Any, meas: Measurement) -> list[Drive]:
    r.keys(table, ("drive",), tuple(table) if isinstance(table, dict) else ())
    out: list[Drive] = []
    seen: dict[str, str] = {}
    for src, spec in table.items():
        keys = ("drive", src)
        r.keys(spec, keys, _DRIVE_KEYS)
        if src.lower() in seen:
            raise r.error(keys, f"source '{src}' is driven twice (also as "
                          f"[drive.{seen[src.lower()]}])", "element names are case-insensitive")
        seen[src.lower()] = src
        column = r.typed(spec, keys, "column", "str", required=True)
        require_columns(meas, [column], r.loc(*keys, "column"))
        if column == meas.time_name:
            raise r.error(keys + ("column",), f"column '{column}' is the time column",
                          "drive the source with a measured signal")
        method = r.typed(spec, keys, "derivative", "str",
                         default=_default_derivative(meas.units.get(column)))
        if method not in DERIVATIVES:
            raise r.error(keys + ("derivative",), f"unknown derivative method '{method}'",
                          "one of: " + ", ".join(DERIVATIVES))
        window = r.typed(spec, keys, "window", "number", default=0.02)
        order = r.typed(spec, keys, "order", "int", default=3)
        duration = float(meas.t[-1] - meas.t[0])
        if not window > 0:
            raise r.error(keys + ("window",), f"derivative window must be > 0 s, got {fmt(window)}")
        if window > duration:
            raise r.error(keys + ("window",), f"derivative window {fmt(window)} s is longer than "
                          f"the record ({fmt(duration)} s)", "a few ms to tens of ms is usual")
        if not 1 <= order <= 5:
            raise r.error(keys + ("order",), f"derivative order must be 1 to 5, got {order}",
                          "order = 3 is usual")
        if method == "savgol":
            _savgol_fits(r, keys, meas, column, window, order)
        out.append(Drive(src, column, method, window, order, r.loc(*keys)))
    return out


def _savgol_fits(r: _Reader, keys: tuple[str, ...], meas: Measurement, column: str,
                 window: float, order: int) -> None:
    """The Savitzky-Golay window in samples against the record: longer than the samples it
    filters (a non-uniform record is resampled to its median step, which may give fewer
    samples than the file has) is an error; fewer samples than an order-``order`` polynomial
    needs is widened to that (what the filter does), said as a warning."""
    asked, used, size = savgol_plan(meas.t, window, order)
    dt = meas.dt
    at = r.loc(*keys, "window")          # the [drive.X] line when the default is used
    if used > size:
        raise MeasurementError(
            f"derivative window {fmt(window)} s is {used} samples at the median step "
            f"{fmt(dt)} s of {meas.path.name}, more than the {size} samples it filters"
            + ("" if size == meas.t.size else " (the record resampled to a uniform grid)"),
            at, "shorten the window: a few ms to tens of ms is usual")
    least = order + 2 + (order % 2 == 0)
    if used == least and asked + (1 - asked % 2) < least:
        warnings.warn(InputWarning(
            f"derivative window {fmt(window)} s spans {asked} sample{'s' * (asked != 1)} of "
            f"column '{column}' ({meas.path.name} is sampled every {fmt(dt)} s); widened to "
            f"{used} samples ({fmt(used * dt)} s), the fewest an order-{order} Savitzky-Golay "
            f"fit needs (a lower cut-off than asked for)", at), stacklevel=2)


def _signals(r: _Reader, table: Any, meas: Measurement) -> list[Signal]:
    if table is None:
        raise MeasurementError("the case compares nothing: no [compare.COLUMN] table",
                               Loc(str(r.path), 1),
                               '[compare.F] with probe = "F(Xx)" and role = "force"')
    r.keys(table, ("compare",), tuple(table) if isinstance(table, dict) else ())
    out: list[Signal] = []
    for column, spec in table.items():
        keys = ("compare", column)
        r.keys(spec, keys, _COMPARE_KEYS)
        require_columns(meas, [column], r.loc(*keys))
        if column == meas.time_name:
            raise r.error(keys, f"column '{column}' is the time column", "compare a signal")
        probe = r.typed(spec, keys, "probe", "str", required=True)
        if not probe.strip():
            raise r.error(keys + ("probe",), "empty probe", _EXAMPLES["probe"])
        role = r.typed(spec, keys, "role", "str", required=True)
        if role not in ROLES:
            raise r.error(keys + ("role",), f"unknown role '{role}'", "one of: " + ", ".join(ROLES))
        out.append(Signal(column, probe.strip(), role, meas.units.get(column), r.loc(*keys)))
    if not out:
        raise r.error(("compare",), "the case compares nothing: [compare] is empty")
    return out


def _window(r: _Reader, table: Any, meas: Measurement,
            least: int = MIN_SAMPLES) -> tuple[float, float]:
    t0, t1 = float(meas.t[0]), float(meas.t[-1])
    if table is None:
        return t0, t1
    r.keys(table, ("window",), _WINDOW_KEYS)
    frm = r.typed(table, ("window",), "from", "number", default=t0)
    to = r.typed(table, ("window",), "to", "number", default=t1)
    tol = 0.5 * meas.dt   # a window end written to fewer digits than the time stamps
    span = f"the data cover {fmt(t0)} to {fmt(t1)} s"
    for key, v in (("from", frm), ("to", to)):
        if v < t0 - tol or v > t1 + tol:
            raise r.error(("window", key), f"window.{key} = {fmt(v)} s is outside the data",
                          span)
    if not frm < to:
        raise r.error(("window",), f"window from {fmt(frm)} s is not before to {fmt(to)} s", span)
    n = int(np.count_nonzero((meas.t >= frm) & (meas.t <= to)))
    if n < least:
        # the same minimum as a record's: fewer samples cannot hold a period of anything
        # sampled fast enough to be compared (and the regime split needs a few)
        raise r.error(("window",), f"the window holds {n} sample{'s' * (n != 1)}; at least "
                      f"{least} are needed", span)
    return max(frm, t0), min(to, t1)


def _offset(r: _Reader, table: Any, meas: Measurement, window: tuple[float, float],
            least: int = MIN_SAMPLES) -> tuple[bool, float | None]:
    """A given offset must leave ``least`` samples of the window whose model time t - value
    lies inside the record (the model runs over the record only: the rest is not compared)."""
    if table is None:
        return False, None
    r.keys(table, ("offset",), _OFFSET_KEYS)
    estimate = r.typed(table, ("offset",), "estimate", "bool", default=False)
    value = r.typed(table, ("offset",), "value", "number", default=None)
    if estimate and value is not None:
        raise r.error(("offset", "value"), "offset: give either estimate = true or a value, "
                      "not both")
    if value is not None:
        t = meas.t[(meas.t >= window[0]) & (meas.t <= window[1])] - value
        n = int(np.count_nonzero((t >= meas.t[0]) & (t <= meas.t[-1])))
        if n < least:
            raise r.error(("offset", "value"), f"offset {fmt(value)} s leaves {n} sample"
                          f"{'s' * (n != 1)} of the compare window {fmt(window[0])} to "
                          f"{fmt(window[1])} s inside the record {fmt(meas.t[0])} to "
                          f"{fmt(meas.t[-1])} s (at t - offset); at least {least} are needed",
                          "the offset is a small delay between the channels and the model, "
                          "typically milliseconds")
    return estimate, value
