"""TRI(xo xa freq [td [round [phase]]]): triangle displacement with half-cosine velocity
reversals.

The reference here is built independently of ``kernels_common.tri_eval``: the velocity is
written the way the bench specification states it (a square wave +/-V with transitions
v = -/+V*cos(pi*(t - t_start)/tau) starting tau/2 before each extreme), and the displacement is
its integral from x(td) = xo taken with scipy's adaptive quadrature.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import quad

import mechanet.api as mn
from mechanet.errors import InputError
from mechanet.netlist import loads, write
from mechanet.netlist.circuit import Analysis, Circuit, Element, Waveform
from mechanet.netlist.writer import compare
from mechanet.reports.spice_export import export_spice
from mechanet.solvers.kernels_common import encode_waveforms, sources_many, tri_eval
from mechanet.solvers.waveforms import breakpoints
from ngspice_util import have_ngspice, run_ngspice

A, F = 6e-3, 0.65          # the harvester bench: 6 mm amplitude at 0.65 Hz
T = 1 / F


def plateau_velocity(xa, freq, r):
    """V from 2*(V*tau/pi) + V*(T/2 - tau) = 2*xa (half a period between reversal midpoints)."""
    period = 1 / freq
    tau = r * period
    return 2 * xa / (period / 2 - tau + 2 * tau / math.pi)


def v_ref(t, xa, freq, r, td=0.0):
    """Velocity by the specification, phase 0: t = td is the middle of a +V plateau; the
    transition into the extreme k (k = 0: maximum at td + T/4) starts at
    td + T/4 + k*T/2 - tau/2 and goes from +V to -V for even k, from -V to +V for odd k."""
    period = 1 / freq
    tau = r * period
    V = plateau_velocity(xa, freq, r)
    if t < td:
        return 0.0
    s = t - td
    k = math.floor((s - period / 4 + tau / 2) / (period / 2))  # last transition started
    t_start = period / 4 + k * period / 2 - tau / 2
    into_max = k % 2 == 0
    if s - t_start <= tau:                 # inside transition k
        c = math.cos(math.pi * (s - t_start) / tau)
        return V * c if into_max else -V * c
    return -V if into_max else V           # plateau after transition k


def x_ref(t, xo, xa, freq, r, td=0.0):
    """x(td) = xo plus the integral of v_ref, split at the transition edges td + T/4 +
    k*T/2 -/+ tau/2 (quad then integrates smooth pieces, to 1e-12 relative or 1e-13*xa)."""
    if t <= td:
        return xo
    period, tau = 1 / freq, r / freq
    edges = {td, t}
    for k in range(int((t - td) * freq * 2) + 2):
        for e in (-tau / 2, tau / 2):
            x = td + period / 4 + k * period / 2 + e
            if td < x < t:
                edges.add(x)
    edges = sorted(edges)
    total = 0.0
    for a, b in zip(edges[:-1], edges[1:]):
        val, _ = quad(v_ref, a, b, args=(xa, freq, r, td), epsabs=1e-13 * xa, epsrel=1e-12,
                      limit=200)
        total += val
    return xo + total


def tri(t, order, xo=0.0, xa=A, freq=F, td=0.0, r=0.05, phase=0.0):
    return tri_eval(xo, xa, freq, td, r, phase, t, order)


# --------------------------------------------------------------------------- values


def test_extremes_exact_and_plateau_velocity():
    V = plateau_velocity(A, F, 0.05)
    # V is a little above the ideal triangle's 4*A*f (1/(1 - 2r + 4r/pi) = 1.0377 for r = 0.05)
    assert V == pytest.approx(4 * A * F / (1 - 0.1 + 0.2 / math.pi), rel=1e-15)
    assert V / (4 * A * F) == pytest.approx(1.03771, abs=1e-5)
    for k in range(4):
        # extremes at T/4 + k*T/2: exactly +/-A (1e-12 relative, the rounding of t = k*T/2)
        assert tri(T / 4 + k * T / 2, 0) == pytest.approx(A * (-1) ** k, rel=1e-12)
        # the velocity is zero there; slope of v is the peak acceleration V*pi/tau
        assert abs(tri(T / 4 + k * T / 2, 1)) < 1e-12 * V
    # the extremes of a fine sampling never exceed +/-A (rounding only, 1e-15 relative)
    ts = np.linspace(0, 3 * T, 300_001)
    xs = np.array([tri(t, 0) for t in ts])
    assert np.max(np.abs(xs)) <= A * (1 + 1e-15)
    # starts at the offset in the middle of the +V plateau (convention), like SIN(0 A f)
    assert tri(0.0, 0) == 0.0
    assert tri(0.0, 1) == pytest.approx(V, rel=1e-15)
    assert tri(0.0, 2) == 0.0 and tri(0.0, 3) == 0.0
    assert tri(0.0, 0, xo=1.5) == 1.5


def test_against_the_specification_at_many_times():
    """x and v against the independent reference; 1e-11 of A (v: of V) covers quad's error and
    the rounding of t - floor(t*f)/f (~1e-16 * t * V)."""
    rng = np.random.default_rng(1)
    for r in (0.05, 0.2, 0.37):
        V = plateau_velocity(A, F, r)
        for t in np.concatenate([rng.uniform(0, 2.5 * T, 60), [T / 4, T / 2, 0.7 * T]]):
            assert tri(t, 0, r=r) == pytest.approx(x_ref(t, 0.0, A, F, r), abs=1e-11 * A)
            assert tri(t, 1, r=r) == pytest.approx(v_ref(t, A, F, r), abs=1e-11 * V)
    # the reference's own peak confirms the V formula: integral of v over 0..T/4 is A
    assert x_ref(T / 4, 0.0, A, F, 0.05) == pytest.approx(A, rel=1e-12)


def test_continuity_at_transition_edges():
    """x, v and a are continuous at every plateau/transition edge (left and right limits agree
    to 1e-9 of their scale, an offset of 1e-12*T changing them by far less); the jerk jumps by
    V*(pi/tau)^2 there (which is why those times are breakpoints)."""
    r = 0.05
    tau = r * T
    V = plateau_velocity(A, F, r)
    k = math.pi / tau
    edges = breakpoints(Waveform("tri", (0.0, A, F, 0.0, r, 0.0)), 2 * T)
    assert len(edges) == 8
    assert edges[:2] == pytest.approx([T / 4 - tau / 2, T / 4 + tau / 2], rel=1e-14)
    e = 1e-12 * T
    for tb in edges:
        for order, scale in ((0, A), (1, V), (2, V * k)):
            assert tri(tb - e, order) == pytest.approx(tri(tb + e, order), abs=1e-9 * scale)
        assert abs(tri(tb - e, 3) - tri(tb + e, 3)) == pytest.approx(V * k * k, rel=1e-9)


@pytest.mark.parametrize("r", [0.05, 0.25, 0.5])
def test_derivatives_against_central_differences(r):
    """Order n vs. the central difference of order n-1 with step h = 1e-6 s.  Truncation
    error h^2/6 * |d^(n+1)| relative to max|d^n| is h^2*(pi/tau)^2/6 < 1e-8; rounding
    eps*max|d^(n-1)|/h relative to max|d^n| is < 2e-16*tau/(pi*h) < 1e-10.  Tolerance 1e-7 of
    the order's peak; times within 2h of a jerk jump (breakpoint) are skipped for order 3."""
    tau = r * T
    V = plateau_velocity(A, F, r)
    k = math.pi / tau
    peak = {1: V, 2: V * k, 3: V * k * k}
    h = 1e-6
    bps = np.array(breakpoints(Waveform("tri", (0.0, A, F, 0.0, r, 0.0)), 2 * T))
    rng = np.random.default_rng(2)
    ts = np.concatenate([rng.uniform(0.01, 2 * T - 0.01, 400),
                         # dense through the first reversal, where the higher orders live
                         np.linspace(T / 4 - tau / 2, T / 4 + tau / 2, 101)[1:-1]])
    for n in (1, 2, 3):
        for t in ts:
            if n >= 2 and len(bps) and np.min(np.abs(bps - t)) < 2 * h:
                continue
            fd = (tri(t + h, n - 1, r=r) - tri(t - h, n - 1, r=r)) / (2 * h)
            assert tri(t, n, r=r) == pytest.approx(fd, abs=1e-7 * peak[n]), (n, t)


def test_round_half_is_the_sine_and_phase_delay_follow_sin():
    """round = 0.5: no plateau, v = -V*cos over the whole half period: exactly
    SIN(xo xa f td 0 phase) (1e-12 of A / of each derivative's peak, rounding only)."""
    w = 2 * math.pi * F
    for ph in (0.0, 90.0, -40.0):
        p = math.radians(ph)
        for t in np.linspace(0.3, 0.3 + 2 * T, 57):
            s = w * (t - 0.3) + p
            exact = (1.0 + A * math.sin(s), A * w * math.cos(s), -A * w * w * math.sin(s),
                     -A * w ** 3 * math.cos(s))
            for n in range(4):
                got = tri(t, n, xo=1.0, td=0.3, r=0.5, phase=ph)
                assert got == pytest.approx(exact[n], abs=1e-12 * A * w ** n + 1e-15)
    # no breakpoints inside a sine, only the delay
    assert breakpoints(Waveform("tri", (0.0, A, F, 0.3, 0.5, 0.0)), 5.0) == [0.3]
    # before td: held at the value at td, derivatives 0; phase 90 starts at the maximum
    assert tri(0.1, 0, td=0.3, phase=90.0) == pytest.approx(A, rel=1e-15)
    assert tri(0.1, 1, td=0.3, phase=90.0) == 0.0
    assert tri(0.3 + 0.5 * T, 0, td=0.3, phase=90.0) == pytest.approx(-A, rel=1e-12)
    # a phase of 360/n shifts by T/n
    for t in (0.1, 0.77, 1.9):
        assert tri(t, 0, phase=45.0) == pytest.approx(tri(t + T / 8, 0), abs=1e-15)


def test_kernel_encoding_and_dispatch():
    """The kernels' source vector [u, du, ddu] through encode_waveforms (defaults filled: td 0,
    round 0.05, phase 0) equals tri_eval exactly; a derivative flag shifts the orders (so
    orders 1..3 are used)."""
    wfs = [Waveform("tri", (0.0, A, F)), Waveform("tri", (0.0, A, F), derivative=True)]
    enc = encode_waveforms(wfs)
    assert enc[0][0] == 5 and list(enc[1][0][:6]) == [0.0, A, F, 0.0, 0.05, 0.0]
    ts = np.linspace(0, 2 * T, 777)
    U = np.zeros((len(ts), 6))
    sources_many(ts, *enc, U)
    for j, t in enumerate(ts):
        for n in range(3):
            assert U[j, 2 * n] == tri(t, n)
            assert U[j, 2 * n + 1] == tri(t, n + 1)


def test_numba_compiled_matches_python(monkeypatch):
    """The same routine compiled by numba (MECHANET_JIT=1) gives the same numbers (1e-13 of
    each signal's scale: the compiled math library may round differently in the last bit)."""
    pytest.importorskip("numba")
    import mechanet.solvers.kernels_common as kc

    monkeypatch.setenv("MECHANET_JIT", "1")
    monkeypatch.setattr(kc, "_JIT_NS", None)
    jit = kc.routines_for_mode()["sources_many"]
    enc = encode_waveforms([Waveform("tri", (0.1, A, F, 0.2, 0.1, 30.0), derivative=True)])
    ts = np.linspace(0, 2 * T, 301)
    U1, U2 = np.zeros((len(ts), 3)), np.zeros((len(ts), 3))
    jit(ts, *enc, U1)
    sources_many(ts, *enc, U2)
    V = plateau_velocity(A, F, 0.1)
    k = math.pi / (0.1 * T)
    np.testing.assert_allclose(U1, U2, rtol=0, atol=1e-13 * V * k * k)


# --------------------------------------------------------------------------- simulation


BENCH = """harvester bench: triangle displacement on a mass with a damper
Xx nut position TRI(0 6mm 0.65)
Xm nut mass m=2kg
Xb nut 0 damper b=30
.tran 1m 3.0769230769230766 0 1m
"""


def test_bench_force_and_displacement():
    """Mass on the source-fixed node: the force is m*x'' + b*x' from the source's analytic
    derivatives (index reduction), so it matches to rounding: 1e-9 of its peak (the brief asks
    1e-3).  pos(nut) is the trapezoidal integral of vel(nut) on the output grid (tmax = 1 ms):
    its error over a reversal is ~tau*h^2/12*V*(pi/tau)^2 ~ 2e-7 m at most, hence 1e-4 of A for
    the whole trace and for the peaks (the grid passes within 0.5 ms of each extreme, where
    x = A - V*(pi/tau)*d^2/2 is below A by < 1e-7 m)."""
    m, b = 2.0, 30.0
    res = mn.loads(BENCH).run()[0]
    t = res.t
    assert t[-1] == pytest.approx(2 * T, rel=1e-12)
    a = np.array([tri(x, 2) for x in t])
    v = np.array([tri(x, 1) for x in t])
    x = np.array([tri(x, 0) for x in t])
    force = m * a + b * v
    peak = np.max(np.abs(force))
    assert np.max(np.abs(res["F(Xx)"] - force)) < 1e-9 * peak
    assert np.max(np.abs(res["vel(nut)"] - v)) < 1e-12
    assert np.max(np.abs(res["pos(nut)"] - x)) < 1e-4 * A
    assert np.max(res["pos(nut)"]) == pytest.approx(6e-3, rel=1e-4)
    assert np.min(res["pos(nut)"]) == pytest.approx(-6e-3, rel=1e-4)
    # the maxima are where the convention puts them: T/4 and 5T/4 (within one output step)
    first = t < T
    assert t[first][np.argmax(res["pos(nut)"][first])] == pytest.approx(T / 4, abs=1.01e-3)
    assert t[~first][np.argmax(res["pos(nut)"][~first])] == pytest.approx(5 * T / 4, abs=1.01e-3)
    # the integrator landed on every transition edge (breakpoints)
    for tb in breakpoints(Waveform("tri", (0.0, A, F, 0.0, 0.05, 0.0)), 2 * T):
        assert np.min(np.abs(t - tb)) < 1e-12


def test_bench_on_a_velocity_source_is_the_displacement_shape():
    """On a velocity source the waveform value is the velocity itself (a generic waveform):
    the damper force is b*x(t) with x the TRI curve (to rounding, 1e-12 of the peak)."""
    res = mn.loads("velocity TRI\nXv n velocity TRI(0 0.2 2 0 0.1)\nXb n 0 damper b=5\n"
                   ".tran 1m 1 0 1m\n").run()[0]
    x = np.array([tri(t, 0, xa=0.2, freq=2.0, r=0.1) for t in res.t])
    assert np.max(np.abs(res["F(Xb)"] - 5 * x)) < 1e-12 * 5 * 0.2
    assert np.max(np.abs(res["vel(n)"])) == pytest.approx(0.2, rel=1e-6)


# --------------------------------------------------------------------------- netlist


def _err(text):
    with pytest.raises(InputError) as ei:
        loads(text)
    return ei.value


@pytest.mark.parametrize("line, col, msg", [
    ("Xx nut position TRI(0 6mm 0.65 0 0.6)", 34, "round = 0.6 must be in (0, 0.5]"),
    ("Xx nut position TRI(0 6mm 0.65 0 0)", 34, "round = 0 must be in (0, 0.5]"),
    ("Xx nut position TRI(0 6mm)", 17, "TRI takes 3 to 6 values"),
    ("Xx nut position TRI(0 6mm 0.65 0 0.05 0 1)", 17, "TRI takes 3 to 6 values"),
    ("Xx nut position TRI(0 6mm 0)", 27, "frequency 0 Hz must be > 0"),
    ("Xx nut position TRI(0 -6mm 1)", 23, "amplitude -0.006 must be >= 0"),
    ("Xx nut position TRI(0 6mm 1 -1)", 29, "td = -1 s must be >= 0"),
])
def test_parse_errors_point_at_the_value(line, col, msg):
    e = _err(f"bench\n* comment\n{line}\nXm nut mass m=2kg\n.tran 1m 1\n")
    assert msg in e.message
    assert e.loc is not None and (e.loc.line, e.loc.col) == (3, col)
    assert e.hint or "td" in msg


def test_ambiguous_metre_suffix_is_refused_as_for_sin():
    """'6m' on a position source is milli or metre: refused with both readings, as SIN does."""
    e = _err("x\nXx nut position TRI(0 6m 0.65)\nXm nut mass m=2kg\n")
    assert "ambiguous" in e.message and (e.loc.line, e.loc.col) == (2, 23)


def test_unknown_waveform_hint_lists_tri():
    e = _err("x\nV1 a 0 TRIANGLE(0 1 1)\nR1 a 0 1\n")
    assert "TRI" in e.hint


def test_elaborated_args_and_round_trip():
    c = loads("bench\n.param amp=6mm\nXx nut position TRI(1mm {amp} 650mHz)\n"
              "V1 a 0 DC 2 TRI(0 1 50 1m 0.5 -30)\nR1 a 0 1k\nXm nut mass m=2kg\n.tran 1m 2\n")
    assert c.find("Xx").waveform == Waveform("tri", (1e-3, 6e-3, 0.65, 0.0, 0.05, 0.0))
    wv = c.find("V1").waveform
    assert wv.args == (0.0, 1.0, 50.0, 1e-3, 0.5, -30.0) and wv.dc == 2.0
    text = write(c)
    assert "TRI(0.001 0.006 0.65 0.0 0.05 0.0)" in text
    assert "DC 2.0 TRI(0.0 1.0 50.0 0.001 0.5 -30.0)" in text
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c2 = loads(text, "<rt>")
    assert not compare(c, c2)
    assert write(c2) == text


# --------------------------------------------------------------------------- SPICE export


def _bench_circuit(td=0.0, phase=0.0):
    c = Circuit(title="TRI bench")
    c.add(Element("Xp", "position", ("n", "0"),
                  waveform=Waveform("tri", (0.0, A, F, td, 0.05, phase))))
    c.add(Element("Xd", "damper", ("n", "0"), {"b": 30.0}))
    c.node_domains = {"n": "translational"}
    c.analyses.append(Analysis("tran", {"tstep": 1e-3, "tstop": 2 * T, "tstart": 0.0,
                                        "uic": False, "tmax": 1e-3}))
    return c


def _pwl_points(text, name):
    line = next(ln for ln in text.splitlines() if ln.startswith(name))
    body, rep = line.split("PWL(")[1].split(")")
    vals = np.array([float(x) for x in body.split()])
    return vals[0::2], vals[1::2], rep.strip()


def test_spice_export_is_a_repeating_pwl_of_the_velocity():
    """A position source exports d/dt: one period of the velocity, r = td.  Linear
    interpolation between 64 segments per reversal: error <= (pi/64)^2/8 = 3.0e-4 of V."""
    for td, ph in ((0.0, 0.0), (0.25, 70.0)):
        text = export_spice(_bench_circuit(td, ph))
        ts, ys, rep = _pwl_points(text, "V_Xp")
        assert rep == f"r={td:.12g}"
        assert ts[0] == td and ts[-1] == pytest.approx(td + T, rel=1e-11)
        assert np.all(np.diff(ts) > 0) and ys[0] == ys[-1]
        assert len(ts) <= 3 * 65 + 2      # at most 3 reversals touch one period
        fine = np.linspace(td, td + T, 20001)
        v = np.array([tri(t, 1, td=td, phase=ph) for t in fine])
        V = plateau_velocity(A, F, 0.05)
        assert np.max(np.abs(np.interp(fine, ts, ys) - v)) < 3.1e-4 * V
    # on a V source the displacement itself is exported
    c = Circuit(title="v")
    c.add(Element("V1", "vsource", ("a", "0"), waveform=Waveform("tri", (1.0, 2.0, 10.0))))
    c.add(Element("R1", "resistor", ("a", "0"), {"r": 1.0}))
    ts, ys, rep = _pwl_points(export_spice(c), "V1")
    assert rep == "r=0" and ys[0] == 1.0 and np.max(ys) == pytest.approx(3.0, rel=1e-12)
    assert "TRI -> PWL" in export_spice(c)


@pytest.mark.skipif(not have_ngspice(), reason="ngspice not installed")
def test_spice_export_runs_in_ngspice(tmp_path):
    """ngspice on the exported bench (damper only): the node voltage is the TRI velocity to the
    PWL sampling error (3e-4 of V, allowed 1e-3), over two periods (the r= repeat)."""
    c = _bench_circuit()
    out = run_ngspice(export_spice(c), tmp_path, ["v(n)"])
    t, vn = out["time"], out["v(n)"]
    assert t[-1] == pytest.approx(2 * T, rel=1e-6)
    v = np.array([tri(x, 1) for x in t])
    assert np.max(np.abs(vn - v)) < 1e-3 * plateau_velocity(A, F, 0.05)
