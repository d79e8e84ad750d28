"""Breakpoints of source waveforms: times where a waveform or its slope is discontinuous,
on which the integrator lands exactly (as SPICE does), so that a step never straddles a corner.
The waveforms themselves are evaluated by ``kernels_common.wave`` (one routine for the Python
and the compiled paths).
"""
from __future__ import annotations

import math

import numpy as np

from ..netlist.circuit import TRI_ROUND, Waveform


class TooManyBreakpoints(ValueError):
    """A periodic waveform has more corners before tstop than a run could ever step on."""

    def __init__(self, count: float, limit: int):
        super().__init__(f"{count:.3g} corners before tstop (limit {limit:.3g})")
        self.count = count
        self.limit = limit


def breakpoints(wf: Waveform, tstop: float, limit: int = 2_000_000) -> list[float]:
    """Times in (0, tstop] where the waveform or its derivative is discontinuous.  A PULSE
    with more than ``limit`` corners before tstop raises TooManyBreakpoints: the integrator
    lands on every corner, so such a run could not end (``.tran 1u 1e308``)."""
    k, a = wf.kind, wf.args
    out: list[float] = []
    if k == "pulse":
        td = a[2] if len(a) > 2 else 0.0
        tr = a[3] if len(a) > 3 else 0.0
        tf = a[4] if len(a) > 4 else 0.0
        pw = a[5] if len(a) > 5 else float("inf")
        per = a[6] if len(a) > 6 else float("inf")
        corners = [0.0, tr] + ([tr + pw, tr + pw + tf] if np.isfinite(pw) else [])
        if np.isfinite(per) and per > 0 and tstop > td:
            count = ((tstop - td) / per + 1) * len(corners)
            if count > limit:
                raise TooManyBreakpoints(count, limit)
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
    elif k == "tri":
        out += tri_breakpoints(a, tstop)
    elif k in ("pwl", "table") and wf.t is not None and wf.smooth:
        pass                      # a smooth sampled signal has no corners to land on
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


def tri_breakpoints(args, tstop: float, limit: int = 2_000_000) -> list[float]:
    """TRI(xo xa freq td round phase): td, and the start and end of every reversal transition
    in (td, tstop].  There the acceleration (0 on the plateaus, -/+V*(pi/tau)*sin(...) in a
    transition) is continuous but has a corner: the jerk jumps between 0 and -/+V*(pi/tau)^2.
    With round = 0.5 the transitions fill the period and the waveform is a sine: only td
    remains."""
    a = list(args) + [0.0, TRI_ROUND, 0.0][max(len(args) - 3, 0):]
    freq, td, rnd, phase = float(a[2]), float(a[3]), float(a[4]), float(a[5])
    out = [td] if td > 0 else []
    if not (freq > 0) or rnd >= 0.5:
        return out
    period = 1.0 / freq
    half = 0.5 * rnd * period
    # reversals (extremes) at td + (1/4 + j/2 - phase/360) * T for integer j
    j = math.floor(2.0 * (phase / 360.0 - 0.25) - 2.0 * half / period) - 1
    while True:
        t_rev = td + (0.25 + 0.5 * j - phase / 360.0) * period
        if t_rev - half > tstop or len(out) > limit:
            break
        out.extend(x for x in (t_rev - half, t_rev + half) if td < x <= tstop)
        j += 1
    return out
