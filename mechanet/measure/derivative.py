"""Derivatives (and smoothing) of measured signals, with what the filter does stated.

A bench records displacement; a velocity source needs its derivative, and differentiating
amplifies noise by 2*pi*f.  Three methods:

* ``"savgol"``: Savitzky-Golay, a least-squares polynomial of degree ``order`` over a window of
  ``window`` seconds (rounded to an odd number of samples, at least ``order + 2``), evaluated
  with ``scipy.signal.savgol_filter(deriv=1)``; ends by a polynomial fit of the first/last
  window.  Needs uniform sampling: steps that differ by more than 1 % from the median are
  resampled onto a uniform grid (linear interpolation) and the result is interpolated back
  (``info.resampled``).
* ``"spline"``: a smoothing spline of degree ``order`` (``scipy.interpolate.UnivariateSpline``)
  whose smoothing factor comes from a noise estimate: s = N * sigma^2, sigma from the
  high-frequency content of the signal (:func:`noise_sigma`); ``window`` is not used.
* ``"central"`` (alias ``"none"``: no filter): central differences, ``numpy.gradient``.  In a
  case file ``derivative = "none"`` means *the column is imposed as it is*; the caller then does
  not differentiate at all (:meth:`~mechanet.measure.case.Case.drive_values`).

Every result comes with a :class:`FilterInfo`: method, window in samples and seconds, and the
-3 dB cut-off frequency, computed numerically from the filter's frequency response: for a
derivative, where |H(f)| / (2*pi*f) (the response relative to an ideal differentiator) falls to
1/sqrt(2); for smoothing, where |H(f)| does.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import LSQUnivariateSpline, UnivariateSpline
from scipy.signal import freqz, savgol_coeffs, savgol_filter

from .data import uniform_step

METHODS = ("savgol", "spline", "central", "none")
_HALF_POWER = 1.0 / math.sqrt(2.0)


class FilterInfo(dict):
    """What a filter did: a dict (so a caller may add its own entries) whose keys also read as
    attributes.  ``method``; ``deriv``: 0 smoothing, 1 derivative; ``dt`` [s]: the sample step;
    ``window_samples`` / ``window_s`` [s]: the Savitzky-Golay window actually used (None for
    other methods); ``order``; ``cutoff_hz`` [Hz]: the -3 dB frequency (None when above the
    Nyquist frequency or for no filter); ``resampled``; ``noise_sigma`` [signal unit] and
    ``smoothing``: the spline's noise estimate and smoothing factor; ``knots``: its interior
    knots; ``note``."""

    def __init__(self, method: str, deriv: int, dt: float, window_samples: int | None = None,
                 window_s: float | None = None, order: int | None = None,
                 cutoff_hz: float | None = None, resampled: bool = False,
                 noise_sigma: float | None = None, smoothing: float | None = None,
                 knots: int | None = None, note: str = ""):
        super().__init__(method=method, deriv=deriv, dt=dt, window_samples=window_samples,
                         window_s=window_s, order=order, cutoff_hz=cutoff_hz,
                         resampled=resampled, noise_sigma=noise_sigma, smoothing=smoothing,
                         knots=knots, note=note)

    def __getattr__(self, name: str):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None

    def describe(self) -> str:
        """One line, e.g. ``Savitzky-Golay derivative, order 3, 201 samples (20 ms), -3 dB at
        38.1 Hz``."""
        what = "derivative" if self.deriv else "smoothing"
        if self.method == "savgol":
            head = (f"Savitzky-Golay {what}, order {self.order}, {self.window_samples} samples "
                    f"({self.window_s * 1e3:.4g} ms)")
        elif self.method == "spline":
            head = (f"smoothing spline {what}, degree {self.order}, {self.knots} interior knots, "
                    f"noise estimate {self.noise_sigma:.3g}")
        elif self.deriv:
            head = "central-difference derivative (no smoothing)"
        else:
            head = "no smoothing"
        cut = f", -3 dB at {self.cutoff_hz:.4g} Hz" if self.cutoff_hz else ""
        extra = "; resampled to a uniform grid" if self.resampled else ""
        note = f"; {self.note}" if self.note else ""
        return head + cut + extra + note

    def as_dict(self) -> dict:
        return dict(self)


def noise_sigma(y: np.ndarray) -> float:
    """Standard deviation [unit of y] of white noise on ``y``, from its second differences: for
    a signal sampled much faster than it changes, diff(y, 2) is the noise's, whose standard
    deviation is sqrt(6)*sigma.  Robust (1.4826 * median absolute deviation); when that is 0
    (quantised data that mostly repeat), the plain standard deviation is used."""
    d2 = np.diff(np.asarray(y, dtype=float), 2)
    if d2.size == 0:
        return 0.0
    mad = float(np.median(np.abs(d2 - np.median(d2))))
    s = 1.4826 * mad if mad > 0 else float(np.std(d2))
    return s / math.sqrt(6.0)


def _sg_length(dt: float, window: float, order: int) -> int:
    ratio = window / dt
    n = int(round(ratio)) if math.isfinite(ratio) else 2 ** 62     # (no record is that long)
    n += 1 - n % 2                           # odd: a centred window
    least = order + 2 + (order % 2 == 0)     # the smallest odd number >= order + 2
    return max(n, least)


def savgol_plan(t: np.ndarray, window: float, order: int) -> tuple[int, int, int]:
    """How a Savitzky-Golay filter of ``window`` [s] and ``order`` fits the samples ``t`` [s]:
    (samples the window spans at the median step, round(window/dt); samples used: that made
    odd and at least ``order + 2``; samples of the grid filtered: ``t`` itself, or the
    uniform grid a non-uniform record is resampled to).  The filter needs used <= grid."""
    t = np.asarray(t, dtype=float)
    dt, uniform = uniform_step(t)
    asked = int(round(window / dt)) if math.isfinite(window / dt) else t.size + 1
    grid = t.size if uniform else int(round((t[-1] - t[0]) / dt)) + 1
    return asked, _sg_length(dt, window, order), grid


def _fir_cutoff(coeffs: np.ndarray, dt: float, deriv: int) -> float | None:
    """-3 dB frequency [Hz] of an FIR filter, from its response on a dense grid."""
    n_freq = 1 << max(16, int(math.ceil(math.log2(8 * len(coeffs)))))
    w, h = freqz(coeffs, worN=n_freq)
    w, h = w[1:], np.abs(h[1:])
    gain = h * dt / w if deriv else h
    below = np.flatnonzero(gain < _HALF_POWER)
    if below.size == 0:
        return None
    k = int(below[0])
    if k == 0:
        wc = w[0]
    else:   # linear interpolation between the grid points around the crossing
        g0, g1 = gain[k - 1], gain[k]
        wc = w[k - 1] + (w[k] - w[k - 1]) * (g0 - _HALF_POWER) / (g0 - g1)
    return float(wc / (2 * math.pi * dt))


@dataclass
class _Filter:
    """A filter set up for one signal: ``apply(y)`` filters any signal on the same grid."""

    info: FilterInfo
    t: np.ndarray
    coeffs: np.ndarray | None = None     # FIR (Savitzky-Golay or central) coefficients
    grid: np.ndarray | None = None       # uniform grid when resampled
    knots: np.ndarray | None = None      # spline interior knots (from the measured signal)
    fitted: tuple[np.ndarray, object, float] | None = None  # (y, spline of y/scale, scale)

    def apply(self, y: np.ndarray) -> np.ndarray:
        i = self.info
        if i.method == "savgol":
            g = self.grid if self.grid is not None else self.t
            yy = np.interp(g, self.t, y) if self.grid is not None else y
            out = savgol_filter(yy, i.window_samples, i.order, deriv=i.deriv, delta=i.dt)
            return np.interp(self.t, g, out) if self.grid is not None else out
        if i.method == "spline":
            if self.fitted is not None and self.fitted[0] is y:
                spl, scale = self.fitted[1], self.fitted[2]
            else:
                # another signal (a reference, a noise record) goes through the linear part of
                # the smoother: the least-squares spline on the knots chosen for the measurement
                scale = _pow2_scale(y)
                spl = LSQUnivariateSpline(self.t, np.asarray(y) / scale, self.knots, k=i.order)
            return scale * (spl.derivative()(self.t) if i.deriv else spl(self.t))
        if i.deriv:
            return np.gradient(y, self.t)
        return np.array(y, dtype=float, copy=True)

    def noise_gain(self, sigma: float) -> float:
        """RMS of the output [signal unit (/s)] when the input is white noise of ``sigma``."""
        if self.coeffs is not None:
            return sigma * float(np.sqrt(np.sum(self.coeffs ** 2)))
        if self.info.method == "spline":   # one seeded noise record through the spline
            return _rms(self.apply(np.random.default_rng(0).normal(0.0, sigma, self.t.size)))
        return sigma


def _pow2_scale(y: np.ndarray) -> float:
    """A power of two near max|y| (1 for an all-zero or non-finite y): dividing by it is
    exact, and brings the values near 1."""
    m = float(np.max(np.abs(y))) if np.size(y) else 0.0
    if m == 0.0 or not math.isfinite(m):
        return 1.0
    return math.ldexp(1.0, math.frexp(m)[1])


def _rms(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else 0.0


def _spline_cutoff(t: np.ndarray, knots: np.ndarray, k: int, deriv: int) -> float | None:
    """Effective -3 dB frequency [Hz] of the least-squares spline on ``knots``: the gain on a
    sine/cosine pair (phase-averaged) over the middle 80 % of the record, found by bisection."""
    dur = float(t[-1] - t[0])
    mid = slice(int(0.1 * t.size), int(0.9 * t.size))

    def gain(f: float) -> float:
        num = den = 0.0
        for fn in (np.sin, np.cos):
            x = fn(2 * math.pi * f * (t - t[0]))
            spl = LSQUnivariateSpline(t, x, knots, k=k)
            num += np.sum(spl(t)[mid] ** 2)
            den += np.sum(x[mid] ** 2)
        return math.sqrt(num / den)

    lo, hi = 2.0 / dur, 0.5 / float(np.median(np.diff(t)))
    if gain(hi) >= _HALF_POWER:
        return None
    if gain(lo) < _HALF_POWER:
        return lo
    for _ in range(40):
        mid_f = math.sqrt(lo * hi)
        if gain(mid_f) >= _HALF_POWER:
            lo = mid_f
        else:
            hi = mid_f
        if hi / lo < 1.001:
            break
    return math.sqrt(lo * hi)


def _make_filter(t: np.ndarray, y: np.ndarray, method: str, window: float, order: int,
                 deriv: int) -> _Filter:
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if method not in METHODS:
        raise ValueError(f"unknown method '{method}'; one of: {', '.join(METHODS)}")
    if t.shape != y.shape or t.ndim != 1 or t.size < 3:
        raise ValueError("t and y must be 1-D arrays of the same length (at least 3 samples)")
    dt, uniform = uniform_step(t)
    if method == "savgol":
        _, n, size = savgol_plan(t, window, order)
        if n > size:
            raise ValueError(f"Savitzky-Golay window of {n} samples ({n * dt:.4g} s) is longer "
                             f"than the signal ({size} samples"
                             + ("" if uniform else " on its uniform grid") + ")")
        coeffs = savgol_coeffs(n, order, deriv=deriv, delta=dt, use="conv")
        info = FilterInfo("savgol", deriv, dt, n, n * dt, order, _fir_cutoff(coeffs, dt, deriv),
                          resampled=not uniform)
        grid = None
        if not uniform:
            m = int(round((t[-1] - t[0]) / dt)) + 1
            grid = t[0] + dt * np.arange(m)
        return _Filter(info, t, coeffs=coeffs, grid=grid)
    if method == "spline":
        k = int(min(max(order, 1), 5))
        # fitted to y / 2^e (exact in floating point, so the fit is the same bits scaled):
        # the smoothing factor, a sum of squares, cannot overflow for large values
        scale = _pow2_scale(y)
        ys = y / scale
        sigma = noise_sigma(ys)
        s = t.size * sigma * sigma
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            spl = UnivariateSpline(t, ys, k=k, s=s)
        knots = spl.get_knots()[1:-1]
        note = "; ".join(str(w.message).strip().splitlines()[0] for w in caught)
        info = FilterInfo("spline", deriv, dt, order=k, noise_sigma=sigma * scale,
                          smoothing=s * scale * scale, knots=len(knots),
                          cutoff_hz=_spline_cutoff(t, knots, k, deriv), note=note)
        return _Filter(info, t, knots=knots, fitted=(y, spl, scale))
    if deriv:
        coeffs = np.array([1.0, 0.0, -1.0]) / (2 * dt)
        info = FilterInfo("central", 1, dt, cutoff_hz=_fir_cutoff(coeffs, dt, 1),
                          note="" if uniform else "non-uniform steps (numpy.gradient)")
        return _Filter(info, t, coeffs=coeffs)
    return _Filter(FilterInfo("none", 0, dt), t, coeffs=np.array([1.0]))


def differentiate(t: np.ndarray, y: np.ndarray, method: str = "savgol", window: float = 0.02,
                  order: int = 3) -> tuple[np.ndarray, FilterInfo]:
    """d/dt of ``y`` sampled at ``t`` [s]: (dy [unit of y / s], info).  ``window`` [s] and
    ``order`` as described in the module docstring."""
    f = _make_filter(t, y, method, window, order, deriv=1)
    return f.apply(np.asarray(y, dtype=float)), f.info


def smooth(t: np.ndarray, y: np.ndarray, method: str = "savgol", window: float = 0.02,
           order: int = 3) -> tuple[np.ndarray, FilterInfo]:
    """``y`` through the same filter without differentiating: (smoothed y, info).  With
    ``"central"``/``"none"`` it is returned unchanged."""
    f = _make_filter(t, y, method, window, order, deriv=0)
    return f.apply(np.asarray(y, dtype=float)), f.info


@dataclass
class ErrorBound:
    """How much of a compare error the filtering could explain (relative numbers are fractions).

    ``distortion_rel``: RMS(filtered reference - exact) / RMS(exact), the error the filter
    makes on a noise-free signal of the reference's shape (exact = the reference for smoothing,
    its central-difference derivative for a derivative: the reference is noise-free and finely
    sampled, so that is accurate).  ``noise_sigma``: the noise on the measured signal [its
    unit]; ``noise_out``: the noise left in the filtered signal [its unit (/s)];
    ``noise_rel``: that over the RMS of the filtered measured signal.  ``bound_rel`` =
    sqrt(distortion_rel^2 + noise_rel^2).  ``reference``: what the distortion was measured on."""

    info: FilterInfo
    distortion_rel: float
    noise_sigma: float
    noise_out: float
    noise_rel: float
    bound_rel: float
    reference: str

    def describe(self) -> str:
        return (f"{self.info.describe()}: distortion {100 * self.distortion_rel:.3g} % on "
                f"{self.reference}, residual noise {100 * self.noise_rel:.3g} % "
                f"(bound {100 * self.bound_rel:.3g} %)")


def filter_error_bound(t: np.ndarray, y: np.ndarray, reference: np.ndarray | None = None,
                       method: str = "savgol", window: float = 0.02, order: int = 3,
                       deriv: int = 1, select: np.ndarray | None = None) -> ErrorBound:
    """An estimate of how much of a compare error the chosen filtering of ``y`` could explain.

    Two parts, both relative to the RMS of the signal the filter produces:

    1. *Distortion*: the same filter (same window and order; for the spline the least-squares
       spline on the knots chosen for ``y``, its linear part) applied to ``reference``, a
       noise-free signal on the same grid ``t`` of the shape ``y`` should have (e.g. the
       simulated displacement that the drive column measures), and compared with the exact
       result (the reference itself, or its derivative).  A filter that rounds the reversals of
       a triangle shows up here.  Without a reference, the smoothed ``y`` stands in for one
       (``reference`` then says so).
    2. *Residual noise*: the noise of ``y`` (:func:`noise_sigma`) through the filter's white-noise
       gain (sqrt(sum(c^2)) for an FIR filter; for the spline, a seeded noise record through the
       least-squares spline on the chosen knots).

    ``select``: a boolean mask (e.g. the compare window) over which the RMS values are taken.
    Both parts are errors of the filtered signal itself (e.g. the velocity a drive imposes);
    how they show in a compared force depends on the model (run it on the filtered reference
    to see).  A compare error well above ``bound_rel`` cannot be blamed on the filter; one of
    that order may be.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    f = _make_filter(t, y, method, window, order, deriv)
    sel = np.ones(t.size, dtype=bool) if select is None else np.asarray(select, dtype=bool)
    if reference is None:
        what = "the smoothed measurement (no reference given)"
        ref = _make_filter(t, y, method, window, order, 0).apply(y)
    else:
        what = "the reference"
        ref = np.asarray(reference, dtype=float)
        if ref.shape != t.shape:
            raise ValueError("reference must be sampled on t")
    exact = np.gradient(ref, t) if deriv else ref
    distortion = _rms((f.apply(ref) - exact)[sel]) / max(_rms(exact[sel]), 1e-300)
    sigma = noise_sigma(y)
    out_rms = _rms(f.apply(y)[sel])
    noise_out = f.noise_gain(sigma)
    noise_rel = noise_out / out_rms if out_rms > 0 else math.inf
    return ErrorBound(f.info, float(distortion), sigma, noise_out, noise_rel,
                      float(math.hypot(distortion, noise_rel)), what)
