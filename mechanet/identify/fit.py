"""``mechanet fit``: identify free ``.param`` values of a netlist from measurement cases with
the Equilibrium Optimizer, optionally polished by bounded least squares, with identifiability
(sensitivities, standard errors, correlations) at the optimum.

The fitness is the paper's eq. (8) over all cases (``objective.combine``); the optimiser's
state is checkpointed after every iteration next to the output (``FILE.json.ckpt``), and a
rerun with the same inputs resumes there (a finished run returns at once).  The checkpoint
records a digest of everything that determines the result (:func:`inputs_record`: the netlist
text and every file it includes or reads, each case file and its data, the free parameters
and their bounds, metric, weights, fixed values, and the optimiser's settings and start
vector); a checkpoint written for other inputs is refused before any simulation, naming what
differs, unless the fit is restarted (``restart=True``, ``mechanet fit --restart``).
"""
from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .objective import Problem, case_terms, combine, set_params_in_text


@dataclass
class FitResult:
    names: list[str]
    x: list[float]
    fitness: float
    fitness_start: float
    history: list[float]
    cases: dict[str, dict[str, float]]       # case -> eq. 8 terms at the optimum
    offsets: dict[str, float]
    evaluations: int
    iterations: int
    seconds: float
    polished: bool = False
    polish_message: str = ""
    identifiability: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    settings: dict = field(default_factory=dict)
    resumed_from: int | None = None          # iterations the checkpoint held (None: fresh)

    @property
    def params(self) -> dict[str, float]:
        return dict(zip(self.names, self.x))

    def to_json(self) -> dict:
        return {"parameters": self.params, "fitness": self.fitness,
                "fitness_start": self.fitness_start, "history": self.history,
                "cases": self.cases, "offsets_s": self.offsets,
                "evaluations": self.evaluations, "iterations": self.iterations,
                "seconds": self.seconds, "polished": self.polished,
                "polish_message": self.polish_message,
                "identifiability": self.identifiability, "warnings": self.warnings,
                "settings": self.settings, "resumed_from": self.resumed_from}

    def summary(self) -> str:
        lines = [f"fitness (eq. 8) {self.fitness:.5g}  (start {self.fitness_start:.5g}, "
                 f"{self.evaluations} evaluations, {self.iterations} iterations, "
                 f"{self.seconds:.1f} s)"]
        if self.resumed_from is not None:
            lines.append(f"  resumed from the checkpoint after {self.resumed_from} of "
                         f"{self.iterations} iterations (same inputs, same result as an "
                         f"uninterrupted run)")
        ident = self.identifiability
        se = dict(zip(ident.get("names", []), ident.get("rel_stderr", [])))
        for n, v in self.params.items():
            rel = se.get(n)
            extra = f"   +/- {100 * rel:.3g} %" if rel is not None and math.isfinite(rel) else ""
            lines.append(f"  {n:<12} = {v:.6g}{extra}")
        for c, t in self.cases.items():
            lines.append(f"  case {c}: force term {100 * t['force']:.3g} %, voltage term "
                         f"{100 * t['voltage']:.3g} %")
        for name, off in self.offsets.items():
            if off:
                lines.append(f"  case {name}: time offset {1e3 * off:.3g} ms (estimated)")
        if not self.identifiability.get("table"):      # the table lists them otherwise
            lines += [f"warning: {w}" for w in self.warnings]
        return "\n".join(lines)


RESUME_HINT = "pass restart=True to start fresh, or use another checkpoint file"


def _sha(data: bytes) -> str:
    return "sha256:" + hashlib.sha256(data).hexdigest()


def _file_sha(path: str | Path) -> str:
    try:
        return _sha(Path(path).read_bytes())
    except OSError as e:
        return f"unreadable ({e.strerror or e})"


def inputs_record(problem: Problem) -> dict[str, str]:
    """What determines the fitness of ``problem`` beyond the optimiser's settings, as label ->
    value (``sha256:`` digests of file contents, the rest as text): the mechanet version; the
    netlist text, every file it includes (``.include``/``.lib``, resolved as the parser
    resolves them) and the data of every table a ``CSV(file=...)`` source reads; each case
    file (TOML) and its data file (CSV) by content, and their order; the free parameters with
    their bounds; the metric; the weights; the fixed (``--set``) values.  Written into the fit
    checkpoint and compared when it is resumed."""
    from .. import __version__, api
    from ..netlist.parser import parse_text

    rec: dict[str, str] = {"mechanet version": __version__,
                           f"netlist {problem.path}": _sha(problem.text.encode("utf-8"))}
    deck = parse_text(problem.text, problem.path)
    for f in deck.files[1:]:
        rec[f"netlist include {f}"] = _file_sha(f)
    circuit = api.parses(problem.text, name=problem.path)
    for el in circuit.elements.values():
        wf = el.waveform
        if wf is not None and wf.t is not None and str(wf.origin or "").startswith("file="):
            h = hashlib.sha256(np.ascontiguousarray(wf.t, dtype=float).tobytes())
            h.update(np.ascontiguousarray(wf.y, dtype=float).tobytes())
            rec[f"netlist data of {el.name} ({wf.origin})"] = "sha256:" + h.hexdigest()
    for case in problem.cases:
        rec[f"case file {case.path}"] = _file_sha(case.path)
        rec[f"case data {case.meas.path}"] = _file_sha(case.meas.path)
    rec["case order"] = ", ".join(str(c.path) for c in problem.cases)
    rec["free parameters"] = ", ".join(f"{f.name}={f.lo!r}:{f.hi!r}" for f in problem.free)
    rec["metric"] = problem.metric
    rec["weights"] = ", ".join(f"{k}={v!r}" for k, v in sorted(problem.weights.items()))
    rec["--set"] = ", ".join(f"{k}={v!r}" for k, v in sorted(problem.fixed.items())) or "none"
    return rec


def fit(problem: Problem, pop: int = 30, iters: int = 200, seed: int = 0, jobs: int = 1,
        scheduler: str | None = None, checkpoint: str | Path | None = None,
        polish: bool = False, identifiability: bool = True,
        progress: Callable[[int, int, float], None] | None = None,
        x0: list[float] | None = None, polish_nfev: int = 60, restart: bool = False,
        resume_hint: str = RESUME_HINT) -> FitResult:
    """Run the identification; see the module docstring.  ``polish_nfev``: the least-squares
    polish's budget of residual evaluations (finite-difference Jacobians not counted).
    ``checkpoint``: the EO state file; one written for other inputs is refused (InputError
    with ``resume_hint``) before anything is simulated, unless ``restart``, which discards it
    and starts afresh."""
    from .eo import check_checkpoint, minimize_eo
    from .parallel import Evaluator

    t0 = time.perf_counter()
    lo = np.array([f.lo for f in problem.free])
    hi = np.array([f.hi for f in problem.free])
    start = x0 if x0 is not None else _netlist_values(problem)
    x_start = np.clip(np.asarray(start, dtype=float), lo, hi)
    inputs = inputs_record(problem)
    eo_args = dict(pop=pop, iters=iters, seed=seed, x0=x_start, inputs=inputs,
                   resume_hint=resume_hint)
    if checkpoint is not None:
        if restart:
            Path(checkpoint).unlink(missing_ok=True)
        else:       # refuse another fit's checkpoint before the first simulation
            check_checkpoint(checkpoint, lo, hi, **eo_args)
    if any(o for o in [c.offset_estimate for c in problem.cases]):
        problem.estimate_offsets(start)
    else:
        problem.estimate_offsets(None)
    f_start = problem.fitness(start)
    with Evaluator(problem, jobs, scheduler) as ev:
        res = minimize_eo(ev, lo, hi, checkpoint=checkpoint, progress=progress, **eo_args)
    x = np.asarray(res.x, dtype=float)
    f = float(res.f)
    polished, msg = False, ""
    ident: dict = {}
    warns: list[str] = []
    if polish or identifiability:
        from .identifiability import analyse, polish as ls_polish

        if polish:
            # finite-difference steps of 1e-3 of each range: the residuals of an adaptive
            # solver are not smooth below its tolerance, so a sqrt(eps) step sees noise
            xp, _, msg = ls_polish(problem.residuals, x, lo, hi, x_scale=(hi - lo) / 10,
                                   diff_step=1e-3, max_nfev=polish_nfev)
            fp = problem.fitness(xp)
            if fp < f:
                x, f, polished = np.asarray(xp, dtype=float), fp, True
        if identifiability and len(problem.free):
            an = analyse(problem.residuals, x, lo, hi, [p.name for p in problem.free])
            ident = {"names": list(an.names), "stderr": _floats(an.stderr),
                     "rel_stderr": _floats(an.rel_stderr),
                     "correlation": [_floats(r) for r in np.atleast_2d(an.correlation)],
                     "table": an.table()}
            warns += list(an.warnings)
    runs = problem.runs(x)
    cases = {r.case: case_terms(r, problem.metric) for r in runs}
    f_final = combine(list(cases.values()), problem.weights)
    return FitResult([p.name for p in problem.free], [float(v) for v in x], f_final,
                     float(f_start), [float(h) for h in res.history], cases,
                     dict(problem.offsets), int(res.evaluations), int(res.iterations),
                     time.perf_counter() - t0, polished, msg, ident, warns,
                     {"pop": pop, "iters": iters, "seed": seed, "weights": problem.weights,
                      "metric": problem.metric,
                      "bounds": {p.name: [p.lo, p.hi] for p in problem.free},
                      "netlist": problem.path, "cases": problem.case_paths,
                      "inputs": inputs}, res.resumed_from)


def _floats(a) -> list[float]:
    return [float(v) for v in np.ravel(a)]


def _netlist_values(problem: Problem) -> list[float]:
    """The free parameters' values as the netlist sets them (the optimiser's particle 0)."""
    from .. import api

    c = api.parses(problem.text, name=problem.path)
    return [float(c.params[p.name]) if p.name in c.params else 0.5 * (p.lo + p.hi)
            for p in problem.free]


def write_outputs(problem: Problem, result: FitResult, out: Path,
                  plots: bool = True) -> list[Path]:
    """``out`` (JSON), the fitted netlist beside it (``<stem>.cir``) and the fitness history
    plot (``<stem>.history.png``), each written atomically (temporary name, then rename)."""
    from ..outputs import atomic_text

    out = Path(out)
    written = [out]
    atomic_text(out, json.dumps(result.to_json(), indent=1))
    net = out.with_suffix(".cir")
    text = set_params_in_text(problem.text, result.params)
    note = (f"* fitted by mechanet fit: fitness {result.fitness:.5g} over "
            f"{len(result.cases)} case(s); " + ", ".join(f"{k}={v:.6g}"
                                                         for k, v in result.params.items()))
    lines = text.splitlines()
    atomic_text(net, "\n".join(lines[:1] + [note] + lines[1:]) + "\n")
    written.append(net)
    if plots and result.history:
        from ..reports.compare_plots import fitness_history

        png = out.with_suffix(".history.png")
        fitness_history(png, result.history)
        written.append(png)
    return written
