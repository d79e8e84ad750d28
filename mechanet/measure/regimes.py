"""Operating regimes of a harvester record, and where in them the model error sits.

:func:`regime_masks` splits the samples by what the machine is doing, from the input velocity
and, when given, a clutch and a current signal.  Each family of masks is a partition of the
samples (every sample in exactly one mask of the family):

* ``near_reversal`` / ``away_from_reversal``: near a sign change of the input velocity.  With
  ``reversal_time`` [s]: within that time of a sign change.  Otherwise: in a stretch where
  |v| < ``reversal_frac`` x peak |v| (default 0.2) that contains a sign change (a standstill
  without a reversal does not count).
* ``low_speed`` / ``high_speed``: |v| below / at or above ``speed_split`` x peak |v| (0.5).
* ``accelerating`` / ``decelerating`` / ``steady_speed``: the sign of v*a (a = dv/dt, a
  Savitzky-Golay derivative over ``accel_window`` s unless ``a`` is given); |v*a| below
  ``accel_deadband`` x its peak (0.02) is steady.
* ``clutch_engaged`` / ``clutch_freewheeling``: from ``clutch_force`` (engaged while |F| >
  ``clutch_frac`` x peak, 0.05) or from ``slip``, the speed difference across the clutch
  (engaged while |slip| <= ``slip_frac`` x peak, 0.02).
* ``diode_conducting`` / ``diode_blocking``: from a current ``i``, conducting while |i| >
  ``conduct_frac`` x peak |i| (0.02).
* ``low_current`` / ``high_current``: |i| below / at or above ``current_split`` x peak (0.5).

:func:`error_by_regime` then tells, per regime, its share of the samples (= of the time: the
grid is uniform), its share of the squared residual and the NRMSE inside it.  A share of the
squared residual much larger than the share of time is the evidence a diagnosis quotes:
"72 % of the squared residual in 12 % of the time near velocity reversals".
"""
from __future__ import annotations

import math

from typing import Mapping, NamedTuple

import numpy as np

from .derivative import differentiate

SIGNAL_KEYS = ("v", "a", "clutch_force", "slip", "i")
ALIASES = {"velocity": "v", "acceleration": "a", "current": "i", "clutch": "clutch_force"}

# regime -> words that follow "... % of the time"
LABELS = {
    "near_reversal": "near velocity reversals",
    "away_from_reversal": "away from velocity reversals",
    "low_speed": "at low speed",
    "high_speed": "at high speed",
    "accelerating": "while accelerating",
    "decelerating": "while decelerating",
    "steady_speed": "at steady speed",
    "clutch_engaged": "with the clutch engaged",
    "clutch_freewheeling": "with the clutch freewheeling",
    "diode_conducting": "with the diodes conducting",
    "diode_blocking": "with the diodes blocking",
    "low_current": "at low current",
    "high_current": "at high current",
}

FAMILIES = (("near_reversal", "away_from_reversal"), ("low_speed", "high_speed"),
            ("accelerating", "decelerating", "steady_speed"),
            ("clutch_engaged", "clutch_freewheeling"), ("diode_conducting", "diode_blocking"),
            ("low_current", "high_current"))


def _peak(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if x.size else 0.0


def _sign_changes(v: np.ndarray) -> np.ndarray:
    """sc[k]: v changes sign between samples k and k+1 (zeros take the previous sign, so a
    velocity that touches zero and returns does not reverse)."""
    s = np.sign(v)
    nz = np.flatnonzero(s)
    if nz.size == 0:
        return np.zeros(max(v.size - 1, 0), dtype=bool)
    idx = np.maximum.accumulate(np.where(s != 0, np.arange(s.size), nz[0]))
    filled = s[idx]
    return filled[1:] != filled[:-1]


def _reversal_by_time(t: np.ndarray, v: np.ndarray, sc: np.ndarray, span: float) -> np.ndarray:
    k = np.flatnonzero(sc)
    if k.size == 0:
        return np.zeros(t.size, dtype=bool)
    # crossing times, linearly interpolated between the samples around each sign change
    v0, v1 = v[k], v[k + 1]
    frac = np.where(v1 != v0, v0 / (v0 - v1), 0.5)
    tz = t[k] + np.clip(frac, 0.0, 1.0) * (t[k + 1] - t[k])
    pos = np.searchsorted(tz, t)
    before = np.abs(t - tz[np.clip(pos - 1, 0, tz.size - 1)])
    after = np.abs(tz[np.clip(pos, 0, tz.size - 1)] - t)
    return np.minimum(before, after) <= span


def _reversal_by_speed(v: np.ndarray, sc: np.ndarray, frac: float) -> np.ndarray:
    low = np.abs(v) < frac * _peak(v)
    out = np.zeros(v.size, dtype=bool)
    if not low.any():
        return out
    edges = np.diff(np.concatenate(([0], low.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    csc = np.concatenate(([0], np.cumsum(sc)))    # csc[k]: sign changes before sample k
    for a, b in zip(starts, ends):
        lo, hi = max(a - 1, 0), min(b + 1, v.size - 1)   # the samples either side count too
        if csc[hi] - csc[lo] > 0:
            out[a:b + 1] = True
    return out


def regime_masks(t: np.ndarray, signals: Mapping[str, np.ndarray], *,
                 reversal_frac: float = 0.2, reversal_time: float | None = None,
                 speed_split: float = 0.5, accel_window: float = 0.01,
                 accel_deadband: float = 0.02, clutch_frac: float = 0.05,
                 slip_frac: float = 0.02, conduct_frac: float = 0.02,
                 current_split: float = 0.5) -> dict[str, np.ndarray]:
    """Boolean masks over the samples of ``t`` [s], one per regime (see the module docstring
    for the regimes and the thresholds).  ``signals``: ``v`` (input velocity, required), and
    optionally ``a`` (its acceleration), ``clutch_force`` or ``slip`` (clutch), ``i`` (a
    generator phase or bridge current), all on ``t``; ``velocity``, ``acceleration``,
    ``current`` and ``clutch`` are accepted for ``v``, ``a``, ``i`` and ``clutch_force``."""
    t = np.asarray(t, dtype=float)
    signals = {ALIASES.get(k, k): x for k, x in signals.items()}
    unknown = sorted(set(signals) - set(SIGNAL_KEYS))
    if unknown:
        raise ValueError(f"unknown signal(s) {', '.join(unknown)}; known: {', '.join(SIGNAL_KEYS)}"
                         f" (or {', '.join(ALIASES)})")
    if "v" not in signals:
        raise ValueError("regime_masks needs the input velocity 'v'")
    sig = {k: np.asarray(x, dtype=float) for k, x in signals.items()}
    for k, x in sig.items():
        if x.shape != t.shape:
            raise ValueError(f"signal '{k}' has {x.size} samples, t has {t.size}")
    v = sig["v"]
    sc = _sign_changes(v)
    near = (_reversal_by_time(t, v, sc, reversal_time) if reversal_time is not None
            else _reversal_by_speed(v, sc, reversal_frac))
    masks = {"near_reversal": near, "away_from_reversal": ~near}
    slow = np.abs(v) < speed_split * _peak(v)
    masks.update(low_speed=slow, high_speed=~slow)
    if "a" in sig:
        a = sig["a"]
    else:
        a = differentiate(t, v, "savgol", accel_window, 2)[0]
    p = v * a
    band = accel_deadband * _peak(p)
    acc, dec = p > band, p < -band
    masks.update(accelerating=acc, decelerating=dec, steady_speed=~(acc | dec))
    if "clutch_force" in sig:
        c = sig["clutch_force"]
        eng = np.abs(c) > clutch_frac * _peak(c)
        masks.update(clutch_engaged=eng, clutch_freewheeling=~eng)
    elif "slip" in sig:
        s = sig["slip"]
        eng = np.abs(s) <= slip_frac * _peak(s)
        masks.update(clutch_engaged=eng, clutch_freewheeling=~eng)
    if "i" in sig:
        i = np.abs(sig["i"])
        on = i > conduct_frac * _peak(i)
        low = i < current_split * _peak(i)
        masks.update(diode_conducting=on, diode_blocking=~on, low_current=low,
                     high_current=~low)
    return masks


class RegimeRow(NamedTuple):
    """Error in one regime: ``share_samples`` (fraction of the samples = of the time),
    ``share_sq_residual`` (fraction of sum(residual^2) inside it), ``nrmse`` (RMS of the
    residual over RMS of the measurement, both inside the regime; nan when empty)."""

    regime: str
    share_samples: float
    share_sq_residual: float
    nrmse: float

    @property
    def share_residual(self) -> float:
        """The same as ``share_sq_residual`` (share of the squared residual)."""
        return self.share_sq_residual

    @property
    def concentration(self) -> float:
        """share of the squared residual / share of the time (1 = error spread evenly)."""
        return self.share_sq_residual / self.share_samples if self.share_samples else np.nan

    def sentence(self) -> str:
        """e.g. ``72 % of the squared residual in 12 % of the time near velocity reversals``."""
        return (f"{100 * self.share_sq_residual:.0f} % of the squared residual in "
                f"{100 * self.share_samples:.0f} % of the time "
                f"{LABELS.get(self.regime, 'in ' + self.regime)}")


def error_by_regime(residual: np.ndarray, measured: np.ndarray,
                    masks: Mapping[str, np.ndarray]) -> list[RegimeRow]:
    """One :class:`RegimeRow` per mask, in the masks' order.  ``residual`` = simulated -
    measured and ``measured`` on the same grid as the masks."""
    r = np.asarray(residual, dtype=float)
    m = np.asarray(measured, dtype=float)
    if r.shape != m.shape:
        raise ValueError("residual and measured differ in length")
    # every number below is a ratio: both divided by one scale, large values (1e160 N) do
    # not overflow when squared
    scale = max(float(np.max(np.abs(m))) if m.size else 0.0,
                float(np.max(np.abs(r))) if r.size else 0.0)
    if math.isfinite(scale) and scale > 0:
        r, m = r / scale, m / scale
    r2 = r * r
    total = float(np.sum(r2))
    rows = []
    for name, mask in masks.items():
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != r.shape:
            raise ValueError(f"mask '{name}' has {mask.size} samples, the residual {r.size}")
        n = int(np.count_nonzero(mask))
        if n == 0:
            rows.append(RegimeRow(name, 0.0, 0.0, float("nan")))
            continue
        meas_ms = float(np.mean(m[mask] ** 2))
        res_ms = float(np.mean(r2[mask]))
        nr = float(np.sqrt(res_ms / meas_ms)) if meas_ms > 0 else float("inf")
        rows.append(RegimeRow(name, n / r.size, float(np.sum(r2[mask])) / total if total else 0.0,
                              nr))
    return rows


def format_rows(rows: list[RegimeRow]) -> str:
    """A fixed-width table: regime, % of time, % of squared residual, concentration, NRMSE."""
    lines = [f"{'regime':<22}{'time %':>8}{'resid^2 %':>11}{'ratio':>7}{'NRMSE %':>9}"]
    for r in rows:
        lines.append(f"{r.regime:<22}{100 * r.share_samples:>8.1f}"
                     f"{100 * r.share_sq_residual:>11.1f}{r.concentration:>7.2f}"
                     f"{100 * r.nrmse:>9.2f}")
    return "\n".join(lines)
