"""Waveform plots: one subplot per unit (signals sharing a unit share an axis), at 120 dpi, in
the format the file's extension names (PNG, PDF, SVG, EPS...: :func:`plot_formats`)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analogies import DOMAINS
from ..errors import InputError
from ..outputs import atomic_write, check_plot_path, plot_formats  # noqa: F401
from ..solvers.result import Result

# A readable name for the y axis of each unit.
_QUANTITY = {"s": "time", "J": "energy", "W": "power", "rad": "angle", "m": "position",
             "1": "value", "": "value"}
for _d in DOMAINS.values():
    _QUANTITY[_d.across_unit] = _d.across_long
    _QUANTITY[_d.through_unit] = _d.through_long
    if _d.integral_unit:
        _QUANTITY[_d.integral_unit] = "displacement" if _d.integral_unit == "m" else "angle"

_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2",
           "#17becf", "#7f7f7f", "#bcbd22")


def _groups(result: Result, probes: list[str] | None) -> dict[str, list[str]]:
    names = result.select(probes)
    groups: dict[str, list[str]] = {}
    for n in names:
        groups.setdefault(result.units.get(n, ""), []).append(n)
    return groups


def plot(result: Result, path: str | Path, probes: list[str] | None = None,
         title: str | None = None, dpi: int = 120) -> Path:
    """Plot ``probes`` (default: every signal) of ``result`` to ``path``, in the format of its
    extension (see :func:`plot_formats`; InputError for another).  The file is written under
    a temporary name and renamed when complete."""
    path = check_plot_path(path, "plot")
    # A bare Figure renders with the Agg canvas and leaves pyplot's global state alone.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import ScalarFormatter

    groups = _groups(result, probes)
    if not groups:
        raise InputError("nothing to plot: the result has no signals")
    n = len(groups)
    fig = Figure(figsize=(9.0, 1.0 + (2.6 if n <= 3 else 2.1) * n), dpi=dpi,
                 layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)
    t = np.asarray(result.t, dtype=float)
    xlabel = "time [s]" if result.analysis != "dc" else "sweep"
    k = 0
    for ax, (unit, names) in zip(axes[:, 0], groups.items()):
        for name in names:
            ax.plot(t, result.signals[name], lw=1.6, color=_COLORS[k % len(_COLORS)],
                    label=name)
            k += 1
        q = _QUANTITY.get(unit, "value")
        ax.set_ylabel(f"{q} [{unit}]" if unit and unit != "1" else q)
        ax.grid(True, color="#dddddd", lw=0.8)
        ax.set_axisbelow(True)
        for side in ("top", "right"):
            ax.spines[side].set_visible(False)
        fmt = ScalarFormatter(useMathText=True)
        fmt.set_powerlimits((-3, 4))
        ax.yaxis.set_major_formatter(fmt)
        ax.legend(loc="best", fontsize=9, frameon=False, ncol=min(4, max(1, len(names) // 6 + 1)))
    bottom = axes[-1, 0]
    bottom.set_xlabel(xlabel)
    xfmt = ScalarFormatter(useMathText=True)
    xfmt.set_powerlimits((-3, 4))
    bottom.xaxis.set_major_formatter(xfmt)
    if len(t) > 1:
        bottom.set_xlim(t[0], t[-1])
    fig.suptitle(title or f"mechanet {result.analysis}: " + ", ".join(
        n for ns in groups.values() for n in ns)[:90], fontsize=12)
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format=path.suffix[1:].lower(), dpi=dpi)
    return path
