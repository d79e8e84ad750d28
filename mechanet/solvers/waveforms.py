"""Numeric evaluation of source waveforms and their time derivatives, with breakpoints.

``value(wf, t, order)`` gives d^order/dt^order of the waveform at t (order 0, 1, 2).  A waveform
flagged ``derivative`` (a position column driving a velocity source) is the derivative of what
it describes, so its order is shifted by one.  Piecewise-linear kinds have breakpoints where the
integrator must land exactly (as SPICE does), so slopes never straddle a corner.
"""
from __future__ import annotations

from math import exp, pi, sin, cos

import numpy as np

from ..netlist.circuit import Waveform


def _pwl(ts: np.ndarray, ys: np.ndarray, t: float, order: int) -> float:
    if order >= 2:
        return 0.0
    n = len(ts)
    if t <= ts[0]:
        return float(ys[0]) if order == 0 else 0.0
    if t >= ts[-1]:
        return float(ys[-1]) if order == 0 else 0.0
    k = int(np.searchsorted(ts, t, side="right")) - 1
    k = min(max(k, 0), n - 2)
    dt = ts[k + 1] - ts[k]
    slope = (ys[k + 1] - ys[k]) / dt if dt > 0 else 0.0
    if order == 1:
        return float(slope)
    return float(ys[k] + slope * (t - ts[k]))


def _pwl_time(wf: Waveform, t: float) -> float:
    """Map t into the base period of a PWL with ngspice's r= repeat."""
    if wf.repeat is None or wf.t is None:
        return t
    t_last = float(wf.t[-1])
    if t <= t_last:
        return t
    r = wf.repeat
    period = t_last - r
    if period <= 0:
        return t
    return r + (t - t_last) % period


def value(wf: Waveform, t: float, order: int = 0) -> float:
    """d^order/dt^order of the waveform at time t (SI units of the source)."""
    if wf.derivative:
        order += 1
    k = wf.kind
    a = wf.args
    if k == "dc":
        return (a[0] if a else 0.0) * wf.scale if order == 0 else 0.0
    if k == "sin":
        vo, va, freq = a[0], a[1], a[2]
        td = a[3] if len(a) > 3 else 0.0
        theta = a[4] if len(a) > 4 else 0.0
        phase = (a[5] if len(a) > 5 else 0.0) * pi / 180.0
        if t < td:
            return (vo + va * sin(phase)) if order == 0 else 0.0
        tau = t - td
        w = 2 * pi * freq
        damp = exp(-tau * theta)
        s, c = sin(w * tau + phase), cos(w * tau + phase)
        if order == 0:
            return vo + va * damp * s
        if order == 1:
            return va * damp * (w * c - theta * s)
        return va * damp * ((theta * theta - w * w) * s - 2 * theta * w * c)
    if k == "pulse":
        v1, v2 = a[0], a[1]
        td = a[2] if len(a) > 2 else 0.0
        tr = a[3] if len(a) > 3 else 0.0
        tf = a[4] if len(a) > 4 else 0.0
        pw = a[5] if len(a) > 5 else float("inf")
        per = a[6] if len(a) > 6 else float("inf")
        ts, ys = _pulse_table(v1, v2, tr, tf, pw)
        if t < td:
            return v1 if order == 0 else 0.0
        tau = t - td
        if np.isfinite(per) and per > 0:
            tau = tau % per
        return _pwl(ts, ys, tau, order)
    if k in ("pwl", "table"):
        tt = _pwl_time(wf, t) if k == "pwl" else t
        return _pwl(wf.t, wf.y, tt, order) * wf.scale
    if k == "exp":
        v1, v2 = a[0], a[1]
        td1 = a[2] if len(a) > 2 else 0.0
        tau1 = a[3] if len(a) > 3 else 1.0
        td2 = a[4] if len(a) > 4 else td1 + tau1
        tau2 = a[5] if len(a) > 5 else tau1
        out = v1 if order == 0 else 0.0
        for t0, tau, amp in ((td1, tau1, v2 - v1), (td2, tau2, v1 - v2)):
            if t >= t0:
                e = exp(-(t - t0) / tau)
                out += amp * (1 - e) if order == 0 else amp * (-1) ** (order + 1) * e / tau**order
        return out
    raise ValueError(f"unknown waveform kind {k}")


def _pulse_table(v1, v2, tr, tf, pw):
    tr = max(tr, 0.0)
    tf = max(tf, 0.0)
    ts = np.array([0.0, tr, tr + pw, tr + pw + tf]) if np.isfinite(pw) else np.array([0.0, tr])
    ys = np.array([v1, v2, v2, v1]) if np.isfinite(pw) else np.array([v1, v2])
    if tr == 0.0:
        ts[1:] += 0.0
    return ts, ys


def dc_value(wf: Waveform) -> float:
    """The value used by .op: the DC value if given, else the waveform at t = 0."""
    if wf.dc is not None:
        return wf.dc
    return value(wf, 0.0, 0)


def breakpoints(wf: Waveform, tstop: float) -> list[float]:
    """Times in (0, tstop] where the waveform or its derivative is discontinuous."""
    k, a = wf.kind, wf.args
    out: list[float] = []
    if k == "pulse":
        v1, v2 = a[0], a[1]
        td = a[2] if len(a) > 2 else 0.0
        tr = a[3] if len(a) > 3 else 0.0
        tf = a[4] if len(a) > 4 else 0.0
        pw = a[5] if len(a) > 5 else float("inf")
        per = a[6] if len(a) > 6 else float("inf")
        corners = [0.0, tr] + ([tr + pw, tr + pw + tf] if np.isfinite(pw) else [])
        start = td
        while start <= tstop:
            out.extend(start + c for c in corners)
            if not (np.isfinite(per) and per > 0):
                break
            start += per
    elif k == "sin":
        td = a[3] if len(a) > 3 else 0.0
        if td > 0:
            out.append(td)
    elif k == "exp":
        td1 = a[2] if len(a) > 2 else 0.0
        tau1 = a[3] if len(a) > 3 else 1.0
        td2 = a[4] if len(a) > 4 else td1 + tau1
        out += [td1, td2]
    elif k in ("pwl", "table") and wf.t is not None:
        ts = [float(x) for x in wf.t]
        out.extend(ts)
        if k == "pwl" and wf.repeat is not None and len(ts) > 1:
            r, t_last = wf.repeat, ts[-1]
            period = t_last - r
            if period > 0:
                base = [x for x in ts if x >= r]
                shift = period
                while t_last + shift - period <= tstop:
                    out.extend(x + shift for x in base)
                    shift += period
                    if len(out) > 2_000_000:
                        break
    return sorted({x for x in out if 0.0 < x <= tstop})
