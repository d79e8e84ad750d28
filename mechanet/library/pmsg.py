"""Three-phase permanent-magnet synchronous generator (the paper's eqs. 1-3).

Ports: shaft (rotational, stator on node 0), terminals a, b, c and neutral n (electrical).
States: mechanical rotor angle theta_m [rad] and the three winding currents [A], each flowing out
of its terminal into the external circuit.

    theta_e = p*theta_m + theta0
    E_k = Ke*w*sin(theta_e - phi_k),  phi = (0, 2*pi/3, -2*pi/3)
    v_k - v_n = E_k - Ri*i_k - Li*di_k/dt
    T_e = Kt*sum_k i_k*sin(theta_e - phi_k)   (load torque on the shaft)

Shaft inertia and bearing friction (J_ge, b_ge of eq. 1) are separate inertia/damper elements.
With Ke = Kt the conversion is lossless; otherwise the difference appears in the energy report as
a non-conservative "conversion" term rather than being hidden.
"""
from __future__ import annotations

from math import pi

import sympy as sp

from .base import Component, Param, Port

PHASES = (0.0, 2 * pi / 3, -2 * pi / 3)


def _pmsg(el, b):
    w = b.v(0)
    theta = b.integrator("theta", w)
    th_e = b.p("p") * theta + b.p("theta0")
    ke, kt, ri, li = b.p("ke"), b.p("kt"), b.p("ri"), b.p("li")
    torque = 0
    conv = 0
    for k, phase in enumerate(PHASES):
        i = b.unknown(f"i{'abc'[k]}", differential=(li != 0), unit="A")
        s = sp.sin(th_e - phase)
        emf = ke * w * s
        vk = b.v(1 + k) - b.v(4)
        b.eq(li * b.d(i) + ri * i + vk - emf)
        b.flow(4, 1 + k, i)  # out of terminal k into the circuit, back in at the neutral
        b.loss(ri * i * i)
        b.store(li * i * i / 2)
        b.output(f"e{'abc'[k]}", emf, "V")
        b.output(f"i{'abc'[k]}", i, "A")
        torque += kt * i * s
        conv += (kt - ke) * w * i * s
    b.flow(0, "0", torque)
    b.through(torque)
    b.output("theta", theta, "rad")
    b.output("te", torque, "N*m")
    b.output("pem", torque * w, "W")     # electromagnetic (converted) power
    b.loss(conv, label="conversion")


PMSG = (
    Component("pmsg", (Port("shaft", "rotational"), Port("a", "electrical"),
                       Port("b", "electrical"), Port("c", "electrical"),
                       Port("n", "electrical")),
              (Param("ke", "V*s/rad", 0.11, 0, lo_open=True, doc="EMF constant (phase peak)"),
               Param("kt", "N*m/A", 0.11, 0, lo_open=True, doc="torque constant"),
               Param("ri", "ohm", 6.89, 0, doc="phase winding resistance"),
               Param("li", "H", 5.85e-3, 0, doc="phase winding inductance"),
               Param("p", "1", 8, 1, doc="pole pairs", structural=True),
               Param("theta0", "rad", 0.0, doc="electrical angle at theta_m = 0")),
              keyword="pmsg", analog="three EMF sources Ke*w*sin(theta_e - phi) with Ri, Li; "
              "shaft load torque Kt*sum(i*sin)",
              doc=__doc__, stamp=_pmsg,
              outputs=(("ea", "V"), ("eb", "V"), ("ec", "V"), ("ia", "A"), ("ib", "A"),
                       ("ic", "A"), ("theta", "rad"), ("te", "N*m"), ("pem", "W"))),
)
