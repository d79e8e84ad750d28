"""Logical lines -> syntax tree.

The tree keeps every card as written, with a :class:`~mechanet.errors.Loc` on every node; the
meaning of values (units, parameters, domains) is left to :mod:`mechanet.netlist.elaborate`.

Cards:

* element cards (:class:`ElementCard`): the name, its letter and the items after it;
* ``.param`` (:class:`ParamCard`), ``.subckt``/``.ends`` (:class:`SubcktDef`, nested body),
  ``.model`` (:class:`ModelCard`), ``.title`` (:class:`TitleCard`);
* control cards kept as items (:class:`DotCard`): ``.tran .op .dc .options .ic .print .save
  .meas``;
* ``.include file`` and ``.lib file section`` are expanded in place (paths relative to the
  including file, else the netlists shipped in ``mechanet/library/netlists``; a library file
  holds ``.lib section`` ... ``.endl`` blocks, ngspice style);
  ``.end`` stops reading the file it is in.

Items on a line: a :class:`Word` (word, ``{expr}``/``'expr'`` or ``"string"``), a
:class:`Group` ``name(items...)`` such as ``SIN(0 1 50)`` or ``v(a)``, or a :class:`KV`
``key=value`` (the key may be a group: ``v(n)=0``).  Commas separate like blanks.
"""
from __future__ import annotations

import codecs
import difflib
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Union

from ..errors import InputError, Loc
from ..units import parse_unit
from .expr import Expr, Num, ParamDef, parse_expr
from .lexer import Line, Token, span_text, split_lines
from .quoting import clip as _clip, q as _q, qpath as _qpath
from .values import PARAM, read_value, split_number

MAX_INCLUDE_DEPTH = 32
MAX_GROUP_DEPTH = 32


@dataclass
class Word:
    text: str
    loc: Loc
    kind: str = "word"        # word | expr | string

    @property
    def low(self) -> str:
        return self.text.lower()


@dataclass
class Group:
    """``name(args...)``."""

    name: Word
    args: list["Item"]
    loc: Loc


@dataclass
class KV:
    key: Union[Word, Group]
    value: Union[Word, Group]
    loc: Loc


Item = Union[Word, Group, KV]


@dataclass
class ElementCard:
    name: Word
    letter: str                # upper case
    items: list[Item]
    loc: Loc


@dataclass
class ParamCard:
    defs: list[ParamDef]
    loc: Loc


@dataclass
class ModelCard:
    name: Word
    type: Word
    params: list[KV]
    loc: Loc


@dataclass
class TitleCard:
    text: str
    loc: Loc


@dataclass
class DotCard:
    """A control card: ``name`` lower case without the dot (``tran``, ``options``...)."""

    name: str
    items: list[Item]
    loc: Loc


@dataclass
class SubcktDef:
    name: Word
    ports: list[Word]
    params: list[ParamDef]
    body: list["Card"]
    loc: Loc


Card = Union[ElementCard, ParamCard, ModelCard, TitleCard, DotCard, SubcktDef]


@dataclass
class Deck:
    """A parsed top-level file with its includes expanded."""

    title: str
    cards: list[Card]
    file: str
    files: list[str] = field(default_factory=list)   # every file read
    end: Loc | None = None                             # the top-level .end card


CONTROL_CARDS = {"tran", "op", "dc", "options", "ic", "print", "save", "meas"}
ALIASES = {"option": "options", "opt": "options", "measure": "meas", "inc": "include",
           "probe": "save"}
KNOWN_CARDS = sorted(CONTROL_CARDS | {"param", "subckt", "ends", "include", "lib", "endl",
                                      "model", "end", "title"})
UNSUPPORTED = {"ac": "AC analysis is not supported; use .tran",
               "noise": "noise analysis is not supported", "four": ".four is not supported",
               "func": "define values with .param", "global": ".global is not supported: "
               "node 0 is the only global node", "temp": "temperature is not modelled",
               "plot": "use .print tran or .save", "control": "ngspice control blocks are not "
               "supported: run mechanet's CLI", "endc": "ngspice control blocks are not "
               "supported"}

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*$")


# ------------------------------------------------------------------------------ items

def _word(t: Token) -> Word:
    return Word(t.text, t.loc, t.kind)


def parse_items(tokens: list[Token]) -> list[Item]:
    """Group ``tokens`` into items (see the module docstring)."""
    items, i = _items(tokens, 0, 0, None)
    return items


def _items(tokens: list[Token], i: int, depth: int, closer: Token | None
           ) -> tuple[list[Item], int]:
    out: list[Item] = []
    n = len(tokens)
    while i < n:
        t = tokens[i]
        if t.kind == ")":
            if closer is None:
                raise InputError("')' without a matching '('", t.loc)
            return out, i + 1
        if t.kind == ",":
            i += 1
            continue
        if t.kind == "=":
            raise InputError("unexpected '='", t.loc, "write key=value with a key before '='")
        item, i = _item(tokens, i, depth)
        if i < n and tokens[i].kind == "=":
            eq = tokens[i]
            if i + 1 >= n or tokens[i + 1].kind in ("=", ")", ","):
                bad = tokens[i + 1] if i + 1 < n else eq
                raise InputError("missing value after '='", bad.loc if bad is not eq else eq.loc,
                                 "write key=value")
            value, i = _item(tokens, i + 1, depth)
            item = KV(item, value, item.loc)
        out.append(item)
    if closer is not None:
        raise InputError("'(' without a matching ')'", closer.loc, "close it with ')'")
    return out, i


def _item(tokens: list[Token], i: int, depth: int) -> tuple[Union[Word, Group], int]:
    t = tokens[i]
    if t.kind == "(":
        raise InputError("unexpected '('", t.loc, "a '(' follows a name, as in SIN(0 1 50)")
    if t.kind in (")", "=", ","):  # pragma: no cover - callers filter these
        raise InputError(f"unexpected {_q(t.text)}", t.loc)
    w = _word(t)
    if t.kind == "word" and i + 1 < len(tokens) and tokens[i + 1].kind == "(":
        if depth >= MAX_GROUP_DEPTH:
            raise InputError("parentheses nested too deeply", tokens[i + 1].loc)
        args, j = _items(tokens, i + 2, depth + 1, tokens[i + 1])
        return Group(w, args, t.loc), j
    return w, i + 1


def item_text(item: Item) -> str:
    """The item written back as text (``v(a,b)``, ``k=1``, ``{x}`` as ``{x}``)."""
    if isinstance(item, KV):
        return f"{item_text(item.key)}={item_text(item.value)}"
    if isinstance(item, Group):
        return f"{item.name.text}(" + ",".join(item_text(a) for a in item.args) + ")"
    if item.kind == "expr":
        return "{" + item.text + "}"
    if item.kind == "string":
        return '"' + item.text + '"'
    return item.text


# ----------------------------------------------------------------------- .param values

def is_literal(text: str) -> bool:
    """Whether a single word is a number with an optional suffix or unit tail (``20kg``,
    ``1.2MN/m``), as opposed to an expression (``2*a``)."""
    split = split_number(text)
    if split is None:
        return False
    tail = split[1]
    return not tail or (tail[0].isalpha() and (tail.isalpha() or parse_unit(tail) is not None))


def value_expr(tokens: list[Token]) -> Expr:
    """Parse the tokens of one value (``.param`` right-hand side, ``{expr}``...)."""
    if not tokens:  # pragma: no cover - callers check
        raise InputError("missing value", None)
    first = tokens[0]
    if len(tokens) == 1 and first.kind == "expr":
        return parse_expr(first.text, Loc(first.loc.file, first.loc.line, first.loc.col + 1))
    if len(tokens) == 1 and first.kind == "word" and is_literal(first.text):
        q = read_value(first.text, first.loc, None, PARAM)
        return Expr(first.text, first.loc, Num(q.value, q.dim, first.text, 0, q.alt))
    for t in tokens:
        if t.kind == "string":
            raise InputError("a quoted string is not a value", t.loc,
                             "write a number or an expression in {braces}")
    return parse_expr(span_text(tokens), first.loc)


def parse_param_defs(tokens: list[Token], what: str = ".param") -> list[ParamDef]:
    """``name = value name = value ...``; a value runs until the next ``name =`` (outside
    parentheses) or the end of the line."""
    defs: list[ParamDef] = []
    i, n = 0, len(tokens)
    while i < n:
        t = tokens[i]
        if t.kind != "word" or not _IDENT.match(t.text):
            raise InputError(f"expected a parameter name in {what}, found {_q(t.text)}", t.loc,
                             "write name=value (names are letters, digits and _)")
        if i + 1 >= n or tokens[i + 1].kind != "=":
            at = tokens[i + 1].loc if i + 1 < n else Loc(t.loc.file, t.loc.line, t.end)
            raise InputError(f"expected '=' after parameter name {_q(t.text)}", at,
                             "write name=value")
        j = i + 2
        depth = 0
        while j < n:
            tj = tokens[j]
            if tj.kind == "(":
                depth += 1
            elif tj.kind == ")":
                depth -= 1
            elif depth <= 0 and j > i + 2 and tj.kind == "word" and j + 1 < n \
                    and tokens[j + 1].kind == "=":
                break
            j += 1
        if j == i + 2:
            at = tokens[i + 1]
            raise InputError(f"missing value for parameter {_q(t.text)}",
                             Loc(at.loc.file, at.loc.line, at.end), "write name=value")
        defs.append(ParamDef(t.text, value_expr(tokens[i + 2:j]), t.loc))
        i = j
    return defs


# ------------------------------------------------------------------------------ cards

class _Reader:
    def __init__(self, deck: Deck):
        self.deck = deck
        self.stack: list[str] = []

    def read_file(self, path: Path, at: Loc | None, title: bool) -> tuple[str | None, list[Line]]:
        text = _read_text(path, at)
        return split_lines(text, str(path), title)

    def lines(self, lines: list[Line], base: Path, out: list[Card],
              subckts: list[SubcktDef]) -> bool:
        """Parse ``lines`` appending cards to ``out`` (or to the open subckt).  Returns True
        when ``.end`` was read."""
        for line in lines:
            toks = line.tokens
            first = toks[0]
            target = subckts[-1].body if subckts else out
            if first.kind != "word":
                raise InputError(f"a line cannot start with {_q(first.text)}", first.loc,
                                 "lines start with an element name (R1, Xm1...) or a "
                                 "dot card (.tran...)")
            if not first.text.startswith("."):
                if first.text[0].isalpha():
                    target.append(ElementCard(_word(first), first.text[0].upper(),
                                              parse_items(toks[1:]), first.loc))
                    continue
                raise InputError(f"{_q(first.text)} is not an element name", first.loc,
                                 "element names start with their letter: R1, C2, Xm1...")
            card = first.low[1:]
            card = ALIASES.get(card, card)
            rest = toks[1:]
            if card == "end":
                if subckts:
                    raise InputError(f".end inside .subckt {_q(subckts[-1].name.text)}",
                                     first.loc, "close the subcircuit with .ends first")
                if not self.stack:
                    self.deck.end = first.loc
                return True
            if card == "param":
                if not rest:
                    raise InputError(".param needs name=value", first.loc)
                target.append(ParamCard(parse_param_defs(rest), first.loc))
            elif card == "subckt":
                subckts.append(self.subckt(first, rest))
            elif card == "ends":
                if not subckts:
                    raise InputError(".ends without .subckt", first.loc)
                sub = subckts.pop()
                if rest and (rest[0].low != sub.name.low or len(rest) > 1):
                    raise InputError(f".ends {_clip(rest[0].text)} closes .subckt "
                                     f"{_clip(sub.name.text)}",
                                     rest[0].loc, f"write .ends {sub.name.text}")
                (subckts[-1].body if subckts else out).append(sub)
            elif card == "include":
                if len(rest) != 1 or rest[0].kind not in ("word", "string"):
                    raise InputError(".include needs one file name", first.loc,
                                     'write .include "file.cir"')
                self.include(_find(base, rest[0].text), rest[0].loc, base, target, subckts,
                             None)
            elif card == "lib":
                if len(rest) == 1:
                    raise InputError(".lib with one name defines a library section; it "
                                     "belongs in a library file", first.loc,
                                     "to use a section write .lib file section")
                if len(rest) != 2 or rest[0].kind not in ("word", "string") \
                        or rest[1].kind != "word":
                    raise InputError(".lib needs a file and a section name", first.loc,
                                     "write .lib file.lib section")
                self.include(_find(base, rest[0].text), rest[0].loc, base, target, subckts,
                             rest[1])
            elif card == "endl":
                raise InputError(".endl outside a library section", first.loc)
            elif card == "model":
                target.append(self.model(first, rest))
            elif card == "title":
                target.append(TitleCard(span_text(rest).strip(), first.loc))
            elif card in CONTROL_CARDS:
                target.append(DotCard(card, parse_items(rest), first.loc))
            elif card in UNSUPPORTED:
                raise InputError(f"{_q(first.text)} is not supported", first.loc,
                                 UNSUPPORTED[card])
            else:
                close = difflib.get_close_matches(card, KNOWN_CARDS, 1)
                raise InputError(f"unknown dot card {_q(first.text)}", first.loc,
                                 f"did you mean '.{close[0]}'?" if close else
                                 "known cards: " + " ".join("." + c for c in KNOWN_CARDS))
        return False

    def subckt(self, first: Token, rest: list[Token]) -> SubcktDef:
        if not rest or rest[0].kind != "word":
            raise InputError(".subckt needs a name", first.loc, "write .subckt NAME ports...")
        name = rest[0]
        ports: list[Word] = []
        i = 1
        while i < len(rest):
            t = rest[i]
            if t.kind == "word" and t.low == "params:":
                i += 1
                break
            if t.kind == "word" and i + 1 < len(rest) and rest[i + 1].kind == "=":
                break
            if t.kind != "word":
                raise InputError(f"unexpected {_q(t.text)} in .subckt ports", t.loc,
                                 "write .subckt NAME port1 port2 ... params: k=v")
            if t.text == "0":
                raise InputError("node 0 cannot be a subcircuit port", t.loc,
                                 "node 0 is global; use it directly inside the subcircuit")
            if any(p.low == t.low for p in ports):
                raise InputError(f"port {_q(t.text)} is listed twice", t.loc)
            ports.append(_word(t))
            i += 1
        params = parse_param_defs(rest[i:], ".subckt") if i < len(rest) else []
        return SubcktDef(_word(name), ports, params, [], first.loc)

    def model(self, first: Token, rest: list[Token]) -> ModelCard:
        items = parse_items(rest)
        if not items or not isinstance(items[0], Word) or items[0].kind != "word":
            raise InputError(".model needs a name and a type", first.loc,
                             "write .model NAME D(IS=1e-14 N=1)")
        name = items[0]
        if len(items) < 2:
            raise InputError(f".model {_clip(name.text)} needs a type", first.loc,
                             "write .model NAME D(...) or DSW(VF=... RON=...)")
        typ = items[1]
        params: list[KV] = []
        if isinstance(typ, Group):
            args = typ.args
            typ_word = typ.name
        elif isinstance(typ, Word):
            args = []
            typ_word = typ
        else:
            raise InputError("expected a model type", typ.loc)
        for it in list(args) + list(items[2:]):
            if not isinstance(it, KV) or not isinstance(it.key, Word):
                raise InputError("model parameters are written name=value", it.loc,
                                 "write .model NAME D(IS=1e-14 N=1)")
            params.append(it)
        return ModelCard(name, typ_word, params, first.loc)

    def include(self, path: Path, at: Loc, base: Path, target: list[Card],
                subckts: list[SubcktDef], section: Token | None) -> None:
        try:
            resolved = str(path.resolve())
        except (OSError, RuntimeError):
            resolved = str(path)
        if resolved in self.stack:
            raise InputError(f"{_qpath(path)} includes itself (through "
                             + " -> ".join(Path(p).name for p in self.stack + [resolved]) + ")",
                             at, "remove the circular .include/.lib")
        if len(self.stack) >= MAX_INCLUDE_DEPTH:
            raise InputError("includes nested too deeply", at)
        _, lines = self.read_file(path, at, title=False)
        self.deck.files.append(str(path))
        if section is not None:
            lines = _lib_section(lines, section, path)
        self.stack.append(resolved + ("#" + section.low if section else ""))
        try:
            self.lines(lines, path.parent, target, subckts)
        finally:
            self.stack.pop()


LIBRARY_DIR = Path(__file__).resolve().parents[1] / "library" / "netlists"


def _find(base: Path, name: str) -> Path:
    """An included file: relative to the including file, else (a bare relative name not found
    there) one of the netlists shipped in ``mechanet/library/netlists`` (``.include
    harvester_full.lib``)."""
    p = base / name
    if not p.exists() and not Path(name).is_absolute() and (LIBRARY_DIR / name).exists():
        return LIBRARY_DIR / name
    return p


def _lib_section(lines: list[Line], section: Token, path: Path) -> list[Line]:
    """The lines of ``.lib section`` ... ``.endl`` in a library file."""
    found: list[str] = []
    for k, line in enumerate(lines):
        toks = line.tokens
        if toks[0].low == ".lib" and len(toks) == 2:
            found.append(toks[1].text)
            if toks[1].low == section.low:
                body: list[Line] = []
                for line2 in lines[k + 1:]:
                    if line2.tokens[0].low == ".endl":
                        return body
                    if line2.tokens[0].low == ".lib" and len(line2.tokens) == 2:
                        break
                    body.append(line2)
                raise InputError(f"library section {_q(toks[1].text)} has no .endl",
                                 toks[0].loc, "end the section with .endl")
    close = difflib.get_close_matches(section.low, [f.lower() for f in found], 1)
    raise InputError(f"no section {_q(section.text)} in library {_qpath(path)}", section.loc,
                     f"did you mean {_q(close[0])}?" if close else
                     ("sections: " + ", ".join(found)) if found else
                     "the library file has no '.lib section' lines")


def _read_text(path: Path, at: Loc | None) -> str:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"file {_qpath(path)} not found", at,
                         "paths are relative to the file that names them") from None
    except IsADirectoryError:
        raise InputError(f"{_qpath(path)} is a directory, not a file", at) from None
    except OSError as e:
        raise InputError(f"cannot read {_qpath(path)}: {e.strerror or e}", at) from None
    # the BOM goes before decoding: a file that is not valid UTF-8 after it would otherwise
    # keep it as three latin-1 characters
    data = data.removeprefix(codecs.BOM_UTF8)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def parse_text(text: str, name: str = "<string>", base: Path | None = None) -> Deck:
    """Parse a top-level deck given as text.  ``base``: directory for relative includes
    (default: the directory of ``name`` when it is a path, else the working directory)."""
    if base is None:
        base = Path(name).parent if not name.startswith("<") else Path(os.getcwd())
    title, lines = split_lines(text, name, title=True)
    deck = Deck(title or "", [], name, [name])
    reader = _Reader(deck)
    subckts: list[SubcktDef] = []
    reader.lines(lines, base, deck.cards, subckts)
    if subckts:
        raise InputError(f".subckt {subckts[-1].name.text} has no .ends", subckts[-1].loc,
                         f"close it with .ends {subckts[-1].name.text}")
    return deck


def parse_file(path: str | os.PathLike[str]) -> Deck:
    """Read and parse a top-level netlist file (the first line is its title)."""
    p = Path(path)
    text = _read_text(p, None)
    return parse_text(text, str(p), p.parent)
