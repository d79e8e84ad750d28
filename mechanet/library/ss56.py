"""SS56 Schottky rectifier: the forward curve, the dynamic impedance of the paper's eq. (18), and
the exponential-diode model mechanet simulates it with.

Eq. (18) is R_di = a*I^(-b) + c.  Sign convention used here: b > 0, so that the impedance is
large at low current and falls to the bulk resistance c at high current, as the paper's text
says ("large impedance at low current").  The printed b = -2 gives the opposite
(R_di = a*I^2 + c grows with current); integrated, its V(I) = V0 + a*I^3/3 + c*I already adds
1.1 V to V0 at 5 A, against the datasheet's 0.7 V maximum, so it cannot describe an SS56.

The paper gives no forward curve.  FORWARD_CURVE is a typical Schottky curve chosen to be
consistent with the datasheet's one number (forward voltage at most 0.70 V at 5 A, reached at
5 A): 0.20 V at 10 mA rising to 0.70 V at 5 A.  Fitting dV/dI = a*I^(-b) + c to it with b free
gives b = 1.06, close to 1, and b = 1 is the exponential junction
(dV/dI = N*Vt/I + RS): a = N*Vt, c = RS.  The simulation model is therefore SPICE's diode
``.model SS56 D(IS N RS)`` with the b = 1 fit, whose small-signal resistance is eq. (18).
"""
from __future__ import annotations

import math

import numpy as np

VT = 0.025852   # thermal voltage at 300 K [V]

# (current [A], forward voltage [V])
FORWARD_CURVE = ((0.01, 0.20), (0.03, 0.245), (0.1, 0.30), (0.3, 0.36), (0.5, 0.39),
                 (1.0, 0.44), (2.0, 0.51), (3.0, 0.57), (4.0, 0.635), (5.0, 0.70))


def _v_model(p, current):
    """V(I) = V0 + a*(I^(1-b) - 1)/(1-b) + c*I: the integral of eq. (18), continuous in b
    (it becomes V0 + a*ln(I) + c*I at b = 1)."""
    v0, a, b, c = p
    x = 1.0 - b
    if abs(x) < 1e-8:
        g = np.log(current)
    else:
        g = (current ** x - 1.0) / x
    return v0 + a * g + c * current


def fit_dynamic_impedance(curve=FORWARD_CURVE, b: float | None = None) -> dict:
    """Least-squares fit of eq. (18)'s integral to a forward curve.  ``b`` fixed (e.g. 1) or
    free.  Returns a, b, c, v0 and the largest voltage error [V]."""
    from scipy.optimize import least_squares

    current = np.array([p[0] for p in curve])
    volts = np.array([p[1] for p in curve])
    if b is None:
        res = least_squares(lambda p: _v_model(p, current) - volts, [0.4, 0.04, 0.9, 0.05],
                            bounds=([-5, 0, -3, 0], [5, 1, 3, 1]))
        v0, a, bb, c = res.x
    else:
        res = least_squares(lambda p: _v_model((p[0], p[1], b, p[2]), current) - volts,
                            [0.4, 0.04, 0.05], bounds=([-5, 0, 0], [5, 1, 1]))
        v0, a, c = res.x
        bb = b
    return {"a": float(a), "b": float(bb), "c": float(c), "v0": float(v0),
            "max_error": float(np.max(np.abs(res.fun)))}


def diode_model(fit: dict | None = None) -> dict:
    """SPICE diode parameters (IS [A], N, RS [ohm]) of the b = 1 fit: a = N*Vt, c = RS,
    V0 = N*Vt*ln(1/IS)."""
    f = fit or fit_dynamic_impedance(b=1.0)
    n = f["a"] / VT
    return {"is": math.exp(-f["v0"] / f["a"]), "n": n, "rs": f["c"]}


def dynamic_impedance(current: float, fit: dict | None = None) -> float:
    """Eq. (18) with the fitted coefficients [ohm]."""
    f = fit or fit_dynamic_impedance(b=1.0)
    return f["a"] * current ** (-f["b"]) + f["c"]
