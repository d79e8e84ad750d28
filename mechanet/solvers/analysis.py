"""Analyses on a compiled model: transient, operating point, DC sweep.

``Model`` is built once per circuit structure (checks, sympy assembly, kernel compilation);
its parameter vector can then be changed freely (``model.set('R1.r', 10)``) and each analysis
reuses the same compiled kernels.
"""
from __future__ import annotations

import time as _time
from typing import Callable

import numpy as np

from ..analogies import DOMAINS
from ..errors import InputError
from ..library import get as get_component
from ..netlist.circuit import Circuit
from . import structure
from .compile import compile_system
from .mna import System, assemble
from .result import EnergyReport, EnergyTerm, Event, Result
from .transient import Stepper, TranOptions, Transient, operating_point_state


class Model:
    """A circuit compiled for simulation.  Parameters are runtime values keyed
    ``"element.param"`` (case-insensitive)."""

    def __init__(self, circuit: Circuit, jit: bool | None = None):
        t0 = _time.perf_counter()
        self.circuit = circuit
        structure.check(circuit)
        self.system: System = assemble(circuit, structure.fixed_nodes(circuit))
        t1 = _time.perf_counter()
        self.kernels = compile_system(self.system, jit=jit)
        self.timing = {"assemble": t1 - t0, "compile": _time.perf_counter() - t1}
        self.values = np.array(self.system.param_values, dtype=float)
        self._index = {f"{e}.{p}".lower(): k for k, (e, p) in enumerate(self.system.param_keys)}

    # -- parameters ---------------------------------------------------------------------------
    @property
    def parameters(self) -> dict[str, float]:
        return {k: float(self.values[i]) for k, i in self._index.items()}

    def set(self, name: str, value: float) -> None:
        """Change a runtime parameter (``"R1.r"``) without recompiling."""
        key = name.lower()
        if key not in self._index:
            struct = {k.lower() for k in self.system.structural}
            if key in struct:
                raise InputError(f"parameter '{name}' is structural (it was 0 or is an integer "
                                 "count); change it in the netlist, which recompiles")
            raise InputError(f"unknown parameter '{name}'",
                             hint="known: " + ", ".join(sorted(self._index)[:12]))
        el_name, pname = self.system.param_keys[self._index[key]]
        el = self.circuit.elements.get(el_name)
        spec = get_component(el.kind).param(pname) if el is not None else None
        if spec is not None:
            problem = spec.check(float(value))
            if problem:
                raise InputError(f"parameter '{name}' = {value:g} is out of range: {problem}",
                                 el.loc)
        self.values[self._index[key]] = float(value)

    # -- analyses -----------------------------------------------------------------------------
    def tran(self, tstop: float, tstep: float = 0.0, tstart: float = 0.0, tmax: float = 0.0,
             uic: bool = False, progress: Callable[[float], None] | None = None,
             **options) -> Result:
        opts = TranOptions(tstop=tstop, tstep=tstep, tstart=tstart, tmax=tmax, uic=uic)
        for k, v in {**self._circuit_options(), **options}.items():
            if hasattr(opts, k):
                setattr(opts, k, v)
        x0 = None
        if self.circuit.ic or uic:
            x0 = np.zeros(self.system.n)
            for node, val in self.circuit.ic.items():
                idx = self.system.node_index.get(node)
                if idx is None:
                    raise InputError(f".ic names unknown node '{node}'")
                x0[idx] = val
            if not uic:
                opts.uic = True
        tr = Transient(self.system, self.kernels, self.values, opts, x0=x0, progress=progress)
        tr.stored_fn = self._stored_energy_fn()
        c0 = _time.perf_counter()
        T, X, DX, modes, stats = tr.run()
        stats["seconds"] = _time.perf_counter() - c0
        res = self._result("tran", T, X, stats, DX=DX)
        res.events = [Event(*e) for e in tr.events]
        if res.energy is not None:
            res.energy.impact = tr.impact
        if tstart > 0:
            keep = T >= tstart
            res.t = T[keep]
            res.signals = {k: v[keep] for k, v in res.signals.items()}
        return res

    def op(self) -> Result:
        st = Stepper(self.system, self.kernels, self.values)
        s = np.array([0.0 if w.kind == "diode" else 1.0 for w in self.system.switches])
        sig = np.zeros(len(s))
        u = st.src.dc()
        x = operating_point_state(st, 0.0, u, s, sig)
        return self._result("op", np.array([0.0]), x[:, None], {}, U=u[:, None])

    def dc(self, source: str, start: float, stop: float, step: float) -> Result:
        from ..netlist.circuit import Waveform

        names = {s.element.lower(): k for k, s in enumerate(self.system.sources)}
        if source.lower() not in names:
            raise InputError(f".dc sweeps '{source}', which is not an independent source")
        k = names[source.lower()]
        if step == 0 or (stop - start) / step < 0:
            raise InputError(".dc step must be non-zero and go from start towards stop")
        npts = int(np.floor((stop - start) / step + 1e-9)) + 1
        values = start + step * np.arange(npts)
        st = Stepper(self.system, self.kernels, self.values)
        s = np.array([0.0 if w.kind == "diode" else 1.0 for w in self.system.switches])
        sig = np.zeros(len(s))
        saved = self.system.sources[k].waveform
        xs, us = [], []
        try:
            for v in values:
                self.system.sources[k].waveform = Waveform("dc", (float(v),), dc=float(v))
                st.src = type(st.src)(self.system)
                u = st.src.dc()
                xs.append(operating_point_state(st, 0.0, u, s, sig))
                us.append(u)
        finally:
            self.system.sources[k].waveform = saved
        res = self._result("dc", values, np.array(xs).T, {}, U=np.array(us).T)
        res.sweep = values
        return res

    def run(self, progress=None) -> list[Result]:
        """Every analysis of the netlist, in order."""
        out = []
        if not self.circuit.analyses:
            raise InputError("the netlist has no analysis (.tran, .op or .dc)",
                             hint="add e.g. '.tran 1u 1m'")
        for an in self.circuit.analyses:
            a = an.args
            if an.kind == "tran":
                out.append(self.tran(a["tstop"], a.get("tstep", 0.0), a.get("tstart", 0.0),
                                     a.get("tmax", 0.0) or 0.0, bool(a.get("uic", False)),
                                     progress=progress))
            elif an.kind == "op":
                out.append(self.op())
            elif an.kind == "dc":
                out.append(self.dc(a["source"], a["start"], a["stop"], a["step"]))
        return out

    # -- helpers ------------------------------------------------------------------------------
    def _circuit_options(self) -> dict:
        o = {}
        for k, v in self.circuit.options.items():
            k = k.lower()
            if k in ("reltol", "abstol"):
                o[k] = float(v)
            elif k == "method":
                o["method"] = str(v).lower()
                if o["method"] not in ("gear", "bdf"):
                    import warnings

                    from ..errors import InputWarning

                    warnings.warn(InputWarning(
                        f".options method={v}: mechanet integrates with variable-step BDF "
                        "(SPICE's gear, orders 1-2) whatever the method; trapezoidal "
                        "integration is not implemented"))
            elif k == "maxord":
                o["maxord"] = int(v)
        return o

    def _stored_energy_fn(self):
        """Total stored energy at (x, t), J (used around switching re-initialisations)."""
        from .kernels_common import encode_waveforms

        wf = encode_waveforms([s.waveform for s in self.system.sources])
        u = np.zeros(3 * len(self.system.sources))

        def stored(x, t):
            self.kernels.sources(t, *wf, u)
            return float(self.kernels.stored(x, t, u, self.values))
        return stored

    def _result(self, kind: str, T: np.ndarray, X: np.ndarray, stats: dict,
                U: np.ndarray | None = None, DX: np.ndarray | None = None) -> Result:
        if U is None:
            U = _source_matrix(self.system, self.kernels, T)
        if DX is None:
            DX = np.zeros_like(X)
        vals = self.kernels.outputs(X, DX, T, U, self.values)
        signals, units = {}, {}
        for (name, (_, unit)), v in zip(self.system.outputs.items(), vals):
            signals[name] = np.asarray(v, dtype=float)
            units[name] = unit
        # Integrated across variables: displacement and angle of mechanical nodes.
        if kind == "tran":
            for node, idx in self.system.node_index.items():
                dom = DOMAINS[self.circuit.node_domains.get(node, "electrical")]
                if dom.integral and "#" not in node:
                    v = X[idx]
                    pos = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(T))])
                    signals[f"{dom.integral}({node})"] = pos
                    units[f"{dom.integral}({node})"] = dom.integral_unit
        energy = None
        if kind == "tran" and len(T) > 1:
            nout = len(self.system.outputs)
            terms = []
            for k, term in enumerate(self.system.energy):
                y = np.asarray(vals[nout + k], dtype=float)
                if term.kind == "store":
                    j = float(y[-1] - y[0])
                else:
                    j = float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(T)))
                terms.append(EnergyTerm(term.element, term.kind, term.label, j))
            energy = EnergyReport(_merge(terms))
        return Result(kind, T, signals, units, energy=energy, stats=stats,
                      node_domains=dict(self.circuit.node_domains))


def _source_matrix(system: System, kernels, T: np.ndarray) -> np.ndarray:
    """Source values and derivatives at every time point, shape (3*ns, len(T))."""
    from .kernels_common import encode_waveforms

    ns = len(system.sources)
    U = np.zeros((len(T), 3 * ns))
    if ns:
        wf = encode_waveforms([s.waveform for s in system.sources])
        kernels.sources_many(np.ascontiguousarray(T, dtype=float), *wf, U)
    return U.T


def _merge(terms: list[EnergyTerm]) -> list[EnergyTerm]:
    """One line per (element, kind, label)."""
    out: dict[tuple, EnergyTerm] = {}
    for t in terms:
        key = (t.element, t.kind, t.label)
        if key in out:
            out[key].joules += t.joules
        else:
            out[key] = EnergyTerm(t.element, t.kind, t.label, t.joules)
    return list(out.values())
