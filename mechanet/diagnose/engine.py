"""``mechanet diagnose``: name the physical effect most likely missing from a model, from the
residuals of its fit to measurement cases.

1. Baseline: the netlist at its fitted values (``--fit fit.json``, whose free parameters stay
   free in every refit) and its residual vector r0 (the least-squares form of eq. 8).
2. Screening (one simulation per case and candidate): the candidate at its trial size changes
   the residual by d; with the part of d that the baseline's own free parameters could
   produce projected out (their finite-difference Jacobian, one simulation per parameter), the
   best non-negative multiple a of d explains the share 1 - |r0 + a*d|^2 / |r0|^2 of the
   baseline's squared residual (a score test).  Effects that explain nothing are not
   refitted.
3. Refit of the most promising candidates: the baseline's free parameters and the effect's own
   by bounded least squares (trust-region reflective, several starts of the effect's size).
4. Ranking by the information criteria of the refit against the baseline, with the effective
   number of independent residual samples n (each case's sample count divided by the
   residual's correlation length: neighbouring samples of a smooth residual are not
   independent evidence, and counting them as such would accept anything):
   BIC = n*ln(SSR/n) + k*ln(n), AICc = n*ln(SSR/n) + 2k + 2k(k+1)/(n-k-1).
   A candidate is accepted when delta BIC < -10 ("very strong" on Kass and Raftery's scale),
   the fitness falls by at least ``MIN_REDUCTION``, and leave-one-case-out cross-validation
   agrees: with the effect's parameters refitted on the other cases, the held-out case's
   fitness improves on a majority of the cases.
5. Evidence in words: where the baseline residual concentrates (``measure.regimes``) and the
   candidate's signature.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..errors import InputError, SimulationError
from ..identify.objective import (FreeParam, Problem, case_residual, case_terms, combine,
                                  set_params_in_text)
from .catalogue import Candidate, candidates

BIC_ACCEPT = -10.0
MIN_REDUCTION = 0.10
MIN_EXPLAINED = 0.02


@dataclass
class Ranked:
    candidate: Candidate
    explained: float                    # screening share of the squared residual
    fitness_before: float
    screen_scale: float = 1.0           # best multiple of the trial size in the screening
    fitness_after: float = float("nan")
    parameters: dict[str, float] = field(default_factory=dict)       # effect parameters
    baseline_parameters: dict[str, float] = field(default_factory=dict)
    delta_bic: float = float("nan")
    delta_aicc: float = float("nan")
    cv_improved: int = 0
    cv_cases: int = 0
    accepted: bool = False
    refitted: bool = False
    note: str = ""

    @property
    def reduction(self) -> float:
        return 1 - self.fitness_after / self.fitness_before if self.fitness_before else 0.0

    def to_json(self) -> dict:
        c = self.candidate
        return {"effect": c.effect, "title": c.title, "location": c.location,
                "parameters": self.parameters, "baseline_parameters": self.baseline_parameters,
                "fitness_before": self.fitness_before, "fitness_after": self.fitness_after,
                "reduction": self.reduction, "delta_bic": self.delta_bic,
                "delta_aicc": self.delta_aicc, "screen_explained": self.explained,
                "cross_validation": {"improved": self.cv_improved, "cases": self.cv_cases},
                "accepted": self.accepted, "refitted": self.refitted,
                "signature": c.signature, "note": self.note}


@dataclass
class Diagnosis:
    ranking: list[Ranked]
    fitness_baseline: float
    n_eff: float
    evidence: list[str]
    seconds: float
    baseline: dict[str, float]

    @property
    def best(self) -> Ranked | None:
        return self.ranking[0] if self.ranking and self.ranking[0].accepted else None

    def verdict(self) -> str:
        b = self.best
        if b is None:
            tried = len(self.ranking)
            return (f"nothing significant is missing: none of the {tried} candidate effects "
                    f"lowers the fitness by {100 * MIN_REDUCTION:.0f} % with delta BIC < "
                    f"{BIC_ACCEPT:g} and held-out cases agreeing (baseline fitness "
                    f"{self.fitness_baseline:.4g})")
        c = b.candidate
        pars = ", ".join(f"{k} = {v:.4g}" for k, v in b.parameters.items())
        ev = "; ".join(self.evidence[:2])
        return (f"most likely missing: {c.title}, {c.location}, with {pars}.  Fitness "
                f"{b.fitness_before:.4g} -> {b.fitness_after:.4g} ({100 * b.reduction:.0f} % "
                f"lower), delta BIC {b.delta_bic:.1f}, held-out cases improved "
                f"{b.cv_improved}/{b.cv_cases}.  Evidence: {ev}; the effect's signature: "
                f"{c.signature}.")

    def to_json(self) -> dict:
        return {"verdict": self.verdict(), "fitness_baseline": self.fitness_baseline,
                "n_eff": self.n_eff, "evidence": self.evidence, "seconds": self.seconds,
                "baseline_parameters": self.baseline,
                "ranking": [r.to_json() for r in self.ranking]}

    def table(self) -> str:
        head = (f"{'effect':<10} {'location':<44} {'screen':>7} {'fitness':>9} "
                f"{'change':>7} {'dBIC':>8} {'CV':>5}  accepted")
        lines = [head]
        for r in self.ranking:
            fa = f"{r.fitness_after:.4g}" if r.refitted else "-"
            ch = f"{-100 * r.reduction:.0f}%" if r.refitted else "-"
            db = f"{r.delta_bic:.1f}" if r.refitted else "-"
            cv = f"{r.cv_improved}/{r.cv_cases}" if r.cv_cases else "-"
            lines.append(f"{r.candidate.effect:<10} {r.candidate.location[:44]:<44} "
                         f"{100 * r.explained:6.1f}% {fa:>9} {ch:>7} {db:>8} {cv:>5}  "
                         f"{'yes' if r.accepted else 'no'}")
        return "\n".join(lines)


def effective_samples(runs) -> float:
    """Sum over cases and force columns of n / tau, tau = the lag where the residual's
    autocorrelation first falls below 1/e (at least 1), plus one per voltage term."""
    n = 0.0
    for r in runs:
        for col, role in r.roles.items():
            if role == "force":
                e = r.simulated[col] - r.measured[col]
                e = e - e.mean()
                m = len(e)
                f = np.fft.rfft(e, 2 * m)
                ac = np.fft.irfft(f * np.conj(f))[:m]
                ac = ac / ac[0] if ac[0] > 0 else ac
                below = np.flatnonzero(ac < math.exp(-1))
                tau = max(1, int(below[0]) if len(below) else m)
                n += m / tau
            elif role == "voltage":
                n += 1.0
    return max(n, 2.0)


def information(ssr: float, n: float, k: int) -> tuple[float, float]:
    """(BIC, AICc) of a least-squares fit with k parameters on n effective samples."""
    ll = n * math.log(max(ssr, 1e-300) / n)
    bic = ll + k * math.log(n)
    aicc = ll + 2 * k + (2 * k * (k + 1) / (n - k - 1) if n - k - 1 > 0 else math.inf)
    return bic, aicc


def _ls(residual, x0, lo, hi, max_nfev: int):
    """Bounded least squares (``identify.identifiability.polish``) with the fit's settings:
    steps of 1e-3 of each range (an adaptive solver's residuals are not smooth below its
    tolerance)."""
    from ..identify.identifiability import polish

    return polish(residual, x0, lo, hi, x_scale=np.maximum(hi - lo, 1e-12) / 10,
                  diff_step=1e-3, max_nfev=max_nfev)[0]


def _least_squares(problem: Problem, starts: Sequence[np.ndarray], max_nfev: int):
    lo = np.array([f.lo for f in problem.free])
    hi = np.array([f.hi for f in problem.free])
    best = None
    for x0 in starts:
        try:
            x = _ls(problem.residuals, x0, lo, hi, max_nfev)
        except SimulationError:
            continue
        f = problem.fitness(x)
        if best is None or f < best[1]:
            best = (x, f)
    if best is None:
        raise SimulationError("every start of the refit failed to simulate")
    return best


def diagnose(netlist: str | Path, cases: Sequence, fit_json: str | Path | None = None,
             only: list[str] | None = None, refit: int = 3, jit: bool | None = True,
             weights: dict[str, float] | None = None, max_nfev: int = 40, starts: int = 3,
             log: Callable[[str], None] | None = None,
             metric: str | None = None) -> tuple[Diagnosis, str]:
    """Run the diagnosis; returns it and the baseline netlist text (at the fitted values).
    ``refit``: how many of the best-screened candidates are refitted; ``max_nfev`` and
    ``starts``: the least-squares budget per start and the number of starts of the effect's
    size (the screening's best multiple of the trial size, the trial size, mid-range)."""
    t0 = time.perf_counter()
    say = log or (lambda s: None)
    path = str(netlist)
    text = Path(netlist).read_text()
    base_free: list[FreeParam] = []
    base_vals: dict[str, float] = {}
    if fit_json is not None:
        try:
            fj = json.loads(Path(fit_json).read_text())
            base_vals = {k: float(v) for k, v in fj["parameters"].items()}
            bounds = fj.get("settings", {}).get("bounds", {})
            base_free = [FreeParam(k, float(b[0]), float(b[1])) for k, b in bounds.items()]
            weights = weights or fj.get("settings", {}).get("weights")
            metric = metric or fj.get("settings", {}).get("metric")
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise InputError(f"--fit {fit_json}: not a mechanet fit result ({e})") from None
        text = set_params_in_text(text, base_vals)
    metric = metric or "eq8"
    base = Problem(path, cases, free=base_free, weights=weights, jit=jit, netlist_text=text,
                   metric=metric)
    from .. import api

    # the candidates (and an unknown --candidates name) before the first simulation
    circuit = api.parses(text, name=path)
    cands = candidates(circuit, text, path, only)
    xb = [base_vals.get(f.name, 0.0) for f in base_free]
    runs0 = base.runs(xb if base_free else None)
    r0 = base.residuals(xb if base_free else None)
    f0 = combine([case_terms(r, base.metric) for r in runs0], base.weights)
    n_eff = effective_samples(runs0)
    ssr0 = float(r0 @ r0)
    bic0, aicc0 = information(ssr0, n_eff, len(base_free))
    evidence = _evidence(runs0)
    say(f"baseline fitness {f0:.4g}; {len(cands)} candidate effect(s); screening")
    jb = _baseline_jacobian(base, xb, r0) if base_free else None
    ranked: list[Ranked] = []
    for c in cands:
        try:
            pc = Problem(path, cases, free=[], weights=base.weights, jit=jit,
                         netlist_text=c.netlist(text), metric=metric)
            d = pc.residuals(None) - r0
        except (SimulationError, InputError) as e:
            ranked.append(Ranked(c, 0.0, f0, note=f"screening failed: {e}"))
            continue
        if jb is not None:
            # what the baseline's own free parameters can already do is projected out: an
            # effect a refit would partly absorb (a speed-squared loss against the fitted
            # linear DC damping) is judged by the part they cannot reproduce
            d = d - jb @ np.linalg.lstsq(jb, d, rcond=None)[0]
        dd = float(d @ d)
        a = max(0.0, -float(r0 @ d) / dd) if dd > 0 else 0.0
        expl = 1 - float((r0 + a * d) @ (r0 + a * d)) / ssr0 if ssr0 > 0 else 0.0
        ranked.append(Ranked(c, expl, f0, screen_scale=a,
                             note=f"screening scale {a:.3g} x trial"))
    ranked.sort(key=lambda r: -r.explained)
    for rk in ranked[:refit]:
        if rk.explained < MIN_EXPLAINED:
            continue
        c = rk.candidate
        say(f"refit: {c.effect} {c.location}")
        free = base_free + [FreeParam(c.pname(p), p.lo, p.hi) for p in c.free]
        pc = Problem(path, cases, free=free, weights=base.weights, jit=jit,
                     netlist_text=c.netlist(text), metric=metric)
        dom = next(p for p in c.free if p.dominant)
        a = rk.screen_scale
        x0s = []
        for size in (a * dom.trial, dom.trial, dom.lo + 0.5 * (dom.hi - dom.lo))[:starts]:
            x = xb + [min(max(size, p.lo), p.hi) if p is dom else p.trial for p in c.free]
            x0s.append(np.array(x, dtype=float))
        try:
            x, f = _least_squares(pc, x0s, max_nfev)
        except SimulationError as e:
            rk.note = f"refit failed: {e}"
            continue
        r = pc.residuals(x)
        bic, aicc = information(float(r @ r), n_eff, len(free))
        rk.refitted = True
        rk.fitness_after = float(f)
        rk.delta_bic, rk.delta_aicc = bic - bic0, aicc - aicc0
        nb = len(base_free)
        rk.baseline_parameters = {p.name: float(v) for p, v in zip(base_free, x[:nb])}
        rk.parameters = {p.name: float(v) for p, v in zip(c.free, x[nb:])}
        if rk.delta_bic < BIC_ACCEPT and rk.reduction >= MIN_REDUCTION:
            rk.cv_improved, rk.cv_cases = _cross_validate(pc, x, nb, base, xb, max_nfev)
            rk.accepted = rk.cv_cases < 2 or rk.cv_improved > rk.cv_cases / 2
    ranked.sort(key=lambda r: (not r.accepted, not r.refitted,
                               r.fitness_after if r.refitted else -r.explained))
    return Diagnosis(ranked, f0, n_eff, evidence, time.perf_counter() - t0,
                     dict(zip([f.name for f in base_free], map(float, xb)))), text


def _baseline_jacobian(base: Problem, xb: list[float], r0: np.ndarray) -> np.ndarray:
    """Forward-difference Jacobian of the baseline residual in its free parameters (steps of
    1e-3 of each range, inside the bounds), one simulation per parameter and case."""
    cols = []
    for j, f in enumerate(base.free):
        h = 1e-3 * (f.hi - f.lo)
        x = list(xb)
        x[j] = xb[j] + h if xb[j] + h <= f.hi else xb[j] - h
        try:
            cols.append((base.residuals(x) - r0) / (x[j] - xb[j]))
        except SimulationError:
            continue
    return np.column_stack(cols) if cols else None


def _cross_validate(pc: Problem, x: np.ndarray, nb: int, base: Problem, xb: list[float],
                    max_nfev: int) -> tuple[int, int]:
    """Leave one case out: refit the effect's own parameters (the baseline's stay at their
    full-data values) on the other cases; count held-out cases whose fitness improves on the
    baseline's."""
    n = len(pc.cases)
    if n < 2:
        return 0, 0
    improved = 0
    xb_arr = np.asarray(xb, dtype=float)
    lo = np.array([f.lo for f in pc.free[nb:]])
    hi = np.array([f.hi for f in pc.free[nb:]])
    for j in range(n):
        others = [k for k in range(n) if k != j]

        def res(xe, others=others):
            full = np.concatenate([x[:nb], xe])
            p = pc.values_of(full)
            parts = []
            for k in others:
                run = pc.simulate(k, p)
                parts.append(case_residual(run, pc.weights, pc.metric))
            return np.concatenate(parts)
        try:
            xe = _ls(res, x[nb:], lo, hi, max_nfev)
        except SimulationError:
            continue
        full = np.concatenate([x[:nb], xe])
        f_c = combine([case_terms(pc.simulate(j, pc.values_of(full)), pc.metric)],
                      pc.weights)
        f_b = combine([case_terms(base.simulate(j, base.values_of(xb_arr if nb else None)),
                                 base.metric)], base.weights)
        improved += int(f_c < f_b)
    return improved, n


def _evidence(runs) -> list[str]:
    """Sentences on where the baseline's force residual concentrates, strongest first."""
    from ..measure.regimes import LABELS, error_by_regime, regime_masks

    rows_all = []
    for r in runs:
        col = next((c for c, role in r.roles.items() if role == "force"), None)
        if col is None:
            continue
        v = next((a for k, a in r.extra.items() if k.startswith("drive:")), None)
        if v is None:
            continue
        masks = regime_masks(r.t, {"velocity": v})
        res = r.simulated[col] - r.measured[col]
        for row in error_by_regime(res, r.measured[col], masks):
            rows_all.append((r.case, row))
    agg: dict[str, list[float]] = {}
    for _, row in rows_all:
        name, share_t, share_e = _row_fields(row)
        a = agg.setdefault(name, [0.0, 0.0, 0])
        a[0] += share_t
        a[1] += share_e
        a[2] += 1
    out = []
    for name, (st, se, k) in agg.items():
        st, se = st / k, se / k
        if st > 0 and se / st > 1.5 and se > 0.2:
            out.append((se / st, f"{100 * se:.0f} % of the squared force residual falls in "
                                 f"{100 * st:.0f} % of the time "
                                 f"{LABELS.get(name, 'in ' + name)}"))
    out.sort(key=lambda t: -t[0])
    return [s for _, s in out] or ["the force residual is spread evenly over the regimes"]


def _row_fields(row) -> tuple[str, float, float]:
    """(regime, share of samples, share of squared residual) of a ``RegimeRow``."""
    return str(row.regime), float(row.share_samples), float(row.share_sq_residual)
