"""Model-versus-measurement numbers, all on the measurement's own time grid in the compare window.

The measurement is uniformly sampled (checked when loaded), so a plain sample mean is a time
mean; the simulated signal is brought onto that grid by linear interpolation
(:func:`on_grid`).  Relative numbers are fractions (0.0555 = 5.55 %).

* :func:`nrmse`: RMS(simulated - measured) / RMS(measured).  Normalised by the RMS of the
  measurement, not by its range or mean.
* :func:`rms_ratio`: RMS(simulated) / RMS(measured).
* :func:`peak_error`: max |simulated - measured| / max |measured|.
* eq. (8) of the paper, per case: a force (waveform) term |RMS(F_sim - F_exp) / RMS(F_exp)|
  and a voltage (RMS) term |(RMS(V_sim) - RMS(V_exp)) / RMS(V_exp)|, combined as
  e = (1/N) sum over cases of [b1 * force term + b2 * voltage term] (:func:`fitness`).
* :func:`estimate_offset`: a constant time offset by cross-correlation.

RMS values and norms are computed scaled by the largest magnitude (:func:`rms`,
:func:`scaled_norm`), so measured values near 1e160 give their true RMS, not an overflow to
inf that would turn a term into 0 or NaN; a residual that does overflow gives inf, which the
callers treat as a failed candidate, never as a term to drop.
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np
from scipy.signal import correlate

from .data import MeasurementError, uniform_step

TERM_ROLES = ("force", "voltage")


def _arr(x) -> np.ndarray:
    return np.asarray(x, dtype=float)


def _scaled(x: np.ndarray) -> tuple[float, np.ndarray | None]:
    """(largest magnitude, x divided by it); (m, None) when m is 0 or not finite."""
    m = float(np.max(np.abs(x))) if x.size else 0.0
    if m == 0.0 or not math.isfinite(m):
        return m, None
    return m, x / m


def rms(x: np.ndarray) -> float:
    """Root mean square of the samples [unit of x], computed as max|x| * rms(x / max|x|) so
    that samples beyond 1e154 do not overflow when squared.  nan for no samples or a NaN
    sample, inf for an infinite one."""
    x = _arr(x).ravel()
    if not x.size:
        return math.nan
    m, y = _scaled(x)
    if y is None:
        return m            # 0, inf or nan
    return m * math.sqrt(float(np.mean(y * y)))


def scaled_norm(x: np.ndarray) -> float:
    """Euclidean norm [unit of x], computed scaled like :func:`rms` (0 for no samples)."""
    x = _arr(x).ravel()
    m, y = _scaled(x)
    if y is None:
        return m
    return m * math.sqrt(float(np.sum(y * y)))


def _diff(sim: np.ndarray, meas: np.ndarray) -> np.ndarray:
    """sim - meas; an overflow gives inf (a failed comparison the ratio reports as inf)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return sim - meas


def _pair(sim, meas) -> tuple[np.ndarray, np.ndarray]:
    sim, meas = _arr(sim), _arr(meas)
    if sim.shape != meas.shape:
        raise ValueError(f"simulated and measured signals differ in length ({sim.size} vs "
                         f"{meas.size}): bring them onto one grid first (on_grid)")
    return sim, meas


def _ratio(num: float, den: float) -> float:
    """num / den for den > 0 (inf / inf is inf: a non-finite numerator is a failure);
    0 / 0 = 0, x / 0 = inf."""
    if not math.isfinite(num) or not math.isfinite(den):
        return math.inf if not (math.isnan(num) or math.isnan(den)) else math.nan
    return num / den if den > 0 else (0.0 if num == 0 else math.inf)


def on_grid(t_grid: np.ndarray, t_sim: np.ndarray, y_sim: np.ndarray,
            offset: float = 0.0) -> np.ndarray:
    """The simulated signal at the measured times, linearly interpolated: y_sim(t - offset)
    (``offset`` [s] > 0: the measurement lags the model).  A repeated time in ``t_sim`` (an
    event) is fine; times outside the run raise ValueError rather than extrapolate."""
    tq = _arr(t_grid) - offset
    ts = _arr(t_sim)
    span = 1e-9 * max(1.0, abs(float(ts[-1])))
    if tq[0] < ts[0] - span or tq[-1] > ts[-1] + span:
        raise ValueError(f"the compare grid {tq[0]:.6g}..{tq[-1]:.6g} s (after the offset) is "
                         f"outside the simulation {ts[0]:.6g}..{ts[-1]:.6g} s")
    return np.interp(tq, ts, _arr(y_sim))


def nrmse(sim: np.ndarray, meas: np.ndarray) -> float:
    """RMS(sim - meas) / RMS(meas): the RMS of the residual over the RMS of the measurement."""
    sim, meas = _pair(sim, meas)
    return _ratio(rms(_diff(sim, meas)), rms(meas))


def rms_ratio(sim: np.ndarray, meas: np.ndarray) -> float:
    """RMS(sim) / RMS(meas)."""
    sim, meas = _pair(sim, meas)
    return _ratio(rms(sim), rms(meas))


def peak_error(sim: np.ndarray, meas: np.ndarray) -> float:
    """max |sim - meas| / max |meas|."""
    sim, meas = _pair(sim, meas)
    return _ratio(float(np.max(np.abs(_diff(sim, meas)))), float(np.max(np.abs(meas))))


def force_term(sim: np.ndarray, meas: np.ndarray) -> float:
    """Eq. (8)'s waveform term |RMS(sim - meas) / RMS(meas)| (= :func:`nrmse`)."""
    return abs(nrmse(sim, meas))


def voltage_term(sim: np.ndarray, meas: np.ndarray) -> float:
    """Eq. (8)'s RMS term |(RMS(sim) - RMS(meas)) / RMS(meas)|: the waveform's shape and phase
    do not count, only its RMS value."""
    sim, meas = _pair(sim, meas)
    return abs(_ratio(rms(sim) - rms(meas), rms(meas)))


def role_term(role: str, sim: np.ndarray, meas: np.ndarray) -> float | None:
    """The eq. (8) term of a compared signal by its role; None for ``"other"``."""
    if role == "force":
        return force_term(sim, meas)
    if role == "voltage":
        return voltage_term(sim, meas)
    return None


def fitness_terms(f_sim: np.ndarray, f_exp: np.ndarray, v_sim: np.ndarray | None = None,
                  v_exp: np.ndarray | None = None) -> dict[str, float]:
    """Eq. (8)'s two terms of one case: ``{"force": |RMS(F_sim - F_exp)/RMS(F_exp)|,
    "voltage": |(RMS(V_sim) - RMS(V_exp))/RMS(V_exp)|}`` (voltage only when given)."""
    out = {"force": force_term(f_sim, f_exp)}
    if v_sim is not None and v_exp is not None:
        out["voltage"] = voltage_term(v_sim, v_exp)
    return out


def _role_value(terms: Mapping[str, float | Sequence[float]], role: str) -> float | None:
    v = terms.get(role)
    if v is None:
        return None
    if isinstance(v, (int, float)):
        return float(v)
    vals = [float(x) for x in v]
    return sum(vals) / len(vals) if vals else None


def case_fitness(terms_by_role: Mapping[str, float | Sequence[float]], b1: float = 0.5,
                 b2: float = 0.5) -> float:
    """b1 * force term + b2 * voltage term of one case.  A role with several signals (three
    phase voltages) contributes the mean of their terms.  A role with a non-zero weight but no
    signal is an error: the number would not be comparable with the paper's."""
    total = 0.0
    for role, b in zip(TERM_ROLES, (b1, b2)):
        v = _role_value(terms_by_role, role)
        if v is None:
            if b != 0:
                raise MeasurementError(f"the case has no '{role}' signal but its weight is {b:g}",
                                       hint=f"add a [compare.COLUMN] with role = \"{role}\", or "
                                            f"set its weight to 0")
            continue
        total += b * v
    return total


def fitness(cases: Sequence[Mapping[str, float | Sequence[float]]], b1: float = 0.5,
            b2: float = 0.5) -> float:
    """Eq. (8): e = (1/N) sum over the N cases of [b1 * force term + b2 * voltage term].  With
    b1 = b2 = 0.5 and the paper's case 1 terms (10.87 %, 0.23 %) it is 5.55 %."""
    if not cases:
        raise ValueError("fitness of no cases")
    return sum(case_fitness(c, b1, b2) for c in cases) / len(cases)


class OffsetEstimate(float):
    """A constant time offset [s]: the float itself (> 0: the measurement lags the model, which
    is evaluated at t - offset), also as ``value``.  ``samples``: the same in samples;
    ``correlation``: the normalised correlation at the peak (1 = identical shapes);
    ``at_limit``: the peak lies at ``max_shift``, so the true offset may be larger."""

    samples: float
    correlation: float
    at_limit: bool

    def __new__(cls, value: float, samples: float, correlation: float, at_limit: bool):
        obj = super().__new__(cls, value)
        obj.samples, obj.correlation, obj.at_limit = samples, correlation, at_limit
        return obj

    @property
    def value(self) -> float:
        return float(self)

    def __repr__(self) -> str:
        return (f"OffsetEstimate(value={float(self)!r}, samples={self.samples!r}, "
                f"correlation={self.correlation!r}, at_limit={self.at_limit!r})")


def estimate_offset(t: np.ndarray, y_meas: np.ndarray, y_sim: np.ndarray,
                    max_shift: float) -> OffsetEstimate:
    """Estimate a constant time offset between a measured signal and the model's, both sampled
    on the uniform grid ``t`` [s], searched within +-``max_shift`` [s].

    The measurement without ``max_shift`` at each end (so that every lag uses the same measured
    samples) is correlated with the model segment at each lag, both with their means removed and
    normalised (a Pearson correlation per lag); the best lag is refined to a fraction of a
    sample by a parabola through the peak and its two neighbours."""
    t = _arr(t)
    s, m = _pair(y_sim, y_meas)
    dt, uniform = uniform_step(t)
    if not uniform:
        raise ValueError("estimate_offset needs uniform sampling")
    k = int(math.ceil(max_shift / dt - 1e-9))
    if k < 1 or 2 * k >= t.size - 2:
        raise ValueError(f"max_shift {max_shift:g} s must be at least one sample and less than "
                         "half the record")
    # means removed and each signal divided by its largest magnitude (a Pearson correlation
    # is scale-free): the cumulative sums of squares below stay well scaled and cannot
    # overflow for large measured values
    s = s - s.mean()
    s = s / (float(np.max(np.abs(s))) or 1.0)
    core = m[k:t.size - k]
    core = core - core.mean()
    core = core / (float(np.max(np.abs(core))) or 1.0)
    n = core.size
    # c[j] = sum_i core[i] * s[i + j]: the measurement lags the model by k - j samples.  Each
    # lag is a Pearson correlation: the model segment's own mean and energy are removed, so a
    # record that is not a whole number of periods does not bias the peak.
    c = correlate(s, core, mode="valid")
    c1 = np.concatenate(([0.0], np.cumsum(s)))
    c2 = np.concatenate(([0.0], np.cumsum(s * s)))
    seg_sum = c1[n:] - c1[:c1.size - n]
    seg_var = (c2[n:] - c2[:c2.size - n]) - seg_sum ** 2 / n
    norms = np.sqrt(np.maximum(seg_var, 0.0) * np.sum(core * core))
    c = c / np.where(norms > 0, norms, 1.0)
    j = int(np.argmax(c))
    frac = 0.0
    if 0 < j < c.size - 1:
        den = c[j - 1] - 2 * c[j] + c[j + 1]
        if den < 0:
            frac = 0.5 * (c[j - 1] - c[j + 1]) / den
    lag = k - (j + frac)
    return OffsetEstimate(float(lag * dt), float(lag), float(c[j]), j in (0, c.size - 1))
