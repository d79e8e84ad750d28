"""Quoting user text in messages.

Every error or warning that repeats something the user wrote goes through :func:`clip` (or
:func:`q`, which adds the quotes), so that a 100 kB token, a control character or an escape
sequence in a netlist never reaches the terminal as it is: long text is cut to its first
``MAX_QUOTE`` characters followed by ``...`` and its length, and characters that are not
printable are shown as Python escapes (``\\x00``, ``\\u200b``).
"""
from __future__ import annotations

MAX_QUOTE = 60      # characters of a token repeated in a message
MAX_PATH = 240      # file names are longer than tokens and worth seeing whole


def _printable(text: str) -> str:
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii")
                   for ch in text)


def clip(text: object, limit: int = MAX_QUOTE) -> str:
    """``text`` as a message may repeat it: whole when at most ``limit`` characters, else its
    first ``limit`` characters, ``...`` and the full length; non-printable characters
    escaped."""
    s = str(text)
    if len(s) <= limit:
        return _printable(s)
    return f"{_printable(s[:limit])}... ({len(s)} characters)"


def q(text: object, limit: int = MAX_QUOTE) -> str:
    """``'text'`` clipped as :func:`clip` does."""
    return "'" + clip(text, limit) + "'"


def qpath(path: object) -> str:
    """A file name in quotes, clipped at ``MAX_PATH`` characters."""
    return q(path, MAX_PATH)
