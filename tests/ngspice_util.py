"""Run ngspice in batch mode on a netlist and read vectors back (test helper, not a test)."""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np


class NgspiceError(RuntimeError):
    """ngspice failed; the message carries its log."""


def have_ngspice() -> bool:
    return shutil.which("ngspice") is not None


def _with_control(netlist: str, control: list[str]) -> str:
    lines = netlist.rstrip().splitlines()
    end = max((k for k, ln in enumerate(lines) if ln.strip().lower() == ".end"), default=None)
    body = lines[:end] if end is not None else lines
    return "\n".join(body + [".control", *control, ".endc", ".end"]) + "\n"


def run_ngspice(netlist_text: str, tmp_path: str | Path, vectors: list[str],
                timeout: float = 120.0, name: str = "deck") -> dict[str, np.ndarray]:
    """Run ``netlist_text`` with ``ngspice -b``; return ``{"time": t, vec: values}``.

    A ``.control`` block (``run`` then ``wrdata`` with one time column, 15 digits) is added
    before ``.end``.  ngspice's time grid is its own non-uniform one; compare by interpolating.
    On failure (non-zero exit, no data, or an ``error`` / ``singular matrix`` / ``timestep too
    small`` message) :class:`NgspiceError` is raised with the deck and ngspice's log.
    """
    tmp = Path(tmp_path)
    tmp.mkdir(parents=True, exist_ok=True)
    data = tmp / f"{name}.dat"
    if data.exists():
        data.unlink()
    deck = tmp / f"{name}.cir"
    deck.write_text(_with_control(netlist_text, [
        "set wr_singlescale", "set wr_vecnames", "set numdgt=15", "run",
        f"wrdata {data} " + " ".join(vectors), "quit"]))
    try:
        proc = subprocess.run(["ngspice", "-b", str(deck)], capture_output=True, text=True,
                              timeout=timeout, cwd=tmp)
    except subprocess.TimeoutExpired as e:
        raise NgspiceError(f"ngspice timed out after {timeout} s\n{e.stdout}\n{e.stderr}")
    log = proc.stdout + "\n" + proc.stderr
    (tmp / f"{name}.log").write_text(log)
    bad = re.search(r"^.*(error|singular matrix|timestep too small|aborted).*$", log,
                    re.I | re.M)
    if proc.returncode != 0 or not data.exists() or bad:
        raise NgspiceError(f"ngspice failed (exit {proc.returncode})"
                           + (f": {bad.group(0).strip()}" if bad else "")
                           + f"\n--- deck ---\n{deck.read_text()}--- log ---\n{log}")
    rows = data.read_text().splitlines()
    header = rows[0].split()
    values = np.array([[float(x) for x in r.split()] for r in rows[1:] if r.strip()])
    out = {h: values[:, k] for k, h in enumerate(header)}
    result = {"time": out[header[0]]}
    for v in vectors:
        key = next((h for h in header if h.lower() == v.lower().replace(" ", "")), None)
        if key is None:
            raise NgspiceError(f"vector '{v}' missing from ngspice output {header}\n{log}")
        result[v] = out[key]
    return result


def run_ngspice_log(netlist_text: str, tmp_path: str | Path, name: str = "deck") -> str:
    """Run a plain batch deck (no control block) and return ngspice's stdout + stderr."""
    tmp = Path(tmp_path)
    deck = tmp / f"{name}.cir"
    deck.write_text(netlist_text)
    proc = subprocess.run(["ngspice", "-b", str(deck)], capture_output=True, text=True,
                          timeout=120, cwd=tmp)
    return proc.stdout + "\n" + proc.stderr
