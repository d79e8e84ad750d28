"""Breakpoints of source waveforms: times where a waveform or its slope is discontinuous,
on which the integrator lands exactly (as SPICE does), so that a step never straddles a corner.
The waveforms themselves are evaluated by ``kernels_common.wave`` (one routine for the Python
and the compiled paths).
"""
from __future__ import annotations

import numpy as np

from ..netlist.circuit import Waveform


def breakpoints(wf: Waveform, tstop: float) -> list[float]:
    """Times in (0, tstop] where the waveform or its derivative is discontinuous."""
    k, a = wf.kind, wf.args
    out: list[float] = []
    if k == "pulse":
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
