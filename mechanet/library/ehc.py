"""Energy harvesting circuit (paper Section 3): averaged DC/DC stages, battery, speed sensor.

All are electrical components; signal ports (a reference voltage, a measured speed) carry the
signal as a node voltage and draw no current.

- ``hall``: Hall-sensor speed measurement of a shaft with an optional first-order lag,
  output voltage = measured speed [rad/s as V].
- ``boost``: averaged boost stage whose input voltage is regulated to a reference by a PI
  controller acting on the duty cycle d (saturated to [0, 1], back-calculation anti-windup).
  The set point is max(V_ref, V_open): below the converter's open voltage (7 V for the paper's
  LT8705 board) the input is held there, and since the converter cannot return power (its
  inductor current is >= 0, an ideal diode) it draws nothing until the rectified voltage
  exceeds the open voltage.  Averaged equations (continuous conduction):
      L di/dt = v_in - (1 - d)*v_bus - rl*i,   i >= 0;   bus current (1 - d)*i.
- ``charger``: averaged buck/boost charging stage: draws power P from the bus to hold the bus
  at ``vbus`` (proportional control, transconductance ``g``) and delivers P - P_loss to the
  battery, with the stated efficiency model P_loss = (1 - eta)*P + rq*i_bat^2.
- ``battery``: open-circuit voltage linear in the state of charge,
  voc = v0 + k*(soc - 0.5), internal resistance ``rint``; the state of charge integrates the
  charge received: soc = soc0 + q/(3600*capacity[Ah]).  Stored energy: the integral of voc dq.
"""
from __future__ import annotations

import sympy as sp

from .base import Component, Param, Port

E = "electrical"


def _max(a, b):
    return sp.Piecewise((a, a > b), (b, True))


def _clamp(x, lo, hi):
    return sp.Piecewise((lo, x < lo), (hi, x > hi), (x, True))


def _hall(el, b):
    w = b.v(0)
    tau = b.p("tau")
    if tau == 0:
        wm = w
    else:
        wm = b.unknown("wm", differential=True, unit="rad/s")
        b.eq(tau * b.d(wm) - (w - wm))
    # ideal voltage output (a signal: whatever draws on it, the voltage is the measurement)
    i = b.unknown("i", unit="A", port=1)
    b.eq(b.v(1) - b.v(2) - wm)
    b.flow(1, 2, i)
    b.through(i)
    b.supply(-(b.v(1) - b.v(2)) * i, label="signal")
    b.output("wm", wm, "rad/s")


def boost_ports_and_states(b):
    """The boost's port voltages (vin, vbus, vref, relative to gnd) and its power-stage
    unknowns: inductor current i and the inductor input voltage vx behind the blocking
    diode."""
    vin, vbus, vref = b.v(0) - b.v(3), b.v(1) - b.v(3), b.v(2) - b.v(3)
    i = b.unknown("i", differential=True, unit="A")
    vx = b.unknown("vx", unit="V")
    return vin, vbus, vref, i, vx


def pi_duty(b, vin, vref):
    """The boost's PI input-voltage controller: writes the integrator state z and its
    equation, returns (d, vset, du) with du the unsaturated controller output.  Shared by the
    averaged ``boost`` and the switched ``boost_pwm`` (mechanet/library/pwm.py)."""
    z = b.unknown("z", differential=True, unit="1")
    vset = _max(vref, b.p("vopen"))
    e = vin - vset
    du = b.p("kp") * e + z
    d = _clamp(du, 0, 1)
    # PI with back-calculation anti-windup: the integrator is pulled back by (d - du)/tt
    b.eq(b.d(z) - (b.p("ki") * e + (d - du) / b.p("tt")))
    return d, vset, du


def boost_stage(b, vin, vbus, i, vx, gate, d, vset):
    """The boost's power stage driven by ``gate`` (the duty cycle d when averaged, the PWM
    gate q when switched): L di/dt = vx - (1 - gate)*v_bus - rl*i, blocking diode i >= 0,
    bus current (1 - gate)*i; with its energy terms and outputs."""
    L, rl = b.p("l"), b.p("rl")
    b.eq(L * b.d(i) - (vx - (1 - gate) * vbus - rl * i))
    b.switch("diode", vin - vx, i, vf=0, ron=0)   # vx: relative to gnd, like vin
    b.flow(0, 3, i)                          # drawn from the input
    b.flow(3, 1, (1 - gate) * i)             # delivered into the bus
    b.through(i)
    b.loss(rl * i * i)
    b.store(L * i * i / 2)
    b.output("d", d, "1")
    b.output("vset", vset, "V")
    b.output("iin", i, "A")
    b.output("pin", vin * i, "W")


def _boost(el, b):
    vin, vbus, vref, i, vx = boost_ports_and_states(b)
    d, vset, _ = pi_duty(b, vin, vref)
    boost_stage(b, vin, vbus, i, vx, d, d, vset)


def _charger(el, b):
    vbus, vbat = b.v(0) - b.v(2), b.v(1) - b.v(2)
    ib = _max(b.p("g") * (vbus - b.p("vbus")), 0)     # current drawn from the bus
    P = vbus * ib
    eta, rq = b.p("eta"), b.p("rq")
    # delivered power Pd = eta*P - rq*i_bat^2 with i_bat = Pd/vbat: the positive root
    # i_bat = (sqrt(vbat^2 + 4*rq*eta*P) - vbat)/(2*rq), or eta*P/vbat without rq
    # (the battery voltage is floored at 1 V in the division: an initial state of all zeros,
    # before the operating point, must not divide by zero)
    vb = _max(vbat, 1)
    if rq == 0:
        ibat = eta * P / vb
    else:
        ibat = (sp.sqrt(vb * vb + 4 * rq * eta * P) - vb) / (2 * rq)
    b.flow(0, 2, ib)
    b.flow(2, 1, ibat)
    b.through(ib)
    b.loss(P - vbat * ibat, label="conversion")
    b.output("pbus", P, "W")
    b.output("ibat", ibat, "A")
    b.output("pbat", vbat * ibat, "W")


def _battery(el, b):
    i = b.unknown("i", unit="A")            # charging current, into the + terminal
    q = b.unknown("q", differential=True, unit="C")
    Q = 3600 * b.p("capacity")
    k, v0, soc0 = b.p("k"), b.p("v0"), b.p("soc0")
    soc = soc0 + q / Q
    voc = v0 + k * (soc - sp.Rational(1, 2))
    b.eq(b.d(q) - i)
    b.eq(b.v(0) - b.v(1) - voc - b.p("rint") * i)
    b.flow(0, 1, i)
    b.through(i)
    b.loss(b.p("rint") * i * i)
    b.store((v0 + k * (soc0 - sp.Rational(1, 2))) * q + k * q * q / (2 * Q))
    b.output("soc", soc, "1")
    b.output("voc", voc, "V")


BOOST_PARAMS = (
    Param("l", "H", 100e-6, 0, lo_open=True, doc="boost inductance"),
    Param("rl", "ohm", 0.05, 0, doc="inductor and switch resistance"),
    Param("vopen", "V", 7.0, 0, doc="open voltage: the input is never held below"),
    Param("kp", "V^-1", 0.02, 0, doc="PI proportional gain on the input voltage"),
    Param("ki", "V^-1/s", 20.0, 0, doc="PI integral gain"),
    Param("tt", "s", 1e-3, 0, lo_open=True, doc="anti-windup tracking time"))

EHC = (
    Component("hall", (Port("shaft", "rotational"), Port("out", E), Port("ref", E, default="0")),
              (Param("tau", "s", 0.0, 0, doc="first-order lag of the speed measurement"),),
              keyword="hall", analog="voltage source v(out) = measured speed",
              doc="Hall-sensor speed measurement: v(out) [V] = shaft speed [rad/s], through a "
                  "first-order lag tau (0: none).", stamp=_hall, outputs=(("wm", "rad/s"),)),
    Component("boost", (Port("in", E), Port("bus", E), Port("ref", E), Port("gnd", E, "0")),
              BOOST_PARAMS,
              keyword="boost", analog="averaged boost: L, ideal diode, (1-d)*v_bus",
              doc=__doc__, stamp=_boost,
              outputs=(("d", "1"), ("vset", "V"), ("iin", "A"), ("pin", "W"))),
    Component("charger", (Port("bus", E), Port("bat", E), Port("gnd", E, "0")),
              (Param("vbus", "V", 48.0, 0, lo_open=True, doc="bus voltage set point"),
               Param("g", "A/V", 2.0, 0, lo_open=True, doc="bus-voltage controller gain"),
               Param("eta", "1", 0.95, 0, 1, lo_open=True, doc="conversion efficiency"),
               Param("rq", "ohm", 0.0, 0, doc="charging-current loss resistance")),
              keyword="charger", analog="averaged buck/boost charger",
              doc="Averaged buck/boost charging stage (see the module docstring).",
              stamp=_charger, outputs=(("pbus", "W"), ("ibat", "A"), ("pbat", "W"))),
    Component("battery", (Port("p", E), Port("n", E, "0")),
              (Param("v0", "V", 22.2, 0, lo_open=True, doc="voltage at 50 % charge"),
               Param("capacity", "1", 13.6, 0, lo_open=True, doc="capacity [Ah]"),
               Param("k", "V", 4.0, 0, doc="open-circuit voltage slope per unit charge"),
               Param("rint", "ohm", 0.1, 0, doc="internal resistance"),
               Param("soc0", "1", 0.5, 0, 1, doc="initial state of charge")),
              keyword="battery", analog="voltage source voc(soc) + R",
              doc="Battery: voc = v0 + k*(soc - 0.5), soc = soc0 + q/(3600*capacity).",
              stamp=_battery, outputs=(("soc", "1"), ("voc", "V"))),
)
