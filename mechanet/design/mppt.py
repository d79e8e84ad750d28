"""Speed-driven MPPT: the paper's optimal DC voltage (section 3.2, eqs. 9-17) and the exact
ideal bridge.

The circuit: a star-connected three-phase source (phase EMFs of eq. 3,
``e_k = K_e*w*sin(theta - phi_k)``, ``phi = 0, 2*pi/3, -2*pi/3``), phase resistance ``R`` (the
winding resistance R_i; the paper writes R_ge), no inductance, a floating neutral, a six-diode
bridge of ideal diodes and a constant DC voltage ``V_dc`` that absorbs the power.

``derivation_steps()`` redoes eqs. (11)-(17) with sympy under the paper's assumption that two
diodes conduct at a time, and shows where that assumption is violated.  ``exact_optimum()``
solves the diode complementarity problem exactly at every rotor angle (all 3^3 phase states,
the consistent one kept), integrates the DC power over a period piece by piece in closed form
and maximises it over V_dc.  Power scales as E^2/R (E = K_e*w), so the optimum is a pair of
pure numbers: K_v* = V_dc*/(sqrt(3)*E) and P_max*R/E^2.
"""
from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

# -- symbols ----------------------------------------------------------------------------------
theta = sp.Symbol("theta", real=True)
Ke = sp.Symbol("K_e", positive=True)
w = sp.Symbol("omega_ge", positive=True)
R = sp.Symbol("R_i", positive=True)
Vdc = sp.Symbol("V_dc", positive=True)
Kv = sp.Symbol("K_v", positive=True)

PHASES = (0.0, 2 * math.pi / 3, -2 * math.pi / 3)  # a, b, c (eq. 3)


@dataclass
class Step:
    """One step of a derivation: a title, an explanation and the equations it produces, as
    (left side, right side) pairs; a left side is a sympy expression or a plain name."""
    title: str
    text: str
    exprs: list[tuple[object, sp.Expr]] = field(default_factory=list)


def two_diode_result() -> dict[str, sp.Expr]:
    """The paper's ideal analysis redone symbolically.  Keys: ``ea eb ec E_ab E_ab_paper
    int_E_paper int_E_ab theta_1 theta_2 theta_peak i_ab E_ab_min P_theta P_dc P_eq14 dP
    V_opt P_max K_v v_n v_c assumption_fraction assumption_fraction_opt``."""
    return dict(_two_diode())


@functools.lru_cache(maxsize=None)
def _two_diode() -> dict[str, sp.Expr]:
    E = Ke * w
    ea = E * sp.sin(theta)
    eb = E * sp.sin(theta - 2 * sp.pi / 3)
    ec = E * sp.sin(theta + 2 * sp.pi / 3)
    e_ab = sp.sqrt(3) * E * sp.sin(theta + sp.pi / 6)
    if sp.simplify(ea - eb - e_ab) != 0:  # pragma: no cover - sympy regression guard
        raise AssertionError("E_ab = e_a - e_b is not sqrt(3)*E*sin(theta + pi/6)")
    e_paper = sp.sqrt(3) * E * sp.sin(theta - sp.pi / 6)  # eq. (11) as printed
    if sp.simplify(ea - ec - e_paper) != 0:  # pragma: no cover
        raise AssertionError("eq. (11) as printed is not e_a - e_c")
    period = sp.Interval(0, sp.pi)
    peak = sp.solveset(sp.diff(e_ab, theta), theta, sp.Interval(0, sp.pi / 2))
    # E_ab is the largest of the six line EMFs between E_cb = E_ab and E_ac = E_ab.
    t1 = sp.solveset(sp.Eq(ea - eb, ec - eb), theta, period)
    t2 = sp.solveset(sp.Eq(ea - eb, ea - ec), theta, period)
    (theta_peak,), (theta_1,), (theta_2,) = tuple(peak), tuple(t1), tuple(t2)
    i_ab = (e_ab - Vdc) / (2 * R)
    e_min = sp.simplify(sp.Min(e_ab.subs(theta, theta_1), e_ab.subs(theta, theta_2)))
    p_theta = Vdc * i_ab
    # Six identical 60-degree intervals per electrical period.
    p_dc = sp.simplify(6 / (2 * sp.pi) * sp.integrate(p_theta, (theta, theta_1, theta_2)))
    p_eq14 = 3 * sp.sqrt(3) * Ke * w * Vdc / (2 * sp.pi * R) - Vdc ** 2 / (2 * R)
    if sp.simplify(p_dc - p_eq14) != 0:  # pragma: no cover
        raise AssertionError("the two-diode average is not eq. (14)")
    dp = sp.diff(p_dc, Vdc)
    (v_opt,) = tuple(sp.solveset(dp, Vdc, sp.Interval(0, sp.oo)))
    p_max = sp.simplify(p_dc.subs(Vdc, v_opt))
    (k_v,) = tuple(sp.solveset(sp.sqrt(3) * Kv * Ke * w - v_opt, Kv))
    # The floating phase c while a is at V_dc and b at 0: KCL at the neutral.
    vn = sp.Symbol("v_n", real=True)
    ia = (ea - (Vdc - vn)) / R
    ib = (eb - (0 - vn)) / R
    (vn_sol,) = tuple(sp.solveset(ia + ib, vn, sp.Reals))
    v_c = sp.simplify((vn_sol + ec).subs(ea + eb, -ec))
    v_c = sp.simplify(sp.expand_trig(v_c))
    v_c_form = Vdc / 2 + sp.Rational(3, 2) * ec
    if sp.simplify(sp.expand_trig(v_c - v_c_form)) != 0:  # pragma: no cover
        raise AssertionError("v_c != V_dc/2 + 3/2*e_c")
    # 0 <= v_c <= V_dc  <=>  |e_c| <= V_dc/3 = |K_e w sin(theta + 2 pi/3)|, e_c crossing zero at
    # the interval's centre: the assumption holds for |theta - pi/3| <= asin(V_dc/(3 K_e w)).
    frac = 6 / sp.pi * sp.asin(Vdc / (3 * Ke * w))
    # What eq. (11) and its printed interval [2*pi/3, pi] would give instead of sqrt(3)*E:
    int_paper = sp.integrate(e_paper, (theta, 2 * sp.pi / 3, sp.pi))
    int_ours = sp.integrate(e_ab, (theta, theta_1, theta_2))
    return {"ea": ea, "eb": eb, "ec": ec, "E_ab": e_ab, "E_ab_paper": e_paper,
            "int_E_paper": int_paper, "int_E_ab": int_ours, "theta_peak": theta_peak,
            "theta_1": theta_1, "theta_2": theta_2, "i_ab": i_ab, "E_ab_min": e_min,
            "P_theta": p_theta, "P_dc": p_dc, "P_eq14": p_eq14, "dP": dp, "V_opt": v_opt,
            "P_max": p_max, "K_v": k_v, "v_n": vn_sol, "v_c": v_c_form,
            "assumption_fraction": frac,
            "assumption_fraction_opt": sp.simplify(frac.subs(Vdc, v_opt))}


def exact_closed_form() -> dict[str, sp.Expr]:
    """See ``_exact_closed_form`` (computed once, then copied)."""
    return dict(_exact_closed_form())


@functools.lru_cache(maxsize=None)
def _exact_closed_form() -> dict[str, sp.Expr]:
    """The exact ideal bridge in closed form, from the two-diode solution's failure.

    In the window theta in [pi/6, pi/2] (the pair (a, b)) the exact solution is the two-diode
    one while it is consistent, |theta - pi/3| <= alpha = asin(V_dc/(3*K_e*w)); before that
    phase c is also on rail p (a, c on p, b on 0), after it on rail 0 (a on p, b, c on 0).
    Each state's DC power follows from KCL at the neutral; the 60-degree window repeats six
    times per period.  Valid for 0 <= V_dc <= 3/2*K_e*w (there the third phase's current and
    the two-diode current keep their signs; checked against the enumeration in the tests).
    Keys: ``alpha P_two P_three_p P_three_0 P_exact dP_exact x_opt K_v_opt P_max_coeff
    three_diode_fraction three_diode_fraction_opt gain_over_eq14``."""
    E = Ke * w
    ea = E * sp.sin(theta)
    eb = E * sp.sin(theta - 2 * sp.pi / 3)
    ec = E * sp.sin(theta + 2 * sp.pi / 3)
    alpha = sp.asin(Vdc / (3 * E))

    def state_power(on_p, on_0):
        emf = {"a": ea, "b": eb, "c": ec}
        rail = {**{k: Vdc for k in on_p}, **{k: 0 for k in on_0}}
        vn = sp.Rational(1, 3) * sum(rail[k] - emf[k] for k in rail)
        vn = sp.simplify(vn.subs(ea, -eb - ec))  # sum of the EMFs is zero
        return sp.simplify(Vdc * sum((emf[k] + vn - Vdc) / R for k in on_p))

    p_two = Vdc * (ea - eb - Vdc) / (2 * R)
    p3p = state_power("ac", "b")
    p30 = state_power("a", "bc")
    window = (sp.integrate(p3p, (theta, sp.pi / 6, sp.pi / 3 - alpha))
              + sp.integrate(p_two, (theta, sp.pi / 3 - alpha, sp.pi / 3 + alpha))
              + sp.integrate(p30, (theta, sp.pi / 3 + alpha, sp.pi / 2)))
    p_exact = sp.simplify(3 / sp.pi * window)
    dp = sp.simplify(sp.diff(p_exact, Vdc))
    x = sp.Symbol("x", positive=True)  # V_dc/(K_e*w)
    g = sp.simplify(dp.subs(Vdc, x * E) * R / E)
    x_opt = sp.nsolve(g, x, 0.8, prec=30)
    k_opt = x_opt / sp.sqrt(3)
    c_opt = sp.simplify(p_exact.subs(Vdc, x * E) * R / E ** 2).subs(x, x_opt)
    frac = 1 - 6 * alpha / sp.pi
    return {"alpha": alpha, "P_two": sp.simplify(p_two), "P_three_p": p3p, "P_three_0": p30,
            "P_exact": p_exact, "dP_exact": dp, "optimality": g, "x_opt": x_opt,
            "K_v_opt": k_opt.evalf(30), "P_max_coeff": sp.N(c_opt, 30),
            "three_diode_fraction": frac,
            "three_diode_fraction_opt": sp.N(frac.subs(Vdc, x_opt * E), 30),
            "gain_over_eq14": sp.N(c_opt / (sp.Rational(27, 8) / sp.pi ** 2) - 1, 30)}


def derivation_steps() -> list[Step]:
    """Eqs. (11)-(17) step by step, ending with where the two-diode assumption fails."""
    r = two_diode_result()
    x = exact_closed_form()
    S = sp.Symbol
    e_ab, P, th = S("E_ab"), S("P_dc"), theta
    kv_num = float(r["K_v"])
    pmax_c = float(sp.simplify(r["P_max"] * R / (Ke * w) ** 2))
    frac_opt = float(r["assumption_fraction_opt"])
    return [
        Step("Phase EMFs (eq. 3)",
             "E = K_e*omega_ge is the phase EMF amplitude; theta the electrical angle (eq. 10).",
             [(S(f"e_{k}"), Ke * w * sp.sin(sp.UnevaluatedExpr(theta - ph)))
              for k, ph in zip("abc", (0, 2 * sp.pi / 3, -2 * sp.pi / 3))]),
        Step("Line EMF (eq. 11, corrected)",
             "e_a - e_b simplifies to a sine of amplitude sqrt(3)*E leading e_a by pi/6. The "
             "paper prints sin(theta - pi/6), which is e_a - e_c (the opposite phase "
             "sequence), not E_ab with eq. 3's phase order.",
             [(e_ab, r["E_ab"]), (S("e_a") - S("e_c"), r["E_ab_paper"])]),
        Step("Conduction interval of the pair (a, b)",
             "The six line EMFs +-E_ab, +-E_bc, +-E_ca are E_ab shifted by multiples of pi/3. "
             "With two diodes on, the pair with the largest line EMF conducts: E_ab is the "
             "largest from E_ab = E_cb to E_ab = E_ac, 60 degrees centred on its peak (the "
             "paper's [2*pi/3, pi] is misprinted: it is not centred on the peak of either "
             "form, and integrating eq. (11) over it gives 3/2*E instead of sqrt(3)*E, which "
             "would not lead to eq. 14).",
             [(S("theta_peak"), r["theta_peak"]), (S("theta_1"), r["theta_1"]),
              (S("theta_2"), r["theta_2"]),
              (sp.Integral(e_ab, (th, S("theta_1"), S("theta_2"))), r["int_E_ab"]),
              (sp.Integral(S("E_ab_printed"), (th, 2 * sp.pi / 3, sp.pi)),
               r["int_E_paper"])]),
        Step("Current in the interval (eq. 12 with R_dc replaced by the constant V_dc)",
             "Phases a and b in series (2*R_i) between the rails. The current stays positive "
             "over the whole interval iff V_dc <= min E_ab = E_ab(theta_1) = 3/2*K_e*omega_ge; "
             "this is assumed (it holds at the optimum, V_dc = 0.827*K_e*omega_ge), so no "
             "clipping at zero is needed. Above it the current would have to be clipped at "
             "zero near the interval edges and eq. (14) would no longer be the average.",
             [(S("i_ab"), r["i_ab"]), (S("E_ab_min"), r["E_ab_min"])]),
        Step("Instantaneous DC power (eq. 13)", "", [(sp.Function("P_dc")(th), r["P_theta"])]),
        Step("Average over an electrical period (eq. 14)",
             "Six identical intervals of pi/3 per period of 2*pi: "
             "P_dc = 3/pi * integral of P_dc(theta) from theta_1 to theta_2. This is eq. (14) "
             "exactly (sympy: difference simplifies to 0).",
             [(P, r["P_dc"])]),
        Step("Derivative with respect to V_dc (eq. 15)", "", [(sp.Derivative(P, Vdc), r["dP"])]),
        Step("Optimal DC voltage (eq. 16) and the maximum power",
             f"dP_dc/dV_dc = 0; P_max = {pmax_c:.4f}*E^2/R_i.",
             [(S("V_dc_MPP"), r["V_opt"]), (S("P_max"), r["P_max"])]),
        Step("Voltage coefficient (eq. 17)",
             f"V_ref = sqrt(3)*K_v*K_e*omega_ge = V_dc_MPP gives K_v = {kv_num:.4f}.",
             [(Kv, r["K_v"])]),
        Step("Where the two-diode assumption fails",
             "While a is at V_dc and b at 0, KCL at the floating neutral fixes v_n and the "
             "open phase's terminal v_c = v_n + e_c. Its diodes stay off only while "
             "0 <= v_c <= V_dc, i.e. |e_c| <= V_dc/3; e_c runs from +E/2 to -E/2 across the "
             "interval, so the assumption is self-consistent only for |theta - pi/3| <= "
             "asin(V_dc/(3*K_e*omega_ge)). At V_dc_MPP that is "
             f"{100 * frac_opt:.1f} % of the cycle: for the other {100 * (1 - frac_opt):.1f} % "
             "a third diode is forward biased, three diodes conduct and eqs. (13)-(17) do not "
             "describe the circuit.",
             [(S("v_n"), r["v_n"]), (S("v_c"), r["v_c"]),
              (S("fraction_two_diode"), r["assumption_fraction"]),
              (sp.Function("fraction_two_diode")(S("V_dc_MPP")), r["assumption_fraction_opt"])]),
        Step("Exact ideal bridge: the three-diode states",
             "Where the two-diode solution fails the third phase joins a rail: before "
             "theta = pi/3 - alpha phase c is on rail p with a (b on 0), after pi/3 + alpha "
             "on rail 0 with b. KCL at the neutral gives v_n = 2*V_dc/3 and v_n = V_dc/3 and "
             "the DC powers below; at the switching angles they equal the two-diode power "
             "(the third current is zero there), so three diodes conduct for exactly the "
             "share of the cycle where the two-diode solution is inconsistent.",
             [(S("alpha"), x["alpha"]), (S("P_two"), x["P_two"]),
              (S("P_three_p"), x["P_three_p"]), (S("P_three_0"), x["P_three_0"]),
              (S("fraction_three_diode"), x["three_diode_fraction"])]),
        Step("Exact average DC power (replaces eq. 14, valid for V_dc <= 3/2*K_e*omega_ge)",
             "3/pi times the integral of the three pieces over the window [pi/6, pi/2]. It "
             "agrees with the numerical complementarity solution (all 3^3 phase states tried "
             "at every angle) to rounding.",
             [(S("P_dc_exact"), x["P_exact"])]),
        Step("Exact optimum (replaces eqs. 15-17)",
             "dP/dV_dc = 0 with x = V_dc/(K_e*omega_ge) is transcendental; sympy's nsolve "
             f"gives x = {float(x['x_opt']):.9f}, i.e. K_v = x/sqrt(3) and P_max below "
             f"({100 * float(x['gain_over_eq14']):.2f} % above eq. 14's maximum); three "
             f"diodes conduct {100 * float(x['three_diode_fraction_opt']):.2f} % of the cycle.",
             [(S("0"), x["optimality"]), (S("K_v_exact"), x["K_v_opt"]),
              (S("P_max_exact") * R / (Ke * w) ** 2, x["P_max_coeff"]),
              (S("fraction_three_diode_opt"), x["three_diode_fraction_opt"])]),
    ]


def _lhs_text(lhs, latex: bool) -> str:
    if isinstance(lhs, str):
        return lhs
    return sp.latex(lhs) if latex else sp.sstr(lhs)


def _tex_text(text: str) -> str:
    return text.replace("%", r"\%").replace("_", r"\_").replace("^", r"\^{}")


def format_steps(steps: list[Step], latex: bool = False) -> str:
    """Plain text (sympy's str form, with numeric values) or a LaTeX fragment."""
    out = []
    for k, st in enumerate(steps, 1):
        if latex:
            out.append(rf"\paragraph{{{k}. {_tex_text(st.title)}}}")
            if st.text:
                out.append(_tex_text(st.text))
            if st.exprs:
                out.append(r"\begin{align*}")
                rows = [f"  {_lhs_text(l, True)} &= "
                        f"{sp.latex(sp.Float(e, 12) if isinstance(e, sp.Float) else e)}"
                        for l, e in st.exprs]
                out.append(" \\\\\n".join(rows))
                out.append(r"\end{align*}")
        else:
            out.append(f"{k}. {st.title}")
            if st.text:
                out.append("   " + st.text)
            for l, e in st.exprs:
                line = f"   {_lhs_text(l, False)} = "
                if isinstance(e, sp.Float):
                    line += f"{float(e):.12g}"
                else:
                    line += sp.sstr(e)
                if not e.free_symbols and not e.is_Integer and not isinstance(e, sp.Float):
                    line += f" = {float(e):.6g}"
                out.append(line)
        out.append("")
    return "\n".join(out)


# -- exact ideal bridge -----------------------------------------------------------------------
_PHI = np.array(PHASES)
# +1: phase connected to rail p (upper diode on), -1: to rail 0 (lower diode on), 0: floating.
_STATES = [np.array(s) for s in itertools.product((1, -1, 0), repeat=3)]


def bridge_currents(th, vdc: float, E: float = 1.0, r: float = 1.0) -> np.ndarray:
    """Exact phase currents (shape (3, N), out of each terminal into the bridge) of the ideal
    bridge at electrical angles ``th``: every one of the 3^3 phase states is tried and the
    consistent one kept (upper-diode currents >= 0, lower-diode currents <= 0, floating
    terminals between the rails).  The currents are unique (a resistive network with ideal
    diodes is a strictly monotone complementarity problem); the floating neutral's voltage may
    not be when no current flows."""
    th = np.atleast_1d(np.asarray(th, dtype=float))
    e = E * np.sin(th[None, :] - _PHI[:, None])
    n = th.size
    tol_v = 1e-11 * (abs(E) + abs(vdc))
    tol_i = tol_v / r
    out = np.zeros((3, n))
    found = np.zeros(n, dtype=bool)
    for s in _STATES:
        conn = s != 0
        rail = np.where(s == 1, vdc, 0.0)[:, None]
        if conn.any():
            vn = np.mean((rail - e)[conn], axis=0)
        else:  # all floating: any neutral voltage keeping the terminals between the rails
            vn = 0.5 * vdc - 0.5 * (e.max(axis=0) + e.min(axis=0))
        i = np.where(conn[:, None], (e + vn - rail) / r, 0.0)
        u = e + vn  # terminal voltages if the phase floated
        ok = ~found
        for k in range(3):
            if s[k] == 1:
                ok &= i[k] >= -tol_i
            elif s[k] == -1:
                ok &= i[k] <= tol_i
            else:
                ok &= (u[k] >= -tol_v) & (u[k] <= vdc + tol_v)
        out[:, ok] = i[:, ok]
        found |= ok
        if found.all():
            break
    if not found.all():  # pragma: no cover - the problem always has a solution
        raise RuntimeError("no consistent diode state at theta = "
                           f"{th[~found][0]:.6g} (vdc = {vdc:g})")
    return out


def _codes(th, vdc, E, r) -> np.ndarray:
    """Conduction pattern per angle: sum_k c_k*3^k with c = 1 (to p), 2 (to 0), 0 (off)."""
    i = bridge_currents(th, vdc, E, r)
    tol = 1e-9 * (abs(E) + abs(vdc)) / r
    c = np.where(i > tol, 1, np.where(i < -tol, 2, 0))
    return c[0] + 3 * c[1] + 9 * c[2]


def _decode(code: int) -> tuple[list[int], list[int]]:
    digits = [(code // 3 ** k) % 3 for k in range(3)]
    return [k for k in range(3) if digits[k] == 1], [k for k in range(3) if digits[k] == 2]


def conduction_segments(vdc: float, E: float = 1.0, r: float = 1.0,
                        n_grid: int = 720) -> list[tuple[float, float, list[int], list[int]]]:
    """The electrical period split where the conduction pattern changes:
    ``[(theta_start, theta_end, phases_on_p, phases_on_0), ...]`` covering one period of
    2*pi starting at the first change (breakpoints located by bisection to ~1e-15 rad)."""
    two_pi = 2 * math.pi
    grid = np.linspace(0.0, two_pi, n_grid, endpoint=False)
    c = _codes(grid, vdc, E, r)
    nxt = np.roll(c, -1)
    idx = np.nonzero(c != nxt)[0]
    if idx.size == 0:
        p, n = _decode(int(c[0]))
        return [(0.0, two_pi, p, n)]
    lo = grid[idx].copy()
    hi = lo + two_pi / n_grid
    c_lo = c[idx]
    for _ in range(48):
        mid = 0.5 * (lo + hi)
        cm = _codes(mid, vdc, E, r)
        same = cm == c_lo
        lo = np.where(same, mid, lo)
        hi = np.where(same, hi, mid)
    if np.any(_codes(hi + 1e-12, vdc, E, r) != nxt[idx]):
        # two changes between neighbouring grid points: refine the grid
        return conduction_segments(vdc, E, r, 4 * n_grid)
    b = np.sort(np.mod(hi, two_pi))
    ends = np.append(b[1:], b[0] + two_pi)
    mids = 0.5 * (b + ends)
    codes = _codes(np.mod(mids, two_pi), vdc, E, r)
    segs = []
    for a, z, code in zip(b, ends, codes):
        p, n = _decode(int(code))
        segs.append((float(a), float(z), p, n))
    return segs


def _segment_energy(a: float, z: float, p: list[int], n: list[int], vdc, E, r) -> float:
    """Integral over [a, z] of the DC power vdc*sum_{k on p} i_k (closed form)."""
    if not p or not n:
        return 0.0
    conn = p + n
    frac = len(p) / len(conn)
    # sum_{k on p} i_k = (sum_k c_k e_k + |P| vdc (|P|/|C| - 1)) / r
    coef = np.zeros(3)
    coef[p] += 1.0
    coef[conn] -= frac
    int_e = E * (np.cos(a - _PHI) - np.cos(z - _PHI))  # integral of e_k
    const = len(p) * vdc * (frac - 1.0)
    return vdc * (float(coef @ int_e) + const * (z - a)) / r


def average_power(vdc: float, E: float = 1.0, r: float = 1.0) -> float:
    """Exact period-average DC power of the ideal bridge [W for V, ohm]."""
    segs = conduction_segments(vdc, E, r)
    return sum(_segment_energy(a, z, p, n, vdc, E, r) for a, z, p, n in segs) / (2 * math.pi)


def three_diode_fraction(vdc: float, E: float = 1.0, r: float = 1.0) -> float:
    """Share of the electrical period in which three diodes conduct."""
    segs = conduction_segments(vdc, E, r)
    return sum(z - a for a, z, p, n in segs if len(p) + len(n) == 3) / (2 * math.pi)


@dataclass(frozen=True)
class ExactOptimum:
    """The exact ideal bridge's maximum power point, in units free of E and R."""
    kv: float                    # K_v* = V_dc*/(sqrt(3)*E)
    vdc_over_e: float            # V_dc*/E
    p_coeff: float               # P_max*R/E^2
    three_diode_fraction: float  # at the optimum
    kv_paper: float              # 3/(2*pi)
    p_coeff_eq14: float          # eq. (14)'s maximum, 27/(8*pi^2)
    p_coeff_at_kv_paper: float   # exact power at K_v = 3/(2*pi)
    three_diode_fraction_at_kv_paper: float

    @property
    def gain_over_eq14(self) -> float:
        """Exact maximum relative to eq. (14)'s maximum, minus 1."""
        return self.p_coeff / self.p_coeff_eq14 - 1.0

    @property
    def loss_at_kv_paper(self) -> float:
        """Relative power shortfall of the exact bridge run at K_v = 3/(2*pi)."""
        return 1.0 - self.p_coeff_at_kv_paper / self.p_coeff


@functools.lru_cache(maxsize=None)
def exact_optimum() -> ExactOptimum:
    """Maximise the exact average power over V_dc (scipy's bounded Brent search)."""
    from scipy.optimize import minimize_scalar

    s3 = math.sqrt(3.0)
    res = minimize_scalar(lambda kv: -average_power(s3 * kv), bounds=(0.3, 0.7),
                          method="bounded", options={"xatol": 1e-10})
    kv = float(res.x)
    kvp = 3 / (2 * math.pi)
    return ExactOptimum(kv=kv, vdc_over_e=s3 * kv, p_coeff=float(-res.fun),
                        three_diode_fraction=three_diode_fraction(s3 * kv),
                        kv_paper=kvp, p_coeff_eq14=27 / (8 * math.pi ** 2),
                        p_coeff_at_kv_paper=average_power(s3 * kvp),
                        three_diode_fraction_at_kv_paper=three_diode_fraction(s3 * kvp))


def main_mppt(latex: bool = False, ke: float = 0.11, omega: float = 350.0,
              ri: float = 6.89) -> str:
    """The text of ``mechanet derive mppt [--latex]``: the derivation, then the exact optimum
    (with the paper's generator, Table A1, at ``omega`` rad/s as a worked example)."""
    steps = derivation_steps()
    two = two_diode_result()
    frac2 = float(two["assumption_fraction_opt"])
    opt = exact_optimum()
    E = ke * omega
    p14 = opt.p_coeff_eq14 * E ** 2 / ri
    lines = [
        f"Exact ideal bridge (three diodes conduct for {100 * opt.three_diode_fraction:.1f} % "
        "of each cycle at the optimum)",
        "   Complementarity solved at every angle (3^3 phase states, the consistent one kept), "
        "power averaged over a period in closed form between the switching angles, optimum "
        "by a bounded Brent search over V_dc.",
        f"   two-diode assumption self-consistent at eq. (16)'s V_dc: {100 * frac2:.1f} % of "
        "the cycle",
        f"   K_v* = {opt.kv:.6f}   (eq. 17: {opt.kv_paper:.6f}, "
        f"{100 * (opt.kv_paper / opt.kv - 1):+.2f} %)",
        f"   V_dc* = {opt.vdc_over_e:.6f}*K_e*omega_ge   (eq. 16: "
        f"{math.sqrt(3) * opt.kv_paper:.6f})",
        f"   P_max = {opt.p_coeff:.6f}*E^2/R_i   (eq. 14: {opt.p_coeff_eq14:.6f}; exact "
        f"maximum {100 * opt.gain_over_eq14:+.2f} %)",
        f"   exact power at K_v = 3/(2*pi): {opt.p_coeff_at_kv_paper:.6f}*E^2/R_i "
        f"({100 * opt.loss_at_kv_paper:.3f} % below the maximum; three diodes on "
        f"{100 * opt.three_diode_fraction_at_kv_paper:.1f} % of the cycle)",
        f"   paper's generator (K_e = {ke:g}, R_i = {ri:g} ohm) at {omega:g} rad/s, "
        f"E = {E:.4g} V: V_dc* = {opt.vdc_over_e * E:.4g} V, P_max = "
        f"{opt.p_coeff * E ** 2 / ri:.4g} W (eqs. 14/16: {math.sqrt(3) * opt.kv_paper * E:.4g} "
        f"V, {p14:.4g} W)",
    ]
    if latex:
        body = [r"\paragraph{" + _tex_text(lines[0]) + "}", r"\begin{itemize}"]
        body += [r"  \item " + _tex_text(l.strip()) for l in lines[1:]]
        body.append(r"\end{itemize}")
    else:
        body = lines
    head = ("Speed-driven MPPT (paper section 3.2, eqs. 9-17): ideal diodes, no L_i, constant "
            "V_dc, R_i per phase, two diodes conducting at a time")
    if latex:
        head = r"\section*{" + _tex_text(head) + "}"
    return head + "\n\n" + format_steps(steps, latex) + "\n".join(body) + "\n"
