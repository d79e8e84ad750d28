"""Internal errors (exit 3) the CLI fuzzer found, each now bad input (exit 2) with its
location, or handled: a non-finite B-source expression (the kernel wrote an undefined ``nan``),
an element with both ends on node 0 in ``reduce`` (KeyError '0'), and a node only read by a
signal input (TypeError in the structural check)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from mechanet.cli import main
from mechanet.solvers.compile import _HEADER_SCALAR, _HEADER_VECTOR, _Printer


def _deck(tmp_path: Path, text: str, name: str = "deck.cir") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _b_source(tmp_path: Path, expr: str) -> Path:
    return _deck(tmp_path, f"b\nV1 in 0 1\nR1 in x 1k\nB1 x 0 I={{{expr}}}\n.tran 1u 1m\n.end\n")


@pytest.mark.parametrize("expr, what, cause", [
    ("1/0", "not finite", "division by zero"),
    ("v(x)/0", "not finite", "division by zero"),
    ("2*v(x)/(v(x)-v(x))", "not finite", "division by zero"),
    ("log(0)", "not finite", "log(0) is infinite"),
    ("sqrt(-1)*v(x)", "not real", "sqrt(-1) is not real"),
])
def test_non_finite_b_source_expression_is_bad_input_at_the_element(tmp_path, capsys, expr,
                                                                     what, cause):
    path = _b_source(tmp_path, expr)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:4:1: error: B1: the expression {{" in err
    assert f"is {what} ({cause}" in err
    assert "internal error" not in err


def test_a_b_source_finite_for_some_inputs_still_runs(tmp_path, capsys):
    # 1/v(x) is infinite only at v(x) = 0: not refused at assembly (x settles near 0.5 V
    # here, B1 draws 1/v(x) uA)
    path = _b_source(tmp_path, "1u/(v(x)+1)")
    assert main(["check", str(path)]) == 0
    assert "error" not in capsys.readouterr().err


def _exec_module(src: str) -> dict:
    """Run generated kernel source as a module in a real file: with MECHANET_JIT on, the
    header's @njit(cache=True) needs a file its cache can be located by (as the real kernel
    modules are files in the disk cache)."""
    import tempfile

    path = Path(tempfile.mkdtemp(prefix="mechanet-kernel-test-")) / "k_test.py"
    path.write_text(src)
    ns: dict = {"__file__": str(path), "__name__": "k_test"}
    exec(compile(src, str(path), "exec"), ns)
    return ns


def _scalar_fn(expr: sp.Expr, jit: bool = False):
    x = sp.Symbol("x")
    src = _HEADER_SCALAR + "def f(x):\n    return " + _Printer({x: "x[0]"}).doprint(expr) + "\n"
    ns = _exec_module(src)
    if jit:
        import numba

        return numba.njit(ns["f"])
    return ns["f"]


SPECIAL = [(sp.nan, math.nan), (sp.oo, math.inf), (-sp.oo, -math.inf), (sp.zoo, math.nan),
           (sp.E, math.e)]


@pytest.mark.parametrize("const, value", SPECIAL)
def test_generated_code_defines_every_sympy_constant(const, value):
    x = sp.Symbol("x")
    f = _scalar_fn(const + 0 * x if const is not sp.nan else const)
    got = f(np.array([1.0]))
    assert (math.isnan(got) and math.isnan(value)) or got == value
    # Piecewise with no branch true falls to nan, also a name the module must define
    g = _scalar_fn(sp.Piecewise((x, x > 0)))
    assert math.isnan(g(np.array([-1.0])))


@pytest.mark.parametrize("const, value", SPECIAL)
def test_generated_constants_compile_with_numba(const, value):
    pytest.importorskip("numba")
    x = sp.Symbol("x")
    f = _scalar_fn(sp.Add(const, x, evaluate=False), jit=True)
    got = f(np.array([1.0]))
    want = value + 1.0
    assert (math.isnan(got) and math.isnan(want)) or got == want


def test_vector_printer_constants():
    x = sp.Symbol("x")
    src = _HEADER_SCALAR + _HEADER_VECTOR + "def f(X):\n    return " + \
        _Printer({x: "X[0]"}, vector=True).doprint(x + sp.oo) + "\n"
    ns = _exec_module(src)
    assert np.all(ns["f"](np.array([[1.0, 2.0]])) == math.inf)


GEAR = ("g\nXt in torque PULSE(0 1 0 1u 1u 10 20)\nXj1 in inertia J=0.01kg*m^2\n"
        "Xg in out gear ratio=4\nXj2 out inertia J=2.5e-3kg*m^2\nRz 0 0 1\n.tran 1m 1\n.end\n")


def test_reduce_drops_an_element_with_both_ends_on_node_0(tmp_path, capsys):
    path = _deck(tmp_path, GEAR, "g.cir")
    out = tmp_path / "red.cir"
    assert main(["reduce", str(path), "-o", str(out), "--explain"]) == 0
    cap = capsys.readouterr()
    assert f"{path}:6:1: warning: Rz: both terminals on node 0: it does nothing" in cap.err
    assert "drop Rz" in cap.out
    text = out.read_text()
    assert "Rz" not in text
    # the gear group still reduces: J = 0.01 + 4^2 * 2.5e-3 = 0.05
    assert "j=0.05" in text.lower()


def test_check_warns_about_a_shorted_passive_and_accepts_it(tmp_path, capsys):
    path = _deck(tmp_path, GEAR, "g.cir")
    assert main(["check", str(path)]) == 0
    assert f"{path}:6:1: warning: Rz: both terminals on node 0: it does nothing" in \
        capsys.readouterr().err


def test_reduce_keeps_a_shorted_element_named_in_keep(tmp_path, capsys):
    path = _deck(tmp_path, GEAR, "g.cir")
    out = tmp_path / "red.cir"
    assert main(["reduce", str(path), "-o", str(out), "--keep", "Rz"]) == 0
    assert "Rz 0 0" in out.read_text()


def test_signal_input_driven_by_nothing_is_bad_input(tmp_path, capsys):
    path = _deck(tmp_path, "b\nV1 p 0 10\nXbst p bus ref boost\nRb bus 0 10\n"
                           ".tran 1u 1m\n.end\n", "bo.cir")
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert (f"{path}:3:1: error: node 'ref' is only an input of Xbst (a signal port: ref): "
            "nothing sets its value") in err
    assert "internal error" not in err


def test_signal_input_shared_by_two_readers_names_both(tmp_path, capsys):
    path = _deck(tmp_path, "b\nV1 p 0 10\nXb1 p bus ref boost\nXb2 p bus2 ref boost\n"
                           "Rb bus 0 10\nRb2 bus2 0 10\n.tran 1u 1m\n.end\n")
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:3:1: error: node 'ref' is only an input of Xb1, Xb2" in err


def test_driven_signal_input_is_accepted(tmp_path, capsys):
    path = _deck(tmp_path, "b\nV1 p 0 10\nXbst p bus ref boost\nVr ref 0 8\nRb bus 0 10\n"
                           ".tran 1u 1m\n.end\n")
    assert main(["check", str(path)]) == 0


def test_shorted_spring_row_without_unknowns_is_no_internal_error(tmp_path, capsys):
    """A spring with both ends on one node leaves its node row a plain 0 (its two current
    terms cancel): the structural-rank check read free_symbols of an int (fuzzer, exit 3)."""
    path = _deck(tmp_path, "shorted spring\nXt a torque SIN(0 1 1)\nXj a inertia J=1\n"
                           "Xk a a spring k=1\nXb a 0 damper b=1\n.tran 1m 1\n.end\n")
    assert main(["check", str(path)]) == 0
    err = capsys.readouterr().err
    assert f"{path}:4:1: warning: Xk: both terminals on node 'a': it does nothing" in err
