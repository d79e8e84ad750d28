"""System-independent numeric routines in numba-compatible Python: source waveforms and the
integration loop template.

The same source runs either compiled by numba (``MECHANET_JIT=1``, opt-in) or as plain Python, so the two execution modes cannot drift apart.

Waveform encoding (arrays, one row per source): kind code (0 dc, 1 sin, 2 pulse, 3 pwl/table,
4 exp, 5 tri), 7 arguments, the PWL table as a slice of flat arrays (offset, length), the PWL
repeat time (or -1), the derivative flag and a scale.
"""
from __future__ import annotations

import math
import os

import numpy as np

from ..netlist.circuit import TRI_ROUND

try:  # numba is optional: without it everything runs as Python.
    import numba

    _HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    _HAVE_NUMBA = False

KIND_CODE = {"dc": 0, "sin": 1, "pulse": 2, "pwl": 3, "table": 3, "exp": 4, "tri": 5}


def jit_enabled() -> bool:
    """numba compilation is opt-in (``MECHANET_JIT=1``, ``mechanet run --jit``): it costs
    seconds per new circuit structure on first use (then cached on disk) and pays off on long
    runs and repeated simulations."""
    return _HAVE_NUMBA and os.environ.get("MECHANET_JIT", "0") == "1"


def njit(fn):
    """Decorator used by generated kernel modules: compiles when the JIT is enabled at the
    time the module is executed (kernel modules are loaded once per mode)."""
    if jit_enabled():
        return numba.njit(cache=True)(fn)
    return fn


def routines_for_mode() -> dict:
    """``sources``, ``lu_factor`` and ``lu_solve`` matching the current JIT setting (generated
    modules bind them when they are executed).  As Python, the LU routines call LAPACK through
    scipy; compiled, they are the loops below (no call overhead for small dense systems)."""
    if not jit_enabled():
        return {"sources": sources, "sources_many": sources_many,
                "lu_factor": _lu_factor_lapack, "lu_solve": _lu_solve_lapack}
    global _JIT_NS
    if _JIT_NS is None:
        import types

        ns = dict(globals())
        for name in ("pwl_eval", "tri_eval", "wave", "sources", "sources_many", "lu_factor",
                     "lu_solve"):
            fn = globals()[name]
            ns[name] = numba.njit(cache=True)(types.FunctionType(fn.__code__, ns, name))
        _JIT_NS = ns
    return {k: _JIT_NS[k] for k in ("sources", "sources_many", "lu_factor", "lu_solve")}


def lu_factor(A, piv):
    """In-place LU with partial pivoting (LAPACK getrf convention for piv).  False if a pivot
    is zero or not finite (singular matrix)."""
    n = A.shape[0]
    for k in range(n):
        p = k
        amax = abs(A[k, k])
        for i in range(k + 1, n):
            v = abs(A[i, k])
            if v > amax:
                amax = v
                p = i
        if not (amax > 0.0) or not np.isfinite(amax):
            return False
        piv[k] = p
        if p != k:
            for j in range(n):
                tmp = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = tmp
        inv = 1.0 / A[k, k]
        for i in range(k + 1, n):
            lik = A[i, k] * inv
            A[i, k] = lik
            if lik != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= lik * A[k, j]
    return True


def lu_solve(A, piv, b):
    """Solve with the factors of lu_factor, b overwritten by the solution."""
    n = A.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(n):
        acc = b[i]
        for j in range(i):
            acc -= A[i, j] * b[j]
        b[i] = acc
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= A[i, j] * b[j]
        b[i] = acc / A[i, i]


def _lu_factor_lapack(A, piv):
    from scipy.linalg import lapack

    lu, p, info = lapack.dgetrf(A)
    if info != 0 or not np.all(np.isfinite(lu)):
        return False
    A[:, :] = lu
    piv[:] = p
    return True


def _lu_solve_lapack(A, piv, b):
    from scipy.linalg import lapack

    x, info = lapack.dgetrs(A, piv, b)
    b[:] = x


_JIT_NS = None


def pwl_eval(tt, yy, off, n, t, order):
    if order >= 2 or n == 0:
        return 0.0
    if t <= tt[off]:
        return yy[off] if order == 0 else 0.0
    if t >= tt[off + n - 1]:
        return yy[off + n - 1] if order == 0 else 0.0
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if tt[off + mid] <= t:
            lo = mid
        else:
            hi = mid
    dt = tt[off + hi] - tt[off + lo]
    slope = (yy[off + hi] - yy[off + lo]) / dt if dt > 0 else 0.0
    if order == 1:
        return slope
    return yy[off + lo] + slope * (t - tt[off + lo])


def wave(k, a, tt, yy, off, n, rep, der, scale, t, order):
    """d^order/dt^order of waveform (k, a) at time t."""
    if der:
        order += 1
    if k == 0:
        return a[0] * scale if order == 0 else 0.0
    if k == 1:
        vo, va, freq, td, theta = a[0], a[1], a[2], a[3], a[4]
        phase = a[5] * math.pi / 180.0
        if t < td:
            return (vo + va * math.sin(phase)) if order == 0 else 0.0
        tau = t - td
        w = 2 * math.pi * freq
        damp = math.exp(-tau * theta)
        sn, cs = math.sin(w * tau + phase), math.cos(w * tau + phase)
        if order == 0:
            return vo + va * damp * sn
        if order == 1:
            return va * damp * (w * cs - theta * sn)
        return va * damp * ((theta * theta - w * w) * sn - 2 * theta * w * cs)
    if k == 2:
        v1, v2, td, tr, tf, pw, per = a[0], a[1], a[2], a[3], a[4], a[5], a[6]
        if t < td:
            return v1 if order == 0 else 0.0
        tau = t - td
        if per > 0 and per < 1e300:
            tau = tau % per
        if order >= 2:
            return 0.0
        if tau < tr:
            return v1 + (v2 - v1) * tau / tr if order == 0 else (v2 - v1) / tr
        if tau < tr + pw:
            return v2 if order == 0 else 0.0
        if tau < tr + pw + tf:
            return v2 + (v1 - v2) * (tau - tr - pw) / tf if order == 0 else (v1 - v2) / tf
        return v1 if order == 0 else 0.0
    if k == 3:
        if rep >= 0 and n > 0:
            t_last = tt[off + n - 1]
            period = t_last - rep
            if t > t_last and period > 0:
                t = rep + (t - t_last) % period
        return pwl_eval(tt, yy, off, n, t, order) * scale
    if k == 4:
        v1, v2, td1, tau1, td2, tau2 = a[0], a[1], a[2], a[3], a[4], a[5]
        out = v1 if order == 0 else 0.0
        if t >= td1:
            e = math.exp(-(t - td1) / tau1)
            out += (v2 - v1) * (1 - e) if order == 0 else (v2 - v1) * (-1.0) ** (order + 1) * e / tau1 ** order
        if t >= td2:
            e = math.exp(-(t - td2) / tau2)
            out += (v1 - v2) * (1 - e) if order == 0 else (v1 - v2) * (-1.0) ** (order + 1) * e / tau2 ** order
        return out
    if k == 5:
        return tri_eval(a[0], a[1], a[2], a[3], a[4], a[5], t, order)
    return 0.0


def tri_eval(xo, xa, freq, td, rnd, phase, t, order):
    """d^order/dt^order of TRI(xo xa freq td round phase) at t (any order >= 0).

    Velocity: a square wave +/-V whose reversals are half-cosine transitions of duration
    tau = rnd*T (T = 1/freq) centred on the displacement extremes.  Between two transition
    midpoints (half a period) the displacement changes by 2*V*tau/pi (two half transitions)
    + V*(T/2 - tau) (the plateau) = 2*xa, hence V = 2*xa / (T/2 - tau + 2*tau/pi) and the
    extremes are exactly xo +/- xa.  Phase 0 puts t = td in the middle of a +V plateau at
    x = xo; before td the waveform holds its value at td.

    In the half period around a maximum, with d = time from the maximum and k = pi/tau:
      |d| <= tau/2: x = xo + xa + (V/k)*(cos(k*d) - 1), d^n x = (V/k)*k^n*cos(k*d + n*pi/2)
      |d| >  tau/2: x = xo + xa - V/k - V*(|d| - tau/2), v = -V*sign(d), higher ones 0,
    and around a minimum the mirror image (x - xo and every derivative change sign).
    """
    if t < td:
        if order > 0:
            return 0.0
        t = td
    period = 1.0 / freq
    tau = rnd * period
    half = 0.5 * tau
    vel = 2.0 * xa / (0.5 * period - tau + 2.0 * tau / math.pi)
    kk = math.pi / tau
    p = freq * (t - td) + phase / 360.0
    p -= math.floor(p)
    w = p * period
    if w < 0.5 * period:
        d = w - 0.25 * period       # around the maximum at T/4
        sg = 1.0
    else:
        d = w - 0.75 * period       # around the minimum at 3T/4
        sg = -1.0
    if abs(d) <= half:
        c = math.cos(kk * d)
        if order == 0:
            return xo + sg * (xa + vel / kk * (c - 1.0))
        m = order % 4
        if m == 0:
            f = c
        elif m == 1:
            f = -math.sin(kk * d)
        elif m == 2:
            f = -c
        else:
            f = math.sin(kk * d)
        return sg * vel * kk ** (order - 1) * f
    sd = 1.0 if d > 0.0 else -1.0
    if order == 0:
        return xo + sg * (xa - vel / kk - vel * (abs(d) - half))
    if order == 1:
        return -sg * sd * vel
    return 0.0


def sources(t, wk, wa, wt, wy, woff, wlen, wrep, wder, wscale, u):
    ns = wk.shape[0]
    for j in range(ns):
        for order in range(3):
            u[order * ns + j] = wave(wk[j], wa[j], wt, wy, woff[j], wlen[j], wrep[j], wder[j],
                                     wscale[j], t, order)


def sources_many(T, wk, wa, wt, wy, woff, wlen, wrep, wder, wscale, U):
    """Source values at every time point: U[j, :] = sources(T[j]) (post-processing)."""
    for j in range(T.shape[0]):
        sources(T[j], wk, wa, wt, wy, woff, wlen, wrep, wder, wscale, U[j])


def encode_waveforms(wfs) -> tuple:
    """Pack Waveform objects into the arrays the kernels take."""
    ns = len(wfs)
    wk = np.zeros(ns, dtype=np.int64)
    wa = np.zeros((ns, 7))
    woff = np.zeros(ns, dtype=np.int64)
    wlen = np.zeros(ns, dtype=np.int64)
    wrep = -np.ones(ns)
    wder = np.zeros(ns, dtype=np.bool_)
    wscale = np.ones(ns)
    tt, yy = [], []
    pos = 0
    for j, wf in enumerate(wfs):
        wk[j] = KIND_CODE[wf.kind]
        args = list(wf.args)
        if wf.kind == "pulse":
            defaults = [0.0, 0.0, 0.0, 0.0, 0.0, 1e308, 1e308]
            args = args + defaults[len(args):]
        elif wf.kind == "sin":
            args = args + [0.0] * (6 - len(args))
        elif wf.kind == "exp":
            a = args + [None] * (6 - len(args))
            td1 = a[2] or 0.0
            tau1 = a[3] or 1.0
            td2 = a[4] if a[4] is not None else td1 + tau1
            tau2 = a[5] or tau1
            args = [a[0], a[1], td1, tau1, td2, tau2]
        elif wf.kind == "tri":
            if len(args) < 3:
                raise ValueError("a TRI waveform needs at least xo, xa and freq")
            args = args + [0.0, TRI_ROUND, 0.0][len(args) - 3:]
        for i, v in enumerate(args[:7]):
            wa[j, i] = float(v)
        if wf.kind in ("pwl", "table") and wf.t is not None:
            woff[j] = pos
            wlen[j] = len(wf.t)
            tt.extend(float(v) for v in wf.t)
            yy.extend(float(v) for v in wf.y)
            pos += len(wf.t)
            if wf.kind == "pwl" and wf.repeat is not None:
                wrep[j] = float(wf.repeat)
        if wf.kind == "pulse":
            # rise/fall of 0 would divide by zero: SPICE uses tstep; keep a tiny ramp instead
            wa[j, 3] = max(wa[j, 3], 1e-15)
            wa[j, 4] = max(wa[j, 4], 1e-15)
        wder[j] = bool(wf.derivative)
        wscale[j] = float(wf.scale) if wf.kind in ("dc", "pwl", "table") else 1.0
    return (wk, wa, np.array(tt or [0.0]), np.array(yy or [0.0]), woff, wlen, wrep, wder,
            wscale)
