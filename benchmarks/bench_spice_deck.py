"""Benchmark: a plain SPICE deck (three-phase R-L sources, six exponential `.model D(IS N RS)`
diodes, 1 s simulated) run as whole processes: `mechanet run --jit` (start-up, parsing, sympy
assembly and kernel loading included; compiled kernels cached on disk by a first run) vs
`ngspice -b`.  Prints both timings, the ratio and the average DC power of each.

Two decks are timed.  The plain deck leaves `.options` unset: ngspice then runs at its default
RELTOL=1e-3 while mechanet runs at its own, ten times stricter, default of 1e-4.  The matched deck
adds `.options reltol=1e-3`, which changes nothing for ngspice (it is its default) and gives both
programs the same tolerance; the goal (mechanet no slower) is judged on that deck.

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


def deck(tstop: float, options: str = "") -> str:
    text = (ROOT / "examples" / "bridge_3ph.cir").read_text()
    text = re.sub(r"(?im)^\.tran .*$", f".tran 2u {tstop}", text)
    text = re.sub(r"(?im)^\.meas .*$", "", text)
    meas = f".meas tran vrms RMS v(p) FROM={tstop / 2} TO={tstop}\n"
    return text.replace(".end", meas + (options + "\n" if options else "") + ".end")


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


def race(d: Path, name: str, text: str):
    f = d / name
    f.write_text(text)
    mech = [sys.executable, "-m", "mechanet", "run", "--jit", "-q", str(f), "-o",
            str(d / "out.csv")]
    timed(mech, d)                       # first run fills the kernel cache
    tm, om = timed(mech, d)
    tn, on = timed(["ngspice", "-b", str(f)], d)
    return tm, tn, vrms(om) ** 2 / 20, vrms(on) ** 2 / 20


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tstop", type=float, default=1.0)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        runs = [("plain deck (mechanet reltol 1e-4, ngspice 1e-3)",
                 race(Path(d), "plain.cir", deck(a.tstop))),
                ("matched deck (.options reltol=1e-3 for both)",
                 race(Path(d), "matched.cir", deck(a.tstop, ".options reltol=1e-3")))]
    for title, (tm, tn, pm, pn) in runs:
        print(title)
        print(f"  mechanet run --jit: {tm:7.3f} s   P_dc = {pm:.5f} W")
        print(f"  ngspice -b        : {tn:7.3f} s   P_dc = {pn:.5f} W")
        print(f"  P_dc difference {100 * (pm / pn - 1):+.3f} % (goal within 0.5 %)")
        print(f"  ratio ngspice / mechanet = {tn / tm:.2f}")
    print("goal: ratio >= 1 on the matched deck")


if __name__ == "__main__":
    main()
