"""`mechanet reduce` on small circuits: formulas, written netlist, JSON, --check lines, errors.

The harvester itself (full vs reduced on the paper's cases) is tested in test_harvester.py.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from mechanet import api
from mechanet.reduction import reduce_circuit

GEARED = """Speed source through a 4:1 gear into an output inertia and damper
Xw  in  speed SIN(0 10 2 0 0 -90)
Xji in  inertia j=2e-6
Xbi in  0 damper b=1e-3
Xg  in  mid gear ratio=2
Xjm mid inertia j=1e-5
Xg2 mid out gear ratio=2
Xj  out inertia j=1e-3
Xb  out 0 damper b=0.01
Xc  out 0 coulomb fc=0.02
.tran 1m 1 uic
.print tran T(Xw)
.end
"""


def run(args, tmp_path):
    return subprocess.run([sys.executable, "-m", "mechanet", *args], cwd=tmp_path,
                          capture_output=True, text=True)


def test_formulas_values_and_dropped_inertias():
    red = reduce_circuit(api.parses(GEARED))
    lumped = {(l.element, l.param): l for l in red.lumped}
    # everything reflects onto 'in' (the source side is the only boundary): n = 2*2 = 4
    j = next(l for l in red.lumped if l.param == "j")
    assert math.isclose(j.value, 2e-6 + 4 * 1e-5 + 16 * 1e-3, rel_tol=1e-12)
    b = next(l for l in red.lumped if l.param == "b")
    assert math.isclose(b.value, 1e-3 + 16 * 0.01, rel_tol=1e-12)
    fc = next(l for l in red.lumped if l.param == "fc")
    assert math.isclose(fc.value, 4 * 0.02, rel_tol=1e-12)      # Coulomb: |n|, not n^2
    assert "Xg.ratio" in str(j.formula) and "Xg2.ratio" in str(j.formula)
    assert not red.dropped          # one rigid group: its inertias merge, none is dropped
    assert len(lumped) == 3
    nodes = set(red.circuit.nodes)
    assert "mid" not in nodes and "out" not in nodes


def test_cli_explain_output_json_and_check(tmp_path):
    (tmp_path / "g.cir").write_text(GEARED)
    r = run(["reduce", "g.cir", "--explain", "--latex", "-o", "r.cir", "--json", "r.json",
             "--check"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert "rigid group" in r.stdout and "reflect Xj" in r.stdout
    assert r"\mathrm{" in r.stdout
    lines = [l for l in r.stdout.splitlines() if "NRMSE" in l]
    assert lines and lines[0].startswith("torque NRMSE = ") and lines[0].endswith(" %")
    # the reduction of one rigid group is exact: the two runs differ by integration error
    # only (reltol 1e-4), far below 0.1 %
    assert float(lines[0].split("=")[1].split("%")[0]) < 0.1
    data = json.loads((tmp_path / "r.json").read_text())
    assert {l["param"] for l in data["lumped"]} == {"j", "b", "fc"}
    assert data["check"][0]["label"] == "torque"
    reduced = api.parse(tmp_path / "r.cir")       # the written netlist reads back
    assert len(reduced.elements) == 4


def test_large_share_is_dropped_with_warning(tmp_path):
    text = GEARED.replace("Xg  in  mid gear ratio=2", "Xk  in  k1 spring k=50\n"
                          "Xg  k1  mid gear ratio=2")
    red = reduce_circuit(api.parses(text), inertia_share=0.5)
    # two groups joined by the spring: {in} holds 2e-6, {k1, mid, out} holds 0.01604 at k1
    assert [n for n, _ in red.dropped] == ["Xji"]
    assert red.dropped[0][1] == pytest.approx(2e-6 / (4e-5 + 0.016), rel=1e-9)
    assert not red.warnings        # 0.0125 % is below the 1 % warning level
    text2 = text.replace("Xji in  inertia j=2e-6", "Xji in  inertia j=4e-3")
    red2 = reduce_circuit(api.parses(text2), inertia_share=0.5)
    assert red2.warnings and "Xji" in red2.warnings[0] and "%" in red2.warnings[0]


@pytest.mark.parametrize("args,words", [
    (["--keep", "Xnope"], "--keep names no element"),
    (["--inertia-share", "1.5"], "must be in [0, 1)"),
])
def test_bad_arguments_exit_2(tmp_path, args, words):
    (tmp_path / "g.cir").write_text(GEARED)
    r = run(["reduce", "g.cir", *args], tmp_path)
    assert r.returncode == 2
    assert words in r.stderr


def test_locked_gear_loop_is_an_input_error(tmp_path):
    text = GEARED.replace(".tran", "Xlock in out gear ratio=3\n.tran")
    (tmp_path / "l.cir").write_text(text)
    r = run(["reduce", "l.cir"], tmp_path)
    assert r.returncode == 2
    assert "lock" in r.stderr


def test_keep_leaves_an_element_alone():
    red = reduce_circuit(api.parses(GEARED), keep=["Xg2"])
    assert "Xg2" in red.circuit.elements
    assert "out" in red.circuit.nodes
