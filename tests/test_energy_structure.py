"""Energy balance per component, and structural errors that name the elements."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import mechanet.api as mn
from mechanet.cli import main
from mechanet.errors import StructuralError

EX = Path(__file__).resolve().parents[1] / "examples"


def _generator_model():
    return mn.loads((EX / "generator_bridge.cir").read_text(), name="generator_bridge.cir")


def test_energy_balance_generator_bridge_closes():
    """Every term integrated on its own (source work, each loss, each stored energy); the
    issue asks for closure within 0.5 %."""
    res = _generator_model().tran(0.05)
    e = res.energy
    kinds = {(t.element.lower(), t.kind) for t in e.terms}
    assert ("xw", "supply") in kinds and ("rl", "loss") in kinds and ("xg", "store") in kinds
    assert e.relative_error < 5e-3
    # the load's dissipation equals its own integral of v^2/R computed from the waveform
    v = res["v(p)"]
    p = v * v / 20
    direct = float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(res.t)))
    rl = next(t.joules for t in e.terms if t.element.lower() == "rl")
    assert abs(direct - rl) / rl < 1e-9


def test_wrong_element_law_breaks_the_balance():
    """A resistor whose current law is 10 % off while its declared dissipation is v^2/R: the
    energy report must expose it (Tellegen alone would not)."""
    from mechanet.library import primitives

    def bad_resistor(el, b):
        v = b.v(0) - b.v(1)
        i = 1.1 * v / b.p("r")
        b.flow(0, 1, i)
        b.through(i)
        b.loss(v * v / b.p("r"))

    comp = primitives.PRIMITIVES[0]          # the resistor (a frozen dataclass)
    object.__setattr__(comp, "stamp", bad_resistor)
    try:
        res = _generator_model().tran(0.02)
    finally:
        object.__setattr__(comp, "stamp", primitives._resistor)
    assert res.energy.relative_error > 0.02


STRUCTURAL = [
    ("floating", """floating part
V1 a 0 DC 1
R1 a 0 1k
R2 b c 1k
R3 c b 1k
.tran 1m 1
""", ["floating", "b", "c"]),
    ("dangling", """dangling node
V1 a 0 DC 1
R1 a b 1k
.tran 1m 1
""", ["floating", "b", "R1"]),
    ("vloop", """loop of sources
V1 a 0 DC 1
V2 a 0 DC 2
R1 a 0 1k
.tran 1m 1
""", ["loop", "V1", "V2"]),
    ("velocity loop", """two velocity sources on one mass
Xv1 n velocity DC 1
Xv2 n velocity DC 2
Xm n mass m=1
.tran 1m 1
""", ["loop", "Xv1", "Xv2"]),
    ("cutset", """current sources in series
I1 0 a DC 1
I2 a 0 DC 2
.tran 1m 1
""", ["cutset", "I1", "I2"]),
    ("L-I cutset", """force through a spring into a massless node
Xf a force DC 10
Xk a b spring k=1000
Xm b mass m=1
.tran 1m 1
""", ["cutset", "Xf", "Xk", "index-2"]),
]


@pytest.mark.parametrize("name,deck,words", STRUCTURAL, ids=[s[0] for s in STRUCTURAL])
def test_structural_errors_name_elements(name, deck, words, tmp_path, capsys):
    with pytest.raises(StructuralError) as e:
        mn.loads(deck, name="deck.cir")
    text = str(e.value)
    for w in words:
        assert w.lower() in text.lower(), (w, text)
    f = tmp_path / "deck.cir"
    f.write_text(deck)
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr().err
    assert "error:" in err and "Traceback" not in err


def test_domain_mismatch_without_transducer():
    with pytest.raises(Exception) as e:
        mn.loads("""mixed
Xm n mass m=1
Xj n inertia J=1
.tran 1m 1
""")
    assert "translational" in str(e.value) and "rotational" in str(e.value)


def test_exit_codes(tmp_path, capsys):
    good = tmp_path / "ok.cir"
    good.write_text((EX / "rc_step.cir").read_text())
    assert main(["run", str(good), "-q", "-o", str(tmp_path / "o.csv")]) == 0
    assert (tmp_path / "o.csv").exists()
    chat = tmp_path / "chatter.cir"
    chat.write_text("""chatter
Xm n mass m=1kg
Xf n force DC 15
Xc n 0 coulomb fc=20 fs=10
.tran 1m 0.1
""")
    assert main(["run", str(chat), "-q"]) == 1
    assert main(["run", str(tmp_path / "missing.cir")]) == 2
    syntax = tmp_path / "bad.cir"
    syntax.write_text("bad\nR1 a\n.tran 1m 1\n")
    assert main(["run", str(syntax)]) == 2
    err = capsys.readouterr().err
    assert "bad.cir:2:" in err and "Traceback" not in err


def test_singular_system_is_reported(tmp_path, capsys):
    """A VCVS that imposes its own output (v = 1*v) passes the graph checks but leaves v(a)
    undetermined: the solver names the unknowns instead of returning a wrong answer."""
    deck = """self-referencing source
E1 a 0 a 0 1
R1 a 0 1k
.tran 1m 10m
"""
    with pytest.raises(StructuralError) as e:
        mn.loads(deck).tran(1e-2)
    assert "singular" in str(e.value) and "v(a)" in str(e.value)
    f = tmp_path / "sing.cir"
    f.write_text(deck)
    assert main(["run", str(f), "-q"]) == 2
    assert "singular" in capsys.readouterr().err
