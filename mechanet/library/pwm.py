"""Switched (PWM-level) boost stage, to check the averaged ``boost`` of ``ehc.py``.

``boost_pwm`` has the ports and parameters of ``boost`` (in, bus, ref, gnd; l, rl, vopen, kp,
ki, tt) plus the switching frequency ``fsw``.  The PI controller is the same law (set point
max(V_ref, V_open), d = clamp(kp*e + z, 0, 1), back-calculation anti-windup
dz/dt = ki*e + (d - du)/tt): ``pi_duty`` below writes it, in the same order of unknowns and
parameters as ``boost``, so that the duty-cycle expressions of the two stamps are identical
(tests/test_pwm_boost.py compares them symbolically).  A sawtooth carrier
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
from .ehc import _clamp, _max

E = "electrical"


def pi_duty(b, vin, vref):
    """The boost's PI input-voltage controller: writes the integrator state z and its equation,
    returns (d, vset, du) with du the unsaturated controller output.  Same law, and the same
    order of unknowns and parameters, as ``ehc._boost`` (which does not call this helper: that
    needs an edit of ehc.py, so these lines are duplicated there for now)."""
    z = b.unknown("z", differential=True, unit="1")
    vset = _max(vref, b.p("vopen"))
    e = vin - vset
    du = b.p("kp") * e + z
    d = _clamp(du, 0, 1)
    # PI with back-calculation anti-windup: the integrator is pulled back by (d - du)/tt
    b.eq(b.d(z) - (b.p("ki") * e + (d - du) / b.p("tt")))
    return d, vset, du


def carrier(b):
    """Sawtooth carrier in [0, 1) at fsw: frac(fsw*t)."""
    return sp.Mod(b.p("fsw") * b.t, 1)


def _boost_pwm(el, b):
    vin, vbus, vref = b.v(0) - b.v(3), b.v(1) - b.v(3), b.v(2) - b.v(3)
    L, rl = b.p("l"), b.p("rl")
    i = b.unknown("i", differential=True, unit="A")
    vx = b.unknown("vx", unit="V")               # inductor input, behind the blocking diode
    d, vset, du = pi_duty(b, vin, vref)
    # gate q = [d > c]; written on the unsaturated du = kp*e + z, which is the same for a
    # carrier in [0, 1) (du < 0 <= c and du > 1 > c decide as d = 0 and d = 1 do) and keeps
    # the condition a plain comparison (sympy turns a Piecewise inside a relation into boolean
    # logic, which the vectorised output code prints as and/or, invalid on arrays)
    q = sp.Piecewise((1, du > carrier(b)), (0, True))
    b.eq(L * b.d(i) - (vx - (1 - q) * vbus - rl * i))
    b.switch("diode", vin - vx, i, vf=0, ron=0)   # vx: relative to gnd, like vin
    b.flow(0, 3, i)                          # drawn from the input
    b.flow(3, 1, (1 - q) * i)                # delivered into the bus
    b.through(i)
    b.loss(rl * i * i)
    b.store(L * i * i / 2)
    b.output("d", d, "1")
    b.output("vset", vset, "V")
    b.output("iin", i, "A")
    b.output("q", q, "1")
    b.output("pin", vin * i, "W")


PWM = (
    Component("boost_pwm", (Port("in", E), Port("bus", E), Port("ref", E), Port("gnd", E, "0")),
              (Param("l", "H", 100e-6, 0, lo_open=True, doc="boost inductance"),
               Param("rl", "ohm", 0.05, 0, doc="inductor and switch resistance"),
               Param("vopen", "V", 7.0, 0, doc="open voltage: the input is never held below"),
               Param("kp", "V^-1", 0.02, 0, doc="PI proportional gain on the input voltage"),
               Param("ki", "V^-1/s", 20.0, 0, doc="PI integral gain"),
               Param("tt", "s", 1e-3, 0, lo_open=True, doc="anti-windup tracking time"),
               Param("fsw", "Hz", 20e3, 0, lo_open=True, doc="switching frequency")),
              keyword="boost_pwm", analog="switched boost: L, ideal diode, (1-q)*v_bus, "
                                          "q = PWM(d) from a sawtooth at fsw",
              doc=__doc__, stamp=_boost_pwm,
              outputs=(("d", "1"), ("vset", "V"), ("iin", "A"), ("q", "1"), ("pin", "W"))),
)
