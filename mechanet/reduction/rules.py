"""Netlist-to-netlist model reduction by general graph rules, with symbolic formulas.

Works on a flat :class:`~mechanet.netlist.circuit.Circuit` and returns a new one (write it with
:func:`mechanet.netlist.writer.write`).  The rules, applied until nothing changes:

1. **Rigid groups.**  Nodes joined by grounded ideal transducers (gear, lever, screw, rack) turn
   together: every node of a group has the across variable ``r(node) * v(ref)``.  Ratio
   convention: a transducer a -> b with speed ratio n (``v_b = n*v_a``) gives ``r_b = n*r_a``;
   the through variables obey ``T_a = n*T_b`` (power is conserved).  A loop of transducers
   with inconsistent ratios locks the group (an input error); a consistent one is redundant.
2. **Reflection.**  A one-port element between group nodes (or a group node and node 0) with
   relative ratio ``q = r(a) - r(b)`` is moved onto the reference node: damping, inertia, mass
   and stiffness are multiplied by ``q**2``, a Coulomb force by ``|q|`` (the reflected element
   dissipates or stores the same power at the same motion).  In the mobility analogy: R/q^2,
   C*q^2, L/q^2, I*|q|.
3. **Collapse.**  The group's transducers are replaced by one transducer from the reference
   node to each other boundary node (a node that also touches the rest of the circuit), with
   the product of the ratios along the chain; interior nodes disappear.
4. **Parallel and series merging** of like one-ports (dampers add in parallel, combine as
   b1*b2/(b1+b2) in series; Coulomb forces on the same motion add; and so on).
5. **Dropping inertias.**  Each remaining mass or inertia is reflected onto a common node
   through the transducers, treating the other two-node couplings (clutches, springs) as
   rigid; those whose share of the dominant reflected inertia is below ``inertia_share`` are
   removed, each reported with its share.

Switched elements (clutches, diodes), sources, the generator and any element named in
``keep`` are left as they are; their nodes bound the groups.  The reference node of a group is
its boundary node closest (in elements) to a switched element, so that lumped parameters sit
on the shafts where a one-way clutch engages (the paper's Fig. 5 reading); ties go to the node
that appears first in the netlist.
"""
from __future__ import annotations

import math
import re
import warnings
from collections import deque
from dataclasses import dataclass, field

import sympy as sp

from ..errors import InputError, InputWarning
from ..library.mechanical import TRANSDUCER_RATIO
from ..netlist.circuit import GROUND, Circuit, Element

ONE_PORTS = {"damper", "spring", "coulomb", "mass", "inertia", "resistor", "capacitor",
             "inductor"}
SWITCHED = {"clutch", "diode", "sdiode"}
MECH = {"translational", "rotational"}
# value parameter of each one-port kind, and its unit per domain (for reports)
VALUE = {"damper": "b", "spring": "k", "coulomb": "fc", "mass": "m", "inertia": "j",
         "resistor": "r", "capacitor": "c", "inductor": "l"}
UNITS = {("damper", "translational"): "N*s/m", ("damper", "rotational"): "N*m*s/rad",
         ("spring", "translational"): "N/m", ("spring", "rotational"): "N*m/rad",
         ("coulomb", "translational"): "N", ("coulomb", "rotational"): "N*m",
         ("mass", "translational"): "kg", ("inertia", "rotational"): "kg*m^2",
         ("resistor", "electrical"): "ohm", ("capacitor", "electrical"): "F",
         ("inductor", "electrical"): "H"}
SHORT = {"damper": "b", "spring": "k", "coulomb": "fc", "mass": "m", "inertia": "j",
         "resistor": "r", "capacitor": "c", "inductor": "l"}


@dataclass
class Item:
    """A one-port being reduced: value (and static friction for Coulomb) as sympy expressions
    of the original parameters, the original elements it stands for."""

    name: str
    kind: str
    nodes: tuple[str, str]          # (a, b), b may be node 0
    value: sp.Expr
    fs: sp.Expr | None = None
    origin: tuple[str, ...] = ()
    changed: bool = False


@dataclass
class Lumped:
    """A parameter of the reduced netlist derived from the original ones."""

    element: str
    param: str
    formula: sp.Expr
    value: float
    unit: str
    origin: tuple[str, ...]
    analog: str = ""

    def text(self) -> str:
        unit = "" if self.unit in ("", "1") else " " + self.unit
        return f"{self.element}.{self.param} = {sp.sstr(self.formula)} = {self.value:.6g}{unit}"


@dataclass
class Reduction:
    """Result of :func:`reduce_circuit`."""

    circuit: Circuit
    steps: list[str] = field(default_factory=list)
    lumped: list[Lumped] = field(default_factory=list)
    dropped: list[tuple[str, float]] = field(default_factory=list)   # (element, share)
    warnings: list[str] = field(default_factory=list)
    symbols: dict[sp.Symbol, float] = field(default_factory=dict)

    def latex(self) -> list[str]:
        names = {s: _latex_name(s.name) for s in self.symbols}
        return [f"{_latex_name(l.element + '.' + l.param)} = "
                f"{sp.latex(l.formula, symbol_names=names)}" for l in self.lumped]


def _latex_name(name: str) -> str:
    el, _, prm = name.rpartition(".")
    return prm + r"_{\mathrm{" + el.replace("_", r"\_") + "}}"


class _Reducer:
    def __init__(self, circuit: Circuit, keep: set[str], inertia_share: float):
        self.c = circuit
        self.keep = {k.lower() for k in keep}
        unknown = self.keep - {n.lower() for n in circuit.elements}
        if unknown:
            raise InputError("--keep names no element of the circuit: " + ", ".join(
                sorted(unknown)), hint="element names are hierarchical: Xh.Xgr_b")
        self.share = inertia_share
        self.steps: list[str] = []
        self.symbols: dict[sp.Symbol, float] = {}
        self._subs: dict[sp.Symbol, sp.Float] = {}
        self.items: dict[str, Item] = {}
        self.fixed: dict[str, Element] = {}
        self.dom = dict(circuit.node_domains)
        self.order = {n: k for k, n in enumerate(circuit.nodes)}
        self.taken = {n.lower() for n in circuit.elements}
        self.dropped: list[tuple[str, float]] = []
        self.warnings: list[str] = []
        self.new_transducers: list[Element] = []
        self._formula: dict[str, tuple[str, sp.Expr, tuple[str, ...]]] = {}

    # -- symbols ------------------------------------------------------------------------------
    def sym(self, el: Element, pname: str) -> sp.Expr:
        from ..library import get

        spec = get(el.kind).param(pname)
        value = el.params.get(spec.name, spec.default)
        if value is None or (isinstance(value, float) and math.isnan(value)):
            raise KeyError(pname)
        s = sp.Symbol(f"{el.name}.{spec.name}", positive=value > 0)
        self.symbols[s] = float(value)
        self._subs[s] = sp.Float(float(value), 17)
        return s

    def num(self, e: sp.Expr) -> float:
        return float(sp.sympify(e).xreplace(self._subs).evalf())

    # -- entry --------------------------------------------------------------------------------
    def run(self) -> Reduction:
        self._split()
        self._groups()
        for _ in range(50):
            if not (self._parallel() | self._series()):
                break
        self._drop_inertias()
        for _ in range(50):
            if not (self._parallel() | self._series()):
                break
        return self._result()

    def _split(self) -> None:
        """One-ports become Items (electrical analogs on mechanical nodes read mechanically);
        everything else is fixed."""
        from ..solvers.structure import shorted_passive, shorted_text

        for el in self.c.elements.values():
            node = shorted_passive(el)
            if node is not None and el.name.lower() not in self.keep:
                # both ends on one node: no motion across it, nothing to reflect or merge
                # (and node 0 is in no rigid group's ratio table); it leaves the netlist
                text = shorted_text(self.c, el, node)
                warnings.warn(InputWarning(text + "; reduce drops it", el.loc), stacklevel=4)
                self.steps.append(f"drop {el.name}: both terminals on one node")
                continue
            if el.kind not in ONE_PORTS or el.name.lower() in self.keep:
                self.fixed[el.name] = el
                continue
            nodes = (el.nodes[0], el.nodes[1] if len(el.nodes) > 1 else GROUND)
            dom = self._domain(nodes)
            kind, value = el.kind, self.sym(el, VALUE[el.kind])
            if dom in MECH and kind in ("resistor", "capacitor", "inductor"):
                kind = {"resistor": "damper", "inductor": "spring",
                        "capacitor": "mass" if dom == "translational" else "inertia"}[kind]
                value = value if el.kind == "capacitor" else 1 / value
                self.steps.append(f"read {el.name} ({el.kind} on a {dom} node) as its "
                                  f"mechanical meaning: {kind} {VALUE[kind]} = "
                                  f"{sp.sstr(value)}")
                if kind in ("mass", "inertia") and nodes[1] != GROUND:
                    self.fixed[el.name] = el   # a capacitor between two moving nodes: keep
                    continue
            fs = None
            if kind == "coulomb":
                try:
                    fs = self.sym(el, "fs")
                except KeyError:
                    fs = value
            self.items[el.name] = Item(el.name, kind, nodes, value, fs, (el.name,))

    def _domain(self, nodes) -> str:
        for n in nodes:
            if n != GROUND:
                return self.dom.get(n, "electrical")
        return "electrical"

    # -- rigid groups -------------------------------------------------------------------------
    def _groups(self) -> None:
        trans = [el for el in self.fixed.values()
                 if el.kind in TRANSDUCER_RATIO and el.name.lower() not in self.keep
                 and GROUND not in el.nodes[:2]]
        adj: dict[str, list[tuple[str, Element, int]]] = {}
        for el in trans:
            a, b = el.nodes[0], el.nodes[1]
            adj.setdefault(a, []).append((b, el, 1))
            adj.setdefault(b, []).append((a, el, -1))
        seen: set[str] = set()
        for start in sorted(adj, key=lambda n: self.order.get(n, 0)):
            if start in seen:
                continue
            ratio: dict[str, sp.Expr] = {start: sp.Integer(1)}
            members: list[Element] = []
            queue = deque([start])
            while queue:
                node = queue.popleft()
                for other, el, d in adj[node]:
                    if el not in members:
                        members.append(el)
                    n = TRANSDUCER_RATIO[el.kind](lambda nm, el=el: self.sym(el, nm), sp.pi)
                    r = ratio[node] * (n if d > 0 else 1 / n)
                    if other in ratio:
                        a, b = self.num(ratio[other]), self.num(r)
                        if not math.isclose(a, b, rel_tol=1e-9, abs_tol=0.0):
                            raise InputError(
                                f"the transducers {', '.join(m.name for m in members)} lock "
                                f"the shafts: node {other} would turn at {a:g} and at {b:g} "
                                "times the same speed", el.loc,
                                "a closed loop of gears must have consistent ratios")
                        continue
                    ratio[other] = sp.simplify(r)
                    queue.append(other)
            seen |= set(ratio)
            self._reduce_group(ratio, members)

    def _touches_outside(self, node: str, group: set[str], members: list[Element]) -> bool:
        for el in self.fixed.values():
            if el in members or node not in el.nodes:
                continue
            return True
        for it in self.items.values():
            if node in it.nodes and not set(it.nodes) <= group | {GROUND}:
                return True
        return False

    def _switch_distance(self, node: str, members: list[Element]) -> int:
        """Elements between node and the nearest switched element (not crossing the group's
        own transducers); a large number if none."""
        skip = {m.name for m in members}
        elems = [el for el in self.fixed.values() if el.name not in skip]
        edges: dict[str, list[tuple[str, bool]]] = {}
        for el in elems:
            ns = [n for n in el.nodes if n != GROUND]
            for a in ns:
                for b in ns:
                    if a != b:
                        edges.setdefault(a, []).append((b, el.kind in SWITCHED))
            if el.kind in SWITCHED:
                for a in ns:
                    edges.setdefault(a, []).append((a, True))
        for it in self.items.values():
            a, b = it.nodes
            if GROUND not in it.nodes:
                edges.setdefault(a, []).append((b, False))
                edges.setdefault(b, []).append((a, False))
        dist = {node: 0}
        queue = deque([node])
        while queue:
            n = queue.popleft()
            for m, sw in edges.get(n, []):
                if sw:
                    return dist[n] + 1
                if m not in dist:
                    dist[m] = dist[n] + 1
                    queue.append(m)
        return 10 ** 6

    def _reduce_group(self, ratio: dict[str, sp.Expr], members: list[Element]) -> None:
        group = set(ratio)
        boundary = [n for n in group if self._touches_outside(n, group, members)]
        boundary.sort(key=lambda n: (self._switch_distance(n, members), self.order.get(n, 0)))
        ref = boundary[0] if boundary else min(group, key=lambda n: self.order.get(n, 0))
        base = ratio[ref]
        rel = {n: sp.simplify(r / base) for n, r in ratio.items()}
        desc = ", ".join(f"{n} = {sp.sstr(rel[n])}*{ref}" for n in sorted(
            group - {ref}, key=lambda n: self.order.get(n, 0)))
        self.steps.append(f"rigid group {{{', '.join(sorted(group))}}} joined by "
                          f"{', '.join(m.name for m in members)}: reference {ref}; {desc}")
        rdom = self.dom.get(ref, "rotational")
        # reflect one-ports onto the reference
        for it in list(self.items.values()):
            if not set(it.nodes) <= group | {GROUND}:
                continue
            # node 0 (never a group member) does not move: relative ratio 0
            q = sp.simplify(rel.get(it.nodes[0], 0) - rel.get(it.nodes[1], 0))
            qn = self.num(q)
            if qn == 0:
                self.steps.append(f"drop {it.name}: both its ends turn together (no motion)")
                del self.items[it.name]
                continue
            if it.nodes == (ref, GROUND) and qn == 1:
                continue
            old_kind = it.kind
            if it.kind == "coulomb":
                f = q if qn > 0 else -q
                it.value, it.fs = it.value * f, it.fs * f
                how = f"{sp.sstr(f)}"
            elif it.kind in ("damper", "spring", "mass", "inertia"):
                it.value = it.value * q ** 2
                how = f"({sp.sstr(q)})**2"
            else:    # electrical one-port between mechanical nodes cannot occur
                continue
            if it.kind in ("mass", "inertia"):
                it.kind = "mass" if rdom == "translational" else "inertia"
            old = it.nodes
            it.nodes = (ref, GROUND)
            it.changed = True
            self.steps.append(f"reflect {it.name} ({old_kind} on {'-'.join(old)}) to {ref}: "
                              f"{VALUE[old_kind]} x {how}")
        # collapse the transducers
        for m in members:
            del self.fixed[m.name]
        prefix = _prefix(m.name for m in members)
        for n in sorted(set(boundary) - {ref}, key=lambda n: self.order.get(n, 0)):
            r = rel[n]
            direct = [m for m in members if set(m.nodes[:2]) == {ref, n}]
            if len(direct) == 1 and self._same(direct[0], ref, n, r):
                self.fixed[direct[0].name] = direct[0]
                continue
            el = self._transducer(prefix, ref, n, r, members)
            self.fixed[el.name] = el
            self.new_transducers.append(el)
        interior = group - set(boundary) - {ref}
        if interior:
            self.steps.append(f"interior node{'s' if len(interior) > 1 else ''} "
                              f"{', '.join(sorted(interior))} removed")

    def _same(self, el: Element, ref: str, n: str, r: sp.Expr) -> bool:
        nn = TRANSDUCER_RATIO[el.kind](lambda nm: self.sym(el, nm), sp.pi)
        got = nn if el.nodes[0] == ref else 1 / nn
        return math.isclose(self.num(got), self.num(r), rel_tol=1e-12)

    def _transducer(self, prefix: str, ref: str, n: str, r: sp.Expr,
                    members: list[Element]) -> Element:
        """One transducer from ref to n with speed ratio v_n = r*v_ref."""
        dr, dn = self.dom.get(ref), self.dom.get(n)
        kinds = {m.kind for m in members}
        if dr == dn:
            kind, nodes = ("gear" if dr == "rotational" else "lever"), (ref, n)
            pname, expr = "ratio", r
        else:
            nut, shaft = (ref, n) if dr == "translational" else (n, ref)
            w_per_v = r if dr == "translational" else 1 / r       # shaft speed / nut speed
            if "rack" in kinds and "screw" not in kinds:
                kind, pname, expr = "rack", "radius", 1 / w_per_v
            else:
                kind, pname, expr = "screw", "lead", 2 * sp.pi / w_per_v
            nodes = (nut, shaft)
        expr = sp.simplify(expr)
        name = self._name(f"{prefix}Xt_{_short(ref)}_{_short(n)}")
        val = self.num(expr)
        if kind in ("screw", "rack") and val < 0:
            raise InputError(f"the chain {', '.join(m.name for m in members)} reverses the "
                             f"motion between {ref} and {n}, which one {kind} cannot express",
                             hint=f"keep one of them with --keep {members[0].name}")
        el = Element(name, kind, nodes, {pname: val})
        self._formula[name] = (pname, expr, tuple(m.name for m in members))
        self.steps.append(f"collapse {', '.join(m.name for m in members)} into {name} "
                          f"({kind} {nodes[0]} -> {nodes[1]}): {pname} = {sp.sstr(expr)}")
        return el

    def _name(self, want: str) -> str:
        name, k = want, 2
        while name.lower() in self.taken:
            name = f"{want}{k}"
            k += 1
        self.taken.add(name.lower())
        return name

    # -- merging ------------------------------------------------------------------------------
    def _parallel(self) -> bool:
        groups: dict[tuple, list[Item]] = {}
        for it in self.items.values():
            groups.setdefault((it.kind, frozenset(it.nodes)), []).append(it)
        changed = False
        for (kind, _), its in groups.items():
            if len(its) < 2:
                continue
            first = its[0]
            if kind in ("damper", "spring", "coulomb", "mass", "inertia", "capacitor"):
                value = sum((it.value for it in its), sp.Integer(0))
            else:   # resistor, inductor in parallel
                value = 1 / sum((1 / it.value for it in its), sp.Integer(0))
            fs = sum((it.fs for it in its), sp.Integer(0)) if kind == "coulomb" else None
            a, b = first.nodes
            name = self._name(f"{_prefix(it.name for it in its)}X{SHORT[kind]}_{_short(a)}"
                              + (f"_{_short(b)}" if b != GROUND else ""))
            origin = tuple(o for it in its for o in it.origin)
            for it in its:
                del self.items[it.name]
            self.items[name] = Item(name, kind, first.nodes, value, fs, origin, True)
            self.steps.append(f"merge parallel {kind}s {', '.join(it.name for it in its)} "
                              f"into {name}: {VALUE[kind]} = {sp.sstr(value)}")
            changed = True
        return changed

    def _series(self) -> bool:
        count: dict[str, int] = {}
        for el in self.fixed.values():
            for n in el.nodes:
                count[n] = count.get(n, 0) + 2     # a fixed element pins the node
        for it in self.items.values():
            for n in it.nodes:
                count[n] = count.get(n, 0) + 1
        probed = _probed_nodes(self.c)
        for node, cnt in count.items():
            if node == GROUND or cnt != 2 or node in probed or node in self.c.ic:
                continue
            its = [it for it in self.items.values() if node in it.nodes]
            if len(its) != 2 or its[0].kind != its[1].kind:
                continue
            kind = its[0].kind
            if kind not in ("damper", "spring", "resistor", "inductor", "capacitor"):
                continue
            x, y = its[0].value, its[1].value
            value = x + y if kind in ("resistor", "inductor") else x * y / (x + y)
            ends = [n for it in its for n in it.nodes if n != node]
            name = self._name(f"{_prefix(it.name for it in its)}X{SHORT[kind]}_"
                              + "_".join(_short(n) for n in ends if n != GROUND))
            origin = tuple(o for it in its for o in it.origin)
            for it in its:
                del self.items[it.name]
            self.items[name] = Item(name, kind, (ends[0], ends[1]), value, None, origin, True)
            self.steps.append(f"merge series {kind}s {its[0].name}, {its[1].name} through "
                              f"node {node} into {name}: {VALUE[kind]} = {sp.sstr(value)}")
            return True
        return False

    # -- inertia shares -----------------------------------------------------------------------
    def _drop_inertias(self) -> None:
        inert = [it for it in self.items.values() if it.kind in ("mass", "inertia")]
        if len(inert) < 2:
            return
        # reflect onto a common node: transducers scale, other two-node couplings are rigid
        edges: dict[str, list[tuple[str, float]]] = {}
        for el in self.fixed.values():
            ns = [n for n in el.nodes[:2] if n != GROUND]
            if el.kind in TRANSDUCER_RATIO and len(ns) == 2:
                n = float(TRANSDUCER_RATIO[el.kind](lambda nm, el=el: el.params[nm]))
                edges.setdefault(ns[0], []).append((ns[1], n))
                edges.setdefault(ns[1], []).append((ns[0], 1 / n))
            elif len(ns) == 2 and all(self.dom.get(n) in MECH for n in ns) \
                    and self.dom.get(ns[0]) == self.dom.get(ns[1]):
                edges.setdefault(ns[0], []).append((ns[1], 1.0))
                edges.setdefault(ns[1], []).append((ns[0], 1.0))
        for it in self.items.values():
            a, b = it.nodes
            if GROUND not in it.nodes and self.dom.get(a) == self.dom.get(b):
                edges.setdefault(a, []).append((b, 1.0))
                edges.setdefault(b, []).append((a, 1.0))
        comp: dict[str, tuple[int, float]] = {}
        cid = 0
        for it in inert:
            start = it.nodes[0]
            if start in comp:
                continue
            comp[start] = (cid, 1.0)
            queue = deque([start])
            while queue:
                n = queue.popleft()
                for m, f in edges.get(n, []):
                    if m not in comp:
                        comp[m] = (cid, comp[n][1] * f)
                        queue.append(m)
            cid += 1
        refl: dict[int, list[tuple[Item, float]]] = {}
        for it in inert:
            c, r = comp[it.nodes[0]]
            # r: speed of the inertia's node per unit speed of the component's start node;
            # referred to the start node an inertia J appears as J*r^2
            refl.setdefault(c, []).append((it, self.num(it.value) * r * r))
        for group in refl.values():
            if len(group) < 2:
                continue
            big = max(v for _, v in group)
            dom_item = next(it for it, v in group if v == big)
            for it, v in group:
                share = v / big
                if it is dom_item or share >= self.share:
                    continue
                if any(o.lower() in self.keep for o in it.origin):
                    continue
                del self.items[it.name]
                self.dropped.append((it.name, share))
                self.steps.append(f"drop {it.name} ({it.kind} of {', '.join(it.origin)}): "
                                  f"{100 * share:.3g} % of the dominant reflected inertia "
                                  f"{dom_item.name} (threshold {100 * self.share:g} %)")
                if share >= 0.01:
                    self.warnings.append(
                        f"dropping {it.name} ({100 * share:.3g} % of the dominant inertia) "
                        "changes the dynamics noticeably: check the reduction with --check")

    # -- output -------------------------------------------------------------------------------
    def _result(self) -> Reduction:
        from ..library import get

        out = Circuit(title=self.c.title, analyses=list(self.c.analyses),
                      options=dict(self.c.options), params=dict(self.c.params),
                      models=dict(self.c.models), source=self.c.source)
        lumped: list[Lumped] = []
        order = list(self.c.elements)
        first_of: dict[str, int] = {}
        for it in self.items.values():
            first_of[it.name] = min(order.index(o) for o in it.origin)
        for el in self.new_transducers:
            pname, expr, origin = self._formula[el.name]
            first_of[el.name] = min(order.index(o) for o in origin)
        for el in self.fixed.values():
            if el.name in self.c.elements:
                first_of[el.name] = order.index(el.name)
        for name in sorted(first_of, key=lambda n: (first_of[n], n)):
            if name in self.items:
                it = self.items[name]
                dom = self._domain(it.nodes)
                orig = self.c.elements.get(it.name)
                if not it.changed and orig is not None:
                    out.elements[name] = orig
                else:
                    params = {VALUE[it.kind]: self.num(it.value)}
                    if it.kind == "coulomb":
                        params["fs"] = self.num(it.fs)
                    nodes = it.nodes if it.kind not in ("mass", "inertia") else it.nodes[:1]
                    out.elements[name] = Element(name, it.kind, nodes, params)
                    unit = UNITS.get((it.kind, dom), "")
                    analog = ""
                    if it.kind == "damper":
                        analog = f"R = 1/b = {1 / self.num(it.value):.6g}"
                    elif it.kind == "spring":
                        analog = f"L = 1/k = {1 / self.num(it.value):.6g}"
                    elif it.kind in ("mass", "inertia"):
                        analog = f"C = {self.num(it.value):.6g}"
                    elif it.kind == "coulomb":
                        analog = f"I = {self.num(it.value):.6g}*sgn(v)"
                    lumped.append(Lumped(name, VALUE[it.kind], sp.simplify(it.value),
                                         self.num(it.value), unit, it.origin, analog))
                    if it.kind == "coulomb" and it.fs is not None and \
                            sp.simplify(it.fs - it.value) != 0:
                        lumped.append(Lumped(name, "fs", sp.simplify(it.fs), self.num(it.fs),
                                             unit, it.origin))
            else:
                el = self.fixed[name]
                out.elements[name] = el
                if name in self._formula:
                    pname, expr, origin = self._formula[name]
                    unit = get(el.kind).param(pname).unit_text(None)
                    lumped.append(Lumped(name, pname, expr, el.params[pname],
                                         unit if isinstance(unit, str) else "", origin))
        nodes = set(out.nodes)
        out.node_domains = {n: d for n, d in self.c.node_domains.items() if n in nodes}
        out.node_names = {n: s for n, s in self.c.node_names.items() if n in nodes}
        out.ic = {n: v for n, v in self.c.ic.items() if n in nodes}
        names = {n.lower() for n in out.elements}
        for p in self.c.probes:
            if _refs_ok(p, nodes, names):
                out.probes.append(p)
            else:
                self.steps.append(f"probe {p} dropped: it names a removed node or element")
        for m in self.c.measures:
            if m.func == "param" or all(_refs_ok(e, nodes, names)
                                        for e in (m.expr, m.when_lhs, m.when_rhs) if e):
                out.measures.append(m)
            else:
                self.steps.append(f".meas {m.name} dropped: it names a removed node or element")
        return Reduction(out, self.steps, lumped, self.dropped, self.warnings, self.symbols)


def _prefix(names) -> str:
    """Common hierarchical prefix (``Xh.``) of element names."""
    parts = [n.split(".")[:-1] for n in names]
    if not parts:
        return ""
    common = parts[0]
    for p in parts[1:]:
        k = 0
        while k < min(len(common), len(p)) and common[k].lower() == p[k].lower():
            k += 1
        common = common[:k]
    return "".join(c + "." for c in common)


def _short(node: str) -> str:
    return node.rsplit(".", 1)[-1]


_PROBE_ARG = re.compile(r"\(([^()]*)\)")


def _refs_ok(text: str, nodes: set[str], elements: set[str]) -> bool:
    for inner in _PROBE_ARG.findall(text):
        for arg in re.split(r"[,\s]+", inner.strip()):
            if arg and arg.lower() not in nodes and arg.lower() not in elements \
                    and arg != GROUND:
                try:
                    float(arg)
                except ValueError:
                    return False
    return True


def _probed_nodes(c: Circuit) -> set[str]:
    out = set()
    for text in list(c.probes) + [e for m in c.measures
                                  for e in (m.expr, m.when_lhs, m.when_rhs) if e]:
        for inner in _PROBE_ARG.findall(text):
            out.update(a.lower() for a in re.split(r"[,\s]+", inner.strip()) if a)
    return out


def reduce_circuit(circuit: Circuit, keep: tuple[str, ...] | list[str] = (),
                   inertia_share: float = 0.01) -> Reduction:
    """Reduce ``circuit`` (see the module docstring for the rules).  ``keep``: element names
    left exactly as they are; ``inertia_share``: masses/inertias whose reflected value is below
    this fraction of the dominant one are dropped."""
    if not 0 <= inertia_share < 1:
        raise InputError(f"--inertia-share must be in [0, 1), got {inertia_share:g}")
    return _Reducer(circuit, set(keep), inertia_share).run()
