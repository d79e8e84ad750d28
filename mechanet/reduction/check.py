"""Equivalence check of a reduction: simulate the original and the reduced netlist on the same
excitation (the netlist's own ``.tran``) and compare what a harvester test bench measures.

Compared signals: the force (or torque) every mechanical velocity/position source applies,
and the phase voltage ``v(a) - v(n)`` of every generator; NRMSE = rms(reduced - original) /
rms(original) on a uniform time grid (both runs interpolated linearly onto it), and
the relative difference of the RMS values.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..netlist.circuit import GROUND, Circuit

DRIVES = {"velocity", "position", "speed", "angle"}


@dataclass
class Comparison:
    label: str          # "force", "phase voltage", ...
    signal: str         # expression compared, e.g. "F(Xx)"
    nrmse: float        # fraction
    rms_original: float
    rms_reduced: float

    @property
    def rms_difference(self) -> float:
        return self.rms_reduced / self.rms_original - 1 if self.rms_original else float("nan")


def _signals(c: Circuit) -> list[tuple[str, str, tuple]]:
    out = []
    for el in c.elements.values():
        if el.kind in DRIVES:
            what = "force" if el.kind in ("velocity", "position") else "torque"
            out.append((what, f"{'F' if what == 'force' else 'T'}({el.name})", ("through",
                                                                                el.name)))
    for el in c.elements.values():
        if el.kind == "pmsg":
            a, n = el.nodes[1], el.nodes[4]
            label = f"v({a})" + (f"-v({n})" if n != GROUND else "")
            out.append(("phase voltage", label, ("phase", a, n)))
    return out


def _value(res, key) -> np.ndarray:
    if key[0] == "through":
        name = key[1]
        for probe in (f"f({name})", f"t({name})"):
            if probe in res:
                return res[probe]
        raise KeyError(name)
    _, a, n = key
    v = res[f"v({a})"]
    return v - res[f"v({n})"] if n != GROUND else v


def compare(original: Circuit, reduced: Circuit, jit: bool | None = None,
            t_from: float = 0.0) -> list[Comparison]:
    """Simulate both circuits (first ``.tran`` of each) and compare force and phase voltage
    from ``t_from`` on."""
    from ..solvers.analysis import Model

    results = []
    for c in (original, reduced):
        res = next((r for r in Model(c, jit=jit).run() if r.analysis == "tran"), None)
        if res is None:
            from ..errors import InputError
            raise InputError("the equivalence check needs a .tran analysis in the netlist")
        results.append(res)
    ro, rr = results
    # a uniform grid (adaptive steps cluster at switching events and would weight them more)
    t0 = max(t_from, ro.t[0], rr.t[0])
    t = np.linspace(t0, min(ro.t[-1], rr.t[-1]), max(20000, 2 * len(ro.t)))
    out = []
    red_keys = {s for _, s, _ in _signals(reduced)}
    for label, sig, key in _signals(original):
        if sig not in red_keys:
            continue
        yo = np.interp(t, ro.t, _value(ro, key))
        yr = np.interp(t, rr.t, _value(rr, key))
        rms_o = float(np.sqrt(np.mean(yo ** 2)))
        rms_r = float(np.sqrt(np.mean(yr ** 2)))
        err = float(np.sqrt(np.mean((yr - yo) ** 2)) / rms_o) if rms_o else float("nan")
        out.append(Comparison(label, sig, err, rms_o, rms_r))
    return out


def report_lines(comparisons: list[Comparison]) -> list[str]:
    """The fixed-form lines ``force NRMSE = 1.23 %`` (then RMS differences)."""
    lines = [f"{c.label} NRMSE = {100 * c.nrmse:.2f} %" for c in comparisons]
    lines += [f"{c.label} RMS difference = {100 * c.rms_difference:+.2f} %"
              for c in comparisons]
    return lines
