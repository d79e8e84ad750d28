"""Declarative component definitions.

A component is data: ports with domains, parameters with units and bounds, whether it takes a
source waveform, and a ``stamp`` function that writes its equations through the equation
builder (``mechanet.solvers.mna.Builder``).  Adding a physical effect means adding one
component here; the solver is never touched.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from math import inf
from typing import Callable

from ..units import Unit, unit


@dataclass(frozen=True)
class Port:
    """name: as documented; domain: electrical | translational | rotational | any | mechanical;
    default: node used when the port is left out (``0`` for a mechanical reference), or None
    when the port is required."""

    name: str
    domain: str
    default: str | None = None


@dataclass(frozen=True)
class Param:
    """A parameter in SI units.

    unit: a unit expression, or a dict from node domain to unit for components whose ports take
    the domain of their node (``C`` is F, kg or kg*m^2).  default None = required.
    lo/hi: closed bounds unless lo_open/hi_open; nonzero: 0 is excluded (a gear ratio may be
    negative, for a reversing mesh, but not 0).  structural: changes the equations' structure
    (e.g. pole pairs), so it is a compile-time constant rather than a runtime argument.
    """

    name: str
    unit: str | dict[str, str]
    default: float | None = None
    lo: float = -inf
    hi: float = inf
    lo_open: bool = False
    hi_open: bool = False
    doc: str = ""
    structural: bool = False
    aliases: tuple[str, ...] = ()
    nonzero: bool = False

    def unit_for(self, dom: str | None) -> Unit:
        if isinstance(self.unit, str):
            return unit(self.unit)
        return unit(self.unit[dom or "electrical"])

    def unit_text(self, dom: str | None) -> str:
        return self.unit if isinstance(self.unit, str) else self.unit[dom or "electrical"]

    def check(self, value: float) -> str | None:
        """Return a description of the violated bound, or None if ``value`` is in range."""
        if (value < self.lo) or (self.lo_open and value == self.lo):
            return f"must be {'>' if self.lo_open else '>='} {self.lo:g}"
        if (value > self.hi) or (self.hi_open and value == self.hi):
            return f"must be {'<' if self.hi_open else '<='} {self.hi:g}"
        if self.nonzero and value == 0:
            return "must not be 0"
        return None


@dataclass(frozen=True)
class Component:
    """A library component.

    key: unique identifier (``mass``).  keyword: name used on ``X`` lines (``Xm1 nut mass
    m=20kg``), or None for SPICE primitives.  letter: SPICE element letter for primitives.
    source: takes a waveform (DC/SIN/PULSE/PWL/EXP/CSV) after its nodes.
    analog: the mobility-analogy reading (for ``mechanet analog``).
    """

    key: str
    ports: tuple[Port, ...]
    params: tuple[Param, ...] = ()
    keyword: str | None = None
    letter: str | None = None
    source: bool = False
    analog: str = ""
    doc: str = ""
    stamp: Callable | None = field(default=None, compare=False, repr=False)
    # named internal signals the stamp declares with ``b.output`` (probed as ``name(el)``),
    # with their units
    outputs: tuple[tuple[str, str], ...] = ()

    def param(self, name: str) -> Param | None:
        lname = name.lower()
        for p in self.params:
            if p.name.lower() == lname or lname in (a.lower() for a in p.aliases):
                return p
        return None

    @property
    def min_ports(self) -> int:
        return sum(1 for p in self.ports if p.default is None)

    @property
    def domain_of_value(self) -> int:
        """Index of the port whose node domain selects unit dicts (the first port)."""
        return 0
