"""The paper's Fig. 14 / Table 3 in kind: harvester + EHC + speed-driven MPPT under a periodic
4 mm vibration, frequency and K_v swept (examples/fig14_system.cir), with the optimal K_v per
frequency.

    python examples/fig14.py [--freqs 0.4:2.0:0.2] [--kv 0.2:1.0:0.05] [--jobs 2]
                             [--out fig14_out] [--set fric=0 ...]

Writes OUT/fig14.sweep.csv (one row per point, resumable: rerun to finish an interrupted
sweep), OUT/fig14_optimum.csv (per frequency: optimal K_v from a parabola through the best grid
point and its neighbours, the power there, RMS force and efficiencies at the best grid point)
and OUT/fig14.png (average battery power, RMS force, mechanical and overall efficiency versus
K_v, one curve per frequency).
"""
from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
NETLIST = HERE / "fig14_system.cir"


def optimum(kv: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """Vertex of the parabola through the best grid point and its two neighbours (the best
    point itself at an end of the grid)."""
    ok = np.isfinite(p)
    kv, p = kv[ok], p[ok]
    k = int(np.argmax(p))
    if k == 0 or k == len(p) - 1:
        return float(kv[k]), float(p[k])
    x, y = kv[k - 1:k + 2], p[k - 1:k + 2]
    a, b, c = np.polyfit(x, y, 2)
    if a >= 0:
        return float(kv[k]), float(p[k])
    xv = -b / (2 * a)
    return float(xv), float(np.polyval((a, b, c), xv))


def single_maximum(p: np.ndarray) -> bool:
    """True if the sequence rises to one maximum and then falls (no interior local minimum)."""
    d = np.sign(np.diff(p[np.isfinite(p)]))
    d = d[d != 0]
    return bool(np.all(np.diff(d) <= 0))


def analyse(table, freqs, kvs) -> list[dict]:
    rows = []
    for f in freqs:
        sel = np.isclose(table["f"], f)
        kv, p = table["kv"][sel], table["pbat"][sel]
        order = np.argsort(kv)
        kv, p = kv[order], p[order]
        kopt, pmax = optimum(kv, p)
        best = int(np.nanargmax(p))
        pick = {k: table[k][sel][order][best] for k in ("frms", "pin", "pem", "pdc", "wmax")}
        rows.append({"f": f, "kv_opt": kopt, "pbat_max": pmax, "kv_best_grid": kv[best],
                     "single_max": single_maximum(p), **pick,
                     "eta_mech": pick["pem"] / pick["pin"],
                     "eta_all": p[best] / pick["pin"]})
    return rows


def plot(table, freqs, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(2, 2, figsize=(11, 8), sharex=True)
    cmap = plt.get_cmap("viridis")
    for j, f in enumerate(freqs):
        sel = np.isclose(table["f"], f)
        o = np.argsort(table["kv"][sel])
        kv = table["kv"][sel][o]
        col = cmap(j / max(len(freqs) - 1, 1))
        pin = table["pin"][sel][o]
        for ax, y in ((axs[0, 0], table["pbat"][sel][o]), (axs[0, 1], table["frms"][sel][o]),
                      (axs[1, 0], table["pem"][sel][o] / pin),
                      (axs[1, 1], table["pbat"][sel][o] / pin)):
            ax.plot(kv, y, "o-", ms=3, color=col, label=f"{f:g} Hz")
    axs[0, 0].set_ylabel("average battery power [W]")
    axs[0, 1].set_ylabel("RMS harvester force [N]")
    axs[1, 0].set_ylabel("mechanical efficiency P_em/P_in [1]")
    axs[1, 1].set_ylabel("overall efficiency P_bat/P_in [1]")
    for ax in axs[1]:
        ax.set_xlabel("voltage coefficient K_v [1]")
    for ax in axs.flat:
        ax.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=8, ncol=2)
    fig.suptitle("harvester + EHC + speed-driven MPPT, 4 mm periodic vibration")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main(argv=None) -> None:
    from mechanet.sweeps import Grid, load_results, run_sweep

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--freqs", default="0.4:2.0:0.2")
    ap.add_argument("--kv", default="0.2:1.0:0.05")
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--out", default="fig14_out")
    ap.add_argument("--netlist", default=str(NETLIST))
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    grid = Grid.parse([f"f={a.freqs}", f"kv={a.kv}"])
    csv_path = out / "fig14.sweep.csv"
    run_sweep(a.netlist, grid, csv_path, jobs=a.jobs, jit=True)
    table = load_results(csv_path, grid)
    freqs = sorted(set(float(x) for x in table["f"]))
    rows = analyse(table, freqs, None)
    with open(out / "fig14_optimum.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    for r in rows:
        print(f"f = {r['f']:4.2f} Hz: optimal K_v = {r['kv_opt']:.3f}, P_bat max = "
              f"{r['pbat_max']:.3f} W, F_rms = {r['frms']:.0f} N, eta_mech = "
              f"{r['eta_mech']:.3f}, eta_all = {r['eta_all']:.3f}, single maximum: "
              f"{r['single_max']}")
    plot(table, freqs, out / "fig14.png")
    print(f"wrote {csv_path}, {out / 'fig14_optimum.csv'}, {out / 'fig14.png'}")


if __name__ == "__main__":
    main()
