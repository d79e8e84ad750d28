"""Benchmark: a plain SPICE deck (three-phase R-L sources, six exponential `.model D(IS N RS)`
diodes, 1 s simulated) run as whole processes: `mechanet run --jit` (start-up, parsing, sympy
assembly and kernel loading included; compiled kernels cached on disk by a first run) vs
`ngspice -b`.  Prints both timings, the ratio and the average DC power of each.

    python benchmarks/bench_spice_deck.py [--tstop 1.0]
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def deck(tstop: float) -> str:
    text = (ROOT / "examples" / "bridge_3ph.cir").read_text()
    text = re.sub(r"(?im)^\.tran .*$", f".tran 2u {tstop}", text)
    text = re.sub(r"(?im)^\.meas .*$", "", text)
    return text.replace(".end", f".meas tran vrms RMS v(p) FROM={tstop / 2} TO={tstop}\n.end")


def timed(cmd, cwd):
    c0 = time.perf_counter()
    out = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    dt = time.perf_counter() - c0
    if out.returncode:
        sys.exit(f"{cmd[0]} failed:\n{out.stdout}\n{out.stderr}")
    return dt, out.stdout


def vrms(text):
    m = re.search(r"vrms\s*=\s*([-+0-9.eE]+)", text)
    return float(m.group(1))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tstop", type=float, default=1.0)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "bridge.cir"
        f.write_text(deck(a.tstop))
        mech = [sys.executable, "-m", "mechanet", "run", "--jit", "-q", str(f), "-o",
                str(Path(d) / "out.csv")]
        timed(mech, d)                       # first run fills the kernel cache
        tm, om = timed(mech, d)
        tn, on = timed(["ngspice", "-b", str(f)], d)
    pm, pn = vrms(om) ** 2 / 20, vrms(on) ** 2 / 20
    print(f"mechanet run --jit: {tm:7.3f} s   P_dc = {pm:.5f} W")
    print(f"ngspice -b        : {tn:7.3f} s   P_dc = {pn:.5f} W")
    print(f"P_dc difference {100 * (pm / pn - 1):+.3f} % (goal within 0.5 %)")
    print(f"ratio ngspice / mechanet = {tn / tm:.2f}  (goal >= 1)")


if __name__ == "__main__":
    main()
