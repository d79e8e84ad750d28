"""Worker processes that end with their parent, and a parent that ends cleanly on SIGTERM.

A sweep or a parallel fit starts worker processes.  If the parent is killed (SIGKILL from the
out-of-memory killer or a batch scheduler, SIGTERM, a closed terminal), nothing would stop the
workers: each keeps computing its point for minutes, holding its memory.  Two pieces prevent
that:

* :func:`die_with_parent` is called first thing in a worker.  On Linux it asks the kernel to
  send the worker SIGKILL when the parent dies (``prctl(PR_SET_PDEATHSIG)``), which works even
  while the worker is inside a long compiled call; everywhere it also starts a daemon thread
  that notices the parent's death (the parent pid changing on POSIX, the parent's process
  sentinel on Windows) and ends the worker.
* :func:`sigterm_raises` turns SIGTERM in the parent into :class:`Terminated` (a
  KeyboardInterrupt), so that ``finally`` blocks run: pools are stopped, half-written outputs
  are removed, exactly as for Ctrl-C.
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from typing import Iterable, Iterator

#: Exit status of a worker that ended because its parent had died.
ORPHAN_EXIT = 70

_PR_SET_PDEATHSIG = 1


class Terminated(KeyboardInterrupt):
    """SIGTERM received: unwinds like Ctrl-C (``finally`` blocks run), with its own message."""

    def __str__(self) -> str:
        return "terminated (SIGTERM)"


def _pdeathsig(sig: int | None = None) -> bool:
    """Linux: have the kernel send ``sig`` (default SIGKILL) to this process when its parent
    dies."""
    if not sys.platform.startswith("linux"):
        return False
    if sig is None:
        sig = signal.SIGKILL          # (no SIGKILL on Windows: looked up here, not at import)
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent_pid: int, poll: float) -> None:
    if os.name == "nt":
        import multiprocessing
        from multiprocessing.connection import wait

        mp_parent = multiprocessing.parent_process()
        if mp_parent is not None and mp_parent.pid == parent_pid:
            # the handle of the parent process: signalled when it ends
            wait([mp_parent.sentinel])
            os._exit(ORPHAN_EXIT)
        # not a multiprocessing child: os.getppid() does not change on Windows, so there is
        # nothing cheap to watch; the parent is expected to stop its children itself
        return
    while True:
        time.sleep(poll)
        if os.getppid() != parent_pid:       # reparented: the parent is gone
            os._exit(ORPHAN_EXIT)


def die_with_parent(parent_pid: int | None = None, poll: float = 0.25) -> bool:
    """Make this (worker) process end when its parent process ends.

    ``parent_pid``: the parent's pid as the parent saw it (``os.getpid()`` passed to the
    worker); default ``os.getppid()`` now.  Call it first thing in the worker.  If the parent
    has already died, the process exits at once.  Returns True when the kernel's parent-death
    signal is set (Linux), False when only the watcher thread (polling every ``poll`` s) is."""
    if parent_pid is None:
        parent_pid = os.getppid()
    armed = _pdeathsig()
    # the parent may have died before the signal was armed: then it will never come
    if os.name != "nt" and os.getppid() != parent_pid:
        os._exit(ORPHAN_EXIT)
    threading.Thread(target=_watch_parent, args=(parent_pid, poll), daemon=True,
                     name="mechanet-parent-watch").start()
    return armed


def worker_signals() -> None:
    """In a worker: ignore Ctrl-C (the terminal sends SIGINT to the whole process group; the
    parent handles it and stops the workers), keep SIGTERM's default (end at once)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


@contextlib.contextmanager
def sigterm_raises() -> Iterator[None]:
    """While active, SIGTERM raises :class:`Terminated` in the main thread (a no-op in other
    threads, where Python cannot install signal handlers)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated()

    try:
        old = signal.signal(signal.SIGTERM, handler)
    except (ValueError, OSError):   # embedded interpreters may refuse
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def describe_exit(exitcode: int | None) -> str:
    """``signal 9, SIGKILL``, ``exit code 1``... for a ``multiprocessing`` exit code."""
    if exitcode is None:
        return "unknown exit status"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            return f"signal {-exitcode}"
        return f"signal {-exitcode}, {name}"
    if exitcode == ORPHAN_EXIT:
        return f"exit code {exitcode} (its parent had died)"
    return f"exit code {exitcode}"


def stop_processes(procs: Iterable, grace: float = 2.0) -> None:
    """Terminate ``multiprocessing`` processes (SIGTERM), wait up to ``grace`` s in total, then
    kill those still alive; reaps them all."""
    procs = [p for p in procs if p is not None]
    for p in procs:
        if p.is_alive():
            with contextlib.suppress(OSError):
                p.terminate()
    deadline = time.monotonic() + grace
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
    for p in procs:
        if p.is_alive():
            with contextlib.suppress(OSError):
                p.kill()
            p.join(1.0)


__all__ = ["Terminated", "die_with_parent", "worker_signals", "sigterm_raises",
           "describe_exit", "stop_processes", "ORPHAN_EXIT"]
