"""Run a netlist over a parameter grid: local processes or a Dask cluster, results appended to a
CSV as each point finishes, restartable.

Per point the netlist's analyses run (its ``.tran``, periodic steady state included when the
netlist has ``.options periodic=...``) and the row holds

* every ``.meas`` result of the netlist, in its order (``nan`` for a failed measurement; the
  reason goes to the ``message`` column).  Harvester quantities are written as measures by the
  netlist's author, with these definitions:

  - average power delivered into a load: ``.meas tran pdc AVG {v(p)*i(RL)} FROM=.. TO=..``
    (the mean of the instantaneous power over the window, W);
  - RMS force / torque / voltage: ``.meas tran frms RMS F(Xx) FROM=.. TO=..``
    (sqrt of the mean square over the window);
  - peak speed: ``.meas tran wmax MAX w(Xh.ge)``;
  - efficiencies as ratios of earlier measures (ngspice's ``PARAM``): mechanical input power
    ``.meas tran pin AVG {F(Xx)*vel(nut)}``, then ``.meas tran eta PARAM='pdc/pin'``; or with
    the energy report, ``PARAM='energy.loss.RL/energy.supplied'`` (energy dissipated in the
    load over the energy delivered by all sources; see :mod:`mechanet.reports.measure`).

* the energy report totals of the (kept part of the) transient run, in J:
  ``energy_supplied_J`` (work of the sources), ``energy_dissipated_J`` (all losses),
  ``energy_stored_J`` (change of stored energy), ``energy_impact_J`` (switching impacts), and
  ``energy_balance_error`` = |supplied - dissipated - stored - impact| / max(|supplied|,
  dissipated + |stored|) (relative, the same number ``mechanet run`` prints in %);

* ``status`` (``ok`` or ``failed``), ``message`` (the error of a failed point; warnings and
  failed measurements of an ok one) and ``wall_s`` (seconds spent on the point in its worker,
  building a Model included).

Models are cached per worker and per circuit structure: a point whose ``.param`` values change
only runtime-settable element values, source waveforms or analysis settings re-elaborates the
netlist (milliseconds) and reuses the compiled Model (:func:`rebind`); element parameters
(``R1.r``) are set with ``Model.set``.  A point is computed by the same code whatever the
executor, so ``--jobs 1``, ``--jobs N`` and a Dask cluster give the same numbers, bit for bit.

Process faults: each local worker computes one point at a time, so the point of a worker that
dies (killed, out of memory, a crash in compiled code) is known: it is computed again in a new
worker, and after :data:`POINT_ATTEMPTS` deaths recorded ``failed`` ("worker process died
(signal 9, SIGKILL) on each of 2 attempts ...") while the other points go on; on a Dask cluster
the scheduler's own retries end in ``KilledWorker``, recorded the same way.  Workers end with
the sweep's process (:func:`mechanet.procs.die_with_parent`).  Rows are appended whole and
fsync'ed; a last line cut short by a kill is dropped (with a warning) on resume and by
:func:`load_results`.
"""
from __future__ import annotations

import csv
import hashlib
import io
import math
import os
import sys
import threading
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..errors import InputError, Loc, SimulationError, SimulationWarning
from ..outputs import atomic_text, check_output
from .grid import Grid, format_value

ENERGY_COLUMNS = ("energy_supplied_J", "energy_dissipated_J", "energy_stored_J",
                  "energy_impact_J", "energy_balance_error")
STATUS_COLUMNS = ("status", "message", "wall_s")
MODELS_PER_WORKER = 8


# ----------------------------------------------------------------------------- the job

@dataclass(frozen=True)
class SweepJob:
    """What a worker needs: the netlist text and its path (relative ``.include`` and CSV files
    are found from the path's directory, which the worker must see), the axes as (name,
    runtime) pairs, and the JIT flag.  ``token`` identifies the job in worker caches."""

    text: str
    path: str
    axes: tuple[tuple[str, bool], ...]
    jit: bool | None = None
    token: str = ""

    @classmethod
    def create(cls, path: str | Path, grid: Grid, jit: bool | None = None,
               text: str | None = None) -> "SweepJob":
        path = Path(path).resolve()
        if text is None:
            try:
                text = path.read_text(encoding="utf-8", errors="replace")
            except OSError as e:
                raise InputError(f"cannot read {path}: {e.strerror or e}") from None
        axes = tuple((a.name, a.runtime) for a in grid.axes)
        token = hashlib.sha256(repr((text, str(path), axes, jit)).encode()).hexdigest()[:16]
        return cls(text, str(path), axes, jit, token)

    def split(self, point: Sequence[float]) -> tuple[dict[str, float], dict[str, float]]:
        params, runtime = {}, {}
        for (name, rt), v in zip(self.axes, point):
            (runtime if rt else params)[name] = float(v)
        return params, runtime


# ----------------------------------------------------------------------------- model reuse

def structure_signature(circuit) -> tuple:
    """What a compiled Model depends on beyond runtime values: element names, kinds, nodes,
    the values of structural (and zero) parameters, waveform kinds, behavioural expressions,
    controlling references and node domains.  Two circuits with equal signatures can share a
    Model (runtime parameter values, waveform values, analyses, options, ``.ic`` and
    ``.meas`` may differ)."""
    from ..library import get as get_component

    els = []
    for el in circuit.elements.values():
        comp = get_component(el.kind)
        params = []
        for k, v in sorted(el.params.items()):
            spec = comp.param(k)
            runtime = (spec is not None and not spec.structural
                       and isinstance(v, (int, float)) and math.isfinite(float(v))
                       and float(v) != 0.0)
            params.append((k, "~" if runtime else repr(v)))
        wf = el.waveform.key() if el.waveform is not None else None
        els.append((el.name, el.kind, tuple(el.nodes), tuple(params), wf, tuple(el.refs),
                    el.expr, el.model))
    return tuple(els), tuple(sorted(circuit.node_domains.items()))


def rebind(model, circuit) -> None:
    """Point a compiled Model at ``circuit``, which has the same structure signature: its
    runtime parameter vector, source waveforms, analyses, options and initial conditions are
    taken from ``circuit`` (what a fresh ``Model(circuit)`` would use)."""
    from ..library import get as get_component
    from ..netlist.circuit import Waveform

    model.circuit = circuit
    model.system.circuit = circuit
    for src in model.system.sources:
        el = circuit.elements[src.element]
        src.waveform = el.waveform or Waveform("dc", (0.0,))
    for k, (ename, pname) in enumerate(model.system.param_keys):
        el = circuit.elements[ename]
        spec = get_component(el.kind).param(pname)
        model.values[k] = float(el.params.get(spec.name, spec.default))


_local = threading.local()


def _state(job: SweepJob) -> dict:
    st = getattr(_local, "state", None)
    if st is None or st["token"] != job.token:
        st = _local.state = {"token": job.token, "models": {}, "circuit": None}
    return st


def model_for(job: SweepJob, params: dict[str, float]):
    """The (cached) Model of the netlist elaborated with ``params``, rebound to them."""
    from .. import api
    from ..solvers import Model

    st = _state(job)
    okey = tuple(sorted((k.lower(), v) for k, v in params.items()))
    if st["circuit"] is None or st["circuit"][0] != okey:
        st["circuit"] = (okey, api.parses(job.text, name=job.path, params=params or None))
    circuit = st["circuit"][1]
    sig = structure_signature(circuit)
    models = st["models"]
    model = models.pop(sig, None)
    if model is None:
        model = Model(circuit, jit=job.jit)
        while len(models) >= MODELS_PER_WORKER:
            models.pop(next(iter(models)))
    rebind(model, circuit)
    models[sig] = model          # most recently used last
    return model


# ----------------------------------------------------------------------------- one point

def point_values(circuit, results) -> tuple[dict[str, float], list[str]]:
    """Measure and energy values of a point (column name without unit -> value) and the
    failed measurements' reasons."""
    from ..reports.measure import evaluate

    tran = next((r for r in results if r.analysis == "tran"), None)
    if tran is None:
        raise InputError("mechanet sweep needs a .tran analysis in the netlist")
    mv = evaluate(circuit.measures, tran, circuit.params)
    out = {name: float(v) for name, v in mv.items()}
    notes = [f"measure {k} failed: {why}" for k, why in mv.failures.items()]
    e = tran.energy
    if e is not None:
        out.update({"energy_supplied_J": float(e.supplied),
                    "energy_dissipated_J": float(e.dissipated),
                    "energy_stored_J": float(e.stored), "energy_impact_J": float(e.impact),
                    "energy_balance_error": float(e.relative_error)})
    return out, notes


def compute_point(job: SweepJob, point: Sequence[float]) -> dict:
    """Run one grid point.  Never raises: the returned dict has ``key``, ``status`` (``ok``,
    ``failed`` for a SimulationError, ``input`` for an InputError, ``error`` for anything
    else, i.e. a bug), ``message``, ``values`` and ``wall``."""
    t0 = time.perf_counter()
    params, runtime = job.split(point)
    values: dict[str, float] = {}
    notes: list[str] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            model = model_for(job, params)
            for k, v in runtime.items():
                model.set(k, v)
            results = model.run()
            values, notes = point_values(model.circuit, results)
        from ..errors import SimulationWarning
        seen = []
        for w in caught:
            if isinstance(w.message, SimulationWarning) and str(w.message) not in seen:
                seen.append(str(w.message))
        notes = [f"warning: {m}" for m in seen] + notes
        status = "ok"
    except SimulationError as e:
        status, notes = "failed", [str(e)]
    except InputError as e:
        status, notes = "input", [str(e)]
        loc = (e.loc.file, e.loc.line, e.loc.col) if e.loc else None
        error = (e.message, loc, e.hint)
    except Exception as e:  # noqa: BLE001 - reported as a bug by the caller
        status, notes = "error", [f"internal error: {type(e).__name__}: {e}"]
    row = {"key": Grid.key(point), "point": tuple(float(v) for v in point), "status": status,
           "message": " | ".join(" ".join(n.split("\n")) for n in notes), "values": values,
           "wall": time.perf_counter() - t0}
    if status == "input":
        row["error"] = error
    return row


def _worker_main(conn, job: SweepJob, parent_pid: int) -> None:
    """A sweep worker process: computes the points it receives on ``conn`` until it receives
    None or the parent goes away (it then ends too, see :mod:`mechanet.procs`)."""
    from ..procs import die_with_parent, worker_signals

    die_with_parent(parent_pid)
    worker_signals()
    while True:
        try:
            point = conn.recv()
        except (EOFError, OSError):
            return
        if point is None:
            return
        conn.send(compute_point(job, point))


def dask_task(job: SweepJob, point: Sequence[float]) -> dict:
    """The task a Dask worker runs (mechanet must be importable there)."""
    return compute_point(job, point)


# ----------------------------------------------------------------------------- columns

def _unit_lookup(model) -> Callable[[str], str | None]:
    from ..analogies import DOMAINS
    from ..solvers.result import Result

    units = {name: unit for name, (_, unit) in model.system.outputs.items()}
    for node in model.system.node_index:
        dom = DOMAINS[model.circuit.node_domains.get(node, "electrical")]
        if dom.integral and "#" not in node:
            units[f"{dom.integral}({node})"] = dom.integral_unit
    res = Result("tran", np.zeros(0), {k: np.zeros(0) for k in units}, units)

    def unit_of(name: str) -> str | None:
        try:
            return res.unit(name)
        except KeyError:
            return None
    return unit_of


def header_for(grid: Grid, model) -> tuple[list[str], list[str]]:
    """(CSV header, value column names without units)."""
    from ..reports.measure import measure_units

    circuit = model.circuit
    units = measure_units(circuit.measures, _unit_lookup(model))
    names = [m.name for m in circuit.measures]
    reserved = {n.lower(): f"--param {n}" for n in grid.names}
    reserved.update({c.lower(): "a column of the sweep" for c in ENERGY_COLUMNS + STATUS_COLUMNS})
    for m in circuit.measures:
        if m.name.lower() in reserved:
            raise InputError(f".meas {m.name}: the name is also {reserved[m.name.lower()]} "
                             "in the results file", m.loc, "rename the measurement")
    cols = [f"{n} [{units[n]}]" if units.get(n) else n for n in names]
    header = list(grid.names) + cols + list(ENERGY_COLUMNS) + list(STATUS_COLUMNS)
    return header, names + list(ENERGY_COLUMNS)


def _bare(col: str) -> tuple[str, str | None]:
    if col.endswith("]") and " [" in col:
        name, unit = col[:-1].rsplit(" [", 1)
        return name, unit
    return col, None


# ----------------------------------------------------------------------------- the CSV

def _csv_line(cells: Sequence[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cells)
    return buf.getvalue()


class ResultsFile:
    """The results CSV, appended one fsync'ed row at a time."""

    def __init__(self, path: Path, header: list[str], nparams: int):
        self.path = Path(path)
        self.header = header
        self.nparams = nparams
        self._f = None
        #: the text of a last line cut short by a kill, dropped by :meth:`open` (or None)
        self.dropped: str | None = None

    def open(self) -> dict[tuple[str, ...], list[str]]:
        """Create the file (header) or check the existing one; returns its complete rows by
        key.  A last line cut short by a kill (no newline: every row is written with its
        newline in one fsync'ed write) is removed from the file and kept in ``dropped``; its
        point is computed again."""
        done: dict[tuple[str, ...], list[str]] = {}
        p = self.path
        if p.exists() and p.stat().st_size > 0:
            raw = p.read_bytes()
            if not raw.endswith(b"\n"):
                cut = raw.rfind(b"\n") + 1
                self.dropped = raw[cut:].decode("utf-8", errors="replace")
                with open(p, "r+b") as f:
                    f.truncate(cut)
                    f.flush()
                    os.fsync(f.fileno())
                raw = raw[:cut]
            rows = list(csv.reader(io.StringIO(raw.decode("utf-8", errors="replace"))))
            if rows:
                head, want, n = rows[0], self.header, self.nparams
                tail = want[n:]
                if head[len(head) - len(tail):] == tail and len(head) >= len(tail):
                    theirs = head[:len(head) - len(tail)]
                elif head[:n] == want[:n]:
                    raise InputError(
                        f"{p}: the results file's columns differ from this netlist's "
                        f"({', '.join(head[n:])} vs {', '.join(tail)})",
                        hint="the .meas cards changed? use another -o file, or remove this one")
                else:
                    theirs = _param_cols(head, n)
                if theirs != want[:n]:
                    raise InputError(
                        f"{p}: the results file has the parameter columns "
                        f"{', '.join(theirs) or '(none)'}; this sweep's are "
                        f"{', '.join(want[:n])}",
                        hint="use another -o file, or remove this one to start over")
                for r in rows[1:]:
                    if len(r) == len(want):
                        done.setdefault(tuple(r[:self.nparams]), r)
        if not p.exists() or p.stat().st_size == 0:
            # whole header or no file: a header cut short would be taken for another sweep's
            atomic_text(p, _csv_line(self.header))
        self._f = open(p, "a", encoding="utf-8", newline="")
        return done

    def append(self, cells: Sequence[str]) -> None:
        assert self._f is not None
        self._f.write(_csv_line(cells))
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None


def _param_cols(head: list[str], n: int) -> list[str]:
    """The leading columns of an existing header that look like parameters (no unit, not a
    column of the sweep itself)."""
    out = []
    for c in head:
        if c in ENERGY_COLUMNS or c in STATUS_COLUMNS or _bare(c)[1] is not None:
            break
        out.append(c)
    return out or head[:n]


def _cells(row: dict, value_names: list[str]) -> list[str]:
    cells = list(row["key"])
    if row["status"] == "ok":
        vals = row["values"]
        cells += [repr(float(vals[n])) if n in vals else "" for n in value_names]
    else:
        cells += [""] * len(value_names)
    status = "ok" if row["status"] == "ok" else "failed"
    cells += [status, row["message"], f"{row['wall']:.4f}"]
    return cells


# ----------------------------------------------------------------------------- progress

class SweepProgress:
    """``sweep [#####.....] 12/40 points, 1 failed, ETA 0:32`` on stderr (a terminal only)."""

    def __init__(self, total: int, done: int, enabled: bool, stream=None, label: str = "sweep",
                 noun: str = "points"):
        self.label, self.noun = label, noun
        self.stream = stream or sys.stderr
        self.enabled = enabled and getattr(self.stream, "isatty", lambda: False)()
        self.total, self.start_done, self.t0 = total, done, time.monotonic()
        self.width = 0

    def update(self, done: int, failed: int | None = None, note: str | None = None) -> None:
        if not self.enabled:
            return
        frac = done / self.total if self.total else 1.0
        n = int(30 * frac)
        ran = done - self.start_done
        el = time.monotonic() - self.t0
        if ran > 0:
            eta = el / ran * (self.total - done)
            m, s = divmod(int(round(eta)), 60)
            h, m = divmod(m, 60)
            eta_s = f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"
        else:
            eta_s = "?"
        text = (f"\r{self.label} [{'#' * n}{'.' * (30 - n)}] {done}/{self.total} {self.noun}, "
                + (f"{failed} failed, " if failed is not None else "")
                + (f"{note}, " if note else "") + f"ETA {eta_s}")
        self.width = max(self.width, len(text))
        self.stream.write(text.ljust(self.width))
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.width:
            self.stream.write("\r" + " " * self.width + "\r")
            self.stream.flush()


# ----------------------------------------------------------------------------- validation

def validate(job: SweepJob, grid: Grid):
    """Check the netlist and every axis value before simulating (each ``.param`` value is
    elaborated once with the other axes at their first value; element parameters are checked
    against their bounds).  Builds the first point's Model (cached for ``--jobs 1``, and its
    kernels are then on disk for the workers) and returns it."""
    from .. import api

    base = api.parses(job.text, name=job.path)
    known = {k.lower(): k for k in base.params}
    for a in grid.axes:
        if not a.runtime and a.name.lower() not in known:
            raise InputError(
                f"--param {a.name}: the netlist has no top-level .param '{a.name}'",
                hint=(f"its .params: {', '.join(base.params)}; " if base.params else
                      "it has no .param; ") + "element parameters are written "
                      "element.param, e.g. R1.r")
    if not any(an.kind == "tran" for an in base.analyses):
        raise InputError("mechanet sweep runs the netlist's .tran analysis; it has none",
                         base.end_loc or Loc(base.source, 1, 1),
                         hint="add e.g. '.tran 1u 1m' and .meas tran cards")
    first = next(iter(grid.points()))
    params0, _ = grid.split(first)
    try:
        model = model_for(job, params0)
    except InputError as e:
        raise _at_point(e, grid, first) from None
    saved = model.values.copy()
    try:
        for a in grid.axes:
            if not a.runtime:
                continue
            for v in a.values:
                try:
                    model.set(a.name, v)
                except InputError as e:
                    e.message = f"--param {a.name}={format_value(v)}: {e.message}"
                    raise
    finally:
        model.values[:] = saved
    for k, a in enumerate(grid.axes):
        if a.runtime:
            continue
        for v in a.values[1:]:
            p = dict(params0)
            p[a.name] = v
            try:
                api.parses(job.text, name=job.path, params=p)
            except InputError as e:
                e.message = f"--param {a.name}={format_value(v)}: {e.message}"
                raise
    return model


def _at_point(e: InputError, grid: Grid, point) -> InputError:
    e.message = f"{e.message} (at the sweep point {_point_text(grid, point)})"
    return e


def _point_text(grid: Grid, point) -> str:
    return ", ".join(f"{n}={format_value(v)}" for n, v in zip(grid.names, point))


# ----------------------------------------------------------------------------- the sweep

@dataclass
class SweepSummary:
    path: Path
    total: int
    skipped: int = 0
    computed: int = 0
    failed: int = 0           # points of the grid with status failed (this run and before)
    internal_errors: int = 0  # points of this run that hit a bug
    seconds: float = 0.0
    executor: str = ""


def default_output(path: str | Path) -> Path:
    p = Path(path)
    return p.with_name(p.name + ".sweep.csv") if p.suffix == "" else \
        p.with_suffix(".sweep.csv")


def run_sweep(path: str | Path, grid: Grid | Sequence[str], output: str | Path | None = None,
              jobs: int | None = None, scheduler: str | None = None, jit: bool | None = None,
              progress: bool = True, log: Callable[[str], None] | None = None
              ) -> SweepSummary:
    """Sweep the netlist at ``path`` over ``grid`` (a Grid or ``--param`` texts), appending
    to ``output`` (default FILE.sweep.csv); points whose key is already in the file are
    skipped.  ``jobs``: local processes (None = os.cpu_count(), 1 = in this process);
    ``scheduler``: a Dask scheduler address (``tcp://host:port``) instead.  InputError for bad
    input (the netlist, the grid, a results file of another sweep)."""
    if not isinstance(grid, Grid):
        grid = Grid.parse(list(grid))
    t0 = time.perf_counter()
    # the default (beside the netlist) is checked too: its directory may be read-only
    out = check_output(Path(output) if output else default_output(path), "-o")
    if out.resolve() == Path(path).resolve():
        raise InputError(f"-o {out}: that is the netlist itself",
                         hint="the results go to a CSV file, e.g. the default "
                              f"{default_output(path)}")
    if jobs is not None and jobs < 1:
        raise InputError(f"--jobs {jobs}: must be >= 1")
    job = SweepJob.create(path, grid, jit)
    model = validate(job, grid)
    header, value_names = header_for(grid, model)
    nparams = len(grid.axes)
    rf = ResultsFile(out, header, nparams)
    done = rf.open()
    summary = SweepSummary(out, len(grid))
    bar = None

    def note(message: str) -> None:
        """Something the user must hear of even with -q (a warning, on stderr in the CLI)."""
        if bar is not None:
            bar.close()               # the next update redraws the bar below the message
        warnings.warn(message, SimulationWarning, stacklevel=3)

    if rf.dropped is not None:
        cut = rf.dropped if len(rf.dropped) <= 60 else rf.dropped[:57] + "..."
        note(f"sweep: {out}: dropped its last line, cut short by a kill while it was being "
             f"written ({cut!r}); that point is computed again")
    try:
        status_col = header.index("status")
        failed = 0
        todo = []
        for p in grid.points():
            row = done.get(Grid.key(p))
            if row is None:
                todo.append(p)
            else:
                summary.skipped += 1
                failed += row[status_col] != "ok"
        summary.failed = failed
        if jobs is None:
            jobs = os.cpu_count() or 1
        nproc = min(jobs, len(todo)) if todo else 0
        summary.executor = (f"Dask scheduler {scheduler}" if scheduler else
                            "this process" if nproc <= 1 else f"{nproc} processes")
        if log:
            msg = f"sweep: {len(grid)} points over {', '.join(grid.names)}"
            if summary.skipped:
                msg += f"; {summary.skipped} already in {out}"
            msg += f"; {len(todo)} to compute"
            if todo:
                msg += f" in {summary.executor}"
            log(msg)
        bar = SweepProgress(len(grid), summary.skipped, progress)
        bar.update(summary.skipped, summary.failed)

        def finished(row: dict) -> None:
            if row["status"] == "input":
                from ..errors import Loc

                message, loc, hint = row["error"]
                raise InputError(f"{message} (at the sweep point "
                                 f"{_point_text(grid, row['point'])})",
                                 Loc(*loc) if loc else None, hint)
            rf.append(_cells(row, value_names))
            summary.computed += 1
            if row["status"] != "ok":
                summary.failed += 1
            if row["status"] == "error":
                summary.internal_errors += 1
            bar.update(summary.skipped + summary.computed, summary.failed)

        try:
            if not todo:
                pass
            elif scheduler:
                _run_dask(job, todo, scheduler, finished)
            elif nproc <= 1:
                for p in todo:
                    finished(compute_point(job, p))
            else:
                _run_pool(job, todo, nproc, finished, note)
        finally:
            bar.close()
    finally:
        rf.close()
    summary.seconds = time.perf_counter() - t0
    return summary


#: Attempts at a point whose worker process dies (killed, out of memory, a crash in compiled
#: code) before the point is recorded as failed: one death may be a kill from outside, a
#: second one on the same point is taken as the point's doing.
POINT_ATTEMPTS = 2


@dataclass(eq=False)
class _Worker:
    proc: object
    conn: object
    point: tuple | None = None
    started: float = 0.0


def _run_pool(job: SweepJob, todo: list, nproc: int, finished: Callable[[dict], None],
              note: Callable[[str], None]) -> None:
    """Compute ``todo`` on ``nproc`` worker processes, one point at a time per worker, so that
    the point of a worker that dies is known: it is computed again in a new worker, and after
    :data:`POINT_ATTEMPTS` deaths recorded as failed; the other workers are not disturbed.
    (A ProcessPoolExecutor cannot do this: one dead worker breaks the whole pool and every
    point in it.)  ``note`` reports a worker's death."""
    import multiprocessing
    from collections import deque
    from multiprocessing.connection import wait

    from ..procs import describe_exit, stop_processes

    ctx = multiprocessing.get_context("spawn")
    queue = deque(tuple(p) for p in todo)
    deaths: dict[tuple[str, ...], list[str]] = {}
    workers: list[_Worker] = []
    names = [n for n, _ in job.axes]

    def label(point) -> str:
        return ", ".join(f"{n}={format_value(v)}" for n, v in zip(names, point))

    def give(w: _Worker) -> None:
        w.point = queue.popleft() if queue else None
        w.started = time.perf_counter()
        try:
            w.conn.send(w.point)          # None: nothing left, the worker ends
        except OSError:
            pass                          # already dead: its sentinel says so

    def start() -> None:
        here, there = ctx.Pipe()
        proc = ctx.Process(target=_worker_main, args=(there, job, os.getpid()), daemon=True,
                           name="mechanet-sweep-worker")
        proc.start()
        there.close()
        w = _Worker(proc, here)
        workers.append(w)
        give(w)

    in_a_row = [0]        # deaths with a point since the last point computed
    give_up = max(4, POINT_ATTEMPTS * nproc + 2)

    def bury(w: _Worker) -> None:
        w.proc.join(5.0)
        why = describe_exit(w.proc.exitcode)
        workers.remove(w)
        w.conn.close()
        point = w.point
        if point is not None:
            in_a_row[0] += 1
            if in_a_row[0] >= give_up:
                # every new worker dies (it cannot start here, or memory is short for this
                # many): without this, each remaining point would cost two futile starts
                raise SimulationError(
                    f"sweep: {in_a_row[0]} worker processes in a row died without computing "
                    f"a point (the last: {why}); stopping -- the points computed are in the "
                    "results file, a rerun goes on from there; try fewer --jobs (memory) or "
                    "--jobs 1 (to see the error in this process)")
            key = Grid.key(point)
            seen = deaths.setdefault(key, [])
            seen.append(why)
            if len(seen) < POINT_ATTEMPTS:
                note(f"sweep: the worker process computing {label(point)} died ({why}); "
                     "computing the point again in a new worker")
                queue.appendleft(point)
            else:
                whys = seen[0] if len(set(seen)) == 1 else ", ".join(seen)
                msg = (f"worker process died ({whys}) on each of {len(seen)} attempts at "
                       "this point; not tried again")
                if "SIGKILL" in whys:
                    msg += " (a SIGKILL nobody sent is usually the out-of-memory killer)"
                note(f"sweep: {label(point)}: {msg}")
                finished({"key": key, "point": tuple(float(v) for v in point),
                          "status": "failed", "message": msg, "values": {},
                          "wall": time.perf_counter() - w.started})
        if queue and len(workers) < nproc:
            start()

    try:
        for _ in range(min(nproc, len(queue))):
            start()
        while workers:
            watched = [w.conn for w in workers] + [w.proc.sentinel for w in workers]
            ready = set(wait(watched))
            for w in list(workers):
                if w.conn not in ready and w.proc.sentinel not in ready:
                    continue
                # a result sent just before the worker ended is still in the pipe: read it
                # first; a pipe closed without one is a death
                if w.conn.poll():
                    try:
                        row = w.conn.recv()
                    except (EOFError, OSError):
                        bury(w)
                        continue
                    seen = deaths.get(tuple(row["key"]))
                    if seen:
                        row["message"] = " | ".join(
                            m for m in (f"note: the worker process of an earlier attempt "
                                        f"died ({', '.join(seen)}); computed again",
                                        row["message"]) if m)
                    in_a_row[0] = 0
                    finished(row)
                    give(w)
                else:
                    bury(w)
    finally:
        # normally every worker has ended; after an input error, Ctrl-C or SIGTERM the
        # points still running are not waited for (their rows would be thrown away)
        stop_processes([w.proc for w in workers])
        for w in workers:
            w.conn.close()


def _run_dask(job: SweepJob, todo: list, address: str, finished: Callable[[dict], None]
              ) -> None:
    try:
        import distributed
    except ImportError:
        raise InputError("--scheduler needs dask.distributed, which is not installed",
                         hint="pip install 'mechanet[dask]' (or 'dask[distributed]')") from None
    try:
        client = distributed.Client(address, timeout="20s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as e:
        raise InputError(f"--scheduler {address}: cannot connect to the Dask scheduler: {e}",
                         hint="start one with 'dask scheduler' and 'dask worker ADDRESS'") \
            from None
    futs = []
    try:
        shared = client.scatter(job, broadcast=True, hash=False)
        # task keys name the point: the same point of the same job is the same result
        futs = [client.submit(dask_task, shared, p, pure=False, key="mechanet-sweep-"
                              f"{job.token}-{_digest(Grid.key(p))}") for p in todo]
        point_of = {f.key: p for f, p in zip(futs, todo)}
        killed = getattr(distributed, "KilledWorker", None)
        with client.as_current():
            for fut in distributed.as_completed(futs):
                try:
                    row = fut.result()
                except Exception as e:  # noqa: BLE001 - the cluster could not run the task
                    if killed is not None and isinstance(e, killed):
                        # the scheduler retried the task on other workers (its
                        # allowed-failures setting) and every one died: the point's failure,
                        # the other points go on
                        point = point_of[fut.key]
                        finished({"key": Grid.key(point),
                                  "point": tuple(float(v) for v in point), "status": "failed",
                                  "message": f"Dask worker process died while computing this "
                                             f"point, on every attempt the scheduler allowed "
                                             f"({type(e).__name__}); not tried again",
                                  "values": {}, "wall": math.nan})
                        continue
                    raise InputError(
                        f"--scheduler {address}: a worker could not run a point: "
                        f"{type(e).__name__}: {e}",
                        hint="the workers need mechanet installed and the netlist's "
                             "directory (includes, CSV data) at the same path") from None
                finished(row)
    finally:
        for f in futs:
            f.cancel()
        client.close()


def _digest(key: Sequence[str]) -> str:
    return hashlib.sha256(",".join(key).encode()).hexdigest()[:16]


# ----------------------------------------------------------------------------- loading

class SweepTable(dict):
    """``{column: numpy array}`` of a results CSV in grid order, column names without units
    (``vend``, ``energy_supplied_J``, ``status``); ``units`` maps names to their unit (None
    when the header gave none); ``params`` lists the parameter columns."""

    units: dict[str, str | None]
    params: list[str]


def load_results(path: str | Path, grid: Grid | Sequence[str]) -> SweepTable:
    """Read a sweep's results CSV as numpy arrays sorted by grid order.

    ``grid``: the Grid, the ``--param`` texts (``["rval=1k:3k:1k"]``), or only the parameter
    names (``["rval"]``).  With a grid, rows of points not on it are left out and the order is
    the grid's; with names, every row is kept, sorted by the parameter values (first name
    slowest), which is the grid order when every range ascends.  Numeric columns are float
    arrays (an empty cell, as in a failed point, is nan); ``status`` and ``message`` are
    string arrays."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise InputError(f"cannot read {p}: {e.strerror or e}") from None
    if text and not text.endswith("\n"):
        # a row is written with its newline in one go: a last line without one was cut short
        # by a kill (or is still being written), and a cut number would read as a number
        cut = text.rfind("\n") + 1
        if cut:
            warnings.warn(f"{p}: its last line is cut short (a sweep killed while writing it, "
                          "or still running) and is left out; rerun the sweep to compute that "
                          "point", SimulationWarning, stacklevel=2)
            text = text[:cut]
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise InputError(f"{p} is empty")
    head = rows[0]
    g = None
    if isinstance(grid, Grid):
        g = grid
    elif grid and all("=" in s for s in grid):
        g = Grid.parse(list(grid))
    names = g.names if g is not None else list(grid)
    n = len(names)
    if head[:n] != names:
        raise InputError(f"{p}: the parameter columns are {', '.join(head[:n])}, not "
                         f"{', '.join(names)}")
    body = [r for r in rows[1:] if len(r) == len(head)]
    seen: dict[tuple[str, ...], list[str]] = {}
    for r in body:
        seen.setdefault(tuple(r[:n]), r)
    if g is not None:
        order = sorted(((g.index(k), r) for k, r in seen.items() if g.index(k) is not None),
                       key=lambda x: x[0])
        body = [r for _, r in order]
    else:
        body = sorted(seen.values(), key=lambda r: tuple(float(c) for c in r[:n]))
    table = SweepTable()
    table.units, table.params = {}, list(names)
    for j, col in enumerate(head):
        name, unit = _bare(col)
        cells = [r[j] for r in body]
        if name in ("status", "message"):
            table[name] = np.array(cells, dtype=str)
        else:
            table[name] = np.array([float(c) if c != "" else math.nan for c in cells])
        table.units[name] = unit
    return table
