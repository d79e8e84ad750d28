"""Switched-state solver: simultaneous commutations, impulsive re-initialisation, chatter."""
from __future__ import annotations

import numpy as np
import pytest

import mechanet.api as mn
from mechanet.errors import SimulationError


def test_simultaneous_switching_of_identical_branches():
    """Two identical ideal-diode branches from one source commute at the same instants; the
    mode selection must switch both together, and each branch carries the half-wave."""
    res = mn.loads("""twin rectifiers
V1 in 0 SIN(0 10 50)
D1 in a DI
D2 in b DI
R1 a 0 10
R2 b 0 10
.model DI DSW(VF=0 RON=0)
.tran 0.1m 40m
""").tran(0.04)
    times = {}
    for e in res.events:
        times.setdefault(e.element.lower(), []).append((round(e.time, 9), e.after))
    assert times["d1"] == times["d2"]
    assert [a for _, a in times["d1"]] == ["on", "off", "on", "off"]
    exact = np.maximum(10 * np.sin(2 * np.pi * 50 * res.t), 0)
    # events are located to ~1e-8 s; the source slope is 3.1e3 V/s, so 1e-4 V bounds the
    # error at the recorded switching points
    assert np.max(np.abs(res["v(a)"] - exact)) < 1e-4
    assert np.max(np.abs(res["v(b)"] - res["v(a)"])) < 1e-9


def test_clutch_engagement_conserves_momentum():
    """J1 spinning at 10 rad/s meets J2 at rest through a one-way clutch at t = 0: the
    re-initialisation is the inelastic impact, w+ = J1*w0/(J1+J2), and the energy it destroys
    is reported as the switching impact, so that the balance still closes."""
    J1, J2, w0 = 0.02, 0.06, 10.0
    model = mn.loads(f"""clutch impact
Xj1 a inertia J={J1}
Xc  a b clutch
Xj2 b inertia J={J2}
Xb  b 0 damper b=1m
.ic w(a)={w0}
.tran 1m 0.5 uic
""")
    res = model.tran(0.5, uic=True)
    w_plus = J1 * w0 / (J1 + J2)
    k = res.t > 1e-6
    first = np.argmax(k)
    assert abs(res["w(a)"][first] - w_plus) < 1e-4 * w0
    assert abs(res["w(b)"][first] - w_plus) < 1e-4 * w0
    lost = 0.5 * J1 * w0**2 - 0.5 * (J1 + J2) * w_plus**2
    assert res.energy.impact == pytest.approx(lost, rel=1e-3)
    assert res.energy.relative_error < 5e-3
    # afterwards both decay together: w = w+ * exp(-b t / (J1 + J2))
    t = res.t[k]
    assert np.max(np.abs(res["w(a)"][k] - w_plus * np.exp(-1e-3 * t / (J1 + J2)))) < 1e-3


def test_stick_slip_cycles_with_reported_events():
    """A block on a conveyor (velocity source through friction) tied by a spring to a wall,
    starting at rest on the belt (uic), sticks and slips periodically: every stick and slip is
    an event, and the stuck phases move exactly with the belt.  (Its DC operating point is the
    sliding equilibrium x = fc/k, which is why the run starts from rest.)"""
    res = mn.loads("""stick-slip oscillator
Xbelt belt velocity DC 0.1
Xc    belt m coulomb fc=8 fs=10
Xm    m mass m=1kg
Xk    m 0 spring k=1000
.options reltol=1e-6
.tran 1m 1 uic
""").run()[0]
    kinds = [e.after for e in res.events if e.element.lower() == "xc"]
    assert kinds.count("stuck") >= 3 and ("slip-" in kinds or "slip+" in kinds)
    # stuck phases: the block moves with the belt (relative velocity 0)
    stuck_t = [e.time for e in res.events if e.after == "stuck"]
    slip_t = [e.time for e in res.events if e.after.startswith("slip") and e.time > stuck_t[0]]
    t0, t1 = stuck_t[0], slip_t[0]
    k = (res.t > t0 + 1e-6) & (res.t < t1 - 1e-6)
    assert np.max(np.abs(res["vel(m)"][k] - 0.1)) < 1e-7
    # it slips when the spring force reaches fs: x = fs/k at breakaway (from the wall side)
    assert abs(abs(res.at("F(Xk)", t1)) - 10.0) < 1e-3


def test_zeno_detection_stops_the_run():
    """A clutch whose engagement is immediately undone by a stiff counter-spring chatters; the
    solver reports it (exit code 1) instead of hanging."""
    model = mn.loads("""chattering friction
Xm  n mass m=1kg
Xf  n force DC 15
Xc  n 0 coulomb fc=20 fs=10
.tran 1m 0.1
""")
    with pytest.raises(SimulationError):
        model.tran(0.1, uic=True)
