"""Netlist text <-> Circuit: parser, parameter expressions, subcircuits, elaboration, writer.

``load(path)`` / ``loads(text)`` read a netlist into a :class:`Circuit`; ``write(circuit)``
produces netlist text that reads back to an equal circuit; ``parse_file(path)`` stops at the
syntax tree.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping

from .circuit import GROUND, Analysis, Circuit, Element, Measure, Waveform
from .parser import Deck, parse_file, parse_text


def load(path: str | os.PathLike[str], overrides: Mapping[str, float] | None = None) -> Circuit:
    """Read and elaborate the netlist file ``path``.

    ``overrides``: SI values replacing top-level ``.param`` values before they are evaluated
    (an unknown name is an InputError)."""
    from .elaborate import elaborate
    return elaborate(parse_file(path), overrides)


def loads(text: str, name: str = "<string>",
          overrides: Mapping[str, float] | None = None) -> Circuit:
    """Read and elaborate netlist ``text``; ``name`` is used in locations and, when it is a
    path, as the base of relative includes and data files."""
    from .elaborate import elaborate
    base = Path(name).parent if not name.startswith("<") else None
    return elaborate(parse_text(text, name, base), overrides)


def write(circuit: Circuit) -> str:
    """Netlist text of ``circuit`` (flattened) that :func:`loads` reads back to an equal
    circuit."""
    from .writer import write as _write
    return _write(circuit)


__all__ = ["GROUND", "Analysis", "Circuit", "Element", "Measure", "Waveform", "Deck",
           "parse_file", "parse_text", "load", "loads", "write"]
