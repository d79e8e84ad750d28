"""Mechanical components in the mobility analogy (across = velocity, through = force).

Translational quantities in m/s, N, kg; rotational in rad/s, N*m, kg*m^2.  A one-port element
(mass, inertia, a source with its reference left out) acts against node ``0``: the inertial frame
or the fixed housing.  Transducers (gear, lever, screw, rack) have their housing on node ``0``.
"""
from __future__ import annotations

from math import pi

from .base import Component, Param, Port

T, R, M = "translational", "rotational", "mechanical"
K_UNIT = {T: "N/m", R: "N*m/rad"}
B_UNIT = {T: "N*s/m", R: "N*m*s/rad"}
F_UNIT = {T: "N", R: "N*m"}


def _inertial(pname):
    """Mass or inertia against the inertial frame: F = m*dv/dt (C = m to ground)."""
    def stamp(el, b):
        v = b.v(0)
        f = b.p(pname) * b.ddt(v)
        b.flow(0, "0", f)
        b.through(f)
        b.store(b.p(pname) * v * v / 2)
    return stamp


def _spring(el, b):
    # The spring force is the state (the inductor current of the analogy): df/dt = k*(va - vb).
    v = b.v(0) - b.v(1)
    f = b.unknown("f", differential=True)
    b.eq(b.d(f) - b.p("k") * v)
    b.flow(0, 1, f)
    b.through(f)
    b.store(f * f / (2 * b.p("k")))


def _damper(el, b):
    v = b.v(0) - b.v(1)
    f = b.p("b") * v
    b.flow(0, 1, f)
    b.through(f)
    b.loss(b.p("b") * v * v)


def _coulomb(el, b):
    f = b.unknown("f")
    v = b.v(0) - b.v(1)
    b.switch("friction", v, f, fc=b.p("fc"), fs=b.p("fs"))
    b.flow(0, 1, f)
    b.through(f)
    b.loss(f * v)


def _clutch(el, b):
    f = b.unknown("f")
    b.switch("diode", b.v(0) - b.v(1), f, vf=0, ron=0)
    b.flow(0, 1, f)
    b.through(f)


def _effort_source(el, b):
    """Force/torque source: pushes ``u`` on its node (reaction on the reference)."""
    b.flow(1, 0, b.u())
    b.through(b.u())
    b.supply(b.u() * (b.v(0) - b.v(1)))


def _flow_source(el, b, derivative=False):
    """Velocity/speed source; ``derivative``: the waveform is a position/angle, the source
    imposes its time derivative."""
    f = b.unknown("f")
    u = b.du() if derivative else b.u()
    b.eq(b.v(0) - b.v(1) - u)
    b.flow(1, 0, f)  # f: force the source applies on its node
    b.through(f)
    b.supply(f * u)


def _position_source(el, b):
    _flow_source(el, b, derivative=True)


def transformer_stamp(b, p1, n1, p2, n2, n):
    """Ideal two-port: across2 = n*across1, through1 = -n*through2 (lossless).

    through2 is the through variable entering port p2 (and leaving at n2)."""
    i2 = b.unknown("i2", port=p2 if isinstance(p2, int) else 0)
    b.eq((b.v(p2) - b.v(n2)) - n * (b.v(p1) - b.v(n1)))
    b.flow(p2, n2, i2)
    b.flow(p1, n1, -n * i2)
    b.through(-n * i2)
    return i2


# Speed ratio n = across(port 1) / across(port 0) of each grounded two-port transducer, as a
# function of a parameter getter (and of the constant pi, which the model reduction passes as
# sympy's); shared by the stamps, the structural index reduction and the model reduction so
# that the three cannot disagree.
TRANSDUCER_RATIO = {
    "gear": lambda p, pi=pi: p("ratio"),
    "lever": lambda p, pi=pi: p("ratio"),
    "screw": lambda p, pi=pi: 2 * pi / p("lead"),
    "rack": lambda p, pi=pi: 1 / p("radius"),
}


def _grounded_transducer(el, b):
    transformer_stamp(b, 0, "0", 1, "0", TRANSDUCER_RATIO[el.kind](b.p))


def _etransformer(el, b):
    transformer_stamp(b, 0, 1, 2, 3, b.p("n"))


def _transducer(key, ports, pname, unit, pdoc, analog, doc, stamp,
                signed: bool = False) -> Component:
    """A two-port ideal transducer with one geometric parameter, housing on node 0: positive,
    or (``signed``) any non-zero value, negative for a mesh that reverses the direction."""
    prm = (Param(pname, unit, None, nonzero=True, doc=pdoc) if signed
           else Param(pname, unit, None, 0, lo_open=True, doc=pdoc))
    return Component(key, ports, (prm,), keyword=key, analog=analog, doc=doc, stamp=stamp)


def _one_port(kind):
    return (Port("n", kind), Port("ref", kind, default="0"))


MECHANICAL = (
    Component("mass", (Port("n", T),), (Param("m", "kg", None, 0, lo_open=True, doc="mass"),),
              keyword="mass", analog="C = m to ground", doc="Point mass on the inertial frame.",
              stamp=_inertial("m")),
    Component("inertia", (Port("n", R),),
              (Param("j", "kg*m^2", None, 0, lo_open=True, doc="moment of inertia"),),
              keyword="inertia", analog="C = J to ground", doc="Rotor inertia.", stamp=_inertial("j")),
    Component("spring", (Port("a", M), Port("b", M, default="0")),
              (Param("k", K_UNIT, None, 0, lo_open=True, doc="stiffness"),),
              keyword="spring", analog="L = 1/k",
              doc="Linear spring; state: its force F = k*(xa - xb).", stamp=_spring),
    Component("damper", (Port("a", M), Port("b", M, default="0")),
              (Param("b", B_UNIT, None, 0, doc="viscous damping"),),
              keyword="damper", analog="R = 1/b", doc="Viscous damper F = b*(va - vb).",
              stamp=_damper),
    Component("coulomb", (Port("a", M), Port("b", M, default="0")),
              (Param("fc", F_UNIT, None, 0, doc="sliding (Coulomb) friction"),
               Param("fs", F_UNIT, float("nan"), 0,
                     doc="static (breakaway) friction; left out (nan) = fc")),
              keyword="coulomb", analog="I = fc*sgn(v); stuck when v = 0 and |F| <= fs",
              doc="Coulomb friction with stick-slip: slipping F = fc*sgn(va - vb); stuck while "
                  "|F| <= fs.", stamp=_coulomb),
    Component("clutch", (Port("a", M), Port("b", M)), (), keyword="clutch",
              analog="ideal diode, anode = driving side a",
              doc="Ideal one-way clutch: engaged (va = vb, F >= 0) or freewheeling (va < vb).",
              stamp=_clutch),
    Component("force", _one_port(T), (), keyword="force", source=True, analog="I = F",
              doc="Force source [N] on node n (reaction on ref).", stamp=_effort_source),
    Component("torque", _one_port(R), (), keyword="torque", source=True, analog="I = T",
              doc="Torque source [N*m] on node n.", stamp=_effort_source),
    Component("velocity", _one_port(T), (), keyword="velocity", source=True, analog="V = v",
              doc="Velocity source [m/s]; F(el) is the force it applies.", stamp=_flow_source),
    Component("speed", _one_port(R), (), keyword="speed", source=True, analog="V = w",
              doc="Angular speed source [rad/s]; T(el) is the torque it applies.",
              stamp=_flow_source),
    Component("position", _one_port(T), (), keyword="position", source=True,
              analog="V = dx/dt", doc="Displacement source [m]: imposes the velocity dx/dt.",
              stamp=_position_source),
    Component("angle", _one_port(R), (), keyword="angle", source=True, analog="V = dphi/dt",
              doc="Angle source [rad]: imposes the speed dphi/dt.", stamp=_position_source),
    _transducer("gear", (Port("a", R), Port("b", R)), "ratio", "1",
                "speed ratio wb/wa (negative: the mesh reverses the direction)",
                "ideal transformer n = ratio", "Ideal gear: wb = ratio*wa, Ta = ratio*Tb.",
                _grounded_transducer, signed=True),
    _transducer("lever", (Port("a", T), Port("b", T)), "ratio", "1",
                "velocity ratio vb/va (negative: the lever reverses the motion)",
                "ideal transformer n = ratio", "Ideal lever: vb = ratio*va.", _grounded_transducer,
                signed=True),
    _transducer("screw", (Port("nut", T), Port("shaft", R)), "lead", "m",
                "lead (travel per turn)", "ideal transformer n = 2*pi/lead [rad/m]",
                "Ideal ball screw: w = 2*pi/lead * v, F = 2*pi/lead * T.", _grounded_transducer),
    _transducer("rack", (Port("rack", T), Port("pinion", R)), "radius", "m",
                "pinion pitch radius", "ideal transformer n = 1/radius [rad/m]",
                "Ideal rack and pinion: w = v/radius.", _grounded_transducer),
    Component("transformer", (Port("p1", "electrical"), Port("n1", "electrical"),
                              Port("p2", "electrical"), Port("n2", "electrical")),
              (Param("n", "1", None, 0, lo_open=True, doc="voltage ratio v2/v1"),),
              keyword="transformer", analog="ideal transformer",
              doc="Ideal electrical transformer: v2 = n*v1, i1 = -n*i2.", stamp=_etransformer),
)
