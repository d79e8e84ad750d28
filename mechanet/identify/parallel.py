"""Evaluate a population of parameter vectors: in this process, on local worker processes, or
on an existing Dask cluster.  Every evaluation is a pure function of the vector (the Problem
caches compiled models per process but never carries state between evaluations), so the three
give the same numbers, bit for bit, and the optimiser's result does not depend on where it ran.
"""
from __future__ import annotations

import os
import warnings
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Callable

import numpy as np

from ..errors import InputError, SimulationError, SimulationWarning

_problem = None


def _init(problem, parent_pid: int | None = None) -> None:
    global _problem
    from ..procs import die_with_parent, worker_signals

    # a killed `mechanet fit` must not leave its evaluators running
    die_with_parent(parent_pid)
    worker_signals()
    _problem = problem


def _fitness_task(x) -> float:
    return float(_problem.fitness(x))


def _remote_fitness(problem, x) -> float:
    return float(problem.fitness(x))


class Evaluator:
    """``ev(X)`` -> fitness of each row of X.  ``jobs`` local processes (1: in-process),
    or ``scheduler`` = address of a running Dask scheduler.  Use as a context manager."""

    def __init__(self, problem, jobs: int = 1, scheduler: str | None = None):
        self.problem = problem
        self.jobs = max(1, int(jobs or 1))
        self.scheduler = scheduler
        self._pool = None
        self._client = None
        self._remote = None
        if scheduler:
            try:
                from dask.distributed import Client
            except ImportError:   # pragma: no cover - dask is a declared dependency
                raise InputError("--scheduler needs dask[distributed]",
                                 hint="pip install 'dask[distributed]'") from None
            try:
                self._client = Client(scheduler, timeout=20)
            except (OSError, TimeoutError) as e:
                raise InputError(f"cannot reach the Dask scheduler at {scheduler}: {e}",
                                 hint="start one with 'dask scheduler' and 'dask worker "
                                      "ADDRESS', or drop --scheduler") from None
            self._remote = self._client.scatter(problem, broadcast=True)
        elif self.jobs > 1:
            self._pool = self._new_pool()

    def _new_pool(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(max_workers=min(self.jobs, os.cpu_count() or 1),
                                   initializer=_init, initargs=(self.problem, os.getpid()))

    def _pool_map(self, rows: list[tuple[float, ...]]) -> list[float]:
        """The population on the local pool.  A worker that dies (killed, out of memory)
        breaks the pool: it is rebuilt and the population evaluated again once (evaluations
        are pure, so the numbers are the same); a second death ends the fit with a
        SimulationError (exit 1), and rerunning the command resumes at the checkpoint."""
        for attempt in (1, 2):
            try:
                return list(self._pool.map(_fitness_task, rows))
            except BrokenProcessPool:
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = self._new_pool()
                if attempt == 2:
                    raise SimulationError(
                        "fit: a worker process died twice while evaluating the population "
                        "(killed, or out of memory); rerun the same command to resume from "
                        "the last checkpoint") from None
                warnings.warn(SimulationWarning(
                    "fit: a worker process died; the population is evaluated again in new "
                    "workers"), stacklevel=2)
        raise AssertionError("unreachable")

    def __call__(self, X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(np.asarray(X, dtype=float))
        rows = [tuple(map(float, x)) for x in X]
        if self._client is not None:
            futs = [self._client.submit(_remote_fitness, self._remote, x, pure=False)
                    for x in rows]
            vals = self._client.gather(futs)
        elif self._pool is not None:
            vals = self._pool_map(rows)
        else:
            vals = [self.problem.fitness(x) for x in rows]
        out = np.array(vals, dtype=float)
        out[~np.isfinite(out)] = np.inf
        return out

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None
        if self._client is not None:
            self._client.close()
            self._client = None

    def __enter__(self) -> "Evaluator":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def make_evaluator(problem, jobs: int = 1, scheduler: str | None = None) -> Callable:
    return Evaluator(problem, jobs, scheduler)
