"""Transient results against closed-form solutions.

Tolerance: 1e-4 of the peak ("relative" = max|sim - exact| / max|exact|), as the issue asks;
the decks set reltol = 1e-6, so the integrator's error (~reltol x a few) sits well inside it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import mechanet.api as mn

EX = Path(__file__).resolve().parents[1] / "examples"


def rel(sim, exact):
    return np.max(np.abs(sim - exact)) / np.max(np.abs(exact))


def test_rc_step():
    res = mn.simulate(EX / "rc_step.cir")[0]
    t = res.t
    exact = np.where(t > 1e-9, 1 - np.exp(-(t - 1e-9) / 1e-3), 0.0)
    assert rel(res["v(out)"], exact) < 1e-4
    assert res.unit("v(out)") == "V"


def test_rlc_series_underdamped():
    res = mn.simulate(EX / "rlc_series.cir")[0]
    R, L, C = 10.0, 10e-3, 1e-6
    a = R / (2 * L)
    w0 = 1 / np.sqrt(L * C)
    wd = np.sqrt(w0**2 - a**2)
    t = np.maximum(res.t - 1e-9, 0)
    exact = 1 - np.exp(-a * t) * (np.cos(wd * t) + a / wd * np.sin(wd * t))
    assert rel(res["v(b)"], exact) < 1e-4


def test_mass_spring_damper_mechanical_names_and_units():
    res = mn.simulate(EX / "mass_spring_damper.cir")[0]
    m, k, b, F = 20.0, 1.2e6, 2e3, 100.0
    wn = np.sqrt(k / m)
    z = b / (2 * np.sqrt(k * m))
    wd = wn * np.sqrt(1 - z**2)
    t = np.maximum(res.t - 0.5e-6, 0)  # the force ramps over 1 us; centre of the ramp
    x = F / k * (1 - np.exp(-z * wn * t) * (np.cos(wd * t) + z / np.sqrt(1 - z**2)
                                            * np.sin(wd * t)))
    assert rel(res["pos(body)"], x) < 1e-4
    assert res.unit("vel(body)") == "m/s"
    assert res.unit("pos(body)") == "m"
    assert res.unit("F(Xk)") == "N"
    # spring force = k * x (the inductor current of the analogy)
    assert rel(res["F(Xk)"], k * x) < 1e-4


def test_gear_reflects_inertia_by_ratio_squared():
    res = mn.simulate(EX / "gear_train.cir")[0]
    J = 0.01 + 4**2 * 2.5e-3
    t = res.t
    k = t > 1e-3
    # torque 1 N*m after a 1 us ramp: w_in = (t - 0.5us) / J
    assert rel(res["w(in)"][k], (t[k] - 0.5e-6) / J) < 1e-4
    assert np.allclose(res["w(out)"], 4 * res["w(in)"], rtol=1e-9, atol=1e-12)
    assert res.unit("w(in)") == "rad/s"
    assert res.unit("T(Xg)") == "N*m"


def test_clutch_freewheel_decay_closed_form():
    res = mn.simulate(EX / "clutch_flywheel.cir")[0]
    J, b = 0.01, 5e-3
    # Engaged: T = J*dw/dt + b*w with w = 10 sin(2 pi t); it falls to zero (clutch opens) at
    # tan(2 pi t) = -2 pi J / b.
    t_off = (np.pi - np.arctan(2 * np.pi * J / b)) / (2 * np.pi)
    offs = [e.time for e in res.events if e.after == "off"]
    assert abs(offs[0] - t_off) < 1e-6
    w_off = 10 * np.sin(2 * np.pi * t_off)
    ons = [e.time for e in res.events if e.after == "on" and e.time > t_off]
    t = res.t
    k = (t > t_off + 1e-6) & (t < ons[0] - 1e-6)
    exact = w_off * np.exp(-b / J * (t[k] - t_off))
    assert rel(res["w(fw)"][k], exact) < 1e-4
    # while freewheeling the flywheel is faster than the input and the clutch carries no torque
    assert np.all(res["w(fw)"][k] >= res["w(in)"][k] - 1e-9)
    assert np.max(np.abs(res["T(Xc)"][k])) < 1e-6


def test_mass_on_position_source_index_reduced_exactly():
    """A mass driven directly by a displacement source: the force is m*x''(t) exactly (index
    reduction with the source's second derivative), not a numerical derivative."""
    res = mn.loads("""mass on a shaker
Xp  n position SIN(0 4mm 2)
Xm  n mass m=20kg
.tran 1m 1
""").tran(1.0)
    w = 2 * np.pi * 2
    exact = -20 * 4e-3 * w**2 * np.sin(w * res.t)     # force the source applies
    assert rel(res["F(Xp)"], exact) < 1e-9
    assert rel(res["vel(n)"], 4e-3 * w * np.cos(w * res.t)) < 1e-9


def test_stick_slip_breakaway_and_sliding():
    """A 10 kg block with fs = 30 N, fc = 20 N pushed by a force ramp 0 -> 50 N in 1 s: stuck
    until F = fs at t = 0.6 s, then a = (F(t) - fc)/m."""
    model = mn.loads("""stick-slip block
Xm  n mass m=10kg
Xf  n force PWL(0 0 1 50)
Xc  n 0 coulomb fc=20 fs=30
.options reltol=1e-7
.tran 1m 1
""")
    res = model.tran(1.0)
    t = res.t
    slip = [e.time for e in res.events if e.after == "slip+"]
    assert abs(slip[0] - 0.6) < 1e-6
    k = t > 0.6
    tt = t[k] - 0.6
    # v(t) = int (50 t - 20)/10 dt from 0.6 = (25 (t^2 - 0.36) - 20 (t - 0.6)) / 10
    exact = (25 * (t[k]**2 - 0.36) - 20 * tt) / 10
    assert rel(res["vel(n)"][k], exact) < 1e-5
    assert np.max(np.abs(res["vel(n)"][~k])) < 1e-9


def test_parameter_change_does_not_recompile(monkeypatch):
    model = mn.load(EX / "rc_step.cir")
    import mechanet.solvers.compile as comp

    calls = []
    monkeypatch.setattr(comp, "generate_source", lambda *a: calls.append(a) or "")
    r1 = model.tran(5e-3)
    model.set("R1.r", 2e3)
    r2 = model.tran(5e-3)
    assert calls == []
    assert abs(r1.at("v(out)", 1e-3) - (1 - np.exp(-1))) < 1e-4
    assert abs(r2.at("v(out)", 2e-3) - (1 - np.exp(-1))) < 1e-4
    # a .param override re-elaborates to the same structure: the kernels come from the cache
    m2 = mn.load(EX / "rc_step.cir", params={"rval": 5e3})
    assert m2.kernels is model.kernels
    from mechanet.errors import InputError

    with pytest.raises(InputError, match="out of range"):
        model.set("R1.r", -5.0)


def test_operating_point_divider():
    model = mn.loads("""divider
V1 in 0 DC 10
R1 in out 3k
R2 out 0 1k
.op
""")
    res = model.op()
    assert abs(res["v(out)"][0] - 2.5) < 1e-9
    assert abs(res["i(V1)"][0] + 10 / 4e3) < 1e-12


def test_dc_sweep():
    model = mn.loads("""sweep
V1 in 0 DC 0
R1 in out 1k
D1 out 0 DX
.model DX D(IS=1e-14 N=1)
.dc V1 0 1 0.25
""")
    res = model.dc("V1", 0, 1, 0.25)
    assert list(np.round(res.sweep, 9)) == [0, 0.25, 0.5, 0.75, 1.0]
    vd = res["v(out)"]
    i = (res.sweep - vd) / 1e3
    vt = 1.380649e-23 * 300.15 / 1.602176634e-19
    assert np.allclose(i[1:], 1e-14 * (np.exp(vd[1:] / vt) - 1) + 1e-12 * vd[1:], rtol=1e-6)


@pytest.mark.parametrize("fs", [10.0])
def test_chatter_is_reported(fs):
    """fs < fc makes stick and slip both inconsistent under a 15 N push: the solver must say
    so (exit code 1 in the CLI) rather than hang or return a wrong answer."""
    from mechanet.errors import SimulationError

    model = mn.loads(f"""chatter
Xm  n mass m=1kg
Xf  n force DC 15
Xc  n 0 coulomb fc=20 fs={fs}
.tran 1m 0.1
""")
    with pytest.raises(SimulationError) as e:
        model.tran(0.1)
    assert "consistent mode" in str(e.value) or "Zeno" in str(e.value)
