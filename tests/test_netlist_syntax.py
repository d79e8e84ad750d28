"""Lexer, parser and expressions of the netlist package."""
from __future__ import annotations

import math

import pytest
import sympy as sp

from mechanet.errors import InputError, Loc
from mechanet.netlist.expr import (ParamDef, canonical, evaluate, parse_expr, resolve,
                                   to_sympy)
from mechanet.netlist.lexer import split_lines
from mechanet.netlist.parser import (KV, DotCard, ElementCard, Group, ModelCard, ParamCard,
                                     SubcktDef, TitleCard, Word, parse_text)
from mechanet.netlist.values import Quantity

L = Loc("e", 1, 1)


# ------------------------------------------------------------------------------- lexer

def test_title_comments_continuation_and_columns():
    text = ("R1 is the title, not an element\n"
            "* a comment\n"
            "R1 a b 1k ; inline\n"
            "+ tc=0 $ trailing\n"
            "   * indented comment\n"
            "\n"
            "V1 in 0 SIN(0 1 50) $ amp\n"
            ".param x = {a*2} y='b+1'\n")
    title, lines = split_lines(text, "f.cir")
    assert title == "R1 is the title, not an element"
    assert [ln.first.text for ln in lines] == ["R1", "V1", ".param"]
    r1 = lines[0].tokens
    assert [t.text for t in r1] == ["R1", "a", "b", "1k", "tc", "=", "0"]
    assert r1[4].loc == Loc("f.cir", 4, 3)
    v1 = lines[1].tokens
    assert [t.kind for t in v1] == ["word", "word", "word", "word", "(", "word", "word", "word",
                                    ")"]
    assert v1[4].loc.col == 12
    p = lines[2].tokens
    assert [(t.kind, t.text) for t in p] == [("word", ".param"), ("word", "x"), ("=", "="),
                                            ("expr", "a*2"), ("word", "y"), ("=", "="),
                                            ("expr", "b+1")]


def test_included_file_has_no_title():
    title, lines = split_lines("R1 a b 1\n", "inc.cir", title=False)
    assert title is None and lines[0].first.text == "R1"


def test_dollar_inside_name_is_not_comment():
    _, lines = split_lines("t\nR1 n$1 0 1\n", "f")
    assert [t.text for t in lines[0].tokens] == ["R1", "n$1", "0", "1"]


@pytest.mark.parametrize("text,line,col", [
    ("t\nR1 a b {1+2\n", 2, 8), ("t\nR1 a b '1+2\n", 2, 8), ("t\n+ R1 a b 1\n", 2, 1),
    ("t\nR1 a b 1}\n", 2, 9),
])
def test_lexer_errors(text, line, col):
    with pytest.raises(InputError) as e:
        split_lines(text, "f")
    assert (e.value.loc.line, e.value.loc.col) == (line, col)


# ------------------------------------------------------------------------------ parser

def test_cards_and_items():
    deck = parse_text("my title\n"
                      ".param a=1 b = {a*2} c=2*(a+b)\n"
                      "V1 in 0 PWL(0 0, 1m 1) r=0\n"
                      ".model dx D(IS=1e-12 N=1.5)\n"
                      ".subckt rc in out params: r=1k c=1u\n"
                      "R1 in out {r}\n"
                      ".ends rc\n"
                      ".title better title\n"
                      ".tran 1u 1m\n"
                      ".ic v(in)=0.5\n"
                      ".end\n"
                      "R9 this is ignored\n")
    cards = deck.cards
    assert deck.title == "my title"
    assert isinstance(cards[0], ParamCard)
    assert [d.name for d in cards[0].defs] == ["a", "b", "c"]
    assert cards[0].defs[2].expr.text == "2*(a+b)"
    v1 = cards[1]
    assert isinstance(v1, ElementCard) and v1.letter == "V"
    g = v1.items[2]
    assert isinstance(g, Group) and g.name.text == "PWL" and len(g.args) == 4
    assert isinstance(v1.items[3], KV)
    m = cards[2]
    assert isinstance(m, ModelCard) and m.type.text == "D" and len(m.params) == 2
    sub = cards[3]
    assert isinstance(sub, SubcktDef) and [p.text for p in sub.ports] == ["in", "out"]
    assert [d.name for d in sub.params] == ["r", "c"] and len(sub.body) == 1
    assert isinstance(cards[4], TitleCard) and cards[4].text == "better title"
    assert isinstance(cards[5], DotCard) and cards[5].name == "tran"
    ic = cards[6]
    assert isinstance(ic, DotCard) and isinstance(ic.items[0], KV)
    assert isinstance(ic.items[0].key, Group)
    assert len(cards) == 7


def test_param_expression_columns():
    with pytest.raises(InputError) as e:
        parse_text("t\n.param a = 2*(b+) \n")
    assert (e.value.loc.line, e.value.loc.col) == (2, 17)


@pytest.mark.parametrize("text,line,col,words", [
    ("t\n.foo 1\n", 2, 1, "unknown dot card"),
    ("t\n.tarn 1 2\n", 2, 1, "unknown dot card"),
    ("t\n.subckt a x\nR1 x 0 1\n", 2, 1, "has no .ends"),
    ("t\n.ends\n", 2, 1, ".ends without .subckt"),
    ("t\n.param 1x=2\n", 2, 8, "expected a parameter name"),
    ("t\n.param x\n", 2, 9, "expected '='"),
    ("t\n.ac dec 10 1 1k\n", 2, 1, "not supported"),
    ("t\nR1 (a) b 1\n", 2, 4, "unexpected '('"),
    ("t\nV1 a 0 SIN(0 1\n", 2, 11, "without a matching ')'"),
    ("t\n.include nothere.cir\n", 2, 10, "not found"),
    ("t\n.lib one\n", 2, 1, "library file"),
])
def test_parser_errors(text, line, col, words):
    with pytest.raises(InputError) as e:
        parse_text(text, "f.cir")
    assert (e.value.loc.line, e.value.loc.col) == (line, col), str(e.value)
    assert words in e.value.message


def test_unknown_dot_card_hint():
    with pytest.raises(InputError) as e:
        parse_text("t\n.tarn 1 2\n")
    assert ".tran" in e.value.hint


def test_include_relative_and_lib_sections(tmp_path):
    sub = tmp_path / "lib"
    sub.mkdir()
    (sub / "parts.lib").write_text(
        "* library\n.lib fast\n.model df D(IS=1e-9)\n.endl\n"
        ".lib slow\n.model ds D(IS=1e-15)\n.include more.cir\n.endl\n")
    (sub / "more.cir").write_text("R9 a 0 9\n")
    (tmp_path / "inc.cir").write_text("R2 a 0 2\n.lib lib/parts.lib slow\n")
    top = tmp_path / "top.cir"
    top.write_text("title\n.include inc.cir\n.lib \"lib/parts.lib\" fast\n.end\n")
    from mechanet.netlist.parser import parse_file
    deck = parse_file(top)
    names = [c.name.text for c in deck.cards]
    assert names == ["R2", "ds", "R9", "df"]
    assert deck.cards[0].loc.file.endswith("inc.cir")
    with pytest.raises(InputError) as e:
        top.write_text("title\n.lib lib/parts.lib medium\n")
        parse_file(top)
    assert "no section 'medium'" in e.value.message and e.value.loc.line == 2
    assert e.value.loc.col == 20


def test_include_cycle(tmp_path):
    (tmp_path / "a.cir").write_text(".include b.cir\n")
    (tmp_path / "b.cir").write_text(".include a.cir\n")
    top = tmp_path / "top.cir"
    top.write_text("t\n.include a.cir\n")
    from mechanet.netlist.parser import parse_file
    with pytest.raises(InputError) as e:
        parse_file(top)
    assert "includes itself" in e.value.message


# ------------------------------------------------------------------------- expressions

def q(x):
    return Quantity(float(x))


@pytest.mark.parametrize("text,value", [
    ("1+2*3", 7), ("(1+2)*3", 9), ("2^3^2", 512), ("2**3", 8), ("-2^2", -4), ("--3", 3),
    ("10/4", 2.5), ("sqrt(16)+abs(-2)", 6), ("min(3, 4)*max(1,2)", 6), ("pow(2,10)", 1024),
    ("floor(2.7)+ceil(2.1)", 5), ("sgn(-3)+sign(2)", 0), ("log10(1k)", 3), ("ln(e)", 1),
    ("log(1)", 0), ("atan2(1,1)*4", math.pi), ("sinh(0)+cosh(0)+tanh(0)", 1),
    ("asin(1)+acos(1)+atan(0)", math.pi / 2), ("exp(0)+sin(0)+cos(0)+tan(0)", 2),
    ("2.5k*2", 5000), ("pi", math.pi), ("a*b", 6), ("A+1", 3),
])
def test_expression_values(text, value):
    r = evaluate(parse_expr(text, L), {"a": q(2), "b": q(3)})
    assert r.value == pytest.approx(value, rel=1e-12)


def test_expression_dimensions():
    r = evaluate(parse_expr("m*2", L), {"m": Quantity(20.0, (1, 0, 0, 0, 0))})
    assert r.dim == (1, 0, 0, 0, 0)
    r = evaluate(parse_expr("sqrt(k/m)", L), {"m": Quantity(1.0, (1, 0, 0, 0, 0)),
                                               "k": Quantity(4.0, (1, 0, -2, 0, 0))})
    assert r.value == 2.0 and r.dim == (0, 0, -1, 0, 0)
    with pytest.raises(InputError) as e:
        evaluate(parse_expr("10kg + 1N", L), {})
    assert "cannot add" in e.value.message


@pytest.mark.parametrize("text,col,words", [
    ("1+", 3, "expression ends"), ("2*(3", 5, "expected ')'"), ("foo(1)", 1, "unknown function"),
    ("sqrt(1,2)", 1, "takes 1 argument"), ("1/0", 2, "division by zero"),
    ("sqrt(-1)", 1, "undefined"), ("log(0)", 1, "undefined"), ("10^400", 3, "out of range"),
    ("1 2", 3, "unexpected '2'"), ("v(a)", 1, "behavioural"), ("x+1", 1, "undefined parameter"),
    ("a # b", 3, "unexpected character"), ("", 1, "empty"), ("2g", 1, "ambiguous"),
])
def test_expression_errors(text, col, words):
    with pytest.raises(InputError) as e:
        evaluate(parse_expr(text, Loc("e", 4, 1)), {"a": q(1), "b": q(1)})
    assert e.value.loc.line == 4 and e.value.loc.col == col, str(e.value)
    assert words in e.value.message


def test_deep_nesting_is_input_error():
    with pytest.raises(InputError):
        parse_expr("(" * 500 + "1" + ")" * 500, L)
    with pytest.raises(InputError):
        parse_expr("-" * 500 + "1", L)


def test_resolver_order_cycle_and_did_you_mean():
    defs = [ParamDef("c", parse_expr("a+b", Loc("f", 3, 12)), Loc("f", 3, 8)),
            ParamDef("a", parse_expr("1", L), Loc("f", 1, 8)),
            ParamDef("b", parse_expr("a*2", L), Loc("f", 2, 8))]
    env = resolve(defs, {})
    assert env["c"].value == 3
    cyc = [ParamDef("a", parse_expr("b+1", L), Loc("f", 1, 8)),
           ParamDef("b", parse_expr("c", L), Loc("f", 2, 8)),
           ParamDef("c", parse_expr("a", L), Loc("f", 3, 8))]
    with pytest.raises(InputError) as e:
        resolve(cyc, {})
    assert e.value.message == "parameter cycle: a -> b -> c -> a"
    assert e.value.loc == Loc("f", 1, 8)
    with pytest.raises(InputError) as e:
        resolve([ParamDef("alpha", parse_expr("1", L), L),
                 ParamDef("beta", parse_expr("alpah*2", Loc("f", 2, 13)), L)], {})
    assert "undefined parameter 'alpah'" in e.value.message
    assert e.value.hint == "did you mean 'alpha'?" and e.value.loc == Loc("f", 2, 13)


class _R:
    def voltage(self, n):
        return sp.Symbol("V_" + n)

    def current(self, n):
        return sp.Symbol("I_" + n)

    def time(self):
        return sp.Symbol("t")


def test_behavioural_canonical_and_sympy():
    ex = parse_expr("v(Out, 0)*k + i(Vs)*time - v(X1.n3)^2 + sqrt(pi)", L, behavioural=True)
    text = canonical(ex, {"k": q(-2)}, lambda n, loc: n.lower(), lambda n, loc: n.upper())
    assert text == "((((v(out,0) * (-2.0)) + (i(VS) * time)) - (v(x1.n3) ^ 2.0)) + sqrt(pi))"
    e = to_sympy(text, _R())
    t, vo, v0, vx, i = sp.symbols("t V_out V_0 V_x1.n3 I_VS")
    assert sp.simplify(e - ((vo - v0) * -2 + i * t - vx ** 2 + sp.sqrt(sp.pi))) == 0
    # canonical text parses back to the same text
    assert canonical(parse_expr(text, L, True), {}, lambda n, loc: n, lambda n, loc: n) == text


def test_behavioural_errors():
    with pytest.raises(InputError) as e:
        to_sympy("k*2", _R())
    assert "undefined name 'k'" in e.value.message
    with pytest.raises(InputError):
        parse_expr("v(a b)", L, True)
    with pytest.raises(InputError):
        parse_expr("i(a,b)", L, True)
    with pytest.raises(InputError):
        parse_expr("v(a", L, True)


def test_word_items():
    deck = parse_text("t\nXm1 nut mass m=20kg\n")
    items = deck.cards[0].items
    assert isinstance(items[0], Word) and isinstance(items[2], KV)
    assert items[2].value.text == "20kg"
