"""Structural checks on the circuit graph, before any equation is built.

- floating parts: nodes or groups of nodes with no connection to the reference node 0, and
  nodes with a single connection;
- loops of independent voltage/velocity sources (contradictory or redundant);
- cutsets of current/force sources (KCL contradiction), and of sources plus inductors/springs
  (the inductor current would be imposed: an index-2 configuration we report);
- nodes whose across variable is imposed by a chain of independent sources from node 0: the
  masses/capacitors on them are reduced exactly with the sources' derivatives (index reduction).
"""
from __future__ import annotations

from typing import Callable

import networkx as nx
import sympy as sp

from ..errors import StructuralError
from ..netlist.circuit import GROUND, Circuit, Element

FLOW_SOURCES = {"vsource", "velocity", "speed", "position", "angle"}
EFFORT_SOURCES = {"isource", "force", "torque", "bisource", "vccs", "cccs"}
INDUCTIVE = {"inductor", "spring"}
DERIVATIVE_SOURCES = {"position", "angle"}

# Port pairs that carry a branch (terminals galvanically joined through the element).
_PAIRS: dict[str, tuple[tuple[int, int], ...]] = {
    "vcvs": ((0, 1), (2, 3)), "vccs": ((0, 1), (2, 3)), "transformer": ((0, 1), (2, 3)),
    "mass": ((0, -1),), "inertia": ((0, -1),), "gear": ((0, -1), (1, -1)),
    "lever": ((0, -1), (1, -1)), "screw": ((0, -1), (1, -1)), "rack": ((0, -1), (1, -1)),
    "pmsg": ((0, -1), (1, 4), (2, 4), (3, 4)),
}


def branches(el: Element) -> list[tuple[str, str]]:
    """The node pairs an element joins (-1 stands for the reference node)."""
    pairs = _PAIRS.get(el.kind, ((0, 1),))
    out = []
    for a, b in pairs:
        na = GROUND if a == -1 else el.nodes[a]
        nb = GROUND if b == -1 else el.nodes[b]
        out.append((na, nb))
    return out


def _where(el: Element) -> str:
    return f"{el.name}" + (f" ({el.loc})" if el.loc else "")


def check(circuit: Circuit) -> None:
    """Raise StructuralError for floating nodes and source loops/cutsets."""
    g = nx.MultiGraph()
    g.add_node(GROUND)
    terminals: dict[str, list[tuple[Element, int]]] = {}
    for el in circuit.elements.values():
        for k, node in enumerate(el.nodes):
            terminals.setdefault(node, []).append((el, k))
        for a, b in branches(el):
            g.add_edge(a, b, element=el)
    # Single connections: a node touched by one terminal of one element, and no implicit
    # reference connection (mass, transducer housing) that would make it meaningful.
    for node, terms in terminals.items():
        if node == GROUND or len(terms) > 1:
            continue
        el, k = terms[0]
        if el.kind in ("mass", "inertia") or g.degree(node) > 1:
            continue
        raise StructuralError(
            f"node '{node}' is floating: it is connected only to pin {k + 1} of {el.name}",
            el.loc, "connect the node to the rest of the circuit or remove the element")
    for comp in nx.connected_components(g):
        if GROUND not in comp:
            nodes = sorted(comp)
            els = sorted({d["element"].name for _, _, d in g.subgraph(comp).edges(data=True)})
            first = next(d["element"] for _, _, d in g.subgraph(comp).edges(data=True))
            raise StructuralError(
                f"floating node(s) {', '.join(nodes)}: no connection to the reference node 0 "
                f"(elements {', '.join(els)})", first.loc,
                "every part of a circuit needs a path to node 0 (ground, inertial frame)")
    _check_source_loops(circuit)
    _check_cutsets(circuit, g)


def _check_source_loops(circuit: Circuit) -> None:
    g = nx.MultiGraph()
    for el in circuit.elements.values():
        if el.kind not in FLOW_SOURCES:
            continue
        a, b = el.nodes[0], el.nodes[1] if len(el.nodes) > 1 else GROUND
        if g.has_node(a) and g.has_node(b) and nx.has_path(g, a, b):
            path = nx.shortest_path(g, a, b)
            names = [el.name] + [next(iter(g.get_edge_data(u, v).values()))["element"].name
                                 for u, v in zip(path, path[1:])]
            raise StructuralError(
                f"loop of voltage/velocity sources: {' -> '.join(names)}", el.loc,
                "two sources impose the same across variable; remove one or put an "
                "impedance (R, damper) in the loop")
        g.add_edge(a, b, element=el)


def _check_cutsets(circuit: Circuit, full: nx.MultiGraph) -> None:
    def reduced(skip: set[str]) -> nx.MultiGraph:
        h = nx.MultiGraph()
        h.add_nodes_from(full.nodes)
        for a, b, d in full.edges(data=True):
            if d["element"].kind not in skip:
                h.add_edge(a, b, element=d["element"])
        return h

    for skip, what in ((EFFORT_SOURCES, "current/force sources"),
                       (EFFORT_SOURCES | INDUCTIVE, "current/force sources and inductors/"
                                                    "springs")):
        h = reduced(skip)
        for comp in nx.connected_components(h):
            if GROUND in comp:
                continue
            cut = sorted({d["element"].name for a, b, d in full.edges(data=True)
                          if (a in comp) != (b in comp)})
            if not cut:
                continue
            kinds = {circuit.elements[n].kind for n in cut}
            if what.startswith("current/force sources and") and not (kinds & INDUCTIVE):
                continue
            first = circuit.elements[cut[0]]
            hint = ("KCL at these nodes is fixed by the sources alone; add a path (R, damper, "
                    "mass) from them to node 0")
            if kinds & INDUCTIVE:
                hint = ("the inductor/spring current would be imposed by the sources (an index-2"
                        " system); add a capacitor/mass or a damper at node(s) "
                        + ", ".join(sorted(comp)))
            raise StructuralError(
                f"cutset of {what}: {', '.join(cut)} separate node(s) {', '.join(sorted(comp))}"
                " from node 0", first.loc, hint)


def fixed_nodes(circuit: Circuit) -> dict[str, Callable[[dict], sp.Expr]]:
    """Nodes whose across variable is imposed by independent sources from node 0, each with a
    function of the assembly's sources giving d/dt of that across variable exactly."""
    adj: dict[str, list[tuple[str, Element, int]]] = {}
    for el in circuit.elements.values():
        if el.kind not in FLOW_SOURCES:
            continue
        a, b = el.nodes[0], el.nodes[1] if len(el.nodes) > 1 else GROUND
        adj.setdefault(a, []).append((b, el, +1))   # v_a = v_b + u
        adj.setdefault(b, []).append((a, el, -1))
    terms: dict[str, list[tuple[Element, int]]] = {GROUND: []}
    queue = [GROUND]
    while queue:
        node = queue.pop()
        for other, el, sign in adj.get(node, []):
            if other in terms:
                continue
            # v_other = v_node + sign_from_node ... sign is relative to "other" being the + node
            # when the edge was stored from the + node side; recompute explicitly:
            plus = el.nodes[0]
            s = +1 if other == plus else -1
            terms[other] = terms[node] + [(el, s)]
            queue.append(other)
    out = {}
    for node, chain in terms.items():
        if node == GROUND or not chain:
            continue

        def make(chain=chain):
            def derivative(sources: dict) -> sp.Expr:
                expr = sp.Integer(0)
                for el, s in chain:
                    src = sources[el.name]
                    expr += s * (src.ddu if el.kind in DERIVATIVE_SOURCES else src.du)
                return expr
            return derivative
        out[node] = make()
    return out
