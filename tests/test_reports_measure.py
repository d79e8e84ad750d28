"""``.meas`` evaluation against closed forms, and ngspice's print format."""
from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from mechanet.errors import InputError, Loc
from mechanet.netlist.circuit import Measure
from mechanet.reports.measure import (crossings, evaluate, format_measure_line,
                                      format_measures, write_json)
from mechanet.solvers.result import Result
from ngspice_util import have_ngspice, run_ngspice, run_ngspice_log

A, F = 2.0, 5.0


def _grid(n=4001, seed=0):
    """A non-uniform time grid on [0, 1] (random steps, like a variable-step solver)."""
    rng = np.random.default_rng(seed)
    steps = rng.uniform(0.2, 1.8, n - 1)
    return np.concatenate([[0.0], np.cumsum(steps) / steps.sum()])


def _result(t=None):
    t = _grid() if t is None else t
    return Result("tran", t, {
        "v(out)": A * np.sin(2 * np.pi * F * t),
        "v(ramp)": 3.0 * t,
        "v(b)": 0.5 + 0 * t,
        "vel(nut)": np.cos(2 * np.pi * F * t),
        "f(xk)": -4.0 * t,
    }, {"v(out)": "V", "v(ramp)": "V", "v(b)": "V", "vel(nut)": "m/s", "f(xk)": "N"})


def ev(result, **kw):
    m = Measure(name=kw.pop("name", "m"), loc=Loc("deck.cir", 7), **kw)
    return evaluate([m], result)


def test_rms_of_sine_is_amplitude_over_sqrt2():
    r = _result()
    got = ev(r, func="rms", expr="v(out)")["m"]
    assert got == pytest.approx(A / math.sqrt(2), rel=1e-5)
    # a window of whole periods
    got = ev(r, func="rms", expr="v(out)", frm=0.2, to=0.6)["m"]
    assert got == pytest.approx(A / math.sqrt(2), rel=1e-5)


def test_avg_of_ramp_and_of_sine():
    r = _result()
    assert ev(r, func="avg", expr="v(ramp)")["m"] == pytest.approx(1.5, rel=1e-12)
    assert ev(r, func="avg", expr="v(ramp)", frm=0.25, to=0.75)["m"] == pytest.approx(1.5,
                                                                                    rel=1e-12)
    assert ev(r, func="avg", expr="v(ramp)", frm=0.1, to=0.3)["m"] == pytest.approx(0.6,
                                                                                   rel=1e-12)
    assert abs(ev(r, func="avg", expr="v(out)")["m"]) < 1e-6


def test_integ_trapezoid_exact_for_piecewise_linear():
    r = _result()
    assert ev(r, func="integ", expr="v(ramp)")["m"] == pytest.approx(1.5, rel=1e-12)
    assert ev(r, func="integ", expr="v(ramp)", frm=0.2, to=0.4)["m"] == pytest.approx(
        1.5 * (0.4**2 - 0.2**2), rel=1e-12)
    # integral of the sine over a quarter period: A/(2*pi*f)
    assert ev(r, func="integ", expr="v(out)", frm=0.0, to=0.05)["m"] == pytest.approx(
        A / (2 * np.pi * F), rel=1e-5)


def test_min_max_pp_with_times():
    r = _result()
    mx = ev(r, func="max", expr="v(out)")
    mn = ev(r, func="min", expr="v(out)")
    assert mx["m"] == pytest.approx(A, rel=1e-5)
    assert mn["m"] == pytest.approx(-A, rel=1e-5)
    # the first maximum is at t = 1/(4f), then every period
    phase = mx.details["m"].at * F - 0.25
    assert abs(phase - round(phase)) < 2e-3
    assert ev(r, func="pp", expr="v(out)")["m"] == pytest.approx(2 * A, rel=1e-5)
    # window end points are interpolated: max of the ramp on [0.1, 0.3] is 0.9 at 0.3
    w = ev(r, func="max", expr="v(ramp)", frm=0.1, to=0.3)
    assert w["m"] == pytest.approx(0.9, rel=1e-12)
    assert w.details["m"].at == pytest.approx(0.3)


def test_find_at_interpolates():
    r = _result()
    assert ev(r, func="find", expr="v(ramp)", at=0.123456)["m"] == pytest.approx(0.370368,
                                                                                rel=1e-12)
    assert ev(r, func="find", expr="f(Xk)", at=0.5)["m"] == pytest.approx(-2.0, rel=1e-12)


def test_find_difference_of_node_voltages():
    r = _result()
    a = ev(r, func="find", expr="v(ramp)-v(b)", at=0.5)["m"]
    b = ev(r, func="find", expr="v(ramp,b)", at=0.5)["m"]
    c = ev(r, func="find", expr="v(ramp,0)", at=0.5)["m"]
    assert a == pytest.approx(1.0) and b == pytest.approx(1.0) and c == pytest.approx(1.5)
    assert ev(r, func="find", expr="2*v(ramp) - v(b)", at=0.5)["m"] == pytest.approx(2.5)


def _sine_crossings(level, kind):
    """Exact crossing times of A*sin(2*pi*F*t) = level on [0, 1]."""
    s = math.asin(level / A) / (2 * math.pi * F)
    half = 1 / (2 * F) - s          # the falling crossing of the first period
    rises = [s + k / F for k in range(int(F) + 1) if 0 < s + k / F <= 1]
    falls = [half + k / F for k in range(int(F) + 1) if 0 < half + k / F <= 1]
    if kind == "rise":
        return rises
    if kind == "fall":
        return falls
    return sorted(rises + falls)


@pytest.mark.parametrize("kind", ["rise", "fall", "cross"])
@pytest.mark.parametrize("n", [1, 2, 3, "last"])
def test_when_nth_crossing_times(kind, n):
    t = _grid(200001)
    r = _result(t)
    level = 1.0
    exact = _sine_crossings(level, kind)
    got = ev(r, func="when", when_lhs="v(out)", when_rhs="1", cross=kind, cross_n=n)["m"]
    want = exact[-1] if n == "last" else exact[n - 1]
    # linear interpolation between samples: error ~ curvature * dt^2
    assert got == pytest.approx(want, abs=1e-8)


def test_when_exact_on_piecewise_linear_signal():
    t = np.array([0.0, 0.1, 0.35, 0.4, 0.7, 1.0])
    y = np.array([0.0, 2.0, 2.0, -1.0, 3.0, 0.0])
    r = Result("tran", t, {"v(x)": y}, {"v(x)": "V"})
    when = lambda **kw: ev(r, func="when", when_lhs="v(x)", when_rhs="1", **kw)["m"]  # noqa
    assert when() == pytest.approx(0.05)
    assert when(cross="fall", cross_n=1) == pytest.approx(0.35 + 0.05 / 3)
    assert when(cross="rise", cross_n=2) == pytest.approx(0.4 + 0.3 / 2)
    assert when(cross="cross", cross_n=4) == pytest.approx(0.7 + 0.3 * 2 / 3)
    assert when(cross="rise", cross_n="last") == pytest.approx(0.55)
    # FROM/TO restrict where crossings are counted
    assert when(cross="rise", cross_n=1, frm=0.2) == pytest.approx(0.55)


def test_when_compares_two_signals_and_find_when():
    r = _result()
    # v(ramp) = 3t reaches v(b) = 0.5 at t = 1/6
    got = ev(r, func="when", when_lhs="v(ramp)", when_rhs="v(b)")["m"]
    assert got == pytest.approx(1 / 6, rel=1e-12)
    fw = ev(r, func="find", expr="f(xk)", when_lhs="v(ramp)", when_rhs="0.5")
    assert fw["m"] == pytest.approx(-4 / 6, rel=1e-12)
    assert fw.details["m"].at == pytest.approx(1 / 6)


def test_no_crossing_is_a_failed_measure():
    r = _result()
    vals = ev(r, name="never", func="when", when_lhs="v(out)", when_rhs="5", cross="rise")
    assert math.isnan(vals["never"])
    assert "never" in vals.failures and "v(out)=5" in vals.failures["never"]
    vals = ev(r, name="fw", func="find", expr="v(ramp)", when_lhs="v(out)", when_rhs="5")
    assert math.isnan(vals["fw"]) and "fw" in vals.failures
    third = ev(r, func="when", when_lhs="v(ramp)", when_rhs="1", cross_n=2)
    assert math.isnan(third["m"])
    assert "failed" in format_measures(third)
    assert format_measures(third, include_failed=False) == ""


def test_input_errors_name_the_measure_and_location():
    r = _result()
    with pytest.raises(InputError) as e:
        ev(r, name="vx", func="avg", expr="v(nowhere)")
    assert "vx" in str(e.value) and "v(nowhere)" in str(e.value)
    assert e.value.loc == Loc("deck.cir", 7)
    with pytest.raises(InputError, match="FROM"):
        ev(r, name="bad", func="rms", expr="v(out)", frm=0.5, to=0.2)
    with pytest.raises(InputError, match="FROM"):
        ev(r, name="bad", func="rms", expr="v(out)", frm=0.5, to=0.5)
    with pytest.raises(InputError, match="outside"):
        ev(r, func="find", expr="v(out)", at=2.0)
    with pytest.raises(InputError, match="unknown function"):
        ev(r, func="deriv", expr="v(out)")
    with pytest.raises(InputError, match="unknown signal"):
        ev(r, func="when", when_lhs="v(zz)", when_rhs="1")


def test_probe_aliases_resolve():
    r = _result()
    # v() works for a mechanical node, as in SPICE
    assert ev(r, func="find", expr="v(nut)", at=0.0)["m"] == pytest.approx(1.0)
    assert ev(r, func="find", expr="vel(nut)", at=0.0)["m"] == pytest.approx(1.0)
    assert ev(r, func="find", expr="i(xk)", at=0.25)["m"] == pytest.approx(-1.0)


def test_repeated_time_point_jump():
    # a switching event stores two samples at one time: the window starts after the jump
    t = np.array([0.0, 0.5, 0.5, 1.0])
    y = np.array([0.0, 0.0, 1.0, 1.0])
    r = Result("tran", t, {"v(s)": y}, {"v(s)": "V"})
    assert ev(r, func="avg", expr="v(s)")["m"] == pytest.approx(0.5)
    assert ev(r, func="avg", expr="v(s)", frm=0.5)["m"] == pytest.approx(1.0)
    assert ev(r, func="avg", expr="v(s)", to=0.5)["m"] == pytest.approx(0.0)
    assert ev(r, func="when", when_lhs="v(s)", when_rhs="0.5")["m"] == pytest.approx(0.5)


def test_crossings_helper():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    d = np.array([-1.0, 1.0, -1.0, 0.0])
    assert list(crossings(t, d, "rise")) == [0.5, 3.0]
    assert list(crossings(t, d, "fall")) == [1.5]
    assert list(crossings(t, d, "cross")) == [0.5, 1.5, 3.0]


def test_format_lines():
    assert format_measure_line("vavg", "avg", 0.6321206, 1e-3, 2e-3) == (
        "vavg                =  6.321206e-01 from=  1.000000e-03 to=  2.000000e-03")
    assert format_measure_line("vrms", "rms", 0.838209, 0.0, 5e-3) == (
        "vrms                =   8.38209e-01 from=  0.00000e+00 to=  5.00000e-03")
    assert format_measure_line("tw", "when", 6.93649e-4) == "tw                  =   6.93649e-04"
    assert format_measure_line("vmax", "max", 0.993259, at=5e-3) == (
        "vmax                =  9.932590e-01 at=  5.000000e-03")
    assert format_measure_line("vat", "find", -0.5) == "vat                 =  -5.000000e-01"
    assert format_measure_line("a_very_long_measure_name", "find", 1.0) == (
        "a_very_long_measure_name=  1.000000e+00")


def test_write_json(tmp_path):
    r = _result()
    vals = evaluate([Measure("a", "avg", expr="v(ramp)"),
                     Measure("w", "when", when_lhs="v(ramp)", when_rhs="9")], r)
    write_json(vals, tmp_path / "m.json")
    data = json.loads((tmp_path / "m.json").read_text())
    assert data["a"] == pytest.approx(1.5) and data["w"] is None
    assert "w" in data["_failed"]


# ----------------------------------------------------------------------------- against ngspice

RC_CIRCUIT = """V1 1 0 PULSE(0 1 0 1u 1u 10 20)
R1 1 2 1k
C1 2 0 1u
.tran 10u 5m
"""

RC_DECK = "RC measures\n" + RC_CIRCUIT + """.meas tran vavg AVG v(2) FROM=1m TO=2m
.meas tran vrms RMS v(2)
.meas tran vrmsw RMS v(2) FROM=0.5m TO=3m
.meas tran vmin MIN v(2) FROM=1m TO=2m
.meas tran vmax MAX v(2)
.meas tran vpp PP v(2)
.meas tran vint INTEG v(2) FROM=0 TO=3m
.meas tran vat FIND v(2) AT=1m
.meas tran tw WHEN v(2)=0.5
.meas tran tfall WHEN v(1)=0.5 RISE=1
.meas tran tlast WHEN v(2)=0.25 CROSS=LAST
.meas tran vf FIND v(1) WHEN v(2)=0.5
.meas tran iavg AVG i(V1)
.end
"""

MEASURES = [
    Measure("vavg", "avg", expr="v(2)", frm=1e-3, to=2e-3),
    Measure("vrms", "rms", expr="v(2)"),
    Measure("vrmsw", "rms", expr="v(2)", frm=0.5e-3, to=3e-3),
    Measure("vmin", "min", expr="v(2)", frm=1e-3, to=2e-3),
    Measure("vmax", "max", expr="v(2)"),
    Measure("vpp", "pp", expr="v(2)"),
    Measure("vint", "integ", expr="v(2)", frm=0.0, to=3e-3),
    Measure("vat", "find", expr="v(2)", at=1e-3),
    Measure("tw", "when", when_lhs="v(2)", when_rhs="0.5"),
    Measure("tfall", "when", when_lhs="v(1)", when_rhs="0.5", cross="rise"),
    Measure("tlast", "when", when_lhs="v(2)", when_rhs="0.25", cross="cross", cross_n="last"),
    Measure("vf", "find", expr="v(1)", when_lhs="v(2)", when_rhs="0.5"),
    Measure("iavg", "avg", expr="i(v1)"),
]

_LINE = re.compile(r"^(\S+)\s*=\s+(\S+)(.*)$")
_TAIL = re.compile(r"(from|to|at)=\s+(\S+)")


def _ngspice_measure_lines(log: str) -> dict[str, str]:
    out, on = {}, False
    for ln in log.splitlines():
        if "Measurements for Transient Analysis" in ln:
            on = True
            continue
        if on:
            if not ln.strip():
                if out:
                    break
                continue
            m = _LINE.match(ln)
            if m:
                out[m.group(1)] = ln.rstrip()
    return out


@pytest.mark.skipif(not have_ngspice(), reason="ngspice not installed")
def test_format_matches_ngspice_output(tmp_path):
    """Parse ngspice's .meas lines, re-print the same numbers with our formatter: same text."""
    lines = _ngspice_measure_lines(run_ngspice_log(RC_DECK, tmp_path, "meas"))
    funcs = {m.name: m.func for m in MEASURES}
    assert set(lines) == set(funcs), lines
    for name, line in lines.items():
        m = _LINE.match(line)
        tails = {k: float(v) for k, v in _TAIL.findall(m.group(3))}
        ours = format_measure_line(name, funcs[name], float(m.group(2)), tails.get("from"),
                                   tails.get("to"), tails.get("at"))
        assert ours == line


@pytest.mark.skipif(not have_ngspice(), reason="ngspice not installed")
def test_values_match_ngspice_on_its_own_waveforms(tmp_path):
    """Our evaluate() on ngspice's time grid gives ngspice's numbers (and prints the same
    lines where ngspice's window ends on our FROM/TO)."""
    log = run_ngspice_log(RC_DECK, tmp_path, "meas")
    lines = _ngspice_measure_lines(log)
    ng = {k: float(_LINE.match(v).group(2)) for k, v in lines.items()}
    deck = "\n".join(ln for ln in RC_DECK.splitlines() if not ln.lower().startswith(".meas"))
    vec = run_ngspice(deck, tmp_path, ["v(1)", "v(2)", "i(V1)"], name="wave")
    r = Result("tran", vec["time"], {"v(1)": vec["v(1)"], "v(2)": vec["v(2)"],
                                     "i(v1)": vec["i(V1)"]},
               {"v(1)": "V", "v(2)": "V", "i(v1)": "A"})
    ours = evaluate(MEASURES, r)
    # ngspice's AVG/MIN window ends on the first sample at or after TO; ours exactly at TO.
    loose = {"vavg": 5e-3, "vmin": 5e-3, "iavg": 5e-3, "vrmsw": 5e-3, "vint": 5e-3}
    for name, value in ng.items():
        assert ours[name] == pytest.approx(value, rel=loose.get(name, 1e-4), abs=1e-12), name
    text = format_measures(ours)
    for name in ("vrms", "vmax", "vpp", "vat", "tw", "tfall", "tlast", "vf"):
        assert lines[name] in text


def test_general_expressions_of_probes():
    r = _result()
    # power-like product and a function of a probe
    got = ev(r, func="avg", expr="v(ramp)*i(xk)")["m"]       # 3t * -4t -> -12/3
    assert got == pytest.approx(-4.0, rel=1e-5)
    got = ev(r, func="avg", expr="abs(v(out))")["m"]
    assert got == pytest.approx(2 * A / math.pi, rel=1e-5)
    with pytest.raises(InputError, match="unknown name"):
        ev(r, func="avg", expr="v(out)*bogus")


E2E_DECK = "RC measures end to end\n" + RC_CIRCUIT + """.meas tran vavg AVG v(2) FROM=1m TO=2m
.meas tran vrms RMS v(2)
.meas tran vmax MAX v(2)
.meas tran vint INTEG v(2) FROM=0 TO=3m
.meas tran vat FIND v(2) AT=1m
.meas tran tw WHEN v(2)=0.5
.meas tran vf FIND i(V1) WHEN v(2)=0.5
.meas tran pw AVG par('v(2)*i(V1)')
.end
"""


@pytest.mark.skipif(not have_ngspice(), reason="ngspice not installed")
def test_end_to_end_netlist_measures_match_ngspice(tmp_path):
    """Parse a deck with .meas lines, simulate with mechanet, evaluate: ngspice's values."""
    import mechanet.api as mn

    model = mn.loads(E2E_DECK, name="e2e.cir")
    res = model.run()[0]
    ours = evaluate(model.circuit.measures, res)
    lines = _ngspice_measure_lines(run_ngspice_log(E2E_DECK, tmp_path, "e2e"))
    assert set(lines) == set(ours)
    for name, line in lines.items():
        theirs = float(_LINE.match(line).group(2))
        assert ours[name] == pytest.approx(theirs, rel=2e-3), name
    text = format_measures(ours).splitlines()
    assert [ln.split("=")[0] for ln in text] == [ln.split("=")[0] for ln in lines.values()]
