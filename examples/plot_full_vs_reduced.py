"""Simulate examples/harvester_full.cir and its automatic reduction on the same bench
excitation and plot force and phase voltage of both (docs/figures/full_vs_reduced.png).

    python examples/plot_full_vs_reduced.py [OUT.png]
"""
from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from mechanet import api  # noqa: E402
from mechanet.reduction import reduce_circuit  # noqa: E402
from mechanet.reduction.check import compare  # noqa: E402
from mechanet.solvers.analysis import Model  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "docs" / "figures" / \
        "full_vs_reduced.png"
    full = api.parse(ROOT / "examples" / "harvester_full.cir")
    red = reduce_circuit(full)
    rf = Model(full, jit=True).run()[0]
    rr = Model(red.circuit, jit=True).run()[0]
    comps = {c.label: c for c in compare(full, red.circuit, jit=True, t_from=1 / 0.65)}
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6.5))
    a1.plot(rf.t, rf["F(Xx)"] / 1e3, lw=2.2,
            label=f"full (Fig. 4, {len(full.elements)} elements)")
    a1.plot(rr.t, rr["F(Xx)"] / 1e3, "--", lw=1.4,
            label=f"reduced automatically ({len(red.circuit.elements)} elements)")
    a1.set(xlabel="time [s]", ylabel="harvester force [kN]",
           title=f"triangular 0.65 Hz, 6 mm, 8 ohm: force NRMSE "
                 f"{100 * comps['force'].nrmse:.2f} %")
    a1.legend(loc="lower right")
    win = (1.50, 1.53)
    for res, style, lab in ((rf, "-", "full"), (rr, "--", "reduced")):
        keep = (res.t >= win[0]) & (res.t <= win[1])
        a2.plot(res.t[keep], res["v(a)"][keep], style, lw=2.2 if style == "-" else 1.4,
                label=lab)
    a2.set(xlabel="time [s]", ylabel="phase voltage v(a) [V]",
           title=f"phase voltage (zoom): NRMSE {100 * comps['phase voltage'].nrmse:.2f} %, "
                 f"RMS difference {100 * comps['phase voltage'].rms_difference:+.3f} %")
    a2.legend(loc="lower right")
    for a in (a1, a2):
        a.grid(alpha=0.3)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
