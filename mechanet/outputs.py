"""Writing result files so that nothing is lost and nothing stale is trusted.

Every file mechanet writes goes through here:

* :func:`check_output` refuses, before any work is done, an output path whose directory does not
  exist or that names a directory (an `InputError`, exit code 2); :func:`check_plot_path` also
  a plot whose extension names no format matplotlib can write (:func:`plot_formats`).  This
  module imports nothing heavy, so that a refusal comes before sympy and numpy are loaded;
* :func:`atomic_write` / :func:`atomic_text` write to a temporary name in the same directory and
  rename it over the final name only once the content is complete, so a run killed while writing
  leaves either the previous file or the new one, never a truncated file under the final name;
* :func:`retire` removes the outputs a failed run would have replaced, so that a CSV or
  ``.meas.json`` of an earlier run is never read as this run's result.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import IO, Iterator

from .errors import InputError

#: Suffix of the temporary files (left behind only by a process killed mid-write).
TMP_SUFFIX = ".part"


def check_output(path: str | Path, what: str = "output", example: str | None = None) -> Path:
    """``path`` as a Path if a file can be written there; otherwise an InputError naming it.

    ``what`` names the option in the message (``-o``, ``--plot``...); ``example`` is a file
    name for the hint when ``path`` is a directory (default ``out`` + the usual suffix of
    ``what``: ``.png`` for a plot, ``.json`` for JSON, else ``.csv``)."""
    p = Path(path)
    if p.is_dir():
        if example is None:
            low = what.lower()
            example = "out.png" if "plot" in low else "out.json" if "json" in low else \
                "out.csv"
        raise InputError(f"{what} {path}: is a directory",
                         hint="give a file name, e.g. " + str(p / example))
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.exists():
        raise InputError(f"{what} {path}: directory {parent} does not exist",
                         hint=f"create it first (mkdir -p {parent})")
    if not parent.is_dir():
        raise InputError(f"{what} {path}: {parent} is not a directory")
    if not os.access(parent, os.W_OK):
        raise InputError(f"{what} {path}: directory {parent} is not writable")
    return p


def plot_formats() -> dict[str, str]:
    """File extensions matplotlib's Agg canvas can write here -> description (``png``,
    ``pdf``, ``svg``, ``eps``, ``ps``, ``jpg``, ``tif``...).  PGF is listed only when its TeX
    program is installed: matplotlib needs it to lay out the labels."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    kinds = dict(FigureCanvasAgg(Figure()).get_supported_filetypes())
    if "pgf" in kinds and shutil.which(str(matplotlib.rcParams["pgf.texsystem"])) is None:
        del kinds["pgf"]
    return kinds


def check_plot_path(path: str | Path, what: str = "--plot") -> Path:
    """``path`` if a plot can be written there in the format its extension names; otherwise
    an InputError (exit 2) naming the supported formats.  Needs no result: called before a
    run starts."""
    p = check_output(path, what)
    ext = p.suffix[1:].lower()
    kinds = plot_formats()
    if ext not in kinds:
        listed = ", ".join(f".{k}" for k in sorted(kinds))
        said = f"the extension .{ext} is not a plot format" if ext else \
            "no extension to choose the plot format by"
        raise InputError(f"{what} {path}: {said}", hint=f"use one of {listed}")
    return p


@contextlib.contextmanager
def atomic_write(path: str | Path, mode: str = "w", **open_kw) -> Iterator[IO]:
    """Open a temporary file beside ``path``; on a clean exit it replaces ``path`` (atomic
    rename), on an exception (KeyboardInterrupt included) it is removed and ``path`` is left
    as it was.  Text modes default to UTF-8 and ``newline=""`` (``\\n`` written as is, the same
    bytes on every platform).  The new file gets the permissions of the one it replaces, or
    those a plain ``open`` would give."""
    p = Path(path)
    if "b" not in mode:
        open_kw.setdefault("encoding", "utf-8")
        open_kw.setdefault("newline", "")
    parent = str(p.parent) if str(p.parent) else "."
    try:
        perms = p.stat().st_mode & 0o7777
    except OSError:
        perms = 0o666 & ~_umask()
    # mkstemp: a new name only this process opened (O_EXCL), in the same directory so that
    # the rename is atomic (same file system)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=TMP_SUFFIX, dir=parent)
    try:
        with os.fdopen(fd, mode, **open_kw) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, perms)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _sync_dir(parent)


def _sync_dir(directory: str) -> None:
    """Make a rename durable (POSIX; a no-op where directories cannot be opened)."""
    if os.name != "posix":
        return
    with contextlib.suppress(OSError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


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
    """The process umask.  Read from /proc on Linux: setting and restoring it (the only
    portable way) briefly gives other threads' new files the mask 0."""
    with contextlib.suppress(OSError, ValueError):
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


__all__ = ["check_output", "check_plot_path", "plot_formats", "atomic_write", "atomic_text", "atomic_bytes", "retire", "TMP_SUFFIX"]
