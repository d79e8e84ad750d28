"""Run mutants through the real CLI and classify what happens.

The parent imports ``mechanet.cli`` (and sympy, numpy, scipy, matplotlib) once and, when asked,
runs each pristine base command once in-process so the compiled kernels of the unmutated
circuits are in memory.  Then for every mutant it ``os.fork()``s a child that writes the
mutant's files into a fresh directory, makes it the working directory, redirects stdin from
/dev/null and stdout/stderr to files, restores the environment, warning filters and signal
handlers the parent started with, calls ``mechanet.cli.main(argv)`` and ``os._exit``s with its
return value (an exception escaping ``main`` prints its traceback and exits 1, as the real
interpreter would).  A child costs a few milliseconds instead of the ~1.5 s import of a fresh
``mechanet`` process, and inherits nothing that changes results: the kernel cache is keyed by
circuit structure.

The parent waits with a timeout: ``timeout`` seconds of the child's CPU time (so that a loaded
machine does not turn a slow run into a timeout), or three times that on the wall clock (a
child that sleeps forever).  At the deadline it samples the child twice (SIGUSR1: the
innermost mechanet frames and their local ``t``, ``t_end``, ``tstop``), then asks for a stack
dump (SIGUSR2, ``faulthandler``) and kills the child's process group with SIGKILL.  A timeout
is ``slow`` when the sampled simulation time advances fast enough to end within 30 more
timeouts, ``stall`` when it advances more slowly than that, ``hang`` when it does not advance
(or no Python frame could be sampled: stuck in C code), ``timeout`` when nothing tells.

Status of an outcome: ``ok`` (exit 0), ``sim`` (1), ``input`` (2), ``internal`` (3),
``timeout``, ``crash`` (killed by a signal), ``exitN`` (any other code).  Flags: ``traceback``
("Traceback (most recent call last)" in the output) and, for exit 2, ``located``: stderr has an
``error`` line starting with ``path:line:col:`` or, for a mutant of the command line only, the
message names the offending option or value (``Mutant.blame``; a one-character text only when
quoted) or is argparse's own refusal of an argument.
"""
from __future__ import annotations

import ctypes
import io
import json
import os
import re
import shutil
import signal
import sys
import tempfile
import time
import traceback
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

LOC_RE = re.compile(r"(?m)^[^\s:][^:\n]*:\d+:\d+: error\b")
# argparse's own refusals name the argument they refuse
ARGPARSE_RE = re.compile(r"(?m)^mechanet[\w -]*: error: (argument |unrecognized arguments|"
                         r"the following arguments are required|invalid choice)")
TB_TEXT = "Traceback (most recent call last)"
FRAME_RE = re.compile(r'File "([^"]+)", line (\d+),? in (\S+)')
BAD_STATUS = ("internal", "timeout", "crash")
KEEP_TEXT = 24_000


@dataclass
class Outcome:
    name: str
    family: str
    target: str
    ops: list[str]
    argv: list[str]
    status: str
    rc: int | None = None
    signal: str | None = None
    wall: float = 0.0
    cpu: float = 0.0
    traceback: bool = False
    located: bool | None = None
    timeout_kind: str | None = None
    stderr: str = ""
    stdout: str = ""
    probes: list = field(default_factory=list)
    raised_at: str | None = None        # exit 2: where the last InputError was made

    @property
    def unlocated(self) -> bool:
        return self.status == "input" and not self.located

    @property
    def bad(self) -> bool:
        return (self.status in BAD_STATUS or self.status.startswith("exit") or self.traceback
                or self.unlocated)

    @property
    def problems(self) -> list[str]:
        p = []
        if self.status in BAD_STATUS or self.status.startswith("exit"):
            p.append(self.status)
        if self.traceback:
            p.append("traceback")
        if self.unlocated:
            p.append("unlocated")
        return p

    def to_json(self) -> dict:
        d = asdict(self)
        d["problems"] = self.problems
        return d


# ---------------------------------------------------------------------------- helpers
def write_files(where: Path, files: dict[str, bytes]) -> None:
    where.mkdir(parents=True, exist_ok=True)
    for rel, data in files.items():
        p = where / rel
        if rel.endswith("/"):
            p.mkdir(parents=True, exist_ok=True)
        else:
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(data)


def _clip(text: str) -> str:
    if len(text) <= KEEP_TEXT:
        return text
    return (text[:KEEP_TEXT * 3 // 4] + f"\n[... {len(text) - KEEP_TEXT} characters cut ...]\n"
            + text[-KEEP_TEXT // 4:])


def _read(path: Path) -> str:
    try:
        return path.read_bytes().decode("utf-8", "backslashreplace")
    except FileNotFoundError:
        return ""


def innermost_mechanet_frame(text: str) -> str | None:
    """``file:function`` of the innermost frame in the mechanet package of a traceback (the
    last one) or of a faulthandler dump (the first one: most recent call first)."""
    frames = []
    for block in re.split(r"(?m)^(?=Traceback \(most recent call last\)|"
                          r"(?:Current thread|Thread) 0x)", text):
        found = [f for f in FRAME_RE.findall(block) if "/mechanet/" in f[0].replace("\\", "/")
                 and "/tests/fuzz/" not in f[0]]
        if found:
            first = "most recent call first" in block
            frames.append((block.startswith("Current thread"), found[0] if first
                           else found[-1]))
    if not frames:
        return None
    path, line, func = next((f for cur, f in frames if cur), frames[-1][1])
    return f"mechanet/{path.replace(chr(92), '/').rsplit('/mechanet/', 1)[1]}:{func} (line {line})"


def signature(o: Outcome) -> str:
    """A short text grouping outcomes that likely share one cause."""
    def norm(s: str) -> str:
        s = re.sub(r"'[^']{0,200}'", "'…'", s)
        s = re.sub(r"[-+]?\d+(\.\d+)?([eE][-+]?\d+)?", "N", s)
        return s[:140]

    if o.status == "timeout":
        frame = innermost_mechanet_frame(o.stderr) or "?"
        return f"timeout/{o.timeout_kind}: {re.sub(r' [(]line N[)]', '', norm(frame))}"
    lines = [l for l in o.stderr.splitlines() if l.strip()]
    if o.status == "internal":
        l = next((l for l in lines if l.startswith("internal error")), lines[-1] if lines
                 else "")
        return "exit 3: " + norm(l.split(" -- ")[0])
    if o.traceback:
        return "traceback: " + norm(lines[-1] if lines else "")
    if o.unlocated:
        l = next((l for l in lines if "error" in l), lines[0] if lines else "(no message)")
        return "unlocated: " + norm(re.sub(r"^\S+: ", "", l))
    return o.status + ": " + norm(lines[0] if lines else "")


# ---------------------------------------------------------------------------- the child
_TIME_NAMES = ("t", "t_end", "tstop", "t_stop", "tend")


def _probe_handler(path: str):
    def handler(signum, frame):
        stack = []
        f = frame
        while f is not None and len(stack) < 12:
            fn = f.f_code.co_filename
            if "mechanet" in fn or "/k_" in fn:
                loc = f.f_locals
                times = {k: float(loc[k]) for k in _TIME_NAMES
                         if isinstance(loc.get(k), (int, float))}
                stack.append([fn.rsplit("/", 2)[-1], f.f_code.co_name, f.f_lineno,
                              times.get("t"), times])
            f = f.f_back
        with open(path, "a") as fh:
            fh.write(json.dumps({"at": time.time(), "stack": stack}) + "\n")
    return handler


def _record_input_errors(path: str) -> None:
    """Instrument the child only: remember where the last InputError was made, so that an
    exit 2 without a location can name the mechanet function that raised it."""
    try:
        from mechanet import errors
    except ImportError:
        return
    orig = errors.InputError.__init__

    def init(self, *a, **k):
        orig(self, *a, **k)
        try:
            frames = [f for f in traceback.extract_stack()[:-1]
                      if "/mechanet/" in f.filename.replace("\\", "/")
                      and not f.filename.endswith("errors.py")]
            if frames:
                f = frames[-1]
                rel = f.filename.replace("\\", "/").rsplit("/mechanet/", 1)[1]
                with open(path, "w") as fh:
                    fh.write(f"mechanet/{rel}:{f.name} (line {f.lineno})")
        except Exception:  # noqa: BLE001 - instrumentation must never change the outcome
            pass

    errors.InputError.__init__ = init


def _child(mdir: Path, argv: list[str], out: Path, err: Path, probe: Path, env: dict,
           filters: list, as_limit: int | None) -> None:
    rc = 120
    try:
        os.setpgid(0, 0)
        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except Exception:  # noqa: BLE001 - not Linux: the parent's timeout still applies
            pass
        if as_limit:
            import resource

            resource.setrlimit(resource.RLIMIT_AS, (as_limit, as_limit))
        os.chdir(mdir)
        fd = os.open(os.devnull, os.O_RDONLY)
        os.dup2(fd, 0)
        for num, path in ((1, out), (2, err)):
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            os.dup2(fd, num)
            os.close(fd)
        sys.stdin = io.TextIOWrapper(io.FileIO(0, "r", closefd=False), encoding="utf-8")
        sys.stdout = io.TextIOWrapper(io.FileIO(1, "w", closefd=False), encoding="utf-8")
        sys.stderr = io.TextIOWrapper(io.FileIO(2, "w", closefd=False), encoding="utf-8",
                                      errors="backslashreplace", line_buffering=True)
        sys.argv = ["mechanet"] + list(argv)
        os.environ.clear()
        os.environ.update(env)
        warnings.filters[:] = filters
        warnings._filters_mutated()
        for mod in list(sys.modules.values()):
            reg = getattr(mod, "__warningregistry__", None)
            if isinstance(reg, dict):
                reg.clear()
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGUSR1, _probe_handler(str(probe)))
        import faulthandler

        faulthandler.register(signal.SIGUSR2, file=sys.stderr, all_threads=True)
        import mechanet.cli

        _record_input_errors(str(probe) + ".where")
        try:
            rc = mechanet.cli.main(list(argv))
            rc = 0 if rc is None else rc
        except SystemExit as e:
            rc = e.code if isinstance(e.code, int) else 0 if e.code is None else 1
            if not isinstance(e.code, (int, type(None))):
                print(e.code, file=sys.stderr)
        except BaseException:  # noqa: BLE001 - what the interpreter would print
            traceback.print_exc()
            rc = 1
        try:
            sys.stdout.flush()
        except Exception:  # noqa: BLE001 - Python reports this and exits 120
            traceback.print_exc()
            rc = 120
        sys.stderr.flush()
    except BaseException:  # noqa: BLE001 - a fault of the harness itself
        try:
            os.write(2, ("fuzz harness: " + traceback.format_exc()).encode())
        except Exception:  # noqa: BLE001
            pass
        rc = 121
    os._exit(int(rc) & 0xFF)


# ---------------------------------------------------------------------------- the parent
class Runner:
    """Forking executor.  ``timeout``: wall seconds per mutant; ``jobs``: children at once."""

    def __init__(self, timeout: float = 20.0, jobs: int = 1, workdir: str | Path | None = None,
                 cache_dir: str | Path | None = None, mem_limit_gb: float | None = 3.0):
        self.timeout = timeout
        self.jobs = max(1, int(jobs))
        self._own_workdir = workdir is None
        self.workdir = Path(workdir or tempfile.mkdtemp(prefix="mechanet-fuzz-"))
        self.workdir.mkdir(parents=True, exist_ok=True)
        if cache_dir is not None:
            os.environ["MECHANET_CACHE"] = str(cache_dir)
        elif "MECHANET_CACHE" not in os.environ:
            os.environ["MECHANET_CACHE"] = str(self.workdir / "cache")
        self.env = dict(os.environ)
        self.filters = list(warnings.filters)
        self.mem_limit_gb = mem_limit_gb
        self.as_limit = None
        self.mechanet_file = None
        self.warm_seconds = 0.0

    # -- preparation
    def prepare(self, warm: list[tuple[list[str], dict[str, bytes]]] = ()) -> None:
        """Import what every child needs, then run each (argv, files) of ``warm`` in this
        process (outputs discarded) so the children inherit the compiled kernels."""
        import importlib

        t0 = time.time()
        for mod in ("numpy", "scipy", "scipy.integrate", "scipy.optimize", "scipy.signal",
                    "scipy.interpolate", "sympy", "matplotlib", "mechanet", "mechanet.cli",
                    "mechanet.cli_identify", "mechanet.api", "mechanet.identify.compare",
                    "mechanet.identify.fit", "mechanet.measure.case", "mechanet.sweeps",
                    "mechanet.reduction", "mechanet.reports.plot", "mechanet.reports.csvout",
                    "mechanet.reports.measure", "mechanet.reports.spice_export",
                    "mechanet.netlist.writer", "mechanet.diagnose.engine"):
            try:
                if mod == "matplotlib":
                    importlib.import_module(mod).use("Agg")
                else:
                    importlib.import_module(mod)
            except Exception:  # noqa: BLE001 - optional: a child imports it if it needs it
                pass
        import mechanet

        self.mechanet_file = mechanet.__file__
        for k, (argv, files) in enumerate(warm):
            self._in_process(argv, files, self.workdir / f"warm{k}")
        os.environ.clear()
        os.environ.update(self.env)
        warnings.filters[:] = self.filters
        warnings._filters_mutated()
        if self.mem_limit_gb:
            try:
                with open("/proc/self/status") as fh:
                    vm = next(int(l.split()[1]) * 1024 for l in fh if l.startswith("VmSize"))
                self.as_limit = int(vm + self.mem_limit_gb * 2 ** 30)
            except (OSError, StopIteration):
                self.as_limit = None
        self.warm_seconds = time.time() - t0

    def _in_process(self, argv, files, where: Path) -> int:
        import mechanet.cli

        write_files(where, files)
        cwd = os.getcwd()
        sys.stdout.flush()
        sys.stderr.flush()
        saved = os.dup(1), os.dup(2)
        null = os.open(os.devnull, os.O_WRONLY)
        old_streams = sys.stdout, sys.stderr
        try:
            os.dup2(null, 1)
            os.dup2(null, 2)
            sys.stdout = io.TextIOWrapper(io.FileIO(1, "w", closefd=False), encoding="utf-8")
            sys.stderr = io.TextIOWrapper(io.FileIO(2, "w", closefd=False), encoding="utf-8")
            os.chdir(where)
            try:
                return mechanet.cli.main(list(argv))
            except BaseException:  # noqa: BLE001 - a warm-up only saves time
                return -1
        finally:
            os.chdir(cwd)
            try:
                sys.stdout.flush()
                sys.stderr.flush()
            except Exception:  # noqa: BLE001
                pass
            sys.stdout, sys.stderr = old_streams
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in (*saved, null):
                os.close(fd)
            shutil.rmtree(where, ignore_errors=True)

    # -- execution
    def _start(self, m) -> dict:
        mdir = self.workdir / m.name
        if mdir.exists():
            shutil.rmtree(mdir)
        write_files(mdir, m.files)
        out, err, probe = (self.workdir / f"{m.name}.{s}" for s in ("out", "err", "probe"))
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:
            _child(mdir, m.argv, out, err, probe, self.env, self.filters, self.as_limit)
        return {"pid": pid, "m": m, "t0": time.time(), "phase": 0, "next": None,
                "timed_out": False, "paths": (mdir, out, err, probe)}

    def _signal(self, st: dict, now: float) -> None:
        pid = st["pid"]
        if st["phase"] == 0:
            wall = now - st["t0"]
            if wall < self.timeout or now < st.get("check", 0):
                return
            # CPU seconds decide (a loaded machine must not turn slow into timeout); the wall
            # clock at 3x catches a child that sleeps forever
            st["check"] = now + 0.25
            if _cpu_seconds(pid) < self.timeout and wall < 3 * self.timeout:
                return
            st["timed_out"] = True
            _kill(pid, signal.SIGUSR1)
            st["phase"], st["next"] = 1, now + 0.5
        elif st["phase"] == 1 and now >= st["next"]:
            _kill(pid, signal.SIGUSR1)
            st["phase"], st["next"] = 2, now + 0.3
        elif st["phase"] == 2 and now >= st["next"]:
            _kill(pid, signal.SIGUSR2)
            st["phase"], st["next"] = 3, now + 0.3
        elif st["phase"] == 3 and now >= st["next"]:
            _killpg(pid)
            _kill(pid, signal.SIGKILL)
            st["phase"], st["next"] = 4, now + 5.0

    def _finish(self, st: dict, status: int, ru, keep: bool) -> Outcome:
        m = st["m"]
        mdir, out, err, probe = st["paths"]
        wall = time.time() - st["t0"]
        cpu = (ru.ru_utime + ru.ru_stime) if ru is not None else 0.0
        stdout, stderr = _read(out), _read(err)
        probes = []
        if probe.exists():
            for line in probe.read_text().splitlines():
                try:
                    probes.append(json.loads(line))
                except ValueError:
                    pass
        o = Outcome(m.name, m.family, m.target, list(m.ops), list(m.argv), "?", wall=wall,
                    cpu=cpu, stdout=_clip(stdout), stderr=_clip(stderr), probes=probes)
        if st["timed_out"]:
            o.status = "timeout"
            o.timeout_kind = _timeout_kind(probes, self.timeout)
        elif os.WIFSIGNALED(status):
            o.status = "crash"
            o.signal = signal.Signals(os.WTERMSIG(status)).name
        else:
            o.rc = os.WEXITSTATUS(status)
            o.status = {0: "ok", 1: "sim", 2: "input", 3: "internal"}.get(o.rc, f"exit{o.rc}")
        o.traceback = TB_TEXT in stdout or TB_TEXT in stderr
        where = Path(str(probe) + ".where")
        if o.status == "input" and where.exists():
            o.raised_at = where.read_text()
        if o.status == "input":
            o.located = bool(LOC_RE.search(stderr)) or (m.family == "argv" and (
                any(b in stderr if len(b) >= 2 else b and f"'{b}'" in stderr
                    for b in m.blame)
                or bool(ARGPARSE_RE.search(stderr))))
        if not keep:
            shutil.rmtree(mdir, ignore_errors=True)
        for p in (out, err, probe, where):
            try:
                p.unlink()
            except FileNotFoundError:
                pass
        return o

    def run(self, mutants, on_result=None, keep_bad_files: bool = False) -> list[Outcome]:
        """Run every mutant (``jobs`` at a time); ``on_result(outcome, mutant)`` as each ends.
        With ``keep_bad_files`` the directory of a bad mutant stays under ``workdir``."""
        pending = iter(mutants)
        running: dict[int, dict] = {}
        results: list[Outcome] = []
        try:
            self._loop(pending, running, results, on_result, keep_bad_files)
        finally:            # an error or ^C in the parent: no child is left behind
            for pid in list(running):
                _killpg(pid)
                _kill(pid, signal.SIGKILL)
                try:
                    os.waitpid(pid, 0)
                except ChildProcessError:
                    pass
        return results

    def _loop(self, pending, running, results, on_result, keep_bad_files) -> None:
        exhausted = False
        while True:
            while not exhausted and len(running) < self.jobs:
                m = next(pending, None)
                if m is None:
                    exhausted = True
                    break
                st = self._start(m)
                running[st["pid"]] = st
            if not running:
                break
            done_any = False
            now = time.time()
            for pid, st in list(running.items()):
                try:
                    info = os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT)
                except ChildProcessError:
                    info = None
                if info is None:
                    self._signal(st, now)
                    continue
                _killpg(pid)        # grandchildren left behind (sweep workers...)
                _, status, ru = os.wait4(pid, 0)
                del running[pid]
                o = self._finish(st, status, ru, keep=False)
                if o.bad and keep_bad_files:
                    write_files(self.workdir / "bad" / o.name, st["m"].files)
                results.append(o)
                done_any = True
                if on_result:
                    on_result(o, st["m"])
            if not done_any:
                time.sleep(0.01)

    def close(self) -> None:
        if self._own_workdir:
            shutil.rmtree(self.workdir, ignore_errors=True)


def _kill(pid: int, sig: int) -> None:
    try:
        os.kill(pid, sig)
    except ProcessLookupError:
        pass


def _killpg(pid: int) -> None:
    try:
        os.killpg(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


_TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a running process (its own, not its children's)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / _TICK
    except (OSError, IndexError, ValueError):
        return float("inf")     # no /proc: the wall clock decides


SLOW_FACTOR = 30


def _timeout_kind(probes: list, timeout: float = 20.0) -> str:
    """From the two samples: ``slow`` when the simulation time advanced fast enough to reach
    the end (the outermost ``tstop``/``t_end`` sampled) within ``SLOW_FACTOR`` timeouts more;
    ``stall`` when it advances, but too slowly for that; ``hang`` when it did not advance or
    no Python frame answered (stuck in C); ``timeout`` when the samples say nothing about
    time but the stack moved."""
    if len(probes) < 2:
        return "hang"

    def times(p):
        t = next((fr[3] for fr in p["stack"] if fr[3] is not None), None)
        end = None
        for fr in p["stack"]:            # innermost first: keep the outermost end time
            d = fr[4] if len(fr) > 4 else {}
            for k in ("tstop", "t_stop", "tend", "t_end"):
                if k in d:
                    end = d[k]
        return t, end

    (t0, _), (t1, end) = times(probes[0]), times(probes[1])
    if t0 is not None and t1 is not None:
        if not t1 > t0:
            return "hang"
        if end is None or end <= t1:
            return "slow"
        rate = (t1 - t0) / max(1e-3, probes[1]["at"] - probes[0]["at"])
        return "slow" if (end - t1) / rate < SLOW_FACTOR * timeout else "stall"
    s0 = [tuple(fr[:3]) for fr in probes[0]["stack"]]
    s1 = [tuple(fr[:3]) for fr in probes[1]["stack"]]
    return "timeout" if s0 != s1 or not s0 else "hang"


# ---------------------------------------------------------------------------- summaries
COLUMNS = ("ok", "exit 1", "exit 2", "exit 3", "timeout", "crash", "other", "traceback",
           "exit 2 unlocated")


def table(outcomes: list[Outcome]) -> dict[str, int]:
    c = dict.fromkeys(COLUMNS, 0)
    for o in outcomes:
        key = {"ok": "ok", "sim": "exit 1", "input": "exit 2", "internal": "exit 3",
               "timeout": "timeout", "crash": "crash"}.get(o.status, "other")
        c[key] += 1
        c["traceback"] += o.traceback
        c["exit 2 unlocated"] += o.unlocated
    return c


def format_table(outcomes: list[Outcome], by_family: bool = True) -> str:
    rows = [("all", outcomes)]
    if by_family:
        fams = sorted({o.family for o in outcomes})
        rows += [(f, [o for o in outcomes if o.family == f]) for f in fams]
    head = f"{'family':<8} {'n':>5} " + " ".join(f"{c:>{max(6, len(c))}}" for c in COLUMNS)
    lines = [head]
    for name, os_ in rows:
        t = table(os_)
        lines.append(f"{name:<8} {len(os_):>5} " + " ".join(f"{t[c]:>{max(6, len(c))}}"
                                                             for c in COLUMNS))
    kinds = {}
    for o in outcomes:
        if o.status == "timeout":
            kinds[o.timeout_kind] = kinds.get(o.timeout_kind, 0) + 1
    if kinds:
        lines.append("timeouts: " + ", ".join(f"{v} {k}" for k, v in sorted(kinds.items())))
    return "\n".join(lines)


def groups(outcomes: list[Outcome]) -> list[tuple[str, list[Outcome]]]:
    g: dict[str, list[Outcome]] = {}
    for o in outcomes:
        if o.bad:
            g.setdefault(signature(o), []).append(o)
    return sorted(g.items(), key=lambda kv: -len(kv[1]))
