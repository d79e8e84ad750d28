"""A netlist against measurement cases: simulate each case as the bench ran it and score the
result (the paper's eq. 8 fitness, and residual vectors for least squares and
identifiability).

Per case the netlist is elaborated with the case's ``[params]`` and the parameter values being
tried (top-level ``.param`` names), every ``[drive.X]`` source is replaced by a table of the
measured column (a displacement column driving a velocity or position source is differentiated
first, by the case's stated method), the transient runs from the first sample (t = 0 in the
model, the sample times shifted accordingly) from rest, and every compared probe is evaluated at
the measured sample times inside the case's window (``Model.tran(times=...)``).

Compiled models are cached per process and per circuit structure, so a fitness evaluation
re-elaborates the netlist (milliseconds) and never recompiles or touches sympy; a parameter
value that would make an element structural (exactly 0) is kept a hair inside its bound.

Everything that can be checked without simulating is checked when a :class:`Problem` is made
(:meth:`Problem.validate`), so a mistake is reported before the first simulation, at the case
file's line: ``--free``/``--set``/``[params]`` names against the netlist's ``.param`` names,
bounds, drive elements, probe names and units, and that every compared column carries a signal
(``measure.case.check_channels``).  Every fitness term is finite or the candidate scores +inf:
a term is never dropped because it is not finite.
"""
from __future__ import annotations

import math
import re
import threading
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from ..errors import InputError, SimulationError, StructuralError
from ..measure.metrics import rms as _rms, scaled_norm

if TYPE_CHECKING:
    from ..solvers import Model, Result

# A drive table is decimated to at most this many samples per second after filtering: the
# filtered velocity is smooth (cut-off tens of Hz), and every table sample is a solver breakpoint.
DRIVE_RATE_MAX = 2000.0
MODELS_PER_PROCESS = 16
DERIVATIVE_KINDS = {"position": "velocity", "angle": "speed"}   # source of x -> source of dx/dt
# unit of a drive column by (source kind, column is a displacement/angle)
DRIVE_UNITS = {("position", True): "m", ("velocity", True): "m", ("velocity", False): "m/s",
               ("angle", True): "rad", ("speed", True): "rad", ("speed", False): "rad/s",
               ("vsource", False): "V", ("isource", False): "A", ("force", False): "N",
               ("torque", False): "N*m"}


@dataclass(frozen=True)
class FreeParam:
    """A parameter to identify: a top-level ``.param`` name with closed bounds [lo, hi]."""

    name: str
    lo: float
    hi: float

    @staticmethod
    def parse(text: str) -> "FreeParam":
        """``NAME=lo:hi`` (engineering suffixes allowed: ``fs=0:5``, ``delta=0:1m``)."""
        from ..sweeps.grid import read_number

        m = re.fullmatch(r"\s*([A-Za-z_][\w.]*)\s*=\s*([^:]+):([^:]+)\s*", text)
        if not m:
            raise InputError(f"--free '{text}': expected NAME=lo:hi", hint="e.g. --free iac=0:20")
        lo = read_number(m.group(2), text, "--free")
        hi = read_number(m.group(3), text, "--free")
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            raise InputError(f"--free '{text}': the bounds must be finite with lo < hi")
        return FreeParam(m.group(1).lower(), float(lo), float(hi))


@dataclass
class CaseRun:
    """One case simulated: measured and simulated compared signals on the window's samples."""

    case: str
    t: np.ndarray                       # measurement time [s] of the compared samples
    measured: dict[str, np.ndarray]     # column -> samples
    simulated: dict[str, np.ndarray]    # column -> model at the same times
    roles: dict[str, str]               # column -> force | voltage | other
    probes: dict[str, str]              # column -> probe
    units: dict[str, str]
    extra: dict[str, np.ndarray] = field(default_factory=dict)   # drive velocity etc.
    offset: float = 0.0
    drive_info: dict = field(default_factory=dict)   # source -> differentiation method etc.


# How each role is scored: "wave" = the waveform residual (NRMSE), "rms" = the difference of
# RMS values.  eq8 is the paper's (waveform force, RMS voltage).
METRICS = {"eq8": {"force": "wave", "voltage": "rms"},
           "nrmse": {"force": "wave", "voltage": "wave"},
           "rms": {"force": "rms", "voltage": "rms"}}


def column_residual(measured: np.ndarray, simulated: np.ndarray, kind: str,
                    column: str = "measured column") -> np.ndarray:
    """A compared column's residual vector [1], scaled so that its norm is the column's term:
    "wave": (s - m)/(rms(m)*sqrt(n)) (norm = NRMSE); "rms": [(rms(s) - rms(m))/rms(m)].

    RMS values are computed scaled (``measure.metrics.rms``), so large samples do not
    overflow.  A measured column whose RMS is not a positive finite number has no term (the
    cases are checked for that when loaded): InputError naming ``column``.  A simulated signal
    that is not finite gives non-finite entries, which the callers score as +inf."""
    measured = np.asarray(measured, dtype=float)
    simulated = np.asarray(simulated, dtype=float)
    rm = _rms(measured)
    if not (math.isfinite(rm) and rm > 0):
        raise InputError(f"{column}: RMS of the measured samples is {rm:g}: the fitness term "
                         "divides by it", hint="a dead or broken channel; see "
                                               "measure.case.check_channels")
    with np.errstate(over="ignore", invalid="ignore"):
        if kind == "wave":
            # divided by rm first: the residual of a finite candidate stays finite
            return (simulated / rm - measured / rm) / math.sqrt(len(measured))
        return np.array([(_rms(simulated) - rm) / rm])


def case_terms(run: CaseRun, metric: str = "eq8") -> dict[str, float]:
    """The fitness terms [1] of one case per role, averaged over the role's columns (nan when
    the case has no column of that role; +inf when a term is not finite, e.g. a simulated
    signal with NaN in it: never nan, so that :func:`combine` cannot mistake it for an
    absent role).  ``eq8`` (the paper's eq. 8): ``force`` = |rms(F_sim - F_exp)/rms(F_exp)|,
    ``voltage`` = |(rms(V_sim) - rms(V_exp))/rms(V_exp)|; ``nrmse``: both waveform NRMSE;
    ``rms``: both RMS differences."""
    out = {}
    for role, kind in METRICS[metric].items():
        vals = []
        for c, r in run.roles.items():
            if r != role:
                continue
            v = scaled_norm(column_residual(run.measured[c], run.simulated[c], kind,
                                            f"case {run.case}: column '{c}'"))
            vals.append(v if math.isfinite(v) else math.inf)
        out[role] = float(np.mean(vals)) if vals else float("nan")
    return out


def case_residual(run: CaseRun, weights: dict[str, float], metric: str = "eq8",
                  n_cases: int = 1) -> np.ndarray:
    """Least-squares form of a case's fitness: the column residuals weighted so that the sum
    of squares is sum over roles of b_role/N * (mean-square of the role's column terms)."""
    parts = []
    for role, kind in METRICS[metric].items():
        cols = [c for c, r in run.roles.items() if r == role]
        for c in cols:
            w = math.sqrt(weights.get(role, 0.0) / (n_cases * len(cols)))
            parts.append(w * column_residual(run.measured[c], run.simulated[c], kind))
    return np.concatenate(parts) if parts else np.zeros(0)


def combine(terms: Sequence[dict[str, float]], weights: dict[str, float]) -> float:
    """Eq. (8): the mean over cases of b1*force term + b2*voltage term.  A case without a
    column of a role (its term nan) contributes its other term only, and a role of weight 0
    nothing; a weighted term that is +inf (or any other non-nan, non-finite value) makes the
    fitness +inf: the candidate failed, its term is not dropped."""
    tot = []
    for t in terms:
        e = 0.0
        for k, v in t.items():
            w = weights.get(k, 0.0)
            if w == 0 or math.isnan(v):
                continue
            if not math.isfinite(v):
                return math.inf
            e += w * v
        tot.append(e)
    return float(np.mean(tot)) if tot else float("nan")


def set_params_in_text(text: str, values: dict[str, float]) -> str:
    """The netlist text with the given top-level ``.param`` values written in place (the line
    that defines each name keeps its place and comments); a name not defined at top level gets
    a ``.param`` line before ``.end``."""
    lines = text.splitlines()
    done: set[str] = set()
    in_param = False
    depth = 0
    for k, line in enumerate(lines):
        low = line.strip().lower()
        if low.startswith(".subckt"):
            depth += 1
        elif low.startswith(".ends"):
            depth -= 1
        if depth == 0 and (low.startswith(".param") or (in_param and low.startswith("+"))):
            in_param = True
            for name, v in values.items():
                pat = re.compile(rf"(?i)(?<![\w.])({re.escape(name)}\s*=\s*)(\{{[^}}]*\}}|'[^']*'|\S+)")
                if pat.search(line):
                    line = pat.sub(lambda m: m.group(1) + f"{v:.10g}", line, count=1)
                    done.add(name)
            lines[k] = line
        elif not low.startswith("+"):
            in_param = False
    missing = [n for n in values if n not in done]
    if missing:
        add = ".param " + " ".join(f"{n}={values[n]:.10g}" for n in missing)
        end = next((k for k in range(len(lines) - 1, -1, -1)
                    if lines[k].strip().lower() == ".end"), len(lines))
        lines.insert(end, add)
    return "\n".join(lines) + "\n"


def _drive_kind(case, drive, kind: str) -> str:
    """The kind of source a drive table becomes: a position/angle source driven by a
    differentiated (or velocity) column becomes a velocity/speed source."""
    unit = (case.meas.units.get(drive.column) or "").replace(" ", "")
    if kind in DERIVATIVE_KINDS and (drive.derivative != "none" or unit in ("m/s", "rad/s")):
        return DERIVATIVE_KINDS[kind]
    return kind


def signal_names(model: "Model") -> "Result":
    """The signals a transient of ``model`` returns, as a Result without samples (names and
    units; ``probe in result`` and ``result.unit(probe)`` work as on a simulated one), so that
    probes are checked before anything is simulated.  Mirrors ``Model._result``: the outputs,
    plus the integrated position/angle of every mechanical node."""
    from ..analogies import DOMAINS
    from ..solvers import Result

    signals, units = {}, {}
    for name, (_, unit) in model.system.outputs.items():
        signals[name], units[name] = np.zeros(0), unit
    for node in model.system.node_index:
        dom = DOMAINS[model.circuit.node_domains.get(node, "electrical")]
        if dom.integral and "#" not in node:
            signals[f"{dom.integral}({node})"] = np.zeros(0)
            units[f"{dom.integral}({node})"] = dom.integral_unit
    return Result("tran", np.zeros(0), signals, units)


def _drive_table(case, drive, kind: str, smooth_passes: int = 0
                 ) -> tuple[np.ndarray, np.ndarray, str, dict]:
    """(times from 0, values, element kind, info) of the table that drives a source: the
    case's drive values (``Case.drive_values``: differentiated by the stated method when the
    column is a displacement, or as they are), decimated to at most ``DRIVE_RATE_MAX``; a
    position/angle source driven by a differentiated column becomes a velocity/speed source."""
    t = case.meas.t - case.meas.t[0]
    if smooth_passes and drive.derivative != "none":
        # the column smoothed by the drive's own filter first: what one more pass of the
        # filter does to the drive (compare's estimate of the error the filtering explains)
        from ..measure.derivative import differentiate, smooth

        col = case.meas.columns[drive.column]
        for _ in range(smooth_passes):
            col = smooth(case.meas.t, col, drive.derivative, drive.window, drive.order)[0]
        y, finfo = differentiate(case.meas.t, col, drive.derivative, drive.window, drive.order)
    else:
        y, finfo = case.drive_values(drive)
    info = dict(finfo) if finfo is not None else {"method": "none"}
    kind = _drive_kind(case, drive, kind)     # the table holds the velocity itself
    dt = float(np.median(np.diff(t)))
    step = max(1, int(round((1.0 / DRIVE_RATE_MAX) / dt)))
    if step > 1:
        idx = np.arange(0, len(t), step)
        if idx[-1] != len(t) - 1:
            idx = np.append(idx, len(t) - 1)
        t, y = t[idx], np.asarray(y)[idx]
    info["drive_rate_hz"] = 1.0 / (dt * step)
    return t, np.asarray(y, dtype=float), kind, info


_local = threading.local()


class Problem:
    """A netlist and its measurement cases; picklable (netlist text and case paths only), so it
    can be shipped to worker processes or a Dask cluster, where models are compiled once per
    process and reused."""

    def __init__(self, netlist: str | Path, cases: Sequence, free: Sequence[FreeParam] = (),
                 weights: dict[str, float] | None = None, fixed: dict[str, float] | None = None,
                 jit: bool | None = True, netlist_text: str | None = None,
                 metric: str = "eq8"):
        if metric not in METRICS:
            raise InputError(f"unknown fitness metric '{metric}'",
                             hint="metrics: " + ", ".join(METRICS))
        self.metric = metric
        self.path = str(netlist)
        self.text = netlist_text if netlist_text is not None else Path(netlist).read_text()
        self.case_paths = [str(c.path) for c in cases]
        self._cases = list(cases)
        self.free = list(free)
        self.weights = dict(weights or {"force": 0.5, "voltage": 0.5})
        self.fixed = {k.lower(): float(v) for k, v in (fixed or {}).items()}
        self.jit = jit
        self.offsets: dict[str, float] = {}
        self.validate()

    # -- pickling: cases are reloaded from their files in a worker -----------------------------
    def __getstate__(self):
        st = dict(self.__dict__)
        st["_cases"] = None
        return st

    def __setstate__(self, st):
        self.__dict__.update(st)

    @property
    def cases(self) -> list:
        if self._cases is None:
            import warnings

            from ..errors import InputWarning
            from ..measure.case import load_case

            # reloaded in a worker: the main process has said its warnings already
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", InputWarning)
                self._cases = [load_case(p) for p in self.case_paths]
        return self._cases

    def validate(self) -> None:
        """Every check that needs no simulation, in the order a user would fix them: the
        free parameters (top-level ``.param`` names, finite bounds lo < hi, not also fixed),
        the fixed (``--set``) names, each case's ``[params]`` names, its compared columns
        (``check_channels``: a signal in the window), its drive elements (sources of the
        netlist's top level), its probes (signals of the model, which is built here, not
        run) and the units of compared and drive columns.  Errors name the case file's line."""
        from .. import api
        from ..measure.case import check_channels

        circuit = api.parses(self.text, name=self.path)
        known = {k.lower() for k in circuit.params}
        hint = ("free and fixed parameters are top-level .param names; known: "
                + ", ".join(sorted(known)[:20]))
        for fp in self.free:
            if fp.name not in known:
                raise InputError(f"--free {fp.name}: the netlist {self.path} has no top-level "
                                 f".param '{fp.name}'", hint=hint)
            if not (math.isfinite(fp.lo) and math.isfinite(fp.hi) and fp.lo < fp.hi):
                raise InputError(f"--free {fp.name}={fp.lo:g}:{fp.hi:g}: the bounds must be "
                                 "finite with lo < hi")
            if fp.name in self.fixed:
                raise InputError(f"--free {fp.name} and --set {fp.name}: a parameter is "
                                 "either identified or fixed",
                                 hint=f"drop --set {fp.name} or --free {fp.name}")
        for name in self.fixed:
            if name not in known:
                raise InputError(f"--set {name}: the netlist {self.path} has no top-level "
                                 f".param '{name}'", hint=hint)
        start = self.values_of(self.start())
        for case in self.cases:
            for name in case.params:
                if name.lower() not in known:
                    raise InputError(f"case {case.name}: [params] {name}: the netlist "
                                     f"{self.path} has no top-level .param '{name}'",
                                     case.loc("params", name), hint)
            check_channels(case)
            self._validate_case(case, start)

    def start(self) -> list[float]:
        """The free parameters' values as the netlist sets them, clipped into their bounds
        (mid-range when the netlist does not set one): the fit's particle 0."""
        from .. import api

        c = api.parses(self.text, name=self.path)
        return [min(max(float(c.params[p.name]), p.lo), p.hi) if p.name in c.params
                else 0.5 * (p.lo + p.hi) for p in self.free]

    def _drive_element(self, case, circuit, drive):
        """The top-level source a ``[drive.X]`` names; InputError at the case file's line."""
        el = circuit.elements.get(drive.source) or next(
            (e for n, e in circuit.elements.items() if n.lower() == drive.source.lower()), None)
        sources = sorted(e.name for e in circuit.elements.values()
                         if e.waveform is not None and "." not in e.name)
        hint = ("sources at the netlist's top level: " + ", ".join(sources)) if sources else \
            "the netlist has no source at its top level"
        if el is None:
            raise InputError(f"case {case.name}: [drive.{drive.source}]: '{drive.source}' is "
                             f"not an element of {self.path}",
                             case.loc("drive", drive.source), hint)
        if el.waveform is None:
            raise InputError(f"case {case.name}: [drive.{drive.source}]: '{el.name}' is not a "
                             f"source (a {el.kind})", case.loc("drive", drive.source), hint)
        return el

    def _validate_case(self, case, params: dict[str, float]) -> None:
        from .. import api
        from ..measure.data import check_unit
        from ..netlist.circuit import Waveform

        overrides = {**{n.lower(): v for n, v in case.params.items()}, **params}
        try:
            circuit = api.parses(self.text, name=self.path, params=overrides)
        except InputError as e:
            raise InputError(f"case {case.name}: {e.message}", e.loc, e.hint) from None
        tstop = float(case.meas.t[-1] - case.meas.t[0])
        drive_units = []
        for d in case.drives:
            el = self._drive_element(case, circuit, d)
            kind = _drive_kind(case, d, el.kind)
            disp = d.derivative != "none" or el.kind in DERIVATIVE_KINDS
            drive_units.append((d.column, DRIVE_UNITS.get((el.kind, disp)), el.name))
            # a zero drive table of the same kind: building the model needs the structure, not
            # the measured values (probes and units are checked without simulating)
            circuit.elements[el.name] = replace(
                el, kind=kind, waveform=Waveform("table", (0.0,), t=np.array([0.0, tstop]),
                                                 y=np.zeros(2), origin=f"{case.path}",
                                                 smooth=d.derivative != "none"))
        try:
            model = self._model(circuit)
        except (SimulationError, StructuralError):
            return   # not solvable at the start values: a candidate's problem, found when run
        names = signal_names(model)
        for s in case.signals:
            probe = self._probe(case, s, names)
            check_unit(case.meas, s.column, names.unit(probe), f"probe {probe}")
        for column, unit, source in drive_units:
            if unit:
                check_unit(case.meas, column, unit, f"source {source}")

    # -- one simulation ------------------------------------------------------------------------
    def values_of(self, x: Sequence[float] | None) -> dict[str, float]:
        """Free parameter vector -> .param overrides, kept a hair inside closed bounds so that
        a value on a bound of 0 does not turn an element parameter structural."""
        out = dict(self.fixed)
        if x is not None:
            for fp, v in zip(self.free, x):
                v = float(min(max(v, fp.lo), fp.hi))
                if v == 0.0:
                    pad = 1e-9 * (fp.hi - fp.lo)
                    v = pad if fp.hi > 0 else -pad
                out[fp.name] = v
        return out

    def _probe(self, case, s, signals) -> str:
        """The probe of compared signal ``s`` that ``signals`` (a Result or the names a model
        will return) has: ``a|b`` lists alternatives, the first one present is used (one case
        file serves the three-phase netlist, v(a), and the rotor-frame one, va(Xh.Xgen))."""
        probe = next((p.strip() for p in s.probe.split("|") if p.strip() in signals), None)
        if probe is None:
            raise InputError(f"case {case.name}: probe '{s.probe}' (compared with column "
                             f"'{s.column}') is not a signal of {self.path}",
                             case.loc("compare", s.column, "probe"),
                             hint="known signals: " + ", ".join(signals.names[:15]) + " ...")
        return probe

    def _model(self, circuit):
        from ..solvers import Model
        from ..sweeps.runner import rebind, structure_signature

        # per process (thread), keyed by structure only: the baseline and every candidate of
        # a diagnosis share the cache, whichever Problem asks (rebind sets all values)
        st = getattr(_local, "models", None)
        if st is None:
            st = _local.models = {}
        sig = (structure_signature(circuit), self.jit)
        model = st.pop(sig, None)
        if model is None:
            model = Model(circuit, jit=self.jit)
            while len(st) >= MODELS_PER_PROCESS:
                st.pop(next(iter(st)))
        st[sig] = model            # most recently used last
        rebind(model, circuit)
        return model

    def simulate(self, k: int, params: dict[str, float], extra_probes: Sequence[str] = (),
                 offset: float | None = None, smooth_passes: int = 0) -> CaseRun:
        """Case ``k`` with ``params`` (.param overrides on top of the case's): the compared
        signals on the window's samples, plus ``extra_probes`` when the model has them."""
        from .. import api
        from ..netlist.circuit import Waveform

        case = self.cases[k]
        overrides = {**{n.lower(): v for n, v in case.params.items()}, **params}
        try:
            circuit = api.parses(self.text, name=self.path, params=overrides)
        except InputError as e:
            raise InputError(f"case {case.name}: {e.message}", e.loc, e.hint) from None
        info = {}
        for d in case.drives:
            el = self._drive_element(case, circuit, d)
            tt, yy, kind, info[d.source] = _drive_table(case, d, el.kind, smooth_passes)
            circuit.elements[el.name] = replace(
                el, kind=kind, waveform=Waveform("table", (0.0,), t=tt, y=yy,
                                                 origin=f"{case.path}:{d.column}",
                                                 smooth=info[d.source]["method"] != "none"))
        model = self._model(circuit)
        t_meas = case.meas.t
        lo, hi = case.window if case.window is not None else (t_meas[0], t_meas[-1])
        keep = (t_meas >= lo) & (t_meas <= hi)
        off = self.offsets.get(case.name, 0.0) if offset is None else offset
        ts = t_meas[keep] - t_meas[0] - off
        ts = np.clip(ts, 0.0, t_meas[-1] - t_meas[0])
        if np.any(np.diff(ts) <= 0):
            keep_u = np.concatenate([[True], np.diff(ts) > 0])
            ts = ts[keep_u]
            keep[np.flatnonzero(keep)[~keep_u]] = False
        if ts.size < 3:
            raise InputError(f"case {case.name}: the time offset {off:g} s leaves {ts.size} "
                             "compared sample(s) inside the record",
                             case.loc("offset"), "the offset is a small delay, typically ms")
        tstop = float(t_meas[-1] - t_meas[0])
        res = model.tran(tstop, uic=True, times=ts)
        measured, simulated, roles, probes, units = {}, {}, {}, {}, {}
        for s in case.signals:
            probe = self._probe(case, s, res)
            measured[s.column] = case.meas.columns[s.column][keep]
            simulated[s.column] = np.asarray(res[probe], dtype=float)
            roles[s.column], probes[s.column] = s.role, probe
            units[s.column] = res.unit(probe)
        extra = {}
        for p in extra_probes:
            if p in res:
                extra[p] = np.asarray(res[p], dtype=float)
        for d in case.drives:
            el = circuit.elements[next(n for n in circuit.elements
                                       if n.lower() == d.source.lower())]
            tab = el.waveform
            extra[f"drive:{d.source}"] = np.interp(ts, tab.t, tab.y)
        return CaseRun(case.name, t_meas[keep], measured, simulated, roles, probes, units,
                       extra, off, info)

    # -- scores --------------------------------------------------------------------------------
    def runs(self, x: Sequence[float] | None) -> list[CaseRun]:
        p = self.values_of(x)
        return [self.simulate(k, p) for k in range(len(self.cases))]

    def fitness(self, x: Sequence[float] | None) -> float:
        """Eq. (8) over all cases; +inf when a simulation fails or the values make the system
        singular (R_ac -> 0 is an infinite damping against the imposed motion): a candidate
        the optimiser should leave, not an error.  Bad input in the netlist or the cases is
        still an error (``fit`` evaluates the start point first, so it shows there)."""
        try:
            return combine([case_terms(r, self.metric) for r in self.runs(x)], self.weights)
        except (SimulationError, StructuralError):
            return float("inf")

    def residuals(self, x: Sequence[float] | None) -> np.ndarray:
        """Least-squares form of the fitness (``case_residual`` of every case): for eq. (8)
        the force waveform residual scaled so that its sum of squares is b1/N * (force
        term)^2 and the RMS difference of each voltage column to b2/N * (voltage term)^2."""
        runs = self.runs(x)
        return np.concatenate([case_residual(r, self.weights, self.metric, len(runs))
                               for r in runs])

    def check(self, x: Sequence[float] | None = None,
              progress: "Callable[[], None] | None" = None) -> list[str]:
        """Checks that need a simulation, run once before a comparison: the sample rate
        against the simulated signal (units and probes are checked earlier, by
        :meth:`validate`).  ``progress()`` is called after each case's simulation.  A
        waveform-compared column
        (force, other) needs 20 samples per period of the frequency below which 99 % of the
        simulated signal's (mean-free) power lies; an RMS-compared one (voltage) only
        3 per period of its fundamental (the RMS of a sampled periodic signal is right
        without resolving its shape, unless the sampling is synchronous).  Returns notes."""
        from ..measure.data import check_rate

        notes = []
        p = self.values_of(x)
        for k, case in enumerate(self.cases):
            run = self.simulate(k, p)
            if progress is not None:
                progress()
            for col, probe in run.probes.items():
                y = run.simulated[col] - np.mean(run.simulated[col])
                if len(y) < 8 or not np.all(np.isfinite(y)) or not np.any(y):
                    continue
                spec = np.abs(np.fft.rfft(y)) ** 2
                freqs = np.fft.rfftfreq(len(y), float(np.median(np.diff(run.t))))
                if run.roles[col] == "voltage":
                    f_sig, need = float(freqs[int(np.argmax(spec))]), 3
                else:
                    cum = np.cumsum(spec) / np.sum(spec)
                    f_sig, need = float(freqs[int(np.searchsorted(cum, 0.99))]), 20
                check_rate(case.meas, col, f_sig, need)
                notes.append(f"case {case.name}: {col} needs {need} samples per period of "
                             f"{f_sig:.3g} Hz; sampled at {case.meas.rate:.4g} Hz")
        return notes

    def estimate_offsets(self, x: Sequence[float] | None = None, max_shift: float = 0.05,
                         progress: "Callable[[], None] | None" = None) -> dict:
        """Estimate, per case with ``[offset] estimate = true``, the constant time offset of the
        measured channels against the model (from the first force column, else the first
        compared one) at parameters ``x``; keep cases with a given value at that value."""
        from ..measure.metrics import estimate_offset

        p = self.values_of(x)
        for k, case in enumerate(self.cases):
            if not case.offset_estimate:
                self.offsets[case.name] = float(case.offset_value or 0.0)
                continue
            run = self.simulate(k, p, offset=0.0)
            if progress is not None:
                progress()
            col = next((c for c, r in run.roles.items() if r == "force"), next(iter(run.roles)))
            # searched within a quarter of the window at most: every lag is then judged on
            # the same three quarters of the measured samples
            dt = float(np.median(np.diff(run.t)))
            shift = min(max_shift, 0.25 * (run.t.size - 3) * dt)
            if shift < dt:
                raise InputError(f"case {case.name}: the compare window holds "
                                 f"{run.t.size} samples, too few to estimate a time offset",
                                 case.loc("offset", "estimate"),
                                 "widen the window, or give the offset: value = ... (s)")
            self.offsets[case.name] = float(estimate_offset(run.t, run.measured[col],
                                                            run.simulated[col], shift))
        return dict(self.offsets)
