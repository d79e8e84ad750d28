"""``.meas tran`` evaluation on a :class:`~mechanet.solvers.result.Result`, with ngspice semantics.

The result's time grid is non-uniform (and may repeat a time point at a switching event); every
function works on the piecewise-linear signal through the samples:

* AVG, RMS, INTEG: trapezoidal integrals over ``FROM..TO`` (default: the whole run), with the
  window's end points interpolated.  RMS = sqrt(integral(y^2) / (TO - FROM)).
* MIN, MAX (with the time of the extremum), PP = MAX - MIN over the window.
* FIND expr AT=t: the interpolated value at t.
* WHEN lhs=rhs [RISE=n | FALL=n | CROSS=n | ...=LAST]: the time of the n-th crossing of
  ``lhs - rhs`` through zero inside the window, linearly interpolated between the samples.
  A rising crossing is a segment going from below to at-or-above; a falling one from above to
  at-or-below; CROSS counts both.  Without RISE/FALL/CROSS the first crossing of either kind.
* FIND expr WHEN ...: the value of ``expr`` at that time.
* PARAM='expr' (ngspice's ``.meas tran NAME PARAM='expr'``): a scalar expression of the results
  of *earlier* measures, of top-level ``.param`` values and of the energy report of the run
  (below), e.g. ``.meas tran eta PARAM='pdc/pin'``.  The elaborator substitutes the ``.param``
  values (so a sweep that re-elaborates sees the point's values); measure names are
  case-insensitive.  A PARAM measure that uses a failed measure, divides by zero or leaves a
  function's domain fails in turn (nan, with the reason).

  Energy names (joules, from :class:`~mechanet.solvers.result.EnergyReport`; a periodic run
  covers only the kept periods): ``energy.supplied``, ``energy.dissipated``, ``energy.stored``
  (change of stored energy), ``energy.impact`` (switching impacts), ``energy.residual``
  (supplied - dissipated - stored - impact), ``energy.balance_error`` (relative, 1), and per
  element ``energy.supply.<element>``, ``energy.loss.<element>``, ``energy.store.<element>``
  (the sum of that element's terms of that kind; 0 when it has none), e.g.
  ``.meas tran eta_load PARAM='energy.loss.RL/energy.supplied'``.

A probe is a signal name as the user wrote it (``v(out)``, ``vel(nut)``, ``F(Xk)``), resolved
with :meth:`Result.resolve`; sums and differences of probes with optional numeric factors are
accepted (``v(a)-v(b)``, ``2*i(R1)``), and ``v(a,b)`` means ``v(a)-v(b)``.

Mistakes in the request (unknown signal, FROM >= TO, a time outside the run) raise
:class:`~mechanet.errors.InputError` naming the measure and its location.  A WHEN whose crossing
never happens is, as in ngspice, a *failed* measurement: its value is nan and the reason is
recorded in :attr:`MeasureValues.failures`.
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from ..errors import InputError, Loc
from ..netlist.circuit import Measure
from ..netlist.quoting import q as _q
from ..solvers.result import Result

FUNCS = ("avg", "rms", "min", "max", "pp", "integ", "find", "when", "param")


@dataclass
class MeasureDetail:
    """What ngspice prints after the value: the window (``from``/``to``) or the time ``at``."""

    func: str
    value: float
    frm: float | None = None
    to: float | None = None
    at: float | None = None
    failed: str | None = None     # reason, when the measurement failed


class MeasureValues(dict):
    """``{name: value}`` (nan for a failed measurement) with per-measure details."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.details: dict[str, MeasureDetail] = {}

    @property
    def failures(self) -> dict[str, str]:
        return {k: d.failed for k, d in self.details.items() if d.failed}


# ----------------------------------------------------------------------------- probe expressions

_TERM = re.compile(
    r"\s*([+-])?\s*(?:(\d+(?:\.\d*)?(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?)\s*\*\s*)?"
    r"([A-Za-z_][\w.#:$]*\s*\([^()]*\)|[A-Za-z_][\w.#:$]*|"
    r"\d+(?:\.\d*)?(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?)\s*")


def _probe_terms(text: str) -> list[tuple[float, str]] | None:
    """Split ``v(a)-2*v(b)`` into [(1, 'v(a)'), (-2, 'v(b)')]; numbers come as (c, '')."""
    pos, out = 0, []
    text = text.strip()
    while pos < len(text):
        m = _TERM.match(text, pos)
        if not m or m.end() == pos or (out and not m.group(1)):
            return None
        sign = -1.0 if m.group(1) == "-" else 1.0
        coef = float(m.group(2)) if m.group(2) else 1.0
        atom = m.group(3).replace(" ", "")
        if re.fullmatch(r"[\d.]+(?:[eE][+-]?\d+)?", atom):
            out.append((sign * coef * float(atom), ""))
        elif "(" in atom and "," in atom:
            fn, args = atom[:-1].split("(", 1)
            a, b = (s.strip() for s in args.split(",", 1))
            out.append((sign * coef, f"{fn}({a})"))
            out.append((-sign * coef, f"{fn}({b})"))
        else:
            out.append((sign * coef, atom))
        pos = m.end()
    return out or None


_NP_FUNCS = {
    "sqrt": np.sqrt, "exp": np.exp, "log": np.log, "ln": np.log, "log10": np.log10,
    "sin": np.sin, "cos": np.cos, "tan": np.tan, "asin": np.arcsin, "acos": np.arccos,
    "atan": np.arctan, "atan2": np.arctan2, "sinh": np.sinh, "cosh": np.cosh, "tanh": np.tanh,
    "abs": np.abs, "min": np.minimum, "max": np.maximum, "pow": np.power, "floor": np.floor,
    "ceil": np.ceil, "sgn": np.sign, "sign": np.sign,
}


def _expr_signal(result: Result, text: str, meas: Measure) -> np.ndarray:
    """A general expression of probes (``par('v(a)*i(R1)')``), evaluated sample by sample
    with the netlist's expression grammar (``v(node)``, ``v(a,b)``, ``i(element)``, ``time``)."""
    from ..netlist import expr as ex

    loc = meas.loc or Loc("<measure>", 1, 1)
    try:
        tree = ex.parse_expr(text, loc, behavioural=True).tree
    except InputError as e:
        raise InputError(f"measure {_q(meas.name)}: cannot read the expression {_q(text)}: "
                         f"{e.message}", meas.loc, e.hint) from None
    t = np.asarray(result.t, dtype=float)

    def probe(name: str) -> np.ndarray:
        return _signal(result, name, meas)

    def ev(n):
        if isinstance(n, ex.Num):
            return np.full_like(t, n.value)
        if isinstance(n, ex.Name):
            low = n.name.lower()
            if low in ("time", "t"):
                return t
            if low in ("pi", "e"):
                return np.full_like(t, math.pi if low == "pi" else math.e)
            raise InputError(f"measure {_q(meas.name)}: unknown name {_q(n.name)} in {_q(text)}",
                             meas.loc)
        if isinstance(n, ex.Probe):
            if n.func == "v" and len(n.args) == 2:
                return probe(f"v({n.args[0]})") - probe(f"v({n.args[1]})")
            return probe(f"{n.func}({n.args[0]})")
        if isinstance(n, ex.Unary):
            return -ev(n.x) if n.op == "-" else ev(n.x)
        if isinstance(n, ex.Bin):
            a, b = ev(n.a), ev(n.b)
            with np.errstate(all="ignore"):
                return {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide,
                        "^": np.power, "**": np.power}[n.op](a, b)
        if isinstance(n, ex.Call) and n.func in _NP_FUNCS:
            with np.errstate(all="ignore"):
                return _NP_FUNCS[n.func](*(ev(a) for a in n.args))
        raise InputError(f"measure {_q(meas.name)}: cannot evaluate {_q(text)}", meas.loc)

    return np.asarray(ev(tree), dtype=float)


def _signal(result: Result, text: str, meas: Measure) -> np.ndarray:
    terms = _probe_terms(text)
    if terms is None:
        return _expr_signal(result, text, meas)
    y = np.zeros_like(result.t, dtype=float)
    for coef, name in terms:
        if not name:
            y = y + coef
            continue
        inner = name[name.find("(") + 1:-1] if "(" in name else None
        if inner is not None and inner.strip() == "0":
            continue   # the reference node: zero in every domain
        try:
            y = y + coef * np.asarray(result[name], dtype=float)
        except KeyError:
            raise InputError(
                f"measure {_q(meas.name)}: unknown signal {_q(name)}", meas.loc,
                hint="known: " + ", ".join(sorted(result.names)[:16])) from None
    return y


# ----------------------------------------------------------------------------- numerics

def _window(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
    """The samples of the piecewise-linear y(t) on [t0, t1], end points interpolated."""
    lo = int(np.searchsorted(t, t0, side="right"))
    hi = int(np.searchsorted(t, t1, side="left"))
    tw = np.concatenate([[t0], t[lo:hi], [t1]])
    yw = np.concatenate([[_interp(t, y, t0, right=True)], y[lo:hi],
                         [_interp(t, y, t1, right=False)]])
    return tw, yw


def _interp(t: np.ndarray, y: np.ndarray, x: float, right: bool = True) -> float:
    """Linear interpolation; at a repeated time point (a jump) take the value after the jump
    when ``right``, before it otherwise."""
    if x <= t[0]:
        return float(y[0])
    if x >= t[-1]:
        return float(y[-1])
    k = int(np.searchsorted(t, x, side="right" if right else "left"))
    if not right and t[k] == x:
        return float(y[k])
    if right and t[k - 1] == x:
        return float(y[k - 1])
    t0, t1 = t[k - 1], t[k]
    return float(y[k - 1] + (y[k] - y[k - 1]) * (x - t0) / (t1 - t0))


def _trapz(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def crossings(t: np.ndarray, d: np.ndarray, kind: str = "cross") -> np.ndarray:
    """Times where ``d`` crosses zero: ``rise`` (below -> at/above), ``fall`` (above ->
    at/below) or ``cross`` (either), linearly interpolated, in time order."""
    a, b = d[:-1], d[1:]
    rise = (a < 0) & (b >= 0)
    fall = (a > 0) & (b <= 0)
    sel = rise if kind == "rise" else fall if kind == "fall" else (rise | fall)
    k = np.nonzero(sel)[0]
    if not len(k):
        return np.zeros(0)
    da, db = a[k], b[k]
    frac = np.where(db != da, -da / np.where(db != da, db - da, 1.0), 0.0)
    return t[k] + frac * (t[k + 1] - t[k])


# ----------------------------------------------------------------------------- evaluation

def _span(meas: Measure, t: np.ndarray) -> tuple[float, float]:
    t0 = float(t[0]) if meas.frm is None else float(meas.frm)
    t1 = float(t[-1]) if meas.to is None else float(meas.to)
    if meas.frm is not None and meas.to is not None and t0 >= t1:
        raise InputError(f"measure {_q(meas.name)}: FROM={t0:g} must be less than TO={t1:g}",
                         meas.loc)
    if t0 > t[-1] or t1 < t[0]:
        raise InputError(f"measure {_q(meas.name)}: window {t0:g}..{t1:g} s is outside the run "
                         f"({t[0]:g}..{t[-1]:g} s)", meas.loc)
    t0, t1 = max(t0, float(t[0])), min(t1, float(t[-1]))
    if t0 >= t1:
        raise InputError(f"measure {_q(meas.name)}: FROM must be less than TO "
                         f"(window {t0:g}..{t1:g} s)", meas.loc)
    return t0, t1


def _when_time(meas: Measure, result: Result) -> tuple[float, str | None]:
    """Time of the requested crossing, or (nan, reason)."""
    if meas.when_lhs is None or meas.when_rhs is None:
        raise InputError(f"measure {_q(meas.name)}: WHEN needs 'probe=value'", meas.loc)
    lhs = _signal(result, meas.when_lhs, meas)
    rhs = _signal(result, meas.when_rhs, meas)
    t = result.t
    t0 = float(t[0]) if meas.frm is None else float(meas.frm)
    t1 = float(t[-1]) if meas.to is None else float(meas.to)
    if meas.frm is not None and meas.to is not None and t0 >= t1:
        raise InputError(f"measure {_q(meas.name)}: FROM={t0:g} must be less than TO={t1:g}",
                         meas.loc)
    kind = (meas.cross or "cross").lower()
    if kind not in ("rise", "fall", "cross"):
        raise InputError(f"measure {_q(meas.name)}: unknown crossing kind {_q(meas.cross)}",
                         meas.loc, hint="RISE=n, FALL=n or CROSS=n")
    t0, t1 = max(t0, float(t[0])), min(t1, float(t[-1]))
    if t0 < t1:
        tw, dw = _window(t, lhs - rhs, t0, t1)
        times = crossings(tw, dw, kind)
    else:
        times = np.zeros(0)
    n = meas.cross_n
    what = f"{meas.when_lhs}={meas.when_rhs} {kind.upper()}={n}"
    if isinstance(n, str):
        if n.lower() != "last":
            raise InputError(f"measure {_q(meas.name)}: crossing count must be a number or LAST",
                             meas.loc)
        if not len(times):
            return math.nan, f"no crossing {what}"
        return float(times[-1]), None
    n = int(n)
    if n < 1:
        raise InputError(f"measure {_q(meas.name)}: crossing count must be >= 1", meas.loc)
    if len(times) < n:
        return math.nan, f"no crossing {what} (found {len(times)})"
    return float(times[n - 1]), None


def evaluate_one(meas: Measure, result: Result) -> MeasureDetail:
    func = meas.func.lower()
    t = np.asarray(result.t, dtype=float)
    if func not in FUNCS:
        raise InputError(f"measure {_q(meas.name)}: unknown function {_q(meas.func)}", meas.loc,
                         hint="one of " + " ".join(f.upper() for f in FUNCS))
    if len(t) < 1:
        raise InputError(f"measure {_q(meas.name)}: the result has no time points", meas.loc)
    if func == "when":
        when, why = _when_time(meas, result)
        return MeasureDetail(func, when, failed=why)
    if func == "param":
        return evaluate_param(meas, {}, result)
    if meas.expr is None:
        raise InputError(f"measure {_q(meas.name)}: {func.upper()} needs a signal", meas.loc)
    y = _signal(result, meas.expr, meas)
    if func == "find":
        if meas.at is not None:
            at = float(meas.at)
            # The run may end a rounding error short of tstop (3m stepped as 3m - 1e-18):
            # AT within 1e-9 of the span of an end is that end.
            slack = 1e-9 * max(float(t[-1] - t[0]), abs(float(t[-1])), 1e-300)
            if t[0] - slack <= at < t[0]:
                at = float(t[0])
            elif t[-1] < at <= t[-1] + slack:
                at = float(t[-1])
            if at < t[0] or at > t[-1]:
                raise InputError(f"measure {_q(meas.name)}: AT={at:g} s is outside the run "
                                 f"({t[0]:g}..{t[-1]:g} s)", meas.loc)
            return MeasureDetail(func, _interp(t, y, at), at=at)
        if meas.when_lhs is not None:
            when, why = _when_time(meas, result)
            if why:
                return MeasureDetail(func, math.nan, failed=why)
            return MeasureDetail(func, _interp(t, y, when), at=when)
        raise InputError(f"measure {_q(meas.name)}: FIND needs AT=time or WHEN probe=value",
                         meas.loc)
    if len(t) < 2:
        raise InputError(f"measure {_q(meas.name)}: {func.upper()} needs a transient result",
                         meas.loc)
    t0, t1 = _span(meas, t)
    tw, yw = _window(t, y, t0, t1)
    if func == "avg":
        return MeasureDetail(func, _trapz(yw, tw) / (t1 - t0), t0, t1)
    if func == "rms":
        return MeasureDetail(func, math.sqrt(max(_trapz(yw * yw, tw), 0.0) / (t1 - t0)), t0, t1)
    if func == "integ":
        return MeasureDetail(func, _trapz(yw, tw), t0, t1)
    if func in ("min", "max"):
        k = int(np.argmin(yw) if func == "min" else np.argmax(yw))
        return MeasureDetail(func, float(yw[k]), t0, t1, at=float(tw[k]))
    # pp: ngspice prints the FROM/TO as written (0 when left out)
    return MeasureDetail(func, float(np.max(yw) - np.min(yw)),
                         meas.frm if meas.frm is not None else 0.0,
                         meas.to if meas.to is not None else 0.0)


def check_signals(measures: list[Measure], result: Result) -> None:
    """Raise InputError (at the measure's line) for a measure that reads a signal ``result``
    does not have.  ``result`` may be a skeleton with the signal names a run will produce and
    a few dummy samples: this is the check a run makes before it starts, so that a misspelt
    probe does not fail after the whole simulation.  PARAM measures read no signals."""
    for meas in measures:
        if meas.func.lower() == "param":
            continue
        for text in (meas.expr, meas.when_lhs, meas.when_rhs):
            if text is not None:
                with np.errstate(all="ignore"):
                    _signal(result, text, meas)


def evaluate(measures: list[Measure], result: Result,
             params: Mapping[str, float] | None = None) -> MeasureValues:
    """Evaluate ``.meas tran`` requests; ``{name: value}`` in request order (nan = failed).

    PARAM measures see the values of the measures before them; ``params`` resolves names that
    the elaborator did not substitute (a :class:`Measure` built by hand)."""
    out = MeasureValues()
    for meas in measures:
        if meas.func.lower() == "param":
            d = evaluate_param(meas, out, result, params)
        else:
            d = evaluate_one(meas, result)
        out[meas.name] = d.value
        out.details[meas.name] = d
    return out


# ----------------------------------------------------------------------------- PARAM measures

ENERGY_TOTALS = ("supplied", "dissipated", "stored", "impact", "residual", "balance_error")
ENERGY_KINDS = ("supply", "loss", "store")
# A dotted name (``energy.loss.Xh.Xb_s``): the expression grammar has no dots in names, so such
# names are swapped for placeholders before parsing.
_DOTTED = re.compile(r"(?<![\w.])[A-Za-z_]\w*(?:\.[A-Za-z0-9_#$]+)+")


def _mask_dotted(text: str) -> tuple[str, dict[str, str]]:
    """``text`` with every dotted name replaced by a placeholder identifier of the same length
    when possible (so that error columns stay right), and the placeholder -> name map."""
    names: dict[str, str] = {}

    def sub(m: re.Match) -> str:
        word = m.group(0)
        ph = f"_{len(names)}_"
        ph = ph + "_" * max(0, len(word) - len(ph))
        names[ph.lower()] = word
        return ph
    return _DOTTED.sub(sub, text), names


def _energy_name(dotted: str, elements: Mapping[str, str] | None, meas_name: str,
                 loc: Loc | None) -> str:
    """Canonical spelling of an energy name, checked (``elements``: lower -> spelling)."""
    parts = dotted.split(".")
    what = ("energy.supplied, energy.dissipated, energy.stored, energy.impact, "
            "energy.residual, energy.balance_error, energy.supply.<element>, "
            "energy.loss.<element>, energy.store.<element>")
    if parts[0].lower() != "energy":
        raise InputError(f"measure {_q(meas_name)}: unknown name {_q(dotted)} in PARAM", loc,
                         "PARAM expressions combine earlier measures, .param values and "
                         "energy names: " + what)
    if len(parts) == 2 and parts[1].lower() in ENERGY_TOTALS:
        return f"energy.{parts[1].lower()}"
    if len(parts) >= 3 and parts[1].lower() in ENERGY_KINDS:
        el = ".".join(parts[2:])
        if elements is not None:
            if el.lower() not in elements:
                raise InputError(f"measure {_q(meas_name)}: {_q(dotted)} names no element of the "
                                 f"circuit ({_q(el)})", loc)
            el = elements[el.lower()]
        return f"energy.{parts[1].lower()}.{el}"
    raise InputError(f"measure {_q(meas_name)}: unknown energy name {_q(dotted)}", loc,
                     "one of " + what)


def param_expression(meas_name: str, text: str, loc: Loc | None,
                     measures: Mapping[str, str], params: Mapping[str, float],
                     elements: Mapping[str, str] | None = None) -> str:
    """Check the expression of ``.meas tran NAME PARAM='text'`` and return its canonical text:
    ``.param`` names replaced by their values (``repr``), names of earlier measures in lower
    case, energy names spelled canonically.

    ``measures``/``elements``: lower-case name -> spelling of the measures defined before this
    one and of the circuit's elements; ``params``: lower-case ``.param`` name -> SI value.
    A measure name hides a ``.param`` of the same name (ngspice stores measure results as
    parameters).  Probes (``v(out)``) are not allowed: measure them with AVG/FIND... first."""
    from ..netlist import expr as ex

    masked, dotted = _mask_dotted(text)
    tree = ex.parse_expr(masked, loc or Loc("<measure>", 1, 1), behavioural=True).tree

    def at(pos: int) -> Loc | None:
        return Loc(loc.file, loc.line, loc.col + pos) if loc else None

    def out(n) -> str:
        if isinstance(n, ex.Num):
            return repr(n.value) if n.value >= 0 else f"({n.value!r})"
        if isinstance(n, ex.Name):
            low = n.name.lower()
            if low in dotted:
                return _energy_name(dotted[low], elements, meas_name, at(n.pos))
            if low == meas_name.lower():
                raise InputError(f"measure {_q(meas_name)}: PARAM refers to itself", at(n.pos))
            if low in measures:
                return low
            if low in params:
                v = float(params[low])
                return repr(v) if v >= 0 else f"({v!r})"
            if low in ex.CONSTANTS:
                return low
            known = list(measures) + list(params)
            close = [k for k in known if k.startswith(low[:3])][:3] if len(low) >= 3 else []
            raise InputError(
                f"measure {_q(meas_name)}: unknown name {_q(n.name)} in PARAM={_q(text)}",
                at(n.pos),
                (f"did you mean {', '.join(close)}? " if close else "")
                + "PARAM expressions use measures defined above it, .param values, pi, e and "
                "energy names (energy.supplied, energy.loss.<element>...)")
        if isinstance(n, ex.Probe):
            raise InputError(
                f"measure {_q(meas_name)}: PARAM expressions take no signals "
                f"('{n.func}({','.join(n.args)})')", at(n.pos),
                f"measure the signal first (.meas tran x AVG {n.func}({','.join(n.args)})) "
                "and use its name")
        if isinstance(n, ex.Unary):
            return f"(-{out(n.x)})" if n.op == "-" else out(n.x)
        if isinstance(n, ex.Bin):
            return f"({out(n.a)} {n.op} {out(n.b)})"
        return f"{n.func}({', '.join(out(a) for a in n.args)})"

    return out(tree)


def _energy_value(name: str, result: Result) -> float:
    e = result.energy
    if e is None:
        raise ValueError("the run has no energy report")
    parts = name.split(".")
    if len(parts) == 2:
        if parts[1] == "balance_error":
            return float(e.relative_error)
        return float(getattr(e, parts[1]))
    kind, el = parts[1], ".".join(parts[2:]).lower()
    return float(sum(t.joules for t in e.terms if t.kind == kind and t.element.lower() == el))


class _ParamFailure(Exception):
    pass


def evaluate_param(meas: Measure, values: Mapping[str, float], result: Result,
                   params: Mapping[str, float] | None = None) -> MeasureDetail:
    """A PARAM measure: its expression (``meas.expr``, see :func:`param_expression`) on the
    values of the measures evaluated before it."""
    from ..netlist import expr as ex

    text = meas.expr or ""
    masked, dotted = _mask_dotted(text)
    loc = meas.loc or Loc("<measure>", 1, 1)
    try:
        tree = ex.parse_expr(masked, loc, behavioural=True).tree
    except InputError as e:
        raise InputError(f"measure {_q(meas.name)}: cannot read PARAM={_q(text)}: {e.message}",
                         meas.loc, e.hint) from None
    known = {k.lower(): float(v) for k, v in values.items()}
    extra = {k.lower(): float(v) for k, v in (params or {}).items()}

    def ev(n) -> float:
        if isinstance(n, ex.Num):
            return float(n.value)
        if isinstance(n, ex.Name):
            low = n.name.lower()
            if low in dotted:
                name = _energy_name(dotted[low], None, meas.name, meas.loc).lower()
                try:
                    return _energy_value(name, result)
                except ValueError as err:
                    raise _ParamFailure(f"{dotted[low]}: {err}") from None
            if low in known:
                v = known[low]
                if not math.isfinite(v):
                    raise _ParamFailure(f"uses the failed measure {_q(n.name)}")
                return v
            if low in extra:
                return extra[low]
            if low in ex.CONSTANTS:
                return float(ex.CONSTANTS[low])
            raise InputError(f"measure {_q(meas.name)}: unknown name {_q(n.name)} in PARAM "
                             f"(measures are known only after their definition)", meas.loc)
        if isinstance(n, ex.Probe):
            raise InputError(f"measure {_q(meas.name)}: PARAM expressions take no signals",
                             meas.loc)
        if isinstance(n, ex.Unary):
            return -ev(n.x) if n.op == "-" else ev(n.x)
        try:
            if isinstance(n, ex.Bin):
                a, b = ev(n.a), ev(n.b)
                if n.op == "+":
                    return a + b
                if n.op == "-":
                    return a - b
                if n.op == "*":
                    return a * b
                if n.op == "/":
                    if b == 0:
                        raise _ParamFailure(f"division by zero in {_q(text)}")
                    return a / b
                return math.pow(a, b)
            return float(ex.FUNCS[n.func][1](*(ev(a) for a in n.args)))
        except (ValueError, OverflowError, ZeroDivisionError):
            raise _ParamFailure(f"{_q(text)} is undefined or out of range for these "
                                "values") from None

    try:
        v = ev(tree)
    except _ParamFailure as f:
        return MeasureDetail("param", math.nan, failed=str(f))
    if not math.isfinite(v):
        return MeasureDetail("param", math.nan, failed=f"{_q(text)} is not finite ({v!r})")
    return MeasureDetail("param", v)


# ----------------------------------------------------------------------------- units

def _dim_of_unit(text: str | None):
    from ..units import parse_unit

    if text is None:
        return None
    if text in ("", "1"):
        return (0, 0, 0, 0, 0)
    u = parse_unit(text)
    return u.dim if u is not None and u.scale == 1.0 else None


_UNIT_NAMES = ("W", "J", "V", "A", "N", "ohm", "S", "F", "H", "C", "Wb", "m/s", "m", "rad/s",
               "s", "kg", "kg*m^2", "N*s", "m/s^2")


def _unit_text(dim, hints: list[str]) -> str | None:
    """A readable unit for a dimension: one of the probes' own units when it matches, else a
    named SI unit, else base units."""
    if dim is None:
        return None
    if dim == (0, 0, 0, 0, 0):
        return "1"
    for h in hints + list(_UNIT_NAMES):
        if _dim_of_unit(h) == dim:
            return h
    return None


def measure_units(measures: list[Measure], unit_of) -> dict[str, str | None]:
    """The unit of each measure's value (None when unknown), by name in request order.

    ``unit_of(probe)`` returns the unit text of a signal (``"V"``, ``"rad/s"``) or None.  AVG,
    RMS, MIN, MAX, PP and FIND keep the unit of what they measure, INTEG multiplies it by s,
    WHEN is in s; an expression of probes gets the dimension of its products and quotients
    (``v(p)*i(RL)`` is W); PARAM combines the units of the measures and energies it uses
    (``pdc/pin`` is 1); dimensionless is ``"1"``.  A number in an expression (a literal or a
    substituted ``.param``, whose unit is not known) makes the unit unknown, except as the
    factor of a term in a sum of probes (``v(a)-2*v(b)``); so does a dimension that is neither
    one of the probes' units nor a common SI unit (W, J, V, A, N, ...)."""
    from ..netlist import expr as ex

    units: dict[str, str | None] = {}
    units_low: dict[str, str | None] = {}
    dims: dict[str, tuple | None] = {}
    J = (1, 2, -2, 0, 0)

    def combine(tree, leaf) -> tuple | None:
        def d(n):
            if isinstance(n, ex.Num):
                return None     # a literal or a substituted .param: its unit is unknown
            if isinstance(n, (ex.Name, ex.Probe)):
                return leaf(n)
            if isinstance(n, ex.Unary):
                return d(n.x)
            if isinstance(n, ex.Bin):
                if n.op in ("^", "**"):
                    a = d(n.a)
                    if a is not None and isinstance(n.b, ex.Num) \
                            and float(n.b.value).is_integer():
                        return tuple(int(x * n.b.value) for x in a)
                    return None
                a, b = d(n.a), d(n.b)
                if a is None or b is None:
                    return None
                if n.op in "+-":
                    return a if a == b else None
                if n.op == "*":
                    return tuple(x + y for x, y in zip(a, b))
                return tuple(x - y for x, y in zip(a, b))
            args = [d(a) for a in n.args]
            if any(a is None for a in args):
                return None
            if n.func in ("abs", "floor", "ceil", "min", "max"):
                return args[0] if all(a == args[0] for a in args) else None
            if n.func == "sqrt":
                if all(x % 2 == 0 for x in args[0]):
                    return tuple(x // 2 for x in args[0])
                return None
            return (0, 0, 0, 0, 0) if all(a == (0, 0, 0, 0, 0) for a in args) else None
        return d(tree)

    def probe_dim(text: str, hints: list[str]):
        def leaf(n):
            if isinstance(n, ex.Probe):
                name = f"{n.func}({n.args[0]})"
            else:
                low = n.name.lower()
                if low in ("time", "t"):
                    return (0, 0, 1, 0, 0)
                if low in ex.CONSTANTS:
                    return (0, 0, 0, 0, 0)
                name = n.name
            u = unit_of(name)
            if u is not None:
                hints.append(u)
            return _dim_of_unit(u)
        terms = _probe_terms(text)
        if terms is not None:
            ds = set()
            for _, name in terms:
                if not name:
                    continue
                inner = name[name.find("(") + 1:-1] if "(" in name else None
                if inner is not None and inner.strip() == "0":
                    continue
                u = unit_of(name)
                if u is not None:
                    hints.append(u)
                ds.add(_dim_of_unit(u))
            return ds.pop() if len(ds) == 1 else None
        try:
            tree = ex.parse_expr(text, Loc("<measure>", 1, 1), behavioural=True).tree
        except InputError:
            return None
        return combine(tree, leaf)

    for m in measures:
        func = m.func.lower()
        hints: list[str] = []
        if func == "when":
            dim, hints = (0, 0, 1, 0, 0), ["s"]
        elif func == "param":
            masked, dotted = _mask_dotted(m.expr or "")

            def leaf(n, dotted=dotted):
                if isinstance(n, ex.Probe):
                    return None
                low = n.name.lower()
                if low in dotted:
                    hints.append("J")
                    if dotted[low].lower().endswith("balance_error"):
                        return (0, 0, 0, 0, 0)
                    return J
                if low in dims:
                    if units_low.get(low):
                        hints.append(units_low[low])
                    return dims[low]
                return (0, 0, 0, 0, 0)
            try:
                tree = ex.parse_expr(masked, Loc("<measure>", 1, 1), behavioural=True).tree
                dim = combine(tree, leaf)
            except InputError:
                dim = None
        else:
            dim = probe_dim(m.expr or "", hints) if m.expr else None
            if func == "integ" and dim is not None:
                dim = tuple(x + (1 if k == 2 else 0) for k, x in enumerate(dim))
                hints = [h for h in hints if _dim_of_unit(h) == dim]
        dims[m.name.lower()] = dim
        units[m.name] = units_low[m.name.lower()] = _unit_text(dim, hints)
    return units


# ----------------------------------------------------------------------------- output

def format_measure_line(name: str, func: str, value: float, frm: float | None = None,
                        to: float | None = None, at: float | None = None,
                        precision: int = 5) -> str:
    """One line as ngspice prints it in batch mode (``%-20s=  %e`` and the function's tail).

    AVG, PP: ``=  %e from=  %e to=  %e``; RMS, INTEG: ``=   %.5e from=  %.5e to=  %.5e``;
    MIN, MAX: ``=  %e at=  %e``; WHEN: ``=   %.5e``; FIND: ``=  %e``.  ``precision`` is
    ngspice's ``measure_precision`` (5 by default).
    """
    func = func.lower()
    p = precision
    head = f"{name:<20}="
    if func in ("rms", "integ"):
        return (f"{head}   {value:.{p}e} from=  {_z(frm):.{p}e} to=  {_z(to):.{p}e}")
    if func == "when":
        return f"{head}   {value:.{p}e}"
    if func in ("avg", "pp"):
        return f"{head}  {value:e} from=  {_z(frm):e} to=  {_z(to):e}"
    if func in ("min", "max"):
        return f"{head}  {value:e} at=  {_z(at):e}"
    return f"{head}  {value:e}"


def _z(x: float | None) -> float:
    return 0.0 if x is None else float(x)


def format_measures(values: dict[str, float], precision: int = 5,
                    include_failed: bool = True) -> str:
    """The measurement lines ngspice prints (one per measure, request order).

    ``values`` from :func:`evaluate` carries the function and window of each measure; a plain
    dict prints ``name = value`` only.  A failed measure prints ``name = failed (reason)`` (ngspice
    prints nothing on stdout for it and an error on stderr) unless ``include_failed`` is false.
    """
    details = getattr(values, "details", {})
    lines = []
    for name, v in values.items():
        d = details.get(name)
        if d is not None and d.failed:
            if include_failed:
                lines.append(f"{name:<20}=  failed ({d.failed})")
            continue
        if d is None:
            lines.append(f"{name:<20}=  {v:e}")
        else:
            lines.append(format_measure_line(name, d.func, v, d.frm, d.to, d.at, precision))
    return "\n".join(lines)


def write_json(values: dict[str, float], path: str | Path) -> None:
    """``{"name": value}``; a failed measure is ``null``.  When ``values`` comes from
    :func:`evaluate`, a ``"_failed"`` object maps failed names to their reason."""
    data: dict = {k: (None if v is None or not math.isfinite(float(v)) else float(v))
                  for k, v in values.items()}
    failures = getattr(values, "failures", {})
    if failures:
        data["_failed"] = dict(failures)
    from ..outputs import atomic_text   # temporary name + rename: never a truncated file
    atomic_text(path, json.dumps(data, indent=2) + "\n")
