"""``mechanet sweep``: grid syntax, per-point values against direct Model runs and closed forms,
``.meas PARAM``, restart after a kill, process pool and Dask executors giving the same numbers."""
from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import mechanet.api as mn
from mechanet.cli import main
from mechanet.errors import InputError
from mechanet.reports.measure import evaluate, format_measures, measure_units
from mechanet.sweeps import Grid, load_results, parse_axis, run_sweep
from mechanet.sweeps import runner

# RC charged by a 1 V step: v(out) = 1 - exp(-t/RC); the source delivers
# E_in(t) = C*(1 - exp(-t/RC)) (V = 1), of which C*v^2/2 is stored, so
# estore/ein = (1 - exp(-t/RC))/2.
RC = """RC step
.param rval=1k cval=1u
V1 in 0 PULSE(0 1 0 1n 1n 10 20)
R1 in out {rval}
C1 out 0 {cval}
.options reltol=1e-5
.tran 10u 2m
.meas tran vend FIND v(out) AT=1m
.meas tran ein INTEG {v(in)*i(R1)} TO=1m
.meas tran pin AVG {v(in)*i(R1)} TO=1m
.meas tran estore PARAM='0.5*cval*vend^2'
.meas tran eta PARAM='estore/ein'
.meas tran eta_e PARAM='energy.store.C1/energy.supplied'
.end
"""

# A square wave into an RC: a few thousand steps, ~0.2 s a point (the kill test needs time).
SQUARE = """RC square wave
.param rval=1k cval=1u
V1 in 0 PULSE(0 1 0 1u 1u 50u 100u)
R1 in out {rval}
C1 out 0 {cval}
.options reltol=1e-5
.tran 1u 2m
.meas tran vend FIND v(out) AT=2m
.meas tran pr AVG {v(in,out)*i(R1)} FROM=1m TO=2m
.meas tran pin AVG {v(in)*i(R1)} FROM=1m TO=2m
.meas tran eta PARAM='pr/pin'
.end
"""

# Static friction fs=10 N holds a 5 N push; 15 N is between fs and fc = 20 N, where neither
# sticking nor slipping is consistent: the operating point fails (SimulationError).
FRICTION = """friction
.param f=5
Xm  n mass m=1kg
Xf  n force DC {f}
Xc  n 0 coulomb fc=20 fs=10
.tran 1m 0.1
.meas tran vend FIND vel(n) AT=0.1
.end
"""


def _deck(tmp_path, text, name="deck.cir"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _rows(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def _by_key(path, nparams):
    """key -> row without the wall time (the last column)."""
    head, rows = _rows(path)
    assert head[-1] == "wall_s"
    return {tuple(r[:nparams]): r[:-1] for r in rows}


# ----------------------------------------------------------------------------- grid

def test_range_includes_end_point_within_tolerance():
    assert parse_axis("rval=1k:3k:1k").values == (1000.0, 2000.0, 3000.0)
    a = parse_axis("x=0:1:0.1")
    assert len(a.values) == 11 and a.values[-1] == 1.0 and a.values[3] == 0.3
    assert a.values[7] == 0.7            # not 0.7000000000000001
    assert parse_axis("x=1:2:0.3").values == (1.0, 1.3, 1.6, 1.9)   # 2 is not on the grid
    assert parse_axis("x=3:1:-1").values == (3.0, 2.0, 1.0)
    assert parse_axis("x=5:5:1").values == (5.0,)
    assert parse_axis("x=1e-3:3e-3:1e-3").values == (1e-3, 2e-3, 3e-3)
    assert parse_axis("R1.r=1,2.5k,3m").values == (1.0, 2500.0, 0.003)
    assert parse_axis("R1.r=1,2.5k").runtime and not parse_axis("rval=1").runtime


@pytest.mark.parametrize("text, words", [
    ("rval", "NAME=start:stop:step"),
    ("rval=1:2", "start:stop:step"),
    ("rval=1:2:3:4", "start:stop:step"),
    ("rval=1:2:0", "step is 0"),
    ("rval=1:3:-1", "wrong sign"),
    ("rval=3:1:1", "wrong sign"),
    ("rval=a,b", "not a number"),
    ("rval=1,,2", "empty value"),
    ("rval=1,2,1", "listed twice"),
    ("=1,2", "not a parameter name"),
    ("R1..r=1", "not a parameter name"),
])
def test_bad_axis_syntax(text, words):
    with pytest.raises(InputError) as e:
        parse_axis(text)
    assert words in str(e.value)


def test_grid_order_keys_and_duplicates():
    g = Grid.parse(["a=1,2", "b=10:30:10"])
    assert list(g.points()) == [(1, 10), (1, 20), (1, 30), (2, 10), (2, 20), (2, 30)]
    assert len(g) == 6
    assert Grid.key((1.0, 0.1 + 0.2)) == ("1.0", "0.30000000000000004")
    assert g.index(("2.0", "20.0")) == 4 and g.index(("3.0", "20.0")) is None
    with pytest.raises(InputError, match="given twice"):
        Grid.parse(["a=1", "A=2"])
    with pytest.raises(InputError, match="at least one"):
        Grid([])


def test_cli_input_errors_exit_2(tmp_path, capsys):
    deck = _deck(tmp_path, RC)
    out = tmp_path / "r.csv"
    assert main(["sweep", str(deck), "--param", "nosuch=1,2", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "nosuch" in err and "no top-level .param" in err and "rval" in err
    assert main(["sweep", str(deck), "--param", "R9.r=1,2", "-o", str(out)]) == 2
    assert "R9.r" in capsys.readouterr().err
    assert main(["sweep", str(deck), "--param", "rval=1k:3k:-1k", "-o", str(out)]) == 2
    assert "wrong sign" in capsys.readouterr().err
    assert main(["sweep", str(deck), "--param", "rval=1k;2k", "-o", str(out)]) == 2
    assert "rval" in capsys.readouterr().err
    # an element value out of its bounds is found before anything runs
    assert main(["sweep", str(deck), "--param", "R1.r=1k,-5", "-o", str(out)]) == 2
    assert "R1.r=-5.0" in capsys.readouterr().err
    # a .param value that makes the netlist invalid, also before anything runs
    ts = _deck(tmp_path, RC.replace(".tran 10u 2m", ".param ts=0\n.tran 10u 2m {ts}"), "ts.cir")
    assert main(["sweep", str(ts), "--param", "ts=0,3m", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "ts=0.003" in err and "tstart" in err
    assert not out.exists()
    assert main(["sweep", str(deck), "--param", "rval=1k", "--jobs", "0"]) == 2


# ----------------------------------------------------------------------------- values

def test_results_equal_direct_model_runs_and_closed_form(tmp_path, capsys):
    deck = _deck(tmp_path, RC)
    out = tmp_path / "rc.csv"
    args = ["sweep", str(deck), "--param", "rval=500:1500:500", "--param", "C1.c=1u,2u",
            "-o", str(out), "--jobs", "1"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "6 point(s) computed" in text and str(out) in text
    head, rows = _rows(out)
    assert head == ["rval", "C1.c", "vend [V]", "ein [J]", "pin [W]", "estore", "eta",
                    "eta_e [1]", "energy_supplied_J", "energy_dissipated_J", "energy_stored_J",
                    "energy_impact_J", "energy_balance_error", "status", "message", "wall_s"]
    assert len(rows) == 6 and all(r[head.index("status")] == "ok" for r in rows)
    grid = Grid.parse(["rval=500:1500:500", "C1.c=1u,2u"])
    table = load_results(out, grid)
    assert table.units["vend"] == "V" and table.units["pin"] == "W"
    assert list(table["rval"]) == [500.0, 500.0, 1000.0, 1000.0, 1500.0, 1500.0]
    for k, (r, c) in enumerate(grid.points()):
        # a fresh Model for every point, as a user would write the loop
        model = mn.load(deck, params={"rval": r})
        model.set("C1.c", c)
        res = model.run()[0]
        vals = evaluate(model.circuit.measures, res)
        for name in ("vend", "ein", "pin", "estore", "eta", "eta_e"):
            assert table[name][k] == vals[name], name          # bit for bit
        assert table["energy_supplied_J"][k] == res.energy.supplied
        assert table["energy_dissipated_J"][k] == res.energy.dissipated
        assert table["energy_balance_error"][k] == res.energy.relative_error
        # closed forms at t = 1 ms
        tau = r * c
        q = 1 - math.exp(-1e-3 / tau)
        assert table["vend"][k] == pytest.approx(q, rel=2e-4)
        assert table["ein"][k] == pytest.approx(c * q, rel=2e-4)
        assert table["pin"][k] == pytest.approx(c * q / 1e-3, rel=2e-4)
        assert table["estore"][k] == pytest.approx(0.5 * 1e-6 * q * q, rel=4e-4)   # cval
        if c == 1e-6:
            assert table["eta"][k] == pytest.approx(q / 2, rel=4e-4)
        # over the whole 2 ms run the stored share is (1 - exp(-2m/tau))/2
        q2 = 1 - math.exp(-2e-3 / tau)
        assert table["eta_e"][k] == pytest.approx(q2 / 2, rel=4e-4)
        assert table["energy_supplied_J"][k] == pytest.approx(c * q2, rel=2e-4)
        assert table["energy_balance_error"][k] < 1e-3


def test_param_sweep_reuses_one_model(tmp_path):
    """.param values that only change runtime values share the compiled Model (rebound), and
    the numbers are those of a Model built for the point."""
    deck = _deck(tmp_path, RC)
    out = tmp_path / "p.csv"
    grid = Grid.parse(["rval=1k,2k,4k", "cval=1u,3u"])
    s = run_sweep(deck, grid, out, jobs=1, progress=False)
    assert (s.computed, s.failed, s.total) == (6, 0, 6)
    assert len(runner._local.state["models"]) == 1
    table = load_results(out, grid)
    for k, (r, c) in enumerate(grid.points()):
        model = mn.load(deck, params={"rval": r, "cval": c})
        res = model.run()[0]
        vals = evaluate(model.circuit.measures, res)
        assert table["vend"][k] == vals["vend"]
        assert table["estore"][k] == vals["estore"]
        assert table["vend"][k] == pytest.approx(1 - math.exp(-1e-3 / (r * c)), rel=2e-4)
        # estore uses the point's cval
        assert table["estore"][k] == pytest.approx(0.5 * c * table["vend"][k] ** 2, rel=1e-12)


def test_failed_point_is_recorded_and_the_sweep_goes_on(tmp_path, capsys):
    deck = _deck(tmp_path, FRICTION)
    out = tmp_path / "f.csv"
    assert main(["sweep", str(deck), "--param", "f=5,15,4", "-o", str(out), "--jobs", "1"]) \
        == 1
    head, rows = _rows(out)
    st, msg = head.index("status"), head.index("message")
    assert [r[0] for r in rows] == ["5.0", "15.0", "4.0"]
    assert [r[st] for r in rows] == ["ok", "failed", "ok"]
    assert "consistent mode" in rows[1][msg] and rows[1][head.index("vend [m/s]")] == ""
    table = load_results(out, ["f"])          # sorted by value without the grid
    assert list(table["f"]) == [4.0, 5.0, 15.0]
    assert abs(table["vend"][0]) < 1e-6 and math.isnan(table["vend"][2])
    assert "1 of 3 failed" in capsys.readouterr().out


# ----------------------------------------------------------------------------- .meas PARAM

def test_meas_param_expressions():
    model = mn.loads(RC.replace(".end", """.meas tran twice PARAM='2*VEND + rval*0'
.meas tran half PARAM={vend/2}
.meas tran loss PARAM='energy.loss.r1 + energy.store.c1 - energy.supplied'
.meas tran bal PARAM='energy.balance_error'
.meas tran tq WHEN v(out)=2
.meas tran dep PARAM='tq*2'
.meas tran z PARAM='vend/(rval-1k)'
.end"""))
    ms = {m.name: m for m in model.circuit.measures}
    assert ms["estore"].func == "param" and ms["estore"].expr == "((0.5 * 1e-06) * (vend ^ 2.0))"
    assert ms["loss"].expr == "((energy.loss.R1 + energy.store.C1) - energy.supplied)"
    res = model.run()[0]
    v = evaluate(model.circuit.measures, res)
    assert v["twice"] == 2 * v["vend"] and v["half"] == v["vend"] / 2
    assert abs(v["loss"]) < 1e-3 * res.energy.supplied
    assert v["loss"] == pytest.approx(-res.energy.residual, abs=1e-18)
    assert v["bal"] == res.energy.relative_error
    assert math.isnan(v["tq"]) and math.isnan(v["dep"])
    assert "failed measure 'tq'" in v.failures["dep"]
    assert math.isnan(v["z"]) and "division by zero" in v.failures["z"]
    text = format_measures(v)
    assert f"twice               =  {v['twice']:e}" in text
    units = measure_units(model.circuit.measures, lambda n: res.unit(n) if n in res else None)
    assert units["eta_e"] == "1" and units["ein"] == "J" and units["loss"] == "J"
    assert units["bal"] == "1" and units["tq"] == "s" and units["pin"] == "W"
    # a number (0.5, or cval substituted) has no known unit, nor has what uses it
    assert units["estore"] is None and units["eta"] is None and units["twice"] is None


@pytest.mark.parametrize("card, words", [
    (".meas tran e PARAM='nosuch*2'", "unknown name 'nosuch'"),
    (".meas tran e PARAM='later*2'\n.meas tran later FIND v(out) AT=1m", "unknown name"),
    (".meas tran e PARAM='e*2'", "refers to itself"),
    (".meas tran e PARAM='v(out)*2'", "take no signals"),
    (".meas tran e PARAM='energy.loss.R7'", "names no element"),
    (".meas tran e PARAM='energy.heat'", "unknown energy name"),
    (".meas tran e PARAM=\"vend\"", "single quotes"),
    (".meas tran e PARAM='vend' TO=1", "after PARAM="),
    (".meas tran vend PARAM='1'", "defined twice"),
])
def test_meas_param_errors(card, words):
    with pytest.raises(InputError) as e:
        mn.parses(RC.replace(".end", card + "\n.end"))
    assert words in str(e.value)


def test_meas_param_in_run_output(tmp_path, capsys):
    deck = _deck(tmp_path, RC)
    assert main(["run", str(deck), "-o", str(tmp_path / "w.csv"), "-q"]) == 0
    out = capsys.readouterr().out
    line = next(l for l in out.splitlines() if l.startswith("eta "))
    assert float(line.split("=")[1]) == pytest.approx((1 - math.exp(-1)) / 2, rel=4e-4)


# ----------------------------------------------------------------------------- restart

def _cli(*args):
    return [sys.executable, "-m", "mechanet", "sweep", *args]


def test_killed_sweep_resumes_with_identical_results(tmp_path):
    deck = _deck(tmp_path, SQUARE)
    grid = ["--param", "rval=500:2000:250", "--param", "cval=1u,2u"]      # 14 points
    ref = tmp_path / "ref.csv"
    out = tmp_path / "killed.csv"
    env = dict(os.environ)
    subprocess.run(_cli(str(deck), *grid, "-o", str(ref), "--jobs", "1", "-q"), env=env,
                   check=True, timeout=300)
    proc = subprocess.Popen(_cli(str(deck), *grid, "-o", str(out), "--jobs", "1", "-q"),
                            env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    try:
        while time.monotonic() < deadline:
            if out.exists() and out.read_text().count("\n") >= 4:    # header + 3 rows
                break
            if proc.poll() is not None:
                break
            time.sleep(0.005)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    killed = out.read_bytes()
    nrows = killed.count(b"\n") - 1
    assert proc.returncode == -signal.SIGKILL and 3 <= nrows < 14, nrows
    r = subprocess.run(_cli(str(deck), *grid, "-o", str(out), "--jobs", "1"), env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    done = killed[:killed.rfind(b"\n") + 1].count(b"\n") - 1
    assert f"{done} already in {out}; {14 - done} to compute" in r.stdout
    assert f"sweep: {14 - done} point(s) computed" in r.stdout
    final = out.read_bytes()
    assert final.startswith(killed[:killed.rfind(b"\n") + 1])    # old rows kept as they were
    head, rows = _rows(out)
    assert len(rows) == 14 and len({tuple(x[:2]) for x in rows}) == 14
    assert _by_key(out, 2) == _by_key(ref, 2)                    # same text = same bits
    # a third run has nothing to do
    r = subprocess.run(_cli(str(deck), *grid, "-o", str(out), "--jobs", "1"), env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "0 to compute" in r.stdout and out.read_bytes() == final


def test_resume_drops_a_cut_line_and_checks_the_header(tmp_path, capsys):
    deck = _deck(tmp_path, RC)
    out = tmp_path / "r.csv"
    args = ["sweep", str(deck), "--param", "rval=1k:4k:1k", "-o", str(out), "--jobs", "1",
            "-q"]
    assert main(args) == 0
    full = out.read_text()
    lines = full.splitlines(keepends=True)
    out.write_text("".join(lines[:3]) + lines[3][:17])         # 2 rows and half of a third
    assert main(args) == 0
    head, rows = _rows(out)
    assert [r[0] for r in rows[:2]] == ["1000.0", "2000.0"] and len(rows) == 4
    ref = {tuple(l.split(",")[:1]): l.rsplit(",", 1)[0] for l in full.splitlines()[1:]}
    now = {tuple(l.split(",")[:1]): l.rsplit(",", 1)[0] for l in out.read_text().splitlines()[1:]}
    assert now == ref
    capsys.readouterr()
    # another grid's parameters: an input error naming the file
    assert main(["sweep", str(deck), "--param", "cval=1u,2u", "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert str(out) in err and "parameter columns rval" in err and "cval" in err
    other = tmp_path / "other.csv"
    other.write_text("a,b,c\n1,2,3\n")
    assert main(["sweep", str(deck), "--param", "rval=1k", "-o", str(other), "-q"]) == 2
    assert str(other) in capsys.readouterr().err


# ----------------------------------------------------------------------------- executors

def test_jobs_2_equals_jobs_1(tmp_path):
    deck = _deck(tmp_path, SQUARE)
    grid = ["--param", "rval=1k:2k:500", "--param", "C1.c=1u,2u"]
    one, two = tmp_path / "one.csv", tmp_path / "two.csv"
    assert main(["sweep", str(deck), *grid, "-o", str(one), "--jobs", "1", "-q"]) == 0
    assert main(["sweep", str(deck), *grid, "-o", str(two), "--jobs", "2", "-q"]) == 0
    assert _by_key(two, 2) == _by_key(one, 2)
    a = load_results(one, ["rval=1k:2k:500", "C1.c=1u,2u"])
    b = load_results(two, ["rval=1k:2k:500", "C1.c=1u,2u"])
    for k in a:
        if k != "wall_s":
            assert np.array_equal(a[k], b[k]), k
    # the efficiency is a PARAM of two AVG measures
    assert np.array_equal(a["eta"], a["pr"] / a["pin"])
    assert np.all((a["eta"] > 0) & (a["eta"] < 1))


def test_dask_scheduler_gives_the_local_results(tmp_path):
    distributed = pytest.importorskip(
        "distributed", reason="dask.distributed is not installed (pip install 'mechanet[dask]')")
    deck = _deck(tmp_path, RC)
    grid = ["--param", "rval=1k:3k:1k", "--param", "C1.c=1u,2u"]
    local, remote = tmp_path / "local.csv", tmp_path / "dask.csv"
    assert main(["sweep", str(deck), *grid, "-o", str(local), "--jobs", "1", "-q"]) == 0
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        assert main(["sweep", str(deck), *grid, "-o", str(remote), "--scheduler", address,
                     "-q"]) == 0
    assert _by_key(remote, 2) == _by_key(local, 2)
    assert len(_by_key(remote, 2)) == 6


def test_scheduler_without_dask_is_a_clear_error(tmp_path, capsys, monkeypatch):
    deck = _deck(tmp_path, RC)
    monkeypatch.setitem(sys.modules, "distributed", None)      # import fails
    assert main(["sweep", str(deck), "--param", "rval=1k,2k", "--scheduler",
                 "tcp://127.0.0.1:1", "-o", str(tmp_path / "x.csv"), "-q"]) == 2
    err = capsys.readouterr().err
    assert "dask.distributed" in err and "mechanet[dask]" in err
