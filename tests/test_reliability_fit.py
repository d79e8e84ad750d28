"""Issue 10, the measurement/fit side: nothing silent, nothing lost.

Each test drives the real CLI (``mechanet.cli.main``) on a short copy of the bundled baseline
case 1 (the first second of the record, compared from 0.2 s: about 3 s per simulation-backed
command once the model is compiled) and checks exit codes and messages:

1. a fit checkpoint is bound to a digest of its inputs: other data, included netlist files,
   settings are refused naming the difference; ``--restart`` starts afresh; identical inputs
   resume (and say so);
2. a dead (all-zero) compared channel is refused by compare, fit and diagnose at the case
   file's line; huge but finite values give true (finite) terms and no numpy warnings; a
   non-finite term makes the fitness +inf instead of being dropped;
3. an all-zero voltage column, a non-uniform record with a long derivative window and a
   derivative window of too few samples are input errors or said, never internal errors;
   output paths into a missing directory or onto a directory are refused before any work;
4. an unknown drive element is reported at the case file's line, and probes, ``--set`` and
   ``[params]`` names are checked before the first simulation;
9. compare shows progress on a terminal (not with -q), and every option has help.
"""
from __future__ import annotations

import json
import math
import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from mechanet.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "examples" / "bench_fit.cir"
SRC = ROOT / "examples" / "cases" / "baseline"
LIB = ROOT / "mechanet" / "library" / "netlists" / "harvester_simplified.lib"
FAST = ("--pop", "5", "--iters", "1")


def _rows(csv: Path) -> tuple[list[str], list[list[str]]]:
    lines = csv.read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    return lines[:k + 1], [ln.split(",") for ln in lines[k + 1:]]


def _write(csv: Path, head: list[str], rows: list[list[str]]) -> None:
    csv.write_text("\n".join(head + [",".join(r) for r in rows]) + "\n")


def _column(csv: Path, index: int, fn) -> None:
    """Rewrite CSV column ``index`` (0 = time) through ``fn(float) -> float``."""
    head, rows = _rows(csv)
    for r in rows:
        r[index] = repr(fn(float(r[index])))
    _write(csv, head, rows)


def _line(toml: Path, text: str) -> int:
    """1-based line of the first line of ``toml`` that starts with ``text``."""
    return next(n for n, ln in enumerate(toml.read_text().splitlines(), 1)
                if ln.strip().startswith(text))


@pytest.fixture()
def case(tmp_path) -> Path:
    """Case 1 cut to its first second (2 kHz), compared from 0.2 s; returns the TOML path."""
    head, rows = _rows(SRC / "case1.csv")
    _write(tmp_path / "case1.csv", head, [r for r in rows if float(r[0]) <= 1.0])
    text = (SRC / "case1.toml").read_text()
    text = text.replace("from = 1.538461538", "from = 0.2").replace("to = 3.0765", "to = 1.0")
    toml = tmp_path / "case1.toml"
    toml.write_text(text)
    return toml


def _fit(netlist, case, out, *extra) -> int:
    return main(["fit", str(netlist), "--case", str(case), "--free", "iac=0:20", *FAST,
                 "-q", "-o", str(out), *extra])


# ------------------------------------------------------------------ 1. checkpoint digest

def test_checkpoint_of_other_inputs_is_refused_and_restart_starts_fresh(case, tmp_path,
                                                                        capsys):
    out = tmp_path / "fit.json"
    ckpt = tmp_path / "fit.json.ckpt"
    assert _fit(BENCH, case, out) == 0
    first = json.loads(out.read_text())
    assert first["resumed_from"] is None
    saved = json.loads(ckpt.read_text())
    assert re.fullmatch(r"[0-9a-f]{64}", saved["digest"])
    assert saved["inputs"][f"case data {case.with_suffix('.csv')}"].startswith("sha256:")
    capsys.readouterr()

    # the same inputs: the finished checkpoint is resumed, and the summary says so
    assert main(["fit", str(BENCH), "--case", str(case), "--free", "iac=0:20", *FAST,
                 "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "resumed from the checkpoint after 1 of 1 iterations" in text
    assert json.loads(out.read_text())["parameters"] == first["parameters"]

    # other data under the same -o: refused before anything runs, the file named
    csv = case.with_suffix(".csv")
    _column(csv, 2, lambda f: 1.1 * f)
    out.unlink()
    assert _fit(BENCH, case, out) == 2
    err = capsys.readouterr().err
    assert f"checkpoint {ckpt} was written for other inputs: case data {csv} changed" in err
    assert "--restart" in err and not out.exists()

    # --restart: the old checkpoint is discarded, a fresh fit of the new data
    assert _fit(BENCH, case, out, "--restart") == 0
    second = json.loads(out.read_text())
    assert second["resumed_from"] is None
    assert second["fitness"] != pytest.approx(first["fitness"], rel=1e-3)

    # every other input that determines the result is named too (none of these simulates)
    for extra, words in [(["--metric", "nrmse"], "metric: 'eq8' there, 'nrmse' now"),
                         (["--set", "re=10"], "--set: 'none' there, 're=10.0' now"),
                         (["--seed", "3"], "another seed (0 there, 3 now)"),
                         (["--weights", "force=1,voltage=0"], "weights: ")]:
        assert _fit(BENCH, case, out, *extra) == 2, extra
        assert words in capsys.readouterr().err, extra
    assert main(["fit", str(BENCH), "--case", str(case), "--free", "iac=0:10", *FAST, "-q",
                 "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "free parameters: 'iac=0.0:20.0' there, 'iac=0.0:10.0' now" in err
    case.write_text(case.read_text() + "\n# an edit\n")
    assert _fit(BENCH, case, out) == 2
    assert f"case file {case} changed" in capsys.readouterr().err


def test_checkpoint_digest_covers_included_netlist_files(case, tmp_path, capsys):
    """The bench netlist includes harvester_simplified.lib; a local copy of it (found first,
    beside the netlist) edited after the fit makes the checkpoint another fit's."""
    net = tmp_path / "bench.cir"
    shutil.copy(BENCH, net)
    lib = tmp_path / LIB.name
    shutil.copy(LIB, lib)
    out = tmp_path / "fit.json"
    assert _fit(net, case, out) == 0
    lib.write_text(lib.read_text() + "* edited after the fit\n")
    assert _fit(net, case, out) == 2
    assert f"netlist include {lib} changed" in capsys.readouterr().err


def test_eo_checkpoint_records_inputs_and_refuses_old_format(tmp_path):
    from mechanet.errors import InputError
    from mechanet.identify.eo import check_checkpoint, minimize_eo, sphere

    ck = tmp_path / "ck.json"
    lo, hi = [-1.0, -1.0], [1.0, 1.0]
    ref = minimize_eo(sphere, lo, hi, pop=5, iters=3, checkpoint=ck, inputs={"data": "a"})
    assert check_checkpoint(ck, lo, hi, pop=5, iters=3, inputs={"data": "a"}) == 3
    with pytest.raises(InputError) as e:
        minimize_eo(sphere, lo, hi, pop=5, iters=3, checkpoint=ck,
                    inputs={"data": "b", "more": "sha256:00"}, resume_hint="use --restart")
    assert "data: 'a' there, 'b' now" in e.value.message and "more added" in e.value.message
    assert e.value.hint == "use --restart"
    again = minimize_eo(sphere, lo, hi, pop=5, iters=3, checkpoint=ck, inputs={"data": "a"})
    assert again.resumed_from == 3 and again.x.tobytes() == ref.x.tobytes()
    doc = json.loads(ck.read_text())
    doc["version"] = 1
    ck.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="earlier mechanet"):
        minimize_eo(sphere, lo, hi, pop=5, iters=3, checkpoint=ck, inputs={"data": "a"})


# ------------------------------------------------------------------ 2. dead channels

def test_dead_force_channel_is_refused_by_compare_fit_and_diagnose(case, tmp_path, capsys):
    _column(case.with_suffix(".csv"), 2, lambda f: 0.0)
    line = _line(case, "[compare.F]")
    for argv in (["compare", str(BENCH), "--case", str(case)],
                 ["fit", str(BENCH), "--case", str(case), "--free", "iac=0:20", *FAST,
                  "-o", str(tmp_path / "f.json")],
                 ["diagnose", str(BENCH), "--case", str(case)]):
        assert main(argv) == 2, argv[0]
        err = capsys.readouterr().err
        assert err.startswith(f"{case}:{line}:"), err
        assert "column 'F'" in err and "RMS 0" in err and "case1.csv" in err
    assert not (tmp_path / "f.json.ckpt").exists()


def test_huge_but_finite_values_give_their_true_terms_without_warnings(case, capsys):
    """F scaled by 1e158: its square overflows, so before the fix its term was 0.000 % (force)
    or NaN and dropped (voltage), with numpy warnings on the terminal.  The model's force is
    about 1e-158 of the measured one: NRMSE 100 %, fitness ~0.5."""
    _column(case.with_suffix(".csv"), 2, lambda f: 1e158 * f)
    assert main(["compare", str(BENCH), "--case", str(case)]) == 0
    cap = capsys.readouterr()
    assert "warning" not in cap.err
    force = next(ln for ln in cap.out.splitlines() if ln.strip().startswith("F "))
    assert force.split()[3] == "100.000%"
    fit = float(re.search(r"case case1: fitness (\S+)", cap.out).group(1))
    assert 0.5 < fit < 0.51


def test_a_non_finite_term_makes_the_fitness_inf(case):
    from mechanet.identify.objective import CaseRun, case_terms, combine
    from mechanet.measure.metrics import rms

    w = {"force": 0.5, "voltage": 0.5}
    assert combine([{"force": 0.01, "voltage": float("inf")}], w) == math.inf
    assert combine([{"force": 0.01, "voltage": float("nan")}], w) == pytest.approx(0.005)
    assert combine([{"force": 0.01, "voltage": float("inf")}],
                   {"force": 1.0, "voltage": 0.0}) == pytest.approx(0.01)
    t = np.linspace(0, 1, 50)
    m = np.sin(2 * np.pi * t) + 2.0
    sim = m.copy()
    sim[7] = np.nan                        # a simulation that returned NaN somewhere
    run = CaseRun("c", t, {"F": m, "V": m}, {"F": sim, "V": m}, {"F": "force", "V": "voltage"},
                  {"F": "F(Xx)", "V": "v(a)"}, {})
    terms = case_terms(run)
    assert terms["force"] == math.inf and terms["voltage"] == 0.0
    assert combine([terms], w) == math.inf
    assert rms(np.full(10, 1e200)) == pytest.approx(1e200)


def test_polish_from_a_failed_start_is_a_failed_run_not_a_bug():
    """A least-squares polish or refit whose start does not simulate: scipy raised ValueError
    (exit 3); now a SimulationError, which diagnose's refits skip like any failed start."""
    from mechanet.errors import SimulationError
    from mechanet.identify.identifiability import polish

    with pytest.raises(SimulationError, match="not finite at the start"):
        polish(lambda x: np.array([np.nan, x[0]]), [0.5], [0.0], [1.0])
    calls = []

    def res(x):
        calls.append(x.copy())
        return np.array([x[0] - 0.3])
    x, _, _ = polish(res, [0.5], [0.0], [1.0])
    assert x[0] == pytest.approx(0.3)
    assert sum(np.array_equal(c, [0.5]) for c in calls) == 1     # the start evaluated once


# ------------------------------------------------------------------ 3. internal errors

def test_all_zero_voltage_column_is_an_input_error(case, capsys):
    _column(case.with_suffix(".csv"), 3, lambda v: 0.0)
    assert main(["compare", str(BENCH), "--case", str(case)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{case}:{_line(case, '[compare.va]')}:")
    assert "column 'va'" in err and "voltage term" in err and "internal error" not in err


def test_derivative_window_of_too_few_samples_is_widened_and_said(case, capsys):
    """Every 10th sample (200 Hz) and a 5 ms window: one sample, fewer than an order-3
    Savitzky-Golay fit needs; it is widened to 5 samples with a warning at the window's
    line (then the force's sample rate is refused, as before)."""
    csv = case.with_suffix(".csv")
    head, rows = _rows(csv)
    _write(csv, head, rows[::10])
    case.write_text(case.read_text().replace("window = 0.02", "window = 0.005"))
    assert main(["compare", str(BENCH), "--case", str(case)]) == 2
    err = capsys.readouterr().err
    assert f"{case}:{_line(case, 'window = 0.005')}:" in err
    assert "spans 1 sample" in err and "widened to 5 samples (0.025 s)" in err
    assert "sampled at 200 Hz" in err


def test_non_uniform_record_with_a_long_window_is_no_internal_error(case, capsys):
    """Steps of 0.5 ms and, every third, 0.7 ms (within the gap rule): the median step is
    0.5 ms and the record (2001 rows, 1.13 s) is resampled to 2267 samples.  A 1.05 s window
    spans 2101 samples: more than the file's rows, fewer than the grid the filter runs on;
    before the fix a ValueError (exit 3)."""
    csv = case.with_suffix(".csv")
    head, rows = _rows(csv)
    steps = np.where(np.arange(len(rows)) % 3 == 2, 0.7e-3, 0.5e-3)
    t = np.concatenate([[0.0], np.cumsum(steps[:-1])])
    rows = [[f"{tk:.6f}"] + r[1:] for tk, r in zip(t, rows)]
    _write(csv, head, rows)
    case.write_text(case.read_text().replace("window = 0.02", "window = 1.05")
                    .replace("to = 1.0", f"to = {t[-1]:.4f}"))
    code = main(["compare", str(BENCH), "--case", str(case)])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "internal error" not in err


def test_an_offset_that_moves_the_window_out_of_the_record_is_refused(case, capsys):
    """(found by the fuzzer) [offset] value = 1e9: every compared time clipped to the end of
    the run, one sample left, an internal error in the regime split; now refused at the
    value's line.  A short window with an estimated offset searches a quarter of the window
    instead of 50 ms (which needs 0.2 s of window: before, a ValueError, exit 3)."""
    text = case.read_text()
    case.write_text(text + "\n[offset]\nvalue = 1e9\n")
    assert main(["compare", str(BENCH), "--case", str(case)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{case}:{_line(case, 'value = 1e9')}:")
    assert "leaves 0 samples of the compare window" in err
    from mechanet.identify.objective import Problem
    from mechanet.measure.case import load_case

    case.write_text(text.replace("to = 1.0", "to = 0.3") + "\n[offset]\nestimate = true\n")
    offsets = Problem(BENCH, [load_case(case)]).estimate_offsets(None)
    assert abs(offsets["case1"]) <= 0.25 * 198 * 0.5e-3      # 201 samples in the window
    case.write_text(text.replace("to = 1.0", "to = 0.2049"))
    assert main(["compare", str(BENCH), "--case", str(case)]) == 2
    assert "the window holds 10 samples; at least 20 are needed" in capsys.readouterr().err


def test_outputs_into_a_missing_directory_or_onto_a_directory_are_refused_first(
        case, tmp_path, capsys, monkeypatch):
    from mechanet.solvers import Model

    def no_run(*a, **k):
        raise AssertionError("simulated before the output paths were checked")
    monkeypatch.setattr(Model, "tran", no_run)
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("x")
    missing = tmp_path / "missing"
    cases = ["--case", str(case)]
    runs = [
        (["fit", str(BENCH), *cases, "--free", "iac=0:20", "-o", str(missing / "f.json")],
         "does not exist"),
        (["fit", str(BENCH), *cases, "--free", "iac=0:20", "-o", str(tmp_path / "adir")],
         "is a directory"),
        (["compare", str(BENCH), *cases, "--report", str(tmp_path / "afile")], "is a file"),
        (["compare", str(BENCH), *cases, "--report", str(missing / "rep")], "does not exist"),
        (["diagnose", str(BENCH), *cases, "--json", str(missing / "d.json")], "does not exist"),
        (["diagnose", str(BENCH), *cases, "--apply", str(tmp_path / "adir")], "is a directory"),
        (["diagnose", str(BENCH), *cases, "--report", str(tmp_path / "afile")], "is a file"),
    ]
    for argv, words in runs:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert words in err and "internal error" not in err, (argv, err)
    assert not missing.exists() and list((tmp_path / "adir").iterdir()) == []


# ------------------------------------------------------------------ 4. before simulating

def test_unknown_drive_element_is_reported_at_the_case_file_line(case, tmp_path, capsys):
    case.write_text(case.read_text().replace("[drive.Xx]", "[drive.Xq]"))
    line = _line(case, "[drive.Xq]")
    for argv in (["compare", str(BENCH), "--case", str(case)],
                 ["fit", str(BENCH), "--case", str(case), "--free", "iac=0:20", *FAST,
                  "-o", str(tmp_path / "f.json")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"{case}:{line}:") and "'Xq' is not an element" in err
        assert "Xx" in err          # the sources it could drive


def test_checks_that_need_no_simulation_run_before_the_first(case, tmp_path, capsys,
                                                              monkeypatch):
    """A second case with a wrong probe, a --set or [params] name the netlist lacks, a
    parameter both free and fixed: each refused with no simulation run at all (before, the
    first case was simulated before the second's probe was looked at)."""
    from mechanet.solvers import Model

    def no_run(*a, **k):
        raise AssertionError("a simulation ran before the input was checked")
    monkeypatch.setattr(Model, "tran", no_run)
    bad = tmp_path / "bad.toml"
    bad.write_text(case.read_text().replace('probe = "F(Xx)"', 'probe = "F(Xq)"'))
    assert main(["compare", str(BENCH), "--case", str(case), str(bad)]) == 2
    err = capsys.readouterr().err
    probe_line = _line(bad, 'probe = "F(Xq)"')
    assert err.startswith(f"{bad}:{probe_line}:"), err
    assert main(["compare", str(BENCH), "--case", str(case), "--set", "nope=1"]) == 2
    assert "--set nope: the netlist" in capsys.readouterr().err
    odd = tmp_path / "odd.toml"
    odd.write_text(case.read_text().replace("re = 8.0", "rload = 8.0"))
    assert main(["compare", str(BENCH), "--case", str(odd)]) == 2
    assert capsys.readouterr().err.startswith(f"{odd}:{_line(odd, 'rload')}:")
    assert main(["fit", str(BENCH), "--case", str(case), "--free", "iac=0:20", "--set",
                 "iac=1", "-o", str(tmp_path / "f.json")]) == 2
    assert "either identified or fixed" in capsys.readouterr().err
    assert main(["fit", str(BENCH), "--case", str(case), "--free", "iac=5:1",
                 "-o", str(tmp_path / "f.json")]) == 2
    assert "lo < hi" in capsys.readouterr().err
    assert main(["diagnose", str(BENCH), "--case", str(case), "--candidates", "nope"]) == 2
    assert "--candidates: unknown effect(s) nope" in capsys.readouterr().err


# ------------------------------------------------------------------ 9. papercuts

def test_compare_shows_progress_on_a_terminal_unless_quiet(case, capsys, monkeypatch):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    assert main(["compare", str(BENCH), "--case", str(case)]) == 0
    err = capsys.readouterr().err
    assert "compare [" in err and "3/3 simulations" in err
    assert main(["compare", str(BENCH), "--case", str(case), "-q"]) == 0
    cap = capsys.readouterr()
    assert "compare [" not in cap.err and "case case1: fitness" in cap.out


def test_every_option_of_compare_fit_diagnose_has_help(capsys):
    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    for name in ("compare", "fit", "diagnose"):
        for action in sub.choices[name]._actions:
            assert action.help, f"{name} {action.option_strings or action.dest} has no help"
    assert main(["fit", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "at least 5" in text and "default 30" in text and "default 200" in text
    assert "--restart" in text


def test_spline_derivative_of_huge_values_is_scaled_not_an_overflow(case):
    """A spline drive of a column near 1e160: the smoothing factor (a sum of squares) was an
    OverflowError (exit 3); fitted on the column divided by a power of two it is the same
    spline, scaled."""
    from mechanet.measure.data import load_csv
    from mechanet.measure.derivative import differentiate

    m = load_csv(case.with_suffix(".csv"))
    x = m.columns["x"]
    ref, info = differentiate(m.t, x, "spline", 0.02, 3)
    big, info_big = differentiate(m.t, 1e160 * x, "spline", 0.02, 3)
    assert np.all(np.isfinite(big)) and info_big.knots == info.knots
    assert np.allclose(big, 1e160 * ref, rtol=1e-9, atol=1e-9 * 1e160 * np.max(np.abs(ref)))


class _DyingProblem:
    """A stand-in Problem whose fitness kills its worker process: once (a marker file
    remembers it) or always."""

    def __init__(self, marker: str, always: bool = False):
        self.marker = marker
        self.always = always

    def fitness(self, x) -> float:
        import os
        import signal

        if self.always or not os.path.exists(self.marker):
            open(self.marker, "w").close()
            os.kill(os.getpid(), signal.SIGKILL)
        return float(sum(x))


def test_fit_worker_killed_once_is_evaluated_again_twice_is_a_failed_fit(tmp_path):
    """A killed evaluator process broke the pool (BrokenProcessPool, exit 3 on main); now the
    population is evaluated again in new workers, with a warning, and a second death is a
    SimulationError (exit 1) that says how to resume."""
    import warnings

    from mechanet.errors import SimulationError, SimulationWarning
    from mechanet.identify.parallel import Evaluator

    X = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with Evaluator(_DyingProblem(str(tmp_path / "once")), jobs=2) as ev:
            assert list(ev(X)) == [3.0, 7.0, 11.0]
    assert any(isinstance(w.message, SimulationWarning) and "died" in str(w.message)
               for w in caught)
    with Evaluator(_DyingProblem(str(tmp_path / "always"), always=True), jobs=2) as ev:
        with pytest.raises(SimulationError, match="died twice"):
            ev(X)
