"""``mechanet compare``: a netlist against measurement cases, as numbers, words and plots.

Per case and compared signal: the eq. (8) term of its role, NRMSE (RMS residual / RMS
measured), RMS ratio (simulated / measured), peak error (max |residual| / max |measured|);
the case's eq. (8) fitness and the mean over cases; the estimated time offset (when the case
asks for it); the error broken down by regime of the input motion (``measure.regimes``); and
how much of the error the drive's filtering could explain: the same model driven with one more
pass of the drive's own filter (so the drive is distorted once more by what the filter does),
whose change of the compared signal, relative to its RMS, is the share of the error the
filtering alone could account for.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..measure.metrics import nrmse, peak_error, rms, rms_ratio
from .objective import CaseRun, Problem, case_terms, combine


@dataclass
class SignalReport:
    column: str
    probe: str
    role: str
    unit: str
    term: float | None
    nrmse: float
    rms_ratio: float
    peak_error: float
    filter_share: float          # change with one more filter pass / RMS measured (of the
    #                              waveform, or of the RMS for a voltage compared by RMS)


@dataclass
class CaseReport:
    name: str
    fitness: float
    terms: dict[str, float]
    signals: list[SignalReport]
    offset: float
    offset_estimated: bool
    regimes: list = field(default_factory=list)       # RegimeRow of the first force signal
    drive_info: dict = field(default_factory=dict)
    run: CaseRun | None = None


@dataclass
class CompareReport:
    netlist: str
    cases: list[CaseReport]
    fitness: float
    weights: dict[str, float]

    def text(self) -> str:
        out = [f"{self.netlist}: fitness (eq. 8, b1 = {self.weights.get('force', 0):g}, "
               f"b2 = {self.weights.get('voltage', 0):g}) = {self.fitness:.5g} over "
               f"{len(self.cases)} case(s)"]
        for c in self.cases:
            out.append(f"case {c.name}: fitness {c.fitness:.5g}" +
                       (f", time offset {1e3 * c.offset:.3g} ms (estimated)"
                        if c.offset_estimated else ""))
            out.append(f"  {'signal':<8} {'probe':<16} {'role':<8} {'eq.8 term':>9} "
                       f"{'NRMSE':>8} {'RMS ratio':>9} {'peak err':>8} {'filter':>7}")
            for s in c.signals:
                term = f"{100 * s.term:8.3f}%" if s.term is not None else "        -"
                out.append(f"  {s.column:<8} {s.probe:<16} {s.role:<8} {term} "
                           f"{100 * s.nrmse:7.3f}% {s.rms_ratio:9.4f} {100 * s.peak_error:7.2f}% "
                           f"{100 * s.filter_share:6.2f}%")
            for src, info in c.drive_info.items():
                desc = info.get("method", "none")
                if info.get("window_s"):
                    desc += (f", window {1e3 * info['window_s']:.3g} ms, order "
                             f"{info.get('order')}, -3 dB at {info.get('cutoff_hz', 0):.3g} Hz")
                out.append(f"  drive {src}: {desc}")
            worst = sorted(c.regimes, key=lambda r: -(r.concentration
                                                      if np.isfinite(r.concentration) else 0))
            for r in worst[:3]:
                if np.isfinite(r.concentration) and r.concentration > 1.2:
                    out.append(f"  force residual: {r.sentence()}")
        return "\n".join(out)

    def to_json(self) -> dict:
        return {"netlist": self.netlist, "fitness": self.fitness, "weights": self.weights,
                "cases": [{"name": c.name, "fitness": c.fitness, "terms": c.terms,
                           "offset_s": c.offset, "offset_estimated": c.offset_estimated,
                           "drive": c.drive_info,
                           "signals": [s.__dict__ for s in c.signals],
                           "regimes": [{"regime": r.regime, "share_time": r.share_samples,
                                        "share_sq_residual": r.share_sq_residual,
                                        "nrmse": r.nrmse} for r in c.regimes]}
                          for c in self.cases]}


def regimes_of(run: CaseRun, column: str):
    from ..measure.regimes import error_by_regime, regime_masks

    v = next((a for k, a in run.extra.items() if k.startswith("drive:")), None)
    if v is None:
        return []
    masks = regime_masks(run.t, {"v": v})
    return error_by_regime(run.simulated[column] - run.measured[column],
                           run.measured[column], masks)


def simulations_needed(cases: Sequence) -> int:
    """How many simulations :func:`compare_cases` runs for ``cases`` (its progress total):
    per case one for the rate check, one for an estimated offset, one for the comparison and
    one more when the case has a drive (the extra filter pass)."""
    return sum(2 + bool(c.offset_estimate) + bool(c.drives) for c in cases)


def compare_cases(netlist: str | Path, cases: Sequence, weights: dict[str, float] | None = None,
                  fixed: dict[str, float] | None = None, jit: bool | None = True,
                  netlist_text: str | None = None, metric: str = "eq8",
                  progress: Callable[[int, int], None] | None = None) -> CompareReport:
    """Simulate every case at the netlist's values (with ``fixed`` .param overrides) and
    compare; ``progress(done, total)`` is called after each simulation (total:
    :func:`simulations_needed`).  Everything checkable without simulating is checked first
    (``Problem.validate``)."""
    problem = Problem(netlist, cases, weights=weights, fixed=fixed, jit=jit,
                      netlist_text=netlist_text, metric=metric)
    total = simulations_needed(problem.cases)
    done = [0]

    def tick() -> None:
        done[0] += 1
        if progress is not None:
            progress(done[0], total)
    problem.check(progress=tick)
    problem.estimate_offsets(None, progress=tick)
    p = problem.values_of(None)
    reports = []
    for k, case in enumerate(problem.cases):
        run = problem.simulate(k, p)
        tick()
        again = run
        if case.drives:
            again = problem.simulate(k, p, smooth_passes=1)
            tick()
        terms = case_terms(run, problem.metric)
        sigs = []
        for col, role in run.roles.items():
            m, s = run.measured[col], run.simulated[col]
            rm = rms(m)               # > 0: a dead channel is refused when the case loads
            a = again.simulated[col]
            with np.errstate(over="ignore", invalid="ignore"):
                if role == "voltage":      # compared by RMS: the filtering's effect on the RMS
                    share = abs(rms(a) - rms(s))
                else:
                    share = rms(a - s)
            share = share / rm
            term = terms.get(role) if role in ("force", "voltage") else None
            sigs.append(SignalReport(col, run.probes[col], role, run.units.get(col, ""), term,
                                     nrmse(s, m), rms_ratio(s, m), peak_error(s, m), share))
        fcol = next((c for c, r in run.roles.items() if r == "force"), None)
        reports.append(CaseReport(case.name, combine([terms], problem.weights), terms, sigs,
                                  run.offset, bool(case.offset_estimate),
                                  regimes_of(run, fcol) if fcol else [], run.drive_info, run))
    total = combine([c.terms for c in reports], problem.weights)
    return CompareReport(str(netlist), reports, total, problem.weights)


def write_report(report: CompareReport, outdir: Path) -> list[Path]:
    """compare.json and, per case, an overlay per signal, the hysteresis views and the regime
    bars (PNG)."""
    from ..outputs import atomic_text
    from ..reports import compare_plots as cp

    outdir.mkdir(exist_ok=True)     # its parent is checked before the comparison runs
    written = []
    for c in report.cases:
        run = c.run
        for s in c.signals:
            written.append(cp.overlay(outdir / f"{c.name}_{s.column}.png", run.t,
                                      run.measured[s.column], run.simulated[s.column],
                                      s.column, s.unit, title=f"{c.name}: {s.column} vs "
                                      f"{s.probe} (NRMSE {100 * s.nrmse:.2f} %)"))
        fcol = next((s for s in c.signals if s.role == "force"), None)
        v = next((a for k, a in run.extra.items() if k.startswith("drive:")), None)
        if fcol is not None and v is not None:
            x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(run.t))])
            written.append(cp.hysteresis(outdir / f"{c.name}_hysteresis.png", x - x.mean(), v,
                                         run.measured[fcol.column], run.simulated[fcol.column],
                                         f_unit=fcol.unit or "N",
                                         title=f"{c.name}: force vs displacement and velocity"))
        if c.regimes:
            written.append(cp.regime_bars(outdir / f"{c.name}_regimes.png", c.regimes,
                                          title=f"{c.name}: where the force residual is"))
    js = outdir / "compare.json"
    atomic_text(js, json.dumps(report.to_json(), indent=1, default=float))
    written.append(js)
    return written
