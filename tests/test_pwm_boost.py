"""The switched (PWM-level) boost ``boost_pwm`` against the averaged ``boost``.

Circuit: a 20 V source behind 1 ohm feeds the converter's 220 uF input capacitor; V_ref is a
slow sine between 9 and 15 V (1 Hz); the converter delivers into a 470 uF bus capacitor, the
averaged charger (bus held near 48 V) and the 22.2 V battery.  Both converters have identical
parameters (the library defaults: L = 100 uH, rl = 0.05 ohm, kp = 0.02, ki = 20, tt = 1 ms,
V_open = 7 V) and stay in continuous conduction (inductor current 5..11 A, ripple 3.5..5.2 A
peak to peak).  The switched model runs at the default fsw = 20 kHz: 2 s are 40,000 PWM periods,
about 1.4 million BDF steps, ~10 s compiled (plus the numba compilation in a fresh kernel cache).

The bus power is measured where it is smooth (charger intake + change of the bus capacitor's
energy, and the converter's input power minus its rl loss): the bus current (1 - q)*i jumps at
every gate edge, and its trapezoidal average over the solver's points carries a bias of
O(edge step) (about -0.1 % at reltol 1e-4).
"""
import os
import time

import numpy as np
import pytest
import sympy as sp

import mechanet.api as mn
from mechanet.solvers import structure
from mechanet.solvers.mna import assemble

FSW = 20e3
L, RL, CBUS = 100e-6, 0.05, 470e-6
TSTOP = 2.0
NET = """boost {kind}
V1 s 0 DC 20
R1 s p 1
Cin p 0 220u
Vr ref 0 {vref}
Xb p bus ref {kind}
Cbus bus 0 470u
Xc bus bat charger
Xbat bat battery
.end
"""


def _avg(t, y, a=0.0, b=None):
    """Time average of y over [a, b] (trapezoid on the solver's points)."""
    b = t[-1] if b is None else b
    k = (t >= a) & (t <= b)
    return float(np.trapezoid(y[k], t[k]) / (t[k][-1] - t[k][0]))


def _run(kind, vref, tstop):
    pwm = kind == "boost_pwm"
    c0 = time.perf_counter()
    model = mn.loads(NET.format(kind=kind, vref=vref), jit=pwm)
    # tmax = T/10: no step can hold a whole on or off interval while 0.1 < d < 0.9
    res = model.tran(tstop, tmax=1 / (10 * FSW) if pwm else 0.0, uic=True)
    res.stats["wall"] = time.perf_counter() - c0
    t = res.t
    ecb = 0.5 * CBUS * res["v(bus)"] ** 2
    i = res["iin(xb)"]
    out = {"res": res, "t": t, "i": i, "vin": res["v(p)"], "d": res["d(xb)"],
           "err": res["v(p)"] - res["vset(xb)"], "vset": res["vset(xb)"],
           # bus side: charger intake + d/dt of the bus capacitor's energy
           "pbus": _avg(t, res["pbus(xc)"]) + (ecb[-1] - ecb[0]) / (t[-1] - t[0]),
           # converter side: v_in*i - rl*i^2 - d/dt (L i^2/2)
           "pconv": _avg(t, res["v(p)"] * i - RL * i * i)
           - 0.5 * L * (i[-1] ** 2 - i[0] ** 2) / (t[-1] - t[0]),
           "prl": _avg(t, RL * i * i)}
    if pwm:
        out["q"] = res["q(xb)"]
    return out


@pytest.fixture(scope="module")
def runs():
    saved = os.environ.get("MECHANET_JIT")
    try:
        out = {"avg": _run("boost", "SIN(12 3 1)", TSTOP),
               "pwm": _run("boost_pwm", "SIN(12 3 1)", TSTOP),
               "avg_open": _run("boost", "DC 5", 0.5),
               "pwm_open": _run("boost_pwm", "DC 5", 0.5)}
    finally:    # mn.loads(jit=...) sets MECHANET_JIT for the process: restore it
        if saved is None:
            os.environ.pop("MECHANET_JIT", None)
        else:
            os.environ["MECHANET_JIT"] = saved
    s = out["pwm"]["res"].stats
    print(f"\nboost_pwm, {TSTOP:g} s at {FSW:g} Hz: {s['steps']} steps, {s['rejected']} "
          f"rejected, integration {s['seconds']:.1f} s, load + run {s['wall']:.1f} s; "
          f"boost: {out['avg']['res'].stats['wall']:.1f} s")
    return out


def _system(kind):
    circuit = mn.parses(NET.format(kind=kind, vref="DC 12"))
    return assemble(circuit, structure.fixed_nodes(circuit))


def test_same_control_law():
    """boost and boost_pwm build the identical PI law: the same d and V_set expressions and
    the same integrator equation, symbol for symbol."""
    a, b = _system("boost"), _system("boost_pwm")
    for name in ("d(xb)", "vset(xb)"):
        assert sp.srepr(a.outputs[name][0]) == sp.srepr(b.outputs[name][0])
    rows = []
    for s in (a, b):
        iz = s.names.index("Xb.z")
        (r,) = [r for r in range(s.n) if s.M[r, iz] != 0]
        rows.append(sp.srepr(s.f[r]))
    assert rows[0] == rows[1]


def test_average_power_agrees(runs):
    a, p = runs["avg"], runs["pwm"]
    print(f"\nP_bus: averaged {a['pbus']:.4f} W, switched {p['pbus']:.4f} W "
          f"({p['pbus'] / a['pbus'] - 1:+.3%}); converter side {a['pconv']:.4f} / "
          f"{p['pconv']:.4f} W; rl loss {a['prl']:.4f} / {p['prl']:.4f} W")
    assert abs(p["pbus"] / a["pbus"] - 1) < 0.02
    # each model's bus power measured on both sides of the converter agrees (its equations
    # deliver what they draw, minus the rl loss)
    for r in (a, p):
        assert abs(r["pconv"] / r["pbus"] - 1) < 1e-3
        assert r["res"].energy.relative_error < 1e-3
    # The difference is the ripple's extra conduction loss rl*<di_pp^2>/12 (within 20 %),
    # with di_pp = (v_in - rl*i)*d/(L*fsw) from the averaged waveforms.
    t = a["t"]
    dipp = (a["vin"] - RL * a["i"]) * a["d"] / (L * FSW)
    extra = _avg(t, RL * dipp ** 2 / 12)
    print(f"ripple loss predicted {extra:.4f} W, rl-loss difference {p['prl'] - a['prl']:.4f}"
          f" W, bus-power difference {a['pbus'] - p['pbus']:.4f} W")
    assert p["prl"] - a["prl"] == pytest.approx(extra, rel=0.2)
    assert a["pbus"] - p["pbus"] == pytest.approx(extra, rel=0.2)


def test_input_voltage_tracking(runs):
    """Both regulate v_in to V_ref: the mean tracking error after the start-up (t > 0.2 s)
    is below 0.05 V for both and the two agree within 0.01 V; the switched input also carries
    its ripple (v_in ripple ~ di_pp/(8*fsw*Cin) ~ 0.15 V)."""
    a, p = runs["avg"], runs["pwm"]
    ma, mp = _avg(a["t"], a["err"], 0.2), _avg(p["t"], p["err"], 0.2)
    ra = np.sqrt(_avg(a["t"], a["err"] ** 2, 0.2))
    rp = np.sqrt(_avg(p["t"], p["err"] ** 2, 0.2))
    print(f"\nmean v_in - V_set: averaged {ma * 1e3:.2f} mV, switched {mp * 1e3:.2f} mV; "
          f"RMS {ra * 1e3:.2f} / {rp * 1e3:.2f} mV")
    assert abs(ma) < 0.05 and abs(mp) < 0.05
    assert abs(mp - ma) < 0.01
    assert rp < 0.2


@pytest.mark.parametrize("tc", [0.25, 0.5, 0.75, 1.25, 1.75])
def test_inductor_ripple(runs, tc):
    """Peak-to-peak inductor current in each of 40 PWM periods around tc against
    v_in*d/(L*fsw) (v_in, d: their averages over the period): every period within 10 %.  Their
    mean against the piecewise-linear value with the rl drop, (v_in - rl*i)*d/(L*fsw), within
    1 %.  (Single periods scatter by -1..+4 % around it at reltol 1e-4: the gate edges are
    resolved to ~1e-3 of a period, and that duty jitter moves single periods; 40 average it
    out.)"""
    p = runs["pwm"]
    t, i = p["t"], p["i"]
    k0 = round(tc * FSW)
    pp, simple, with_rl = [], [], []
    for k in range(k0 - 20, k0 + 20):
        a, b = k / FSW, (k + 1) / FSW
        sel = (t >= a) & (t <= b)
        pp.append(i[sel].max() - i[sel].min())
        vin, d, im = (_avg(t, y, a, b) for y in (p["vin"], p["d"], i))
        simple.append(vin * d / (L * FSW))
        with_rl.append((vin - RL * im) * d / (L * FSW))
    pp, simple, with_rl = map(np.array, (pp, simple, with_rl))
    print(f"\nt = {tc} s: v_in {_avg(t, p['vin'], k0 / FSW, (k0 + 1) / FSW):.3f} V, ripple "
          f"{pp.mean():.4f} A; v_in*d/(L*fsw) {simple.mean():.4f} A (single periods "
          f"{np.min(pp / simple) - 1:+.2%}..{np.max(pp / simple) - 1:+.2%}); with the rl drop "
          f"{with_rl.mean():.4f} A ({pp.mean() / with_rl.mean() - 1:+.2%}; single periods "
          f"{np.min(pp / with_rl) - 1:+.2%}..{np.max(pp / with_rl) - 1:+.2%})")
    assert np.all(np.abs(pp / simple - 1) < 0.10)
    assert pp.mean() == pytest.approx(with_rl.mean(), rel=0.01)


def test_gate_duty_and_edges(runs):
    """The gate is on from every k/fsw until the carrier reaches d; the edges are not located
    events, the step control brackets each one between two points: after the start-up every
    such bracket is below 2 % of the period (the duty resolution) and the on-time measured to
    the bracket's middle equals d there within that bracket."""
    p = runs["pwm"]
    t, q, d = p["t"], p["q"], p["d"]
    T = 1 / FSW
    e = np.flatnonzero(np.diff(q) != 0)
    e = e[t[e] > 0.2]
    width = (t[e + 1] - t[e]) / T
    off = e[q[e] > q[e + 1]]
    on = e[q[e] < q[e + 1]]
    n_per = int((t[-1] - 0.2) * FSW)
    print(f"\nedge brackets / T: median {np.median(width):.2e}, max {width.max():.2e}; "
          f"{len(on)} on and {len(off)} off edges in {n_per} periods")
    assert abs(len(on) - n_per) <= 1 and abs(len(off) - n_per) <= 1
    assert width.max() < 0.02
    # on-edges bracket k/fsw
    k = np.round(t[on + 1] * FSW)
    assert np.all((t[on] <= k * T * (1 + 1e-12)) & (t[on + 1] >= k * T * (1 - 1e-12)))
    tm = 0.5 * (t[off] + t[off + 1])
    ton = tm * FSW - np.floor(tm * FSW)
    dm = 0.5 * (d[off] + d[off + 1])
    assert np.all(np.abs(ton - dm) <= 0.5 * width[q[e] > q[e + 1]] + 1e-4)


def test_open_voltage_hold(runs):
    """V_ref = 5 V < V_open = 7 V: both converters hold the input at 7 V (the source then
    gives (20 - 7)/1 = 13 A) and deliver the same power (within 2 %)."""
    for key in ("avg_open", "pwm_open"):
        r = runs[key]
        assert np.all(r["vset"] == 7.0)
        vin = _avg(r["t"], r["vin"], 0.2)
        print(f"\n{key}: mean v_in over 0.2..0.5 s {vin:.4f} V, P_bus {r['pbus']:.3f} W")
        assert vin == pytest.approx(7.0, abs=0.02)
    a, p = runs["avg_open"], runs["pwm_open"]
    assert abs(p["pbus"] / a["pbus"] - 1) < 0.02
