"""Switched (PWM-level) boost stage, to check the averaged ``boost`` of ``ehc.py``.

``boost_pwm`` has the ports and parameters of ``boost`` (in, bus, ref, gnd; l, rl, vopen, kp,
ki, tt) plus the switching frequency ``fsw``.  The PI controller is the same law (set point
max(V_ref, V_open), d = clamp(kp*e + z, 0, 1), back-calculation anti-windup
dz/dt = ki*e + (d - du)/tt): both stamps call ``ehc.pi_duty`` and ``ehc.boost_stage``, so the
duty-cycle expressions are identical (tests/test_pwm_boost.py compares them symbolically) and
only the gate differs.  A sawtooth carrier
c(t) = frac(fsw*t) (trailing-edge modulation) is compared with d to give the gate

    q = 1 if d > c(t) else 0          (switch on at every t = k/fsw, off when c reaches d)

and the power stage is the switched one:

    L di/dt = v_x - (1 - q)*v_bus - rl*i,   i >= 0 (ideal blocking diode);   bus current (1 - q)*i.

The gate edges are discontinuities of the right-hand side in time and state that the solver
does not locate as events (only the ``b.switch`` elements are located): the BDF error control
resolves them, rejecting and shrinking the step that straddles an edge until the slope jump
(v_bus/L on the current) fits the tolerance.  At reltol 1e-4 an edge ends up bracketed by two
points ~1e-3 of a period apart (median; 1e-2 at most): the average power is then converged to
~0.005 % (against reltol 1e-5), the ripple of single periods scatters by -1..+4 %
(-0.1..+0.8 % at 1e-5) and its mean is within 0.2 % of the piecewise-linear value
(tests/test_pwm_boost.py).  Give a maximum step below the shortest on or off interval
(``.tran tstep tstop 0 tmax``; tmax = 1/(10*fsw) for 0.1 < d < 0.9): a longer step could hold
a whole interval and never see it.  Landing on the turn-on edges k/fsw as breakpoints would
save steps but needs a solver hook.

Outputs: d, vset, iin (the inductor current), q (the gate), pin = v_in*i.  The bus current
(1 - q)*i jumps at every edge: average the bus power where it is smooth (the bus capacitor and
its load, or pin minus the rl loss); a trapezoid over the solver's points of v_bus*(1 - q)*i is
biased by the edge brackets (-0.2 % at reltol 1e-4).
"""
from __future__ import annotations

import sympy as sp

from .base import Component, Param, Port
from .ehc import BOOST_PARAMS, boost_ports_and_states, boost_stage, pi_duty

E = "electrical"


def carrier(b):
    """Sawtooth carrier in [0, 1) at fsw: frac(fsw*t)."""
    return sp.Mod(b.p("fsw") * b.t, 1)


def _boost_pwm(el, b):
    vin, vbus, vref, i, vx = boost_ports_and_states(b)
    d, vset, du = pi_duty(b, vin, vref)
    # gate q = [d > c]; written on the unsaturated du = kp*e + z, which is the same for a
    # carrier in [0, 1) (du < 0 <= c and du > 1 > c decide as d = 0 and d = 1 do) and keeps
    # the condition a plain comparison (sympy turns a Piecewise inside a relation into boolean
    # logic, which the vectorised output code prints as and/or, invalid on arrays)
    q = sp.Piecewise((1, du > carrier(b)), (0, True))
    boost_stage(b, vin, vbus, i, vx, q, d, vset)
    b.output("q", q, "1")


PWM = (
    Component("boost_pwm", (Port("in", E), Port("bus", E), Port("ref", E), Port("gnd", E, "0")),
              BOOST_PARAMS + (Param("fsw", "Hz", 20e3, 0, lo_open=True,
                                    doc="switching frequency"),),
              keyword="boost_pwm", analog="switched boost: L, ideal diode, (1-q)*v_bus, "
                                          "q = PWM(d) from a sawtooth at fsw",
              doc=__doc__, stamp=_boost_pwm,
              outputs=(("d", "1"), ("vset", "V"), ("iin", "A"), ("q", "1"), ("pin", "W"))),
)
