"""Issue 10, netlist side: input is read as written or refused at its line and column (BOM,
non-ASCII digits, pi redefined, '--1'), singular structures and empty circuits are refused
by `check` with the element's location, what can be refused before a simulation is refused
before it (with its line), results keep the netlist's spelling of names, and messages never
repeat a 100 kB token."""
from __future__ import annotations

import codecs
import math
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest

from mechanet import api
from mechanet.cli import main
from mechanet.errors import InputError, InputWarning, StructuralError
from mechanet.netlist import loads
from mechanet.netlist.values import read_value

RC = """rc
V1 a 0 SIN(0 1 50)
R1 a b 1k
C1 b 0 1u
"""


def _deck(tmp_path: Path, text: str, name: str = "deck.cir", bom: bool = False) -> Path:
    p = tmp_path / name
    data = textwrap.dedent(text).encode("utf-8")
    p.write_bytes((codecs.BOM_UTF8 if bom else b"") + data)
    return p


def _check(path: Path, capsys) -> tuple[int, str]:
    code = main(["check", str(path)])
    return code, capsys.readouterr().err


# ------------------------------------------------------------------ item 6: input reading

def test_bom_is_stripped_in_the_main_file_and_in_included_files(tmp_path):
    _deck(tmp_path, "R2 b 0 2k\n.param rload=3k\n", "part.inc", bom=True)
    main_deck = _deck(tmp_path, RC + '.include "part.inc"\nR3 b 0 {rload}\n.tran 1u 1m\n',
                      bom=True)
    c = api.parse(main_deck)
    assert c.title == "rc"
    assert c.elements["R2"].params["r"] == 2000.0
    assert c.elements["R3"].params["r"] == 3000.0
    # loads() of text that still carries the BOM character
    c2 = loads("\ufeff" + RC + ".tran 1u 1m\n", "<bom>")
    assert c2.title == "rc"


@pytest.mark.parametrize("line, col, char", [
    ("R2 b 0 \uff11k", 8, "\uff11"),                 # fullwidth one: was 1 kohm
    ("R2 b 0 1\u0663", 9, "\u0663"),                 # Arabic-Indic three after a 1
    ("R2 b 0 {2*\uff13}", 11, "\uff13"),             # inside an expression
    (".tran 1u \u0661m", 10, "\u0661"),              # a .tran argument
    (".param rr=\uff15k", 11, "\uff15"),             # a .param value
])
def test_non_ascii_digits_are_not_numbers(line, col, char):
    text = RC + line + "\n" + (".tran 1u 1m\n" if not line.startswith(".tran") else "")
    with pytest.raises(InputError) as e:
        loads(text, "deck.cir")
    assert (e.value.loc.line, e.value.loc.col) == (5, col), str(e.value)
    assert f"'{char}'" in e.value.message and f"U+{ord(char):04X}" in e.value.message
    assert "not an ASCII digit" in e.value.message
    with pytest.raises(InputError, match="ASCII digit"):
        read_value("\uff11k", None)


def test_non_ascii_digit_in_a_csv_data_file_is_refused(tmp_path):
    (tmp_path / "drive.csv").write_text("t,v\n0,0\n1e-3,\uff11.5\n2e-3,1\n", encoding="utf-8")
    deck = _deck(tmp_path, "csv\nV1 a 0 CSV(file=drive.csv col=v)\nR1 a 0 1k\n.tran 1u 2m\n")
    with pytest.raises(InputError) as e:
        api.parse(deck)
    assert "'\uff11.5' is not a number" in e.value.message and "line 3" in e.value.message


def test_param_pi_redefined_warns_and_the_netlists_value_is_used():
    with pytest.warns(InputWarning) as rec:
        c = loads(RC + ".param pi=3\nR2 b 0 {pi*1k}\n.tran 1u 1m\n", "deck.cir")
    w = [r.message for r in rec if "redefines the constant pi" in str(r.message)]
    assert len(w) == 1 and (w[0].loc.line, w[0].loc.col) == (5, 8), [str(r.message) for r in rec]
    assert "use 3" in w[0].message
    assert c.elements["R2"].params["r"] == 3000.0       # the user's value, as SPICE would
    # pi written out to nine digits, as decks do, is accepted without a word
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c = loads(RC + ".param pi=3.14159265\nR2 b 0 {2*pi}\n.tran 1u 1m\n", "deck.cir")
    assert math.isclose(c.elements["R2"].params["r"], 2 * 3.14159265, rel_tol=1e-15)


@pytest.mark.parametrize("line, col, words", [
    ("R2 b 0 --1", 8, "'--1' is not a number"),
    ("R2 b 0 1+1", 8, "'1+1' is not a number"),
    ("R2 b 0 2*3", 8, "'2*3' is not a number"),
    ("Xm b mass m=1+1", 13, "'1+1' is not a number"),
    (".tran 1u --1m", 10, "'--1m' is not a number"),
    (".tran 1u 1m+1m", 10, "'1m+1m' is not a number"),
])
def test_bare_arithmetic_is_not_a_number(line, col, words):
    text = RC + line + "\n" + (".tran 1u 1m\n" if not line.startswith(".tran") else "")
    with pytest.raises(InputError) as e:
        loads(text, "deck.cir")
    assert (e.value.loc.line, e.value.loc.col) == (5, col), str(e.value)
    assert words in e.value.message, str(e.value)
    assert "{" in (e.value.hint or "")


def test_braced_expressions_and_names_stay_valid(tmp_path, capsys):
    c = loads(RC + ".param rr=1+1\nR2 b 0 {1+1}\nR3 b 0 rr\nR4 b 0 {--1}\n.tran 1u 1m\n")
    assert [c.elements[n].params["r"] for n in ("R2", "R3", "R4")] == [2.0, 2.0, 1.0]
    deck = _deck(tmp_path, RC.replace("R1 a b 1k", "R1 a b {rr}") + ".param rr=1k\n"
                                                                      ".tran 1u 1m\n")
    for bad in ("--1", "1+1"):
        assert main(["run", str(deck), "--set", f"rr={bad}", "-q"]) == 2
        assert "not a number" in capsys.readouterr().err


# --------------------------------------------------------------- item 4: singular structure

@pytest.mark.parametrize("line, words", [
    ("V2 b b 1", "V2: both terminals of the voltage source are on node 'b'"),
    ("V2 b b 0", "V2: both terminals of the voltage source are on node 'b'"),
    ("E1 b b a 0 2", "E1: both terminals of the voltage-controlled voltage source"),
    ("B1 b b V={2*v(a)}", "B1: both terminals of the behavioural voltage source"),
])
def test_check_refuses_a_voltage_source_on_one_node(tmp_path, capsys, line, words):
    deck = _deck(tmp_path, RC + line + "\n.tran 1u 1m\n")
    code, err = _check(deck, capsys)
    assert code == 2, err
    assert f"{deck}:5:1: error: {words}" in err


def test_check_refuses_a_mechanical_across_source_on_node_0_or_on_one_node(tmp_path, capsys):
    base = "bench\nXm a mass m=1\nXb a 0 damper b=1\n"
    deck = _deck(tmp_path, base + "Xx 0 position SIN(0 1mm 1)\n.tran 1m 1\n")
    code, err = _check(deck, capsys)
    assert code == 2
    assert f"{deck}:4:1: error: Xx: both terminals of the position source are on node 0" in err
    assert "Xx NODE position" in err
    deck = _deck(tmp_path, base + "Xv a a velocity 1\n.tran 1m 1\n", "v.cir")
    code, err = _check(deck, capsys)
    assert code == 2 and f"{deck}:4:1: error: Xv: both terminals of the velocity source" in err


def test_a_structurally_singular_system_is_refused_at_load_with_the_element():
    # both windings of an ideal transformer shorted: its current is in no equation
    text = RC + "Xt c c d d transformer n=2\nRc c 0 1\nRd d 0 1\n.tran 1u 1m\n"
    with pytest.raises(StructuralError) as e:
        api.loads(text, "deck.cir")
    assert (e.value.loc.line, e.value.loc.col) == (5, 1)
    assert "nothing determines Xt." in e.value.message and "look at Xt" in e.value.message


# ----------------------------------------------------------------- item 3: nothing to solve

@pytest.mark.parametrize("text", ["", "* only a comment\n* and another\n", "just a title\n",
                                  "title\n.tran 1u 1m\n.end\n"],
                         ids=["empty", "comments", "title", "title-tran-end"])
def test_a_netlist_without_elements_is_bad_input(tmp_path, capsys, text):
    deck = _deck(tmp_path, text)
    for cmd in ("check", "run"):
        assert main([cmd, str(deck)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"{deck}:1:1: error: the netlist has no elements: nothing to "
                              "simulate"), err
    with pytest.raises(InputError, match="no elements"):
        api.loads(text, "deck.cir")


def test_elements_on_node_0_only_are_nothing_to_simulate(tmp_path, capsys):
    deck = _deck(tmp_path, "t\nR1 0 0 1k\nR2 gnd 0 1k\n.tran 1u 1m\n")
    code, err = _check(deck, capsys)
    assert code == 2 and f"{deck}:2:1: error: nothing to simulate" in err


# ------------------------------------------------------- item 7: refused before the run

@pytest.mark.parametrize("meas, col, words", [
    (".meas tran x AVG v(b) FROM=1m TO=20m", 34, "TO=0.02 s is after the end of the run"),
    (".meas tran x FIND v(b) AT=11m", 27, "AT=0.011 s is after the end of the run"),
    (".meas tran x WHEN v(b)=0.1 FROM=1m", 33, "FROM=0.001 s is before the start of the"),
])
def test_meas_window_outside_the_run_is_refused_before_it(tmp_path, capsys, meas, col, words):
    tran = ".tran 1u 10m 2m" if "FROM=1m" in meas and "TO" not in meas else ".tran 1u 10m"
    deck = _deck(tmp_path, RC + tran + "\n" + meas + "\n")
    code, err = _check(deck, capsys)
    assert code == 2
    assert f"{deck}:6:{col}: error: measure 'x': {words}" in err, err
    out = tmp_path / "out.csv"
    assert main(["run", str(deck), "-o", str(out)]) == 2
    assert not out.exists()            # nothing simulated, nothing written
    with pytest.raises(InputError, match="measure 'x'"):
        api.loads(deck.read_text(), str(deck))


def test_print_of_a_signal_the_analysis_does_not_have_is_refused_before_it(tmp_path, capsys):
    deck = _deck(tmp_path, "m\nXm a mass m=1\nXb a 0 damper b=1\nXf a force 1\n"
                           ".print pos(a)\n.op\n")
    code, err = _check(deck, capsys)
    assert code == 2
    assert f"{deck}:5:8: error: the results of .op" in err and "'pos(a)'" in err


def test_two_node_probe_is_written(tmp_path):
    deck = _deck(tmp_path, RC + ".print tran v(a,b) v(b)\n.tran 10u 2m\n")
    out = tmp_path / "out.csv"
    assert main(["run", str(deck), "-o", str(out), "-q"]) == 0
    rows = out.read_text().splitlines()
    assert rows[0] == 'time [s],"V(a,b) [V]",V(b) [V]'
    res = api.load(deck).run()[0]
    np.testing.assert_allclose(res["v(a,b)"], res["v(a)"] - res["v(b)"], rtol=0, atol=0)


def test_no_analysis_is_refused_at_the_end_card(tmp_path, capsys):
    deck = _deck(tmp_path, RC + ".end\n")
    assert main(["run", str(deck)]) == 2
    err = capsys.readouterr().err
    assert f"{deck}:5:1: error: the netlist has no analysis" in err
    deck = _deck(tmp_path, RC, "noend.cir")
    assert main(["run", str(deck)]) == 2
    assert f"{deck}:1:1: error: the netlist has no analysis" in capsys.readouterr().err


def test_periodic_without_room_for_two_periods_names_its_line(tmp_path, capsys):
    deck = _deck(tmp_path, RC + ".options periodic=20m\n.tran 1u 10m\n")
    code, err = _check(deck, capsys)
    assert code == 2
    assert f"{deck}:5:10: error: periodic: .tran tstop = 0.01 s leaves room for 0 " in err
    deck = _deck(tmp_path, RC + ".tran 1u 10m\n", "cli.cir")
    assert main(["run", str(deck), "--periodic", "20m"]) == 2
    err = capsys.readouterr().err
    assert f"{deck}:5:1: error: periodic: .tran tstop = 0.01 s leaves room for 0 " in err


def test_result_names_keep_the_netlists_spelling(tmp_path):
    deck = _deck(tmp_path, "msd\nXm  Body mass   m=20kg\nXk  body 0 spring k=1.2MN/m\n"
                           "Xb  body 0 damper b=2kN*s/m\nXf  body force  PULSE(0 100 0 1u 1u 1 2)\n"
                           ".tran 10u 2m\n.print tran vel(body) pos(BODY) F(xk)\n")
    out = tmp_path / "out.csv"
    assert main(["run", str(deck), "-o", str(out), "-q"]) == 0
    assert out.read_text().splitlines()[0] == \
        "time [s],vel(Body) [m/s],pos(Body) [m],F(Xk) [N]"
    res = api.load(deck).tran(2e-3)
    assert "F(Xk)" in res.names and "vel(Body)" in res.names
    np.testing.assert_array_equal(res["f(xk)"], res["F(Xk)"])     # lookups ignore case
    assert res.unit("F(XK)") == "N"


# ------------------------------------------------------------- item 9: long tokens

BIG = 100_000


@pytest.mark.parametrize("line", [
    "Xm q mass m=1" + "x" * BIG,                   # a value with a tail that is no unit
    "." + "y" * BIG,                               # an unknown dot card
    "Q" + "z" * BIG + " b 0 1",                    # an unknown element letter
    "R2 b 0 {" + "p" * BIG + "}",                  # an undefined parameter
    ".print tran v(" + "n" * BIG + ")",            # a node that does not exist
    "V" + "v" * BIG + " b b 1",                    # a structural message naming an element
])
def test_messages_do_not_repeat_a_100kB_token(tmp_path, capsys, line):
    deck = _deck(tmp_path, RC + line + "\n.tran 1u 1m\n")
    code, err = _check(deck, capsys)
    assert code == 2, err[:300]
    assert len(err) < 1000, len(err)
    assert f"{deck}:5:" in err and "... (10000" in err, err


def test_clip_escapes_control_characters():
    from mechanet.netlist.quoting import clip

    assert clip("a\x00b\x1b[31m") == "a\\x00b\\x1b[31m"
    assert clip("k" * 61) == "k" * 60 + "... (61 characters)"
    assert clip("short") == "short"
