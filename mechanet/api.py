"""The Python API: load a netlist, override parameters, simulate, read named signals.

    import mechanet.api as mn
    model = mn.load("examples/rc_step.cir", params={"rval": 2e3})
    model.set("C1.c", 2e-6)            # runtime parameter: no recompilation
    res = model.tran(5e-3)
    res["v(out)"], res.unit("v(out)")  # numpy array, "V"

The CLI (``mechanet run`` ...) is a thin layer over these functions.

:class:`Model` here is the solver's model (:class:`mechanet.solvers.Model`) with what a
netlist adds: everything that can be checked without simulating is checked when the model is
built or before a run starts, with the netlist location (a structurally singular system, a
``.print``/``.meas`` probe the results will not have, a run with no analysis, a periodic run
with no room for two periods), and results name their signals with the netlist's spelling
(``F(Xk)``, ``V(Out)``; lookups stay case-insensitive).
"""
from __future__ import annotations

import inspect
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError, Loc
from .netlist import Circuit
from .netlist.circuit import GROUND
from .netlist.quoting import clip, q
from .solvers import Model as _SolverModel
from .solvers import Result
from .solvers import structure
from .solvers.result import display_name

_TRAN = inspect.signature(_SolverModel.tran)


class Model(_SolverModel):
    """A netlist compiled for simulation (see :class:`mechanet.solvers.Model`), checked
    completely before any run: ``Model(circuit)`` raises InputError for what would otherwise
    fail only during or after a simulation."""

    def __init__(self, circuit: Circuit, jit: bool | None = None):
        super().__init__(circuit, jit=jit)
        structure.check_equations(self.system)
        self._check_probes()
        for an in circuit.analyses:
            if an.kind == "tran":      # the netlist's own periodic options on its own .tran
                self._periodic_check(float(an.args.get("tstart", 0.0)),
                                     float(an.args["tstop"]), {}, an.loc)

    # -- checks that need no simulation ------------------------------------------------------
    def _signal_names(self, analysis: str) -> dict[str, str]:
        """The signals (canonical name -> unit) an analysis of this model returns: every
        output of the system, and for a transient the integrated positions and angles."""
        from .analogies import DOMAINS

        names = {k: unit for k, (_, unit) in self.system.outputs.items()}
        if analysis == "tran":
            for node in self.system.node_index:
                dom = DOMAINS[self.circuit.node_domains.get(node, "electrical")]
                if dom.integral and "#" not in node:
                    names[f"{dom.integral}({node})"] = dom.integral_unit or ""
        return names

    def _skeleton(self, analysis: str) -> Result:
        names = self._signal_names(analysis)
        t = np.array([0.0, 1.0])
        skel = Result(analysis, t, {k: np.zeros(2) for k in names}, names)
        return self._present(skel)

    def _check_probes(self) -> None:
        """Every ``.print``/``.save`` probe exists in the result of every analysis it will be
        written for, and every ``.meas`` reads signals a transient has."""
        from .reports.measure import check_signals

        kinds = [a.kind for a in self.circuit.analyses] or ["tran"]
        for kind in dict.fromkeys(kinds):
            skel = self._skeleton(kind)
            for probe in self.circuit.probes:
                for part in _parts(probe):
                    if part not in skel:
                        where = "" if kind == "tran" else \
                            f" of .{kind} (positions and angles are integrated in .tran only)"
                        raise InputError(
                            f"the results{where} have no signal {q(part)} for .print "
                            f"{clip(probe)}", self.circuit.probe_locs.get(probe),
                            "known: " + ", ".join(clip(n) for n in sorted(skel.names)[:16]))
        if self.circuit.measures:
            check_signals(self.circuit.measures, self._skeleton("tran"))

    def _periodic_check(self, tstart: float, tstop: float, given: dict[str, Any],
                        tran_loc: Loc | None) -> None:
        """The periodic settings of a transient from ``tstart`` to ``tstop`` (``given``: the
        caller's periodic keywords) are valid and leave room for the periods needed: the
        solver's own check, run before the simulation, with the netlist location of what is
        wrong (the ``.options periodic=`` when the period comes from the netlist, else the
        ``.tran`` line)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")     # the run itself repeats them
            copts = self._circuit_options()
        keys = ("period", "periodic_tol", "periodic_max", "periodic_keep")
        spec = {k: v for k, v in copts.items() if k in keys}
        spec.update({k: v for k, v in given.items() if v is not None})
        if not spec.get("period"):
            return
        from_netlist = given.get("period") is None
        locs = self.circuit.option_locs
        loc = locs.get("periodic") if from_netlist else tran_loc
        try:
            self._periodic_options(spec, tstart, tstop)
        except InputError as e:
            if e.loc is not None or loc is None:
                raise
            raise InputError(e.message, loc, e.hint) from None

    # -- analyses ----------------------------------------------------------------------------
    def tran(self, tstop: float, *args: Any, **kwargs: Any) -> Result:
        """Transient analysis, as :meth:`mechanet.solvers.Model.tran`; the result's signals
        carry the netlist's spelling."""
        bound = _TRAN.bind(self, tstop, *args, **kwargs)
        bound.apply_defaults()
        a = bound.arguments
        self._periodic_check(float(a["tstart"]), float(a["tstop"]), {
            "period": a["periodic"], "periodic_tol": a["periodic_tol"],
            "periodic_max": a["periodic_max"], "periodic_keep": a["periodic_keep"]}, None)
        return self._present(super().tran(tstop, *args, **kwargs))

    def op(self) -> Result:
        """Operating point, as :meth:`mechanet.solvers.Model.op`."""
        return self._present(super().op())

    def dc(self, source: str, start: float, stop: float, step: float) -> Result:
        """DC sweep, as :meth:`mechanet.solvers.Model.dc`."""
        return self._present(super().dc(source, start, stop, step))

    def run(self, progress=None, **tran_options) -> list[Result]:
        """Every analysis of the netlist, in order (see :meth:`mechanet.solvers.Model.run`);
        what can be refused before simulating is refused first, with its netlist line."""
        c = self.circuit
        if not c.analyses:
            raise InputError("the netlist has no analysis (.tran, .op or .dc): nothing to run",
                             c.end_loc or Loc(c.source, 1, 1),
                             "add e.g. '.tran 1u 1m'" + (" before .end" if c.end_loc else ""))
        given = {"period": tran_options.get("periodic")}
        for k in ("periodic_tol", "periodic_max", "periodic_keep"):
            given[k] = tran_options.get(k)
        for an in c.analyses:
            if an.kind == "tran":
                self._periodic_check(float(an.args.get("tstart", 0.0)),
                                     float(an.args["tstop"]), given, an.loc)
        return super().run(progress=progress, **tran_options)

    # -- results -----------------------------------------------------------------------------
    def _present(self, res: Result) -> Result:
        """Add the two-node probes of ``.print`` (``v(a,b)``) and spell every signal as the
        netlist does."""
        for probe in self.circuit.probes:
            if "," not in probe or probe in res:
                continue
            fn, inner = probe[:-1].split("(", 1)
            a, b = inner.split(",", 1)
            # v(a,b) = v(a) - v(b), named after the domain's function of its node (vel(a,b))
            ref = res.resolve(f"{fn}({a if a != GROUND else b})")
            y = np.zeros(len(res.t))
            if a != GROUND:
                y = y + res[f"{fn}({a})"]
            if b != GROUND:
                y = y - res[f"{fn}({b})"]
            name = ref[:ref.index("(")] + probe[probe.index("("):]
            res.signals[name] = y
            res.units[name] = res.units[ref]
        nodes = self.circuit.node_names
        elements = {k.lower(): k for k in self.circuit.elements}
        res.respell(lambda k: display_name(k, nodes, elements))
        return res


def _parts(probe: str) -> list[str]:
    """``v(a,b)`` -> ``['v(a)', 'v(b)']`` (node 0 left out); a one-node probe as it is."""
    if "(" not in probe or "," not in probe:
        return [probe]
    fn, inner = probe[:-1].split("(", 1)
    return [f"{fn}({n})" for n in inner.split(",") if n != GROUND] or [probe]


def parse(path: str | Path, params: dict[str, float] | None = None) -> Circuit:
    """Parse and elaborate a netlist file; ``params`` override top-level ``.param`` values."""
    from .netlist import load as _load

    return _load(str(path), overrides=params)


def parses(text: str, name: str = "<string>", params: dict[str, float] | None = None) -> Circuit:
    """Parse and elaborate netlist ``text`` (``name``: its file name for locations and
    relative includes); ``params`` override top-level ``.param`` values."""
    from .netlist import loads as _loads

    return _loads(text, name=name, overrides=params)


def load(path: str | Path, params: dict[str, float] | None = None,
         jit: bool | None = None) -> Model:
    """Parse, check and compile a netlist into a Model ready to simulate."""
    return Model(parse(path, params), jit=jit)


def loads(text: str, name: str = "<string>", params: dict[str, float] | None = None,
          jit: bool | None = None) -> Model:
    """Parse, check and compile netlist ``text`` into a Model ready to simulate."""
    return Model(parses(text, name, params), jit=jit)


def simulate(path: str | Path, params: dict[str, float] | None = None) -> list[Result]:
    """Run every analysis of a netlist; returns one Result per analysis."""
    return load(path, params).run()


__all__ = ["parse", "parses", "load", "loads", "simulate", "Model", "Result", "Circuit"]
