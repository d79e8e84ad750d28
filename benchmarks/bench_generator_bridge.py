"""Benchmark: three-phase PMSG at 350 rad/s (445 Hz electrical) into a switched (ideal) diode
bridge, 1 s simulated: mechanet (numba kernels) vs ngspice on the equivalent netlist, each
compared with a fine-step mechanet reference on the average DC power and the DC-voltage
waveform over the last 50 ms.  Prints both timings and the ratio ngspice / mechanet.

    python benchmarks/bench_generator_bridge.py [--tstop 1.0]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ["MECHANET_JIT"] = "1"
import mechanet.api as mn  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

# At constant speed the EMFs are known functions of time, so this ngspice deck is the same
# circuit; its diodes are the stiff exponential stand-in for the ideal switch (N = 0.05 makes
# the forward drop a few mV at these currents).
NGSPICE = """generator bridge (ngspice equivalent)
Ba a1 n V={{0.11*350*sin(8*350*time)}}
Bb b1 n V={{0.11*350*sin(8*350*time-2*pi/3)}}
Bc c1 n V={{0.11*350*sin(8*350*time+2*pi/3)}}
Ra a1 a2 6.89
Rb b1 b2 6.89
Rc c1 c2 6.89
La a2 a 5.85m
Lb b2 b 5.85m
Lc c2 c 5.85m
D1 a p DX
D2 b p DX
D3 c p DX
D4 0 a DX
D5 0 b DX
D6 0 c DX
RL p 0 20
Rn n 0 1meg
.model DX D(IS=1e-12 N=0.05 RS=1e-4)
.options reltol={reltol}
.tran {tstep} {tstop}
.control
run
wrdata {out} v(p)
.endc
.end
"""


def avg_power(t, v, t0, t1):
    k = (t >= t0) & (t <= t1)
    p = v[k] ** 2 / 20
    return np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(t[k])) / (t[k][-1] - t[k][0])


def run_mechanet(tstop, reltol):
    model = mn.load(ROOT / "examples" / "generator_bridge.cir")
    model.tran(0.002, reltol=reltol)   # warm-up: numba dispatch (kernels come from disk cache)
    c0 = time.perf_counter()
    res = model.tran(tstop, reltol=reltol)
    return time.perf_counter() - c0, res.t, res["v(p)"], res.stats


def run_ngspice(tstop, tstep, reltol):
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "v.dat"
        deck = Path(d) / "gen.cir"
        deck.write_text(NGSPICE.format(tstop=tstop, tstep=tstep, reltol=reltol, out=out))
        c0 = time.perf_counter()
        # ngspice -b exits 1 when a deck has a .control block but no .print; the data file
        # is what matters.
        log = subprocess.run(["ngspice", "-b", str(deck)], capture_output=True, text=True)
        dt = time.perf_counter() - c0
        if not out.exists():
            raise SystemExit(f"ngspice failed:\n{log.stdout}\n{log.stderr}")
        data = np.loadtxt(out)
    return dt, data[:, 0], data[:, 1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tstop", type=float, default=1.0)
    a = ap.parse_args()
    tstop = a.tstop
    w = (tstop - 0.05, tstop)
    _, tr, vr, _ = run_mechanet(tstop, 1e-7)
    p_ref = avg_power(tr, vr, *w)
    tm, t1, v1, st = run_mechanet(tstop, 1e-4)
    tn, t2, v2 = run_ngspice(tstop, 1e-6, 1e-3)
    grid = np.linspace(*w, 20001)
    ref = np.interp(grid, tr, vr)

    def nrmse(t, v):
        return np.sqrt(np.mean((np.interp(grid, t, v) - ref) ** 2)) / np.sqrt(np.mean(ref ** 2))

    print(f"reference (mechanet reltol 1e-7): P_dc = {p_ref:.5f} W")
    print(f"mechanet  reltol 1e-4: {tm:7.3f} s  P_dc = {avg_power(t1, v1, *w):.5f} W "
          f"(err {100 * (avg_power(t1, v1, *w) / p_ref - 1):+.3f} %)  v NRMSE "
          f"{100 * nrmse(t1, v1):.3f} %  steps {st['steps']} events {st['events']}")
    print(f"ngspice   tstep 1u   : {tn:7.3f} s  P_dc = {avg_power(t2, v2, *w):.5f} W "
          f"(err {100 * (avg_power(t2, v2, *w) / p_ref - 1):+.3f} %)  v NRMSE "
          f"{100 * nrmse(t2, v2):.3f} %")
    print(f"ratio ngspice / mechanet = {tn / tm:.2f}  (goal >= 3)")


if __name__ == "__main__":
    main()
