"""Simulation results: named signals with units, the energy report, events and statistics."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

# Probe aliases a user may write, by domain: SPICE's v()/i() work everywhere.
_ACROSS_ALIASES = {"v", "vel", "w", "omega", "V"}
_INTEGRAL_ALIASES = {"x": "pos", "pos": "pos", "ang": "ang", "theta": "ang", "phi": "ang"}
_THROUGH_ALIASES = {"i", "f", "t", "force", "torque"}


@dataclass
class EnergyTerm:
    element: str
    kind: str        # supply | loss | store
    label: str
    joules: float    # integrated work / dissipation, or change of stored energy


#: Energies below this (J) are rounding noise of the integration for any circuit mechanet is
#: meant for (a MEMS harvester's cycle carries nanojoules); the balance is judged absolutely
#: below it.
ENERGY_FLOOR = 1e-12


@dataclass
class EnergyReport:
    """Energy balance: supplied = dissipated + change of stored (+ switching impacts).

    Every term is integrated (or evaluated at both ends, for stored energy) on its own; the
    residual is what is left over, never used to compute a term."""

    terms: list[EnergyTerm]
    impact: float = 0.0  # energy lost in impulsive re-initialisations at switching events, J

    @property
    def supplied(self) -> float:
        return sum(t.joules for t in self.terms if t.kind == "supply")

    @property
    def dissipated(self) -> float:
        return sum(t.joules for t in self.terms if t.kind == "loss")

    @property
    def stored(self) -> float:
        return sum(t.joules for t in self.terms if t.kind == "store")

    @property
    def residual(self) -> float:
        return self.supplied - self.dissipated - self.stored - self.impact

    @property
    def scale(self) -> float:
        """The energy the balance is judged against, J: the larger of the supplied energy,
        the dissipated plus stored energy, and ENERGY_FLOOR."""
        return max(abs(self.supplied), self.dissipated + abs(self.stored), ENERGY_FLOOR)

    @property
    def negligible(self) -> bool:
        """True when less than ENERGY_FLOOR was exchanged: the terms are rounding noise and a
        relative error of them means nothing."""
        return self.scale <= ENERGY_FLOOR

    @property
    def relative_error(self) -> float:
        """|residual| / scale (scale never below ENERGY_FLOOR, so 1e-19 J of rounding noise
        in a circuit where nothing happens is not a 100 % error)."""
        return abs(self.residual) / self.scale

    def balance_text(self) -> str:
        """'balance error 0.0012 %', or the absolute residual when nothing was exchanged."""
        if self.negligible:
            return (f"balance error {self.residual:.3g} J (less than {ENERGY_FLOOR:g} J "
                    "exchanged: no relative error)")
        return f"balance error {100 * self.relative_error:.3g} %"

    def table(self) -> str:
        lines = [f"{'element':<24} {'term':<10} {'label':<12} {'energy [J]':>14}"]
        for t in self.terms:
            lines.append(f"{t.element:<24} {t.kind:<10} {t.label:<12} {t.joules:>14.6g}")
        if self.impact:
            lines.append(f"{'(switching impacts)':<24} {'loss':<10} {'impact':<12} "
                         f"{self.impact:>14.6g}")
        lines.append(f"supplied {self.supplied:.6g} J = dissipated {self.dissipated:.6g} J + "
                     f"stored {self.stored:.6g} J + residual {self.residual:.3g} J "
                     f"({self.balance_text()})")
        return "\n".join(lines)


@dataclass
class Event:
    time: float
    element: str
    before: str
    after: str


# How the canonical (lower-case) probe functions are written for the user: the domain names
# of the README (V(n), I(el); vel(n), pos(n), F(el); w(n), ang(n), T(el)).
_SHOWN_FUNC = {"v": "V", "i": "I", "f": "F", "t": "T", "vel": "vel", "pos": "pos", "w": "w",
               "ang": "ang"}
_NODE_FUNCS = {"v", "vel", "pos", "w", "ang"}


def display_name(name: str, node_names: Mapping[str, str],
                 element_names: Mapping[str, str]) -> str:
    """``name`` (a canonical signal name such as ``f(xk)`` or ``v(a,b)``) as the user wrote
    its parts: the domain's function name (``F``, ``V``, ``vel``...; a component's own output
    such as ``va`` as it is) and the netlist's spelling of the node or element (``Xk``).
    ``node_names``/``element_names`` map lower-case names to that spelling; names missing
    from them are kept."""
    if "(" not in name or not name.endswith(")"):
        return name
    fn, inner = name[:-1].split("(", 1)
    low = fn.lower()
    names = node_names if low in _NODE_FUNCS else element_names
    args = ",".join(names.get(a.lower(), a) for a in inner.split(","))
    return f"{_SHOWN_FUNC.get(low, fn)}({args})"


@dataclass
class Result:
    """Waveforms of one analysis.  ``result["vel(nut)"]`` returns a numpy array; names are
    case-insensitive and SPICE's ``v(node)`` / ``i(element)`` work in every domain."""

    analysis: str
    t: np.ndarray
    signals: dict[str, np.ndarray]
    units: dict[str, str]
    energy: EnergyReport | None = None
    events: list[Event] = field(default_factory=list)
    stats: dict[str, float] = field(default_factory=dict)
    node_domains: dict[str, str] = field(default_factory=dict)
    sweep: np.ndarray | None = None   # .dc: swept values (t holds them too)

    def _key(self, name: str) -> str:
        """The stored name of signal ``name``: compared case-insensitively (the stored names
        may carry the netlist's spelling, ``F(Xk)``), with SPICE's aliases."""
        key = name.strip().lower().replace(" ", "")
        if key in self.signals:
            return key
        lower = {k.lower(): k for k in self.signals}
        if key in lower:
            return lower[key]
        if "(" in key and key.endswith(")"):
            fn, arg = key[:-1].split("(", 1)
            for low, cand in lower.items():
                cfn, carg = low[:-1].split("(", 1) if "(" in low else (low, "")
                if carg != arg:
                    continue
                if fn in _ACROSS_ALIASES and cfn in ("v", "vel", "w"):
                    return cand
                if fn in _INTEGRAL_ALIASES and cfn == _INTEGRAL_ALIASES[fn]:
                    return cand
                if fn in _THROUGH_ALIASES and cfn in ("i", "f", "t"):
                    return cand
        raise KeyError(name)

    def __contains__(self, name: str) -> bool:
        try:
            self._key(name)
            return True
        except KeyError:
            return False

    def __getitem__(self, name: str) -> np.ndarray:
        if name.lower() in ("time", "t"):
            return self.t
        return self.signals[self._key(name)]

    def unit(self, name: str) -> str:
        if name.lower() in ("time", "t"):
            return "s"
        return self.units[self._key(name)]

    def resolve(self, name: str) -> str:
        """Canonical signal name for a probe as the user wrote it."""
        return self._key(name)

    def select(self, probes: list[str] | None) -> list[str]:
        """Canonical names of the probes (all signals for None), each once, in order; an
        unknown probe is an InputError that lists known signals."""
        if probes is None:
            return list(self.signals)
        out: list[str] = []
        for p in probes:
            try:
                name = self.resolve(p)
            except KeyError:
                from ..errors import InputError

                raise InputError(f"unknown signal '{p}'",
                                 hint="known: " + ", ".join(sorted(self.names)[:16])) from None
            if name not in out:
                out.append(name)
        return out

    @property
    def names(self) -> list[str]:
        return list(self.signals)

    def respell(self, spelling: Callable[[str], str]) -> None:
        """Store every signal (and its unit) under ``spelling(name)``, e.g. the netlist's
        spelling of its node or element (:func:`display_name`).  Lookups stay
        case-insensitive, so ``result["f(xk)"]`` still finds ``F(Xk)``; the CSV header and
        plot legends show the new names."""
        self.signals = {spelling(k): v for k, v in self.signals.items()}
        self.units = {spelling(k): u for k, u in self.units.items()}

    def at(self, name: str, time: float) -> float:
        return float(np.interp(time, self.t, self[name]))
