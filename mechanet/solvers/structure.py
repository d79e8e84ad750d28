"""Structural checks on the circuit graph, before any equation is built.

- nothing to simulate: no element at all, or every element on node 0 only;
- an across-variable source (voltage, velocity, speed, position, angle, and the voltage outputs
  of E, H, B and the Hall sensor) whose two terminals are one node: it imposes 0 = u (or
  leaves its own current undetermined), which is singular whatever the values;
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

from ..errors import Loc, StructuralError
from ..netlist.circuit import GROUND, Circuit, Element
from ..netlist.quoting import clip

FLOW_SOURCES = {"vsource", "velocity", "speed", "position", "angle"}
EFFORT_SOURCES = {"isource", "force", "torque", "bisource", "vccs", "cccs"}
INDUCTIVE = {"inductor", "spring"}
DERIVATIVE_SOURCES = {"position", "angle"}
# element kinds and the pins of their ideal voltage output (the node voltage is defined even
# when nothing else is connected: a control signal read by expressions)
VOLTAGE_OUTPUTS = {"vsource": (0, 1), "bvsource": (0, 1), "vcvs": (0, 1), "ccvs": (0, 1),
                   "hall": (1, 2)}

# Port pairs that carry a branch (terminals galvanically joined through the element).
_PAIRS: dict[str, tuple[tuple[int, int], ...]] = {
    "vcvs": ((0, 1), (2, 3)), "vccs": ((0, 1), (2, 3)), "transformer": ((0, 1), (2, 3)),
    "mass": ((0, -1),), "inertia": ((0, -1),), "gear": ((0, -1), (1, -1)),
    "lever": ((0, -1), (1, -1)), "screw": ((0, -1), (1, -1)), "rack": ((0, -1), (1, -1)),
    "pmsg": ((0, -1), (1, 4), (2, 4), (3, 4)),
    "pmsg_dq": ((0, -1),), "cogging": ((0, -1),),
    # converters: current flows in -> gnd and gnd -> bus (bus -> gnd, gnd -> bat); the
    # boost's ref and the Hall sensor's shaft are read only (signal inputs, no branch)
    "boost": ((0, 3), (3, 1)), "boost_pwm": ((0, 3), (3, 1)), "charger": ((0, 2), (2, 1)),
    "hall": ((1, 2),),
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


def _few(names: list[str], most: int = 8) -> str:
    """``a, b, c`` of at most ``most`` names, each clipped (messages stay short)."""
    shown = ", ".join(clip(n) for n in names[:most])
    return shown + (f", ... ({len(names)} in all)" if len(names) > most else "")


def _where(el: Element) -> str:
    return f"{el.name}" + (f" ({el.loc})" if el.loc else "")


# What the across sources are called in messages.
_SOURCE_WORDS = {"vsource": "voltage source", "velocity": "velocity source",
                 "speed": "speed source", "position": "position source",
                 "angle": "angle source", "bvsource": "behavioural voltage source",
                 "vcvs": "voltage-controlled voltage source (its output)",
                 "ccvs": "current-controlled voltage source (its output)",
                 "hall": "Hall sensor (its voltage output)"}


def across_pins(el: Element) -> tuple[int, int] | None:
    """The two pins between which ``el`` imposes an across variable (a voltage, velocity,
    speed, position or angle), or None for elements that impose none."""
    if el.kind in FLOW_SOURCES:
        return (0, 1)
    return VOLTAGE_OUTPUTS.get(el.kind)


def _node_of(el: Element, pin: int) -> str:
    return el.nodes[pin] if pin < len(el.nodes) else GROUND


def check(circuit: Circuit) -> None:
    """Raise StructuralError for a circuit with nothing to simulate, an across source whose
    terminals coincide, floating nodes and source loops/cutsets."""
    _check_something_to_simulate(circuit)
    _check_shorted_sources(circuit)
    _warn_shorted_passives(circuit)
    g = nx.MultiGraph()
    g.add_node(GROUND)
    terminals: dict[str, list[tuple[Element, int]]] = {}
    for el in circuit.elements.values():
        for k, node in enumerate(el.nodes):
            terminals.setdefault(node, []).append((el, k))
        for a, b in branches(el):
            g.add_edge(a, b, element=el)
    # Nodes no branch reaches: every terminal on them is a signal input (the boost's ref, read
    # as a voltage and drawing no current).  Nothing sets their value, unless one of the
    # terminals is an ideal voltage output (it defines the node, as below).
    signal_only = [n for n in terminals if n != GROUND and n not in g]
    for node in signal_only:
        terms = terminals[node]
        if any(k in VOLTAGE_OUTPUTS.get(el.kind, ()) for el, k in terms):
            continue
        _signal_input_undriven(circuit, node, terms)
    g.add_nodes_from(signal_only)   # g.degree(node) is an int for every named node
    # Single connections: a node touched by one terminal of one element, and no implicit
    # reference connection (mass, transducer housing) that would make it meaningful.
    for node, terms in terminals.items():
        if node == GROUND or len(terms) > 1:
            continue
        el, k = terms[0]
        if el.kind in ("mass", "inertia") or g.degree(node) > 1:
            continue
        if k in VOLTAGE_OUTPUTS.get(el.kind, ()):
            continue     # an ideal voltage output defines the node: a signal read elsewhere
        raise StructuralError(
            f"node '{clip(circuit.node_names.get(node, node))}' is floating: it is connected "
            f"only to pin {k + 1} of {clip(el.name)}",
            el.loc, "connect the node to the rest of the circuit or remove the element")
    for comp in nx.connected_components(g):
        # a lone node without edges is a signal node defined by a voltage output (the others
        # were refused above): no element to report and nothing floating through branches
        if GROUND not in comp and g.subgraph(comp).number_of_edges():
            nodes = sorted(comp)
            els = sorted({d["element"].name for _, _, d in g.subgraph(comp).edges(data=True)})
            first = next(d["element"] for _, _, d in g.subgraph(comp).edges(data=True))
            raise StructuralError(
                f"floating node(s) {_few(nodes)}: no connection to the reference node 0 "
                f"(elements {_few(els)})", first.loc,
                "every part of a circuit needs a path to node 0 (ground, inertial frame)")
    _check_source_loops(circuit)
    _check_cutsets(circuit, g)


def _port_name(el: Element, k: int) -> str:
    from ..library import get

    try:
        return get(el.kind).ports[k].name
    except (KeyError, IndexError, AttributeError):
        return f"pin {k + 1}"


def _signal_input_undriven(circuit: Circuit, node: str, terms) -> None:
    """Refuse a node on which only signal inputs sit: its voltage appears in the readers'
    equations but no equation sets it (the DAE would be singular, whatever the values)."""
    names, ports = [], []
    for el, k in terms:
        if el.name not in names:
            names.append(el.name)
        if _port_name(el, k) not in ports:
            ports.append(_port_name(el, k))
    what = f"a signal port: {ports[0]}" if len(terms) == 1 else \
        f"signal ports: {', '.join(ports)}"
    first = terms[0][0]
    raise StructuralError(
        f"node '{clip(circuit.node_names.get(node, node))}' is only an input of "
        f"{_few(names, 4)} ({what}): nothing sets its value", first.loc,
        "drive the node with a source (e.g. Vref NODE 0 5) or connect it to a node that "
        "has a value")


def _check_something_to_simulate(circuit: Circuit) -> None:
    """No element, or no node but 0: there is no unknown to solve for."""
    if not circuit.elements:
        raise StructuralError(
            "the netlist has no elements: nothing to simulate", Loc(circuit.source, 1, 1),
            "the first line is the title; elements (R1 a b 1k, Xm n mass m=1...) follow it")
    if all(n == GROUND for el in circuit.elements.values() for n in el.nodes):
        first = next(iter(circuit.elements.values()))
        raise StructuralError(
            "nothing to simulate: every element is connected to node 0 only "
            f"({', '.join(clip(e) for e in list(circuit.elements)[:4])}"
            f"{', ...' if len(circuit.elements) > 4 else ''})", first.loc,
            "node 0 is the reference (ground, the inertial frame); connect the elements "
            "to other nodes")


def _check_shorted_sources(circuit: Circuit) -> None:
    """An across source with both terminals on one node imposes ``v(n) - v(n) = u``: 0 = u for
    any u, and its own current appears in no equation.  SPICE refuses ``V1 b b 0`` as well, so
    a zero-valued one is refused too (write a wire as the same node name instead)."""
    for el in circuit.elements.values():
        pins = across_pins(el)
        if pins is None:
            continue
        a, b = (_node_of(el, p) for p in pins)
        if a != b:
            continue
        what = _SOURCE_WORDS.get(el.kind, el.kind)
        where = "node 0 (the reference)" if a == GROUND else \
            f"node '{clip(circuit.node_names.get(a, a))}'"
        if el.kind in ("position", "angle", "velocity", "speed") and a == GROUND:
            hint = (f"write {clip(el.name)} NODE {el.kind} ...: the first node is the one it "
                    "drives, the second (0 when left out) its reference")
        else:
            hint = ("connect its second terminal to another node (0 for a source against the "
                    "reference); a source across one node makes the equations singular")
        raise StructuralError(f"{clip(el.name)}: both terminals of the {what} are on {where}",
                              el.loc, hint)


# Two-terminal passives that, with both terminals on one node, carry no current and hold no
# energy anything else can see: harmless, but almost always a typo in a node name.
SHORTED_HARMLESS = {"resistor", "capacitor", "inductor", "damper", "spring", "coulomb",
                    "diode", "sdiode", "clutch"}


def shorted_passive(el: Element) -> str | None:
    """The node both terminals of a harmless two-terminal passive are on, else None (also
    used by ``mechanet reduce``, which drops such elements)."""
    if el.kind in SHORTED_HARMLESS and len(el.nodes) == 2 and el.nodes[0] == el.nodes[1]:
        return el.nodes[0]
    return None


def shorted_text(circuit: Circuit, el: Element, node: str) -> str:
    where = "node 0" if node == GROUND else f"node '{clip(circuit.node_names.get(node, node))}'"
    return f"{clip(el.name)}: both terminals on {where}: it does nothing"


def _warn_shorted_passives(circuit: Circuit) -> None:
    """Warn (with the element's location) about a passive whose two terminals are one node:
    its equations are 0 = 0 for the rest of the circuit, so it is accepted (SPICE accepts
    ``R1 0 0 1`` too) but said, since the intended node is probably misspelled."""
    import warnings

    from ..errors import InputWarning

    for el in circuit.elements.values():
        node = shorted_passive(el)
        if node is not None:
            warnings.warn(InputWarning(shorted_text(circuit, el, node), el.loc), stacklevel=3)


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
                f"loop of voltage/velocity sources: {' -> '.join(clip(n) for n in names)}",
                el.loc,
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
                        + _few(sorted(comp)))
            raise StructuralError(
                f"cutset of {what}: {_few(cut)} separate node(s) {_few(sorted(comp))}"
                " from node 0", first.loc, hint)


def check_equations(system) -> None:
    """Raise StructuralError when the assembled DAE ``M*dx = f`` is structurally singular:
    no assignment of one unknown to each equation exists in the sparsity of M and df/dx, so
    the Newton matrix ``M/h - df/dx`` is singular for every parameter value and step.

    Switched elements count with every mode's terms (a diode row holds both its on and off
    equations), so only what is singular in every mode is refused.  The unknowns named are
    those the equations cannot determine (found from the unmatched ones along alternating
    paths); the location is that of the element owning the first of them."""
    n = system.n
    index = {sym: k for k, sym in enumerate(system.x)}
    g = nx.Graph()
    rows = [("r", r) for r in range(n)]
    g.add_nodes_from(rows)
    g.add_nodes_from(("c", c) for c in range(n))
    for r, expr in enumerate(system.f):
        # a row can be a plain number (0 when a mutual term cancels): no unknown in it
        for sym in getattr(expr, "free_symbols", ()):
            if sym in index:
                g.add_edge(("r", r), ("c", index[sym]))
    for (r, c), coeff in system.M.todok().items():
        if coeff != 0:
            g.add_edge(("r", r), ("c", c))
        for sym in getattr(coeff, "free_symbols", ()):
            if sym in index:       # a state-dependent mass matrix entry
                g.add_edge(("r", r), ("c", index[sym]))
    match = nx.bipartite.hopcroft_karp_matching(g, top_nodes=rows)
    free_cols = [("c", c) for c in range(n) if ("c", c) not in match]
    if not free_cols:
        return
    # unknowns reachable from an unmatched one: column -> any row -> the row's matched column
    seen, stack = set(free_cols), list(free_cols)
    while stack:
        col = stack.pop()
        for row in g.neighbors(col):
            nxt = match.get(row)
            if nxt is not None and nxt not in seen:
                seen.add(nxt)
                stack.append(nxt)
    cols = sorted(c for _, c in seen)
    names = [system.names[c] for c in cols]
    el = _owner(system.circuit, names)
    shown = ", ".join(clip(nm) for nm in names[:6]) + (", ..." if len(names) > 6 else "")
    raise StructuralError(
        f"singular equations (for any values): nothing determines {shown}"
        + (f"; look at {clip(el.name)}" if el is not None else ""),
        el.loc if el is not None else None,
        "an element whose terminals are on one node, a node reached only through sources, "
        "or a transformer/gear side with no reference leaves an unknown free")


def _owner(circuit: Circuit, names: list[str]) -> Element | None:
    """The element the undetermined unknowns point at: among the owners of element unknowns
    (``X1.R2.i`` -> X1.R2) one with two terminals on the same node if there is one (the
    usual culprit), else the first; for node unknowns ``v(n)`` only, the first element on
    node n."""
    by_lower = {k.lower(): el for k, el in circuit.elements.items()}
    owners = [by_lower.get(name.rsplit(".", 1)[0].lower()) for name in names
              if "." in name and not name.endswith(")")]
    owners = [el for el in owners if el is not None]
    for el in owners:
        if len(set(el.nodes)) < len(el.nodes):
            return el
    if owners:
        return owners[0]
    for name in names:
        if "(" in name and name.endswith(")"):
            node = name[name.index("(") + 1:-1].lower()
            el = next((e for e in circuit.elements.values() if node in e.nodes), None)
            if el is not None:
                return el
    return None


def fixed_nodes(circuit: Circuit) -> dict[str, Callable[[dict, Callable], sp.Expr]]:
    """Nodes whose across variable is imposed from node 0 by independent sources, possibly
    through grounded transducers (a velocity source on a nut fixes the screw shaft), each with a
    function ``(sources, param)`` giving d/dt of that across variable exactly; ``param(el,
    name)`` returns the symbol of an element parameter."""
    from ..library.mechanical import TRANSDUCER_RATIO

    adj: dict[str, list[tuple[str, Element, int]]] = {}
    for el in circuit.elements.values():
        if el.kind in FLOW_SOURCES:
            a, b = el.nodes[0], el.nodes[1] if len(el.nodes) > 1 else GROUND
            adj.setdefault(a, []).append((b, el, -1))   # from a: v_b = v_a - u
            adj.setdefault(b, []).append((a, el, +1))   # from b: v_a = v_b + u
        elif el.kind in TRANSDUCER_RATIO:
            a, b = el.nodes[0], el.nodes[1]
            adj.setdefault(a, []).append((b, el, 2))    # from a: v_b = n*v_a
            adj.setdefault(b, []).append((a, el, -2))   # from b: v_a = v_b/n
    # Each fixed node: (parent node, element, relation) back to node 0.
    parent: dict[str, tuple[str, Element, int] | None] = {GROUND: None}
    queue = [GROUND]
    while queue:
        node = queue.pop()
        for other, el, rel in adj.get(node, []):
            if other in parent or (abs(rel) == 2 and node == GROUND):
                continue
            parent[other] = (node, el, rel)
            queue.append(other)

    def make(node: str) -> Callable[[dict, Callable], sp.Expr]:
        def derivative(sources: dict, param: Callable) -> sp.Expr:
            link = parent[node]
            if link is None:
                return sp.Integer(0)
            prev, el, rel = link
            d_prev = derivative_of(prev, sources, param)
            if abs(rel) == 2:
                n = TRANSDUCER_RATIO[el.kind](lambda name: param(el, name))
                return n * d_prev if rel > 0 else d_prev / n
            src = sources[el.name]
            du = src.ddu if el.kind in DERIVATIVE_SOURCES else src.du
            return d_prev + rel * du
        return derivative

    makers = {node: make(node) for node in parent}

    def derivative_of(node, sources, param):
        return makers[node](sources, param)

    return {node: makers[node] for node in parent if node != GROUND}
