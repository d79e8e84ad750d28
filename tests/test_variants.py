"""Harvester variants in examples/: the reduction's lumped values against hand derivations, every
variant parses, reduces and its reduced netlist reads back, and one short simulation: without
the mechanical motion rectifier the generator reverses with the input, with it it does not.

The full simulations of the variants (energy balance, `mechanet reduce --check`) are too slow
for this file; the numbers are in the variants' report (run `mechanet run --jit FILE` and
`mechanet reduce FILE --check --jit`).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from mechanet import api
from mechanet.netlist.writer import write
from mechanet.reduction import reduce_circuit

EX = Path(__file__).resolve().parents[1] / "examples"
VARIANTS = sorted(EX.glob("variant_*.cir")) + [EX / "harvester_bench_rig.cir"]

# Lumped values are sums of a few products of the netlist's numbers, evaluated by the
# reduction through sympy (17-digit floats) and here in float64: both are exact to ~1e-16
# relative, so 1e-12 leaves four orders for the different evaluation order while a missing or
# wrongly reflected term is far above it (the smallest term of any sum below, J_bg1 in J_dc,
# is 4e-4 of its sum; ratios squared instead of |ratio| would make the two-stage i_ddc 3.3x).
REL = 1e-12


def close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=REL, abs_tol=0.0)


def prm(circuit, name: str, key: str) -> float:
    return circuit.elements[name].params[key]


def lumped_by_origin(red, *origin: str):
    """The lumped parameter that stands for exactly these original elements."""
    hits = [l for l in red.lumped if set(l.origin) == set(origin)]
    assert len(hits) == 1, (origin, [(l.element, l.origin) for l in red.lumped])
    return hits[0]


def same_formula(red, formula: sp.Expr, hand) -> bool:
    """``hand(S)`` builds the hand derivation from the reduction's own symbols, S('Xm_c.fc')."""
    symbols = {s.name: s for s in red.symbols}
    return sp.simplify(formula - hand(lambda name: symbols[name])) == 0


# --------------------------------------------------------------------------- hand derivations


def test_two_stage_gearbox_lumps_by_hand():
    """examples/variant_two_stage.cir: screw -> MMR -> bevel 2:1 -> stage 1 5:1 -> intermediate
    shaft m -> stage 2 5.2:1 -> generator.  Everything downstream of the clutches is one rigid
    group with reference g1 (the clutch output shaft): g2 = (a_bg/-a_bg) g1 = -g1,
    g3 = a_bg g1, m = a_bg a1 g1, ge = a_bg a1 a2 g1.  Upstream, nut = lead/(2 pi) * s."""
    c = api.parse(EX / "variant_two_stage.cir")
    red = reduce_circuit(c)
    a_bg, a_bg2 = prm(c, "Xbg13", "ratio"), prm(c, "Xbg23", "ratio")
    a1, a2 = prm(c, "Xs1", "ratio"), prm(c, "Xs2", "ratio")
    assert (a_bg, a_bg2, a1, a2) == (2.0, -2.0, 5.0, 5.2)
    q2 = a_bg / a_bg2                       # g2 turns at -1 x g1
    j = {n: prm(c, n, "j") for n in ("Xbg1_j", "Xbg2_j", "Xbg3_j", "Xs1_j", "Xm_j", "Xge_j")}
    b = {n: prm(c, n, "b") for n in ("Xbg1_b", "Xbg2_b", "Xbg3_b", "Xs1_b", "Xm_b", "Xge_b")}

    # DC-side inertia and damping at g1: each term times its speed ratio squared
    j_dc = (j["Xbg1_j"] + q2 ** 2 * j["Xbg2_j"] + a_bg ** 2 * (j["Xbg3_j"] + j["Xs1_j"])
            + (a_bg * a1) ** 2 * j["Xm_j"] + (a_bg * a1 * a2) ** 2 * j["Xge_j"])
    b_dc = (b["Xbg1_b"] + q2 ** 2 * b["Xbg2_b"] + a_bg ** 2 * (b["Xbg3_b"] + b["Xs1_b"])
            + (a_bg * a1) ** 2 * b["Xm_b"] + (a_bg * a1 * a2) ** 2 * b["Xge_b"])
    lj = lumped_by_origin(red, *j)
    lb = lumped_by_origin(red, *b)
    assert close(lj.value, j_dc) and close(lj.value, 0.0493304)
    assert close(lb.value, b_dc)
    assert same_formula(red, lj.formula, lambda S: (
        S("Xbg1_j.j") + (S("Xbg13.ratio") / S("Xbg23.ratio")) ** 2 * S("Xbg2_j.j")
        + S("Xbg13.ratio") ** 2 * (S("Xbg3_j.j") + S("Xs1_j.j"))
        + (S("Xbg13.ratio") * S("Xs1.ratio")) ** 2 * S("Xm_j.j")
        + (S("Xbg13.ratio") * S("Xs1.ratio") * S("Xs2.ratio")) ** 2 * S("Xge_j.j")))
    # Coulomb torques reflect with |ratio| (g3: a_bg, m: a_bg*a1), not squared; the netlist
    # splits them so that the sum is the paper's identified i_ddc = 8.92e-4 N m
    lc = lumped_by_origin(red, "Xmmr_c", "Xs1_c", "Xm_c")
    assert close(lc.value, prm(c, "Xmmr_c", "fc") + a_bg * prm(c, "Xs1_c", "fc")
                 + a_bg * a1 * prm(c, "Xm_c", "fc"))
    assert close(lc.value, 0.892e-3)
    assert same_formula(red, lc.formula, lambda S: (
        S("Xmmr_c.fc") + S("Xbg13.ratio") * S("Xs1_c.fc")
        + S("Xbg13.ratio") * S("Xs1.ratio") * S("Xm_c.fc")))
    # the collapsed chain: one gear g1 -> ge with the product of the ratios, one g1 -> g2
    ratios = {(el.nodes[0], el.nodes[1]): el.params["ratio"]
              for el in red.circuit.elements.values() if el.kind == "gear"}
    assert close(ratios[("g1", "ge")], a_bg * a1 * a2) and close(ratios[("g1", "ge")], 52.0)
    assert ratios[("g1", "g2")] == -1.0
    lr = next(l for l in red.lumped if l.param == "ratio" and l.value > 0)
    assert same_formula(red, lr.formula,
                        lambda S: S("Xbg13.ratio") * S("Xs1.ratio") * S("Xs2.ratio"))
    # every DC lump sits on g1; the interior shafts g3 and m are gone
    for l in (lj, lb, lc):
        assert red.circuit.elements[l.element].nodes[0] == "g1"
    assert "g3" not in red.circuit.nodes and "m" not in red.circuit.nodes

    # AC side at the screw shaft s: translational elements on the nut reflect with
    # (lead/2pi)^2, the rail's Coulomb force with lead/2pi
    rho = prm(c, "Xbs", "lead") / (2 * math.pi)
    fc_ac = lumped_by_origin(red, "Xgr_c", "Xsl_c")
    b_ac = lumped_by_origin(red, "Xgr_b", "Xn_b", "Xsl_b")
    assert close(fc_ac.value, prm(c, "Xsl_c", "fc") + rho * prm(c, "Xgr_c", "fc"))
    assert close(b_ac.value, prm(c, "Xsl_b", "b")
                 + rho ** 2 * (prm(c, "Xgr_b", "b") + prm(c, "Xn_b", "b")))
    assert close(fc_ac.value, 0.95) and close(1 / b_ac.value, 4.64)    # the paper's vector
    # the AC inertia (nut mass + screw) is dropped: its share of j_dc is what it is by hand
    j_ac = prm(c, "Xsl_j", "j") + rho ** 2 * prm(c, "Xn_m", "m")
    (name, share), = red.dropped
    assert close(share, j_ac / j_dc)


def test_rack_and_pinion_lumps_by_hand():
    """examples/variant_rack_pinion.cir: the rack's speed ratio is w = v/r, so an element on the
    rack reflects onto the pinion shaft with q = r: damping and mass times r^2, a Coulomb force
    times r.  Downstream: bevel 2:1 and a 108:1 gearbox, ratio 216 from g1 to the generator."""
    c = api.parse(EX / "variant_rack_pinion.cir")
    red = reduce_circuit(c)
    r = prm(c, "Xrp", "radius")
    a_bg, a_bg2, a_gs = (prm(c, "Xbg13", "ratio"), prm(c, "Xbg23", "ratio"),
                         prm(c, "Xgs", "ratio"))
    assert (r, a_bg, a_bg2, a_gs) == (0.02, 2.0, -2.0, 108.0)

    fc_p = lumped_by_origin(red, "Xgr_c", "Xp_c")
    b_p = lumped_by_origin(red, "Xgr_b", "Xrk_b", "Xp_b")
    assert close(fc_p.value, prm(c, "Xp_c", "fc") + r * prm(c, "Xgr_c", "fc"))
    assert close(fc_p.value, 0.3 + 0.02 * 40)
    assert close(b_p.value, prm(c, "Xp_b", "b")
                 + r ** 2 * (prm(c, "Xgr_b", "b") + prm(c, "Xrk_b", "b")))
    assert same_formula(red, fc_p.formula,
                        lambda S: S("Xp_c.fc") + S("Xrp.radius") * S("Xgr_c.fc"))
    assert same_formula(red, b_p.formula, lambda S: S("Xp_b.b") + S("Xrp.radius") ** 2 * (
        S("Xgr_b.b") + S("Xrk_b.b")))
    for l in (fc_p, b_p):
        assert red.circuit.elements[l.element].nodes[0] == "p"

    j = {n: prm(c, n, "j") for n in ("Xbg1_j", "Xbg2_j", "Xbg3_j", "Xgs_j", "Xge_j")}
    b = {n: prm(c, n, "b") for n in ("Xbg1_b", "Xbg2_b", "Xbg3_b", "Xgs_b", "Xge_b")}
    q2 = a_bg / a_bg2
    j_dc = (j["Xbg1_j"] + q2 ** 2 * j["Xbg2_j"] + a_bg ** 2 * (j["Xbg3_j"] + j["Xgs_j"])
            + (a_bg * a_gs) ** 2 * j["Xge_j"])
    b_dc = (b["Xbg1_b"] + q2 ** 2 * b["Xbg2_b"] + a_bg ** 2 * (b["Xbg3_b"] + b["Xgs_b"])
            + (a_bg * a_gs) ** 2 * b["Xge_b"])
    assert close(lumped_by_origin(red, *j).value, j_dc)
    assert close(lumped_by_origin(red, *b).value, b_dc)
    ratios = {(el.nodes[0], el.nodes[1]): el.params["ratio"]
              for el in red.circuit.elements.values() if el.kind == "gear"}
    assert ratios == {("g1", "g2"): -1.0, ("g1", "ge"): a_bg * a_gs}
    # DC-side Coulomb: the gearbox's on g3 reflects with |a_bg| onto g1
    lc = lumped_by_origin(red, "Xmmr_c", "Xgs_c")
    assert close(lc.value, prm(c, "Xmmr_c", "fc") + a_bg * prm(c, "Xgs_c", "fc"))
    assert close(lc.value, 1.5e-3)
    assert red.circuit.elements[lc.element].nodes == ("g1", "0")
    # the rack itself stays (one transducer between two boundary nodes)
    assert red.circuit.elements["Xrp"].params == {"radius": r}
    # rack mass + pinion inertia at p, dropped with its share of j_dc
    j_p = prm(c, "Xp_j", "j") + r ** 2 * prm(c, "Xrk_m", "m")
    (name, share), = red.dropped
    assert close(share, j_p / j_dc)


# --------------------------------------------------------------------------- every variant


@pytest.mark.parametrize("path", VARIANTS, ids=[p.name for p in VARIANTS])
def test_variant_parses_reduces_and_reads_back(path):
    c = api.parse(path)
    red = reduce_circuit(c)
    kinds = [el.kind for el in c.elements.values()]
    # sources, clutches and generators are kept as they are
    for el in c.elements.values():
        if el.kind in ("position", "angle", "clutch", "pmsg"):
            assert red.circuit.elements[el.name] is el
    assert len(red.circuit.elements) < len(kinds)
    assert red.lumped
    text = write(red.circuit)
    back = api.parses(text, name=path.stem + "_reduced.cir")
    assert list(back.elements) == list(red.circuit.elements)
    for name, el in red.circuit.elements.items():
        got = back.elements[name]
        assert (got.kind, got.nodes) == (el.kind, el.nodes)
        # the writer prints repr() of every float, which reads back exactly
        assert got.params == el.params, name
    assert [a.kind for a in back.analyses] == ["tran"]


def test_inertia_share_across_a_gear():
    """in -> 10:1 gear -> out -> spring -> k2 with J2: referred to 'in', J2 is 1e-4 * 10^2 =
    1e-2 kg m^2, ten times J1 = 1e-3: J1's share is 10 %, above the 1 % threshold, so nothing may
    be dropped.  (Shares were once computed with the ratio squared in the denominator, which
    dropped J2 as '0.1 %'.)"""
    text = """inertia share across a gear
Xw  a speed SIN(0 10 1 0 0 -90)
Xd  a in damper b=1
Xj1 in inertia j=1e-3
Xg  in out gear ratio=10
Xk  out k2 spring k=50
Xj2 k2 inertia j=1e-4
.tran 1m 1 uic
.end
"""
    red = reduce_circuit(api.parses(text))
    assert red.dropped == []


# --------------------------------------------------------------------------- simulation

DECK = """{title}
{include}
Xx  nut position TRI(0 6mm 0.65)
{harvester}
Ra  a 0 8
Rb  b 0 8
Rc  c 0 8
.tran 1m 0.5 uic
.end
"""


def test_direct_drive_generator_reverses_mmr_does_not():
    """0.5 s of the rounded triangle: the nut moves at +V = 16.2 mm/s until the first reversal
    (T/4 -/+ tau/2 = 0.346..0.423 s), then at -V.  Direct drive: the generator is rigidly
    geared to the nut, w_ge = 52*2*pi/lead * v exactly (the mechanical side is algebraic), so
    it reverses with the input.  harvester_full (MMR): clutch 2 takes over after the reversal
    and the generator keeps turning forward."""
    dd = api.load(EX / "variant_direct_drive.cir", jit=True).tran(0.5, 1e-3, uic=True)
    mmr = api.loads(DECK.format(title="harvester_full", include=".include harvester_full.lib",
                                harvester="Xh  nut a b c 0 harvester_full"),
                    jit=True).tran(0.5, 1e-3, uic=True)
    V = 2 * 6e-3 / (1 / 0.65 / 2 - 0.05 / 0.65 + 2 * 0.05 / 0.65 / math.pi)
    for res in (dd, mmr):
        t, v = res.t, res["vel(nut)"]
        # the same input: +V on the first plateau, -V after the reversal (rounding only)
        assert np.allclose(v[(t > 0.01) & (t < 0.34)], V, rtol=1e-12)
        assert np.allclose(v[t > 0.43], -V, rtol=1e-12)
        # energy balance (measured ~1e-6; the integration reltol is 1e-4)
        assert res.energy.relative_error < 1e-4

    w, v, t = dd["w(ge)"], dd["vel(nut)"], dd.t
    n = 2 * 26 * 2 * math.pi / 30e-3
    assert np.max(np.abs(w - n * v)) < 1e-9 * n * V       # rigid kinematics, to rounding
    assert np.all(w[t < 0.34][1:] > 0.99 * n * V)
    assert np.all(w[t > 0.43] < -0.99 * n * V)             # reversed with the input

    w, t = mmr["w(xh.ge)"], mmr.t
    assert np.max(w) > 150                                 # spun up to ~175 rad/s
    # ideal clutches: the generator never turns backwards (rounding: ~1e-23 rad/s seen)
    assert np.min(w) > -1e-9 * np.max(w)
    # after the spin-up it never even stops: at least 40 rad/s (~0.23 x max) is measured, the
    # bound leaves a factor 2
    assert np.all(w[t > 0.1] > 0.1 * np.max(w))
    assert w[-1] > 0
