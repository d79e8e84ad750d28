"""SPICE primitives: R, L, C, V, I, D, E, F, G, H, B.

Their ports take the domain of their nodes, so each doubles as a mechanical analog in the
mobility analogy (C on a translational node is a mass in kg, R a mobility 1/b in m/(N*s), ...).
Sign convention (SPICE): a branch's current flows into its first node, through the element, and
out of its second node.
"""
from __future__ import annotations

import sympy as sp

from .base import Component, Param, Port

_ANY2 = (Port("p", "any"), Port("n", "any"))
_ANY4 = (Port("p", "any"), Port("n", "any"), Port("cp", "any"), Port("cn", "any"))

R_UNIT = {"electrical": "ohm", "translational": "m/N/s", "rotational": "rad/N/m/s"}
L_UNIT = {"electrical": "H", "translational": "m/N", "rotational": "rad/N/m"}
C_UNIT = {"electrical": "F", "translational": "kg", "rotational": "kg*m^2"}
V_UNIT = {"electrical": "V", "translational": "m/s", "rotational": "rad/s"}
I_UNIT = {"electrical": "A", "translational": "N", "rotational": "N*m"}

# Thermal voltage at 300.15 K (SPICE's default TNOM 27 C), V.
VT_300K = 1.380649e-23 * 300.15 / 1.602176634e-19


def _resistor(el, b):
    v = b.v(0) - b.v(1)
    i = v / b.p("r")
    b.flow(0, 1, i)
    b.through(i)
    b.loss(v * v / b.p("r"))


def _capacitor(el, b):
    v = b.v(0) - b.v(1)
    i = b.p("c") * b.ddt(v)
    b.flow(0, 1, i)
    b.through(i)
    b.store(b.p("c") * v * v / 2)


def _inductor(el, b):
    v = b.v(0) - b.v(1)
    i = b.unknown("i", differential=True)
    b.eq(b.p("l") * b.d(i) - v)
    b.flow(0, 1, i)
    b.through(i)
    b.store(b.p("l") * i * i / 2)


def _vsource(el, b):
    i = b.unknown("i")
    b.eq(b.v(0) - b.v(1) - b.u())
    b.flow(0, 1, i)
    b.through(i)
    b.supply(-b.u() * i)


def _isource(el, b):
    b.flow(0, 1, b.u())
    b.through(b.u())
    b.supply(-(b.v(0) - b.v(1)) * b.u())


def _diode(el, b):
    """Exponential junction i = IS*(exp(vj/(N*Vt)) - 1) with optional series RS.  The junction
    voltage vj is an unknown with SPICE's Newton step limiting."""
    anode = 0
    if b.p("rs") != 0:
        j = b.internal_node("junction")
        vrs = b.v(0) - b.v(j)
        b.flow(0, j, vrs / b.p("rs"))
        b.loss(vrs * vrs / b.p("rs"))
        anode = j
    nvt = b.p("n") * VT_300K
    vj = b.junction("vj", nvt, nvt * sp.log(nvt / (sp.sqrt(2) * b.p("is"))))
    b.eq(vj - (b.v(anode) - b.v(1)))
    i = b.p("is") * (b.limexp(vj / nvt) - 1) + b.gmin * vj
    b.flow(anode, 1, i)
    b.through(i)
    b.loss(vj * i)


def _sdiode(el, b):
    """Switched diode: on -> v = VF + RON*i (i >= 0); off -> i = 0 (v <= VF)."""
    i = b.unknown("i")
    b.switch("diode", b.v(0) - b.v(1), i, vf=b.p("vf"), ron=b.p("ron"))
    b.flow(0, 1, i)
    b.through(i)
    b.loss(b.p("vf") * i + b.p("ron") * i * i)


def _vcvs(el, b):
    i = b.unknown("i")
    b.eq(b.v(0) - b.v(1) - b.p("gain") * (b.v(2) - b.v(3)))
    b.flow(0, 1, i)
    b.through(i)
    b.supply(-(b.v(0) - b.v(1)) * i)


def _vccs(el, b):
    i = b.p("gm") * (b.v(2) - b.v(3))
    b.flow(0, 1, i)
    b.through(i)
    b.supply(-(b.v(0) - b.v(1)) * i)


def _cccs(el, b):
    i = b.p("gain") * b.current_of(el.refs[0])
    b.flow(0, 1, i)
    b.through(i)
    b.supply(-(b.v(0) - b.v(1)) * i)


def _ccvs(el, b):
    i = b.unknown("i")
    b.eq(b.v(0) - b.v(1) - b.p("r") * b.current_of(el.refs[0]))
    b.flow(0, 1, i)
    b.through(i)
    b.supply(-(b.v(0) - b.v(1)) * i)


def _bvsource(el, b):
    i = b.unknown("i")
    b.eq(b.v(0) - b.v(1) - b.expr(el.expr))
    b.flow(0, 1, i)
    b.through(i)
    b.supply(-(b.v(0) - b.v(1)) * i)


def _bisource(el, b):
    i = b.expr(el.expr)
    b.flow(0, 1, i)
    b.through(i)
    b.supply(-(b.v(0) - b.v(1)) * i)


PRIMITIVES = (
    Component("resistor", _ANY2, (Param("r", R_UNIT, None, 0, lo_open=True, doc="resistance"),),
              letter="R", analog="R; on a mechanical node a mobility 1/b",
              doc="Linear resistor. Dissipates v^2/r.", stamp=_resistor),
    Component("inductor", _ANY2, (Param("l", L_UNIT, None, 0, lo_open=True, doc="inductance"),),
              letter="L", analog="L; on a mechanical node a compliance 1/k",
              doc="Linear inductor; state: its current. Stores l*i^2/2.", stamp=_inductor),
    Component("capacitor", _ANY2, (Param("c", C_UNIT, None, 0, lo_open=True, doc="capacitance"),),
              letter="C", analog="C; on a mechanical node a mass or inertia",
              doc="Linear capacitor. Stores c*v^2/2.", stamp=_capacitor),
    Component("vsource", _ANY2, (), letter="V", source=True,
              analog="V; on a mechanical node a velocity/speed source",
              doc="Independent voltage source; I(V) flows into its + node.", stamp=_vsource),
    Component("isource", _ANY2, (), letter="I", source=True,
              analog="I; on a mechanical node a force/torque source",
              doc="Independent current source; current flows from + node through it to - node.",
              stamp=_isource),
    Component("diode", _ANY2, (
        Param("is", I_UNIT, 1e-14, 0, lo_open=True, doc="saturation current"),
        Param("n", "1", 1.0, 0, lo_open=True, doc="emission coefficient"),
        Param("rs", R_UNIT, 0.0, 0, doc="series resistance")),
        letter="D", analog="D (exponential junction)",
        doc="SPICE diode (.model NAME D(IS N RS)), solved by Newton.", stamp=_diode),
    Component("sdiode", _ANY2, (
        Param("vf", V_UNIT, 0.0, 0, doc="forward voltage"),
        Param("ron", R_UNIT, 0.0, 0, doc="on resistance")),
        letter="D", analog="D (switched: ideal, or VF + RON); on a mechanical node a one-way clutch",
        doc="Switched diode (.model NAME DSW(VF RON)); an event-driven ideal switch.",
        stamp=_sdiode),
    Component("vcvs", _ANY4, (Param("gain", "1", None, doc="voltage gain"),), letter="E",
              analog="E", doc="Voltage-controlled voltage source.", stamp=_vcvs),
    Component("vccs", _ANY4, (Param("gm", "S", None, doc="transconductance"),), letter="G",
              analog="G", doc="Voltage-controlled current source.", stamp=_vccs),
    Component("cccs", _ANY2, (Param("gain", "1", None, doc="current gain"),), letter="F",
              analog="F", doc="Current-controlled current source (controlled by a V source's "
              "current).", stamp=_cccs),
    Component("ccvs", _ANY2, (Param("r", "ohm", None, doc="transresistance"),), letter="H",
              analog="H", doc="Current-controlled voltage source.", stamp=_ccvs),
    Component("bvsource", _ANY2, (), letter="B", analog="B V={expr}",
              doc="Behavioural voltage source: V = expr(v(), i(), time).", stamp=_bvsource),
    Component("bisource", _ANY2, (), letter="B", analog="B I={expr}",
              doc="Behavioural current source: I = expr(v(), i(), time).", stamp=_bisource),
)
