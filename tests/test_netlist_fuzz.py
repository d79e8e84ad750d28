"""Fuzzing ``loads``: random netlist-ish text and mutations of valid decks may fail only with
an InputError that points inside the input (1 <= line <= its line count, col >= 1)."""
from __future__ import annotations

import glob
from pathlib import Path
import os
import warnings

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mechanet.errors import InputError
from mechanet.netlist import loads

HERE = os.path.dirname(os.path.abspath(__file__))
EXAMPLES = [open(p, encoding="utf-8").read()
            for p in sorted(glob.glob(os.path.join(HERE, "..", "examples", "*.cir")))]
SEED_DECKS = EXAMPLES + [
    "t\n.param a=1k b={a*2}\nR1 in 0 {b}\nC1 in 0 1u\nV1 in 0 SIN(0 1 50)\n.tran 1u 1m\n"
    ".print tran v(in) i(R1)\n.meas tran m MAX v(in) FROM=0 TO=1m\n.end\n",
    "t\n.subckt s a b params: r=1\nR1 a b {r}\n.ends\nX1 n 0 s r=2\nXm n mass m=1kg\n"
    "Xk n 0 spring k=10\nXf n force PULSE(0 1 0 1u 1u 1m 2m)\n.ic v(n)=0\n.op\n",
    "t\n.model d D(IS=1e-12)\nD1 a b d\nB1 b 0 V={v(a)*2+time}\nE1 c 0 a 0 2\nF1 c 0 Vx 1\n"
    "Vx a 0 PWL(0 0 1m 1) r=0\nXg s1 s2 gear ratio=2\nXj s1 inertia J=1\nXw s2 speed 1\n"
    ".options reltol=1e-3 method=gear\n.dc Vx 0 1 0.5\n",
]
TOKENS = [
    "R1", "C1", "L1", "V1", "I1", "D1", "E1", "F1", "G1", "H1", "B1", "X1", "Xm", "Q1", "a",
    "b", "0", "gnd", "nut", "shaft", "1k", "10u", "2g", "1F", "30m", "20kg", "1.2MN/m", "1Mohm",
    "-1", "0.5", "1e-3", "1e999", "nan", "inf", "{a*2}", "{", "}", "'x+1'", "'", '"', "(", ")",
    "=", ",", "+", "*", ";", "$", ".param", "a=1", "b={a}", ".subckt", ".ends", ".include",
    ".lib", ".endl", ".model", "D(IS=1)", "DSW(VF=1)", ".tran", ".op", ".dc", ".options",
    "method=gear", ".ic", "v(a)=1", ".print", "tran", ".save", ".meas", "AVG", "WHEN",
    "FIND", "AT=1", "RISE=1", "FROM=0", "TO=1", ".end", ".title", "SIN(0 1 50)",
    "PULSE(0 1)", "PWL(0 0 1 1)", "EXP(0 1 1 1 2 1)", "CSV(file=x.csv col=a)", "mass", "m=1",
    "spring", "k=1", "gear", "ratio=2", "force", "inertia", "J=1", "screw", "lead=1",
    "clutch", "params:", "V={v(a)}", "VALUE={v(a)*2}", "i(R1)", "vel(a)", "w(a)", "x(a)",
    "v(a,b)", "par('v(a)')", "uic", "r=0", "td=1", "sqrt(2)", "{1/0}", "{sqrt(-1)}",
    "{" + "(" * 60 + "1" + ")" * 60 + "}", "*", "\t", "µ", "1meg", "5t",
]


def check(text: str) -> None:
    nlines = max(1, len(text.splitlines()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            loads(text, "<fuzz>")
        except InputError as e:
            assert e.loc is not None, f"no location: {e!r}\n{text}"
            if e.loc.file != "<fuzz>":
                # an error inside an included library netlist (a mutation can change what a
                # shipped subcircuit receives): it must point into that file
                assert Path(e.loc.file).exists() and e.loc.line >= 1, f"{e}\n{text}"
                return
            assert 1 <= e.loc.line <= nlines, f"line out of range: {e}\n{text}"
            assert e.loc.col >= 1, f"col < 1: {e}\n{text}"


line_st = st.lists(st.sampled_from(TOKENS), min_size=0, max_size=8).map(" ".join)
deck_st = st.lists(line_st, min_size=1, max_size=10).map(lambda ls: "\n".join(["t"] + ls))


@settings(max_examples=500, deadline=None, suppress_health_check=list(HealthCheck))
@given(deck_st)
def test_random_token_decks(text):
    check(text)


@st.composite
def mutated(draw):
    text = draw(st.sampled_from(SEED_DECKS))
    for _ in range(draw(st.integers(1, 4))):
        lines = text.split("\n")
        op = draw(st.sampled_from(["del_char", "ins_token", "del_line", "dup_line", "swap",
                                   "replace_token", "truncate", "ins_char"]))
        if op in ("del_char", "ins_char", "truncate") and text:
            k = draw(st.integers(0, len(text) - 1))
            if op == "del_char":
                text = text[:k] + text[k + 1:]
            elif op == "ins_char":
                text = text[:k] + draw(st.sampled_from(list("(){}='\",+*;$.-0aX\n"))) + text[k:]
            else:
                text = text[:k]
            continue
        i = draw(st.integers(0, len(lines) - 1))
        if op == "del_line":
            del lines[i]
        elif op == "dup_line":
            lines.insert(i, lines[i])
        elif op == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        else:
            words = lines[i].split(" ")
            k = draw(st.integers(0, len(words)))
            tok = draw(st.sampled_from(TOKENS))
            if op == "ins_token" or k == len(words):
                words.insert(k, tok)
            else:
                words[k] = tok
            lines[i] = " ".join(words)
        text = "\n".join(lines)
    return text


@settings(max_examples=700, deadline=None, suppress_health_check=list(HealthCheck))
@given(mutated())
def test_mutated_valid_decks(text):
    check(text)


def test_seed_decks_are_valid():
    paths = sorted(glob.glob(os.path.join(HERE, "..", "examples", "*.cir")))
    names = paths + ["<seed>"] * (len(SEED_DECKS) - len(paths))
    for text, name in zip(SEED_DECKS, names):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loads(text, name)     # examples may include files beside them
