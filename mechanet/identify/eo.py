"""Equilibrium Optimizer (EO) with a bit-exact checkpoint/resume.

Faramarzi, Heidarinejad, Stephens, Mirjalili, "Equilibrium optimizer: a novel optimization
algorithm", Knowledge-Based Systems 191 (2020) 105190.  Each particle is a concentration vector
C in [lo, hi] (the parameter vector, in whatever units the caller's parameters have).  Per
iteration ``it`` = 0 .. iters-1:

1. evaluate every particle (one call of ``evaluate`` with all of them);
2. equilibrium pool = the four best candidates found so far plus their arithmetic mean;
3. memory saving: a particle whose new fitness is worse than its previous one goes back to its
   previous position and fitness;
4. t = (1 - it/iters) ** (a2 * it/iters); for each particle, with Ceq drawn uniformly from the
   five pool members and lambda, r uniform vectors and r1, r2 uniform scalars:
   F = a1 * sign(r - 0.5) * (exp(-lambda*t) - 1),
   GCP = 0.5*r1 if r2 >= GP else 0,  G = GCP * (Ceq - lambda*C) * F,
   C <- Ceq + (C - Ceq)*F + G/(lambda*V) * (1 - F)   with V = 1;
5. bounds: every coordinate is clipped to [lo, hi] (the reference implementation's rule).

So a run costs exactly ``pop * iters`` evaluations; the move after the last evaluation is not
made.  Two details the paper's pseudo-code leaves open, decided here: the pool holds the four
best *distinct* positions evaluated so far (an exact repeat, e.g. a particle parked at a clipped
corner, does not crowd out others), ties keep the earlier one; and a candidate whose fitness is
not finite scores +inf, so while fewer than four finite ones exist the pool is filled with the
earliest evaluated positions, which are at least inside the bounds.

Checkpoint: a JSON file rewritten atomically (temp file, fsync, ``os.replace``) after every
iteration and once before the first.  JSON because the state is small (a few times pop*d
numbers), stays readable for a user wondering what a stopped fit was doing, and Python writes
floats with ``repr``, which reads back to the same bits; +inf fitness is written as
``Infinity`` (Python's json extension).  The generator's state (PCG64: two 128-bit integers)
is stored as JSON integers.  Keys: ``format``, ``version``, ``fingerprint`` (lo, hi, pop,
iters, seed, a1, a2, gp, d, x0), ``inputs`` (the caller's record of everything else that
determines the fitness: label -> value or ``sha256:`` digest of a file's contents, e.g.
``{"case data x.csv": "sha256:..."}``), ``digest`` (sha256 of fingerprint and inputs),
``iteration`` (completed), ``evaluations``, ``history``, ``positions`` (to be evaluated next),
``memory_positions``/``memory_fitness`` (the memory), ``pool_positions``/``pool_fitness``
(the four best, best first), ``rng``.  Resuming restores every array and the generator
exactly, so a run interrupted anywhere (a KeyboardInterrupt inside ``evaluate``, a killed
process) and resumed gives the same bits as an uninterrupted one.  A checkpoint whose
fingerprint or inputs differ from the call's is refused, naming each difference: resuming it
would silently return another problem's optimum.
"""
from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError

Evaluator = Callable[[np.ndarray], np.ndarray]
POOL_SIZE = 4                 # best candidates kept; the pool adds their mean as a fifth member
CHECKPOINT_FORMAT = "mechanet.eo checkpoint"
CHECKPOINT_VERSION = 2           # 2: the inputs record and its digest
DEFAULT_HINT = "delete the file to start the optimisation afresh"

# The usual domains of the standard test functions, as in the EO paper's Table (F1, F5, F9).
PAPER_DOMAINS: dict[str, tuple[float, float]] = {
    "sphere": (-100.0, 100.0),
    "rosenbrock": (-30.0, 30.0),
    "rastrigin": (-5.12, 5.12),
}


@dataclass
class EOResult:
    """Outcome of :func:`minimize_eo`.

    ``x``: best position found (parameter units); ``f``: its fitness; ``history``: best fitness
    after each iteration (length ``iterations``); ``evaluations``: fitness values computed over
    the whole run, including before a resume; ``resumed_from``: the number of iterations the
    checkpoint already held when this call started (None for a fresh run).
    """

    x: np.ndarray
    f: float
    history: list[float]
    evaluations: int
    iterations: int
    resumed_from: int | None


@dataclass
class _State:
    it: int                   # completed iterations
    C: np.ndarray             # (pop, d) positions to evaluate next
    mem_x: np.ndarray | None  # (pop, d) positions after the last memory saving
    mem_f: np.ndarray | None  # (pop,) their fitness
    pool_x: np.ndarray        # (k, d) best distinct positions so far, best first, k <= 4
    pool_f: np.ndarray        # (k,)
    history: list[float]
    evaluations: int


def sphere(X: ArrayLike) -> np.ndarray:
    """Sum of squares along the last axis; minimum 0 at the origin."""
    X = np.asarray(X, dtype=float)
    return np.sum(X * X, axis=-1)


def rastrigin(X: ArrayLike) -> np.ndarray:
    """10*d + sum(x^2 - 10*cos(2*pi*x)) along the last axis; minimum 0 at the origin."""
    X = np.asarray(X, dtype=float)
    return 10.0 * X.shape[-1] + np.sum(X * X - 10.0 * np.cos(2.0 * np.pi * X), axis=-1)


def rosenbrock(X: ArrayLike) -> np.ndarray:
    """sum(100*(x[i+1] - x[i]^2)^2 + (x[i] - 1)^2) along the last axis; minimum 0 at (1,...,1)."""
    X = np.asarray(X, dtype=float)
    a, b = X[..., :-1], X[..., 1:]
    return np.sum(100.0 * (b - a * a) ** 2 + (a - 1.0) ** 2, axis=-1)


def batch(fun: Callable[[np.ndarray], float]) -> Evaluator:
    """An evaluator for :func:`minimize_eo` that calls the scalar ``fun(x)`` on each row."""

    def evaluate(X: np.ndarray) -> np.ndarray:
        return np.array([float(fun(x)) for x in X], dtype=float)

    return evaluate


def minimize_eo(evaluate: Evaluator, lo: ArrayLike, hi: ArrayLike, *, pop: int = 30,
                iters: int = 200, seed: int = 0, a1: float = 2.0, a2: float = 1.0,
                gp: float = 0.5, x0: ArrayLike | None = None,
                checkpoint: str | os.PathLike[str] | None = None,
                progress: Callable[[int, int, float], None] | None = None,
                inputs: Mapping[str, Any] | None = None,
                resume_hint: str = DEFAULT_HINT) -> EOResult:
    """Minimise a fitness over the box [lo, hi] with the Equilibrium Optimizer.

    ``evaluate(X)`` receives an (n, d) array of candidates (a copy; rows are parameter vectors)
    and returns n fitness values; a non-finite value counts as +inf (worst).  ``pop`` particles
    for ``iters`` iterations cost ``pop * iters`` evaluations.  ``seed`` seeds
    ``np.random.default_rng``, the only randomness used: the same arguments give the same bits.
    ``x0`` (clipped to the box) replaces particle 0 of the random initial population.
    ``progress(iteration, iters, best_f)`` is called after each iteration (1-based).

    ``checkpoint``: a file path or None.  The state is saved there before the first and after
    every iteration; if the file exists, the run resumes from it, and a finished run's file
    returns its result without evaluating anything.  A checkpoint written with other settings
    (lo, hi, pop, iters, seed, a1, a2, gp, d, x0) or for other ``inputs``, or one that cannot
    be read, raises :class:`~mechanet.errors.InputError` naming every difference, with
    ``resume_hint`` as its hint (what the caller offers: ``--restart``...).

    ``inputs``: what else determines ``evaluate`` (JSON-able label -> value, e.g. digests of
    the data files the fitness reads); recorded in the checkpoint and compared on resume.
    """
    lo_a, hi_a, x0_a, fingerprint = _fingerprint(lo, hi, pop, iters, seed, a1, a2, gp, x0)
    pop, iters, d = fingerprint["pop"], fingerprint["iters"], fingerprint["d"]
    record = _record(inputs)
    path = Path(checkpoint) if checkpoint is not None else None

    rng = np.random.default_rng(seed)
    resumed_from = None
    if path is not None and path.exists():
        st = _load(path, fingerprint, record, rng, resume_hint)
        resumed_from = st.it
    else:
        C = lo_a + rng.random((pop, d)) * (hi_a - lo_a)
        if x0_a is not None:
            C[0] = x0_a
        st = _State(0, C, None, None, np.empty((0, d)), np.empty(0), [], 0)
        if path is not None:
            _save(path, st, fingerprint, record, rng)

    while st.it < iters:
        f = _fitness(evaluate, st.C)
        st.evaluations += pop
        st.pool_x, st.pool_f = _merge_pool(st.pool_x, st.pool_f, st.C, f)
        if st.mem_x is not None:
            worse = f > st.mem_f
            st.C[worse] = st.mem_x[worse]
            f[worse] = st.mem_f[worse]
        st.mem_x, st.mem_f = st.C.copy(), f
        st.history.append(float(st.pool_f[0]))
        frac = st.it / iters
        t = (1.0 - frac) ** (a2 * frac)
        st.it += 1
        if st.it < iters:
            st.C = _move(rng, st.mem_x, st.pool_x, t, a1, gp, lo_a, hi_a)
        if path is not None:
            _save(path, st, fingerprint, record, rng)
        if progress is not None:
            progress(st.it, iters, st.history[-1])

    return EOResult(x=st.pool_x[0].copy(), f=float(st.pool_f[0]), history=list(st.history),
                    evaluations=st.evaluations, iterations=st.it, resumed_from=resumed_from)


def check_checkpoint(checkpoint: str | os.PathLike[str], lo: ArrayLike, hi: ArrayLike, *,
                     pop: int = 30, iters: int = 200, seed: int = 0, a1: float = 2.0,
                     a2: float = 1.0, gp: float = 0.5, x0: ArrayLike | None = None,
                     inputs: Mapping[str, Any] | None = None,
                     resume_hint: str = DEFAULT_HINT) -> int | None:
    """Whether :func:`minimize_eo` with these arguments could resume ``checkpoint``, checked
    without evaluating anything (so a caller can refuse before its first simulation): None
    when there is no such file, else the number of iterations it holds.  A checkpoint written
    for other settings or inputs, or unreadable, raises InputError as minimize_eo would."""
    path = Path(checkpoint)
    if not path.exists():
        return None
    _, _, _, fingerprint = _fingerprint(lo, hi, pop, iters, seed, a1, a2, gp, x0)
    st = _load(path, fingerprint, _record(inputs), np.random.default_rng(seed), resume_hint)
    return st.it


def inputs_digest(fingerprint: Mapping[str, Any], inputs: Mapping[str, Any]) -> str:
    """sha256 (hex) of the optimiser's settings and the caller's inputs record, over their
    canonical JSON (sorted keys): equal exactly when both are equal."""
    text = json.dumps({"fingerprint": fingerprint, "inputs": inputs}, sort_keys=True,
                      separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _record(inputs: Mapping[str, Any] | None) -> dict[str, Any]:
    """The inputs record as it reads back from JSON (tuples become lists), so that a fresh
    record compares equal to a saved one."""
    return json.loads(json.dumps(dict(inputs or {})))


def _fingerprint(lo: ArrayLike, hi: ArrayLike, pop: int, iters: int, seed: int, a1: float,
                 a2: float, gp: float, x0: ArrayLike | None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, dict[str, Any]]:
    """(lo, hi, x0 clipped to the box or None, fingerprint), the arguments checked."""
    lo_a, hi_a = _check_box(lo, hi)
    d = lo_a.size
    if int(pop) != pop or pop < 1:
        raise InputError(f"EO population must be a positive integer, not {pop!r}")
    if int(iters) != iters or iters < 1:
        raise InputError(f"EO iteration count must be a positive integer, not {iters!r}")
    pop, iters = int(pop), int(iters)
    x0_a = None
    if x0 is not None:
        x0_a = np.asarray(x0, dtype=float).reshape(-1)
        if x0_a.size != d or not np.all(np.isfinite(x0_a)):
            raise InputError(f"EO start point x0 must be {d} finite numbers, got {x0_a.size}")
        x0_a = np.clip(x0_a, lo_a, hi_a)
    fingerprint = {"lo": lo_a.tolist(), "hi": hi_a.tolist(), "pop": pop, "iters": iters,
                   "seed": int(seed), "a1": float(a1), "a2": float(a2), "gp": float(gp),
                   "d": d, "x0": None if x0_a is None else x0_a.tolist()}
    return lo_a, hi_a, x0_a, fingerprint


def _check_box(lo: ArrayLike, hi: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    lo_a = np.asarray(lo, dtype=float).reshape(-1)
    hi_a = np.asarray(hi, dtype=float).reshape(-1)
    if lo_a.size == 0 or lo_a.shape != hi_a.shape:
        raise InputError(f"EO bounds need one lo and one hi per parameter "
                         f"(got {lo_a.size} and {hi_a.size})")
    if not (np.all(np.isfinite(lo_a)) and np.all(np.isfinite(hi_a)) and np.all(lo_a < hi_a)):
        raise InputError("EO bounds must be finite with lo < hi for every parameter",
                         hint="EO samples the whole box, so every parameter needs a range")
    return lo_a, hi_a


def _fitness(evaluate: Evaluator, C: np.ndarray) -> np.ndarray:
    f = np.array(evaluate(C.copy()), dtype=float)
    if f.shape != (C.shape[0],):
        raise ValueError(f"EO evaluate() returned shape {f.shape}, expected ({C.shape[0]},)")
    f[~np.isfinite(f)] = np.inf
    return f


def _merge_pool(pool_x: np.ndarray, pool_f: np.ndarray, C: np.ndarray,
                f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The POOL_SIZE best distinct positions of the old pool and the new candidates."""
    X = np.vstack([pool_x, C])
    F = np.concatenate([pool_f, f])
    keep: list[int] = []
    seen: set[bytes] = set()
    for i in np.argsort(F, kind="stable"):     # stable: the older of equal fitness first
        key = X[i].tobytes()
        if key not in seen:
            seen.add(key)
            keep.append(int(i))
            if len(keep) == POOL_SIZE:
                break
    return X[keep].copy(), F[keep].copy()


def _move(rng: np.random.Generator, C: np.ndarray, pool_x: np.ndarray, t: float, a1: float,
          gp: float, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """One EO position update of every particle (V = 1), clipped to the box."""
    pop, d = C.shape
    pool = np.vstack([pool_x, pool_x.mean(axis=0)])
    ceq = pool[rng.integers(0, pool.shape[0], size=pop)]
    lam = 1.0 - rng.random((pop, d))            # in (0, 1]: lambda divides G below
    r = rng.random((pop, d))
    F = a1 * np.sign(r - 0.5) * (np.exp(-lam * t) - 1.0)
    r1 = rng.random(pop)
    r2 = rng.random(pop)
    gcp = np.where(r2 >= gp, 0.5 * r1, 0.0)[:, None]
    G = gcp * (ceq - lam * C) * F
    return np.clip(ceq + (C - ceq) * F + G / lam * (1.0 - F), lo, hi)


def _save(path: Path, st: _State, fingerprint: dict[str, Any], record: dict[str, Any],
          rng: np.random.Generator) -> None:
    doc = {
        "format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
        "fingerprint": fingerprint, "inputs": record,
        "digest": inputs_digest(fingerprint, record),
        "iteration": st.it, "evaluations": st.evaluations, "history": st.history,
        "positions": st.C.tolist(),
        "memory_positions": None if st.mem_x is None else st.mem_x.tolist(),
        "memory_fitness": None if st.mem_f is None else st.mem_f.tolist(),
        "pool_positions": st.pool_x.tolist(), "pool_fitness": st.pool_f.tolist(),
        "rng": rng.bit_generator.state,
    }
    tmp = path.with_name(f"{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(doc, fh)
            fh.flush()
            os.fsync(fh.fileno())   # the rename must not publish a file whose data is not on disk
        os.replace(tmp, path)
    except OSError as e:
        raise InputError(f"cannot write EO checkpoint {path}: {e.strerror or e}") from e
    finally:
        if tmp.exists():
            tmp.unlink()


def _differences(saved_fp: Any, fingerprint: dict[str, Any], saved_in: Any,
                 record: dict[str, Any]) -> list[str]:
    """Each way the saved fingerprint and inputs differ from the call's, in words."""
    out = []
    saved_fp = saved_fp if isinstance(saved_fp, dict) else {}
    for key, now in fingerprint.items():
        if saved_fp.get(key) != now:
            out.append(f"another {key} ({_brief(saved_fp.get(key))} there, {_brief(now)} now)")
    saved_in = saved_in if isinstance(saved_in, dict) else {}
    for label, now in record.items():
        if label not in saved_in:
            out.append(f"{label} added")
        elif saved_in[label] != now:
            if isinstance(now, str) and now.startswith("sha256:"):
                out.append(f"{label} changed")
            else:
                out.append(f"{label}: {_brief(saved_in[label])} there, {_brief(now)} now")
    out += [f"{label} dropped" for label in saved_in if label not in record]
    return out


def _load(path: Path, fingerprint: dict[str, Any], record: dict[str, Any],
          rng: np.random.Generator, hint: str = DEFAULT_HINT) -> _State:
    """The state saved in ``path``, checked against the call's fingerprint and inputs record;
    restores ``rng`` to the saved generator state."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(doc, dict) or doc.get("format") != CHECKPOINT_FORMAT:
            raise ValueError("not an EO checkpoint")
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise InputError(f"EO checkpoint {path} cannot be read: {e}", hint=hint) from e
    version = doc.get("version")
    if version == 1:
        raise InputError(f"EO checkpoint {path} was written by an earlier mechanet (format "
                         "version 1), which did not record the inputs it was fitted to: "
                         "resuming it could continue another fit", hint=hint)
    if version != CHECKPOINT_VERSION:
        raise InputError(f"EO checkpoint {path} cannot be read: checkpoint version "
                         f"{version!r} is not {CHECKPOINT_VERSION}", hint=hint)
    if doc.get("digest") != inputs_digest(fingerprint, record):
        diffs = _differences(doc.get("fingerprint"), fingerprint, doc.get("inputs"), record)
        raise InputError(f"checkpoint {path} was written for other inputs: "
                         + ("; ".join(diffs) if diffs else "its digest differs"), hint=hint)
    pop, d, iters = fingerprint["pop"], fingerprint["d"], fingerprint["iters"]
    try:
        it = int(doc["iteration"])
        hist = [float(v) for v in doc["history"]]
        C = _array(doc["positions"], (pop, d))
        started = doc["memory_positions"] is not None
        mem_x = _array(doc["memory_positions"], (pop, d)) if started else None
        mem_f = _array(doc["memory_fitness"], (pop,)) if started else None
        pool_f = np.array(doc["pool_fitness"], dtype=float).reshape(-1)
        pool_x = _array(doc["pool_positions"], (pool_f.size, d))
        if not (0 <= it <= iters and len(hist) == it and started == (it > 0)
                and pool_f.size <= POOL_SIZE and (pool_f.size > 0) == started):
            raise ValueError("inconsistent iteration, history and pool")
        state = doc["rng"]
        if state.get("bit_generator") != type(rng.bit_generator).__name__:
            raise ValueError(f"generator {state.get('bit_generator')!r}")
        rng.bit_generator.state = state
        evaluations = int(doc["evaluations"])
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise InputError(f"EO checkpoint {path} is corrupt: {e}", hint=hint) from e
    return _State(it, C, mem_x, mem_f, pool_x, pool_f, hist, evaluations)


def _array(value: Any, shape: tuple[int, ...]) -> np.ndarray:
    a = np.array(value, dtype=float)
    if a.size == 0 and 0 in shape:      # JSON keeps no shape for an empty (0, d) array
        a = a.reshape(shape)
    if a.shape != shape:
        raise ValueError(f"array of shape {a.shape}, expected {shape}")
    return a


def _brief(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
