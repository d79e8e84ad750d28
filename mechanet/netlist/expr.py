"""Parameter and behavioural expressions.

Grammar (no Python ``eval`` anywhere)::

    expr   := term (('+' | '-') term)*
    term   := unary (('*' | '/') unary)*
    unary  := ('+' | '-') unary | power
    power  := atom (('^' | '**') unary)?            right-associative
    atom   := number | name | name '(' args ')' | '(' expr ')'

Numbers may carry a SPICE suffix or a simple unit made of letters (``2.5k``, ``20kg``), read
by :func:`mechanet.netlist.values.read_value` with no declared unit; units with ``/`` or ``*``
cannot be written inside an expression (``{1.2MN/m}`` divides by a parameter ``m``).
Functions: sqrt exp log ln (natural) log10 sin cos tan asin acos atan atan2 sinh cosh tanh abs
min max pow floor ceil sgn sign; constants pi and e (a parameter of that name wins).

Behavioural expressions (B sources, E/G ``VALUE=``) may also use ``v(node)``, ``v(n1,n2)``,
``i(element)`` and ``time``.  At elaboration they are canonicalised (:func:`canonical`):
parameters replaced by their values, node and element names by their flattened names; the
stored text is turned into sympy by :func:`to_sympy`.

Values carry an optional dimension (see :class:`~mechanet.netlist.values.Quantity`): ``*`` and
``/`` combine dimensions, ``+``/``-`` require equal ones, a plain number is compatible with
anything.
"""
from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping, Protocol, Union

from ..errors import InputError, Loc
from ..units import DIMLESS, Dim
from .quoting import q as _q
from .values import PARAM, Quantity, _unit_name, check_ascii_digits, read_value

MAX_DEPTH = 100


# ----------------------------------------------------------------------------- syntax tree

@dataclass(frozen=True)
class Num:
    value: float
    dim: Dim | None
    text: str
    pos: int
    alt: tuple[float, Dim] | None = None    # see Quantity.alt


@dataclass(frozen=True)
class Name:
    name: str          # as written
    pos: int


@dataclass(frozen=True)
class Call:
    func: str          # lower case
    args: tuple["Node", ...]
    pos: int


@dataclass(frozen=True)
class Probe:
    """``v(a)``, ``v(a,b)`` or ``i(el)``: names kept as written (no parsing inside)."""

    func: str          # 'v' | 'i'
    args: tuple[str, ...]
    pos: int
    arg_pos: tuple[int, ...] = ()


@dataclass(frozen=True)
class Unary:
    op: str
    x: "Node"
    pos: int


@dataclass(frozen=True)
class Bin:
    op: str            # + - * / ^
    a: "Node"
    b: "Node"
    pos: int


Node = Union[Num, Name, Call, Probe, Unary, Bin]


@dataclass
class Expr:
    """A parsed expression with the text and location it came from."""

    text: str
    loc: Loc
    tree: Node

    def at(self, pos: int) -> Loc:
        return _at(self.loc, pos)


def _at(loc: Loc, pos: int) -> Loc:
    return Loc(loc.file, loc.line, loc.col + pos)


# --------------------------------------------------------------------------------- tokenizer

_TOKEN = re.compile(r"""
    (?P<ws>\s+)
  | (?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?[A-Za-z\u00b5]*)
  | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<op>\*\*|[-+*/^(),])
""", re.VERBOSE | re.ASCII)

FUNCS: dict[str, tuple[tuple[int, ...], Callable[..., float]]] = {
    "sqrt": ((1,), math.sqrt), "exp": ((1,), math.exp), "log": ((1,), math.log),
    "ln": ((1,), math.log), "log10": ((1,), math.log10), "sin": ((1,), math.sin),
    "cos": ((1,), math.cos), "tan": ((1,), math.tan), "asin": ((1,), math.asin),
    "acos": ((1,), math.acos), "atan": ((1,), math.atan), "atan2": ((2,), math.atan2),
    "sinh": ((1,), math.sinh), "cosh": ((1,), math.cosh), "tanh": ((1,), math.tanh),
    "abs": ((1,), abs), "min": ((2,), min), "max": ((2,), max), "pow": ((2,), math.pow),
    "floor": ((1,), math.floor), "ceil": ((1,), math.ceil),
    "sgn": ((1,), lambda x: float((x > 0) - (x < 0))),
    "sign": ((1,), lambda x: float((x > 0) - (x < 0))),
}
CONSTANTS = {"pi": math.pi, "e": math.e}
_KEEP_DIM = {"abs", "floor", "ceil", "min", "max"}


class _Parser:
    def __init__(self, text: str, loc: Loc, behavioural: bool):
        self.text, self.loc, self.behavioural = text, loc, behavioural
        self.toks: list[tuple[str, str, int]] = []   # kind, text, pos
        # probe tokens: kind 'probe', text = function name, pos = its position; the raw
        # arguments are kept in self.probe_args[index]
        self.probe_args: dict[int, tuple[str, int]] = {}
        pos = 0
        while pos < len(text):
            m = _TOKEN.match(text, pos)
            if not m:
                check_ascii_digits(text, loc)       # a fullwidth digit gets its own message
                raise InputError(f"unexpected character {_q(text[pos])} in expression",
                                 _at(loc, pos), "expressions use numbers, names, + - * / ^ "
                                 "and functions such as sqrt(x)")
            kind = m.lastgroup or ""
            word = m.group(0)
            end = m.end()
            if kind == "name" and word.lower() in ("v", "i"):
                j = end
                while j < len(text) and text[j].isspace():
                    j += 1
                if j < len(text) and text[j] == "(":
                    close = text.find(")", j)
                    if close < 0:
                        raise InputError(f"missing ')' after {word}(", _at(loc, j))
                    self.probe_args[len(self.toks)] = (text[j + 1:close], j + 1)
                    self.toks.append(("probe", word, pos))
                    pos = close + 1
                    continue
            if kind != "ws":
                self.toks.append((kind, word, pos))
            pos = end
        self.i = 0
        self.depth = 0

    # helpers
    def peek(self) -> tuple[str, str, int] | None:
        return self.toks[self.i] if self.i < len(self.toks) else None

    def err(self, msg: str, pos: int | None = None, hint: str | None = None) -> InputError:
        if pos is None:
            t = self.peek()
            pos = t[2] if t else len(self.text)
        return InputError(msg, _at(self.loc, pos), hint)

    def accept(self, op: str) -> bool:
        t = self.peek()
        if t and t[0] == "op" and t[1] == op:
            self.i += 1
            return True
        return False

    def expect(self, op: str) -> None:
        if not self.accept(op):
            t = self.peek()
            got = f"{_q(t[1])}" if t else "the end of the expression"
            raise self.err(f"expected {_q(op)} but found {got}")

    # grammar
    def parse(self) -> Node:
        if not self.toks:
            raise self.err("empty expression", 0, "write a value or an expression")
        node = self.expr()
        t = self.peek()
        if t is not None:
            raise self.err(f"unexpected {_q(t[1])} in expression", t[2],
                           "is an operator missing between two values?")
        return node

    def _enter(self) -> None:
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise self.err("expression nested too deeply")

    def expr(self) -> Node:
        self._enter()
        node = self.term()
        while True:
            t = self.peek()
            if t and t[0] == "op" and t[1] in "+-":
                self.i += 1
                node = Bin(t[1], node, self.term(), t[2])
            else:
                break
        self.depth -= 1
        return node

    def term(self) -> Node:
        node = self.unary()
        while True:
            t = self.peek()
            if t and t[0] == "op" and t[1] in ("*", "/"):
                self.i += 1
                node = Bin(t[1], node, self.unary(), t[2])
            else:
                return node

    def unary(self) -> Node:
        t = self.peek()
        if t and t[0] == "op" and t[1] in "+-":
            self._enter()
            self.i += 1
            node: Node = Unary(t[1], self.unary(), t[2])
            self.depth -= 1
            return node
        return self.power()

    def power(self) -> Node:
        base = self.atom()
        t = self.peek()
        if t and t[0] == "op" and t[1] in ("^", "**"):
            self.i += 1
            self._enter()
            node: Node = Bin("^", base, self.unary(), t[2])
            self.depth -= 1
            return node
        return base

    def atom(self) -> Node:
        t = self.peek()
        if t is None:
            raise self.err("expression ends where a value was expected",
                           hint="complete the expression")
        kind, text, pos = t
        if kind == "probe":
            self.i += 1
            return self.probe(text.lower(), pos, *self.probe_args[self.i - 1])
        if kind == "num":
            self.i += 1
            q = read_value(text, _at(self.loc, pos), None, PARAM)
            return Num(q.value, q.dim, text, pos, q.alt)
        if kind == "name":
            self.i += 1
            nxt = self.peek()
            if nxt and nxt[0] == "op" and nxt[1] == "(":
                low = text.lower()
                if low not in FUNCS:
                    close = difflib.get_close_matches(low, list(FUNCS), 1)
                    raise self.err(f"unknown function {_q(text)}", pos,
                                   f"did you mean {_q(close[0])}?" if close else
                                   "functions: " + " ".join(sorted(FUNCS)))
                self.i += 1
                args: list[Node] = []
                if not self.accept(")"):
                    while True:
                        args.append(self.expr())
                        if self.accept(")"):
                            break
                        self.expect(",")
                nargs = FUNCS[low][0]
                if len(args) not in nargs:
                    raise self.err(f"{low}() takes {nargs[0]} argument"
                                   f"{'s' if nargs[0] != 1 else ''}, not {len(args)}", pos)
                return Call(low, tuple(args), pos)
            return Name(text, pos)
        if kind == "op" and text == "(":
            self.i += 1
            node = self.expr()
            self.expect(")")
            return node
        raise self.err(f"unexpected {_q(text)} where a value was expected", pos)

    def probe(self, func: str, pos: int, inner: str, start: int) -> Probe:
        """``v(...)``/``i(...)``: the raw names between the parentheses."""
        if not self.behavioural:
            raise self.err(f"{func}() can only be used in behavioural expressions "
                           "(B sources, VALUE=)", pos)
        parts, arg_pos, off = [], [], start
        for piece in inner.split(","):
            stripped = piece.strip()
            arg_pos.append(off + (len(piece) - len(piece.lstrip())))
            parts.append(stripped)
            off += len(piece) + 1
        if any(not p or any(c.isspace() for c in p) for p in parts) \
                or len(parts) > (2 if func == "v" else 1):
            raise self.err(f"bad {func}() reference '{func}({inner})'", pos,
                           "write v(node), v(node1,node2) or i(element)")
        return Probe(func, tuple(parts), pos, tuple(arg_pos))


def parse_expr(text: str, loc: Loc, behavioural: bool = False) -> Expr:
    """Parse ``text`` (whose first character is at ``loc``) into an :class:`Expr`."""
    return Expr(text, loc, _Parser(text, loc, behavioural).parse())


# ------------------------------------------------------------------------------- evaluation

def names(node: Node) -> set[str]:
    """Lower-case names of the parameters ``node`` refers to."""
    out: set[str] = set()
    stack = [node]
    while stack:
        n = stack.pop()
        if isinstance(n, Name):
            out.add(n.name.lower())
        elif isinstance(n, Call):
            stack.extend(n.args)
        elif isinstance(n, Unary):
            stack.append(n.x)
        elif isinstance(n, Bin):
            stack.extend((n.a, n.b))
    return out


class UndefinedName(InputError):
    """An expression names a parameter that is not defined; ``name`` is the name as written."""

    def __init__(self, name: str, loc: Loc, hint: str):
        super().__init__(f"undefined parameter {_q(name)}", loc, hint)
        self.name = name


def _undefined(name: str, pos: int, loc: Loc, env: Iterable[str]) -> InputError:
    close = difflib.get_close_matches(name.lower(), list(env), 1)
    return UndefinedName(name, _at(loc, pos), f"did you mean {_q(close[0])}?" if close else
                         "define it with .param name=value")


def _dim_mul(a: Dim | None, b: Dim | None, sign: int = 1) -> Dim | None:
    if a is None and b is None:
        return None
    a = a or DIMLESS
    b = b or DIMLESS
    d = tuple(x + sign * y for x, y in zip(a, b))
    return d  # type: ignore[return-value]


def evaluate(expr: Expr, env: Mapping[str, Quantity]) -> Quantity:
    """Evaluate a parameter expression; ``env`` maps lower-case names to values."""
    loc = expr.loc

    def ev(n: Node) -> Quantity:
        if isinstance(n, Num):
            return Quantity(n.value, n.dim, n.text, n.alt)
        if isinstance(n, Name):
            low = n.name.lower()
            if low in env:
                return env[low]
            if low in CONSTANTS:
                return Quantity(CONSTANTS[low])
            raise _undefined(n.name, n.pos, loc, env)
        if isinstance(n, Probe):
            raise InputError(f"{n.func}() can only be used in behavioural expressions",
                             _at(loc, n.pos))
        if isinstance(n, Unary):
            x = ev(n.x)
            return Quantity(-x.value if n.op == "-" else x.value, x.dim)
        if isinstance(n, Bin):
            a, b = ev(n.a), ev(n.b)
            try:
                if n.op in "+-":
                    if a.dim is not None and b.dim is not None and a.dim != b.dim:
                        raise InputError(
                            f"cannot {'add' if n.op == '+' else 'subtract'} "
                            f"{_unit_name(a.dim) or '1'} and {_unit_name(b.dim) or '1'}",
                            _at(loc, n.pos), "both sides of + and - need the same unit")
                    v = a.value + b.value if n.op == "+" else a.value - b.value
                    return Quantity(_ok(v, n.pos, loc), a.dim if a.dim is not None else b.dim)
                if n.op == "*":
                    return Quantity(_ok(a.value * b.value, n.pos, loc), _dim_mul(a.dim, b.dim))
                if n.op == "/":
                    if b.value == 0:
                        raise InputError("division by zero", _at(loc, n.pos))
                    return Quantity(_ok(a.value / b.value, n.pos, loc),
                                    _dim_mul(a.dim, b.dim, -1))
                # power
                if b.dim not in (None, DIMLESS):
                    raise InputError("an exponent must be a plain number", _at(loc, n.pos))
                v = math.pow(a.value, b.value)
                dim = None
                if a.dim is not None and a.dim != DIMLESS:
                    if float(b.value).is_integer():
                        dim = tuple(int(x * b.value) for x in a.dim)  # type: ignore[assignment]
                    else:
                        raise InputError("a value with a unit can only be raised to an "
                                         "integer power", _at(loc, n.pos))
                return Quantity(_ok(v, n.pos, loc), dim)
            except (ValueError, OverflowError, ZeroDivisionError):
                raise InputError(f"{_q(n.op)} is undefined or out of range here",
                                 _at(loc, n.pos)) from None
        assert isinstance(n, Call)
        args = [ev(a) for a in n.args]
        fn = FUNCS[n.func][1]
        try:
            v = float(fn(*[a.value for a in args]))
        except (ValueError, OverflowError, ZeroDivisionError):
            raise InputError(f"{n.func}() is undefined or out of range for "
                             + ", ".join(repr(a.value) for a in args), _at(loc, n.pos)) from None
        dim: Dim | None = None
        if n.func in _KEEP_DIM:
            dim = args[0].dim
        elif n.func == "sqrt" and args[0].dim is not None:
            if all(x % 2 == 0 for x in args[0].dim):
                dim = tuple(x // 2 for x in args[0].dim)  # type: ignore[assignment]
        return Quantity(_ok(v, n.pos, loc), dim)

    return ev(expr.tree)


def _ok(v: float, pos: int, loc: Loc) -> float:
    if not math.isfinite(v):
        raise InputError("expression result is out of range (not finite)", _at(loc, pos))
    return v


# ------------------------------------------------------------------ dependency-ordered .param

#: A definition of ``pi`` or ``e`` this close (relative) to the constant is the constant written
#: out: ``.param pi=3.14159265`` (nine digits, 1.1e-9 off) is what SPICE decks carry, since
#: ngspice predefines no ``pi`` for ``.param``.
CONSTANT_RTOL = 2e-9


def _check_constant(d: "ParamDef", value: float) -> None:
    """Warn when a ``.param`` redefines ``pi`` or ``e`` with another value.  The definition is
    used (as in SPICE, where the deck's own ``pi`` is the only one) in every expression of its
    scope; the warning says so, and what the constant would have been."""
    const = CONSTANTS[d.name.lower()]
    if math.isclose(value, const, rel_tol=CONSTANT_RTOL, abs_tol=0.0):
        return
    import warnings

    from ..errors import InputWarning

    warnings.warn(InputWarning(
        f"parameter {_q(d.name)} = {value!r} redefines the constant {d.name.lower()} = "
        f"{const!r}: expressions in its scope use {value!r}", d.loc), stacklevel=3)


@dataclass
class ParamDef:
    """``name = value`` from a ``.param`` card or a subcircuit's parameter list.

    ``expr`` is the parsed value (an expression, or a single number token turned into a
    :class:`Num`); ``loc`` is where the name is written."""

    name: str
    expr: Expr
    loc: Loc


def resolve(defs: list[ParamDef], base: Mapping[str, Quantity]) -> dict[str, Quantity]:
    """Evaluate ``defs`` in dependency order on top of ``base`` (outer scope).

    Returns ``base`` extended by the defined names (lower case).  A later definition of the same
    name replaces an earlier one.  Cycles are reported as ``a -> b -> a`` at the first
    definition in the cycle; undefined names with a did-you-mean hint.
    """
    by_name: dict[str, ParamDef] = {}
    for d in defs:
        by_name[d.name.lower()] = d
    env: dict[str, Quantity] = dict(base)
    done: set[str] = set()
    visiting: list[str] = []

    def visit(name: str) -> None:
        if name in done:
            return
        if name in visiting:
            cyc = visiting[visiting.index(name):] + [name]
            first = by_name[cyc[0]]
            raise InputError("parameter cycle: " + " -> ".join(by_name[c].name for c in cyc),
                             first.loc, "a parameter cannot depend on itself")
        d = by_name[name]
        visiting.append(name)
        for dep in sorted(names(d.expr.tree)):
            if dep in by_name:
                visit(dep)
        visiting.pop()
        known = set(env) | set(by_name)
        try:
            env[name] = evaluate(d.expr, env)
        except UndefinedName as e:
            # re-raise with suggestions that include every defined name
            close = difflib.get_close_matches(e.name.lower(), sorted(known), 1)
            raise UndefinedName(e.name, e.loc, f"did you mean {_q(close[0])}?" if close
                                else "define it with .param name=value") from None
        if name in CONSTANTS:
            _check_constant(d, env[name].value)
        done.add(name)

    for d in defs:
        visit(d.name.lower())
    return env


# ----------------------------------------------------------------------- behavioural output

def canonical(expr: Expr, env: Mapping[str, Quantity],
              node_name: Callable[[str, Loc], str],
              element_name: Callable[[str, Loc], str]) -> str:
    """Text of a behavioural expression with parameters replaced by their SI values and
    ``v()``/``i()`` arguments mapped to flattened names (the callbacks raise InputError for
    unknown ones).  The result parses again with :func:`parse_expr` (behavioural)."""
    loc = expr.loc

    def out(n: Node) -> str:
        if isinstance(n, Num):
            return repr(n.value) if n.value >= 0 else f"({n.value!r})"
        if isinstance(n, Name):
            low = n.name.lower()
            if low in env:
                v = env[low].value
                return repr(v) if v >= 0 else f"({v!r})"
            if low in CONSTANTS or low == "time":
                return low
            raise _undefined(n.name, n.pos, loc, list(env) + ["time"])
        if isinstance(n, Probe):
            m = node_name if n.func == "v" else element_name
            args = [m(a, _at(loc, p)) for a, p in zip(n.args, n.arg_pos or [n.pos] * 2)]
            return f"{n.func}({','.join(args)})"
        if isinstance(n, Unary):
            return f"(-{out(n.x)})" if n.op == "-" else out(n.x)
        if isinstance(n, Bin):
            return f"({out(n.a)} {n.op} {out(n.b)})"
        assert isinstance(n, Call)
        return f"{n.func}({', '.join(out(a) for a in n.args)})"

    return out(expr.tree)


class SympyResolver(Protocol):
    def voltage(self, node: str) -> Any: ...
    def current(self, element: str) -> Any: ...
    def time(self) -> Any: ...


def to_sympy(text_or_ast: str | Expr, resolver: SympyResolver, loc: Loc | None = None) -> Any:
    """Turn a (canonicalised) behavioural expression into a sympy expression.

    ``v(a)`` -> ``resolver.voltage(a)``, ``v(a,b)`` -> ``voltage(a) - voltage(b)``,
    ``i(el)`` -> ``resolver.current(el)``, ``time`` -> ``resolver.time()``.  Any remaining
    name is an error (parameters were substituted at elaboration)."""
    import sympy as sp

    if isinstance(text_or_ast, Expr):
        expr = text_or_ast
    else:
        expr = parse_expr(text_or_ast, loc or Loc("<expr>", 1, 1), behavioural=True)
    sfun: dict[str, Callable[..., Any]] = {
        "sqrt": sp.sqrt, "exp": sp.exp, "log": sp.log, "ln": sp.log,
        "log10": lambda x: sp.log(x, 10), "sin": sp.sin, "cos": sp.cos, "tan": sp.tan,
        "asin": sp.asin, "acos": sp.acos, "atan": sp.atan, "atan2": sp.atan2, "sinh": sp.sinh,
        "cosh": sp.cosh, "tanh": sp.tanh, "abs": sp.Abs, "min": sp.Min, "max": sp.Max,
        "pow": sp.Pow, "floor": sp.floor, "ceil": sp.ceiling, "sgn": sp.sign, "sign": sp.sign,
    }

    def conv(n: Node) -> Any:
        if isinstance(n, Num):
            if float(n.value).is_integer() and abs(n.value) < 1e15:
                return sp.Integer(int(n.value))
            return sp.Float(n.value)
        if isinstance(n, Name):
            low = n.name.lower()
            if low == "time":
                return resolver.time()
            if low == "pi":
                return sp.pi
            if low == "e":
                return sp.E
            raise InputError(f"undefined name {_q(n.name)} in behavioural expression",
                             expr.at(n.pos), "use v(node), i(element), time or numbers")
        if isinstance(n, Probe):
            if n.func == "v":
                v = resolver.voltage(n.args[0])
                if len(n.args) == 2:
                    v = v - resolver.voltage(n.args[1])
                return v
            return resolver.current(n.args[0])
        if isinstance(n, Unary):
            return -conv(n.x) if n.op == "-" else conv(n.x)
        if isinstance(n, Bin):
            a, b = conv(n.a), conv(n.b)
            if n.op == "+":
                return a + b
            if n.op == "-":
                return a - b
            if n.op == "*":
                return a * b
            if n.op == "/":
                return a / b
            return a ** b
        assert isinstance(n, Call)
        return sfun[n.func](*[conv(a) for a in n.args])

    return conv(expr.tree)
