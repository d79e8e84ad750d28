"""The Python API: load a netlist, override parameters, simulate, read named signals.

    import mechanet.api as mn
    model = mn.load("examples/rc_step.cir", params={"rval": 2e3})
    model.set("C1.c", 2e-6)            # runtime parameter: no recompilation
    res = model.tran(5e-3)
    res["v(out)"], res.unit("v(out)")  # numpy array, "V"

The CLI (``mechanet run`` ...) is a thin layer over these functions.
"""
from __future__ import annotations

from pathlib import Path

from .netlist import Circuit
from .solvers import Model, Result


def parse(path: str | Path, params: dict[str, float] | None = None) -> Circuit:
    """Parse and elaborate a netlist file; ``params`` override top-level ``.param`` values."""
    from .netlist import load as _load

    return _load(str(path), overrides=params)


def parses(text: str, name: str = "<string>", params: dict[str, float] | None = None) -> Circuit:
    from .netlist import loads as _loads

    return _loads(text, name=name, overrides=params)


def load(path: str | Path, params: dict[str, float] | None = None,
         jit: bool | None = None) -> Model:
    """Parse, check and compile a netlist into a Model ready to simulate."""
    return Model(parse(path, params), jit=jit)


def loads(text: str, name: str = "<string>", params: dict[str, float] | None = None,
          jit: bool | None = None) -> Model:
    return Model(parses(text, name, params), jit=jit)


def simulate(path: str | Path, params: dict[str, float] | None = None) -> list[Result]:
    """Run every analysis of a netlist; returns one Result per analysis."""
    return load(path, params).run()


__all__ = ["parse", "parses", "load", "loads", "simulate", "Model", "Result", "Circuit"]
