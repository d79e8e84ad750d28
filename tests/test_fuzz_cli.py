"""The CLI fuzzer, quick run: a few hundred seeded mutants of the examples, case files and
command lines through the real ``mechanet.cli.main`` (forked children; tests/fuzz/).  The
project's goal: no internal error (exit 3), no signal crash, no traceback, no hang or timeout,
and every refusal (exit 2) located (``file:line:col:``, or for a bad command-line argument a
message naming it).  The long run is ``benchmarks/bench_fuzz.py``.

``MECHANET_FUZZ_COUNT`` / ``MECHANET_FUZZ_SEED`` change the run (defaults 300 and 20260).
"""
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from fuzz import mutate, runner  # noqa: E402

SEED = int(os.environ.get("MECHANET_FUZZ_SEED", "20260"))
COUNT = int(os.environ.get("MECHANET_FUZZ_COUNT", "300"))
TIMEOUT = 10.0


def test_mutants_are_deterministic():
    corpus = mutate.Corpus()
    a = [m.digest() for m in mutate.mutants(corpus, SEED, 40, "quick")]
    b = [mutate.make_mutant(corpus, SEED, k, "quick").digest() for k in range(40)]
    assert a == b
    assert len(set(a)) > 30
    fams = {mutate.make_mutant(corpus, SEED, k, "quick").family for k in range(200)}
    assert fams == set(mutate.FAMILIES["quick"])
    for profile in ("quick", "full"):          # every mutator runs without error
        for m in mutate.mutants(corpus, SEED + 1, 1000, profile):
            assert m.argv is not None and m.files
            assert all(not p.startswith(("/", "..")) for p in m.files)


def _fresh(body: str, tmp_path: Path, timeout: float) -> None:
    """Run ``body(tmp_path)`` of this module in a new interpreter: the runner forks, and a
    pytest-xdist worker has threads (execnet's) whose locks a forked child can inherit held,
    which showed as rare 'hangs' of mutants that take 1.6 s in a fresh process."""
    import subprocess

    here = str(Path(__file__).parent)
    code = (f"import sys; sys.path.insert(0, {here!r}); import test_fuzz_cli as t; "
            f"t.{body}(__import__('pathlib').Path({str(tmp_path)!r}))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=timeout)
    if r.returncode != 0:
        pytest.fail(r.stdout[-6000:] + r.stderr[-6000:], pytrace=False)


def test_runner_classifies(tmp_path):
    """The harness itself: exit codes, a location, a traceback and a timeout are told apart."""
    _fresh("_runner_classifies", tmp_path, 300)


def _runner_classifies(tmp_path):
    corpus = mutate.Corpus()
    base = corpus.netlist_files("rc_step.cir")
    bad = dict(base)
    bad["rc_step.cir"] = base["rc_step.cir"].replace(b"R1 in out", b"R1 in out out")
    ms = [mutate.Mutant(0, 0, "t", "line", "rc_step.cir", [], ["check", "rc_step.cir"], base),
          mutate.Mutant(0, 1, "t", "line", "rc_step.cir", [], ["check", "rc_step.cir"], bad),
          mutate.Mutant(0, 2, "t", "argv", "rc_step.cir", [], ["rnu"], base, ["rnu"]),
          mutate.Mutant(0, 3, "t", "argv", "rc_step.cir", [], ["run", "rc_step.cir", "-o",
                                                              "x.csv", "--bogus"], base)]
    long = corpus.netlist_files("rlc_series.cir")
    long["rlc_series.cir"] = long["rlc_series.cir"].replace(b".tran 1u 10m", b".tran 1u 100")
    ms.append(mutate.Mutant(0, 4, "t", "line", "rlc_series.cir", [], ["run", "rlc_series.cir",
                                                                       "-o", "x.csv"], long))
    r = runner.Runner(timeout=3.0, jobs=2, workdir=tmp_path)
    r.prepare([(["check", "rlc_series.cir"], corpus.netlist_files("rlc_series.cir"))])
    got = {o.name: o for o in r.run(ms)}
    assert got["s0-k00000"].status == "ok"
    assert got["s0-k00001"].status == "input" and got["s0-k00001"].located
    assert got["s0-k00002"].status == "input" and got["s0-k00002"].located
    assert got["s0-k00003"].status == "input" and got["s0-k00003"].located   # argparse
    assert not any(got[f"s0-k0000{k}"].bad for k in range(4))
    slow = got["s0-k00004"]
    assert slow.status == "timeout" and slow.bad and slow.timeout_kind in ("slow", "stall")
    assert "advance" in slow.stderr          # faulthandler's stack dump
    assert runner.innermost_mechanet_frame(slow.stderr)
    assert slow.wall < 3 * 3.0 + 3.0


def test_fuzz_cli_quick(tmp_path):
    _fresh("_fuzz_cli_quick", tmp_path, 900)


def _fuzz_cli_quick(tmp_path):
    corpus = mutate.Corpus()
    r = runner.Runner(timeout=TIMEOUT, jobs=1, workdir=tmp_path)
    warm = [(["check", "-q", t], corpus.netlist_files(t)) for t in mutate.QUICK_RUN_TARGETS]
    files, tname, _ = corpus.case_files(mutate.QUICK_CASES[0])
    warm.append((["compare", mutate.CASE_NETLIST, "--case", tname], files))
    r.prepare(warm)
    ms = {}

    def keep(o, m):
        ms[o.name] = m

    results = r.run(mutate.mutants(corpus, SEED, COUNT, "quick"), keep)
    assert len(results) == COUNT
    bad = runner.groups(results)
    if bad:
        lines = [f"seed {SEED}, {COUNT} mutants (profile quick, timeout {TIMEOUT:g} s):",
                 runner.format_table(results), "", "bad mutants by cause:"]
        for sig, os_ in bad:
            ex = os_[0]
            lines.append(f"{len(os_):4d}  {sig}")
            lines.append(f"      e.g. {ex.name}: {'; '.join(ex.ops)[:100]}")
            lines.append(f"      cd <files> && {ms[ex.name].command_line()[:120]}")
        lines.append("reproduce: python benchmarks/bench_fuzz.py --profile quick --seed "
                     f"{SEED} --count {COUNT} --timeout {TIMEOUT:g} --out DIR")
        raise SystemExit("\n".join(lines))
