"""Figures and files of ``mechanet diagnose --report DIR``: the ranking (fitness before and
after each refitted candidate, delta BIC written on the bars) and diagnosis.json."""
from __future__ import annotations

import json
from pathlib import Path


def ranking_plot(path: Path, diagnosis) -> Path:
    from ..reports.compare_plots import light_grid, new_figure, save_png

    rows = diagnosis.ranking
    fig = new_figure((9.0, 1.6 + 0.55 * max(len(rows), 1)), 120)
    ax = fig.subplots()
    names = [f"{r.candidate.effect}: {r.candidate.location[:40]}" for r in rows]
    ys = range(len(rows))
    ax.barh([y + 0.2 for y in ys], [r.fitness_before for r in rows], 0.4, color="0.7",
            label="baseline")
    after = [r.fitness_after if r.refitted else r.fitness_before * (1 - r.explained)
             for r in rows]
    colors = ["tab:green" if r.accepted else "tab:blue" for r in rows]
    ax.barh([y - 0.2 for y in ys], after, 0.4, color=colors,
            label="with the effect: refitted (green: accepted) or screening estimate")
    for y, r, a in zip(ys, rows, after):
        note = f"dBIC {r.delta_bic:.0f}" if r.refitted else f"screen {100 * r.explained:.0f} %"
        ax.text(a, y - 0.2, " " + note, va="center", fontsize=8)
    ax.set_yticks(list(ys), names, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("fitness (eq. 8) [1]")
    ax.set_title("candidate effects, best first")
    below = -0.12 - 0.6 / max(len(rows), 1)      # under the axis label, whatever the height
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, below), ncol=2)
    light_grid(ax)
    return save_png(fig, path)


def write_report(diagnosis, outdir: Path) -> list[Path]:
    """ranking.png and diagnosis.json in ``outdir`` (created if missing; its parent must
    exist), each written atomically."""
    from ..outputs import atomic_text

    outdir.mkdir(exist_ok=True)
    out = [ranking_plot(outdir / "ranking.png", diagnosis)]
    js = outdir / "diagnosis.json"
    atomic_text(js, json.dumps(diagnosis.to_json(), indent=1))
    out.append(js)
    return out
