"""Split netlist text into logical lines of tokens.

Rules (SPICE):

* The first physical line of a top-level deck is its title, whatever it contains.  Included
  files (``.include``, ``.lib``) have no title line.
* A line whose first non-blank character is ``*`` is a comment.  ``;`` starts an inline comment
  anywhere, and so does ``$`` when it stands at the start of the line or after a blank and is
  followed by a blank or the end of the line (``R1 a b 1k $ load``).
* A line whose first non-blank character is ``+`` continues the previous logical line (comment
  and blank lines may stand between them).
* Tokens: ``(``, ``)``, ``=`` and ``,`` are tokens of their own; ``{expr}`` (nested braces
  allowed) and ``'expr'`` are single tokens of kind ``expr``; ``"text"`` is a single token of
  kind ``string``; anything else up to a blank or one of those characters is a ``word``.
* A UTF-8 byte-order mark at the start of the text is dropped (columns count from the
  character after it).
* Every token keeps its file, line and column (:class:`mechanet.errors.Loc`) and its original
  spelling; ``Token.low`` is the lower-case spelling used for case-insensitive comparison.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import InputError, Loc

PUNCT = "()=,"
BOM = "\ufeff"


@dataclass(frozen=True)
class Token:
    """One token.  ``text`` is as written (for ``expr`` and ``string`` tokens without the
    delimiters); ``end`` is the column just after the token on its physical line."""

    text: str
    loc: Loc
    kind: str = "word"          # word | expr | string | ( | ) | = | ,
    end: int = 0

    @property
    def low(self) -> str:
        return self.text.lower()

    def is_punct(self, ch: str) -> bool:
        return self.kind == ch


@dataclass
class Line:
    """A logical line: its tokens (continuations joined) and the location of its first token."""

    tokens: list[Token]
    loc: Loc
    raw: list[str] = field(default_factory=list)   # physical lines making it up

    @property
    def first(self) -> Token:
        return self.tokens[0]


def _strip_comment(text: str) -> str:
    """Remove a ``;`` or ``$ `` inline comment, ignoring those inside quotes and braces."""
    depth = 0
    quote: str | None = None
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = None
            continue
        if ch in "'\"":
            quote = ch
        elif ch == "{":
            depth += 1
        elif ch == "}":
            depth = max(0, depth - 1)
        elif depth == 0 and ch == ";":
            return text[:i]
        elif depth == 0 and ch == "$":
            before_ok = i == 0 or text[i - 1] in " \t"
            after_ok = i + 1 == len(text) or text[i + 1] in " \t"
            if before_ok and after_ok:
                return text[:i]
    return text


def tokenize_line(text: str, file: str, lineno: int, col0: int = 1) -> list[Token]:
    """Tokenize one physical line (comments already removed).  ``col0`` is the column of
    ``text[0]``."""
    toks: list[Token] = []
    i, n = 0, len(text)
    while i < n:
        ch = text[i]
        if ch in " \t\r\f\v":
            i += 1
            continue
        loc = Loc(file, lineno, col0 + i)
        if ch in PUNCT:
            toks.append(Token(ch, loc, ch, col0 + i + 1))
            i += 1
        elif ch == "{":
            depth, j = 0, i
            while j < n:
                if text[j] == "{":
                    depth += 1
                elif text[j] == "}":
                    depth -= 1
                    if depth == 0:
                        break
                j += 1
            if j >= n:
                raise InputError("unterminated '{' expression", loc,
                                 "close the expression with '}' on the same line")
            toks.append(Token(text[i + 1:j], loc, "expr", col0 + j + 1))
            i = j + 1
        elif ch in "'\"":
            j = text.find(ch, i + 1)
            if j < 0:
                raise InputError(f"unterminated {ch} quote", loc,
                                 f"close the quoted text with {ch} on the same line")
            toks.append(Token(text[i + 1:j], loc, "expr" if ch == "'" else "string",
                              col0 + j + 1))
            i = j + 1
        elif ch == "}":
            raise InputError("'}' without a matching '{'", loc)
        else:
            j = i
            while j < n and text[j] not in " \t\r\f\v" + PUNCT + "{}'\"":
                j += 1
            toks.append(Token(text[i:j], loc, "word", col0 + j))
            i = j
    return toks


def split_lines(text: str, file: str, title: bool = True) -> tuple[str | None, list[Line]]:
    """Split ``text`` into ``(title, logical lines)``.

    ``title``: the first physical line is the deck's title (top-level files); the title is
    returned as written (stripped), or None when ``title`` is False.
    """
    lines: list[Line] = []
    deck_title: str | None = None
    # a byte-order mark is an encoding artefact, not text: left in, it would become part of
    # the title or of the first card of an included file ('\ufeff.subckt')
    physical = text.removeprefix(BOM).splitlines()
    start = 0
    if title:
        deck_title = physical[0].strip() if physical else ""
        start = 1
    for idx in range(start, len(physical)):
        raw = physical[idx]
        lineno = idx + 1
        stripped = raw.lstrip()
        if not stripped or stripped.startswith("*"):
            continue
        lead = len(raw) - len(stripped)
        body = _strip_comment(raw)
        if stripped.startswith("+"):
            toks = tokenize_line(body[lead + 1:], file, lineno, lead + 2)
            if not lines:
                raise InputError("continuation line '+' with no line to continue",
                                 Loc(file, lineno, lead + 1),
                                 "remove the '+' or join it to a previous line")
            lines[-1].tokens.extend(toks)
            lines[-1].raw.append(raw)
            continue
        toks = tokenize_line(body, file, lineno, 1)
        if not toks:
            continue
        lines.append(Line(toks, toks[0].loc, [raw]))
    return deck_title, lines


def span_text(tokens: list[Token]) -> str:
    """Reconstruct the source text of ``tokens`` keeping their spacing when they are on the same
    physical line (so columns inside the text map back to the file), joined by a blank
    otherwise.  Delimiters of ``expr`` tokens are restored as parentheses."""
    out: list[str] = []
    prev: Token | None = None
    for t in tokens:
        if prev is not None:
            if prev.loc.line == t.loc.line and t.loc.col >= prev.end:
                out.append(" " * (t.loc.col - prev.end))
            else:
                out.append(" ")
        if t.kind == "expr":
            out.append("(" + t.text + ")")
        else:
            out.append(t.text)
        prev = t
    return "".join(out)
