"""The paper's harvester (SPEC.md section 1) end to end: the detailed model (Fig. 4,
``harvester_full.lib``) against its reduction (Fig. 5), the mechanical motion rectifier, the
energy balance and a closed-form steady state of the simplified model.

Every simulation uses the numba kernels (``jit=True``; conftest.py defaults to plain Python);
the circuits share three kernel structures (full model with a TRI position source, its
reduction, simplified model with a velocity source), so the file compiles three times.
Run with ``pytest -s`` to see the measured numbers.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import mechanet.api as mn
from mechanet.reduction.check import compare
from mechanet.reduction.rules import reduce_circuit

# -- parameters of harvester_full.lib (its defaults; Table A1 and the identified vector) ---------
LEAD = 30e-3                     # screw lead, m
N_SCREW = 2 * math.pi / LEAD     # screw shaft speed per nut speed, rad/m
ABG, AGS = 2.0, 26.0             # bevel ratio, planetary ratio
RATIO = ABG * AGS                # clutch output shaft -> generator shaft: 52
KE = KT = 0.11
RI, LI, P = 6.89, 5.85e-3, 8
JSL = 30e-6                      # screw inertia, kg m^2
# DC side (after the clutches) referred to the clutch output shaft g1 (g2 turns at -g1, g3 at
# 2*g1, ge at 52*g1), from the .lib defaults by hand: J and b grow with the square of the speed
# ratio, a Coulomb torque with the ratio.
J_DC = 20e-6 + 20e-6 + ABG**2 * (10e-6 + 5e-6) + RATIO**2 * 18.1e-6        # 0.0490424 kg m^2
B_DC = 1e-3 + 1e-3 + ABG**2 * (0.5e-3 + 1e-3) + RATIO**2 * 4.881625443912424e-6
FC_DC = 0.4e-3 + ABG * 0.246e-3                                              # 8.92e-4 N m
# The paper's identified vector (Section 2.4) read as SPEC.md says: i_dac and 1/R_ac at the screw
# shaft, i_ddc and 1/R_dc at the clutch output shaft, clutch R_oc || L_oc.
I_DAC, I_DDC, R_AC, R_DC, R_OC, L_OC = 0.95, 8.92e-4, 4.64, 47.17, 178.65, 0.053
# TRI(...) reversals: half-cosine velocity transitions of round*T (default round = 0.05)
ROUND = 0.05

JIT = True

CASES = {   # the paper's two validation cases (Fig. 8, Table 2): freq [Hz], amplitude [m], Re
    "case1": (0.65, 6e-3, 8.0),
    "case2": (0.95, 4e-3, 16.0),
}
# Stop times (two periods) that the full model can start with today.  Which values work is
# arbitrary: the start-up mode selection of harvester_full fails for about half of all tstop
# values (see test_full_model_start_does_not_depend_on_tstop).  3.0769 s is the shipped
# example's value (2 periods of 0.65 Hz less 23 us), 2/0.95 is exactly 2 periods.
TSTOP = {"case1": 3.0769, "case2": 2 / 0.95}


def bench(freq: float, amp: float, re: float, tstop: float = TSTOP["case1"],
          harvester: str = "harvester_full", hparams: str = "") -> str:
    """The paper's test bench: triangular displacement with rounded reversals, generator
    phases loaded by star resistors (star point = the generator neutral = node 0)."""
    return f"""bench {freq} Hz {amp * 1e3:g} mm {re:g} ohm
.include {harvester}.lib
Xx  nut position TRI(0 {amp!r} {freq!r})
Xh  nut a b c 0 {harvester} {hparams}
Ra  a 0 {re!r}
Rb  b 0 {re!r}
Rc  c 0 {re!r}
.tran 1m {tstop!r} uic
.end
"""


def tri_velocity(freq: float, amp: float) -> float:
    """Plateau speed V of TRI(0 amp freq): V = 2*amp/(T/2 - tau + 2*tau/pi), tau = round*T
    (the extremes stay at +/- amp with half-cosine reversals)."""
    T = 1 / freq
    tau = ROUND * T
    return 2 * amp / (T / 2 - tau + 2 * tau / math.pi)


def run(text: str):
    return mn.loads(text, jit=JIT).run()[0]


_COMPARED: dict = {}


def compared(case: str) -> dict:
    """check.compare of the full model against its default reduction, per validation case
    (cached: used by two tests)."""
    if case not in _COMPARED:
        freq, amp, re = CASES[case]
        original = mn.parses(bench(freq, amp, re, TSTOP[case]))
        red = reduce_circuit(original)
        # two periods simulated, compared over the second one (from t_from = 1 period: the
        # first contains the spin-up of the DC side from rest)
        _COMPARED[case] = {c.label: c for c in compare(original, red.circuit, jit=JIT,
                                                       t_from=1 / freq)}
    return _COMPARED[case]


def clutch_timeline(res, name: str) -> list[tuple[float, bool]]:
    """(time, engaged) at t = 0 and at every mode change of clutch ``name``."""
    out = [(0.0, False)]
    for e in res.events:
        if e.element.lower() == name.lower():
            out.append((float(e.time), e.after == "on"))
    return out


def engaged_at(timeline, t: float) -> bool:
    state = False
    for te, on in timeline:
        if te <= t:
            state = on
    return state


@pytest.fixture(scope="module")
def bench1():
    """Full model, validation case 1 (0.65 Hz, 6 mm, 8 ohm), two periods."""
    return run(bench(*CASES["case1"]))


# -- 1. full vs reduced -----------------------------------------------------------------------------

def _lumped(red, origin: set[str], param: str):
    hits = [lp for lp in red.lumped if set(lp.origin) == origin and lp.param == param]
    assert len(hits) == 1, [(lp.element, lp.param, lp.origin) for lp in red.lumped]
    return hits[0]


def test_reduction_gives_the_identified_vector():
    red = reduce_circuit(mn.parses(bench(*CASES["case1"])))
    # 1e-9 relative: the .lib defaults were chosen so that the exact reduction gives the printed
    # vector; what is left is floating-point rounding of the symbolic formulas (~1e-16).
    rel = 1e-9
    fc_s = _lumped(red, {"Xh.Xgr_c", "Xh.Xsl_c"}, "fc")
    b_s = _lumped(red, {"Xh.Xgr_b", "Xh.Xn_b", "Xh.Xsl_b"}, "b")
    fc_g = _lumped(red, {"Xh.Xmmr_c", "Xh.Xgs_c"}, "fc")
    b_g = _lumped(red, {"Xh.Xbg1_b", "Xh.Xbg2_b", "Xh.Xbg3_b", "Xh.Xgs_b", "Xh.Xge_b"}, "b")
    gen = [lp for lp in red.lumped if lp.param == "ratio"
           and red.circuit.elements[lp.element].nodes[:2] == ("xh.g1", "xh.ge")]
    assert fc_s.value == pytest.approx(I_DAC, rel=rel)
    assert b_s.value == pytest.approx(1 / R_AC, rel=rel)
    assert fc_g.value == pytest.approx(I_DDC, rel=rel)
    assert b_g.value == pytest.approx(1 / R_DC, rel=rel)
    assert len(gen) == 1 and gen[0].value == pytest.approx(RATIO, rel=rel)
    # where they sit: AC side on the screw shaft, DC side on the clutch output shaft
    c = red.circuit
    assert c.elements[fc_s.element].nodes[0] == "xh.s"
    assert c.elements[b_s.element].nodes[0] == "xh.s"
    assert c.elements[fc_g.element].nodes[0] == "xh.g1"
    assert c.elements[b_g.element].nodes[0] == "xh.g1"
    # the clutch R_oc || L_oc are kept unchanged in both branches
    for k, b in (("Xh.Xoc1_k", "Xh.Xoc1_b"), ("Xh.Xoc2_k", "Xh.Xoc2_b")):
        assert c.elements[k].params["k"] == pytest.approx(1 / L_OC, rel=rel)
        assert c.elements[b].params["b"] == pytest.approx(1 / R_OC, rel=rel)
    # the DC-side inertia is the generator's times 52^2 plus the gears (J_DC by hand)
    j_g = _lumped(red, {"Xh.Xbg1_j", "Xh.Xbg2_j", "Xh.Xbg3_j", "Xh.Xgs_j", "Xh.Xge_j"}, "j")
    assert j_g.value == pytest.approx(J_DC, rel=rel)
    # the nut mass and screw inertia (0.098 % of it) are dropped at the default 1 % share,
    # below the 1 % level at which the reduction warns
    assert [d for d, _ in red.dropped] == ["Xh.Xj_s"]
    assert red.dropped[0][1] == pytest.approx((0.8 / N_SCREW**2 + JSL) / J_DC, rel=rel)
    assert red.warnings == []


@pytest.mark.parametrize("case", sorted(CASES))
def test_full_vs_reduced(case):
    freq, amp, re = CASES[case]
    cmp = compared(case)
    force, volt = cmp["force"], cmp["phase voltage"]
    print(f"\n{case}: {freq} Hz, {amp * 1e3:g} mm, {re:g} ohm: full model RMS force "
          f"{force.rms_original:.2f} N, RMS phase voltage {volt.rms_original:.4f} V; "
          f"force NRMSE {100 * force.nrmse:.4f} %, RMS diff {100 * force.rms_difference:+.4f} %; "
          f"phase voltage NRMSE {100 * volt.nrmse:.4f} %, RMS diff "
          f"{100 * volt.rms_difference:+.4f} %")
    # the paper's acceptance levels for the simplified model: force NRMSE <= 3 %, phase voltage
    # RMS within 1 % (the reduction is exact except for the dropped 0.1 % inertia, so the
    # measured differences are far smaller)
    assert force.nrmse <= 0.03
    assert abs(volt.rms_difference) <= 0.01
    assert force.rms_original > 0 and volt.rms_original > 0


@pytest.mark.parametrize("tstop", [2.0, 3.0])
def test_full_model_start_does_not_depend_on_tstop(tstop):
    """The bench run of case 1 must start whatever its stop time (here 2 s and 3 s).  (It once
    failed at t = 1e-10*tstop for about half of all stop times: both DC-side Coulomb frictions
    stuck on one gear train are a redundant pair; stuck friction now creeps, decision 004.)"""
    res = run(bench(*CASES["case1"], tstop=tstop))
    assert res.t[-1] == pytest.approx(tstop)


# -- 2. a large dropped inertia ----------------------------------------------------------------------

def test_large_dropped_nut_mass_warns_and_shows():
    freq, amp, re = CASES["case1"]
    share = 0.10
    # nut mass whose reflected inertia (with the screw's) is 10 % of J_DC:
    # (mn*(lead/(2 pi))^2 + jsl) / J_DC = 0.10  ->  mn = 213.8 kg
    mn_big = (share * J_DC - JSL) * N_SCREW**2
    original = mn.parses(bench(freq, amp, re, hparams=f"mn={mn_big!r}"))
    red = reduce_circuit(original, inertia_share=0.2)
    assert [d for d, _ in red.dropped] == ["Xh.Xj_s"]
    assert red.dropped[0][1] == pytest.approx(share, rel=1e-9)
    assert red.warnings, "dropping 10 % of the dominant inertia must warn"
    assert any("Xh.Xj_s" in w and "10 %" in w for w in red.warnings), red.warnings

    cmp = {c.label: c for c in compare(original, red.circuit, jit=JIT, t_from=1 / freq)}
    force, volt = cmp["force"], cmp["phase voltage"]
    # Expected: the nut is driven by the position source, so the dropped mass does not change the
    # motion anywhere; the force differs by exactly m_eq*a(t), m_eq = J_s*(2 pi/lead)^2 = 215 kg
    # (nut plus screw inertia referred to the nut).  a(t) is 0 on the plateaus and
    # V*pi/tau*sin(...) in the two reversals of tau = 0.05*T per period, so over one whole period
    # rms(a) = V*pi/tau*sqrt(tau/T) = a_pk*sqrt(0.05).  NRMSE = m_eq*rms(a)/rms(F).
    V = tri_velocity(freq, amp)
    tau = ROUND / freq
    a_rms = V * math.pi / tau * math.sqrt(ROUND)
    m_eq = share * J_DC * N_SCREW**2
    expected = m_eq * a_rms / force.rms_original
    print(f"\nnut mass {mn_big:.1f} kg (m_eq {m_eq:.1f} kg, share {100 * share:g} %): force NRMSE "
          f"{100 * force.nrmse:.3f} % (expected m_eq*rms(a)/rms(F) = {100 * expected:.3f} %), "
          f"phase voltage NRMSE {100 * volt.nrmse:.4f} %; warning: {red.warnings[0]}")
    # 3 % relative: the other full-vs-reduced differences y are <= 0.02 % of the RMS force at
    # the default mass (test_full_vs_reduced: 0.016 %, itself mostly its own 2.1 kg m*a), and
    # |rms(m*a + y) - rms(m*a)| <= rms(y), i.e. <= 1.2 % of the expected 1.68 %.
    assert force.nrmse == pytest.approx(expected, rel=0.03)
    # physics: the force error is a reversal effect of ~1.7 %, NOT above 3 %: with a position
    # source the dropped mass only adds m*a, and a is nonzero during 10 % of the time.
    assert 0.01 < force.nrmse < 0.03
    # clearly larger than with the default mass (m_eq 2.1 kg: ~100x smaller m*a)
    default = compared("case1")["force"]
    assert force.nrmse > 20 * default.nrmse
    # the generator side does not see the nut mass: phase voltage unchanged (< 0.1 %)
    assert volt.nrmse < 1e-3


# -- 3. the mechanical motion rectifier ------------------------------------------------------------

def test_mmr_unidirectional_four_humps(bench1):
    res = bench1
    freq = CASES["case1"][0]
    T = 1 / freq
    w = res["w(Xh.ge)"]
    # generator speed never negative (tolerance 1e-6 of the peak: solver tolerance level)
    assert w.min() >= -1e-6 * w.max()
    # the generator turns at 52x the clutch output shaft (rigid gear train)
    np.testing.assert_allclose(w, RATIO * res["w(Xh.g1)"], rtol=1e-9, atol=1e-9 * w.max())
    # Four humps over the two periods: interior local maxima (the largest value within +/- T/8)
    # above 50 % of the maximum, on a uniform 1 ms grid.  (The run starts on a plateau and
    # stops on one: the spin-up from rest is the first hump; the rise after the last reversal
    # is cut by the end of the run and has no interior maximum.)
    tg = np.arange(0.0, res.t[-1], 1e-3)
    wg = np.interp(tg, res.t, w)
    k = int(T / 8 / 1e-3)
    peaks = [i for i in range(k, len(wg) - k)
             if wg[i] == wg[i - k:i + k + 1].max() and wg[i] > 0.5 * wg.max()]
    assert len(peaks) == 4, tg[peaks]
    # one hump per half period: peak j lies between the reversals j-1 and j (at T/4 + j*T/2).
    # (Not at the reversal itself: at 8 ohm the clutch spring-inertia mode is slightly
    # underdamped, the output overshoots the plateau speed by ~0.6 % about 0.4 s after the
    # handover and then settles.)
    reversals = T / 4 + np.arange(4) * T / 2
    bounds = np.concatenate([[0.0], reversals])
    for j, i in enumerate(peaks):
        assert bounds[j] < tg[i] < bounds[j + 1], (j, tg[i])
    # Each reversal makes a dip below 50 % of the maximum shortly after it (the handover to
    # the other clutch), followed by a rise of more than 50 % of the maximum: four dips,
    # four rises in the two periods.
    dips = []
    for tr in reversals:
        m = (tg > tr) & (tg < tr + T / 4)
        i = np.flatnonzero(m)[np.argmin(wg[m])]
        dips.append(i)
        assert wg[i] < 0.5 * wg.max()
        after = wg[i:i + int(T / 2 / 1e-3)]
        assert after.max() - wg[i] > 0.5 * wg.max()
    print(f"\nhumps of w(Xh.ge) peak at t = {np.round(tg[peaks], 3)} s "
          f"({np.round(wg[peaks], 1)} rad/s); dips at t = {np.round(tg[dips], 3)} s "
          f"({np.round(wg[dips], 1)} rad/s); max {wg.max():.1f} rad/s")


def test_mmr_handover_at_the_bench_load(bench1):
    """At 8 ohm the DC side never freewheels: the clutch spring (k_oc = 18.9 N m/rad) carries
    T_c ~ 8.6 N m at the end of a plateau, a wind-up of 0.46 rad; during the 77 ms reversal it
    can unwind by at most about (w_g1 - w_s)*t ~ 6.8 rad/s * 0.06 s before the screw turns
    backwards as fast as the output (where the other clutch engages), so the loaded clutch stays
    locked until after the other one has engaged."""
    res = bench1
    tl1 = clutch_timeline(res, "Xh.Xoc1")
    tl2 = clutch_timeline(res, "Xh.Xoc2")
    times = sorted({t for t, _ in tl1 + tl2 if t > 0})
    for t in times:
        assert engaged_at(tl1, t) or engaged_at(tl2, t), f"both clutches off at {t:.4f} s"
    k = 18.867924528301888
    t_end_plateau = 0.25 / CASES["case1"][0] - ROUND / CASES["case1"][0] / 2
    tc = np.interp(t_end_plateau, res.t, res["T(Xh.Xoc1)"])
    print(f"\n8 ohm: clutch 1 torque at the end of the first plateau {tc:.2f} N m "
          f"(wind-up {tc / k:.3f} rad); clutch events "
          f"{[(round(t, 4), on) for t, on in tl1[1:]]} / {[(round(t, 4), on) for t, on in tl2[1:]]}")
    assert tc / k > 0.3


def test_mmr_freewheel_decay_matches_dc_losses():
    """With a lighter load (200 ohm) the clutch springs unwind before the reverse clutch
    engages: both clutches are off and the DC side coasts on its own losses,
    J_dc*dw_g1/dt = -(b_dc*w_g1 + fc_dc + 52*T_e)."""
    freq, amp = CASES["case1"][:2]
    res = run(bench(freq, amp, 200.0))
    tl1 = clutch_timeline(res, "Xh.Xoc1")
    tl2 = clutch_timeline(res, "Xh.Xoc2")
    times = sorted({t for t, _ in tl1 + tl2} | {float(res.t[-1])})
    intervals = [(a, b) for a, b in zip(times, times[1:])
                 if a > 0 and b - a > 5e-3
                 and not engaged_at(tl1, 0.5 * (a + b)) and not engaged_at(tl2, 0.5 * (a + b))]
    T = 1 / freq
    reversals = T / 4 + np.arange(4) * T / 2
    # a freewheeling interval at every one of the four reversals
    for tr in reversals:
        assert any(a - 0.05 * T < tr < b + 0.05 * T for a, b in intervals), (tr, intervals)
    t, w = res.t, res["w(Xh.g1)"]
    te = res["te(Xh.Xgen)"]
    tmax = max(np.abs(res["T(Xh.Xoc1)"]).max(), np.abs(res["T(Xh.Xoc2)"]).max())
    lines = []
    for a, b in intervals:
        m = (t > a + 1e-7) & (t < b - 1e-7)
        tt, ww, ee = t[m], w[m], te[m]
        # disengaged: no torque through either clutch (1e-9 of the peak: solver zero)
        assert np.abs(res["T(Xh.Xoc1)"][m]).max() <= 1e-9 * tmax
        assert np.abs(res["T(Xh.Xoc2)"][m]).max() <= 1e-9 * tmax
        assert ww.min() > 0
        drop_sim = ww[-1] - ww[0]
        el = np.trapezoid(RATIO * ee, tt) / J_DC
        mech = np.trapezoid(B_DC * ww + FC_DC, tt) / J_DC
        drop_eq = -(el + mech)
        lines.append(f"[{a:.4f}, {b:.4f}] s: w_g1 {ww[0]:.4f} -> {ww[-1]:.4f} rad/s, drop "
                     f"{drop_sim:.5f} simulated vs {drop_eq:.5f} from the equation (electrical "
                     f"{-el:.5f}, mechanical {-mech:.5f})")
        # 1 % of the drop: trapezoidal integration on the solver's own steps (~20 us, against
        # a J_dc/(b_dc + b_el) ~ 0.2 s decay time constant) and its reltol 1e-4 on w
        # (~3e-4 rad/s against drops of 0.19-1.7 rad/s) are far below that
        assert drop_sim < 0
        assert drop_eq == pytest.approx(drop_sim, rel=0.01)
        # the electrical torque is a large part of the loss (a real test of the 52*T_e term)
        assert el > 0.5 * mech
    print("\n200 ohm freewheeling intervals:\n  " + "\n  ".join(lines))


# -- 4. energy balance ----------------------------------------------------------------------------

def test_energy_balance_full(bench1):
    res = bench1
    rep = res.energy
    print(f"\nenergy balance, case 1 full model, two periods:\n{rep.table()}")
    # 0.5 %: the acceptance level asked for the harvester (measured ~1e-6)
    assert rep.relative_error <= 0.005
    circuit = mn.parses(bench(*CASES["case1"]))
    terms = {}
    for term in rep.terms:
        terms.setdefault(term.element.lower(), []).append(term)
    # a separate term for every element, of the right kind
    expect = {"position": {"supply"}, "coulomb": {"loss"}, "damper": {"loss"},
              "resistor": {"loss"}, "mass": {"store"}, "inertia": {"store"},
              "spring": {"store"}, "pmsg": {"loss", "store"}}
    for el in circuit.elements.values():
        if el.kind not in expect:
            continue
        kinds = {tm.kind for tm in terms.get(el.name.lower(), [])}
        assert expect[el.kind] <= kinds, (el.name, el.kind, kinds)
    n_fric = sum(el.kind == "coulomb" for el in circuit.elements.values())
    n_damp = sum(el.kind == "damper" for el in circuit.elements.values())
    assert (n_fric, n_damp) == (4, 10)

    def term(name, kind, label=None):
        hits = [tm for tm in terms[name.lower()] if tm.kind == kind
                and (label is None or tm.label == label)]
        assert len(hits) == 1
        return hits[0].joules

    # Some terms recomputed from their physics (F*v, Ri*sum(i^2), b*w^2, fc*|w|, v^2/Re) and the
    # simulated waveforms: this checks each component's declared power.  The report integrates
    # those powers with the trapezoid rule on the same solver steps, so the two agree up to
    # floating-point rounding (measured < 1e-9): 1e-6 relative.
    t = res.t
    re = CASES["case1"][2]
    checks = [
        ("Xx", "supply", None, np.trapezoid(res["F(Xx)"] * res["vel(nut)"], t)),
        ("Xh.Xgen", "loss", "loss",
         RI * np.trapezoid(sum(res[f"i{ph}(Xh.Xgen)"]**2 for ph in "abc"), t)),
        ("Xh.Xsl_b", "loss", None, 0.20183888158759475 * np.trapezoid(res["w(Xh.s)"]**2, t)),
        ("Xh.Xsl_c", "loss", None,
         0.7590140682897255 * np.trapezoid(np.abs(res["w(Xh.s)"]), t)),
    ] + [(f"R{ph}", "loss", None, np.trapezoid(res[f"v({ph})"]**2 / re, t)) for ph in "abc"]
    for name, kind, label, value in checks:
        got = term(name, kind, label)
        print(f"  {name} {kind}: report {got:.6f} J, from the waveforms {value:.6f} J "
              f"({100 * (got / value - 1):+.5f} %)")
        assert got == pytest.approx(value, rel=1e-6)
    # Ke = Kt: the conversion is lossless
    assert abs(term("Xh.Xgen", "loss", "conversion")) <= 1e-9 * rep.supplied


# -- 5. closed-form steady state of the simplified model -------------------------------------------

def test_simplified_steady_state_closed_form():
    v, re = 0.02, 8.0     # nut speed 20 mm/s (ramped in 0.2 s), 8 ohm star load
    text = f"""simplified model at constant nut speed
.include harvester_simplified.lib
Xx  nut velocity PWL(0 0 0.2 {v!r})
Xh  nut a b c 0 harvester_simplified
Ra  a 0 {re!r}
Rb  b 0 {re!r}
Rc  c 0 {re!r}
.tran 1m 2.5 uic
.end
"""
    res = run(text)
    # closed form: clutch 1 engaged with a constant spring torque, so g1 turns at the screw speed
    ws = N_SCREW * v
    wg = RATIO * ws
    E = KE * wg
    Z = math.hypot(RI + re, P * wg * LI)
    I = E / Z
    V = re * I
    cos_phi = (RI + re) / Z
    Te = 1.5 * KT * I * cos_phi        # constant for a balanced three-phase load
    Tc = (1 / R_DC) * ws + I_DDC + RATIO * Te          # clutch torque (DC side)
    Ts = (1 / R_AC) * ws + I_DAC + Tc                  # screw torque (AC side + clutch)
    F = N_SCREW * Ts
    # measure over whole electrical periods at the end: the 3 Hz clutch mode (overdamped at
    # 8 ohm; slowest time constant b/k ~ 0.13 s) is gone after 2 s
    fe = P * wg / (2 * math.pi)
    n = int(0.5 * fe)
    t1 = res.t[-1]
    m = res.t >= t1 - n / fe
    t = res.t[m]
    span = t[-1] - t[0]
    va = res["v(a)"][m]
    V_sim = math.sqrt(2 * np.trapezoid(va**2, t) / span)
    F_sim = np.trapezoid(res["F(Xx)"][m], t) / span
    print(f"\nsteady state at {v * 1e3:g} mm/s, {re:g} ohm: w_s {ws:.4f} rad/s, w_g {wg:.3f} rad/s, "
          f"f_e {fe:.2f} Hz, T_e {Te:.5f} N m, clutch torque {Tc:.4f} N m; force {F_sim:.3f} N "
          f"simulated vs {F:.3f} N closed form ({100 * (F_sim / F - 1):+.4f} %); phase voltage "
          f"amplitude {V_sim:.5f} V vs {V:.5f} V ({100 * (V_sim / V - 1):+.4f} %)")
    # 1 %: the closed form is exact for this steady state; what is left is the solver's reltol
    # (1e-4) and the start-up transient (decayed by exp(-2 s / 0.13 s))
    assert F_sim == pytest.approx(F, rel=0.01)
    assert V_sim == pytest.approx(V, rel=0.01)
    # the force is constant (no torque ripple with a balanced load): within 0.1 % of its mean
    assert np.ptp(res["F(Xx)"][m]) <= 1e-3 * F
    np.testing.assert_allclose(res["w(Xh.g1)"][m], ws, rtol=1e-4)
    np.testing.assert_allclose(res["w(Xh.ge)"][m], wg, rtol=1e-4)
    assert np.interp(t1, res.t, res["T(Xh.Xoc1)"]) == pytest.approx(Tc, rel=0.01)
