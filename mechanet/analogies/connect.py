"""Domain inference: which physical domain each node of a circuit belongs to.

* A port with a fixed domain (``electrical``, ``translational``, ``rotational``) sets the domain
  of its node.
* Ports of class ``any`` (the electrical primitives R L C V I D B used as analogs) pass the
  domain between the nodes of the same element: all such ports of one element share a domain,
  except the controlled sources E and G whose output pair and control pair are separate.
  Ports of class ``mechanical`` of one element share a domain too (a spring joins two nodes of
  the same kind).
* ``mechanical`` ports must end up translational or rotational.
* Node ``0`` is the shared reference of every domain and never carries one.
* Nodes touched only by ``any`` ports are electrical.

Conflicts are :class:`~mechanet.errors.InputError` at the offending element's line, naming both
ends (``node 'shaft' is rotational (port 'shaft' of Xg1 gear) but Xm1 mass port 'n' is
translational``).
"""
from __future__ import annotations

from collections import deque
from typing import Mapping

from ..errors import InputError
from .domains import ELECTRICAL

FIXED = ("electrical", "translational", "rotational")
HINT = "connect the domains through a transducer (screw, rack, gear, pmsg)"
_PAIRED = {"vcvs": ((0, 1), (2, 3)), "vccs": ((0, 1), (2, 3))}


def _groups(kind: str, classes: list[str]) -> list[tuple[int, ...]]:
    """Port indices of one element that must share a domain."""
    if kind in _PAIRED and len(classes) >= 4:
        return [g for g in _PAIRED[kind] if all(classes[i] == "any" for i in g)]
    free = tuple(i for i, c in enumerate(classes) if c in ("any", "mechanical"))
    return [free] if len(free) > 1 else []


def infer_domains(circuit, components: Mapping[str, object] | None = None) -> dict[str, str]:
    """Return ``{node: domain}`` for every node of ``circuit`` except ``0``.

    ``components``: component definitions by key (default: the library registry)."""
    if components is None:
        from ..library.registry import COMPONENTS as components  # type: ignore[no-redef]
    assert components is not None
    parent: dict[str, str] = {}
    adj: dict[str, list[tuple[str, str]]] = {}

    def find(n: str) -> str:
        parent.setdefault(n, n)
        root = n
        while parent[root] != root:
            root = parent[root]
        while parent[n] != root:
            parent[n], n = root, parent[n]
        return root

    fixed: list[tuple[str, str, object, str]] = []        # node, domain, element, port
    mech: list[tuple[str, object, str]] = []               # node, element, port
    for el in circuit.elements.values():
        comp = components.get(el.kind)
        if comp is None:
            raise InputError(f"{el.name}: unknown component kind '{el.kind}'", el.loc)
        ports = list(comp.ports)   # type: ignore[attr-defined]
        classes = [p.domain for p in ports][:len(el.nodes)]
        for n in el.nodes:
            if n != "0":
                find(n)
        for g in _groups(el.kind, classes):
            nodes = [el.nodes[i] for i in g if i < len(el.nodes) and el.nodes[i] != "0"]
            for a, b in zip(nodes, nodes[1:]):
                if a != b:
                    adj.setdefault(a, []).append((b, el.name))
                    adj.setdefault(b, []).append((a, el.name))
                    ra, rb = find(a), find(b)
                    if ra != rb:
                        parent[ra] = rb
        for i, node in enumerate(el.nodes):
            if node == "0" or i >= len(ports):
                continue
            cls = ports[i].domain
            if cls in FIXED:
                fixed.append((node, cls, el, ports[i].name))
            elif cls == "mechanical":
                mech.append((node, el, ports[i].name))

    def path(a: str, b: str) -> str:
        """Element names on a shortest path from node a to node b."""
        prev: dict[str, tuple[str, str] | None] = {a: None}
        q = deque([a])
        while q:
            n = q.popleft()
            if n == b:
                break
            for m, eln in adj.get(n, []):
                if m not in prev:
                    prev[m] = (n, eln)
                    q.append(m)
        names: list[str] = []
        n = b
        while prev.get(n) is not None:
            p = prev[n]
            assert p is not None
            names.append(p[1])
            n = p[0]
        return ", ".join(reversed(names))

    def reason(node: str, src: tuple[str, str, object, str]) -> str:
        n1, _, el1, port1 = src
        text = f"port '{port1}' of {el1.name} {el1.kind}"  # type: ignore[attr-defined]
        if n1 != node:
            text += f" at node '{n1}', connected through {path(n1, node)}"
        return text

    dom: dict[str, tuple[str, tuple[str, str, object, str]]] = {}
    for item in fixed:
        node, d, el, port = item
        r = find(node)
        if r not in dom:
            dom[r] = (d, item)
            continue
        d1, src = dom[r]
        if d1 != d:
            raise InputError(
                f"node '{node}' is {d1} ({reason(node, src)}) but {el.name} {el.kind} "  # type: ignore[attr-defined]
                f"port '{port}' is {d}", el.loc, HINT)  # type: ignore[attr-defined]
    for node, el, port in mech:
        r = find(node)
        if r not in dom:
            raise InputError(
                f"cannot tell whether node '{node}' is translational or rotational "
                f"({el.name} {el.kind} port '{port}' is mechanical)", el.loc,  # type: ignore[attr-defined]
                "connect the node to a part with a fixed domain (mass, inertia, a source, a "
                "transducer)")
        d1, src = dom[r]
        if d1 == ELECTRICAL.name:
            raise InputError(
                f"node '{node}' is electrical ({reason(node, src)}) but {el.name} {el.kind} "  # type: ignore[attr-defined]
                f"port '{port}' is mechanical", el.loc, HINT)  # type: ignore[attr-defined]
    out: dict[str, str] = {}
    for el in circuit.elements.values():
        for n in el.nodes:
            if n != "0" and n not in out:
                r = find(n)
                out[n] = dom[r][0] if r in dom else ELECTRICAL.name
    return out
