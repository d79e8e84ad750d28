"""SI units: parse unit expressions (``N*m*s/rad``, ``kg*m^2``, ``MN/m``) into a scale and a
dimension, and compare dimensions.

Dimensions are exponent vectors over (kg, m, s, A, K).  Radians are dimensionless in SI and are
not tracked (``N*m*s/rad`` and ``N*m*s`` are the same dimension); ``deg``, ``rev`` and ``rpm``
carry their conversion factor to radians.  Prefixes are SI and case-sensitive (``M`` = mega,
``m`` = milli), unlike SPICE scale suffixes.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from math import pi

Dim = tuple[int, int, int, int, int]  # kg, m, s, A, K
DIMLESS: Dim = (0, 0, 0, 0, 0)


def _d(kg=0, m=0, s=0, A=0, K=0) -> Dim:
    return (kg, m, s, A, K)


# symbol -> (scale to SI, dimension)
BASE_UNITS: dict[str, tuple[float, Dim]] = {
    "g": (1e-3, _d(kg=1)),
    "t": (1e3, _d(kg=1)),  # tonne; only with no prefix (see _PREFIXABLE)
    "m": (1.0, _d(m=1)),
    "s": (1.0, _d(s=1)),
    "min": (60.0, _d(s=1)),
    "A": (1.0, _d(A=1)),
    "K": (1.0, _d(K=1)),
    "rad": (1.0, DIMLESS),
    "deg": (pi / 180.0, DIMLESS),
    "rev": (2 * pi, DIMLESS),
    "rpm": (2 * pi / 60.0, _d(s=-1)),
    "Hz": (1.0, _d(s=-1)),
    "N": (1.0, _d(kg=1, m=1, s=-2)),
    "J": (1.0, _d(kg=1, m=2, s=-2)),
    "W": (1.0, _d(kg=1, m=2, s=-3)),
    "Pa": (1.0, _d(kg=1, m=-1, s=-2)),
    "C": (1.0, _d(s=1, A=1)),
    "V": (1.0, _d(kg=1, m=2, s=-3, A=-1)),
    "ohm": (1.0, _d(kg=1, m=2, s=-3, A=-2)),
    "Ohm": (1.0, _d(kg=1, m=2, s=-3, A=-2)),
    "S": (1.0, _d(kg=-1, m=-2, s=3, A=2)),
    "F": (1.0, _d(kg=-1, m=-2, s=4, A=2)),
    "H": (1.0, _d(kg=1, m=2, s=-2, A=-2)),
    "Wb": (1.0, _d(kg=1, m=2, s=-2, A=-1)),
    "T": (1.0, _d(kg=1, s=-2, A=-1)),
    "Ah": (3600.0, _d(s=1, A=1)),
}
_NOT_PREFIXABLE = {"t", "min", "deg", "rev", "rpm", "rad"}
PREFIXES: dict[str, float] = {
    "T": 1e12, "G": 1e9, "M": 1e6, "k": 1e3, "c": 1e-2, "m": 1e-3,
    "u": 1e-6, "\u00b5": 1e-6, "n": 1e-9, "p": 1e-12, "f": 1e-15,
}

_FACTOR = re.compile(r"([A-Za-z\u00b5]+)(?:\^(-?\d+))?")


@dataclass(frozen=True)
class Unit:
    """A parsed unit expression: value_in_SI = number * scale."""

    text: str
    scale: float
    dim: Dim

    def same_dim(self, other: "Unit") -> bool:
        return self.dim == other.dim


def _symbol(sym: str) -> tuple[float, Dim] | None:
    if sym in BASE_UNITS:
        return BASE_UNITS[sym]
    for plen in (1,):
        pre, rest = sym[:plen], sym[plen:]
        if pre in PREFIXES and rest in BASE_UNITS and rest not in _NOT_PREFIXABLE:
            scale, dim = BASE_UNITS[rest]
            return PREFIXES[pre] * scale, dim
    return None


def parse_unit(text: str) -> Unit | None:
    """Parse ``text`` as a unit expression, or return None if it is not one.

    Grammar: factor (('*'|'.'|'/') factor)*, factor = symbol ['^' int].  Everything after a
    '/' is in the denominator (``N*m*s/rad`` = N m s rad^-1; ``m/s^2`` = m s^-2;
    ``kg/m/s`` = kg m^-1 s^-1).
    """
    if not text:
        return None
    if text == "1":
        return Unit(text, 1.0, DIMLESS)
    pos, sign, scale = 0, 1, 1.0
    dim = [0, 0, 0, 0, 0]
    expect_factor = True
    while pos < len(text):
        if expect_factor:
            m = _FACTOR.match(text, pos)
            if not m:
                return None
            found = _symbol(m.group(1))
            if found is None:
                return None
            exp = int(m.group(2)) if m.group(2) else 1
            s, d = found
            scale *= s ** (sign * exp)
            for i in range(5):
                dim[i] += sign * exp * d[i]
            pos = m.end()
            expect_factor = False
        else:
            ch = text[pos]
            if ch in "*.":
                pass
            elif ch == "/":
                sign = -1
            else:
                return None
            pos += 1
            expect_factor = True
    if expect_factor:
        return None
    return Unit(text, scale, tuple(dim))  # type: ignore[arg-type]


def unit(text: str) -> Unit:
    """Parse a unit expression that is known to be valid (library definitions)."""
    u = parse_unit(text)
    if u is None:
        raise ValueError(f"not a unit expression: {text!r}")
    return u


def format_dim(dim: Dim) -> str:
    """A readable name of a dimension in base units, e.g. ``kg*m/s^2``."""
    names = ("kg", "m", "s", "A", "K")
    num = [f"{n}^{e}" if e != 1 else n for n, e in zip(names, dim) if e > 0]
    den = [f"{n}^{-e}" if e != -1 else n for n, e in zip(names, dim) if e < 0]
    if not num and not den:
        return "1"
    return ("*".join(num) or "1") + ("/" + "/".join(den) if den else "")
