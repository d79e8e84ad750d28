"""Error types shared by every stage.

`InputError` is a user's mistake (exit code 2): it always carries a source location when one
exists, and a hint.  `SimulationError` is a run that failed (exit code 1): no convergence, Zeno.
Anything else escaping to the CLI is a bug in mechanet (exit code 3).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Loc:
    """A position in a netlist or data file (1-based line and column)."""

    file: str
    line: int
    col: int = 1

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


class MechanetError(Exception):
    """Base of all errors mechanet raises on purpose."""


class InputError(MechanetError):
    """Bad user input: syntax, semantics, units, structure, data files."""

    def __init__(self, message: str, loc: Loc | None = None, hint: str | None = None):
        super().__init__(message)
        self.message = message
        self.loc = loc
        self.hint = hint

    def __str__(self) -> str:
        where = f"{self.loc}: " if self.loc else ""
        text = f"{where}error: {self.message}"
        if self.hint:
            text += f"\n  hint: {self.hint}"
        return text


class StructuralError(InputError):
    """A netlist that parses but cannot be solved: floating node, source loop, singular system."""


class SimulationError(MechanetError):
    """A well-formed problem whose simulation failed (no convergence, Zeno behaviour)."""

    def __init__(self, message: str, time: float | None = None):
        super().__init__(message)
        self.message = message
        self.time = time

    def __str__(self) -> str:
        at = f" (at t = {self.time:.9g} s)" if self.time is not None else ""
        return f"simulation error{at}: {self.message}"


class InputWarning(UserWarning):
    """A reading of the input that deserves the user's attention but is not fatal."""

    def __init__(self, message: str, loc: Loc | None = None):
        super().__init__(message)
        self.message = message
        self.loc = loc

    def __str__(self) -> str:
        where = f"{self.loc}: " if self.loc else ""
        return f"{where}warning: {self.message}"


class SimulationWarning(UserWarning):
    """A run that completed but whose result deserves the user's attention (e.g. a periodic
    steady state not reached within the limits).  The CLI prints it as ``warning: ...``."""

    def __init__(self, message: str, time: float | None = None):
        super().__init__(message)
        self.message = message
        self.time = time

    def __str__(self) -> str:
        return self.message
