"""Assemble a Circuit into a sympy DAE in modified-nodal form.

Unknowns x: the across variable of every non-reference node, then the unknowns components ask
for (branch currents, spring forces, rotor angle...).  Equations: one through-variable balance
(KCL / d'Alembert) per node, then the components' own equations.  Every equation is linear in the
derivatives, so the DAE is

    M(p) * dx/dt = f(x, t, u, p, s, sig)

with p the parameter vector (runtime arguments, never baked into code), u the source values and
their derivatives at t, and (s, sig) the modes of the switched elements.  A switched element k
(ideal diode, one-way clutch, Coulomb friction) contributes one row

    s_k * (v - vf - ron*i) + (1 - s_k) * (i - sig_k*fc - goff*v) = 0

so that s_k = 1 is "conducting / engaged / stuck" and s_k = 0 "blocking / freewheeling /
slipping with force sig_k*fc".  One compiled kernel therefore serves every mode.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from math import isnan

import sympy as sp

from ..errors import InputError, StructuralError
from ..library import get as get_component
from ..library.base import Component
from ..netlist.circuit import GROUND, Circuit, Element, Waveform

T = sp.Symbol("t", real=True)
GMIN = 1e-12        # S; conductance across exponential junctions (SPICE's GMIN)
GOFF = 1e-12        # through/across; leakage of a blocking switch, keeps floating cuts regular
# Stuck friction creeps: v = CREEP*f (CREEP in (m/s)/N or (rad/s)/(N*m)).  Two frictions stuck
# on one rigid gear train would otherwise be redundant constraints (their split of the load is
# indeterminate and the system singular); the creep, far below any tolerance, determines it.
# Its time constant with an inertia J, J*CREEP, must stay far below the mode-selection trial
# step (1e-10 of the run): 1e-13 gives 1e-13 s per kg (or kg*m^2).
CREEP = 1e-13


class dlimexp(sp.Function):
    """Derivative of limexp: exp(a) below 80, exp(80) above."""


class limexp(sp.Function):
    """exp() continued linearly above 80, so Newton iterates on junctions cannot overflow."""

    def fdiff(self, argindex=1):
        return dlimexp(self.args[0])


@dataclass
class Switch:
    """A switched element: index of its mode row, its across expr v and through unknown i."""

    name: str
    kind: str               # "diode" (diode, clutch) or "friction"
    row: int
    v: sp.Expr
    i: sp.Symbol
    vf: sp.Expr
    ron: sp.Expr
    fc: sp.Expr
    fs: sp.Expr
    driven: bool = False    # friction whose relative velocity sources impose: it never sticks


@dataclass
class Source:
    element: str
    waveform: Waveform
    u: sp.Symbol            # value
    du: sp.Symbol           # first derivative
    ddu: sp.Symbol          # second derivative


@dataclass
class EnergyTerm:
    """kind: "supply" (power delivered to the circuit, W), "loss" (power dissipated, W) or
    "store" (stored energy, J)."""

    element: str
    kind: str
    label: str
    expr: sp.Expr


@dataclass
class System:
    circuit: Circuit
    x: list[sp.Symbol]
    dx: list[sp.Symbol]
    names: list[str]                       # readable name of each unknown
    units: list[str]
    M: sp.Matrix
    f: list[sp.Expr]
    params: list[sp.Symbol]
    param_keys: list[tuple[str, str]]      # (element, parameter) of each runtime parameter
    param_values: list[float]
    sources: list[Source]
    switches: list[Switch]
    s: list[sp.Symbol]
    sig: list[sp.Symbol]
    outputs: dict[str, tuple[sp.Expr, str]]
    energy: list[EnergyTerm]
    node_index: dict[str, int]
    structural: dict[str, float] = field(default_factory=dict)
    integrators: list[tuple[int, int]] = field(default_factory=list)  # (unknown, row)
    limiters: list[tuple[int, sp.Expr, sp.Expr]] = field(default_factory=list)  # (x, vt, vcrit)

    @property
    def n(self) -> int:
        return len(self.x)

    def structure_key(self) -> str:
        """Identity of what the compiled kernels depend on (not parameter values)."""
        return sp.srepr((self.M, self.f, self.x, self.params, [s.u for s in self.sources],
                         self.limiters,
                         [(w.v, w.i) for w in self.switches], sorted(self.outputs),
                         [(e.element, e.kind, e.label, e.expr) for e in self.energy]))


class Builder:
    """What a component's ``stamp`` writes through (see mechanet.library.base).

    Ports are addressed by index into the element's nodes, or by node name (``"0"``).
    """

    def __init__(self, asm: "_Assembly", el: Element, comp: Component):
        self._a = asm
        self.el = el
        self.component = comp
        self.t = T
        self.gmin = GMIN

    # -- variables ----------------------------------------------------------------------------
    def _node(self, port) -> str:
        if isinstance(port, int):
            return self.el.nodes[port]
        if port == GROUND:
            return GROUND
        return port

    def v(self, port) -> sp.Expr:
        """Across variable of a port (voltage, velocity, angular speed)."""
        return self._a.across(self._node(port))

    def p(self, name: str) -> sp.Expr:
        """Runtime parameter symbol (or a structural constant)."""
        return self._a.param(self.el, self.component, name)

    def unknown(self, tag: str, differential: bool = False, unit: str | None = None,
                port: int = 0) -> sp.Symbol:
        """A new unknown; its unit defaults to the through unit of ``port``'s domain."""
        x = self._a.new_unknown(f"{self.el.name}.{tag}")
        if unit is None:
            from ..analogies import DOMAINS

            node = self.el.nodes[port] if port < len(self.el.nodes) else GROUND
            unit = DOMAINS[self._a.domain_of(node)].through_unit if node != GROUND else ""
        self._a.units[-1] = unit
        return x

    def junction(self, tag: str, vt, vcrit) -> sp.Symbol:
        """An unknown junction voltage whose Newton updates are limited as SPICE limits pn
        junctions (``vt``: n*kT/q, ``vcrit``: where the exponential takes off), so that an
        iterate never lands far into forward bias."""
        x = self._a.new_unknown(f"{self.el.name}.{tag}")
        self._a.units[-1] = "V"
        self._a.limiters.append((x, sp.sympify(vt), sp.sympify(vcrit)))
        return x

    def integrator(self, tag: str, rate) -> sp.Symbol:
        """A kinematic state x with dx/dt = rate (rotor angle, position).  It has no DC
        operating point of its own: .op keeps it at its initial value."""
        x = self._a.new_unknown(f"{self.el.name}.{tag}")
        self._a.units[-1] = "m" if self._a.domain_of(self.el.nodes[0]) == "translational" \
            else "rad"
        row = self.eq(self.d(x) - rate)
        self._a.integrators.append((self._a.x.index(x), row))  # row: index in eqs
        return x

    def internal_node(self, tag: str) -> str:
        name = f"{self.el.name.lower()}#{tag}"   # node names are lower case
        self._a.across(name, create=True, domain=self._a.domain_of(self.el.nodes[0]))
        return name

    def d(self, sym: sp.Symbol) -> sp.Symbol:
        return self._a.dsym[sym]

    def ddt(self, expr: sp.Expr) -> sp.Expr:
        """Time derivative of an expression linear in the unknowns.  Nodes whose across
        variable is fixed by independent sources use the sources' exact derivatives (index
        reduction of mass-on-velocity-source loops)."""
        return self._a.ddt(sp.sympify(expr))

    def u(self) -> sp.Symbol:
        return self._a.source(self.el).u

    def du(self) -> sp.Symbol:
        return self._a.source(self.el).du

    def limexp(self, arg: sp.Expr) -> sp.Expr:
        return limexp(arg)

    def expr(self, text) -> sp.Expr:
        """A behavioural expression (text or parsed) as sympy.  One that sympy folds to an
        infinity, nan or a non-real number (``1/0`` is ``zoo``, ``v(x)/0`` is ``zoo*v(x)``,
        ``sqrt(-1)`` is ``I``) is refused here, where the element's location is known: it is
        the same value at every time and state, so no simulation of it can mean anything."""
        from ..netlist.expr import to_sympy  # behavioural sources only

        resolver = _ExprResolver(self._a)
        out = to_sympy(text, resolver, self.el.loc)
        bad = _not_finite(out)
        if bad:
            from ..netlist.expr import parse_expr

            # elements carry the canonical text (parameters substituted): its own tree gives
            # the cause; columns in it would not match the netlist line, so none are named
            tree = parse_expr(text, self.el.loc, behavioural=True) if isinstance(text, str) \
                else text
            cause = _culprit(tree, resolver, bad) or "it is the same value for every input"
            raise InputError(
                f"{self.el.name}: the expression {{{_clip_expr(tree.text)}}} is {bad} "
                f"({cause})", self.el.loc,
                "a behavioural expression must be finite and real for some values of its "
                "inputs: check divisions, log() and sqrt() arguments")
        return out

    def current_of(self, name: str) -> sp.Symbol:
        return self._a.current_ref(name.lower(), self.el)

    # -- equations ----------------------------------------------------------------------------
    def flow(self, a, b, expr) -> None:
        """Through variable ``expr`` enters the element at port a and leaves it at port b."""
        self._a.kcl_add(self._node(a), expr)
        self._a.kcl_add(self._node(b), -expr)

    def eq(self, expr) -> int:
        self._a.eqs.append(sp.sympify(expr))
        return len(self._a.eqs) - 1

    def through(self, expr) -> None:
        self._a.throughs[self.el.name.lower()] = sp.sympify(expr)

    def switch(self, kind: str, v, i, vf=0, ron=0, fc=0, fs=None) -> None:
        k = len(self._a.switches)
        s, sig = sp.Symbol(f"s{k}"), sp.Symbol(f"sig{k}")
        vf, ron, fc = sp.sympify(vf), sp.sympify(ron), sp.sympify(fc)
        fs = fc if fs is None else sp.sympify(fs)
        if kind == "friction" and ron == 0:
            ron = sp.Float(CREEP)
        row = self.eq(s * (v - vf - ron * i) + (1 - s) * (i - sig * fc - GOFF * (v - vf)))
        v = sp.sympify(v)
        # A friction between nodes whose velocities are all imposed by sources cannot stick
        # (the stuck constraint would repeat the sources' equations): it only slips, and its
        # direction follows the imposed relative velocity.
        driven = kind == "friction" and all(self._a.node_of.get(sym) in self._a.fixed
                                            for sym in v.free_symbols)
        self._a.switches.append(Switch(self.el.name, kind, row, v, i, vf, ron, fc, fs, driven))
        self._a.s.append(s)
        self._a.sig.append(sig)

    def supply(self, expr, label: str = "source") -> None:
        self._a.energy.append(EnergyTerm(self.el.name, "supply", label, sp.sympify(expr)))

    def loss(self, expr, label: str = "loss") -> None:
        self._a.energy.append(EnergyTerm(self.el.name, "loss", label, sp.sympify(expr)))

    def store(self, expr, label: str = "stored") -> None:
        self._a.energy.append(EnergyTerm(self.el.name, "store", label, sp.sympify(expr)))

    def output(self, name: str, expr, unit: str) -> None:
        self._a.outputs[f"{name}({self.el.name})".lower()] = (sp.sympify(expr), unit)


_NONFINITE = (sp.zoo, sp.oo, -sp.oo, sp.nan)


def _not_finite(e) -> str:
    """'not finite' or 'not real' for an expression sympy has folded to an infinity, nan or a
    non-real value (for every value of its symbols), else ''."""
    e = sp.sympify(e)
    if e.has(*_NONFINITE):
        return "not finite"
    # I appears only from a constant's square root/log of a negative number; a constant like
    # (-8)**(1/3) has no I atom but is still known to be non-real
    if e.has(sp.I) or (not e.free_symbols and e.is_real is False):
        return "not real"
    return ""


def _clip_expr(text: str, most: int = 60) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= most else text[:most - 3] + "..."


def _culprit(expr, resolver, bad: str) -> str | None:
    """Why a parsed behavioural expression is not finite/real: the innermost operation whose
    value already is (``division by zero``, ``log() of 0``), found by converting the subtrees
    bottom-up (only on this error path)."""
    from ..netlist.expr import Bin, Call, Expr, Unary, to_sympy

    def children(n):
        if isinstance(n, Bin):
            return (n.a, n.b)
        if isinstance(n, Call):
            return n.args
        if isinstance(n, Unary):
            return (n.x,)
        return ()

    def conv(n):
        return to_sympy(Expr(expr.text, expr.loc, n), resolver, expr.loc)

    def find(n):
        for c in children(n):
            hit = find(c)
            if hit is not None:
                return hit
        return n if _not_finite(conv(n)) else None

    n = find(expr.tree)
    if n is None:
        return None
    if isinstance(n, Bin) and n.op == "/":
        if _not_finite(conv(n.b)) == "" and sp.sympify(conv(n.b)).is_zero:
            return "division by zero"
    if isinstance(n, Bin) and n.op in ("^", "**"):
        if _not_finite(conv(n)) == "not real":
            return "a negative number to a fractional power"
        return "0 to a negative power"
    if isinstance(n, Call) and all(not sp.sympify(conv(a)).free_symbols for a in n.args):
        args = ", ".join(_clip_expr(sp.sstr(conv(a)), 20) for a in n.args)
        what = "infinite or undefined" if _not_finite(conv(n)) == "not finite" else "not real"
        return f"{n.func}({args}) is {what}"
    return None


class _ExprResolver:
    def __init__(self, asm: "_Assembly"):
        self._a = asm

    def voltage(self, node: str) -> sp.Expr:
        node = node.lower()
        if node not in self._a.node_index and node != GROUND:
            raise InputError(f"behavioural expression refers to unknown node '{node}'")
        return self._a.across(node)

    def current(self, element: str) -> sp.Expr:
        return self._a.current_ref(element.lower(), None)

    def time(self) -> sp.Expr:
        return T


class _Assembly:
    def __init__(self, circuit: Circuit, fixed: dict[str, sp.Expr]):
        self.c = circuit
        self.fixed = fixed     # node -> expression in source symbols (value, derivative)
        self.x: list[sp.Symbol] = []
        self.names: list[str] = []
        self.units: list[str] = []
        self.dsym: dict[sp.Symbol, sp.Symbol] = {}
        self.node_index: dict[str, int] = {}
        self.kcl: list[sp.Expr] = []
        self.eqs: list[sp.Expr] = []
        self.params: list[sp.Symbol] = []
        self.param_keys: list[tuple[str, str]] = []
        self.param_values: list[float] = []
        self.structural: dict[str, float] = {}
        self.sources: dict[str, Source] = {}
        self.switches: list[Switch] = []
        self.s: list[sp.Symbol] = []
        self.sig: list[sp.Symbol] = []
        self.outputs: dict[str, tuple[sp.Expr, str]] = {}
        self.energy: list[EnergyTerm] = []
        self.throughs: dict[str, sp.Expr] = {}
        self.refs: dict[str, sp.Symbol] = {}
        self.internal_domains: dict[str, str] = {}
        self.integrators: list[tuple[int, int]] = []
        self.limiters: list[tuple[sp.Symbol, sp.Expr, sp.Expr]] = []
        self.kcl_row: dict[str, int] = {}
        self.node_of: dict[sp.Symbol, str] = {}
        for node in circuit.nodes:
            if node != GROUND:
                self.across(node, create=True)

    def domain_of(self, node: str) -> str:
        return self.c.node_domains.get(node) or self.internal_domains.get(node, "electrical")

    def across(self, node: str, create: bool = False, domain: str | None = None) -> sp.Expr:
        if node == GROUND:
            return sp.Integer(0)
        idx = self.node_index.get(node)
        if idx is None:
            if not create:
                raise StructuralError(f"unknown node '{node}'")
            if domain:
                self.internal_domains[node] = domain
            from ..analogies import DOMAINS

            sym = self.new_unknown(f"{DOMAINS[self.domain_of(node)].across.lower()}({node})",
                                   node=node)
            self.node_of[sym] = node
            idx = self.node_index[node] = len(self.x) - 1
            self.kcl_row[node] = len(self.kcl)
            self.kcl.append(sp.Integer(0))
        return self.x[idx]

    def new_unknown(self, name: str, node: str | None = None) -> sp.Symbol:
        k = len(self.x)
        sym = sp.Symbol(f"x{k}", real=True)
        self.x.append(sym)
        self.dsym[sym] = sp.Symbol(f"dx{k}", real=True)
        self.names.append(name)
        if node is not None:
            from ..analogies import DOMAINS

            self.units.append(DOMAINS[self.domain_of(node)].across_unit)
        else:
            self.units.append("")
        return sym

    def kcl_add(self, node: str, expr) -> None:
        if node == GROUND:
            return
        self.across(node)
        self.kcl[self.kcl_row[node]] += expr

    def param(self, el: Element, comp: Component, name: str) -> sp.Expr:
        spec = comp.param(name)
        if spec is None:
            raise KeyError(f"component {comp.key} has no parameter {name}")
        value = el.params.get(spec.name, spec.default)
        if value is not None and isinstance(value, float) and isnan(value) and spec.name == "fs":
            return self.param(el, comp, "fc")
        if value is None:
            raise InputError(f"{el.name}: parameter '{spec.name}' is required", el.loc)
        value = float(value)
        if spec.structural or value == 0.0:
            # Zero parameters are structural: they remove terms (RS = 0 drops a node, VF = 0
            # an offset), so they are baked in; setting them non-zero later recompiles.
            self.structural[f"{el.name}.{spec.name}"] = value
            return sp.Integer(int(value)) if value == int(value) else sp.Float(value)
        key = (el.name, spec.name)
        if key in self.param_keys:
            return self.params[self.param_keys.index(key)]
        sym = sp.Symbol(f"p{len(self.params)}", real=True)
        self.params.append(sym)
        self.param_keys.append(key)
        self.param_values.append(value)
        return sym

    def source(self, el: Element) -> Source:
        src = self.sources.get(el.name)
        if src is None:
            k = len(self.sources)
            wf = el.waveform or Waveform("dc", (0.0,))
            src = Source(el.name, wf, sp.Symbol(f"u{k}"), sp.Symbol(f"du{k}"),
                         sp.Symbol(f"ddu{k}"))
            self.sources[el.name] = src
        return src

    def ddt(self, expr: sp.Expr) -> sp.Expr:
        out = sp.Integer(0)
        for sym in expr.free_symbols:
            if sym in self.dsym:
                coeff = sp.diff(expr, sym)
                if coeff.free_symbols & set(self.dsym):
                    raise StructuralError("ddt() of an expression not linear in the unknowns")
                node = self.node_of.get(sym)
                if node in self.fixed:
                    out += coeff * self.fixed[node]
                else:
                    out += coeff * self.dsym[sym]
        return out

    def current_ref(self, name: str, user: Element | None) -> sp.Symbol:
        if name not in self.c.elements and name not in {k.lower() for k in self.c.elements}:
            loc = user.loc if user else None
            raise InputError(f"'{name}' is not an element of the circuit", loc,
                             "current-controlled sources name a voltage source, e.g. F1 a b V1 2")
        sym = self.refs.get(name)
        if sym is None:
            sym = self.refs[name] = sp.Symbol(f"iref_{len(self.refs)}")
        return sym


def assemble(circuit: Circuit, fixed_nodes: dict[str, sp.Expr] | None = None) -> System:
    """Build the sympy DAE of ``circuit``.  ``fixed_nodes`` maps nodes whose across variable is
    imposed by independent sources to the exact derivative expression (from
    ``solvers.structure``)."""
    asm = _Assembly(circuit, {})
    # Pre-create sources so that fixed-node derivative expressions can name them.
    for el in circuit.elements.values():
        if get_component(el.kind).source:
            asm.source(el)
    if fixed_nodes:
        def param(el: Element, name: str) -> sp.Expr:
            return asm.param(el, get_component(el.kind), name)
        asm.fixed = {node: fn(asm.sources, param) for node, fn in fixed_nodes.items()}
    for el in circuit.elements.values():
        comp = get_component(el.kind)
        comp.stamp(el, Builder(asm, el, comp))
    # Resolve controlling-current references now that every element declared its through var.
    subs = {}
    for name, sym in asm.refs.items():
        key = next((k for k in asm.throughs if k == name), None)
        if key is None:
            raise InputError(f"element '{name}' has no through variable to control a source")
        subs[sym] = asm.throughs[key]
    eqs = [e.subs(subs) if subs else e for e in asm.kcl + asm.eqs]
    for w in asm.switches:
        w.row += len(asm.kcl)
    n = len(asm.x)
    if len(eqs) != n:
        raise StructuralError(f"{len(eqs)} equations for {n} unknowns (internal inconsistency)")
    dx = [asm.dsym[s] for s in asm.x]
    M = sp.zeros(n, n)
    f = []
    dxset = set(dx)
    no_dx = {d: 0 for d in dx}
    for r, e in enumerate(eqs):
        if not (e.free_symbols & dxset):
            f.append(-e)
            continue
        e = sp.expand(e)
        for c, d in enumerate(dx):
            if d in e.free_symbols:
                coeff = sp.diff(e, d)
                if coeff.free_symbols & dxset:
                    raise StructuralError(f"equation {r} is not linear in the derivatives")
                M[r, c] = coeff
        # The equation is linear in dx: what remains at dx = 0 is the rest (subtracting
        # coeff*dx term by term leaves uncancelled sums that sympy does not combine).
        f.append(-e.xreplace(no_dx))
    outputs: dict[str, tuple[sp.Expr, str]] = {}
    from ..analogies import DOMAINS

    for node, idx in asm.node_index.items():
        dom = DOMAINS[asm.domain_of(node)]
        outputs[f"{dom.across.lower()}({node})"] = (asm.x[idx], dom.across_unit)
    for name, expr in asm.throughs.items():
        el = circuit.elements.get(name) or next(
            e for k, e in circuit.elements.items() if k.lower() == name)
        dom = DOMAINS[asm.domain_of(el.nodes[0])] if el.nodes[0] != GROUND else DOMAINS[
            asm.domain_of(next((nd for nd in el.nodes if nd != GROUND), GROUND))
            if any(nd != GROUND for nd in el.nodes) else "electrical"]
        outputs[f"{dom.through.lower()}({name})"] = (expr.subs(subs) if subs else expr,
                                                    dom.through_unit)
    for k, (expr, unit) in asm.outputs.items():
        outputs[k] = (expr.subs(subs) if subs else expr, unit)
    energy = [EnergyTerm(t.element, t.kind, t.label, t.expr.subs(subs) if subs else t.expr)
              for t in asm.energy]
    return System(circuit, asm.x, dx, asm.names, asm.units, M, f, asm.params, asm.param_keys,
                  asm.param_values, list(asm.sources.values()), asm.switches, asm.s, asm.sig,
                  outputs, energy, dict(asm.node_index), asm.structural,
                  [(var, len(asm.kcl) + row) for var, row in asm.integrators],
                  [(asm.x.index(x), vt, vc) for x, vt, vc in asm.limiters])


def format_equations(system: System, latex: bool = False) -> str:
    """The DAE as text: unknowns, then one line per equation M*dx = f."""
    names = {s: sp.Symbol(n) for s, n in zip(system.x, system.names)}
    dnames = {d: sp.Symbol(f"d/dt {n}") for d, n in zip(system.dx, system.names)}
    pnames = {p: sp.Symbol(f"{e}.{k}") for p, (e, k) in zip(system.params, system.param_keys)}
    unames = {}
    for s in system.sources:
        unames[s.u] = sp.Symbol(f"u_{s.element}(t)")
        unames[s.du] = sp.Symbol(f"u'_{s.element}(t)")
        unames[s.ddu] = sp.Symbol(f"u''_{s.element}(t)")
    sub = {**names, **dnames, **pnames, **unames}
    lines = ["unknowns:"]
    for name, unit in zip(system.names, system.units):
        lines.append(f"  {name}" + (f" [{unit}]" if unit else ""))
    lines.append("equations (0 = ...):")
    for r in range(system.n):
        lhs = sum((system.M[r, c] * system.dx[c] for c in range(system.n)
                   if system.M[r, c] != 0), sp.Integer(0))
        e = (lhs - system.f[r]).subs(sub)
        lines.append(f"  [{r + 1}] " + (sp.latex(e) if latex else sp.sstr(e)) + " = 0")
    if system.switches:
        lines.append("switched elements (s = 1 conducting/engaged/stuck, 0 blocking/slipping):")
        for k, sw in enumerate(system.switches):
            lines.append(f"  s{k}: {sw.name} ({sw.kind}) row [{sw.row + 1}]")
    return "\n".join(lines)
