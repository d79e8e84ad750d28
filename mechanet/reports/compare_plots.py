"""Figures of a model-versus-measurement comparison (PNG, headless).

* :func:`overlay`: measured and simulated signal over time, the residual below.
* :func:`hysteresis`: force vs displacement and force vs velocity, measured beside simulated.
* :func:`regime_bars`: per regime, its share of the time beside its share of the squared
  residual (:func:`mechanet.measure.regimes.error_by_regime`).
* :func:`fitness_history`: the fitness (eq. 8) per evaluation of a fit, log scale.

A bare matplotlib ``Figure`` on the Agg canvas is used, which leaves pyplot's global state (and
any interactive backend) alone.
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

MEASURED = "#1f77b4"
SIMULATED = "#d62728"
RESIDUAL = "#555555"


def new_figure(size: tuple[float, float], dpi: int):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_png(fig, path: str | Path) -> Path:
    """Write ``fig`` as a PNG at ``path`` atomically (temporary name, then rename), so that a
    run killed while plotting leaves no truncated image under the final name."""
    from ..outputs import atomic_write

    path = Path(path)
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png")
    return path


def _label(quantity: str, unit: str | None) -> str:
    return f"{quantity} [{unit}]" if unit and unit != "1" else quantity


def light_grid(ax) -> None:
    ax.grid(True, color="#dddddd", lw=0.8)
    ax.set_axisbelow(True)


def overlay(path: str | Path, t: np.ndarray, measured: np.ndarray, simulated: np.ndarray,
            name: str, unit: str | None, window: tuple[float, float] | None = None,
            title: str | None = None, dpi: int = 120) -> Path:
    """Measured and simulated ``name`` [``unit``] over time ``t`` [s] (same grid), and the
    residual (simulated - measured) in a lower panel; the compare ``window`` (from, to) [s] is
    shaded.  Returns the PNG path."""
    t, m, s = (np.asarray(x, dtype=float) for x in (t, measured, simulated))
    fig = new_figure((9.0, 5.6), dpi)
    top, bottom = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": (2.2, 1.0)})
    top.plot(t, m, color=MEASURED, lw=1.2, label="measured")
    top.plot(t, s, color=SIMULATED, lw=1.2, ls="--", label="simulated")
    res = s - m
    bottom.plot(t, res, color=RESIDUAL, lw=1.0, label="simulated - measured")
    bottom.axhline(0.0, color="#999999", lw=0.8)
    sel = np.ones(t.size, dtype=bool)
    if window is not None:
        sel = (t >= window[0]) & (t <= window[1])
        for ax in (top, bottom):
            ax.axvspan(window[0], window[1], color="#f2e8c9", alpha=0.6, lw=0,
                       label="compare window" if ax is top else None)
    den = np.sqrt(np.mean(m[sel] ** 2)) if sel.any() else 0.0
    nr = np.sqrt(np.mean(res[sel] ** 2)) / den if den > 0 else float("nan")
    top.set_ylabel(_label(name, unit))
    bottom.set_ylabel(_label("residual", unit))
    bottom.set_xlabel("time [s]")
    top.set_title(title or f"{name}: measured vs simulated (NRMSE {100 * nr:.2f} % in the window)")
    top.legend(loc="upper right", fontsize=8)
    bottom.legend(loc="upper right", fontsize=8)
    for ax in (top, bottom):
        light_grid(ax)
    return save_png(fig, path)


def hysteresis(path: str | Path, x: np.ndarray, v: np.ndarray, f_meas: np.ndarray,
               f_sim: np.ndarray, x_unit: str = "m", v_unit: str = "m/s", f_unit: str = "N",
               force_name: str = "force", title: str | None = None, dpi: int = 120,
               x_sim: np.ndarray | None = None, v_sim: np.ndarray | None = None) -> Path:
    """Force vs displacement (left) and force vs velocity (right), measured and simulated
    (``x``, ``v``: the input displacement and velocity; ``x_sim``/``v_sim`` when the model's
    differ, e.g. after an offset).  Returns the PNG path."""
    x, v, fm, fs = (np.asarray(a, dtype=float) for a in (x, v, f_meas, f_sim))
    xs = x if x_sim is None else np.asarray(x_sim, dtype=float)
    vs = v if v_sim is None else np.asarray(v_sim, dtype=float)
    fig = new_figure((10.0, 4.4), dpi)
    left, right = fig.subplots(1, 2, sharey=True)
    for ax, (a, b), q, u in ((left, (x, xs), "displacement", x_unit),
                             (right, (v, vs), "velocity", v_unit)):
        ax.plot(a, fm, color=MEASURED, lw=1.0, label="measured")
        ax.plot(b, fs, color=SIMULATED, lw=1.0, ls="--", label="simulated")
        ax.set_xlabel(_label(q, u))
        ax.set_title(f"{force_name} vs {q}")
        ax.legend(loc="best", fontsize=8)
        light_grid(ax)
    left.set_ylabel(_label(force_name, f_unit))
    if title:
        fig.suptitle(title)
    return save_png(fig, path)


def regime_bars(path: str | Path, rows: Sequence, title: str | None = None,
                dpi: int = 120) -> Path:
    """Per regime (rows of :func:`~mechanet.measure.regimes.error_by_regime`): share of the
    time beside share of the squared residual [%], with the NRMSE in the regime written above.
    Returns the PNG path."""
    if not rows:
        raise ValueError("regime_bars: no rows")
    names = [r.regime.replace("_", " ") for r in rows]
    k = np.arange(len(rows))
    fig = new_figure((max(6.0, 0.9 * len(rows) + 2.0), 4.6), dpi)
    ax = fig.subplots()
    w = 0.4
    ax.bar(k - w / 2, [100 * r.share_samples for r in rows], w, color="#9ecae1",
           label="share of time")
    bars = ax.bar(k + w / 2, [100 * r.share_sq_residual for r in rows], w, color=SIMULATED,
                  label="share of squared residual")
    for b, r in zip(bars, rows):
        if np.isfinite(r.nrmse):
            ax.annotate(f"{100 * r.nrmse:.1f} %", (b.get_x() + b.get_width() / 2, b.get_height()),
                        ha="center", va="bottom", fontsize=7, xytext=(0, 2),
                        textcoords="offset points")
    ax.set_xticks(k, names, rotation=30, ha="right")
    ax.set_ylabel("share [%]")
    ax.set_ylim(0, 110)
    ax.set_title(title or "where the error is (NRMSE in the regime above the red bars)")
    ax.legend(loc="upper right", fontsize=8)
    light_grid(ax)
    return save_png(fig, path)


def fitness_history(path: str | Path,
                    history: Sequence[float] | Mapping[str, Sequence[float]],
                    title: str | None = None, dpi: int = 120) -> Path:
    """The fitness (eq. 8, a fraction; plotted in %) per evaluation, log y.  ``history``: one
    sequence, or several by name (e.g. ``{"evaluated": [...], "best so far": [...]}``).
    Returns the PNG path."""
    series = dict(history) if isinstance(history, Mapping) else {"fitness": history}
    fig = new_figure((7.5, 4.2), dpi)
    ax = fig.subplots()
    colors = (SIMULATED, MEASURED, "#2ca02c", "#ff7f0e")
    for n, (label, vals) in enumerate(series.items()):
        y = 100 * np.asarray(vals, dtype=float)
        if y.size == 0:
            continue
        keep = np.isfinite(y) & (y > 0)   # a log axis shows neither 0 nor a failed (+inf) one
        ax.plot(np.arange(1, y.size + 1)[keep], y[keep], color=colors[n % len(colors)],
                lw=1.2, marker="." if y.size < 200 else None, label=label)
    ax.set_yscale("log")
    from matplotlib.ticker import FuncFormatter
    plain = FuncFormatter(lambda y, _: f"{y:g}")      # 20, not 2 x 10^1
    ax.yaxis.set_major_formatter(plain)
    ax.yaxis.set_minor_formatter(plain)
    ax.set_xlabel("evaluation")
    ax.set_ylabel("fitness e (eq. 8) [%]")
    ax.set_title(title or "fit history")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(True, which="both", color="#e5e5e5", lw=0.7)
    ax.set_axisbelow(True)
    return save_png(fig, path)
