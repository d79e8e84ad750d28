"""Elaboration: parameters, subcircuits, components, domains, units, waveforms, dot cards."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from mechanet.errors import InputError, InputWarning
from mechanet.netlist import load, loads


def err(text, **kw):
    with pytest.raises(InputError) as e:
        loads(text, **kw)
    return e.value


# ------------------------------------------------------------------- params and subckts

def test_params_and_overrides():
    deck = "t\n.param rval=1k cval={1u*scale} scale=2\nR1 a 0 {rval}\nC1 a 0 {cval}\n"
    c = loads(deck)
    assert c.elements["R1"].params["r"] == 1000.0
    assert c.elements["C1"].params["c"] == pytest.approx(2e-6)
    assert c.params == {"rval": 1000.0, "cval": pytest.approx(2e-6), "scale": 2.0}
    c = loads(deck, overrides={"rval": 5.0, "SCALE": 3.0})
    assert c.elements["R1"].params["r"] == 5.0
    assert c.elements["C1"].params["c"] == pytest.approx(3e-6)
    e = err(deck, overrides={"rvall": 1.0})
    assert "rvall" in e.message and "rval" in e.hint


def test_load_file_with_overrides(tmp_path):
    p = tmp_path / "d.cir"
    p.write_text("t\n.param r=1\nR1 a 0 {r}\n")
    assert load(p, {"r": 7.0}).elements["R1"].params["r"] == 7.0
    assert load(str(p)).source == str(p)


def test_subckt_flatten_params_and_nesting():
    c = loads("""t
.param rg=10
.subckt stage in out params: r=1k c={r*1n}
R1 in mid {r}
C1 mid 0 {c}
R2 mid out {rg}
.ends stage
.subckt two a b
.param half=500
X1 a m stage r={half}
X2 m b stage
.ends
Xa in out two
Xb out 0 stage params: r=2k
""")
    names = list(c.elements)
    assert names == ["Xa.X1.R1", "Xa.X1.C1", "Xa.X1.R2", "Xa.X2.R1", "Xa.X2.C1", "Xa.X2.R2",
                     "Xb.R1", "Xb.C1", "Xb.R2"]
    assert c.elements["Xa.X1.R1"].nodes == ("in", "xa.x1.mid")
    assert c.elements["Xa.X1.R2"].nodes == ("xa.x1.mid", "xa.m")
    assert c.elements["Xa.X1.C1"].params["c"] == pytest.approx(500e-9)
    assert c.elements["Xa.X2.R1"].params["r"] == 1000.0
    assert c.elements["Xb.R1"].params["r"] == 2000.0
    assert c.elements["Xb.R2"].params["r"] == 10.0
    assert c.elements["Xb.R2"].nodes == ("xb.mid", "0")
    assert c.node_names["xa.x1.mid"] == "Xa.X1.mid"


def test_subckt_errors():
    e = err("t\n.subckt s a\nX1 a s\n.ends\nX0 n s\n")
    assert "recursive subcircuit: s -> s" in e.message and e.loc.line == 3
    e = err("t\n.subckt s a b\nR1 a b 1\n.ends\nX1 n s\n")
    assert "has 2 ports (a b) but 1 node given" in e.message and (e.loc.line, e.loc.col) == (5, 6)
    e = err("t\n.subckt s a params: r=1\nR1 a 0 {r}\n.ends\nX1 n s q=2\n")
    assert "no parameter 'q'" in e.message and e.loc.col == 8
    e = err("t\nX1 a b stagee\n.subckt stage a b\nR1 a b 1\n.ends\n")
    assert "no subcircuit or library component named 'stagee'" in e.message
    assert "stage" in e.hint


def test_subckt_shadowing_library_warns():
    with pytest.warns(InputWarning, match="hides the library component"):
        c = loads("t\n.subckt mass n\nC1 n 0 1\n.ends\nX1 a mass\n")
    assert c.elements["X1.C1"].kind == "capacitor"


def test_case_insensitive_names_keep_spelling():
    c = loads("t\nR1 Out GND 1\nR2 out 0 2\n.print tran v(OUT) i(r2)\n.tran 1 2\n")
    assert c.elements["R1"].nodes == ("out", "0") and c.elements["R2"].nodes == ("out", "0")
    assert c.node_names == {"out": "Out"}
    assert c.probes == ["v(out)", "i(r2)"]
    e = err("t\nR1 a 0 1\nr1 b 0 1\n")
    assert "defined twice" in e.message and e.loc.line == 3


# --------------------------------------------------------------------------- components

def test_primitives_and_library():
    c = loads("""t
V1 in 0 5
R1 in a 1k
L1 a b 10mH
C1 b 0 10uF
E1 e 0 in 0 2
G1 g 0 in 0 1m
Rg g 0 1
F1 f 0 V1 3
H1 h 0 V1 4
Rf f 0 1
.model dx D(IS=1e-12 N=1.5)
.model sw DSW(VF=0.7 RON=0.1)
D1 in a dx
D2 a in sw
B1 bb 0 V={v(in)*2 + time}
B2 bi 0 I={i(V1)}
E2 ev 0 VALUE={v(in,a)}
G2 gv 0 value={2*v(a)}
Rbb bb 0 1
Rbi bi 0 1
""")
    el = c.elements
    assert el["L1"].params == {"l": pytest.approx(0.01)}
    assert el["C1"].params == {"c": pytest.approx(1e-5)}
    assert el["E1"].kind == "vcvs" and el["E1"].nodes == ("e", "0", "in", "0")
    assert el["G1"].params == {"gm": 1e-3}
    assert el["F1"].kind == "cccs" and el["F1"].refs == ("V1",) and el["F1"].params["gain"] == 3
    assert el["H1"].kind == "ccvs" and el["H1"].params == {"r": 4.0}
    assert el["D1"].kind == "diode" and el["D1"].params == {"is": 1e-12, "n": 1.5, "rs": 0.0}
    assert el["D1"].model == "dx"
    assert el["D2"].kind == "sdiode" and el["D2"].params == {"vf": 0.7, "ron": 0.1}
    assert c.models["dx"]["type"] == "D" and c.models["sw"]["vf"] == 0.7
    assert el["B1"].kind == "bvsource" and el["B1"].expr == "((v(in) * 2.0) + time)"
    assert el["B2"].kind == "bisource" and el["B2"].expr == "i(V1)"
    assert el["E2"].kind == "bvsource" and el["E2"].letter == "E"
    assert el["E2"].expr == "v(in,a)"
    assert el["G2"].kind == "bisource" and el["G2"].expr == "(2.0 * v(a))"
    assert el["V1"].waveform.kind == "dc" and el["V1"].waveform.args == (5.0,)


def test_diode_default_model_values():
    c = loads("t\n.model d0 D\n.model s0 DSW()\nD1 a 0 d0\nD2 a 0 s0\n")
    assert c.elements["D1"].params == {"is": 1e-14, "n": 1.0, "rs": 0.0}
    assert c.elements["D2"].params == {"vf": 0.0, "ron": 0.0}


def test_library_x_lines_optional_ports_and_units():
    c = loads("""t
Xm  body mass   m=20kg
Xk  body 0 spring k=1.2MN/m
Xb  body damper b=2kN*s/m
Xf  body force  PULSE(0 100 0 1u 1u 1 2)
Xs  body sh screw lead=5mm
Xj  sh inertia J=0.01kg*m^2
Xd  sh 0 damper b=5m
""")
    el = c.elements
    assert el["Xm"].params == {"m": 20.0}
    assert el["Xk"].params == {"k": 1.2e6}
    assert el["Xb"].nodes == ("body", "0") and el["Xb"].params == {"b": 2000.0}
    assert el["Xf"].nodes == ("body", "0") and el["Xf"].waveform.kind == "pulse"
    assert el["Xs"].params == {"lead": pytest.approx(0.005)}
    assert el["Xj"].params["j"] == pytest.approx(0.01)
    assert el["Xd"].params == {"b": pytest.approx(0.005)}
    assert c.node_domains == {"body": "translational", "sh": "rotational"}


def test_mechanical_primitives_take_node_units():
    c = loads("t\nXm a mass m=1\nC1 a 0 20\nR1 a 0 2\n")
    assert c.elements["C1"].params == {"c": 20.0}
    e = err("t\nXm a mass m=1\nC1 a 0 20kg\n")
    assert "ambiguous" in e.message and "20000" in e.message and "20 kg" in e.message
    assert (e.loc.line, e.loc.col) == (3, 8)
    e = err("t\nXm a mass m=1\nC1 a 0 1uF\n")
    assert "does not match parameter c [kg]" in e.message


def test_pin_count_and_parameter_errors():
    e = err("t\nXm a b c mass m=1\n")
    assert "mass has 1 port (n) but 3 nodes given" in e.message and e.loc.col == 10
    e = err("t\nXg a gear ratio=2\n")
    assert "gear has 2 ports" in e.message
    e = err("t\nXm a mass mm=1\n")
    assert "no parameter 'mm'" in e.message and e.hint == "did you mean 'm'?"
    e = err("t\nXm a mass\n")
    assert "needs parameter m [kg]" in e.message
    e = err("t\nXm a mass m=-1\n")
    assert "parameter m of Xm = -1 kg must be" in e.message and (e.loc.line, e.loc.col) == (2, 13)
    e = err("t\nR1 a 0 -5\n")
    assert "parameter r of R1 = -5 ohm must be >" in e.message and e.loc.col == 8
    e = err("t\nR1 a 0\n")
    assert "needs parameter r" in e.message
    e = err("t\nR1 a 0 1 2\n")
    assert "unexpected '2'" in e.message and e.loc.col == 10
    e = err("t\nQ1 a b c npn\n")
    assert "unknown element letter" in e.message
    e = err("t\nF1 a 0 Vx 2\n")
    assert "no element 'Vx'" in e.message and e.loc.col == 8
    e = err("t\nD1 a 0 nomodel\n")
    assert "no .model 'nomodel'" in e.message
    e = err("t\n.param m=20kg\nXk a 0 spring k={m}\nXm a mass m=1\n")
    assert "does not match parameter k [N/m]" in e.message


def test_param_lone_m_used_for_length():
    c = loads("t\n.param ls=5.85m\nL1 a 0 {ls}\n")
    assert c.elements["L1"].params["l"] == pytest.approx(5.85e-3)
    e = err("t\n.param d=5m\nXs a b screw lead={d}\nXm a mass m=1\nXj b inertia J=1\n")
    assert "ambiguous" in e.message and e.loc.line == 3


# ------------------------------------------------------------------------------ domains

def test_domain_conflict_names_both_ends():
    e = err("t\nXg shaft out gear ratio=2\nXm shaft mass m=1\n")
    assert e.message == ("node 'shaft' is rotational (port 'a' of Xg gear) but Xm mass port "
                         "'n' is translational")
    assert e.loc.line == 3 and "transducer" in e.hint


def test_domain_propagates_through_any_ports():
    c = loads("t\nXm a mass m=1\nR1 a b 1\nC1 b 0 2\nV1 c 0 1\nRc c 0 1\n")
    assert c.node_domains == {"a": "translational", "b": "translational", "c": "electrical"}
    e = err("t\nXm a mass m=1\nR1 a b 1\nXj b inertia J=1\n")
    assert "connected through R1" in e.message and e.loc.line == 4


def test_controlled_source_pairs_are_separate():
    c = loads("t\nXm a mass m=1\nE1 e 0 a 0 2\nRe e 0 1\n")
    assert c.node_domains["e"] == "electrical" and c.node_domains["a"] == "translational"


def test_mechanical_port_must_be_determined():
    e = err("t\nXk a b spring k=1\n")
    assert "cannot tell whether node 'a'" in e.message
    e = err("t\nXt a 0 b 0 transformer n=2\nRb b 0 1\nXk a 0 spring k=1\n")
    assert "electrical" in e.message and "mechanical" in e.message


# ---------------------------------------------------------------------------- waveforms

def test_waveforms():
    c = loads("""t
V1 a 0 SIN(0 1 50)
V2 b 0 DC 2 SIN(1 2 3 4m 5 90)
V3 c 0 PULSE(0 1 1m)
V4 d 0 PWL(0 0, 1m 1 2m 1) r=1m
V5 e 0 EXP(0 1 1m 2m 5m 3m)
V6 f 0 PWL(0 0 1 1) td=1
V7 g 0 dc 3
I1 h 0 2m
V8 k 0 AC 1 DC 1
Rr r 0 1
.tran 10u 20m
""".replace("V8 k 0 AC 1 DC 1\n", ""))
    w = {k: e.waveform for k, e in c.elements.items() if e.waveform is not None}
    assert w["V1"].kind == "sin" and w["V1"].args == (0.0, 1.0, 50.0, 0.0, 0.0, 0.0)
    assert w["V2"].args == (1.0, 2.0, 3.0, 0.004, 5.0, 90.0) and w["V2"].dc == 2.0
    assert w["V3"].args == (0.0, 1.0, 1e-3, 1e-5, 1e-5, 0.02, 0.02)
    assert w["V4"].kind == "pwl" and list(w["V4"].t) == [0, 1e-3, 2e-3]
    assert list(w["V4"].y) == [0, 1, 1] and w["V4"].repeat == 1e-3
    assert w["V5"].args == (0.0, 1.0, 1e-3, 2e-3, 5e-3, 3e-3)
    assert list(w["V6"].t) == [1.0, 2.0]
    assert w["V7"].kind == "dc" and w["V7"].dc == 3.0
    assert w["I1"].args == (0.002,)


def test_sin_defaults_frequency_from_tran_and_ac_warns():
    c = loads("t\nV1 a 0 SIN(0 1)\nR1 a 0 1\n.tran 1m 0.5\n")
    assert c.elements["V1"].waveform.args[2] == 2.0
    with pytest.warns(InputWarning, match="AC"):
        loads("t\nV1 a 0 DC 1 AC 1\nR1 a 0 1\n")


@pytest.mark.parametrize("line,col,words", [
    ("V1 a 0 SIN(0)", 8, "SIN takes 2 to 6"),
    ("V1 a 0 SIN(0 1)", 8, "needs a frequency"),
    ("V1 a 0 PWL(0 0 1)", 8, "time-value pairs"),
    ("V1 a 0 PWL(0 0 2 1 1 2)", 20, "must not decrease"),
    ("V1 a 0 PWL(0 0 1 1) r=5", 23, "r=5"),
    ("V1 a 0 PULSE(0 1 -1)", 18, "td = -1"),
    ("V1 a 0 EXP(0 1)", 8, "EXP needs"),
    ("V1 a 0 SINE(0 1 2)", 8, "unknown waveform"),
    ("V1 a 0", 1, "needs a value or waveform"),
    ("V1 a 0 SIN(0 1 2) PULSE(0 1)", 19, "two waveforms"),
    ("V1 a 0 1 2", 10, "unexpected '2'"),
])
def test_waveform_errors(line, col, words):
    e = err("t\n" + line + "\nR1 a 0 1\n")
    assert (e.loc.line, e.loc.col) == (2, col), str(e)
    assert words in e.message


def _csv(tmp_path, text, name="data.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_csv_source(tmp_path):
    _csv(tmp_path, "time,force,pos\n0,0,0\n0.5,10,1\n1.0,20,4\n")
    deck = tmp_path / "d.cir"
    deck.write_text("t\nXm a mass m=1\nXf a force CSV(file=data.csv col=force scale=2)\n"
                    "Xp b position CSV(file=data.csv col=POS time=time deriv=1)\nXb b mass m=1\n")
    c = load(deck)
    w = c.elements["Xf"].waveform
    assert w.kind == "table" and list(w.t) == [0, 0.5, 1.0] and list(w.y) == [0, 10, 20]
    assert w.scale == 2.0 and not w.derivative
    w2 = c.elements["Xp"].waveform
    assert w2.derivative and list(w2.y) == [0, 1, 4]
    assert "data.csv" in w.origin


@pytest.mark.parametrize("content,spec,col,words", [
    (None, "file=nothere.csv col=f", 21, "not found"),
    ("time,f\n0,1\n1,2\n", "file=data.csv col=g", 34, "no column 'g'"),
    ("time,f\n0,1\n1,x\n", "file=data.csv col=f", 12, "data.csv line 3"),
    ("time,f\n0,1\n1,\n", "file=data.csv col=f", 12, "missing value in data.csv line 3"),
    ("time,f\n0,1\n1,nan\n", "file=data.csv col=f", 12, "not a finite number"),
    ("time,f\n0,1\n0,2\n", "file=data.csv col=f", 12, "time does not increase in data.csv line 3"),
    ("time,f\n0,1\n", "file=data.csv col=f", 21, "at least two"),
    ("time,f\n0,1\n1,2\n", "file=data.csv", 12, "needs col="),
    ("time,f\n0,1\n1,2\n", "file=data.csv col=f colour=1", 36, "unknown CSV setting"),
    ("time,f\n0,1\n1,2\n", "file=data.csv col=f time=tt", 41, "no column 'tt'"),
])
def test_csv_validation(tmp_path, content, spec, col, words):
    if content is not None:
        _csv(tmp_path, content)
    deck = tmp_path / "d.cir"
    deck.write_text(f"t\nXm a mass m=1\nXf a force CSV({spec})\n")
    with pytest.raises(InputError) as e:
        load(deck)
    assert (e.value.loc.line, e.value.loc.col) == (3, col), str(e.value)
    assert words in e.value.message
    assert e.value.loc.file == str(deck)


# ---------------------------------------------------------------------------- dot cards

def test_every_control_card():
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        c = loads("""deck title
.param ts=10m
V1 in 0 PULSE(0 1 0 1n 1n 1 2)
R1 in out 1k
C1 out 0 1u
Xm body mass m=2
Xs sh inertia J=1
Xk body 0 spring k=100
.tran 1u {ts} 0 5u uic
.op
.dc V1 0 5 0.5
.options reltol=1e-4 abstol=1p vntol=1u method=trap itl4=50 nopage
.ic v(out)=0.5 v(body)=1m
.print tran v(out) v(in,out) i(R1) vel(body) pos(body)
.save w(sh) ang(sh) F(Xk) T(Xs) v(out)
.meas tran vavg AVG v(out) FROM=1m TO=5m
.meas tran vr RMS v(out)
.meas tran vmin MIN v(out)
.meas tran vmax MAX v(out)
.meas tran vpp PP v(out)
.meas tran q INTEG i(R1) TO=2m
.meas tran vf FIND v(out) AT=1m
.meas tran t1 WHEN v(out)=0.5 RISE=2
.meas tran t2 WHEN v(out)=v(in) FALL=LAST
.meas tran t3 WHEN v(out)=0.2 CROSS=1 FROM=1m
.meas tran p AVG par('v(out)*i(R1)')
.meas tran vw FIND v(in) WHEN v(out)=0.3
.end
""")
    assert [str(w.message) for w in rec if issubclass(w.category, InputWarning)] == [
        "<string>:12:53: warning: unknown option 'itl4' kept",
        "<string>:12:61: warning: unknown option 'nopage' kept"]
    tran, op, dc = c.analyses
    assert tran.kind == "tran" and tran.args == {"tstep": 1e-6, "tstop": 0.01, "tstart": 0.0,
                                                 "tmax": 5e-6, "uic": True}
    assert op.kind == "op" and dc.args == {"source": "V1", "start": 0.0, "stop": 5.0,
                                           "step": 0.5}
    assert c.options == {"reltol": 1e-4, "abstol": 1e-12, "vntol": 1e-6, "method": "trap",
                         "itl4": 50.0, "nopage": True}
    assert c.ic == {"out": 0.5, "body": 1e-3}
    assert c.probes == ["v(out)", "v(in,out)", "i(r1)", "vel(body)", "pos(body)", "w(sh)",
                        "ang(sh)", "f(xk)", "t(xs)"]
    m = {x.name: x for x in c.measures}
    assert (m["vavg"].func, m["vavg"].expr, m["vavg"].frm, m["vavg"].to) == \
        ("avg", "v(out)", 1e-3, 5e-3)
    assert [m[k].func for k in ("vr", "vmin", "vmax", "vpp", "q")] == \
        ["rms", "min", "max", "pp", "integ"]
    assert m["vf"].at == 1e-3
    assert (m["t1"].when_lhs, m["t1"].when_rhs, m["t1"].cross, m["t1"].cross_n) == \
        ("v(out)", "0.5", "rise", 2)
    assert (m["t2"].when_rhs, m["t2"].cross, m["t2"].cross_n) == ("v(in)", "fall", "last")
    assert m["t3"].frm == 1e-3 and m["t3"].cross == "cross"
    assert m["p"].expr == "v(out)*i(R1)"
    assert (m["vw"].func, m["vw"].expr, m["vw"].when_lhs) == ("find", "v(in)", "v(out)")
    assert c.title == "deck title"


def test_title_card_overrides_first_line():
    assert loads("first\n.title the real title\nR1 a 0 1\n").title == "the real title"


@pytest.mark.parametrize("line,col,words", [
    (".tran 1u", 1, ".tran needs tstep tstop"),
    (".tran 0 1m", 7, "tstep = 0 s must be > 0"),
    (".tran 1u 1m 2m", 13, "tstart"),
    (".tran 1u 1m uic 1", 13, "uic must come last"),
    (".tran 1u 30m", 10, "ambiguous") if False else (".tran 1u 1mV", 10, "unit mV"),
    (".dc V9 0 1 0.1", 5, "no source 'V9'"),
    (".dc V1 0 1 -0.1", 12, "does not go"),
    (".options method=euler", 17, "expected gear or trap"),
    (".options reltol=-1", 17, "must be > 0"),
    (".options reltol", 10, "needs a value"),
    (".ic v(nowhere)=1", 7, "no node 'nowhere'"),
    (".ic out=1", 5, "bad initial condition"),
    (".print tran v(a) x(a)", 18, "unknown probe"),
    (".print tran v(b)", 15, "no node 'b'"),
    (".print tran i(R9)", 15, "no element 'R9'"),
    (".print tran vel(a)", 17, "not translational"),
    (".print tran a", 13, "not a probe"),
    (".meas tran x FOO v(a)", 14, "unknown .meas function"),
    (".meas x AVG v(a)", 7, "needs the analysis"),
    (".meas tran x FIND v(a)", 14, "FIND needs AT="),
    (".meas tran x WHEN v(a)", 19, "WHEN needs probe=value"),
    (".meas tran x WHEN v(a)=1 RISE=0", 31, "whole number"),
    (".meas tran x AVG v(a) AT=1", 23, "unexpected"),
    (".meas tran x AVG v(a) FROM=2 TO=1", 1, "before FROM"),
])
def test_control_card_errors(line, col, words):
    e = err("t\nV1 a 0 1\nR1 a 0 1\n" + line + "\n")
    assert (e.loc.line, e.loc.col) == (4, col), str(e)
    assert words in e.message


def test_duplicate_measure_and_tran():
    e = err("t\nR1 a 0 1\n.meas tran x MAX v(a)\n.meas tran X MIN v(a)\n")
    assert "defined twice" in e.message and e.loc.line == 4
    e = err("t\nR1 a 0 1\n.tran 1 2\n.tran 1 2\n")
    assert "only one .tran" in e.message


def test_control_card_in_subckt_is_error():
    e = err("t\n.subckt s a\n.tran 1 2\n.ends\nX1 n s\n")
    assert "inside a subcircuit" in e.message and e.loc.line == 3


def test_table_waveform_values_are_floats(tmp_path):
    _csv(tmp_path, "t,v\n0,1\n1,2\n")
    (tmp_path / "d.cir").write_text("t\nV1 a 0 CSV(file=data.csv col=v)\nR1 a 0 1\n")
    w = load(tmp_path / "d.cir").elements["V1"].waveform
    assert w.t.dtype == np.float64 and w.y.dtype == np.float64
