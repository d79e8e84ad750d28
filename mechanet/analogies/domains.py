"""Domains: what the across and through variables of a node are called, and their units.

Across variables are potentials relative to the shared reference node ``0`` (electrical ground,
the inertial frame, the fixed housing).  In the mobility analogy the mechanical across variable is
a velocity and the through variable a force, so Kirchhoff's current law is d'Alembert's force
balance at a node.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Domain:
    """A physical domain of a node.

    ``across``/``through`` are the probe names a user reads (``vel(n)``, ``F(el)``); the
    ``integral`` of the across variable is the displacement or angle where it means something.
    """

    name: str
    across: str
    across_unit: str
    through: str
    through_unit: str
    integral: str | None
    integral_unit: str | None
    across_long: str
    through_long: str


ELECTRICAL = Domain("electrical", "V", "V", "I", "A", None, None, "voltage", "current")
TRANSLATIONAL = Domain("translational", "vel", "m/s", "F", "N", "pos", "m", "velocity", "force")
ROTATIONAL = Domain("rotational", "w", "rad/s", "T", "N*m", "ang", "rad", "angular speed",
                    "torque")

DOMAINS: dict[str, Domain] = {d.name: d for d in (ELECTRICAL, TRANSLATIONAL, ROTATIONAL)}

# Port domain classes a component may declare.  "any" ports take the domain of their node (the
# electrical primitives R, L, C, V, I... used as analogs); "mechanical" ports take either
# mechanical domain but never electrical.
PORT_CLASSES = {"electrical", "translational", "rotational", "any", "mechanical"}


def domain(name: str) -> Domain:
    return DOMAINS[name]


def admits(port_class: str, dom: str) -> bool:
    """Whether a port of class ``port_class`` may sit on a node of domain ``dom``."""
    if port_class == "any":
        return True
    if port_class == "mechanical":
        return dom in ("translational", "rotational")
    return port_class == dom
