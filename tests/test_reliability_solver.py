"""Issue 10, solver side: runs that cannot advance end with exit 1 and a message instead of
hanging; ill-scaled but valid values are not called singular, and a singular system is named
with its netlist line by `check` as by `run`; energy balances of nothing are not 100 % errors;
numpy's floating-point warnings stay out of the terminal; the newcomer's papercuts."""
from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from mechanet import api
from mechanet.cli import build_parser, main
from mechanet.solvers.transient import _equilibrate

ROOT = Path(__file__).resolve().parents[1]

RC = """rc
V1 in 0 PULSE(0 1 0 1n 1n 10 20)
R1 in out 1k
C1 out 0 {c}
.tran 10u 5m{tmax}
.end
"""


def _deck(tmp_path: Path, text: str, name: str = "deck.cir") -> Path:
    p = tmp_path / name
    p.write_text("\n".join(line.strip() for line in text.splitlines()) + "\n")
    return p


def _cli(args: list[str], timeout: float = 120) -> subprocess.CompletedProcess:
    """The CLI in its own process, so that a regression to a hang fails the test by timeout
    instead of blocking the suite."""
    return subprocess.run([sys.executable, "-m", "mechanet.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


def test_max_step_below_float_resolution_ends_with_exit_1(tmp_path):
    # .tran tmax = 1e-30 s: t + h == t near 5 ms (spacing 8.7e-19 s); on main this ran forever
    deck = _deck(tmp_path, RC.format(c="1u", tmax=" 0 1e-30"))
    r = _cli(["run", str(deck)], timeout=60)
    assert r.returncode == 1, r.stderr
    assert "time cannot advance" in r.stderr and "1e-30" in r.stderr
    assert not (tmp_path / "deck.csv").exists()


def test_max_step_needing_more_steps_than_the_limit_is_refused_at_once(tmp_path):
    # 5 ms / 1e-13 s = 5e10 steps > the 5e7-step limit: refused before stepping
    deck = _deck(tmp_path, RC.format(c="1u", tmax=" 0 1e-13"))
    r = _cli(["run", str(deck)], timeout=60)
    assert r.returncode == 1, r.stderr
    assert "5e+10 steps" in r.stderr and "limit" in r.stderr


def test_integrator_guard_when_time_does_not_advance(tmp_path):
    """The kernel's own guard (code 5), with the up-front check switched off: the loop that
    repeated a step of t + h == t forever now returns (from tstart = 1 s, where the float
    spacing is 2.2e-16 s, a 1e-30 s step leaves t unchanged)."""
    code = textwrap.dedent(f"""
        from mechanet import api
        from mechanet.errors import SimulationError
        from mechanet.solvers import transient
        transient.Transient._check_step_limits = lambda self, *a: None
        m = api.load({str(_deck(tmp_path, RC.format(c="1u", tmax=" 0 1e-30")))!r})
        m.circuit.analyses[0].args["tstart"] = 1.0
        m.circuit.analyses[0].args["tstop"] = 1.005
        try:
            m.run()
        except SimulationError as e:
            print("SIM", e)
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=60)
    assert "SIM" in r.stdout and "time cannot advance" in r.stdout, r.stdout + r.stderr


def test_ill_scaled_valid_values_run_and_match_the_closed_form(tmp_path):
    # 1e10 F behind 1 kohm (tau = 1e13 s): main called this "singular system" (exit 2).
    deck = _deck(tmp_path, RC.format(c="1e10", tmax=""))
    assert main(["check", "-q", str(deck)]) == 0
    res = api.load(str(deck)).run()[0]
    # v(out) = 1 - exp(-t/tau) ~ t/tau; i(R1) = (1 - v(out))/R = 1 mA to 5e-16 relative
    i = res["i(R1)"]
    assert np.max(np.abs(i[res.t > 1e-6] - 1e-3)) < 1e-9
    v = res["v(out)"][-1]
    assert v == pytest.approx(res.t[-1] / 1e13, rel=1e-3)


def test_singular_system_named_with_its_line_by_check_and_run(tmp_path, capsys):
    # a voltage source with both ends on one node: check said ok on main, run said
    # "singular system" without a location
    deck = _deck(tmp_path, """vbb
        V1 a 0 1
        R1 a b 1k
        R2 b 0 1k
        V2 b b 1
        .tran 1u 1m
        .end
        """)
    for cmd in ("check", "run"):
        assert main([cmd, str(deck)]) == 2
        err = capsys.readouterr().err
        assert f"{deck}:5:1:" in err, err


def test_equilibration_keeps_singular_singular_and_regular_regular():
    rng = np.random.default_rng(3)
    d1, d2 = 10.0 ** rng.uniform(-12, 12, 5), 10.0 ** rng.uniform(-12, 12, 5)
    regular = rng.normal(size=(5, 5))
    singular = regular.copy()
    singular[:, 4] = singular[:, 0] - 2 * singular[:, 1]
    for A, rank in ((regular, 5), (singular, 4)):
        B = d1[:, None] * A * d2[None, :]           # ill-scaled by up to 1e24
        S, col = _equilibrate(B)
        sv = np.linalg.svd(S, compute_uv=False)
        assert int(np.sum(sv > 1e-13 * sv[0])) == rank
    # the null vector maps back to the original unknowns through the column factors
    S, col = _equilibrate(d1[:, None] * singular * d2[None, :])
    v = col * np.linalg.svd(S)[2][-1]
    B = d1[:, None] * singular * d2[None, :]
    assert np.linalg.norm(B @ v) < 1e-12 * np.linalg.norm(B) * np.linalg.norm(v)


def test_balance_of_nothing_is_not_a_relative_error(tmp_path, capsys):
    deck = _deck(tmp_path, """nothing happens
        V1 in 0 DC 0
        R1 in out 1k
        C1 out 0 1u
        .tran 10u 1m
        .end
        """)
    assert main(["run", str(deck)]) == 0
    out = capsys.readouterr().out
    assert "no relative error" in out and "100 %" not in out
    # an ordinary balance keeps its relative error (rc_step: 1e-6 J exchanged)
    res = api.load(str(ROOT / "examples" / "rc_step.cir")).run()[0]
    e = res.energy
    assert not e.negligible
    assert e.relative_error == abs(e.residual) / max(abs(e.supplied),
                                                     e.dissipated + abs(e.stored))


def test_overflow_warnings_do_not_reach_the_terminal(tmp_path):
    deck = _deck(tmp_path, """overflow
        V1 in 0 SIN(0 1e300 1k)
        R1 in out 1k
        C1 out 0 1e-300
        .tran 10u 1m
        .end
        """)
    r = _cli(["run", str(deck)])
    assert r.returncode == 1
    assert "overflow" not in r.stderr and "RuntimeWarning" not in r.stderr
    assert r.stderr.startswith("simulation error")


def test_top_level_help_is_complete(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "``" not in out and "exit codes" in out and "3 internal error" in out
    for cmd in ("run", "check", "sweep", "fit"):
        assert main([cmd, "--help"]) == 0
        capsys.readouterr()
    # every option of every command says what it does
    sub = next(a for a in build_parser()._actions if a.choices and "run" in a.choices)
    for cmd, p in sub.choices.items():
        missing = [a.option_strings or a.dest for a in p._actions if not a.help]
        assert not missing, f"{cmd}: options without help: {missing}"


def test_readme_test_command_prints_a_count(tmp_path):
    # addopts "-q" plus the README's "pytest -q" was -qq: no "N passed" line
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                        str(ROOT / "tests" / "test_netlist_values.py")], capture_output=True,
                       text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0
    assert " passed" in r.stdout.strip().splitlines()[-1]


def test_readme_python_snippet_runs_as_pasted(tmp_path):
    """Every ```python block of the README runs in a fresh interpreter from the repository
    root (main's used an undefined t_samples)."""
    import re

    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert blocks
    for code in blocks:
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           cwd=ROOT, timeout=300)
        assert r.returncode == 0, r.stderr


def test_pulse_with_more_corners_than_a_run_could_step_on_is_refused(tmp_path):
    # .tran 1u 1e308 with a 2 s PULSE period: main built the breakpoint list forever
    deck = _deck(tmp_path, """pulse
        V1 in 0 PULSE(0 1 0 1n 1n 1 2)
        R1 in out 1k
        C1 out 0 1u
        .tran 1u 1e308
        .end
        """)
    r = _cli(["run", str(deck)], timeout=60)
    assert r.returncode == 1, r.stderr
    assert "source V1: its PULSE has more than 1e308 corners" in r.stderr
    # a period that fits (4e6 corners > the 2e6 limit -> refused; 2e5 -> runs)
    from mechanet.solvers.waveforms import TooManyBreakpoints, breakpoints
    from mechanet.netlist.circuit import Waveform

    wf = Waveform("pulse", [0, 1, 0, 1e-9, 1e-9, 0.5e-6, 1e-6])
    with pytest.raises(TooManyBreakpoints):
        breakpoints(wf, 1.0)
    assert abs(len(breakpoints(wf, 0.05)) - 4 * 50000) <= 2   # not refused


@pytest.mark.parametrize("argv, needle", [
    (["run", "."], "'.' is a directory, not a netlist file"),
    (["run", ""], "the netlist argument is empty"),
    (["sweep", "", "--param", "rval=1k,2k"], "the netlist argument is empty"),
    (["compare", ".", "--case", "x.toml"], "'.' is a directory, not a netlist file"),
    (["run", "RC", "-o", ""], "-o '': empty file name"),
    (["export-spice", "RC", "-o", ""], "-o '': empty file name"),
    (["run", "RC", "--plot", ""], "--plot '': empty file name"),
    (["run", "RC", "--set", "=1"], "--set '=1': the name before '=' is empty"),
    (["run", "RC", "--periodic", "1m", "--periodic-tol", "1"],
     "argument --periodic-tol: 1 must be in (0, 1)"),
])
def test_command_line_mistakes_found_by_the_fuzzer(argv, needle, capsys, tmp_path):
    """Exit 3 (a directory or nothing as the netlist), silent defaults (-o '' wrote FILE.csv,
    export-spice -o '' wrote to stdout) and messages that named no option, on main."""
    rc = ROOT / "examples" / "rc_step.cir"
    argv = [str(rc) if a == "RC" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err, err


def test_sweep_without_tran_names_the_end_card(tmp_path, capsys):
    deck = _deck(tmp_path, """no analysis
        V1 in 0 1
        R1 in 0 1k
        .end
        """)
    assert main(["sweep", str(deck), "--param", "R1.r=1,2", "-o", str(tmp_path / "s.csv")]) == 2
    assert f"{deck}:4:1: error: mechanet sweep runs the netlist's .tran" in capsys.readouterr().err
