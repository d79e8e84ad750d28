"""Periodic steady state (`.options periodic=...`, `Model.tran(periodic=...)`, `--periodic`).

The linear case is a mass on a damper driven by a sinusoidal force, m v' = F0 sin(w t) - b v:
one real pole, tau = m/b = 0.3 s = 3 periods of the 10 Hz drive, so the start-up transient
c exp(-t/tau) shrinks by q = exp(-P/tau) = 0.7165 per period and everything about the run
(steady amplitude and phase, each period's residual, the number of periods) has a closed form.
"""
from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import mechanet.api as mn
from mechanet.cli import main
from mechanet.errors import InputError, SimulationWarning

EX = Path(__file__).resolve().parents[1] / "examples"

M, B, F0, FREQ = 0.3, 1.0, 1.0, 10.0
P = 1.0 / FREQ
TAU = M / B
W = 2 * math.pi * FREQ
AMP = F0 / math.hypot(B, W * M)          # steady velocity amplitude, m/s
PHI = -math.atan2(W * M, B)              # steady phase of the velocity against the force
C0 = -AMP * math.sin(PHI)                # transient: v(0) = 0 at the operating point
Q = math.exp(-P / TAU)

DECK = """mass on a damper driven by a sinusoidal force (tau = 3 periods)
Xm  body mass   m=0.3kg
Xb  body 0 damper b=1
Xf  body force  SIN(0 1 10)
.options reltol=1e-6 {opts}
.tran 1m 20
{extra}
.end
"""


def deck(opts: str = "periodic=0.1 periodic_tol=1e-4 periodic_max=100", extra: str = "") -> str:
    return DECK.format(opts=opts, extra=extra)


def v_exact(t):
    return AMP * np.sin(W * t + PHI) + C0 * np.exp(-t / TAU)


def pos_exact(t):
    return -AMP / W * (np.cos(W * t + PHI) - math.cos(PHI)) + C0 * TAU * (1 - np.exp(-t / TAU))


def residual_exact(n: int, tol: float = 1e-4, abstol: float = 1e-9) -> float:
    """The solver's residual after period n (periodic_residual on the exact waveforms): the
    largest difference between periods n and n-1, over the largest |v| in both."""
    p = np.linspace(0.0, P, 20001)
    a, b = v_exact((n - 2) * P + p), v_exact((n - 1) * P + p)
    scale = max(np.max(np.abs(a)), np.max(np.abs(b)))
    return float(np.max(np.abs(b - a)) / (scale + abstol / tol))


def fit_sine(t, y):
    """Amplitude and phase of the fundamental (least squares on sin, cos and a constant)."""
    A = np.column_stack([np.sin(W * t), np.cos(W * t), np.ones_like(t)])
    (s, c, _), *_ = np.linalg.lstsq(A, y, rcond=None)
    return math.hypot(s, c), math.atan2(c, s)


def test_linear_steady_state_amplitude_phase_and_period_count():
    res = mn.loads(deck()).tran(20)
    per = res.stats["periodic"]
    assert per["converged"] is True and per["limit"] == "converged"
    assert per["period"] == pytest.approx(P, rel=1e-12)
    # Count: the residual after period n is |c| (1 - q) q^(n-2) / S with S ~ AMP (the
    # difference of two periods is largest at their start), so it falls below tol at
    # n = 2 + ceil(ln(|c| (1 - q) / (AMP tol)) / ln(1/q)) = 26; the brief allows +-2.
    n_expected = 2 + math.ceil(math.log(abs(C0) * (1 - Q) / (AMP * 1e-4)) / math.log(1 / Q))
    assert n_expected == 26
    assert abs(per["periods"] - n_expected) <= 2
    assert per["residual"] <= 1e-4
    # Each period's residual against the closed form: 5e-3 covers the step points missing
    # the peak of |v| in the scale (h <= P/50: at most (w h)^2 / 8 = 2e-3) and the
    # integration error (reltol 1e-6) in differences down to 1e-4 of the amplitude
    # (measured: 4e-5).
    for n, r in zip(range(2, per["periods"] + 1), per["residuals"]):
        assert r == pytest.approx(residual_exact(n), rel=5e-3), n
    # Only the last period is kept, on absolute times.
    n = per["periods"]
    assert res.t[0] == pytest.approx((n - 1) * P, abs=1e-12)
    assert res.t[-1] == pytest.approx(n * P, abs=1e-12)
    # Steady amplitude and phase: what is left of the transient at convergence is at most
    # tol * S * q / (1 - q) = 2.5e-4 * AMP (it shrank by q per period and each period's
    # difference is (1 - q) of it): amplitude and phase within twice that, 5e-4 relative /
    # 5e-4 rad (measured: 1.5e-5, 2.3e-5 rad), and the waveform within 1e-3 of AMP.
    v = res["vel(body)"]
    amp, phase = fit_sine(res.t, v)
    assert amp == pytest.approx(AMP, rel=5e-4)
    assert phase == pytest.approx(PHI, abs=5e-4)
    assert np.max(np.abs(v - AMP * np.sin(W * res.t + PHI))) < 1e-3 * AMP
    # The position is integrated from t = 0, not restarted in the kept period: against the
    # closed form within 1e-4 of its own size (trapezoidal integration of v at h <= P/50 on
    # 2.6 s, and the integrator's error, are both below 1e-5 of it).
    x = res["pos(body)"]
    assert np.max(np.abs(x - pos_exact(res.t))) < 1e-4 * np.max(np.abs(x))
    # The energy report covers the kept period: per period the force supplies
    # b AMP^2 P / 2 (= dissipation); the rest of the transient changes it by at most
    # 2 * 2.5e-4 relative (v ~ AMP sin + transient): 1e-3 (measured: 3.8e-4).  The stored
    # energy changes by m v dv with dv <= tol * S: |dE| <= m AMP^2 tol.
    e = res.energy
    assert e.supplied == pytest.approx(B * AMP**2 * P / 2, rel=1e-3)
    assert e.dissipated == pytest.approx(B * AMP**2 * P / 2, rel=1e-3)
    assert abs(e.stored) <= M * AMP**2 * 1e-4
    assert e.relative_error < 1e-5


def test_not_converged_warns_with_the_residual():
    model = mn.loads(deck("periodic=0.1 periodic_tol=1e-4 periodic_max=5"))
    with pytest.warns(SimulationWarning, match=r"residual of 0\.07\d+ > periodic_tol"):
        res = model.tran(20)
    per = res.stats["periodic"]
    assert per["converged"] is False and per["limit"] == "periodic_max"
    assert per["periods"] == 5
    # residual after 5 periods from the closed form (0.0794), 5e-3 as above
    assert per["residual"] == pytest.approx(residual_exact(5), rel=5e-3)
    assert res.t[0] == pytest.approx(4 * P, abs=1e-12)
    # tstop as the limit: 0.35 s holds 3 whole periods
    with pytest.warns(SimulationWarning, match=r"tstop = 0\.35 s"):
        res = mn.loads(deck()).tran(0.35)
    assert res.stats["periodic"]["periods"] == 3
    assert res.stats["periodic"]["limit"] == "tstop"
    assert res.t[-1] == pytest.approx(3 * P, abs=1e-12)


def test_api_overrides_auto_and_keep():
    model = mn.loads(deck("periodic=0.05 periodic_max=3"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = model.tran(20, periodic="auto", periodic_tol=1e-3, periodic_max=60,
                         periodic_keep=3)
    per = res.stats["periodic"]
    assert per["period"] == pytest.approx(P, rel=1e-12) and per["converged"]
    # tol 1e-3: n = 2 + ceil(ln(|c| (1 - q) / (AMP tol)) / ln(1/q)) = 19 (+-2, as above)
    assert abs(per["periods"] - 19) <= 2
    assert res.t[-1] - res.t[0] == pytest.approx(3 * P, abs=1e-12)
    # periodic=0 switches the netlist's option off: a plain run to tstop
    plain = model.tran(0.5, periodic=0)
    assert "periodic" not in plain.stats and plain.t[-1] == pytest.approx(0.5)
    assert plain.t[0] == 0.0


def test_cli_periodic_flags_and_meas_on_the_kept_period(tmp_path, capsys):
    f = tmp_path / "msd.cir"
    f.write_text(deck("", ".meas tran vpp PP vel(body)"))
    out = tmp_path / "msd.csv"
    assert main(["run", str(f), "-o", str(out), "--periodic", "auto", "--periodic-tol",
                 "1e-4", "--periodic-max", "100", "--periodic-keep", "2"]) == 0
    text = capsys.readouterr().out
    assert "periodic: converged after" in text
    meas = json.loads(out.with_suffix(".meas.json").read_text())
    # peak-to-peak over the two kept periods: 2 * AMP within 1e-3 (transient left <= 2.5e-4
    # of AMP, see above; the step points miss the peaks by < 1e-6 at reltol 1e-6 steps)
    assert meas["vpp"] == pytest.approx(2 * AMP, rel=1e-3)
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert rows[0, 0] / P == pytest.approx(round(rows[0, 0] / P), abs=1e-9)
    assert rows[-1, 0] - rows[0, 0] == pytest.approx(2 * P, abs=1e-9)


def test_clutch_flywheel_reaches_its_periodic_state():
    # Input speed 10 sin(2 pi t): the clutch locks the flywheel to it while it rises, the
    # flywheel freewheels (tau = J/b = 2 s) after the peak.  Period 1 starts from rest; from
    # t = 1 on every period starts freewheeling from the same speed, so periods 2 and 3 agree.
    model = mn.load(EX / "clutch_flywheel.cir")
    res = model.tran(20, periodic="auto")
    per = res.stats["periodic"]
    assert per["converged"] is True and per["period"] == pytest.approx(1.0)
    assert per["periods"] == 3
    assert per["residuals"][0] > 0.1          # period 1 (from rest) differs from period 2
    # one lock and one release in the kept period
    assert [e.after for e in res.events] == ["on", "off"]
    assert all(2.0 <= e.time <= 3.0 for e in res.events)
    # locked through the peak: the flywheel reaches the input's 10 rad/s (reltol 1e-6)
    assert np.max(res["w(fw)"]) == pytest.approx(10.0, rel=1e-4)
    # over one steady period the flywheel's kinetic energy returns to its start value and
    # the work of the drive is the bearing loss (+ tolerance-level impacts): the stored term
    # is 1e-7 of the work at most, the balance error as in every run
    e = res.energy
    assert abs(e.stored) < 1e-7 * e.supplied
    assert e.relative_error < 1e-5


def test_option_errors_exit_2_with_the_line(tmp_path, capsys):
    cases = {
        "periodic=0": "periodic = 0 s must be > 0",
        "periodic=-2m": "must be > 0",
        "periodic=0.1 periodic_keep=60": "periodic_keep = 60 is more than periodic_max = 50",
        "periodic=0.1 periodic_max=3 periodic_keep=4": "periodic_keep = 4 is more than",
        "periodic=0.1 periodic_max=2.5": "periodic_max = 2.5 must be an integer >= 2",
        "periodic=0.1 periodic_tol=0": "periodic_tol = 0 must be in (0, 1)",
    }
    for opts, words in cases.items():
        f = tmp_path / "bad.cir"
        f.write_text(deck(opts))
        assert main(["run", str(f), "-q", "-o", str(tmp_path / "o.csv")]) == 2, opts
        err = capsys.readouterr().err
        assert "bad.cir:5:" in err and words in err, (opts, err)
    # tstop too short for two periods: an input error too (no line: it combines two cards)
    f = tmp_path / "short.cir"
    f.write_text(deck("periodic=0.1").replace(".tran 1m 20", ".tran 1m 0.15"))
    assert main(["run", str(f), "-q", "-o", str(tmp_path / "o.csv")]) == 2
    assert "leaves room for 1 period(s)" in capsys.readouterr().err
    # command-line values are checked by argparse (exit 2 naming the flag)
    f.write_text(deck(""))
    assert main(["run", str(f), "-q", "--periodic", "0.1", "--periodic-keep", "0"]) == 2
    assert "--periodic-keep" in capsys.readouterr().err
    assert main(["run", str(f), "-q", "--periodic", "-1"]) == 2
    assert "the period must be > 0" in capsys.readouterr().err


def test_auto_needs_one_common_fundamental():
    two = deck("periodic=auto").replace(
        "Xf  body force  SIN(0 1 10)",
        "Xf  body force  SIN(0 1 10)\nXg  body force  PULSE(0 1 0 1m 1m 10m 30m)")
    with pytest.raises(InputError, match="no common fundamental"):
        mn.loads(two).tran(20)
    # a harmonic (30 Hz) shares the 10 Hz fundamental
    harm = deck("periodic=auto periodic_max=2").replace(
        "Xf  body force  SIN(0 1 10)", "Xf  body force  SIN(0 1 10)\nXg  body force  SIN(0 1 30)")
    with pytest.warns(SimulationWarning):
        assert mn.loads(harm).tran(20).stats["periodic"]["period"] == pytest.approx(P)
    none = deck("periodic=auto").replace("SIN(0 1 10)", "DC 1")
    with pytest.raises(InputError, match="no source repeats"):
        mn.loads(none).tran(20)
