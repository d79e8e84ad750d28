"""The elaborated circuit: a flat list of components with numeric SI parameters, node domains,
analyses and output requests.  Everything downstream (analogies, solvers, writer) reads this.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import Loc

GROUND = "0"
TRI_ROUND = 0.05   # default rounded fraction of the period of TRI(...) (see Waveform)


@dataclass
class Waveform:
    """A source value as a function of time.

    kind: ``dc`` (args: value), ``sin`` (vo va freq td theta phase[deg]), ``pulse``
    (v1 v2 td tr tf pw per), ``pwl`` (times/values in ``t``/``y``; ``repeat`` = ngspice ``r=``
    time, or None), ``exp`` (v1 v2 td1 tau1 td2 tau2), ``table`` (samples from a CSV column in
    ``t``/``y``, linear interpolation, held constant outside), ``tri`` (xo xa freq td round
    phase[deg]: a triangle-wave displacement with rounded reversals, below).
    ``derivative``: the source supplies d/dt of the described signal (a displacement column
    driving a velocity source).  ``dc`` is the value used by ``.op`` (SPICE: the DC value, or the
    waveform at t = 0).

    ``tri``: x(t) = xo + xa*g(freq*(t - td) + phase/360), g of period 1.  Its velocity is a
    square wave of amplitude V whose reversals are half-cosine transitions of duration
    tau = round/freq centred on the extremes (v = -V*cos(pi*(t - t0)/tau) from -V to +V), with
    V = 2*xa / (T/2 - tau + 2*tau/pi), T = 1/freq, so that the extremes are exactly xo +/- xa.
    Phase 0: g(0) = 0 in the middle of a +V plateau (x = xo, going up, like SIN), maxima at
    T/4 + k*T, minima at 3T/4 + k*T.  Before td the value is the one at td (xo for phase 0) and
    its derivatives are 0.  0 < round <= 0.5; round = 0.5 leaves no plateau and is exactly
    SIN(xo xa freq td 0 phase); round -> 0 tends to the ideal triangle (V -> 4*xa*freq).
    Elaborated args are always all 6 (round defaults to ``TRI_ROUND``).
    """

    kind: str = "dc"
    args: tuple[float, ...] = (0.0,)
    t: np.ndarray | None = None
    y: np.ndarray | None = None
    repeat: float | None = None
    derivative: bool = False
    dc: float | None = None
    origin: str | None = None   # text of the CSV reference for the writer, e.g. file + column
    scale: float = 1.0
    # False: the samples of a table are a smooth signal (a filtered measurement), not corners:
    # the integrator steps across them under its error control instead of landing on each one
    smooth: bool = False

    def key(self) -> tuple:
        """Structural identity (what the compiled kernels depend on): the kind only."""
        return (self.kind, self.derivative)

    def __eq__(self, other: object) -> bool:
        """Field-by-field equality, comparing the ``t``/``y`` arrays element-wise."""
        if not isinstance(other, Waveform):
            return NotImplemented

        def arr(a: np.ndarray | None, b: np.ndarray | None) -> bool:
            if a is None or b is None:
                return a is None and b is None
            return bool(np.array_equal(np.asarray(a), np.asarray(b)))

        return (self.kind, self.args, self.repeat, self.derivative, self.dc, self.origin,
                self.scale) == (other.kind, other.args, other.repeat, other.derivative,
                                other.dc, other.origin, other.scale) \
            and arr(self.t, other.t) and arr(self.y, other.y)


@dataclass
class Element:
    """One component instance after elaboration (subcircuits flattened).

    name: hierarchical name, ``X1.R2`` for an element inside instance X1.
    kind: library component key (``resistor``, ``mass``, ``pmsg``...).
    nodes: node names in the component's port order (``0`` is the reference node).
    params: SI values by the component's parameter names.
    waveform: for sources.
    refs: names of controlling elements (F/H sources).
    expr: behavioural expression text (B sources, E/G VALUE=).
    """

    name: str
    kind: str
    nodes: tuple[str, ...]
    params: dict[str, float] = field(default_factory=dict)
    waveform: Waveform | None = None
    refs: tuple[str, ...] = ()
    expr: str | None = None
    model: str | None = None
    loc: Loc | None = None
    letter: str | None = None     # SPICE letter the user wrote (R, C, ...) or None for X-lines


@dataclass
class Analysis:
    """``kind`` in {"tran", "op", "dc"}; ``args`` holds tstep, tstop, tstart, tmax, uic for tran,
    and source, start, stop, step for dc."""

    kind: str
    args: dict[str, Any]
    loc: Loc | None = None


@dataclass
class Measure:
    """A ``.meas tran`` request, fields as written (see netlist docs)."""

    name: str
    func: str                 # avg rms min max pp integ find when
    expr: str | None = None   # probe or expression measured (FIND expr / AVG expr)
    frm: float | None = None
    to: float | None = None
    at: float | None = None
    when_lhs: str | None = None
    when_rhs: str | None = None
    cross: str | None = None  # "rise" | "fall" | "cross"
    cross_n: int | str = 1    # number or "last"
    loc: Loc | None = None
    # where FROM=, TO=, AT= were written (keys "from", "to", "at"), for messages
    locs: dict[str, Loc] = field(default_factory=dict, compare=False)


@dataclass
class Circuit:
    title: str = ""
    elements: dict[str, Element] = field(default_factory=dict)
    node_domains: dict[str, str] = field(default_factory=dict)
    analyses: list[Analysis] = field(default_factory=list)
    options: dict[str, Any] = field(default_factory=dict)
    probes: list[str] = field(default_factory=list)
    measures: list[Measure] = field(default_factory=list)
    ic: dict[str, float] = field(default_factory=dict)        # node -> across value
    params: dict[str, float] = field(default_factory=dict)    # top-level .param values
    models: dict[str, dict[str, Any]] = field(default_factory=dict)
    source: str = "<netlist>"
    # node (lower case, as used everywhere above) -> spelling of its first appearance, for
    # messages and the writer; nodes missing here are spelled as their key
    node_names: dict[str, str] = field(default_factory=dict)
    # Where things were written, for messages about them that come after elaboration (a run
    # that cannot start): each probe of ``probes`` (first request), each ``options`` key, and
    # the top-level ``.end`` card (None when the deck has none).
    probe_locs: dict[str, Loc] = field(default_factory=dict, compare=False)
    option_locs: dict[str, Loc] = field(default_factory=dict, compare=False)
    end_loc: Loc | None = field(default=None, compare=False)

    @property
    def nodes(self) -> list[str]:
        seen: dict[str, None] = {}
        for el in self.elements.values():
            for n in el.nodes:
                seen.setdefault(n, None)
        return list(seen)

    def add(self, el: Element) -> None:
        self.elements[el.name] = el

    def find(self, name: str) -> Element | None:
        """The element called ``name``, compared case-insensitively."""
        el = self.elements.get(name)
        if el is not None:
            return el
        low = name.lower()
        return next((e for k, e in self.elements.items() if k.lower() == low), None)
