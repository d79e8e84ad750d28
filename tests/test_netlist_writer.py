"""Writer round trip: write(circuit) reads back to an equal circuit."""
from __future__ import annotations

import glob
import os
import warnings

import pytest

from mechanet.netlist import load, loads, write
from mechanet.netlist.writer import compare

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = sorted(glob.glob(os.path.join(ROOT, "examples", "*.cir")))


def roundtrip(c, name="<rt>"):
    text = write(c)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c2 = loads(text, name)
    diff = compare(c, c2)
    assert not diff, "\n".join(diff) + "\n---\n" + text
    # writing again gives the same text (a fixed point)
    assert write(c2) == text
    return text


@pytest.mark.parametrize("path", EXAMPLES, ids=[os.path.basename(p) for p in EXAMPLES])
def test_examples_round_trip(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c = load(path)
    roundtrip(c)


DECKS = {
    "mixed": """mixed deck with every kind of line
.param m=20kg k=1.2MN/m rr={2*(1+1)}
R1 a 0 {rr*1k}
C1 a 0 10u
L1 a c 1m
Rc c 0 2
V1 a 0 SIN(0 1 50)
V2 s 0 DC 1 PULSE(0 1 1m 1u 1u 5m 10m)
V3 p 0 PWL(0 0 1m 1 2m 0.5) r=1m
V4 e 0 EXP(0 1 1m 1m 2m 1m)
I1 s 0 2m
Rs s 0 1
Rp p 0 1
Re e 0 1
E1 o1 0 a 0 2
G1 o2 0 a 0 1m
F1 o3 0 V1 3
H1 o4 0 V1 4
Ro o1 o2 1
Ro3 o3 o4 1
.model dx D(IS=1e-12 N=1.5 RS=0.01)
.model sw DSW(VF=0.7 RON=0.05)
D1 a b dx
D2 b 0 sw
B1 q 0 V={v(a,b)*2 + time - 1}
B2 q2 0 I={-i(V1)/2}
E2 q3 0 VALUE={v(q)}
Rq q q2 1
Rq3 q3 0 1
Xm1 nut mass m={m}
Xk1 nut 0 spring k={k}
Xb1 nut damper b=2kN*s/m
Xf1 nut force PULSE(0 10 1m 1u 1u 5m 10m)
Xs1 nut sh screw lead=5mm
Xj1 sh inertia J=1e-3
Xc1 sh sh2 clutch
Xj2 sh2 inertia J=2m
Xw1 sh3 speed SIN(0 10 1)
Xg1 sh3 sh2 gear ratio=3
.tran 1u 10m 0 2u uic
.op
.dc V2 0 1 0.25
.options reltol=1e-4 abstol=1e-9 method=gear
.ic v(a)=1 v(nut)=0.5
.print tran v(a) vel(nut) i(R1) w(sh) v(a,b) F(Xk1) T(Xg1) pos(nut) ang(sh)
.meas tran vmax MAX v(a) FROM=1m TO=5m
.meas tran tw WHEN v(a)=0.5 RISE=2
.meas tran tl WHEN v(a)=v(b) CROSS=LAST
.meas tran vf FIND v(a) AT=2m
.meas tran pw AVG par('v(a)*i(R1)')
.meas tran fw FIND v(b) WHEN v(a)=0.1 FALL=1
.end
""",
    "hierarchy": """nested subcircuits flatten to letter-first names
.subckt stage in out params: r=1k c={r*1n}
R1 in mid {r}
C1 mid 0 {c}
Vs mid x 0
F1 out 0 Vs 2
Rl out 0 1
.ends
.subckt two a b
X1 a m stage r=500
X2 m b stage
.ends
Vin in 0 1
Xa in out two
Rout out 0 10
.print tran v(out) i(Xa.X1.Vs) v(Xa.m)
.tran 1u 1m
""",
    "mechanical_analogs": """electrical primitives on mechanical nodes
Xm body mass m=2
C2 body 0 3
L1 body 0 1m
R1 body 0 0.5
I1 body 0 SIN(0 10 5)
Xj sh inertia J=0.1
Cj sh 0 0.2
Vw sh2 0 PULSE(0 1 0 1m 1m 1 2)
Xg sh2 sh gear ratio=2
.tran 1m 1
""",
}


@pytest.mark.parametrize("name", sorted(DECKS))
def test_own_decks_round_trip(name):
    c = loads(DECKS[name])
    text = roundtrip(c)
    if name == "hierarchy":
        assert "R.Xa.X1.R1 in xa.x1.mid 500.0" in text.replace("Xa.X1.mid", "xa.x1.mid") or \
            "R.Xa.X1.R1 in Xa.X1.mid 500.0" in text
        assert "F.Xa.X1.F1" in text and "Xa.X1.Vs" in text


def test_table_source_round_trip(tmp_path):
    (tmp_path / "my data.csv").write_text("time,f,x\n0,0,0\n0.5,1,2\n1,3,1\n")
    deck = tmp_path / "d.cir"
    deck.write_text('t\nXm a mass m=1\nXf a force CSV(file="my data.csv" col=f scale=2)\n'
                    "Xb b mass m=1\nXp b position CSV(file=\"my data.csv\" col=x deriv=1)\n")
    c = load(deck)
    text = roundtrip(c, str(tmp_path / "elsewhere.cir"))
    assert "scale=2.0" in text and "deriv=1" in text


def test_spelling_kept_by_writer():
    c = loads("t\nR1 Out 0 1\nR2 out Mid 2\nC1 MID 0 1\n")
    text = write(c)
    assert "R1 Out 0 1.0" in text and "R2 Out Mid 2.0" in text and "C1 Mid 0 1.0" in text


def test_compare_reports_differences():
    a = loads("t\nR1 a 0 1\n")
    b = loads("t\nR1 a 0 2\n")
    assert any("params" in d for d in compare(a, b))
