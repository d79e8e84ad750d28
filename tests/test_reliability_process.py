"""Process faults and outputs of ``run`` and ``sweep`` (issue 10, items 3 and 8): a killed
sweep worker costs one point, not the sweep; killing the parent takes its workers with it; a
run killed while writing leaves the previous file, never a truncated one; a failed run removes
the outputs it would have replaced; bad ``-o``/``--plot`` are refused before anything runs."""
from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import types
from pathlib import Path

import numpy as np
import pytest

import mechanet.api as mn
from mechanet.cli import main
from mechanet.outputs import TMP_SUFFIX
from mechanet.reports.csvout import write_csv
from mechanet.reports.measure import write_json
from mechanet.reports.plot import plot, plot_formats
from mechanet.solvers.result import Result
from mechanet.sweeps import load_results, run_sweep

EX = Path(__file__).resolve().parents[1] / "examples"

# A square wave into an RC, its run length a parameter: 1-3 ms points take ~0.1 s, a 0.1 s
# point ~2 s and a 1 s point ~20 s, long enough to find and kill the worker computing it.
SLOW = """RC square wave, run length as a parameter
.param tend=2m
V1 in 0 PULSE(0 1 0 1u 1u 50u 100u)
R1 in out 1k
C1 out 0 1u
.tran 1u {tend}
.meas tran vend FIND v(out) AT=1m
.end
"""

# Static friction fs=10 N holds a 5 N push; at 15 N (between fs and fc = 20 N) no mode is
# consistent and the run fails (SimulationError, exit 1): the deck of test_sweep.
from test_sweep import FRICTION  # noqa: E402

linux_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(),
                                reason="finds worker processes through /proc (Linux)")


def _deck(tmp_path, text, name="deck.cir"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _rows(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


# ----------------------------------------------------------------------------- /proc helpers

def _stat(pid):
    """(state, ppid, utime) of a process, or None once it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text.rsplit(")", 1)[1].split()
    return fields[0], int(fields[1]), int(fields[11])


def _children(pid):
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            st = _stat(int(d))
            if st is not None and st[1] == pid and st[0] != "Z":
                out.append(int(d))
    return out


def _workers(pid):
    """The sweep's worker processes: its children started by multiprocessing's spawn (not
    its resource tracker)."""
    out = []
    for c in _children(pid):
        try:
            cmd = Path(f"/proc/{c}/cmdline").read_bytes()
        except OSError:
            continue
        if b"spawn_main" in cmd:
            out.append(c)
    return out


def _alive(pid):
    st = _stat(pid)
    return st is not None and st[0] != "Z"


def _wait(cond, timeout, what):
    deadline = time.monotonic() + timeout
    while True:
        v = cond()
        if v:
            return v
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


class _Sweep:
    """``mechanet sweep`` as a subprocess in its own process group (killed at the end, with
    any worker it left behind)."""

    def __init__(self, tmp_path, values, jobs=2):
        self.deck = _deck(tmp_path, SLOW, "slow.cir")
        self.out = tmp_path / "slow.sweep.csv"
        self.log = open(tmp_path / "stderr.txt", "w+")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "mechanet", "sweep", str(self.deck), "--param",
             f"tend={values}", "--jobs", str(jobs), "-o", str(self.out)],
            stdout=subprocess.DEVNULL, stderr=self.log, start_new_session=True,
            # compiled kernels would make the slow point as quick as the short ones (an earlier
            # test in this process may have left MECHANET_JIT=1: compile.kernels sets it)
            env={**os.environ, "MECHANET_JIT": "0"})

    def rows(self):
        return self.out.read_text().count("\n") - 1 if self.out.exists() else -1

    def finish(self, timeout=120):
        rc = self.proc.wait(timeout=timeout)
        self.log.seek(0)
        return rc, self.log.read()

    def close(self):
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        self.proc.wait(timeout=30)
        self.log.close()


# ----------------------------------------------------------------------------- worker faults

def _kill_the_slow_points_worker(sw):
    """Once the three short points are in the CSV, SIGKILL every worker of the sweep: the one
    computing tend=0.1 (~2 s) and an idle one that may still be ending (its death costs no
    point).  The slow point comes first in the grid, so it is being computed from the start
    (a loaded machine cannot delay its dispatch past the kill).  Returns the pids killed."""
    _wait(lambda: sw.rows() >= 3 or sw.proc.poll() is not None, 120, "three rows")
    assert sw.proc.poll() is None and sw.rows() == 3, "the slow point ended before the kill"
    old = _workers(sw.proc.pid)
    assert old
    for w in old:
        os.kill(w, signal.SIGKILL)
    return old


@linux_proc
def test_point_whose_worker_is_killed_twice_is_failed_and_the_sweep_goes_on(tmp_path):
    sw = _Sweep(tmp_path, "0.1,1m,2m,3m")
    try:
        old = _kill_the_slow_points_worker(sw)
        # the point goes to a new worker: kill that one too
        new = _wait(lambda: [w for w in _workers(sw.proc.pid) if w not in old]
                    or sw.proc.poll() is not None, 60, "a new worker")
        if new is not True:
            os.kill(new[0], signal.SIGKILL)
        rc, err = sw.finish()
    finally:
        sw.close()
    assert rc == 1, err                          # a failed point, not an internal error
    head, rows = _rows(sw.out)
    by = {r[0]: dict(zip(head, r)) for r in rows}
    assert sorted(by) == ["0.001", "0.002", "0.003", "0.1"]
    for t in ("0.001", "0.002", "0.003"):
        assert by[t]["status"] == "ok" and float(by[t]["vend [V]"]) > 0
    bad = by["0.1"]
    assert bad["status"] == "failed" and bad["vend [V]"] == ""
    assert "worker process died (signal 9, SIGKILL)" in bad["message"]
    assert "2 attempts" in bad["message"] and "not tried again" in bad["message"]
    assert "the worker process computing tend=0.1 died (signal 9, SIGKILL); computing the " \
           "point again in a new worker" in err
    # a rerun does not compute the recorded failure again (it is in the CSV)
    assert main(["sweep", str(sw.deck), "--param", "tend=0.1,1m,2m,3m", "-o", str(sw.out),
                 "--jobs", "1", "-q"]) == 1


@linux_proc
def test_point_whose_worker_is_killed_once_is_computed_again(tmp_path):
    sw = _Sweep(tmp_path, "0.1,1m,2m,3m")
    try:
        _kill_the_slow_points_worker(sw)
        rc, err = sw.finish()
    finally:
        sw.close()
    assert rc == 0, err
    head, rows = _rows(sw.out)
    by = {r[0]: dict(zip(head, r)) for r in rows}
    assert len(rows) == 4 and all(r["status"] == "ok" for r in by.values())
    assert "earlier attempt died (signal 9, SIGKILL); computed again" in by["0.1"]["message"]
    # v(out) at 1 ms does not depend on how long the run goes on: the same number, bit for bit
    assert by["0.1"]["vend [V]"] == by["0.002"]["vend [V]"] == by["0.003"]["vend [V]"]


def test_workers_that_keep_dying_stop_the_sweep(tmp_path, monkeypatch):
    from mechanet.errors import SimulationError
    from mechanet.sweeps import runner

    # the sweep's worker replaced by one that dies before computing anything (as when
    # mechanet cannot be imported there); in a small module the spawned workers can import
    (tmp_path / "dying_worker.py").write_text(
        "import os\n\n\ndef main(conn, job, parent_pid):\n    os._exit(1)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import dying_worker

    monkeypatch.setattr(runner, "_worker_main", dying_worker.main)
    deck = _deck(tmp_path, (EX / "rc_step.cir").read_text())
    out = tmp_path / "s.csv"
    with pytest.warns(UserWarning, match="died \\(exit code 1\\); computing the point again"):
        with pytest.raises(SimulationError, match="6 worker processes in a row died without "
                                                  "computing a point"):
            run_sweep(str(deck), ["rval=1k,2k,3k,4k"], out, jobs=2, progress=False)
    head, rows = _rows(out)
    # the points that died twice before the sweep stopped are recorded, nothing else
    assert rows and len(rows) < 4
    for r in rows:
        row = dict(zip(head, r))
        assert row["status"] == "failed"
        assert row["message"].startswith("worker process died (exit code 1) on each of 2 "
                                         "attempts at this point")


@linux_proc
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_killing_the_sweep_takes_its_workers_with_it(tmp_path, sig):
    sw = _Sweep(tmp_path, "1,1.5")          # two ~20 s points, one per worker
    try:
        _wait(lambda: len(_workers(sw.proc.pid)) == 2 or sw.proc.poll() is not None, 120,
              "two workers")
        time.sleep(1.5)                      # both are inside their point
        kids = _children(sw.proc.pid)        # workers and multiprocessing's resource tracker
        assert len(kids) >= 2 and sw.proc.poll() is None
        os.kill(sw.proc.pid, sig)
        rc, err = sw.finish(timeout=30)
        t0 = time.monotonic()
        left = kids
        while left and time.monotonic() - t0 < 5.0:
            time.sleep(0.02)
            left = [k for k in kids if _alive(k)]
        gone_after = time.monotonic() - t0
    finally:
        sw.close()
    assert not left, f"still running {gone_after:.1f} s after the parent: {left}"
    print(f"{sig.name}: {len(kids)} children gone {gone_after:.3f} s after the parent")
    if sig == signal.SIGTERM:
        assert rc == 1 and "terminated (SIGTERM)" in err, (rc, err)
        head, rows = _rows(sw.out)               # the results file is whole (header only)
        assert head[0] == "tend" and rows == []
    else:
        assert rc == -signal.SIGKILL


@linux_proc
def test_orphan_watcher_without_the_kernel_signal(tmp_path):
    """The portable fallback of die_with_parent (a thread noticing the parent pid change)
    ends an orphan on its own, as on systems without PR_SET_PDEATHSIG."""
    grandchild = ("import time, mechanet.procs as p; p._pdeathsig = lambda *a: False; "
                  "armed = p.die_with_parent(poll=0.1); print('armed', armed, flush=True); "
                  "time.sleep(120)")
    middle = textwrap.dedent(f"""
        import subprocess, sys, time
        c = subprocess.Popen([sys.executable, "-c", {grandchild!r}])
        print(c.pid, flush=True)
        time.sleep(120)
    """)
    proc = subprocess.Popen([sys.executable, "-c", middle], stdout=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        pid = int(proc.stdout.readline())
        assert proc.stdout.readline().split() == ["armed", "False"]
        assert _alive(pid)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        t0 = time.monotonic()
        _wait(lambda: not _alive(pid), 5.0, "the orphan to end")
        assert time.monotonic() - t0 < 2.0
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=10)


def test_dask_killed_worker_is_a_failed_point(tmp_path, monkeypatch, capsys):
    """A task whose Dask workers all died (KilledWorker) is that point's failure; the other
    points are recorded (a stand-in for dask.distributed, which reports it that way)."""
    class KilledWorker(Exception):
        pass

    class Future:
        def __init__(self, fn, args, key):
            self.fn, self.args, self.key = fn, args, key

        def result(self):
            if self.args[1][0] == 2000.0:
                raise KilledWorker("Attempted to run task on 3 different workers, but all "
                                   "those workers died while running it")
            return self.fn(*self.args)

        def cancel(self):
            pass

    class Client:
        def __init__(self, address, timeout=None, set_as_default=None):
            pass

        def scatter(self, obj, broadcast=False, hash=True):
            return obj

        def submit(self, fn, *args, pure=True, key=None):
            return Future(fn, args, key)

        def as_current(self):
            import contextlib

            return contextlib.nullcontext()

        def close(self):
            pass

    fake = types.SimpleNamespace(Client=Client, as_completed=iter, KilledWorker=KilledWorker)
    monkeypatch.setitem(sys.modules, "distributed", fake)
    deck = _deck(tmp_path, (EX / "rc_step.cir").read_text())
    out = tmp_path / "d.csv"
    assert main(["sweep", str(deck), "--param", "rval=1k,2k,3k", "--scheduler",
                 "tcp://127.0.0.1:1", "-o", str(out), "-q"]) == 1
    head, rows = _rows(out)
    by = {r[0]: dict(zip(head, r)) for r in rows}
    assert by["1000.0"]["status"] == "ok" and by["3000.0"]["status"] == "ok"
    assert by["2000.0"]["status"] == "failed"
    assert "Dask worker process died" in by["2000.0"]["message"]


# ----------------------------------------------------------------------------- atomic outputs

def _result(n=400):
    t = np.linspace(0.0, 1.0, n)
    return Result("tran", t, {"v(out)": np.sin(t), "i(r1)": np.cos(t)},
                  {"v(out)": "V", "i(r1)": "A"})


def _no_temp(directory):
    return [p.name for p in Path(directory).iterdir() if p.name.endswith(TMP_SUFFIX)] == []


def test_csv_writer_failing_midway_leaves_the_previous_file(tmp_path, monkeypatch):
    path = tmp_path / "out.csv"
    write_csv(_result(50), path)
    before = path.read_bytes()
    import mechanet.reports.csvout as csvout

    real = csvout.csv.writer

    class Cut:
        def __init__(self, fh, **kw):
            self.w, self.n = real(fh, **kw), 0

        def writerow(self, row):
            self.n += 1
            if self.n > 100:
                raise KeyboardInterrupt      # a Ctrl-C / SIGTERM in the middle of the rows
            return self.w.writerow(row)

    monkeypatch.setattr(csvout.csv, "writer", Cut)
    with pytest.raises(KeyboardInterrupt):
        write_csv(_result(400), path)
    assert path.read_bytes() == before and _no_temp(tmp_path)


@pytest.mark.parametrize("kind", ["json", "plot", "export", "reduce"])
def test_other_writers_killed_before_the_end_leave_the_previous_file(tmp_path, monkeypatch,
                                                                      kind):
    """Interrupted at the last moment (before the data reach the disk), every writer leaves
    the previous file as it was and no temporary file."""
    path = tmp_path / {"json": "m.meas.json", "plot": "p.png", "export": "x.cir",
                       "reduce": "r.cir"}[kind]
    path.write_bytes(b"previous contents\n")
    import mechanet.outputs as outputs

    def interrupted(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(outputs.os, "fsync", interrupted)
    deck = str(EX / "rc_step.cir")
    if kind == "json":
        with pytest.raises(KeyboardInterrupt):
            write_json({"vend": 1.0}, path)
    elif kind == "plot":
        with pytest.raises(KeyboardInterrupt):
            plot(_result(), path)
    else:
        args = ["export-spice", deck] if kind == "export" else ["reduce", deck, "-q"]
        assert main(args + ["-o", str(path)]) == 1            # "interrupted"
    assert path.read_bytes() == b"previous contents\n" and _no_temp(tmp_path)


def test_run_killed_while_writing_its_csv_leaves_no_truncated_file(tmp_path):
    """SIGKILL of ``mechanet run`` in the middle of writing the CSV: the final name still
    holds the previous file, whole; only a hidden temporary file is left."""
    deck = str(EX / "rc_step.cir")
    out = tmp_path / "rc.csv"
    assert main(["run", deck, "-o", str(out), "-q"]) == 0
    before = out.read_bytes()
    script = textwrap.dedent(f"""
        import csv, sys, time
        real = csv.writer
        class Slow:
            def __init__(self, fh, **kw):
                self.w, self.n = real(fh, **kw), 0
            def writerow(self, row):
                self.n += 1
                if self.n == 200:
                    print("MID", flush=True)
                    time.sleep(120)
                return self.w.writerow(row)
        csv.writer = Slow
        from mechanet.cli import main
        sys.exit(main(["run", {deck!r}, "-o", {str(out)!r}, "-q"]))
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        assert proc.stdout.readline().strip() == "MID"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    assert out.read_bytes() == before
    left = [p for p in tmp_path.iterdir() if p.name not in ("rc.csv", "rc.meas.json")]
    assert left, "the kill came after the write"
    assert all(p.name.startswith(".rc.csv.") and p.name.endswith(TMP_SUFFIX) for p in left)


def test_sweep_csv_cut_last_line_is_never_read_as_data(tmp_path, capsys):
    deck = _deck(tmp_path, (EX / "rc_step.cir").read_text())
    out = tmp_path / "r.csv"
    args = ["sweep", str(deck), "--param", "rval=1k:3k:1k", "-o", str(out), "--jobs", "1",
            "-q"]
    assert main(args) == 0
    full = out.read_text()
    # cut inside the last cell (wall_s): the row still has every column, one number is wrong
    out.write_text(full[:-3])
    with pytest.warns(UserWarning, match="cut short"):
        table = load_results(out, ["rval"])
    assert list(table["rval"]) == [1000.0, 2000.0]
    capsys.readouterr()
    assert main(args) == 0                    # resume: the cut row is dropped and recomputed
    err = capsys.readouterr().err
    assert f"{out}: dropped its last line, cut short by a kill" in err
    assert "that point is computed again" in err
    head, rows = _rows(out)
    assert [r[0] for r in rows] == ["1000.0", "2000.0", "3000.0"]
    assert [r[:-1] for r in rows] == [r[:-1] for r in list(csv.reader(full.splitlines()))[1:]]


# ----------------------------------------------------------------------------- stale outputs

def test_failed_run_removes_the_outputs_of_an_earlier_run(tmp_path, capsys):
    deck = _deck(tmp_path, FRICTION, "fr.cir")
    csv_path, meas, png = tmp_path / "fr.csv", tmp_path / "fr.meas.json", tmp_path / "fr.png"
    assert main(["run", str(deck), "--plot", str(png), "-q"]) == 0
    assert csv_path.exists() and meas.exists() and png.exists()
    capsys.readouterr()
    assert main(["run", str(deck), "--set", "f=15", "--plot", str(png), "-q"]) == 1
    err = capsys.readouterr().err
    assert "no consistent mode" in err
    assert f"note: removed stale {csv_path}, {meas}, {png} from an earlier run" in err
    assert not csv_path.exists() and not meas.exists() and not png.exists()
    assert _no_temp(tmp_path)


def test_interrupted_run_removes_stale_outputs(tmp_path, capsys, monkeypatch):
    deck = _deck(tmp_path, FRICTION, "fr.cir")
    assert main(["run", str(deck), "-q"]) == 0
    from mechanet.solvers import Model

    def interrupted(self, *a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(Model, "run", interrupted)
    capsys.readouterr()
    assert main(["run", str(deck), "-q"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("interrupted\n") and "removed stale" in err
    assert not (tmp_path / "fr.csv").exists() and not (tmp_path / "fr.meas.json").exists()


def test_run_without_measures_removes_a_stale_meas_json(tmp_path, capsys):
    out = tmp_path / "x.csv"
    meas = tmp_path / "x.meas.json"
    with_meas = _deck(tmp_path, FRICTION, "a.cir")
    assert main(["run", str(with_meas), "-o", str(out), "-q"]) == 0
    assert json.loads(meas.read_text())["vend"] == pytest.approx(0.0, abs=1e-9)
    without = _deck(tmp_path, FRICTION.replace(".meas tran vend FIND vel(n) AT=0.1\n", ""),
                    "b.cir")
    capsys.readouterr()
    assert main(["run", str(without), "-o", str(out), "-q"]) == 0
    assert not meas.exists() and out.exists()
    assert f"removed stale {meas} from an earlier run" in capsys.readouterr().err


def test_several_analyses_write_numbered_files_in_the_plot_format(tmp_path):
    deck = _deck(tmp_path, (EX / "rc_step.cir").read_text().replace(".tran", ".op\n.tran"))
    out, fig = tmp_path / "r.csv", tmp_path / "p.svg"
    assert main(["run", str(deck), "-o", str(out), "--plot", str(fig), "-q"]) == 0
    csvs = sorted(p.name for p in tmp_path.glob("r.*.csv"))
    assert sorted(n.split(".")[1] for n in csvs) == ["1", "2"]
    assert sorted(n.split(".")[2] for n in csvs) == ["op", "tran"]
    tran = next(n for n in csvs if ".tran." in n)
    assert [p.name for p in tmp_path.glob("*.meas.json")] == [tran[:-4] + ".meas.json"]
    for name in ("p.1.svg", "p.2.svg"):
        assert b"<svg" in (tmp_path / name).read_bytes()[:400]
    assert not list(tmp_path.glob("*.png")) and _no_temp(tmp_path)


# ----------------------------------------------------------------------------- bad outputs

@pytest.fixture
def nothing_runs(monkeypatch):
    """Parsing or running the netlist fails the test: the refusal must come first."""
    def forbidden(*a, **k):
        raise AssertionError("the netlist was read before the outputs were checked")

    for name in ("load", "parse", "parses"):
        monkeypatch.setattr(mn, name, forbidden)


@pytest.mark.parametrize("case", [
    "run -o MISSING/x.csv", "run -o DIR", "run --plot x.xyz", "run --plot plot",
    "run --plot MISSING/p.png", "sweep -o MISSING/s.csv", "sweep -o DIR",
    "reduce -o MISSING/r.cir", "reduce --json DIR", "export-spice -o MISSING/x.cir",
    "export-spice -o DIR"])
def test_bad_output_path_refused_before_anything_runs(tmp_path, capsys, nothing_runs, case):
    cmd, *opts = case.split()
    opts = [o.replace("MISSING", str(tmp_path / "missing")).replace("DIR", str(tmp_path))
            for o in opts]
    extra = ["--param", "rval=1k,2k", "--jobs", "1"] if cmd == "sweep" else []
    assert main([cmd, str(EX / "rc_step.cir"), *extra, *opts]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {opts[0]} ") and "internal error" not in err
    if "MISSING" in case:
        assert "does not exist" in err and "mkdir -p" in err
        assert not (tmp_path / "missing").exists()
    elif "DIR" in case:
        assert "is a directory" in err
    else:
        assert "plot format" in err or "no extension" in err
        assert all(f".{k}" in err for k in ("png", "pdf", "svg", "eps", "ps"))
    assert _no_temp(tmp_path)


def test_plot_formats_are_what_matplotlib_writes(tmp_path):
    kinds = plot_formats()
    assert {"png", "pdf", "svg", "eps", "ps"} <= set(kinds) and "xyz" not in kinds
    magic = {"pdf": b"%PDF", "png": b"\x89PNG", "eps": b"%!PS", "svg": b"<?xml"}
    for ext, head in magic.items():
        p = plot(_result(50), tmp_path / f"f.{ext}")
        assert p.read_bytes().startswith(head), ext
    from mechanet.errors import InputError

    with pytest.raises(InputError, match="not a plot format"):
        plot(_result(50), tmp_path / "f.xyz")


def test_run_sweep_api_refuses_a_missing_directory(tmp_path):
    from mechanet.errors import InputError

    with pytest.raises(InputError, match="does not exist"):
        run_sweep(str(EX / "rc_step.cir"), ["rval=1k"], tmp_path / "no" / "s.csv", jobs=1)
    assert not (tmp_path / "no").exists()


def test_reduce_check_failing_removes_a_stale_json(tmp_path, capsys, monkeypatch):
    deck = str(EX / "rc_step.cir")
    js = tmp_path / "r.json"
    js.write_text('{"lumped": "of an earlier reduction"}')
    import mechanet.reduction.check as check
    from mechanet.errors import SimulationError

    def fails(*a, **k):
        raise SimulationError("no convergence")

    monkeypatch.setattr(check, "compare", fails)
    assert main(["reduce", deck, "--check", "--json", str(js), "-o",
                 str(tmp_path / "r.cir"), "-q"]) == 1
    err = capsys.readouterr().err
    assert "no convergence" in err and f"note: removed stale {js} from an earlier run" in err
    assert not js.exists() and (tmp_path / "r.cir").exists()
