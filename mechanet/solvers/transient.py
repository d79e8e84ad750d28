"""Switched-state transient solver.

Within a mode the DAE M*x' = f(x, t) is integrated with variable-step BDF (orders 1-2, as
SPICE's Gear method) and Newton on each step, with local-truncation-error control on the
differential unknowns.  Switched elements (ideal/switched diodes, one-way clutches, Coulomb
friction) have guards; when one changes sign within a step the crossing is located on the
step's interpolating polynomial, the step is redone to land on it, and the next mode is chosen by
trial: flip the triggering switches, take a tiny implicit-Euler step (which re-initialises the
algebraic unknowns consistently and turns an impulsive re-initialisation into the momentum-
conserving one), and flip any switch whose complementarity condition is then violated, until a
consistent mode is found (enumeration of the involved switches as a fallback).  Repeated
switching at one instant is reported as chatter/Zeno.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from itertools import product
from typing import Callable

import numpy as np

from ..errors import SimulationError, StructuralError
from .compile import Kernels
from .mna import System
from .kernels_common import encode_waveforms
from .kernels_common import sources as kernel_sources
from .waveforms import TooManyBreakpoints, breakpoints


def _quiet_fp(fn):
    """Run ``fn`` without numpy's floating-point warnings: the integrator tests every Newton
    update and every step for finiteness (a non-finite one is rejected, and a run that cannot
    go on ends with a SimulationError), so an overflow inside a trial evaluation is handled,
    not news for the user's terminal."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
            return fn(*args, **kwargs)
    return wrapper


@dataclass
class TranOptions:
    tstop: float
    tstep: float = 0.0
    tstart: float = 0.0
    tmax: float = 0.0
    uic: bool = False
    reltol: float = 1e-4
    abstol: float = 1e-9
    method: str = "gear"
    maxord: int = 2
    hmin: float = 0.0
    zeno_events: int = 200          # switchings of one element within zeno_window -> Zeno
    max_steps: int = 50_000_000
    # Periodic steady state (period > 0): run period after period from tstart until the last
    # two periods agree within periodic_tol (see periodic_residual), at least
    # max(2, periodic_keep) and at most periodic_max periods, and never past tstop.
    period: float = 0.0
    periodic_tol: float = 1e-3
    periodic_max: int = 50
    periodic_keep: int = 1


class _Sources:
    """Evaluates all source values and derivatives at t into one vector [u, du, ddu] (the same
    waveform routine the compiled kernels use)."""

    def __init__(self, system: System):
        self.sources = list(system.sources)
        self.wfs = [s.waveform for s in system.sources]
        self.ns = len(self.wfs)
        self.enc = encode_waveforms(self.wfs)

    def __call__(self, t: float) -> np.ndarray:
        u = np.zeros(3 * self.ns)
        kernel_sources(float(t), *self.enc, u)
        return u

    def dc(self) -> np.ndarray:
        """Values for .op: a source's DC value where it has one, else its value at t = 0."""
        u = self(0.0)
        for k, wf in enumerate(self.wfs):
            if wf.dc is not None and not wf.derivative:
                u[k] = wf.dc
        return u

    def breakpoints(self, tstop: float) -> list[float]:
        pts: set[float] = set()
        for src, wf in zip(self.sources, self.wfs):
            try:
                pts.update(breakpoints(wf, tstop))
            except TooManyBreakpoints as e:
                many = f"{e.count:.3g}" if np.isfinite(e.count) else "more than 1e308"
                raise SimulationError(
                    f"source {src.element}: its {wf.kind.upper()} has {many} corners "
                    f"before tstop = {tstop:.6g} s, each one a step: the run could not end "
                    f"(limit {e.limit:.3g}); shorten .tran or lengthen the period", 0.0)
        return sorted(pts)


class Stepper:
    """Numerical state shared by the transient and operating-point analyses."""

    def __init__(self, system: System, kernels: Kernels, params: np.ndarray,
                 reltol: float = 1e-4, abstol: float = 1e-9):
        self.sys = system
        self.k = kernels
        self.p = np.asarray(params, dtype=float)
        self.n = system.n
        self.nsw = len(system.switches)
        self.M = np.zeros((self.n, self.n))
        kernels.mass(self.p, self.M)
        self.diff = np.any(self.M != 0, axis=0)     # unknowns with a derivative
        self.src = _Sources(system)
        self.reltol = reltol
        self.abstol = abstol
        self.scale = np.zeros(self.n)               # running max |x| for relative tolerances
        self.f = np.zeros(self.n)
        self.J = np.zeros((self.n, self.n))
        self.swbuf = np.zeros((max(self.nsw, 1), 6))
        self.newton_iters = 0
        self.node_rows = np.array([i for i in system.node_index.values()], dtype=int)
        xpos = {sym: k for k, sym in enumerate(system.x)}
        self.sw_i = np.array([xpos[w.i] for w in system.switches], dtype=int)
        self.sw_diode = np.array([w.kind == "diode" for w in system.switches], dtype=bool)
        self._vscale = np.zeros(self.nsw)

    # -- residuals ----------------------------------------------------------------------------
    def weights(self, x: np.ndarray) -> np.ndarray:
        return 1.0 / (self.abstol + self.reltol * np.maximum(np.abs(x), self.scale))

    def solve_step(self, x0: np.ndarray, hist: np.ndarray, a0: float, t: float,
                   u: np.ndarray, s: np.ndarray, sig: np.ndarray, gmin: float = 0.0,
                   maxit: int = 30) -> tuple[np.ndarray, bool]:
        """Newton on M*(a0*x + hist) = f(x, t) (a0 = 0, hist = 0: algebraic solve)."""
        x = x0.copy()
        k = self.k
        Ma0 = self.M * a0
        w = self.weights(x0)
        for it in range(maxit):
            self.f[:] = 0.0
            self.J[:] = 0.0
            k.rhs(x, t, u, self.p, s, sig, self.f)
            k.jac(x, t, u, self.p, s, sig, self.J)
            G = self.M @ (a0 * x + hist) - self.f
            JG = Ma0 - self.J
            if gmin:
                G[self.node_rows] += gmin * x[self.node_rows]
                JG[self.node_rows, self.node_rows] += gmin
            if a0 == 0.0:
                # Operating point: kinematic integrators (angles) keep their initial value.
                for var, row in self.sys.integrators:
                    G[row] = x[var] - x0[var]
                    JG[row, :] = 0.0
                    JG[row, var] = 1.0
            self.newton_iters += 1
            try:
                dx = np.linalg.solve(JG, -G)
            except np.linalg.LinAlgError:
                return x, False
            if not np.all(np.isfinite(dx)):
                return x, False
            # Damp very large Newton updates (exponential junctions far from the solution).
            big = np.max(np.abs(dx) * w)
            if big > 1e12:
                dx *= 1e12 / big
            x += dx
            if np.max(np.abs(dx) * self.weights(x)) < 1e-2:
                return x, True
        return x, False

    def switch_values(self, x: np.ndarray, t: float, u: np.ndarray) -> np.ndarray:
        if self.nsw:
            self.k.sw(x, t, u, self.p, self.swbuf)
        return self.swbuf

    def guard_tol(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tolerances on each switch's across (v) and through (i) values."""
        iv = self.sw_i
        ti = 1e3 * self.abstol + 1e-7 * np.maximum(self.scale[iv], np.abs(x[iv]))
        tv = 1e3 * self.abstol + 1e-7 * self._vscale
        return tv, ti

    def guards(self, x: np.ndarray, t: float, u: np.ndarray, s: np.ndarray,
               sig: np.ndarray) -> np.ndarray:
        """One value per switch; negative = the current mode is violated."""
        sv = self.switch_values(x, t, u)
        g = np.empty(self.nsw)
        for k, w in enumerate(self.sys.switches):
            v, i, vf, ron, fc, fs = sv[k]
            if w.kind == "diode":
                g[k] = i if s[k] == 1 else (vf - v)
            else:
                if s[k] == 1:
                    g[k] = fs - abs(i)
                else:
                    g[k] = v * sig[k]
        return g


def _mode_text(kind: str, s: float, sig: float) -> str:
    if kind == "diode":
        return "on" if s == 1 else "off"
    return "stuck" if s == 1 else ("slip+" if sig > 0 else "slip-")


class Transient:
    """One transient run; ``run()`` returns (t, X, DX, modes, stats).

    With ``opts.period > 0`` the run stops at the first period boundary where the periodic
    steady state is reached (or at the limits); ``kept_index`` is then the index of the first
    point of the last ``periodic_keep`` periods, ``kept_impact`` the switching-impact energy
    accumulated before it and ``periodic`` the summary (period, periods, converged, residual,
    residuals, limit)."""

    CHUNK = 20000   # output points per buffer

    def __init__(self, system: System, kernels: Kernels, params: np.ndarray, opts: TranOptions,
                 x0: np.ndarray | None = None, progress: Callable[[float], None] | None = None):
        self.sys = system
        self.k = kernels
        self.opts = opts
        self.st = Stepper(system, kernels, params, opts.reltol, opts.abstol)
        self.progress = progress
        self.x0 = x0
        n = self.st.nsw
        self.s = np.zeros(n)
        self.sig = np.zeros(n)
        self.events: list[tuple[float, str, str, str]] = []
        self.impact = 0.0
        self.stats = np.zeros(4, dtype=np.int64)  # steps, rejected, newton its, newton failures
        self.wf = encode_waveforms([src.waveform for src in system.sources])
        self.lim = np.zeros((len(system.limiters), 3))
        kernels.limits(self.st.p, self.lim)
        self._f = np.zeros(self.st.n)
        self._J = np.zeros((self.st.n, self.st.n))
        self._w = np.zeros(self.st.n)
        self._u = np.zeros(3 * len(system.sources))
        self._g = np.zeros(max(n, 1))
        self._swbuf = np.zeros((max(n, 1), 6))
        self.kept_index = 0
        self.kept_impact = 0.0
        self.periodic: dict | None = None

    # -- kernels ------------------------------------------------------------------------------
    def _src(self, t: float) -> np.ndarray:
        u = np.zeros(3 * len(self.sys.sources))
        self.k.sources(t, *self.wf, u)
        return u

    def _bad(self, x, t, u, s, sig) -> list[int]:
        st = self.st
        if not st.nsw:
            return []
        self.k.margins(x, t, u, st.p, s, sig, st.sw_i, st.sw_diode, st.scale, st._vscale,
                       st.abstol, self._swbuf, self._g)
        return [int(k) for k in np.flatnonzero(self._g[:st.nsw] < 0.0)]

    def _inconsistent(self, x0, t0, x1, t1, u1, s, sig) -> list[int]:
        """Switches whose mode is violated at x1, or which sit on their boundary at x0 and move
        out of their mode during the trial step (the derivative condition of the
        complementarity problem: a slipping friction must accelerate in its direction, a diode
        just turned on must carry growing current)."""
        bad = set(self._bad(x1, t1, u1, s, sig))
        st = self.st
        g0 = st.guards(x0, t0, self._src(t0), s, sig)
        g1 = st.guards(x1, t1, u1, s, sig)
        tv, ti = st.guard_tol(x0)
        for k, w in enumerate(self.sys.switches):
            current_guard = (w.kind == "diode" and s[k] == 1) or (w.kind != "diode" and s[k] == 1)
            tol = ti[k] if current_guard else tv[k]
            if g0[k] <= tol and g1[k] < g0[k] - 1e-9 * tol:
                bad.add(k)
        return sorted(bad)

    def _trial(self, x, t, s, sig, h):
        """Try a mode: two tiny implicit-Euler steps.  The first re-initialises (it carries any
        impulse that makes the state consistent with the mode, e.g. the sub-tolerance velocity
        mismatch of a clutch that just locked); the second gives the mode's regular algebraic
        values, on which its consistency is judged.  Returns (x, converged, violated)."""
        x1, ok, _ = self._tiny_step(x, t, s, sig, h)
        if not ok:
            return x1, False, []
        x2, ok, u2 = self._tiny_step(x1, t + h, s, sig, h)
        if not ok:
            return x2, False, []
        bad = self._inconsistent(x1, t + h, x2, t + 2 * h, u2, s, sig)
        # Friction cannot stick by an impulse: a finite fs cannot stop a real relative
        # velocity instantly (only a tolerance-level mismatch at a located crossing is
        # absorbed).  An ideal clutch can: it is a rigid lock.
        st = self.st
        sv = st.switch_values(x, t, self._src(t))
        tv, _ = st.guard_tol(x)
        for k, w in enumerate(self.sys.switches):
            if w.kind == "friction" and s[k] == 1 and abs(sv[k, 0]) > 10 * tv[k]:
                bad = sorted(set(bad) | {k})
        return x2, True, bad

    def _tiny_step(self, x, t, s, sig, h):
        st = self.st
        u = self._src(t + h)
        x1 = x.copy()
        ok = self.k.newton(x1, -x / h, 1.0 / h, t + h, u, st.p, s, sig, st.M, st.scale,
                           st.reltol, st.abstol, self._f, self._J, self._w, self.lim, 30,
                           self.stats)
        self.last_dx = (x1 - x) / h
        return x1, ok, u

    # -- mode selection -----------------------------------------------------------------------
    def _flip(self, k, x, t, u, s, sig) -> None:
        w = self.sys.switches[k]
        if w.kind == "diode":
            s[k] = 1 - s[k]
            return
        if w.driven:    # imposed relative velocity reversed: slip the other way
            s[k], sig[k] = 0.0, -sig[k] if sig[k] != 0 else 1.0
            return
        sv = self.st.switch_values(x, t, u)
        v, i = sv[k, 0], sv[k, 1]
        tv, _ = self.st.guard_tol(x)
        if s[k] == 1:   # stuck -> slip: with the relative velocity, or where the system pushes
            s[k] = 0
            if abs(v) > 10 * tv[k]:
                sig[k] = 1.0 if v > 0 else -1.0
            else:
                sig[k] = 1.0 if i > 0 else -1.0
        else:           # slipping and the relative velocity reversed -> stick
            s[k] = 1
            sig[k] = 0.0

    def select_mode(self, x, t, triggered: list[int]):
        """Choose a consistent mode at time t from state x; returns (x_new, t_new).  The
        trial steps that judge a mode have a tiny length; when no mode passes at the default
        length, 10x longer and 10x shorter trials are tried before giving up (a fast internal
        transient, such as a converter's inductor current settling after its blocking diode
        turns on, can make the derivative test fail at one trial length only)."""
        err = None
        for scale in (1.0, 10.0, 0.1):
            try:
                return self._select_mode(x, t, triggered, self._h_tiny * scale)
            except SimulationError as e:
                err = err or e
        raise err

    def _select_mode(self, x, t, triggered: list[int], h: float):
        s, sig = self.s.copy(), self.sig.copy()
        u = self._src(t)
        for k in triggered:
            self._flip(k, x, t, u, s, sig)
        seen = {(tuple(s), tuple(sig))}
        involved = set(triggered)
        for _ in range(4 * max(self.st.nsw, 1)):
            x1, ok, viol = self._trial(x, t, s, sig, h)
            if not ok:
                break
            if not viol:
                return self._commit(s, sig, x1, t, 2 * h)
            u1 = self._src(t + 2 * h)
            for k in viol:
                self._flip(k, x1, t + 2 * h, u1, s, sig)
                involved.add(k)
            key = (tuple(s), tuple(sig))
            if key in seen:
                break
            seen.add(key)
        # Enumerate the modes of the involved switches (bounded), keep a consistent one.
        inv = sorted(involved)
        if len(inv) <= 10:
            choices = []
            for k in inv:
                if self.sys.switches[k].kind == "diode":
                    choices.append(((1.0, 0.0), (0.0, 0.0)))
                elif self.sys.switches[k].driven:
                    choices.append(((0.0, 1.0), (0.0, -1.0)))
                else:
                    choices.append(((1.0, 0.0), (0.0, 1.0), (0.0, -1.0)))
            fallback = None
            diodes_only = all(self.sys.switches[k].kind == "diode" for k in inv)
            for combo in product(*choices):
                s2, sig2 = self.s.copy(), self.sig.copy()
                for k, (a, b) in zip(inv, combo):
                    s2[k], sig2[k] = a, b
                x1, ok, viol = self._trial(x, t, s2, sig2, h)
                if ok and not viol:
                    return self._commit(s2, sig2, x1, t, 2 * h)
                if ok and fallback is None and diodes_only and not self._bad(
                        x1, t + 2 * h, self._src(t + 2 * h), s2, sig2):
                    fallback = (s2, sig2, x1)
            if fallback is not None:
                # No mode passes the derivative test but one satisfies every algebraic
                # condition: a sliding configuration of diodes (a phase current held at zero
                # by a floating neutral, each diode of the phase wanting to switch back).  Take
                # it; the next event moves on from there.  (Friction is never relaxed so:
                # fs < fc under a push between them must stop the run.)
                return self._commit(*fallback, t, 2 * h)
        names = ", ".join(self.sys.switches[k].name for k in inv)
        raise SimulationError(f"no consistent mode for switched elements {names}", t)

    def _commit(self, s, sig, x1, t, h):
        for k, w in enumerate(self.sys.switches):
            if s[k] != self.s[k] or sig[k] != self.sig[k]:
                self.events.append((t, w.name, _mode_text(w.kind, self.s[k], self.sig[k]),
                                    _mode_text(w.kind, s[k], sig[k])))
        self.s[:], self.sig[:] = s, sig
        return x1, t + h

    # -- initial state ------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        st = self.st
        x = np.zeros(st.n) if self.x0 is None else self.x0.copy()
        # Initial modes: diodes off, friction stuck (the consistent choice at rest); friction
        # driven by sources slips (the mode selection corrects its direction).
        for k, w in enumerate(self.sys.switches):
            self.s[k] = 0.0 if w.kind == "diode" or w.driven else 1.0
            self.sig[k] = 1.0 if w.driven else 0.0
        u = st.src(self.opts.tstart)
        # The pencil check comes first: a singular system would otherwise surface as an
        # operating point that "does not converge".
        check_regular(st, x, self.opts.tstart, self.s, self.sig)
        if not self.opts.uic and self.x0 is None:
            x = operating_point_state(st, self.opts.tstart, u, self.s, self.sig)
        return x

    def _update_vscale(self, x, t):
        st = self.st
        if st.nsw:
            sv = st.switch_values(x, t, st.src(t))
            node_scale = np.max(st.scale[st.node_rows]) if len(st.node_rows) else 0.0
            st._vscale = np.maximum(np.maximum(st._vscale, np.abs(sv[:st.nsw, 0])), node_scale)

    def _period_residual(self, T, X, DX, marks, t0, period) -> float:
        """Residual of the period just completed against the one before (see
        periodic_residual); T, X, DX are the segment lists of run()."""
        n = len(marks) - 1

        def one(k):     # period k (1-based), from the last point before it
            a, b = marks[k - 1], marks[k]
            tt = np.concatenate([T[a - 1][-1:]] + T[a:b])
            xx = np.concatenate([X[a - 1][-1:]] + X[a:b])
            d0 = DX[a - 1]      # None for the initial point: the first step's derivative
            d0 = d0[-1:] if d0 is not None else (DX[a][:1] if b > a else np.zeros_like(xx[:1]))
            return tt - (t0 + (k - 1) * period), xx, np.concatenate([d0] + DX[a:b])

        st = self.st
        rows = np.flatnonzero(st.diff)
        kinematic = {var for var, _ in self.sys.integrators}
        shift = np.array([int(i) in kinematic for i in rows], dtype=bool)
        return periodic_residual(*one(n - 1), *one(n), rows, self.opts.periodic_tol,
                                 st.abstol, shift)

    def _stored(self, x, t) -> float:
        fn = getattr(self, "stored_fn", None)
        return 0.0 if fn is None else fn(x, t)

    # -- main loop ----------------------------------------------------------------------------
    def _check_step_limits(self, t0: float, tstop: float, hmax: float) -> None:
        """Refuse before stepping a maximum step that cannot reach tstop: one below the float
        resolution of t (time would never advance) or one that needs more than max_steps
        steps (the run would end only at that limit, after hours)."""
        o = self.opts
        res = float(np.spacing(max(abs(t0), abs(tstop))))
        if hmax <= 4 * res:
            raise SimulationError(
                f"maximum step {hmax:.3g} s is below the float resolution of the time near "
                f"t = {tstop:.6g} s ({res:.3g} s): time cannot advance; raise tmax", t0)
        need = (tstop - t0) / hmax
        if need > o.max_steps:
            raise SimulationError(
                f"maximum step {hmax:.3g} s needs {need:.3g} steps for the {tstop - t0:.6g} s "
                f"run, more than the limit of {o.max_steps:.3g} steps; raise tmax", t0)

    @_quiet_fp
    def run(self):
        o = self.opts
        st = self.st
        t0, tstop = o.tstart, o.tstop
        if not tstop - t0 > 0:
            raise SimulationError("tstop must be greater than tstart")
        period = float(o.period) if o.period else 0.0
        if period > 0:
            # Whole periods only: the run ends on a period boundary, by tstop at the latest.
            nfit = int(np.floor((tstop - t0) / period + 1e-9))
            nper_max = max(1, min(int(o.periodic_max), nfit))
            tstop = t0 + nper_max * period
        span = tstop - t0
        hmax = o.tmax if o.tmax > 0 else min(span, period or span) / 50.0
        hmin = o.hmin if o.hmin > 0 else span * 1e-14
        self._check_step_limits(t0, tstop, hmax)
        self._h_tiny = max(span * 1e-10, 1e-13)
        bps = np.array([b for b in st.src.breakpoints(tstop) if b > t0] or [2 * tstop + 1.0])
        x = self.initial_state()
        st.scale = np.abs(x)
        T, X, DX = [np.array([t0])], [x[None, :].copy()], [None]
        t = t0
        if st.nsw:
            # Make the algebraic unknowns consistent first in the mode that constrains nothing
            # (diodes blocking, friction slipping with zero force), so that the mode selection
            # sees the real relative velocities (a .ic/uic start may leave source-driven nodes
            # at 0).
            e_before = self._stored(x, t)
            if self.opts.uic or self.x0 is not None:
                free = np.zeros(st.nsw)
                x_free, ok, _ = self._tiny_step(x, t, free, free, self._h_tiny)
                if ok:
                    x = x_free
                    t = t + self._h_tiny
            x, t = self.select_mode(x, t, self._bad(x, t, self._src(t), self.s, self.sig))
            self.impact += e_before - self._stored(x, t)
            T.append(np.array([t]))
            X.append(x[None, :].copy())
            DX.append(self.last_dx[None, :].copy())
        self._update_vscale(x, t)
        h0 = min(hmax, span * 1e-6 if o.tstep <= 0 else o.tstep * 1e-2)
        state = np.array([t, h0, 0.0, 1.0, hmax, hmin, self._h_tiny, 0.0, 0.0])
        xp = x.copy()
        bufT = np.zeros(self.CHUNK)
        bufX = np.zeros((self.CHUNK, st.n))
        bufD = np.zeros((self.CHUNK, st.n))
        recent = deque(maxlen=o.zeno_events)
        nchunks = 50 if self.progress else 1
        t_goal = t0 + span / nchunks
        mode_log = []
        # Periodic runs: segment count of T at each period boundary (period k is
        # T[marks[k-1]:marks[k]] after the last point of T[marks[k-1] - 1]), the impact energy
        # there, and the residual of each period against the one before.
        next_bd = t0 + period if period > 0 else np.inf
        marks, impacts, residuals = [1], [0.0], []
        limit = ""
        while True:
            state[7] = 0
            code = self.k.advance(x, xp, state, min(t_goal, tstop, next_bd), st.p, self.s,
                                  self.sig,
                                  st.M, st.diff, st.scale, st._vscale, st.reltol, st.abstol,
                                  *self.wf, bps, st.sw_i, st.sw_diode, self.lim, bufT, bufX,
                                  bufD, self.stats)
            nrec = int(state[7])
            if nrec:
                T.append(bufT[:nrec].copy())
                X.append(bufX[:nrec].copy())
                DX.append(bufD[:nrec].copy())
                mode_log.append((self.s.copy(), nrec))
            t = state[0]
            if self.stats[0] + self.stats[1] > o.max_steps:
                raise SimulationError(f"more than {o.max_steps} steps", t)
            if code == 3:
                raise SimulationError("time step too small", t)
            if code == 4:
                raise SimulationError("Newton iteration did not converge", t)
            if code == 5:
                raise SimulationError(
                    f"time cannot advance: the step {state[1]:.3g} s is below the float "
                    f"resolution of t ({np.spacing(t):.3g} s)", t)
            if code == 1:
                trig = self._bad(x, t, self._src(t), self.s, self.sig)
                e_before = self._stored(x, t)
                x_new, t_new = self.select_mode(x, t, trig)
                self.impact += e_before - self._stored(x_new, t_new)
                x[:] = x_new
                T.append(np.array([t_new]))
                X.append(x[None, :].copy())
                DX.append(self.last_dx[None, :].copy())
                mode_log.append((self.s.copy(), 1))
                for _ in trig:
                    recent.append(t_new)
                if len(recent) == recent.maxlen and recent[-1] - recent[0] < max(
                        1e-9 * span, 100 * self._h_tiny):
                    names = sorted({e[1] for e in self.events[-len(recent):]})
                    raise SimulationError(
                        f"Zeno/chatter: {len(recent)} switchings within "
                        f"{recent[-1] - recent[0]:.3g} s (elements {', '.join(names)})", t)
                state[0] = t_new
                state[1] = max(min(state[1], hmax) * 0.5, 10 * self._h_tiny)
                state[2] = 0.0
                state[3] = 1.0
                self._update_vscale(x, t_new)
                continue
            if code == 0:
                if t >= next_bd - hmin:
                    nper = len(marks)
                    marks.append(len(T))
                    impacts.append(self.impact)
                    if nper >= 2:
                        residuals.append(self._period_residual(T, X, DX, marks, t0, period))
                    need = max(2, int(o.periodic_keep))
                    if nper >= need and residuals[-1] <= o.periodic_tol:
                        limit = "converged"
                        break
                    if nper >= nper_max:
                        limit = "periodic_max" if nper_max == int(o.periodic_max) else "tstop"
                        break
                    next_bd = t0 + (nper + 1) * period
                    if t < t_goal - hmin:
                        continue
                if t >= tstop - hmin:
                    break
                if self.progress:
                    self.progress((t - t0) / span)
                t_goal = min(t_goal + span / nchunks, tstop)
        if DX[0] is None:
            DX[0] = DX[1][:1] if len(DX) > 1 else np.zeros((1, st.n))
        Tarr = np.concatenate(T)
        Xarr = np.concatenate(X).T
        DXarr = np.concatenate(DX).T
        if period > 0:
            nper = len(marks) - 1
            first = max(nper - int(o.periodic_keep), 0)
            self.kept_index = sum(len(a) for a in T[:marks[first]]) - 1
            self.kept_impact = impacts[first]
            self.periodic = {"period": period, "periods": nper,
                             "converged": limit == "converged",
                             "residual": residuals[-1] if residuals else float("inf"),
                             "tol": float(o.periodic_tol), "residuals": residuals,
                             "limit": limit}
        stats = {"steps": int(self.stats[0]), "rejected": int(self.stats[1]),
                 "events": len(self.events), "newton": int(self.stats[2]),
                 "newton_failures": int(self.stats[3])}
        return Tarr, Xarr, DXarr, mode_log, stats


def periodic_residual(pa, xa, dxa, pb, xb, dxb, rows, tol: float, abstol: float,
                      shift=None) -> float:
    """Largest difference between two periods of a waveform, each differential unknown
    normalised by its own scale: max over i in rows and phase p of
    |xb_i(p) - xa_i(p)| / (S_i + abstol / tol), S_i = max |x_i| over both periods.  So
    residual <= tol means every unknown repeats within tol * S_i + abstol.  Where ``shift``
    (one flag per row) is set, the unknown is a kinematic integral (rotor angle, position)
    and is compared by its change from the period's first point: a rotor turning steadily
    repeats its angle only modulo a revolution, and its rate is what must repeat.

    pa, pb: phases (time minus the period's start) of each period's points, xa/xb and
    dxa/dxb: values and derivatives there (points x unknowns).  Both waveforms are evaluated on
    the union of their phase grids by cubic Hermite interpolation (values and the integrator's
    derivatives), whose error is far below the tolerances (linear interpolation would add
    (h*omega)^2/8, 2e-3 at 50 steps per period)."""
    if rows.size == 0 or len(pa) < 2 or len(pb) < 2:
        return 0.0
    lo, hi = max(pa[0], pb[0]), min(pa[-1], pb[-1])
    grid = np.union1d(pa, pb)
    grid = grid[(grid >= lo) & (grid <= hi)]
    xa, xb = xa[:, rows], xb[:, rows]
    if shift is not None and np.any(shift):
        xa = xa - np.where(shift, xa[0], 0.0)
        xb = xb - np.where(shift, xb[0], 0.0)
    ya = _hermite(pa, xa, dxa[:, rows], grid)
    yb = _hermite(pb, xb, dxb[:, rows], grid)
    scale = np.maximum(np.max(np.abs(xa), axis=0), np.max(np.abs(xb), axis=0))
    diff = np.max(np.abs(yb - ya), axis=0)
    return float(np.max(diff / (scale + abstol / tol)))


def _hermite(t, x, dx, q):
    """Cubic Hermite interpolation of x (points x columns, derivatives dx) at times q."""
    i = np.clip(np.searchsorted(t, q, side="right") - 1, 0, len(t) - 2)
    h = t[i + 1] - t[i]
    s = np.where(h > 0, (q - t[i]) / np.where(h > 0, h, 1.0), 0.0)[:, None]
    h = h[:, None]
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * x[i] + (s3 - 2 * s2 + s) * h * dx[i]
            + (3 * s2 - 2 * s3) * x[i + 1] + (s3 - s2) * h * dx[i + 1])


@_quiet_fp
def operating_point_state(st: Stepper, t: float, u: np.ndarray, s: np.ndarray,
                          sig: np.ndarray) -> np.ndarray:
    """Solve f(x) = 0 (capacitors open, inductors shorted) choosing switch modes by iteration
    from the given ones; if that fails, by enumerating the modes of all switches (up to 8).
    ``s``/``sig`` are updated to the modes found."""
    try:
        return _op_iterate(st, t, u, s, sig)
    except SimulationError:
        if not 0 < st.nsw <= 8:
            raise
    choices = [((0.0, 0.0), (1.0, 0.0)) if w.kind == "diode" else
               ((1.0, 0.0), (0.0, 1.0), (0.0, -1.0)) for w in st.sys.switches]
    for combo in product(*choices):
        s2 = np.array([c[0] for c in combo])
        sig2 = np.array([c[1] for c in combo])
        x, ok = st.solve_step(np.zeros(st.n), np.zeros(st.n), 0.0, t, u, s2, sig2, maxit=200)
        if not ok:
            x, ok = _op_homotopy(st, t, u, s2, sig2)
        if ok and not _op_violations(st, x, t, u, s2, sig2):
            s[:], sig[:] = s2, sig2
            return x
    names = ", ".join(w.name for w in st.sys.switches)
    raise SimulationError(f"operating point: no consistent mode for switched elements {names}", t)


def _op_violations(st: Stepper, x, t, u, s, sig) -> list[int]:
    sv = st.switch_values(x, t, u)
    out = []
    for k, w in enumerate(st.sys.switches):
        v, i, vf, ron, fc, fs = sv[k]
        tol = 1e-9 * (1 + abs(i) + abs(v))
        if w.kind == "diode":
            bad = (s[k] == 1 and i < -tol) or (s[k] == 0 and v - vf > tol)
        else:
            bad = (s[k] == 1 and abs(i) > fs + tol) or (s[k] == 0 and v * sig[k] < -tol)
        if bad:
            out.append(k)
    return out


def _op_iterate(st: Stepper, t: float, u: np.ndarray, s: np.ndarray,
                sig: np.ndarray) -> np.ndarray:
    x = np.zeros(st.n)
    seen = set()
    for _ in range(8 * max(st.nsw, 1) + 2):
        xs, ok = st.solve_step(x, np.zeros(st.n), 0.0, t, u, s, sig, gmin=0.0, maxit=200)
        if not ok:
            xs, ok = _op_homotopy(st, t, u, s, sig)
            if not ok:
                raise SimulationError("operating point: Newton did not converge (gmin and "
                                      "source stepping failed); try .tran ... uic", t)
        x = xs
        st.scale = np.maximum(st.scale, np.abs(x))
        if not st.nsw:
            return x
        sv = st.switch_values(x, t, u)
        changed = False
        for k, w in enumerate(st.sys.switches):
            v, i, vf, ron, fc, fs = sv[k]
            tol = 1e-9 * (1 + abs(i) + abs(v))
            if w.kind == "diode":
                if s[k] == 1 and i < -tol:
                    s[k] = 0
                    changed = True
                elif s[k] == 0 and v - vf > tol:
                    s[k] = 1
                    changed = True
            else:
                if s[k] == 1 and abs(i) > fs + tol:
                    s[k], sig[k] = 0, (1.0 if i > 0 else -1.0)
                    changed = True
                elif s[k] == 0 and v * sig[k] < -tol:
                    s[k], sig[k] = 1, 0.0
                    changed = True
        key = (tuple(s), tuple(sig))
        if not changed:
            return x
        if key in seen:
            break
        seen.add(key)
    names = ", ".join(w.name for w in st.sys.switches)
    raise SimulationError(f"operating point: no consistent mode for switched elements {names} "
                          "(they chatter between modes)", t)


def _op_homotopy(st: Stepper, t, u, s, sig):
    """gmin stepping, then source stepping (sources ramped from 0), as SPICE does."""
    zero = np.zeros(st.n)
    x = np.zeros(st.n)
    ok = False
    # A node with no DC path (a free mass, a shaft with only an inertia) keeps the last gmin
    # (1e-12), as SPICE's GMIN: its across variable is then 0 at the operating point.
    for g in (1e-2, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12):
        x_new, ok = st.solve_step(x, zero, 0.0, t, u, s, sig, gmin=g, maxit=200)
        if not ok:
            break
        x = x_new
    if ok:
        x_new, ok0 = st.solve_step(x, zero, 0.0, t, u, s, sig, gmin=0.0, maxit=50)
        return (x_new if ok0 else x), True
    x = np.zeros(st.n)
    for lam in np.linspace(0.0, 1.0, 41):
        x_new, ok = st.solve_step(x, zero, 0.0, t, u * lam, s, sig, gmin=1e-12, maxit=200)
        if not ok:
            return x, False
        x = x_new
    x_new, ok = st.solve_step(x, zero, 0.0, t, u, s, sig, gmin=0.0, maxit=200)
    return (x_new, True) if ok else (x, True)


def check_regular(st: Stepper, x: np.ndarray, t: float, s, sig) -> None:
    """Raise StructuralError if the DAE's matrix pencil is singular (no unique solution) in
    the given mode and also in the mode that constrains nothing (diodes blocking, friction
    slipping): a structural singularity is singular in every mode, while a single mode may be
    singular legitimately (friction stuck on a node whose velocity a source imposes)."""
    names = _singular_unknowns(st, x, t, s, sig)
    if names is None:
        return
    free = np.zeros(len(s))
    if len(s) and _singular_unknowns(st, x, t, free, free) is None:
        return
    raise StructuralError(
        "singular system: the unknowns " + ", ".join(names) + " are not determined",
        _unknown_loc(st.sys, names), "look for a node only connected through sources or "
        "switches, or a transformer side with no reference")


def check_solvable(system: System, kernels: Kernels, params: np.ndarray,
                   t: float = 0.0) -> None:
    """The regularity check a transient run makes first (``check_regular`` in the initial
    modes, at zero initial values), for ``mechanet check``: a netlist that check accepts is
    not refused as singular when it runs."""
    st = Stepper(system, kernels, params)
    s = np.array([0.0 if w.kind == "diode" or w.driven else 1.0 for w in system.switches])
    sig = np.array([1.0 if w.driven else 0.0 for w in system.switches])
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        check_regular(st, np.zeros(st.n), t, s, sig)


def _unknown_loc(system: System, names: list[str]):
    """The netlist location of the first element among the unknowns ``names`` (an element's
    own unknown 'V1.i', or an element on node 'v(n)'), for the singular-system message."""
    elements = system.circuit.elements
    by_lower = {k.lower(): el for k, el in elements.items()}
    for name in names:
        el = by_lower.get(name.split(".")[0].lower()) if "." in name else None
        if el is not None and getattr(el, "loc", None) is not None:
            return el.loc
    for name in names:
        if "(" in name and name.endswith(")"):
            node = name[name.index("(") + 1:-1]
            for el in elements.values():
                if node in el.nodes and getattr(el, "loc", None) is not None:
                    return el.loc
    return None


def _equilibrate(A: np.ndarray, sweeps: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """``A`` scaled by diagonal row and column factors (powers of 2, so exact) until every row
    and column has its largest entry near 1.  Rank and structural singularity are invariant
    under such scaling; ill-scaled but valid values (a 1e10 F capacitor behind 1 kohm) are not
    mistaken for a singular pencil.  Returns the scaled matrix and the column factors
    (a null vector v of the scaled matrix is col * v in the original unknowns)."""
    A = A.copy()
    col = np.ones(A.shape[1])
    for _ in range(sweeps):
        r = np.max(np.abs(A), axis=1)
        r[r == 0] = 1.0
        A /= np.exp2(np.round(np.log2(r)))[:, None]
        c = np.max(np.abs(A), axis=0)
        c[c == 0] = 1.0
        f = np.exp2(np.round(np.log2(c)))
        A /= f[None, :]
        col /= f
    return A, col


def _singular_unknowns(st: Stepper, x: np.ndarray, t: float, s, sig) -> list[str] | None:
    """The unknowns spanning the pencil's null space, or None if it is regular."""
    u = st.src(t)
    st.f[:] = 0
    st.J[:] = 0
    st.k.rhs(x, t, u, st.p, s, sig, st.f)
    st.k.jac(x, t, u, st.p, s, sig, st.J)
    bad = ~(np.isfinite(st.f) & np.all(np.isfinite(st.J), axis=1))
    if bad.any():
        raise SimulationError("the equations are not finite at the initial state (rows of "
                              + ", ".join(st.sys.names[i] for i in np.flatnonzero(bad)[:4])
                              + "): a division by zero or a log of a non-positive value "
                              "at zero initial values?", t)
    rng = np.random.default_rng(0)
    a = 10 ** rng.uniform(-2, 6)
    A, col = _equilibrate(a * st.M - st.J)
    sv = np.linalg.svd(A, compute_uv=True)
    smax = sv[1][0] if sv[1].size else 1.0
    if sv[1].size and sv[1][-1] < 1e-13 * smax:
        null = col * sv[2][-1]
        null /= np.max(np.abs(null))
        idx = np.argsort(-np.abs(null))[:4]
        return [st.sys.names[i] for i in idx if abs(null[i]) > 1e-3]
    return None
