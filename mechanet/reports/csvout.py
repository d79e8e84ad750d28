"""CSV output of a result: one column per signal, units in the header.

Format::

    time [s],v(out) [V],vel(nut) [m/s]
    0,0,0
    1e-06,0.000999500167,...

The first column is ``time [s]`` (``sweep`` for a ``.dc`` result), numbers are ``%.9g``, a
signal without a unit has a bare header.  Names are the result's canonical names.
"""
from __future__ import annotations

import csv
import re
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..outputs import atomic_write, check_output
from ..solvers.result import Result

_HEADER = re.compile(r"^\s*(.*?)\s*(?:\[([^\]]*)\])?\s*$")


def _columns(result: Result, probes: list[str] | None) -> list[str]:
    return result.select(probes)


def _head(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit and unit != "1" else name


def write_csv(result: Result, path: str | Path, probes: list[str] | None = None) -> list[str]:
    """Write ``result`` (all signals, or only ``probes``) to ``path`` (atomically: a
    temporary name renamed when complete); returns the column names written after the
    first."""
    check_output(path, "CSV file")
    cols = _columns(result, probes)
    first = "time [s]" if result.analysis != "dc" else "sweep"
    data = [np.asarray(result.t, dtype=float)] + [np.asarray(result.signals[c], dtype=float)
                                                   for c in cols]
    # under a temporary name until the last row is written: a run killed meanwhile leaves the
    # previous file (or none), never a truncated one under the final name
    with atomic_write(path, newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow([first] + [_head(c, result.units.get(c, "")) for c in cols])
        for row in zip(*data):
            w.writerow(["%.9g" % x for x in row])
    return cols


def read_csv_result(path: str | Path) -> Result:
    """Read a file written by :func:`write_csv` back into a :class:`Result` (no energy report)."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise InputError(f"{path}: empty CSV file")
    names, units = [], []
    for h in rows[0]:
        m = _HEADER.match(h)
        names.append(m.group(1))
        units.append(m.group(2) or "")
    body = np.array([[float(x) for x in r] for r in rows[1:] if r], dtype=float)
    body = body.reshape(-1, len(names))
    analysis = "dc" if names[0].lower() == "sweep" else "tran"
    signals = {n.lower(): body[:, k].copy() for k, n in enumerate(names) if k > 0}
    unit_map = {n.lower(): u for k, (n, u) in enumerate(zip(names, units)) if k > 0}
    t = body[:, 0].copy()
    return Result(analysis, t, signals, unit_map, sweep=t.copy() if analysis == "dc" else None)


def interpolate(result: Result, tstep: float, tstart: float | None = None,
                tstop: float | None = None) -> Result:
    """The result resampled (linear interpolation) on the uniform grid tstart + k*tstep up to
    tstop (default: the run's first and last time), as ngspice's ``linearize`` does."""
    if not tstep > 0:
        raise InputError(f"interpolation step must be > 0 (got {tstep:g})")
    t = np.asarray(result.t, dtype=float)
    t0 = float(t[0]) if tstart is None else float(tstart)
    t1 = float(t[-1]) if tstop is None else float(tstop)
    n = int(np.floor((t1 - t0) / tstep * (1 + 1e-12) + 1e-9)) + 1
    grid = t0 + tstep * np.arange(max(n, 1))
    signals = {k: np.interp(grid, t, np.asarray(v, dtype=float))
               for k, v in result.signals.items()}
    return replace(result, t=grid, signals=signals, units=dict(result.units), events=[],
                   sweep=None)
