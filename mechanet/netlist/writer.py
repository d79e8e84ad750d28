"""Circuit -> netlist text that reads back to an equal circuit.

The output is flat (subcircuits expanded).  Primitives keep their SPICE letter
(``Element.letter``); a flattened name that does not start with its letter is written the
ngspice way, letter first (``R.X1.R2`` for ``X1.R2``), which the reader turns back into
``X1.R2``.  Library components are X-lines with their keyword and every parameter; numbers are
written with ``repr`` (shortest exact float text) in the parameter's unit (SI for the library);
diode models are ``.model`` cards.  :func:`compare` lists the differences between two circuits
(what a round trip must preserve).
"""
from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from ..units import Unit
from .circuit import Circuit, Element, Measure, Waveform

_VALUE_PARAM = {"R": "r", "L": "l", "C": "c", "E": "gain", "G": "gm", "F": "gain", "H": "r"}
_SIMPLE_PROBE = re.compile(r"^[A-Za-z]+\([^()\s]*\)$")


def _registry() -> Any:
    from ..library import registry
    return registry


def num(x: float) -> str:
    """A float as text that reads back exactly (``repr``); infinities as ``inf``."""
    x = float(x)
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(x)


def _in_unit(x: float, u: Unit | None) -> str:
    if u is None or u.scale == 1.0:
        return num(x)
    return num(x / u.scale)


def _quote(s: str) -> str:
    return f'"{s}"' if any(ch in s for ch in " \t()=,;{}'") else s


def waveform_text(wf: Waveform) -> str:
    """The waveform as written after a source's nodes."""
    pre = f"DC {num(wf.dc)} " if wf.dc is not None and wf.kind != "dc" else ""
    k = wf.kind
    if k == "dc":
        return f"DC {num(wf.args[0] if wf.args else 0.0)}"
    if k in ("sin", "pulse", "exp", "tri"):
        return pre + f"{k.upper()}(" + " ".join(num(a) for a in wf.args) + ")"
    if k == "pwl":
        assert wf.t is not None and wf.y is not None
        pts = " ".join(f"{num(t)} {num(y)}" for t, y in zip(wf.t, wf.y))
        rep = f" r={num(wf.repeat)}" if wf.repeat is not None else ""
        return pre + f"PWL({pts}){rep}"
    if k == "table":
        extra = ""
        if wf.scale != 1.0:
            extra += f" scale={num(wf.scale)}"
        if wf.derivative:
            extra += " deriv=1"
        return pre + f"CSV({wf.origin or ''}{extra})"
    raise ValueError(f"cannot write waveform kind {k!r}")


class _Writer:
    def __init__(self, c: Circuit):
        self.c = c
        self.reg = _registry()
        self.extra_models: dict[str, dict[str, Any]] = {}

    def node(self, n: str) -> str:
        return self.c.node_names.get(n, n)

    def dom(self, el: Element, comp: Any) -> str:
        nodes = el.nodes
        i0 = comp.domain_of_value
        for i in [i0] + [i for i in range(len(nodes)) if i != i0]:
            if i < len(nodes) and nodes[i] != "0":
                return self.c.node_domains.get(nodes[i], "electrical")
        return "electrical"

    def pval(self, el: Element, comp: Any, name: str) -> str:
        prm = comp.param(name)
        u = prm.unit_for(self.dom(el, comp)) if prm is not None else None
        return _in_unit(el.params[name], u)

    def kvs(self, el: Element, comp: Any, skip: set[str]) -> list[str]:
        out = []
        for prm in comp.params:
            if prm.name in skip or prm.name not in el.params:
                continue
            v = el.params[prm.name]
            if isinstance(v, float) and math.isnan(v):
                continue          # a nan default ("same as ...") is re-applied on reading
            out.append(f"{prm.name}={self.pval(el, comp, prm.name)}")
        return out

    def name(self, el: Element, letter: str) -> str:
        if el.name[:1].upper() == letter:
            return el.name
        return f"{letter}.{el.name}"

    def element(self, el: Element) -> str:
        comp = self.reg.COMPONENTS[el.kind]
        nodes = " ".join(self.node(n) for n in el.nodes)
        letter = el.letter
        if letter is None:
            if comp.keyword is None:
                letter = comp.letter or "X"
            else:
                parts = [self.name(el, "X"), nodes, comp.keyword] + self.kvs(el, comp, set())
                if el.waveform is not None:
                    parts.append(waveform_text(el.waveform))
                return " ".join(p for p in parts if p)
        letter = letter.upper()
        name = self.name(el, letter)
        if el.expr is not None:
            key = "VALUE" if letter in "EG" else ("I" if el.kind == "bisource" else "V")
            return f"{name} {nodes} {key}={{{el.expr}}}"
        if letter in "VI":
            wf = el.waveform or Waveform("dc", (0.0,), dc=0.0)
            return f"{name} {nodes} {waveform_text(wf)}"
        if letter == "D":
            model = el.model
            if model is None or model not in self.c.models:
                model = f"_m_{re.sub(r'[^A-Za-z0-9_]', '_', el.name)}"
                m: dict[str, Any] = {"type": "DSW" if el.kind == "sdiode" else "D"}
                m.update(el.params)
                self.extra_models[model] = m
            return f"{name} {nodes} {model}"
        parts = [name, nodes]
        if letter in "FH":
            parts.append(el.refs[0] if el.refs else "")
        vp = _VALUE_PARAM.get(letter)
        if vp and vp in el.params:
            parts.append(self.pval(el, comp, vp))
        parts += self.kvs(el, comp, {vp} if vp else set())
        return " ".join(p for p in parts if p)

    def model(self, name: str, m: dict[str, Any]) -> str:
        typ = str(m.get("type", "D")).upper()
        kv = [f"{k.upper()}={num(v)}" for k, v in m.items()
              if k not in ("type", "kind") and isinstance(v, (int, float)) and v is not None
              and not math.isnan(float(v))]
        return f".model {name} {typ}(" + " ".join(kv) + ")"

    def measure(self, m: Measure) -> str:
        def probe(s: str | None) -> str:
            s = s or ""
            return s if _SIMPLE_PROBE.match(s) else f"par('{s}')"

        if m.func == "param":
            return f".meas tran {m.name} PARAM='{m.expr}'"
        parts = [".meas tran", m.name, m.func.upper()]
        if m.func == "when":
            parts.append(f"{m.when_lhs}={m.when_rhs}")
        else:
            parts.append(probe(m.expr))
            if m.func == "find" and m.when_lhs is not None:
                parts.append(f"WHEN {m.when_lhs}={m.when_rhs}")
        if m.cross is not None:
            parts.append(f"{m.cross.upper()}={m.cross_n if m.cross_n != 'last' else 'LAST'}")
        elif m.cross_n == "last":
            parts.append("LAST")
        for key, val in (("FROM", m.frm), ("TO", m.to), ("AT", m.at)):
            if val is not None:
                parts.append(f"{key}={num(val)}")
        return " ".join(parts)

    def run(self) -> str:
        c = self.c
        title = " ".join((c.title or "").splitlines()) or "mechanet netlist"
        out = [title, "* written by mechanet: flattened netlist"]
        for k, v in c.params.items():
            out.append(f".param {k}={num(v)}")
        body = [self.element(el) for el in c.elements.values()]
        for name, m in c.models.items():
            out.append(self.model(name, m))
        for name, m in self.extra_models.items():
            out.append(self.model(name, m))
        out += body
        for an in c.analyses:
            a = an.args
            if an.kind == "tran":
                words = [num(a["tstep"]), num(a["tstop"])]
                if a.get("tmax") is not None:
                    words += [num(a.get("tstart", 0.0)), num(a["tmax"])]
                elif a.get("tstart"):
                    words.append(num(a["tstart"]))
                if a.get("uic"):
                    words.append("uic")
                out.append(".tran " + " ".join(words))
            elif an.kind == "op":
                out.append(".op")
            elif an.kind == "dc":
                out.append(f".dc {a['source']} {num(a['start'])} {num(a['stop'])} "
                           f"{num(a['step'])}")
        if c.options:
            opts = []
            for k, v in c.options.items():
                if v is True:
                    opts.append(k)
                elif isinstance(v, (int, float)) and not isinstance(v, bool):
                    opts.append(f"{k}={num(v)}")
                else:
                    opts.append(f"{k}={v}")
            out.append(".options " + " ".join(opts))
        if c.ic:
            out.append(".ic " + " ".join(f"v({self.node(n)})={num(v)}" for n, v in c.ic.items()))
        if c.probes:
            out.append(".save " + " ".join(c.probes))
        for m in c.measures:
            out.append(self.measure(m))
        out.append(".end")
        return "\n".join(out) + "\n"


def write(circuit: Circuit) -> str:
    """Netlist text of ``circuit`` (flattened; see the module docstring)."""
    return _Writer(circuit).run()


def _close(a: float, b: float) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    try:
        return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=0.0) or a == b
    except (TypeError, ValueError):
        return a == b


def _wf_diff(a: Waveform | None, b: Waveform | None) -> str | None:
    if a is None or b is None:
        return None if a is None and b is None else "waveform missing on one side"
    if (a.kind, a.derivative, a.origin, a.repeat is None) != \
            (b.kind, b.derivative, b.origin, b.repeat is None):
        return f"waveform {a.kind}/{a.origin} != {b.kind}/{b.origin}"
    if len(a.args) != len(b.args) or not all(_close(x, y) for x, y in zip(a.args, b.args)):
        return f"waveform args {a.args} != {b.args}"
    for x, y in ((a.dc, b.dc), (a.repeat, b.repeat), (a.scale, b.scale)):
        if (x is None) != (y is None) or (x is not None and not _close(x, y)):  # type: ignore
            return f"waveform dc/repeat/scale {x} != {y}"
    for x, y in ((a.t, b.t), (a.y, b.y)):
        if (x is None) != (y is None):
            return "waveform samples missing on one side"
        if x is not None and (len(x) != len(y) or not np.allclose(x, y, rtol=1e-12, atol=0)):  # type: ignore
            return "waveform samples differ"
    return None


def compare(a: Circuit, b: Circuit) -> list[str]:
    """Differences between two circuits in what the writer must preserve (empty = equal):
    elements (kind, nodes, params within 1e-12, waveform, refs, expr, model, letter), node
    domains, analyses, options, probes, measures, initial conditions, params, models."""
    out: list[str] = []
    if list(a.elements) != list(b.elements):
        out.append(f"element names {list(a.elements)} != {list(b.elements)}")
    for name, ea in a.elements.items():
        eb = b.elements.get(name)
        if eb is None:
            continue
        for f in ("kind", "nodes", "refs", "expr", "model", "letter"):
            if getattr(ea, f) != getattr(eb, f):
                out.append(f"{name}.{f}: {getattr(ea, f)!r} != {getattr(eb, f)!r}")
        if set(ea.params) != set(eb.params) or not all(
                _close(ea.params[k], eb.params[k]) for k in ea.params):
            out.append(f"{name}.params: {ea.params} != {eb.params}")
        d = _wf_diff(ea.waveform, eb.waveform)
        if d:
            out.append(f"{name}: {d}")
    if a.node_domains != b.node_domains:
        out.append(f"node domains {a.node_domains} != {b.node_domains}")
    an_a = [(x.kind, x.args) for x in a.analyses]
    an_b = [(x.kind, x.args) for x in b.analyses]
    if len(an_a) != len(an_b) or any(
            ka != kb or set(aa) != set(ab) or not all(
                _close(aa[k], ab[k]) if isinstance(aa[k], float) else aa[k] == ab[k]
                for k in aa) for (ka, aa), (kb, ab) in zip(an_a, an_b)):
        out.append(f"analyses {an_a} != {an_b}")
    for f in ("options", "probes", "ic", "params", "models", "title"):
        va, vb = getattr(a, f), getattr(b, f)
        if isinstance(va, dict):
            same = set(va) == set(vb) and all(
                _close(va[k], vb[k]) if isinstance(va[k], float) else va[k] == vb[k]
                for k in va)
        else:
            same = va == vb
        if not same:
            out.append(f"{f}: {va!r} != {vb!r}")
    ma = [{k: v for k, v in vars(m).items() if k not in ("loc", "locs")} for m in a.measures]
    mb = [{k: v for k, v in vars(m).items() if k not in ("loc", "locs")} for m in b.measures]
    if ma != mb:
        out.append(f"measures {ma} != {mb}")
    return out
