"""The mobility analogy (the paper's Table 1) as data: each mechanical quantity, its electrical
analog, and how the analog's value follows from the mechanical one."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Analog:
    mechanical: str      # mechanical element kind
    quantity: str        # mechanical parameter name
    electrical: str      # SPICE element letter of the analog
    relation: str        # how the analog value is computed, as text
    invert: bool         # analog value = 1/quantity (damping -> R, stiffness -> L)


MOBILITY: dict[str, Analog] = {
    "mass": Analog("mass", "m", "C", "C = m", False),
    "inertia": Analog("inertia", "J", "C", "C = J", False),
    "spring": Analog("spring", "k", "L", "L = 1/k", True),
    "damper": Analog("damper", "b", "R", "R = 1/b", True),
    "force": Analog("force", "F", "I", "I = F", False),
    "torque": Analog("torque", "T", "I", "I = T", False),
    "velocity": Analog("velocity", "v", "V", "V = v", False),
    "speed": Analog("speed", "w", "V", "V = w", False),
    "position": Analog("position", "x", "V", "V = dx/dt", False),
    "angle": Analog("angle", "phi", "V", "V = dphi/dt", False),
    "clutch": Analog("clutch", "-", "D", "ideal diode (anode = driving side)", False),
    "coulomb": Analog("coulomb", "fc", "I", "I = fc*sgn(v), stuck when v = 0 and |I| <= fs",
                      False),
    "gear": Analog("gear", "ratio", "transformer", "v2 = n*v1, i1 = -n*i2", False),
    "lever": Analog("lever", "ratio", "transformer", "v2 = n*v1, i1 = -n*i2", False),
    "screw": Analog("screw", "lead", "transformer", "n = 2*pi/lead (rad/m)", False),
    "rack": Analog("rack", "radius", "transformer", "n = 1/radius (rad/m)", False),
}

# Reverse reading: what an electrical primitive means on a mechanical node.
ELECTRICAL_ON_MECHANICAL = {
    ("C", "translational"): "mass [kg]",
    ("C", "rotational"): "inertia [kg*m^2]",
    ("L", "translational"): "compliance 1/k [m/N]",
    ("L", "rotational"): "compliance 1/k [rad/(N*m)]",
    ("R", "translational"): "mobility 1/b [m/(N*s)]",
    ("R", "rotational"): "mobility 1/b [rad/(N*m*s)]",
    ("V", "translational"): "velocity source [m/s]",
    ("V", "rotational"): "speed source [rad/s]",
    ("I", "translational"): "force source [N]",
    ("I", "rotational"): "torque source [N*m]",
    ("D", "translational"): "one-way clutch",
    ("D", "rotational"): "one-way clutch",
}


def analog_of(kind: str) -> Analog | None:
    return MOBILITY.get(kind)
