"""Syntax tree -> :class:`~mechanet.netlist.circuit.Circuit`.

Steps: top-level ``.param`` (with overrides) -> flatten subcircuits (hierarchical names
``X1.R2``, internal nodes ``X1.n3``, node ``0`` global) -> look up components -> infer node
domains (:func:`mechanet.analogies.connect.infer_domains`) -> read values in the unit of each
parameter for its node's domain, apply defaults, check bounds -> waveforms, models, controlling
sources, behavioural expressions -> control cards.

Names compare case-insensitively; a node or element keeps the spelling of its first
appearance (``Nut`` and ``nut`` are one node, spelled ``Nut``).  ``gnd`` is node ``0``.
"""
from __future__ import annotations

import csv
import difflib
import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Union

import numpy as np

from ..analogies.connect import infer_domains
from ..analogies.domains import DOMAINS
from ..errors import InputError, InputWarning, Loc
from ..library.base import Component, Param
from ..units import Unit, unit
from .circuit import GROUND, TRI_ROUND, Analysis, Circuit, Element, Measure, Waveform
from .expr import Expr, Num, ParamDef, canonical, evaluate, parse_expr, resolve
from .parser import (KV, DotCard, ElementCard, Group, Item, ModelCard, ParamCard, SubcktDef,
                     TitleCard, Word, item_text, is_literal)
from .quoting import clip as _clip, q as _q, qpath as _qpath
from .values import (CONTROL, PARAM, SPICE_LINE, X_LINE, Quantity, check_ascii_digits, fmt,
                     read_value, split_number, to_unit)

MAX_SUBCKT_DEPTH = 64
PRIMITIVE_VALUE = {"R": "r", "L": "l", "C": "c", "E": "gain", "G": "gm", "F": "gain", "H": "r"}
ACROSS_SOURCES = {"vsource", "velocity", "speed", "position", "angle"}
SIGNAL_UNITS = {"velocity": "m/s", "speed": "rad/s", "force": "N", "torque": "N*m",
                "position": "m", "angle": "rad"}
KNOWN_OPTIONS = {"reltol", "abstol", "vntol", "method"}
PROBE_FUNCS = {"v": "node", "vel": "node", "pos": "node", "w": "node", "ang": "node",
               "i": "element", "f": "element", "t": "element"}
MEAS_FUNCS = {"avg", "rms", "min", "max", "pp", "integ", "find", "when"}
LETTERS = "RLCVIDEGFHBX"
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*$")
_CELL = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?$", re.ASCII)
_S = unit("s")


def _registry() -> Any:
    from ..library import registry
    return registry


@dataclass
class _Raw:
    """A literal number token, read once the declared unit is known."""

    text: str
    loc: Loc


_Val = Union[Quantity, _Raw]


@dataclass
class _Scope:
    prefix: str
    env: dict[str, Quantity]
    ports: dict[str, str]                  # lower port name -> node in the parent
    subckts: dict[str, SubcktDef]
    stack: tuple[str, ...] = ()


@dataclass
class _Pending:
    """What an element still needs once node domains are known."""

    el: Element
    comp: Component
    context: str
    values: list[tuple[Param, _Val, Loc]] = field(default_factory=list)
    wave: list[Item] | None = None
    wave_loc: Loc | None = None
    scope: _Scope | None = None
    refs: list[tuple[str, Loc]] = field(default_factory=list)
    expr: Expr | None = None
    model: Word | None = None


def _hint_close(word: str, options: list[str], default: str) -> str:
    close = difflib.get_close_matches(word.lower(), [o.lower() for o in options], 1)
    if close:
        for o in options:
            if o.lower() == close[0]:
                return f"did you mean {_q(o)}?"
    return default


class Elaborator:
    def __init__(self, deck: Any, overrides: Mapping[str, float] | None = None):
        self.deck = deck
        self.overrides = dict(overrides or {})
        self.reg = _registry()
        self.circuit = Circuit(title=deck.title, source=deck.file)
        self.node_spelling: dict[str, str] = {}
        self.el_lower: dict[str, Element] = {}
        self.pending: list[_Pending] = []
        self.models: dict[str, ModelCard] = {}
        self.controls: list[DotCard] = []
        self.shadow_warned: set[int] = set()
        self.tstep: float | None = None
        self.tstop: float | None = None
        self.top_env: dict[str, Quantity] = {}

    # ------------------------------------------------------------------ entry
    def run(self) -> Circuit:
        cards = self.deck.cards
        self._collect_models(cards)
        top_params: list[ParamDef] = []
        for c in cards:
            if isinstance(c, ParamCard):
                top_params.extend(c.defs)
            elif isinstance(c, TitleCard):
                self.circuit.title = c.text
            elif isinstance(c, DotCard):
                self.controls.append(c)
        self._apply_overrides(top_params)
        env = resolve(top_params, {})
        self.top_env = env
        spelled: dict[str, str] = {}
        for d in top_params:
            spelled.setdefault(d.name.lower(), d.name)
        self.circuit.params = {spelled[k]: v.value for k, v in env.items()}
        scope = _Scope("", env, {}, self._subckt_defs(cards, {}))
        self._expand(cards, scope)
        for c in self.controls:
            if c.name == "tran":
                self._tran(c, env)
        self._resolve_refs()
        self.circuit.node_domains = infer_domains(self.circuit, self.reg.COMPONENTS)
        for p in self.pending:
            self._finish(p)
        for c in self.controls:
            if c.name != "tran":
                getattr(self, "_" + c.name)(c, env)
        self.circuit.node_names = dict(self.node_spelling)
        self.circuit.end_loc = getattr(self.deck, "end", None)
        return self.circuit

    # ----------------------------------------------------------- collection
    def _collect_models(self, cards: list[Any]) -> None:
        for c in cards:
            if isinstance(c, ModelCard):
                if c.name.low in self.models:
                    first = self.models[c.name.low]
                    raise InputError(f"model {_q(c.name.text)} is defined twice", c.name.loc,
                                     f"first definition at {first.loc}")
                self.models[c.name.low] = c
            elif isinstance(c, SubcktDef):
                self._collect_models(c.body)

    def _subckt_defs(self, cards: list[Any], outer: dict[str, SubcktDef]
                     ) -> dict[str, SubcktDef]:
        defs = dict(outer)
        local: dict[str, SubcktDef] = {}
        for c in cards:
            if isinstance(c, SubcktDef):
                if c.name.low in local:
                    raise InputError(f"subcircuit {_q(c.name.text)} is defined twice",
                                     c.name.loc, f"first definition at {local[c.name.low].loc}")
                local[c.name.low] = c
                if self.reg.by_keyword(c.name.low) is not None and id(c) not in self.shadow_warned:
                    self.shadow_warned.add(id(c))
                    warnings.warn(InputWarning(
                        f"subcircuit {_q(c.name.text)} hides the library component of that name "
                        "on X lines", c.name.loc), stacklevel=2)
        defs.update(local)
        return defs

    def _apply_overrides(self, defs: list[ParamDef]) -> None:
        if not self.overrides:
            return
        names = {d.name.lower(): d for d in defs}
        for key, val in self.overrides.items():
            low = str(key).lower()
            if low not in names:
                raise InputError(f"no top-level .param {_q(key)} to override", None,
                                 _hint_close(low, [d.name for d in defs],
                                             "overrides replace values of top-level .param "
                                             "cards"))
            try:
                v = float(val)
            except (TypeError, ValueError):
                raise InputError(f"override {key}={val!r} is not a number", None) from None
            if not math.isfinite(v):
                raise InputError(f"override {key}={val!r} is not finite", None)
            for d in defs:
                if d.name.lower() == low:
                    d.expr = Expr(repr(v), d.expr.loc, Num(v, None, repr(v), 0))

    # ------------------------------------------------------------ flattening
    def _node(self, w: Word, scope: _Scope) -> str:
        if w.kind != "word" or w.text in ("(", ")", "="):
            raise InputError(f"{_q(w.text)} is not a node name", w.loc)
        low = w.low
        if low in ("0", "gnd"):
            return GROUND
        if low in scope.ports:
            return scope.ports[low]
        full = scope.prefix + w.text
        self.node_spelling.setdefault(full.lower(), full)
        return full.lower()

    def _expand(self, cards: list[Any], scope: _Scope) -> None:
        for c in cards:
            if isinstance(c, ElementCard):
                self._element(c, scope)
            elif isinstance(c, DotCard) and scope.prefix:
                raise InputError(f".{c.name} inside a subcircuit", c.loc,
                                 "control cards belong to the top level")
            elif isinstance(c, TitleCard) and scope.prefix:
                raise InputError(".title inside a subcircuit", c.loc)

    def _value(self, item: Item, scope: _Scope, behavioural: bool = False) -> _Val:
        if isinstance(item, KV):
            raise InputError(f"unexpected {_q(item_text(item))}", item.loc)
        if isinstance(item, Group):
            raise InputError(f"{_q(item_text(item))} is not a value", item.loc,
                             "write expressions in braces: {sqrt(2)*k}")
        if item.kind == "string":
            raise InputError(f'{_q(item.text)} is not a value', item.loc,
                             "write a number or {expression}")
        if item.kind == "word":
            if is_literal(item.text):
                return _Raw(item.text, item.loc)
            check_ascii_digits(item.text, item.loc)
            if not _NAME.match(item.text):
                # A bare word is one value: a number or a parameter's name.  SPICE reads no
                # number in '--1' or '1+1'; taking them as expressions would accept typos
                # ('1+1' for '1e1') without a word.  Expressions are written in braces.
                if split_number(item.text) is not None \
                        and not any(op in item.text[1:] for op in "+-*/^"):
                    read_value(item.text, item.loc, None, PARAM)   # "not a number: ..."
                raise InputError(f"{_q(item.text)} is not a number or a parameter name",
                                 item.loc, "write an expression in braces: "
                                           f"{{{_clip(item.text)}}}")
        loc = item.loc if item.kind == "word" else Loc(item.loc.file, item.loc.line,
                                                        item.loc.col + 1)
        ex = parse_expr(item.text, loc, behavioural)
        q = evaluate(ex, scope.env)
        return Quantity(q.value, q.dim, q.text if q.alt else item_text(item), q.alt)

    def _final(self, v: _Val, u: Unit | None, context: str, name: str | None) -> float:
        if isinstance(v, _Raw):
            return read_value(v.text, v.loc, u, context, name).value
        return to_unit(v, u, None, name)

    def _final_at(self, v: _Val, u: Unit | None, context: str, name: str | None,
                  loc: Loc) -> float:
        if isinstance(v, _Raw):
            return read_value(v.text, v.loc, u, context, name).value
        return to_unit(v, u, loc, name)

    def _new_element(self, card: ElementCard, scope: _Scope, comp: Component,
                     nodes: list[str], context: str) -> _Pending:
        text = card.name.text
        if re.match(r"[A-Za-z]\.", text) and "." in text[2:] and text[0].upper() == card.letter:
            text = text[2:]        # the writer's spelling of a flattened name: R.X1.R2
        name = scope.prefix + text
        if name.lower() in self.el_lower:
            first = self.el_lower[name.lower()]
            raise InputError(f"element {_q(name)} is defined twice", card.name.loc,
                             f"first definition at {first.loc}")
        el = Element(name, comp.key, tuple(nodes), loc=card.loc,
                     letter=card.letter if card.letter != "X" else None)
        self.el_lower[name.lower()] = el
        self.circuit.add(el)
        p = _Pending(el, comp, context, scope=scope)
        self.pending.append(p)
        return p

    def _split(self, items: list[Item]) -> tuple[list[Union[Word, Group]], list[KV]]:
        pos: list[Union[Word, Group]] = []
        kvs: list[KV] = []
        for it in items:
            if isinstance(it, KV):
                kvs.append(it)
            else:
                pos.append(it)
        return pos, kvs

    def _nodes(self, card: ElementCard, pos: list[Union[Word, Group]], n: int,
               scope: _Scope, what: str) -> list[str]:
        if len(pos) < n:
            at = pos[-1].loc if pos else card.name.loc
            raise InputError(f"{_clip(card.name.text)} needs {n} nodes ({what}), found {len(pos)}",
                             at if pos else card.loc,
                             f"write {_clip(card.name.text)} "
                             + " ".join(f"n{i + 1}" for i in range(n))
                             + " ...")
        out = []
        for it in pos[:n]:
            if not isinstance(it, Word):
                raise InputError(f"{_q(item_text(it))} is not a node name", it.loc,
                                 f"{_clip(card.name.text)} needs {n} nodes first")
            out.append(self._node(it, scope))
        return out

    def _element(self, card: ElementCard, scope: _Scope) -> None:
        letter = card.letter
        if letter not in LETTERS:
            raise InputError(f"unknown element letter {_q(card.name.text[0])} in "
                             f"{_q(card.name.text)}", card.name.loc,
                             "elements: R L C V I D E G F H B, X for subcircuits and library "
                             "components (Xm1 n mass m=1)")
        pos, kvs = self._split(card.items)
        if letter == "X":
            return self._xline(card, pos, kvs, scope)
        if letter in "EG" and any(isinstance(k.key, Word) and k.key.low == "value" for k in kvs):
            return self._behavioural(card, pos, kvs, scope,
                                     "bvsource" if letter == "E" else "bisource", "value")
        if letter == "B":
            return self._behavioural(card, pos, kvs, scope, None, None)
        if letter == "D":
            return self._diode(card, pos, kvs, scope)
        comp = self.reg.by_letter(letter)
        if comp is None:  # pragma: no cover - the registry defines every letter
            raise InputError(f"no component for letter {letter}", card.loc)
        nports = len(comp.ports)
        if letter in "FH":
            nports = 2
        nodes = self._nodes(card, pos, nports, scope, ", ".join(p.name for p in comp.ports))
        rest = pos[nports:]
        p = self._new_element(card, scope, comp, nodes, SPICE_LINE)
        if letter in "VI":
            p.wave = list(rest) + list(kvs)
            p.wave_loc = rest[0].loc if rest else card.loc
            if not rest and not kvs:
                raise InputError(f"{_clip(card.name.text)} needs a value or waveform", card.loc,
                                 f"write {_clip(card.name.text)} n+ n- 5 or ... SIN(0 1 50)")
            return
        if letter in "FH":
            if not rest or not isinstance(rest[0], Word) or rest[0].kind != "word":
                raise InputError(f"{_clip(card.name.text)} needs the name of its controlling "
                                 "voltage source", rest[0].loc if rest else card.loc,
                                 f"write {_clip(card.name.text)} n+ n- Vsense gain")
            p.refs.append((scope.prefix + rest[0].text, rest[0].loc))
            rest = rest[1:]
        self._params(p, card, rest, kvs, scope, [PRIMITIVE_VALUE.get(letter, "")])

    def _params(self, p: _Pending, card: ElementCard, rest: list[Union[Word, Group]],
                kvs: list[KV], scope: _Scope, positional: list[str]) -> None:
        """Positional values (for the named params in order) and key=value params."""
        comp = p.comp
        given: dict[str, Loc] = {}
        names = [n for n in positional if n] or [q.name for q in comp.params]
        if len(rest) > len(names):
            extra = rest[len(names)]
            raise InputError(f"unexpected {_q(item_text(extra))} on "
                             f"{_clip(card.name.text)}", extra.loc,
                             "write further parameters as name=value" if comp.params else
                             f"{comp.key} takes no value here")
        for nm, it in zip(names, rest):
            prm = comp.param(nm)
            if prm is None:  # pragma: no cover - positional names come from the component
                raise InputError(f"{comp.key} has no parameter {nm}", it.loc)
            p.values.append((prm, self._value(it, scope), it.loc))
            given[prm.name] = it.loc
        for kv in kvs:
            if not isinstance(kv.key, Word) or kv.key.kind != "word":
                raise InputError(f"{_q(item_text(kv.key))} is not a parameter name", kv.loc)
            prm = comp.param(kv.key.text)
            if prm is None:
                known = [q.name for q in comp.params]
                raise InputError(f"{comp.key} has no parameter {_q(kv.key.text)}", kv.key.loc,
                                 _hint_close(kv.key.text, known,
                                             "parameters: " + (", ".join(known) or "none")))
            if prm.name in given:
                raise InputError(f"parameter {prm.name} of {_clip(card.name.text)} is given twice",
                                 kv.key.loc, f"first given at {given[prm.name]}")
            given[prm.name] = kv.key.loc
            p.values.append((prm, self._value(kv.value, scope), kv.value.loc))

    def _behavioural(self, card: ElementCard, pos: list[Union[Word, Group]], kvs: list[KV],
                     scope: _Scope, kind: str | None, key: str | None) -> None:
        comp_for = {"v": "bvsource", "i": "bisource"}
        found: KV | None = None
        for kv in kvs:
            k = kv.key.name.low if isinstance(kv.key, Group) else kv.key.low
            ok = (k == key) if key else (k in comp_for)
            if not ok:
                raise InputError(f"unexpected {_q(item_text(kv))} on "
                                 f"{_clip(card.name.text)}", kv.loc,
                                 "write V={expression} or I={expression}" if key is None else
                                 "write VALUE={expression}")
            if found is not None:
                raise InputError(f"{_clip(card.name.text)} has two expressions", kv.loc)
            found = kv
            if kind is None:
                kind = comp_for[k]
        if found is None or kind is None:
            raise InputError(f"{_clip(card.name.text)} needs V={{expr}} or I={{expr}}", card.loc,
                             f"write {_clip(card.name.text)} n+ n- V={{v(a)*2}}")
        comp = self.reg.COMPONENTS[kind]
        nodes = self._nodes(card, pos, 2, scope, "n+ n-")
        if len(pos) > 2:
            raise InputError(f"unexpected {_q(item_text(pos[2]))} on "
                             f"{_clip(card.name.text)}", pos[2].loc)
        val = found.value
        if not isinstance(val, Word) or val.kind == "string":
            raise InputError("the expression must be written in braces", val.loc,
                             "write V={v(a)*2}")
        loc = val.loc if val.kind == "word" else Loc(val.loc.file, val.loc.line, val.loc.col + 1)
        p = self._new_element(card, scope, comp, nodes, SPICE_LINE)
        p.expr = parse_expr(val.text, loc, behavioural=True)

    def _diode(self, card: ElementCard, pos: list[Union[Word, Group]], kvs: list[KV],
               scope: _Scope) -> None:
        nodes = self._nodes(card, pos, 2, scope, "anode cathode")
        if len(pos) < 3 or not isinstance(pos[2], Word) or pos[2].kind != "word":
            raise InputError(f"{_clip(card.name.text)} needs a model name", card.loc,
                             f"write {_clip(card.name.text)} a k DMOD and .model DMOD D(IS=1e-14)")
        mw = pos[2]
        if len(pos) > 3:
            raise InputError(f"unexpected {_q(item_text(pos[3]))} on "
                             f"{_clip(card.name.text)}", pos[3].loc)
        if kvs:
            raise InputError(f"unexpected {_q(item_text(kvs[0]))} on "
                             f"{_clip(card.name.text)}", kvs[0].loc,
                             "diode parameters go on the .model card")
        model = self.models.get(mw.low)
        if model is None:
            raise InputError(f"no .model {_q(mw.text)}", mw.loc,
                             _hint_close(mw.text, [m.name.text for m in self.models.values()],
                                         f"add .model {_clip(mw.text)} D(IS=1e-14 N=1)"))
        typ = model.type.low
        if typ == "d":
            comp = self.reg.by_letter("D")
        elif typ == "dsw":
            comp = self.reg.COMPONENTS["sdiode"]
        else:
            raise InputError(f"model {_q(model.name.text)} has type "
                             f"{_clip(model.type.text)}, not a diode",
                             mw.loc, "D elements use .model NAME D(...) or DSW(...)")
        p = self._new_element(card, scope, comp, nodes, SPICE_LINE)
        p.model = mw
        p.el.model = model.name.text

    def _xline(self, card: ElementCard, pos: list[Union[Word, Group]], kvs: list[KV],
               scope: _Scope) -> None:
        pos = [it for it in pos if not (isinstance(it, Word) and it.low == "params:")]
        ref_i = -1
        sub: SubcktDef | None = None
        comp: Component | None = None
        for i in range(len(pos) - 1, -1, -1):
            it = pos[i]
            if isinstance(it, Word) and it.kind == "word":
                if it.low in scope.subckts:
                    ref_i, sub = i, scope.subckts[it.low]
                    break
                c = self.reg.by_keyword(it.low)
                if c is not None:
                    ref_i, comp = i, c
                    break
        if ref_i < 0:
            words = [it for it in pos if isinstance(it, Word) and it.kind == "word"
                     and not is_literal(it.text)]
            if not words:
                raise InputError(f"{_clip(card.name.text)} names no subcircuit or component",
                                 card.loc, "write Xname nodes... subckt_or_component k=v ...")
            w = words[-1]
            keys = [c.keyword for c in self.reg.COMPONENTS.values() if c.keyword]
            raise InputError(f"no subcircuit or library component named {_q(w.text)}", w.loc,
                             _hint_close(w.text, [s.name.text for s in scope.subckts.values()]
                                         + keys, "library components: " + " ".join(keys)))
        ref = pos[ref_i]
        assert isinstance(ref, Word)
        if sub is not None:
            return self._instance(card, pos[:ref_i], pos[ref_i + 1:], kvs, sub, ref, scope)
        assert comp is not None
        nports, nmin = len(comp.ports), comp.min_ports
        given = pos[:ref_i]
        if len(given) < nmin or len(given) > nports:
            want = f"{nmin}" if nmin == nports else f"{nmin} to {nports}"
            raise InputError(f"{_clip(card.name.text)}: {comp.keyword} has {want} "
                             f"port{'s' if nports > 1 else ''} ("
                             + " ".join(p.name + ("?" if p.default is not None else "")
                                        for p in comp.ports)
                             + f") but {len(given)} node{'s' if len(given) != 1 else ''} "
                             "given", ref.loc,
                             f"write {_clip(card.name.text)} "
                             + " ".join(p.name for p in comp.ports)
                             + f" {comp.keyword} ...")
        nodes = self._nodes(card, given, len(given), scope, "")
        for port in comp.ports[len(given):]:
            if port.default is None:  # pragma: no cover - min_ports counts these
                raise InputError(f"{_clip(card.name.text)}: port {port.name} is required", ref.loc)
            nodes.append(port.default if port.default != "0" else GROUND)
        p = self._new_element(card, scope, comp, nodes, X_LINE)
        after = pos[ref_i + 1:]
        if comp.source:
            param_kvs = [kv for kv in kvs if isinstance(kv.key, Word) and
                         comp.param(kv.key.text) is not None]
            wave_kvs = [kv for kv in kvs if kv not in param_kvs]
            p.wave = list(after) + wave_kvs
            p.wave_loc = after[0].loc if after else ref.loc
            if not after and not wave_kvs:
                raise InputError(f"{_clip(card.name.text)}: the {comp.keyword} source needs "
                                 "a value or "
                                 "waveform", ref.loc,
                                 f"write {_clip(card.name.text)} n {comp.keyword} 10 or "
                                 "SIN(0 1 50)")
            self._params(p, card, [], param_kvs, scope, [])
        else:
            self._params(p, card, after, kvs, scope, [])

    def _instance(self, card: ElementCard, given: list[Union[Word, Group]],
                  after: list[Union[Word, Group]], kvs: list[KV], sub: SubcktDef, ref: Word,
                  scope: _Scope) -> None:
        if after:
            raise InputError(f"unexpected {_q(item_text(after[0]))} after subcircuit name "
                             f"{_clip(sub.name.text)}", after[0].loc,
                             "write parameters as name=value")
        if sub.name.low in scope.stack:
            chain = [s for s in scope.stack[scope.stack.index(sub.name.low):]] + [sub.name.low]
            raise InputError("recursive subcircuit: " + " -> ".join(chain), ref.loc,
                             "a subcircuit cannot contain an instance of itself")
        if len(scope.stack) >= MAX_SUBCKT_DEPTH:
            raise InputError("subcircuits nested too deeply", ref.loc)
        if len(given) != len(sub.ports):
            raise InputError(f"{_clip(card.name.text)}: subcircuit {_clip(sub.name.text)} has "
                             f"{len(sub.ports)} port{'s' if len(sub.ports) != 1 else ''} ("
                             + " ".join(p.text for p in sub.ports)
                             + f") but {len(given)} node{'s' if len(given) != 1 else ''} given",
                             ref.loc,
                             f"see .subckt {_clip(sub.name.text)} at {sub.loc}")
        nodes = self._nodes(card, given, len(given), scope, "")
        text = card.name.text
        full = scope.prefix + text
        if full.lower() in self.el_lower:
            raise InputError(f"element {_q(full)} is defined twice", card.name.loc,
                             f"first definition at {self.el_lower[full.lower()].loc}")
        declared = {d.name.lower(): d for d in sub.params}
        inst: dict[str, Quantity] = {}
        for kv in kvs:
            if not isinstance(kv.key, Word) or kv.key.low not in declared:
                keyname = item_text(kv.key)
                raise InputError(f"subcircuit {_clip(sub.name.text)} has no parameter "
                                 f"{_q(keyname)}",
                                 kv.key.loc, _hint_close(keyname, [d.name for d in sub.params],
                                                         "declared: " + (" ".join(
                                                             d.name for d in sub.params)
                                                             or "none")))
            v = self._value(kv.value, scope)
            if isinstance(v, _Raw):
                v = read_value(v.text, v.loc, None, PARAM)
            inst[kv.key.low] = v
        defs = []
        for d in sub.params:
            if d.name.lower() in inst:
                q = inst[d.name.lower()]
                defs.append(ParamDef(d.name, Expr(q.text, d.loc,
                                                  Num(q.value, q.dim, q.text, 0, q.alt)), d.loc))
            else:
                defs.append(d)
        env = resolve(defs, scope.env)
        inner_defs: list[ParamDef] = []
        for c in sub.body:
            if isinstance(c, ParamCard):
                inner_defs.extend(c.defs)
        env = resolve(inner_defs, env)
        ports = {p.low: n for p, n in zip(sub.ports, nodes)}
        inner = _Scope(scope.prefix + text + ".", env, ports,
                       self._subckt_defs(sub.body, scope.subckts),
                       scope.stack + (sub.name.low,))
        # mark the instance name as taken (X1 and X1.R2 live in different namespaces, but two
        # instances X1 must not share internal nodes)
        marker = Element(scope.prefix + text, "__instance__", (), loc=card.loc)
        self.el_lower[(scope.prefix + text).lower()] = marker
        self._expand(sub.body, inner)

    # --------------------------------------------------------- after flattening
    def _resolve_refs(self) -> None:
        for p in self.pending:
            names = []
            for name, loc in p.refs:
                el = self.el_lower.get(name.lower())
                if el is None or el.kind == "__instance__":
                    raise InputError(f"{_clip(p.el.name)}: no element {_q(name)} to sense", loc,
                                     _hint_close(name, [e.name for e in self.circuit.elements
                                                        .values()],
                                                 "F and H sense the current of a voltage "
                                                 "source"))
                names.append(el.name)
            p.el.refs = tuple(names)

    def _domain_of(self, p: _Pending) -> str:
        nodes = p.el.nodes
        i0 = p.comp.domain_of_value
        order = [i0] + [i for i in range(len(nodes)) if i != i0]
        for i in order:
            if i < len(nodes) and nodes[i] != GROUND:
                return self.circuit.node_domains.get(nodes[i], "electrical")
        return "electrical"

    def _unit(self, prm: Param, dom: str, p: _Pending, loc: Loc) -> Unit:
        try:
            return prm.unit_for(dom)
        except KeyError:
            raise InputError(f"{_clip(p.el.name)}: a {p.comp.key} has no meaning on a {dom} node",
                             loc, "use a component of that domain") from None

    def _finish(self, p: _Pending) -> None:
        el, comp = p.el, p.comp
        dom = self._domain_of(p)
        values: dict[str, float] = {}
        if p.model is not None:
            self._model_values(p, dom, values)
        for prm, val, loc in p.values:
            u = self._unit(prm, dom, p, loc)
            v = self._final_at(val, u, p.context, prm.name, loc)
            values[prm.name] = v
        for prm in comp.params:
            if prm.name in values:
                v = values[prm.name]
                bad = prm.check(v)
                if bad:
                    loc = next((lc for q, _, lc in p.values if q.name == prm.name), el.loc)
                    utext = prm.unit_text(dom)
                    raise InputError(f"parameter {prm.name} of {_clip(el.name)} = {fmt(v)}"
                                     f"{' ' + utext if utext != '1' else ''} {bad}", loc,
                                     prm.doc or f"give {prm.name} a value that {bad}")
            elif prm.default is not None:
                values[prm.name] = float(prm.default)
            else:
                u = prm.unit_text(dom) if not isinstance(prm.unit, dict) or dom in prm.unit \
                    else "?"
                raise InputError(f"{_clip(el.name)} ({comp.key}) needs parameter {prm.name} [{u}]",
                                 el.loc, f"add {prm.name}=value" if p.context == X_LINE else
                                 "write the value after the nodes")
        el.params = values
        if p.wave is not None:
            el.waveform = self._waveform(p, dom)
        if p.expr is not None:
            assert p.scope is not None
            el.expr = canonical(p.expr, p.scope.env, self._expr_node(p.scope),
                                self._expr_element(p.scope))

    def _expr_node(self, scope: _Scope) -> Callable[[str, Loc], str]:
        def f(name: str, loc: Loc) -> str:
            low = name.lower()
            if low in ("0", "gnd"):
                return GROUND
            if low in scope.ports:
                return scope.ports[low]
            full = (scope.prefix + name).lower()
            if full not in self.node_spelling:
                raise InputError(f"no node {_q(name)}", loc,
                                 _hint_close(name, list(self.node_spelling.values()),
                                             "v() takes node names"))
            return full
        return f

    def _expr_element(self, scope: _Scope) -> Callable[[str, Loc], str]:
        def f(name: str, loc: Loc) -> str:
            el = self.el_lower.get((scope.prefix + name).lower())
            if el is None or el.kind == "__instance__":
                raise InputError(f"no element {_q(name)}", loc,
                                 _hint_close(name, [e.name for e in self.circuit.elements
                                                    .values()], "i() takes element names"))
            return el.name
        return f

    def _model_values(self, p: _Pending, dom: str, values: dict[str, float]) -> None:
        assert p.model is not None
        card = self.models[p.model.low]
        scope = p.scope
        assert scope is not None
        out: dict[str, Any] = {"type": card.type.text.upper()}
        seen: set[str] = set()
        for kv in card.params:
            assert isinstance(kv.key, Word)
            prm = p.comp.param(kv.key.text)
            if prm is None:
                known = [q.name.upper() for q in p.comp.params]
                raise InputError(f"{card.type.text.upper()} model has no parameter "
                                 f"{_q(kv.key.text)}", kv.key.loc,
                                 _hint_close(kv.key.text, known, "parameters: "
                                             + ", ".join(known)))
            if prm.name in seen:
                raise InputError(f"model parameter {kv.key.text} is given twice", kv.key.loc)
            seen.add(prm.name)
            u = self._unit(prm, dom, p, kv.value.loc)
            v = self._final_at(self._value(kv.value, self._top_scope(scope)), u, SPICE_LINE,
                               prm.name, kv.value.loc)
            values[prm.name] = v
            out[prm.name] = v
            bad = prm.check(v)
            if bad:
                raise InputError(f"model {_clip(card.name.text)}: {kv.key.text.upper()} = {fmt(v)} "
                                 f"{bad}", kv.value.loc)
        for prm in p.comp.params:
            out.setdefault(prm.name, values.get(prm.name, prm.default))
        self.circuit.models.setdefault(card.name.text, out)

    def _top_scope(self, scope: _Scope) -> _Scope:
        return _Scope("", self.top_env, {}, {})

    # ---------------------------------------------------------------- waveforms
    def _signal_unit(self, p: _Pending, dom: str) -> Unit | None:
        kind = p.comp.key
        if kind in SIGNAL_UNITS:
            return unit(SIGNAL_UNITS[kind])
        d = DOMAINS.get(dom)
        if d is None:
            return None
        return unit(d.across_unit if kind in ACROSS_SOURCES or p.el.letter == "V"
                    else d.through_unit)

    def _waveform(self, p: _Pending, dom: str) -> Waveform:
        items = list(p.wave or [])
        scope = p.scope
        assert scope is not None
        su = self._signal_unit(p, dom)
        ctx = p.context
        name = p.el.name
        dc: float | None = None
        wave: Waveform | None = None
        i = 0
        while i < len(items):
            it = items[i]
            if isinstance(it, Word) and it.kind == "word" and it.low == "dc":
                if i + 1 >= len(items):
                    raise InputError("DC needs a value", it.loc, "write DC 5")
                dc = self._final_at(self._value(items[i + 1], scope), su, ctx, "dc",
                                    items[i + 1].loc)
                i += 2
                continue
            if isinstance(it, Word) and it.kind == "word" and it.low == "ac":
                n_skip = 1
                while i + n_skip < len(items) and isinstance(items[i + n_skip], Word) \
                        and n_skip < 3 and is_literal(items[i + n_skip].text):  # type: ignore
                    n_skip += 1
                warnings.warn(InputWarning(f"{_clip(name)}: AC specification ignored (no AC "
                                           "analysis)",
                                           it.loc), stacklevel=2)
                i += n_skip
                continue
            if isinstance(it, Group):
                if wave is not None:
                    raise InputError(f"{_clip(name)} has two waveforms", it.loc)
                rest_kvs: list[KV] = []
                while i + 1 < len(items) and isinstance(items[i + 1], KV):
                    rest_kvs.append(items[i + 1])  # type: ignore[arg-type]
                    i += 1
                wave = self._wave_group(it, rest_kvs, scope, su, ctx, name)
                i += 1
                continue
            if isinstance(it, KV):
                raise InputError(f"unexpected {_q(item_text(it))} on {_clip(name)}", it.loc,
                                 "waveforms: DC v, SIN(...), PULSE(...), PWL(...), EXP(...), "
                                 "TRI(...), CSV(file=... col=...)")
            if wave is None and dc is None:
                dc = self._final_at(self._value(it, scope), su, ctx, "value", it.loc)
                wave = Waveform("dc", (dc,), dc=dc)
                i += 1
                continue
            raise InputError(f"unexpected {_q(item_text(it))} on {_clip(name)}", it.loc,
                             "waveforms: DC v, SIN(...), PULSE(...), PWL(...), EXP(...), "
                             "TRI(...), CSV(file=... col=...)")
        if wave is None:
            if dc is None:
                raise InputError(f"{_clip(name)} needs a value or waveform", p.wave_loc or p.el.loc)
            return Waveform("dc", (dc,), dc=dc)
        if wave.kind != "dc":
            wave.dc = dc
        return wave

    def _wave_group(self, g: Group, kvs: list[KV], scope: _Scope, su: Unit | None, ctx: str,
                    name: str) -> Waveform:
        kind = g.name.low
        hz, per_s = unit("Hz"), unit("Hz")
        plain = unit("1")
        if kind == "csv":
            return self._csv(g, kvs, scope, su, name)
        for kv in g.args:
            if isinstance(kv, KV) and kind == "pwl":
                kvs.append(kv)
        args = [a for a in g.args if not isinstance(a, KV)]
        bad = [a for a in g.args if isinstance(a, KV) and kind != "pwl"]
        if bad:
            raise InputError(f"unexpected {_q(item_text(bad[0]))} in {_clip(g.name.text)}(...)",
                             bad[0].loc)
        if kvs and kind != "pwl":
            raise InputError(f"unexpected {_q(item_text(kvs[0]))} after {_clip(g.name.text)}(...)",
                             kvs[0].loc)

        def val(k: int, u: Unit | None, what: str) -> float:
            it = args[k]
            if isinstance(it, Word) and it.kind == "word" and it.low in ("inf", "infinity") \
                    and kind == "pulse" and k >= 5:
                return math.inf
            return self._final_at(self._value(it, scope), u, ctx, what, it.loc)

        def need(lo: int, hi: int, names: str) -> None:
            if not (lo <= len(args) <= hi):
                raise InputError(f"{g.name.text.upper()} takes {lo} to {hi} values ({names}), "
                                 f"found {len(args)}", g.loc,
                                 f"write {g.name.text.upper()}({names})")

        tstep, tstop = self.tstep, self.tstop
        if kind == "sin":
            need(2, 6, "vo va freq td theta phase")
            vo, va = val(0, su, "vo"), val(1, su, "va")
            if len(args) > 2:
                freq = val(2, hz, "freq")
            elif tstop:
                freq = 1.0 / tstop
            else:
                raise InputError("SIN needs a frequency (no .tran to default it from)", g.loc,
                                 "write SIN(vo va freq)")
            td = val(3, _S, "td") if len(args) > 3 else 0.0
            theta = val(4, per_s, "theta") if len(args) > 4 else 0.0
            phase = val(5, plain, "phase") if len(args) > 5 else 0.0
            if freq < 0:
                raise InputError(f"SIN frequency {fmt(freq)} Hz must be >= 0", args[2].loc)
            return Waveform("sin", (vo, va, freq, td, theta, phase))
        if kind == "pulse":
            need(2, 7, "v1 v2 td tr tf pw per")
            v1, v2 = val(0, su, "v1"), val(1, su, "v2")
            td = val(2, _S, "td") if len(args) > 2 else 0.0
            tr = val(3, _S, "tr") if len(args) > 3 else (tstep or 0.0)
            tf = val(4, _S, "tf") if len(args) > 4 else (tstep or 0.0)
            pw = val(5, _S, "pw") if len(args) > 5 else (tstop or math.inf)
            per = val(6, _S, "per") if len(args) > 6 else (tstop or math.inf)
            for k, (nm, v) in enumerate((("td", td), ("tr", tr), ("tf", tf), ("pw", pw),
                                         ("per", per)), start=2):
                if v < 0:
                    raise InputError(f"PULSE {nm} = {fmt(v)} s must be >= 0",
                                     args[k].loc if k < len(args) else g.loc)
            if per < tr + pw + tf and len(args) > 6:
                raise InputError(f"PULSE period {fmt(per)} s is shorter than tr+pw+tf = "
                                 f"{fmt(tr + pw + tf)} s", args[6].loc)
            return Waveform("pulse", (v1, v2, td, tr, tf, pw, per))
        if kind == "exp":
            need(2, 6, "v1 v2 td1 tau1 td2 tau2")
            v1, v2 = val(0, su, "v1"), val(1, su, "v2")
            td1 = val(2, _S, "td1") if len(args) > 2 else 0.0
            if len(args) < 6 and not tstep:
                raise InputError("EXP needs td1 tau1 td2 tau2 (no .tran to default them from)",
                                 g.loc, "write EXP(v1 v2 td1 tau1 td2 tau2)")
            tau1 = val(3, _S, "tau1") if len(args) > 3 else float(tstep or 0.0)
            td2 = val(4, _S, "td2") if len(args) > 4 else td1 + float(tstep or 0.0)
            tau2 = val(5, _S, "tau2") if len(args) > 5 else float(tstep or 0.0)
            for k, (nm, v) in ((3, ("tau1", tau1)), (5, ("tau2", tau2))):
                if v <= 0:
                    raise InputError(f"EXP {nm} = {fmt(v)} s must be > 0",
                                     args[k].loc if k < len(args) else g.loc)
            if td2 < td1:
                raise InputError(f"EXP td2 = {fmt(td2)} s is before td1 = {fmt(td1)} s",
                                 args[4].loc if len(args) > 4 else g.loc)
            return Waveform("exp", (v1, v2, td1, tau1, td2, tau2))
        if kind == "tri":
            # triangle displacement with half-cosine velocity reversals (see Waveform)
            need(3, 6, "xo xa freq td round phase")
            xo, xa, freq = val(0, su, "xo"), val(1, su, "xa"), val(2, hz, "freq")
            td = val(3, _S, "td") if len(args) > 3 else 0.0
            rnd = val(4, plain, "round") if len(args) > 4 else TRI_ROUND
            phase = val(5, plain, "phase") if len(args) > 5 else 0.0
            if not freq > 0:
                raise InputError(f"TRI frequency {fmt(freq)} Hz must be > 0", args[2].loc,
                                 "write TRI(xo xa freq), e.g. TRI(0 6m 0.65)")
            if not xa >= 0:
                raise InputError(f"TRI amplitude {fmt(xa)} must be >= 0", args[1].loc,
                                 "give the amplitude as a positive value; a phase of 180 "
                                 "starts the waveform downwards")
            if not 0 < rnd <= 0.5:
                raise InputError(f"TRI round = {fmt(rnd)} must be in (0, 0.5]", args[4].loc,
                                 "round is the fraction of the period spent in each rounded "
                                 f"reversal (default {fmt(TRI_ROUND)}); 0.5 gives a sine")
            if td < 0:
                raise InputError(f"TRI td = {fmt(td)} s must be >= 0", args[3].loc)
            return Waveform("tri", (xo, xa, freq, td, rnd, phase))
        if kind == "pwl":
            if len(args) < 2 or len(args) % 2:
                raise InputError(f"PWL needs time-value pairs, found {len(args)} values", g.loc,
                                 "write PWL(0 0 1m 5 2m 5)")
            ts = [val(k, _S, "time") for k in range(0, len(args), 2)]
            ys = [val(k, su, "value") for k in range(1, len(args), 2)]
            repeat: float | None = None
            td = 0.0
            for kv in kvs:
                key = kv.key.low if isinstance(kv.key, Word) else ""
                if key not in ("r", "td"):
                    raise InputError(f"unexpected {_q(item_text(kv))} in PWL", kv.loc,
                                     "PWL takes r=time (repeat) and td=delay")
                v = self._final_at(self._value(kv.value, scope), _S, ctx, key, kv.value.loc)
                if key == "r":
                    repeat = v
                else:
                    td = v
            for k in range(1, len(ts)):
                if ts[k] < ts[k - 1]:
                    raise InputError(f"PWL times must not decrease: {fmt(ts[k])} s after "
                                     f"{fmt(ts[k - 1])} s", args[2 * k].loc)
            if ts[0] < 0:
                raise InputError("PWL times must be >= 0", args[0].loc)
            if repeat is not None and not (0 <= repeat < ts[-1]):
                rkv = next(kv for kv in kvs if isinstance(kv.key, Word) and kv.key.low == "r")
                raise InputError(f"PWL r={fmt(repeat)} s must be a time in [0, {fmt(ts[-1])}) s",
                                 rkv.value.loc)
            t = np.array(ts, dtype=float) + td
            return Waveform("pwl", (), t=t, y=np.array(ys, dtype=float), repeat=repeat)
        raise InputError(f"unknown waveform {_q(g.name.text)}", g.loc,
                         _hint_close(kind, ["SIN", "PULSE", "PWL", "EXP", "TRI", "CSV"],
                                     "waveforms: DC, SIN, PULSE, PWL, EXP, TRI, CSV"))

    def _csv(self, g: Group, kvs: list[KV], scope: _Scope, su: Unit | None,
             name: str) -> Waveform:
        if kvs:
            raise InputError(f"unexpected {_q(item_text(kvs[0]))} after CSV(...)", kvs[0].loc)
        opts: dict[str, KV] = {}
        for a in g.args:
            if not isinstance(a, KV) or not isinstance(a.key, Word):
                raise InputError(f"CSV takes key=value settings, not {_q(item_text(a))}", a.loc,
                                 "write CSV(file=data.csv col=force)")
            k = a.key.low
            if k not in ("file", "col", "time", "scale", "deriv"):
                raise InputError(f"unknown CSV setting {_q(a.key.text)}", a.key.loc,
                                 _hint_close(k, ["file", "col", "time", "scale", "deriv"],
                                             "settings: file col time scale deriv"))
            if k in opts:
                raise InputError(f"CSV setting {k} is given twice", a.key.loc)
            if not isinstance(a.value, Word):
                raise InputError(f"bad value for CSV {k}", a.value.loc)
            opts[k] = a
        for k in ("file", "col"):
            if k not in opts:
                raise InputError(f"CSV needs {k}=", g.loc, "write CSV(file=data.csv col=force)")
        fkv = opts["file"]
        assert isinstance(fkv.value, Word)
        base = Path(fkv.value.loc.file).parent if not fkv.value.loc.file.startswith("<") \
            else Path.cwd()
        path = (base / fkv.value.text)
        scale = 1.0
        if "scale" in opts:
            scale = self._final_at(self._value(opts["scale"].value, scope), unit("1"), CONTROL,
                                   "scale", opts["scale"].value.loc)
        deriv = False
        if "deriv" in opts:
            dv = self._final_at(self._value(opts["deriv"].value, scope), unit("1"), CONTROL,
                                "deriv", opts["deriv"].value.loc)
            if dv not in (0.0, 1.0):
                raise InputError("CSV deriv must be 0 or 1", opts["deriv"].value.loc)
            deriv = dv == 1.0
        col = opts["col"].value
        tcol = opts.get("time")
        assert isinstance(col, Word)
        t, y, tname, resolved = read_csv(path, col.text, tcol.value.text if tcol and
                                         isinstance(tcol.value, Word) else None,
                                         fkv.value.loc, col.loc,
                                         tcol.value.loc if tcol else g.loc, g.loc)
        origin = f"file={_quote(resolved)} col={_quote(col.text)} time={_quote(tname)}"
        return Waveform("table", (), t=t, y=y, derivative=deriv, origin=origin, scale=scale)

    # ------------------------------------------------------------ control cards
    def _words(self, c: DotCard) -> list[Word]:
        out = []
        for it in c.items:
            if not isinstance(it, Word):
                raise InputError(f"unexpected {_q(item_text(it))} in .{c.name}", it.loc)
            out.append(it)
        return out

    def _cval(self, it: Item, u: Unit | None, env: Mapping[str, Quantity], what: str) -> float:
        scope = _Scope("", dict(env), {}, {})
        return self._final_at(self._value(it, scope), u, CONTROL, what, it.loc)

    def _tran(self, c: DotCard, env: Mapping[str, Quantity]) -> None:
        words = self._words(c)
        uic = False
        if words and words[-1].low == "uic":
            uic = True
            words = words[:-1]
        if len(words) < 2 or len(words) > 4:
            raise InputError(f".tran needs tstep tstop [tstart [tmax]], found {len(words)} "
                             "values", c.loc, "write .tran 1u 10m")
        for w in words:
            if w.low == "uic":
                raise InputError("uic must come last on .tran", w.loc)
        vals = [self._cval(w, _S, env, n) for w, n in
                zip(words, ("tstep", "tstop", "tstart", "tmax"))]
        tstep, tstop = vals[0], vals[1]
        tstart = vals[2] if len(vals) > 2 else 0.0
        tmax = vals[3] if len(vals) > 3 else None
        if tstep <= 0:
            raise InputError(f".tran tstep = {fmt(tstep)} s must be > 0", words[0].loc)
        if tstop <= 0:
            raise InputError(f".tran tstop = {fmt(tstop)} s must be > 0", words[1].loc)
        if not (0 <= tstart < tstop):
            raise InputError(f".tran tstart = {fmt(tstart)} s must be in [0, tstop)",
                             words[2].loc)
        if tmax is not None and tmax <= 0:
            raise InputError(f".tran tmax = {fmt(tmax)} s must be > 0", words[3].loc)
        if any(a.kind == "tran" for a in self.circuit.analyses):
            raise InputError("only one .tran is allowed", c.loc)
        self.tstep, self.tstop = tstep, tstop
        self.circuit.analyses.append(Analysis("tran", {"tstep": tstep, "tstop": tstop,
                                                       "tstart": tstart, "tmax": tmax,
                                                       "uic": uic}, c.loc))

    def _op(self, c: DotCard, env: Mapping[str, Quantity]) -> None:
        if c.items:
            raise InputError(f"unexpected {_q(item_text(c.items[0]))} after .op", c.items[0].loc)
        if any(a.kind == "op" for a in self.circuit.analyses):
            raise InputError("only one .op is allowed", c.loc)
        self.circuit.analyses.append(Analysis("op", {}, c.loc))

    def _dc(self, c: DotCard, env: Mapping[str, Quantity]) -> None:
        words = self._words(c)
        if len(words) != 4:
            raise InputError(".dc needs a source and start stop step", c.loc,
                             "write .dc V1 0 5 0.1")
        el = self.el_lower.get(words[0].low)
        if el is None or el.waveform is None:
            raise InputError(f".dc: no source {_q(words[0].text)}", words[0].loc,
                             _hint_close(words[0].text, [e.name for e in
                                                          self.circuit.elements.values()
                                                          if e.waveform is not None],
                                         ".dc sweeps a V or I source"))
        p = next(q for q in self.pending if q.el is el)
        su = self._signal_unit(p, self._domain_of(p))
        start, stop, step = (self._cval(w, su, env, n)
                             for w, n in zip(words[1:], ("start", "stop", "step")))
        if step == 0 or (stop - start) / step < 0:
            raise InputError(f".dc step {fmt(step)} does not go from {fmt(start)} to "
                             f"{fmt(stop)}", words[3].loc)
        if abs((stop - start) / step) > 1e6:
            raise InputError(".dc sweep has more than a million points", words[3].loc)
        self.circuit.analyses.append(Analysis("dc", {"source": el.name, "start": start,
                                                     "stop": stop, "step": step}, c.loc))

    def _options(self, c: DotCard, env: Mapping[str, Quantity]) -> None:
        # Periodic steady state (solvers.analysis.Model.tran): periodic=<period in s>|auto,
        # periodic_tol in (0, 1), periodic_max integer >= 2, periodic_keep integer in
        # [1, periodic_max] (defaults 1e-3, 50, 1 for the combination check).
        periodic = ("periodic", "periodic_tol", "periodic_max", "periodic_keep")
        opts = self.circuit.options
        for it in c.items:
            if isinstance(it, Word):
                if it.low in KNOWN_OPTIONS or it.low in periodic:
                    raise InputError(f"option {_clip(it.text)} needs a value", it.loc,
                                     f"write .options {it.low}=...")
                warnings.warn(InputWarning(f"unknown option {_q(it.text)} kept", it.loc),
                              stacklevel=2)
                self.circuit.options[it.low] = True
                continue
            if not isinstance(it, KV) or not isinstance(it.key, Word) \
                    or not isinstance(it.value, Word):
                raise InputError(f"unexpected {_q(item_text(it))} in .options", it.loc,
                                 "write .options name=value")
            key = it.key.low
            self.circuit.option_locs[key] = it.loc
            if key == "method":
                m = it.value.low
                if m not in ("gear", "trap"):
                    raise InputError(f"method={it.value.text}: expected gear or trap",
                                     it.value.loc, "write .options method=gear")
                self.circuit.options["method"] = m
                continue
            if key == "periodic" and it.value.low == "auto":
                opts[key] = "auto"
                continue
            if key in periodic:
                v = self._cval(it.value, _S if key == "periodic" else unit("1"), env, key)
                if key == "periodic" and not (v > 0 and math.isfinite(v)):
                    raise InputError(f"option periodic = {fmt(v)} s must be > 0",
                                     it.value.loc, "write .options periodic=<period in s> "
                                                   "or periodic=auto")
                if key == "periodic_tol" and not 0 < v < 1:
                    raise InputError(f"option periodic_tol = {fmt(v)} must be in (0, 1)",
                                     it.value.loc, "a relative tolerance, e.g. 1e-3")
                low = {"periodic_max": 2, "periodic_keep": 1}.get(key)
                if low is not None:
                    if v != int(v) or v < low:
                        raise InputError(f"option {key} = {fmt(v)} must be an integer >= {low}",
                                         it.value.loc)
                    v = int(v)
                opts[key] = v
                if key in ("periodic_max", "periodic_keep") \
                        and opts.get("periodic_keep", 1) > opts.get("periodic_max", 50):
                    raise InputError(f"option periodic_keep = {opts.get('periodic_keep', 1)} "
                                     f"is more than periodic_max = "
                                     f"{opts.get('periodic_max', 50)}", it.value.loc,
                                     "the kept periods are among the periods run")
                continue
            if key in KNOWN_OPTIONS:
                v = self._cval(it.value, unit("1"), env, key)
                if v <= 0:
                    raise InputError(f"option {key} = {fmt(v)} must be > 0", it.value.loc)
                self.circuit.options[key] = v
                continue
            warnings.warn(InputWarning(f"unknown option {_q(it.key.text)} kept", it.key.loc),
                          stacklevel=2)
            if it.value.kind == "word" and not is_literal(it.value.text) \
                    and it.value.low not in env:
                self.circuit.options[key] = it.value.text
            else:
                self.circuit.options[key] = self._cval(it.value, unit("1"), env, key)

    def _lookup_node(self, w: Word) -> str:
        if w.kind != "word":
            raise InputError(f"{_q(w.text)} is not a node name", w.loc)
        if w.low in ("0", "gnd"):
            return GROUND
        if w.low not in self.node_spelling:
            raise InputError(f"no node {_q(w.text)}", w.loc,
                             _hint_close(w.text, list(self.node_spelling.values()),
                                         "nodes are the names on element lines"))
        return w.low

    def _lookup_element(self, w: Word) -> Element:
        el = self.el_lower.get(w.low) if w.kind == "word" else None
        if el is None or el.kind == "__instance__":
            raise InputError(f"no element {_q(w.text)}", w.loc,
                             _hint_close(w.text, [e.name for e in self.circuit.elements
                                                  .values()], "elements are named on their "
                                                              "lines (R1, Xm1, X1.R2)"))
        return el

    def _probe(self, it: Item) -> str:
        if isinstance(it, Word):
            raise InputError(f"{_q(it.text)} is not a probe", it.loc,
                             "write v(node), i(element), vel(node), w(node), F(element)...")
        if isinstance(it, KV):
            raise InputError(f"unexpected {_q(item_text(it))}", it.loc)
        f = it.name.low
        if f not in PROBE_FUNCS and len(it.args) == 1 and isinstance(it.args[0], Word):
            el = self.el_lower.get(it.args[0].low)
            comp = _registry().get(el.kind) if el is not None and el.kind in \
                _registry().COMPONENTS else None
            if comp is not None and f in dict(comp.outputs):
                return f"{f}({el.name.lower()})"     # a component's named output
        if f not in PROBE_FUNCS:
            raise InputError(f"unknown probe '{it.name.text}(...)'", it.loc,
                             _hint_close(f, list(PROBE_FUNCS),
                                         "probes: v vel pos w ang (nodes), i F T (elements)"))
        args = it.args
        nmax = 2 if f == "v" else 1
        if not (1 <= len(args) <= nmax) or not all(isinstance(a, Word) for a in args):
            raise InputError(f"bad probe {_q(item_text(it))}", it.loc,
                             f"write {f}(node)" if PROBE_FUNCS[f] == "node" else
                             f"write {f}(element)")
        if PROBE_FUNCS[f] == "node":
            names = [self._lookup_node(a) for a in args]  # type: ignore[arg-type]
            want = {"vel": "translational", "pos": "translational", "w": "rotational",
                    "ang": "rotational"}.get(f)
            for a, n in zip(args, names):
                d = self.circuit.node_domains.get(n)
                if want and n != GROUND and d != want:
                    raise InputError(f"{f}({_clip(a.text)}): node {_q(n)} is {d}, "  # type: ignore
                                     f"not {want}",
                                     a.loc, "v(node) reads any node; vel/pos are translational,"
                                            " w/ang rotational")
            return f"{f}({','.join(names)})"
        el = self._lookup_element(args[0])  # type: ignore[arg-type]
        return f"{f}({el.name.lower()})"

    def _probe_unit(self, probe: str) -> Unit | None:
        """The SI unit of what a canonical probe string reads."""
        f, _, rest = probe.partition("(")
        arg = rest[:-1].split(",")[0]
        fixed = {"vel": "m/s", "pos": "m", "w": "rad/s", "ang": "rad"}
        if f in fixed:
            return unit(fixed[f])
        if PROBE_FUNCS.get(f) == "node":
            return unit(DOMAINS[self.circuit.node_domains.get(arg, "electrical")].across_unit)
        el = self.circuit.elements.get(arg)
        if el is None or not el.nodes:
            return None
        named = dict(_registry().get(el.kind).outputs) if f not in PROBE_FUNCS else {}
        if f in named:
            return unit(named[f])
        n = next((x for x in el.nodes if x != GROUND), None)
        d = DOMAINS[self.circuit.node_domains.get(n, "electrical")] if n else DOMAINS["electrical"]
        return unit(d.through_unit)

    def _meas_expr(self, it: Item) -> str:
        """What a .meas function reads: a probe, or an expression of probes written
        ``par('...')``, ``{...}`` or ``'...'`` (kept as text after checking it parses)."""
        if isinstance(it, Group) and it.name.low == "par":
            if len(it.args) != 1 or not isinstance(it.args[0], Word) \
                    or it.args[0].kind == "string":
                raise InputError("par() takes one quoted expression", it.loc,
                                 "write par('v(a)*i(R1)')")
            it = it.args[0]
        if isinstance(it, Word) and it.kind == "expr":
            loc = Loc(it.loc.file, it.loc.line, it.loc.col + 1)
            ex = parse_expr(it.text, loc, behavioural=True)
            canonical(ex, self.top_env, self._expr_node(_Scope("", {}, {}, {})),
                      self._expr_element(_Scope("", {}, {}, {})))
            return it.text.strip()
        if not isinstance(it, Group):
            raise InputError(f"{_q(item_text(it))} is not a probe", it.loc,
                             "write v(out), F(Xk1) or par('v(a)*i(R1)')")
        return self._probe(it)

    def _add_probe(self, s: str, loc: Loc) -> None:
        if s not in self.circuit.probes:
            self.circuit.probes.append(s)
            self.circuit.probe_locs[s] = loc

    def _print(self, c: DotCard, env: Mapping[str, Quantity]) -> None:
        items = list(c.items)
        if items and isinstance(items[0], Word) and items[0].low in ("tran", "op", "dc"):
            items = items[1:]
        if not items:
            raise InputError(f".{c.name} needs probes", c.loc, "write .print tran v(out)")
        for it in items:
            self._add_probe(self._probe(it), it.loc)

    def _save(self, c: DotCard, env: Mapping[str, Quantity]) -> None:
        self._print(c, env)

    def _ic(self, c: DotCard, env: Mapping[str, Quantity]) -> None:
        if not c.items:
            raise InputError(".ic needs v(node)=value", c.loc)
        for it in c.items:
            if not isinstance(it, KV) or not isinstance(it.key, Group) \
                    or it.key.name.low not in ("v", "vel", "w") or len(it.key.args) != 1 \
                    or not isinstance(it.key.args[0], Word):
                raise InputError(f"bad initial condition {_q(item_text(it))}", it.loc,
                                 "write .ic v(node)=value")
            node = self._lookup_node(it.key.args[0])
            if node == GROUND:
                raise InputError("node 0 is the reference; it has no initial condition",
                                 it.key.args[0].loc)
            d = DOMAINS[self.circuit.node_domains.get(node, "electrical")]
            self.circuit.ic[node] = self._cval(it.value, unit(d.across_unit), env,
                                               f"v({node})")

    def _meas(self, c: DotCard, env: Mapping[str, Quantity]) -> None:
        items = list(c.items)
        if not items or not isinstance(items[0], Word) or items[0].low != "tran":
            raise InputError(".meas needs the analysis: .meas tran NAME ...",
                             items[0].loc if items else c.loc, "write .meas tran NAME AVG v(x)")
        if len(items) >= 3 and isinstance(items[1], Word) and isinstance(items[2], KV) \
                and isinstance(items[2].key, Word) and items[2].key.low == "param":
            # ngspice's .meas tran NAME PARAM='expr': earlier measures, .param values, energy
            from ..reports.measure import param_expression

            name, kv = items[1], items[2]
            if any(m.name.lower() == name.low for m in self.circuit.measures):
                raise InputError(f"measurement {_q(name.text)} is defined twice", name.loc)
            if len(items) > 3:
                raise InputError(f"unexpected {_q(item_text(items[3]))} after PARAM=",
                                 items[3].loc, "write .meas tran NAME PARAM='pdc/pin'")
            val = kv.value
            if isinstance(val, Word) and val.kind == "string":
                raise InputError("PARAM takes an expression in single quotes or braces",
                                 val.loc, "write PARAM='pdc/pin'")
            text = val.text if isinstance(val, Word) else item_text(val)
            loc = Loc(val.loc.file, val.loc.line, val.loc.col + 1) \
                if isinstance(val, Word) and val.kind == "expr" else val.loc
            expr = param_expression(
                name.text, text, loc, {m.name.lower(): m.name for m in self.circuit.measures},
                {k: q.value for k, q in self.top_env.items()},
                {k.lower(): k for k in self.circuit.elements})
            self.circuit.measures.append(Measure(name.text, "param", expr=expr, loc=c.loc))
            return
        if len(items) < 3 or not isinstance(items[1], Word) or not isinstance(items[2], Word):
            raise InputError(".meas tran needs a name and a function", c.loc,
                             "write .meas tran NAME AVG|RMS|MIN|MAX|PP|INTEG|FIND|WHEN ...")
        name, func = items[1], items[2]
        fn = func.low
        if fn == "integral":
            fn = "integ"
        if fn not in MEAS_FUNCS:
            raise InputError(f"unknown .meas function {_q(func.text)}", func.loc,
                             _hint_close(fn, sorted(MEAS_FUNCS), "functions: "
                                         + " ".join(sorted(MEAS_FUNCS))))
        if any(m.name.lower() == name.low for m in self.circuit.measures):
            raise InputError(f"measurement {_q(name.text)} is defined twice", name.loc)
        m = Measure(name.text, fn, loc=c.loc)
        rest = items[3:]
        if not rest:
            raise InputError(f".meas {fn} needs a probe", func.loc)
        allowed = {"from", "to"}
        if fn == "when":
            first = rest[0]
            if not isinstance(first, KV) or not isinstance(first.key, Group):
                raise InputError("WHEN needs probe=value", first.loc, "write WHEN v(out)=0.5")
            m.when_lhs = self._probe(first.key)
            if isinstance(first.value, Group):
                m.when_rhs = self._probe(first.value)
            else:
                m.when_rhs = repr(self._cval(first.value, self._probe_unit(m.when_lhs), env,
                                             "value"))
            allowed |= {"rise", "fall", "cross"}
            rest = rest[1:]
        else:
            m.expr = self._meas_expr(rest[0])
            rest = rest[1:]
            if fn == "find":
                allowed = {"at"}
                if rest and isinstance(rest[0], Word) and rest[0].low == "when":
                    if len(rest) < 2 or not isinstance(rest[1], KV) \
                            or not isinstance(rest[1].key, Group):
                        raise InputError("WHEN needs probe=value", rest[0].loc,
                                         "write FIND v(a) WHEN v(b)=0.5")
                    w = rest[1]
                    m.when_lhs = self._probe(w.key)  # type: ignore[arg-type]
                    m.when_rhs = self._probe(w.value) if isinstance(w.value, Group) else \
                        repr(self._cval(w.value, self._probe_unit(m.when_lhs), env, "value"))
                    allowed = {"rise", "fall", "cross", "from", "to"}
                    rest = rest[2:]
        cross_seen = False
        for it in rest:
            if isinstance(it, Word) and it.low == "last" and fn == "when":
                m.cross_n = "last"
                continue
            if not isinstance(it, KV) or not isinstance(it.key, Word) or \
                    it.key.low not in allowed:
                raise InputError(f"unexpected {_q(item_text(it))} in .meas {fn}", it.loc,
                                 "settings: " + " ".join(f"{a.upper()}=" for a in sorted(allowed)))
            k = it.key.low
            if k in ("rise", "fall", "cross"):
                if cross_seen:
                    raise InputError("only one of RISE, FALL, CROSS", it.loc)
                cross_seen = True
                m.cross = k
                if isinstance(it.value, Word) and it.value.low == "last":
                    m.cross_n = "last"
                else:
                    v = self._cval(it.value, unit("1"), env, k)
                    if v < 1 or not float(v).is_integer():
                        raise InputError(f"{k.upper()}={item_text(it.value)} must be a whole "
                                         "number >= 1 or LAST", it.value.loc)
                    m.cross_n = int(v)
                continue
            v = self._cval(it.value, _S, env, k)
            setattr(m, "frm" if k == "from" else k, v)
            m.locs[k] = it.value.loc
        if fn == "find" and m.at is None and m.when_lhs is None:
            raise InputError("FIND needs AT=time", func.loc, "write FIND v(out) AT=1m")
        if m.frm is not None and m.to is not None and m.to < m.frm:
            raise InputError(f"TO={fmt(m.to)} is before FROM={fmt(m.frm)}", c.loc)
        self._meas_window(m)
        self.circuit.measures.append(m)

    def _meas_window(self, m: Measure) -> None:
        """FROM, TO and AT must lie in the run of the netlist's ``.tran``: the result holds
        tstart..tstop only, so a time outside is known to fail (or to be cut silently) before
        anything is simulated."""
        tran = next((a for a in self.circuit.analyses if a.kind == "tran"), None)
        if tran is None:
            return
        t0, t1 = float(tran.args["tstart"]), float(tran.args["tstop"])
        # the run's last point may be a rounding error short of tstop, as measure.py allows
        slack = 1e-9 * max(t1, 1e-300)
        for key, value in (("from", m.frm), ("to", m.to), ("at", m.at)):
            if value is None or t0 - slack <= value <= t1 + slack:
                continue
            side = (f"before the start of the results (.tran tstart = {fmt(t0)} s)"
                    if value < t0 else f"after the end of the run (.tran tstop = {fmt(t1)} s)")
            raise InputError(
                f"measure {_q(m.name)}: {key.upper()}={fmt(value)} s is {side}",
                m.locs.get(key, m.loc),
                f"the run covers {fmt(t0)} .. {fmt(t1)} s (.tran at {tran.loc}); give a time "
                "inside it, or lengthen the .tran")


def _quote(s: str) -> str:
    return f'"{s}"' if any(ch in s for ch in " \t()=,;{}'") else s


def read_csv(path: Path, col: str, time_col: str | None, loc_file: Loc, loc_col: Loc,
             loc_time: Loc, loc_data: Loc) -> tuple[np.ndarray, np.ndarray, str, str]:
    """Read a time column and a data column from a CSV file with a header row.

    Returns (t, y, time column name, resolved path).  Errors point at the netlist (``loc_*``)
    and name the CSV file and row: missing file, unknown column, non-numeric or missing cell,
    time not strictly increasing, fewer than two rows."""
    if not path.is_file():
        raise InputError(f"CSV file {_qpath(path)} not found", loc_file,
                         "the path is relative to the netlist file")
    try:
        raw = path.read_text(encoding="utf-8-sig", errors="replace")
    except OSError as e:
        raise InputError(f"cannot read CSV file {_qpath(path)}: {e.strerror or e}",
                         loc_file) from None
    rows = list(csv.reader(raw.splitlines()))
    k = 0
    while k < len(rows) and not any(c.strip() for c in rows[k]):
        k += 1
    if k >= len(rows):
        raise InputError(f"CSV file {_qpath(path)} is empty", loc_file)
    header = [h.strip() for h in rows[k]]
    lower = [h.lower() for h in header]

    def find(name: str, at: Loc) -> int:
        if name.lower() in lower:
            return lower.index(name.lower())
        raise InputError(f"CSV file {_qpath(path)} has no column {_q(name)}", at,
                         _hint_close(name, header, "columns: " + ", ".join(header)))

    ci = find(col, loc_col)
    if time_col is not None:
        ti = find(time_col, loc_time)
    else:
        ti = next((lower.index(n) for n in ("time", "t") if n in lower), 0)
    if ti == ci:
        raise InputError(f"CSV column {_q(header[ci])} is used for both time and data",
                         loc_col, "name the time column with time=NAME")
    ts: list[float] = []
    ys: list[float] = []
    for r in range(k + 1, len(rows)):
        row = rows[r]
        lineno = r + 1
        if not any(c.strip() for c in row):
            continue
        for idx, out in ((ti, ts), (ci, ys)):
            cell = row[idx].strip() if idx < len(row) else ""
            where = f"{path.name} line {lineno}, column {_q(header[idx])}"
            if not cell:
                raise InputError(f"missing value in {where}", loc_data,
                                 "every row needs a number in each column used")
            try:
                v = float(cell)
            except ValueError:
                raise InputError(f"{_q(cell)} is not a number ({where})", loc_data) from None
            if not _CELL.match(cell) and math.isfinite(v):
                # float() also reads '１.5', '1_000' and ' 1 ': not numbers in a data file
                raise InputError(f"{_q(cell)} is not a number ({where})", loc_data,
                                 "write numbers with the digits 0-9, '.', and e for the "
                                 "exponent")
            if not math.isfinite(v):
                raise InputError(f"{_q(cell)} is not a finite number ({where})", loc_data,
                                 "fill the gap in the data")
            out.append(v)
        if len(ts) > 1 and ts[-1] <= ts[-2]:
            raise InputError(f"time does not increase in {path.name} line {lineno}: "
                             f"{fmt(ts[-1])} after {fmt(ts[-2])}", loc_data,
                             "times must be strictly increasing")
    if len(ts) < 2:
        raise InputError(f"CSV file {_qpath(path)} needs at least two data rows", loc_file)
    return np.array(ts), np.array(ys), header[ti], str(path.resolve())


def elaborate(deck: Any, overrides: Mapping[str, float] | None = None) -> Circuit:
    """Turn a parsed :class:`~mechanet.netlist.parser.Deck` into a :class:`Circuit`.

    ``overrides``: new values (SI floats) for top-level ``.param`` names, applied before the
    parameters are evaluated; an unknown name is an InputError."""
    return Elaborator(deck, overrides).run()
