"""Writing result files so that nothing is lost and nothing stale is trusted.

Every file mechanet writes goes through here:

* :func:`check_output` refuses, before any work is done, an output path whose directory does not
  exist or that names a directory (an `InputError`, exit code 2);
* :func:`atomic_write` / :func:`atomic_text` write to a temporary name in the same directory and
  rename it over the final name only once the content is complete, so a run killed while writing
  leaves either the previous file or the new one, never a truncated file under the final name;
* :func:`retire` removes the outputs a failed run would have replaced, so that a CSV or
  ``.meas.json`` of an earlier run is never read as this run's result.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import IO, Iterator

from .errors import InputError

#: Suffix of the temporary files (left behind only by a process killed mid-write).
TMP_SUFFIX = ".part"


def check_output(path: str | Path, what: str = "output") -> Path:
    """``path`` as a Path if a file can be written there; otherwise an InputError naming it.

    ``what`` names the option in the message (``-o``, ``--plot``...)."""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{what} {path}: is a directory",
                         hint="give a file name, e.g. " + str(p / "out.csv"))
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.exists():
        raise InputError(f"{what} {path}: directory {parent} does not exist",
                         hint=f"create it first (mkdir -p {parent})")
    if not parent.is_dir():
        raise InputError(f"{what} {path}: {parent} is not a directory")
    if not os.access(parent, os.W_OK):
        raise InputError(f"{what} {path}: directory {parent} is not writable")
    return p


@contextlib.contextmanager
def atomic_write(path: str | Path, mode: str = "w", **open_kw) -> Iterator[IO]:
    """Open a temporary file beside ``path``; on a clean exit it replaces ``path`` (atomic
    rename), on an exception it is removed and ``path`` is left as it was."""
    p = Path(path)
    if "b" not in mode:
        open_kw.setdefault("encoding", "utf-8")
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=TMP_SUFFIX,
                               dir=str(p.parent) if str(p.parent) else ".")
    try:
        with os.fdopen(fd, mode, **open_kw) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write`)."""
    with atomic_write(path) as fh:
        fh.write(text)
    return Path(path)


def atomic_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_write(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def retire(*paths: str | Path) -> list[Path]:
    """Remove the given outputs of an earlier run (those that exist); returns what was
    removed.  Called when a run fails, so that no stale result is left under its name."""
    gone = []
    for path in paths:
        p = Path(path)
        if p.is_file():
            with contextlib.suppress(OSError):
                p.unlink()
                gone.append(p)
    return gone


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


__all__ = ["check_output", "atomic_write", "atomic_text", "atomic_bytes", "retire", "TMP_SUFFIX"]
