"""The same netlist in mechanet and in ngspice: waveform NRMSE <= 1 % and average DC power
within 0.5 % (the issue's thresholds).  NRMSE = rms(sim - ref) / rms(ref) on ngspice's own
time grid (mechanet's waveform interpolated linearly onto it)."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import mechanet.api as mn

sys.path.insert(0, str(Path(__file__).parent))
from ngspice_util import have_ngspice, run_ngspice  # noqa: E402

EX = Path(__file__).resolve().parents[1] / "examples"
pytestmark = pytest.mark.skipif(not have_ngspice(), reason="ngspice not installed")


def nrmse(sim, ref):
    return np.sqrt(np.mean((sim - ref) ** 2)) / np.sqrt(np.mean(ref ** 2))


def avg(t, y, t0, t1):
    k = (t >= t0) & (t <= t1)
    return np.sum(0.5 * (y[k][1:] + y[k][:-1]) * np.diff(t[k])) / (t[k][-1] - t[k][0])


CASES = [
    # deck, node compared, load resistance, averaging window
    ("rc_step.cir", "v(out)", None, None),
    ("rlc_series.cir", "v(b)", None, None),
    ("bridge_1ph.cir", "v(p)", 50.0, (20e-3, 60e-3)),
    ("bridge_3ph.cir", "v(p)", 20.0, (10e-3, 20e-3)),
]


@pytest.mark.parametrize("deck,probe,rload,window", CASES, ids=[c[0] for c in CASES])
def test_against_ngspice(deck, probe, rload, window, tmp_path):
    text = (EX / deck).read_text()
    ref = run_ngspice(text, tmp_path, [probe])
    res = mn.loads(text, name=deck).run()[0]
    sim = np.interp(ref["time"], res.t, res[probe])
    assert nrmse(sim, ref[probe]) <= 0.01
    if rload:
        p_ref = avg(ref["time"], ref[probe] ** 2 / rload, *window)
        p_sim = avg(res.t, res[probe] ** 2 / rload, *window)
        assert abs(p_sim - p_ref) / p_ref <= 0.005, (p_sim, p_ref)
