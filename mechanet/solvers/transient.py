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

import time as _time
from collections import deque
from dataclasses import dataclass
from itertools import product
from typing import Callable

import numpy as np

from ..errors import SimulationError, StructuralError
from .compile import Kernels
from .mna import System
from .waveforms import breakpoints, dc_value, value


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


class _Sources:
    """Evaluates all source values and derivatives at t into one vector [u, du, ddu]."""

    def __init__(self, system: System):
        self.wfs = [s.waveform for s in system.sources]
        self.ns = len(self.wfs)
        self.buf = np.zeros(3 * self.ns)

    def __call__(self, t: float) -> np.ndarray:
        u = np.empty(3 * self.ns)
        for k, wf in enumerate(self.wfs):
            u[k] = value(wf, t, 0)
            u[self.ns + k] = value(wf, t, 1)
            u[2 * self.ns + k] = value(wf, t, 2)
        return u

    def dc(self) -> np.ndarray:
        u = np.zeros(3 * self.ns)
        for k, wf in enumerate(self.wfs):
            u[k] = dc_value(wf) if not wf.derivative else value(wf, 0.0, 0)
        return u

    def breakpoints(self, tstop: float) -> list[float]:
        pts: set[float] = set()
        for wf in self.wfs:
            pts.update(breakpoints(wf, tstop))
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
        tv = np.empty(self.nsw)
        ti = np.empty(self.nsw)
        for k, w in enumerate(self.sys.switches):
            iv = self.sys.x.index(w.i)
            ti[k] = 1e3 * self.abstol + 1e-7 * max(self.scale[iv], abs(x[iv]))
            tv[k] = 1e3 * self.abstol + 1e-7 * self._vscale[k]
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
    """One transient run; ``run()`` returns (t, X, modes, events, stats)."""

    def __init__(self, system: System, kernels: Kernels, params: np.ndarray, opts: TranOptions,
                 x0: np.ndarray | None = None, progress: Callable[[float], None] | None = None):
        self.sys = system
        self.opts = opts
        self.st = Stepper(system, kernels, params, opts.reltol, opts.abstol)
        self.progress = progress
        self.x0 = x0
        n = self.st.nsw
        self.s = np.zeros(n)
        self.sig = np.zeros(n)
        self.st._vscale = np.zeros(n)
        self.events: list[tuple[float, str, str, str]] = []
        self.impact = 0.0

    # -- mode selection -----------------------------------------------------------------------
    def _violations(self, x, t, u, s, sig) -> list[int]:
        st = self.st
        sv = st.switch_values(x, t, u)
        tv, ti = st.guard_tol(x)
        out = []
        for k, w in enumerate(self.sys.switches):
            v, i, vf, ron, fc, fs = sv[k]
            if w.kind == "diode":
                bad = (i < -ti[k]) if s[k] == 1 else (v - vf > tv[k])
            else:
                bad = (abs(i) > fs + ti[k]) if s[k] == 1 else (v * sig[k] < -tv[k])
            if bad:
                out.append(k)
        return out

    def _flip(self, k, x, t, u, s, sig) -> None:
        w = self.sys.switches[k]
        if w.kind == "diode":
            s[k] = 1 - s[k]
            return
        sv = self.st.switch_values(x, t, u)
        v, i = sv[k, 0], sv[k, 1]
        if s[k] == 1:   # stuck -> slip in the direction the rest of the circuit pushes
            s[k] = 0
            sig[k] = 1.0 if i > 0 else -1.0
        else:           # slipping and the relative velocity reversed -> stick
            s[k] = 1
            sig[k] = 0.0

    def _tiny_step(self, x, t, s, sig, h):
        u = self.st.src(t + h)
        a0 = 1.0 / h
        x1, ok = self.st.solve_step(x, -x / h, a0, t + h, u, s, sig)
        self.last_dx = (x1 - x) / h
        return x1, ok, u

    def select_mode(self, x, t, triggered: list[int]):
        """Choose a consistent mode at time t from state x; returns (x_new, t_new)."""
        st = self.st
        h = self._h_tiny
        s, sig = self.s.copy(), self.sig.copy()
        u = st.src(t)
        for k in triggered:
            self._flip(k, x, t, u, s, sig)
        seen = {(tuple(s), tuple(sig))}
        involved = set(triggered)
        for _ in range(4 * max(self.st.nsw, 1)):
            x1, ok, u1 = self._tiny_step(x, t, s, sig, h)
            if not ok:
                break
            viol = self._violations(x1, t + h, u1, s, sig)
            if not viol:
                return self._commit(s, sig, x, x1, t, h)
            for k in viol:
                self._flip(k, x1, t + h, u1, s, sig)
                involved.add(k)
            key = (tuple(s), tuple(sig))
            if key in seen:
                break
            seen.add(key)
        # Enumerate the modes of the involved switches (bounded), keep the consistent one.
        inv = sorted(involved)
        if len(inv) <= 10:
            choices = []
            for k in inv:
                if self.sys.switches[k].kind == "diode":
                    choices.append(((1.0, 0.0), (0.0, 0.0)))
                else:
                    choices.append(((1.0, 0.0), (0.0, 1.0), (0.0, -1.0)))
            for combo in product(*choices):
                s2, sig2 = self.s.copy(), self.sig.copy()
                for k, (a, b) in zip(inv, combo):
                    s2[k], sig2[k] = a, b
                x1, ok, u1 = self._tiny_step(x, t, s2, sig2, h)
                if ok and not self._violations(x1, t + h, u1, s2, sig2):
                    return self._commit(s2, sig2, x, x1, t, h)
        names = ", ".join(self.sys.switches[k].name for k in inv)
        raise SimulationError(f"no consistent mode for switched elements {names}", t)

    def _commit(self, s, sig, x, x1, t, h):
        for k, w in enumerate(self.sys.switches):
            if s[k] != self.s[k] or sig[k] != self.sig[k]:
                self.events.append((t, w.name, _mode_text(w.kind, self.s[k], self.sig[k]),
                                    _mode_text(w.kind, s[k], sig[k])))
        self.s[:], self.sig[:] = s, sig
        return x1, t + h

    # -- initial state ------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        st = self.st
        n = st.n
        x = np.zeros(n) if self.x0 is None else self.x0.copy()
        # Initial modes: diodes off, friction stuck (the consistent choice at rest).
        for k, w in enumerate(self.sys.switches):
            self.s[k] = 0.0 if w.kind == "diode" else 1.0
        u = st.src(self.opts.tstart)
        if not self.opts.uic and self.x0 is None:
            x = operating_point_state(st, self.opts.tstart, u, self.s, self.sig)
        return x

    # -- main loop ----------------------------------------------------------------------------
    def run(self):
        o = self.opts
        st = self.st
        t0, tstop = o.tstart, o.tstop
        span = tstop - t0
        if not span > 0:
            raise SimulationError("tstop must be greater than tstart")
        hmax = o.tmax if o.tmax > 0 else span / 50.0
        if o.tstep > 0:
            hmax = min(hmax, max(o.tstep, span / 50.0)) if o.tmax <= 0 else hmax
        hmin = o.hmin if o.hmin > 0 else span * 1e-14
        self._h_tiny = max(span * 1e-10, 1e-13)
        bps = deque(b for b in st.src.breakpoints(tstop) if b > t0)
        x = self.initial_state()
        st.scale = np.abs(x)
        T, X, DX = [t0], [x.copy()], [None]
        # Initial mode selection from the initial state (a tiny step re-initialises it).
        u = st.src(t0)
        t = t0
        if st.nsw:
            x, t = self.select_mode(x, t, self._violations(x, t0, u, self.s, self.sig))
            T.append(t)
            X.append(x.copy())
            DX.append(self.last_dx.copy())
        self._update_vscale(x, t)
        modes = [self.s.copy() for _ in T]
        h = min(hmax, span * 1e-6 if o.tstep <= 0 else o.tstep * 1e-2)
        order = 1
        x_prev, h_prev = None, None
        nsteps = nrej = 0
        recent = deque(maxlen=o.zeno_events)
        tick = _time.monotonic()
        while t < tstop - hmin:
            if nsteps + nrej > o.max_steps:
                raise SimulationError(f"more than {o.max_steps} steps", t)
            while bps and bps[0] <= t + hmin:
                bps.popleft()
            h = min(h, hmax, tstop - t)
            hit_bp = False
            if bps and t + h >= bps[0] - hmin:
                h = bps[0] - t
                hit_bp = True
            x_new, err, ok = self._step(x, x_prev, t, h, h_prev, order)
            if not ok or err > 1.0:
                nrej += 1
                h *= 0.25 if not ok else max(0.2, 0.9 * err ** (-1.0 / (order + 1)))
                if h < hmin:
                    raise SimulationError(
                        "time step too small" + ("" if ok else " (Newton did not converge)"), t)
                continue
            # Event detection on the accepted step.
            if st.nsw:
                u_new = st.src(t + h)
                g_new = st.guards(x_new, t + h, u_new, self.s, self.sig)
                viol = self._violations(x_new, t + h, u_new, self.s, self.sig)
                if viol:
                    x_e, t_e, trig = self._locate(x, x_prev, t, h, h_prev, order, viol)
                    T.append(t_e)
                    X.append(x_e.copy())
                    DX.append(self.last_dx.copy())
                    modes.append(self.s.copy())
                    e_before = self._stored(x_e, t_e)
                    x, t = self.select_mode(x_e, t_e, trig)
                    self.impact += e_before - self._stored(x, t)
                    T.append(t)
                    X.append(x.copy())
                    DX.append(self.last_dx.copy())
                    modes.append(self.s.copy())
                    for k in trig:
                        recent.append(t)
                    if len(recent) == recent.maxlen and recent[-1] - recent[0] < max(
                            1e-9 * span, 100 * self._h_tiny):
                        names = sorted({e[1] for e in self.events[-len(recent):]})
                        raise SimulationError(
                            f"Zeno/chatter: {len(recent)} switchings within "
                            f"{recent[-1] - recent[0]:.3g} s (elements {', '.join(names)})", t)
                    x_prev, h_prev, order = None, None, 1
                    h = max(min(h, hmax) * 0.5, 10 * self._h_tiny)
                    nsteps += 1
                    self._update_vscale(x, t)
                    continue
            nsteps += 1
            dx_new = self.last_dx.copy()
            x_prev, h_prev = x, h
            x, t = x_new, t + h
            st.scale = np.maximum(st.scale, np.abs(x))
            T.append(t)
            X.append(x.copy())
            DX.append(dx_new)
            modes.append(self.s.copy())
            if hit_bp:
                order = 1
                x_prev, h_prev = None, None
            else:
                order = min(o.maxord, 2)
            fac = 2.0 if err < 1e-12 else min(2.0, max(0.5, 0.9 * err ** (-1.0 / (order + 1))))
            h = h * fac
            if self.progress and _time.monotonic() - tick > 0.2:
                self.progress((t - t0) / span)
                tick = _time.monotonic()
        stats = {"steps": nsteps, "rejected": nrej, "events": len(self.events),
                 "newton": st.newton_iters}
        if len(DX) > 1 and DX[0] is None:
            DX[0] = DX[1]
        elif DX[0] is None:
            DX[0] = np.zeros(st.n)
        return np.array(T), np.array(X).T, np.array(DX).T, np.array(modes).T, stats

    def _update_vscale(self, x, t):
        if self.st.nsw:
            sv = self.st.switch_values(x, t, self.st.src(t))
            self.st._vscale = np.maximum(self.st._vscale, np.abs(sv[:, 0]))
            vs = self.st._vscale
            # A switch's across scale: at least the largest across variable seen (so that a
            # switch that never conducted still has a meaningful tolerance).
            node_scale = np.max(self.st.scale[self.st.node_rows]) if len(
                self.st.node_rows) else 0.0
            self.st._vscale = np.maximum(vs, node_scale)

    def _stored(self, x, t) -> float:
        # Stored energy from the vectorised outputs (only used around re-initialisations).
        return 0.0 if not hasattr(self, "stored_fn") else self.stored_fn(x, t)

    def _coeffs(self, h, h_prev, order):
        if order == 1 or h_prev is None:
            return 1.0 / h, None
        rho = h / h_prev
        a0 = (1 + 2 * rho) / ((1 + rho) * h)
        a1 = -(1 + rho) / h
        a2 = rho * rho / ((1 + rho) * h)
        return a0, (a1, a2)

    def _step(self, x, x_prev, t, h, h_prev, order):
        st = self.st
        if order == 2 and x_prev is not None:
            a0, (a1, a2) = self._coeffs(h, h_prev, 2)
            hist = a1 * x + a2 * x_prev
            # quadratic-free predictor: linear extrapolation (error ~ h^2), corrector BDF2.
            pred = x + (x - x_prev) * (h / h_prev)
        else:
            a0 = 1.0 / h
            hist = -x / h
            pred = x if x_prev is None else x + (x - x_prev) * (h / h_prev)
            order = 1
        u = st.src(t + h)
        x_new, ok = st.solve_step(pred, hist, a0, t + h, u, self.s, self.sig)
        self.last_dx = a0 * x_new + hist
        if not ok:
            return x_new, np.inf, False
        w = st.weights(np.maximum(np.abs(x), np.abs(x_new)))[st.diff]
        d = (x_new - pred)[st.diff]
        if x_prev is None:
            # First step after a restart: no history for a predictor; estimate the BE error
            # from the change of the derivative proxy (bounded, conservative).
            err = 0.5 * np.max(np.abs(x_new - x)[st.diff] * w) if d.size else 0.0
            err = min(err, 0.9) if h <= 10 * self._h_tiny else err
            return x_new, err, True
        if order == 1:
            c = 0.5 * h / (h + h_prev)
        else:
            c = (h / (h + h_prev)) * (h / (2 * h + h_prev))
        err = float(np.max(np.abs(d) * w) * c) if d.size else 0.0
        return x_new, err / 1.0, True

    def _locate(self, x, x_prev, t, h, h_prev, order, viol):
        """Find the earliest guard crossing in (t, t+h]; redo the step to land on it."""
        st = self.st
        u0 = st.src(t)
        g0 = st.guards(x, t, u0, self.s, self.sig)
        lo, hi = 0.0, h
        x_hi, _, _ = self._step(x, x_prev, t, h, h_prev, order)
        for _ in range(60):
            u_hi = st.src(t + hi)
            g_hi = st.guards(x_hi, t + hi, u_hi, self.s, self.sig)
            viol_hi = self._violations(x_hi, t + hi, u_hi, self.s, self.sig)
            if not viol_hi:
                lo = hi
                break
            # Secant estimate of the earliest crossing among violated guards.
            cand = []
            for k in viol_hi:
                a, b = g0[k], g_hi[k]
                if a > b:
                    cand.append(hi * a / (a - b))
                else:
                    cand.append(0.5 * hi)
            new = max(min(cand), 1e-3 * hi)
            if hi - new < max(1e-9 * h, 2 * self._h_tiny):
                break
            if new >= hi * 0.999:
                new = 0.5 * hi
            x_try, _, ok = self._step(x, x_prev, t, new, h_prev, order)
            u_t = st.src(t + new)
            if ok and not self._violations(x_try, t + new, u_t, self.s, self.sig):
                lo = new
                # crossing is in (new, hi]: keep hi, tighten with bisection-secant
                gl = st.guards(x_try, t + new, u_t, self.s, self.sig)
                g0_local = gl
                for _ in range(40):
                    if hi - lo < max(1e-9 * h, 2 * self._h_tiny):
                        break
                    cand = []
                    for k in viol_hi:
                        a, b = g0_local[k], g_hi[k]
                        cand.append(lo + (hi - lo) * a / (a - b) if a > b else 0.5 * (lo + hi))
                    mid = min(max(min(cand), lo + 0.05 * (hi - lo)), hi - 0.05 * (hi - lo))
                    x_m, _, ok = self._step(x, x_prev, t, mid, h_prev, order)
                    u_m = st.src(t + mid)
                    vm = self._violations(x_m, t + mid, u_m, self.s, self.sig)
                    if ok and not vm:
                        lo, g0_local = mid, st.guards(x_m, t + mid, u_m, self.s, self.sig)
                    else:
                        hi, x_hi = mid, x_m
                        g_hi = st.guards(x_m, t + mid, u_m, self.s, self.sig)
                        viol_hi = vm or viol_hi
                break
            hi, x_hi = new, x_try
        x_e, _, _ = self._step(x, x_prev, t, hi, h_prev, order)
        u_e = st.src(t + hi)
        trig = self._violations(x_e, t + hi, u_e, self.s, self.sig) or viol
        return x_e, t + hi, trig


def operating_point_state(st: Stepper, t: float, u: np.ndarray, s: np.ndarray,
                          sig: np.ndarray) -> np.ndarray:
    """Solve f(x) = 0 (capacitors open, inductors shorted), with a GMIN to ground at every
    node so that nodes without a DC path are defined, choosing switch modes by iteration."""
    x = np.zeros(st.n)
    seen = set()
    for _ in range(8 * max(st.nsw, 1) + 2):
        xs, ok = st.solve_step(x, np.zeros(st.n), 0.0, t, u, s, sig, gmin=1e-12, maxit=200)
        if not ok:
            # gmin stepping
            for g in (1e-3, 1e-6, 1e-9, 1e-12):
                xs, ok = st.solve_step(x if not ok else xs, np.zeros(st.n), 0.0, t, u, s, sig,
                                       gmin=g, maxit=200)
            if not ok:
                raise SimulationError("operating point: Newton did not converge", t)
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
            raise SimulationError("operating point: switched elements do not settle", t)
        seen.add(key)
    raise SimulationError("operating point: switched elements do not settle", t)


def check_regular(st: Stepper, x: np.ndarray, t: float, s, sig) -> None:
    """Raise StructuralError if the DAE's matrix pencil is singular (no unique solution)."""
    u = st.src(t)
    st.f[:] = 0
    st.J[:] = 0
    st.k.rhs(x, t, u, st.p, s, sig, st.f)
    st.k.jac(x, t, u, st.p, s, sig, st.J)
    rng = np.random.default_rng(0)
    a = 10 ** rng.uniform(-2, 6)
    A = a * st.M - st.J
    sv = np.linalg.svd(A, compute_uv=True)
    smax = sv[1][0] if sv[1].size else 1.0
    if sv[1].size and sv[1][-1] < 1e-13 * smax:
        null = sv[2][-1]
        idx = np.argsort(-np.abs(null))[:4]
        names = [st.sys.names[i] for i in idx if abs(null[i]) > 1e-3]
        raise StructuralError(
            "singular system: the unknowns " + ", ".join(names) + " are not determined",
            None, "look for a node only connected through sources or switches, or a "
                  "transformer side with no reference")
