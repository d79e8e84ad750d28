"""Speed-driven MPPT (paper section 3.2, eqs. 9-17): the symbolic two-diode derivation, the exact
ideal bridge, and a mechanet simulation of the ideal circuit that locates the true optimum.

The reference for the simulation is an exact solution written here, independently of
mechanet.design: at every angle the floating neutral's voltage v_n solves the scalar monotone
equation sum_k i_k(v_n) = 0 with i_k = (max(u_k - V, 0) + min(u_k, 0))/R, u_k = e_k + v_n (an
ideal-diode phase is blocked while its open terminal voltage u_k lies between the rails); the
function is piecewise linear, so its root is exact.  (mechanet.design enumerates the 3^3 diode
states instead and integrates in closed form: two different methods.)
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy.optimize import minimize_scalar

import mechanet.api as mn
from mechanet.design import mppt

KE, W, RI, POLES = 0.11, 350.0, 6.89, 8       # Table A1's generator at 350 rad/s
E = KE * W                                      # phase EMF amplitude, 38.5 V
PERIOD = 2 * math.pi / (POLES * W)              # electrical period, 445.6 Hz
S3 = math.sqrt(3.0)
PHI = np.array([0.0, 2 * math.pi / 3, -2 * math.pi / 3])


# -- the test's own exact solver --------------------------------------------------------------
def exact_currents(th, vdc, e_amp=E, r=RI):
    """Phase currents (3, N) out of the terminals of a star source into an ideal bridge."""
    th = np.atleast_1d(np.asarray(th, dtype=float))
    e = e_amp * np.sin(th[None, :] - PHI[:, None])                     # (3, N)

    def current(vn):                                                   # vn: (M, N)
        u = e[:, None, :] + vn[None, :, :]
        return (np.maximum(u - vdc, 0.0) + np.minimum(u, 0.0)) / r     # (3, M, N)

    bp = np.sort(np.concatenate([-e, vdc - e]), axis=0)                # (6, N) breakpoints
    g = current(bp).sum(axis=0)                                        # nondecreasing in vn
    j = np.argmax(g >= 0.0, axis=0)                                    # first bp with g >= 0
    j = np.maximum(j, 1)
    cols = np.arange(th.size)
    v0, v1, g0, g1 = bp[j - 1, cols], bp[j, cols], g[j - 1, cols], g[j, cols]
    span = np.where(g1 > g0, g1 - g0, 1.0)
    vn = np.where(g1 > g0, v0 - g0 * (v1 - v0) / span, v1)             # linear between bps
    return current(vn[None, :])[:, 0, :]


def pattern(th, vdc, e_amp=E, r=RI):
    """Which diodes conduct at each angle, as an integer (base-3 digit per phase)."""
    i = exact_currents(th, vdc, e_amp, r)
    tol = 1e-10 * (e_amp + vdc) / r
    digit = np.where(i > tol, 1, np.where(i < -tol, 2, 0))
    return digit[0] + 3 * digit[1] + 9 * digit[2]


def switching_angles(vdc, e_amp=E, r=RI, n=2048):
    """Angles in [0, 2*pi) where the conduction pattern changes, bisected to ~1e-16 rad."""
    th = np.arange(n + 1) * (2 * math.pi / n)
    code = pattern(th, vdc, e_amp, r)
    k = np.nonzero(code[:-1] != code[1:])[0]
    lo, hi, c_lo = th[k].copy(), th[k + 1].copy(), code[k]
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        same = pattern(mid, vdc, e_amp, r) == c_lo
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    return np.sort(np.mod(0.5 * (lo + hi), 2 * math.pi))


def segments(vdc, e_amp=E, r=RI):
    """(start, end) of the intervals between switching angles, covering one period."""
    b = switching_angles(vdc, e_amp, r)
    if b.size == 0:
        b = np.linspace(0, 2 * math.pi, 13)[:-1]
    return np.stack([b, np.append(b[1:], b[0] + 2 * math.pi)], axis=1)


GL_X, GL_W = np.polynomial.legendre.leggauss(12)


def exact_power(vdc, e_amp=E, r=RI):
    """Period-average power into V_dc: 12-point Gauss-Legendre on every interval between
    switching angles, where the integrand is a smooth sinusoid (rounding-level accuracy)."""
    seg = segments(vdc, e_amp, r)
    half = 0.5 * (seg[:, 1] - seg[:, 0])
    th = (0.5 * (seg[:, 0] + seg[:, 1]))[:, None] + half[:, None] * GL_X[None, :]
    i = exact_currents(np.mod(th.ravel(), 2 * math.pi), vdc, e_amp, r)
    p = (vdc * np.maximum(i, 0.0).sum(axis=0)).reshape(th.shape)
    return float(np.sum(half[:, None] * GL_W[None, :] * p) / (2 * math.pi))


def three_diode_share(vdc):
    """Share of the period with three diodes on."""
    seg = segments(vdc, 1.0, 1.0)
    mid = np.mod(0.5 * (seg[:, 0] + seg[:, 1]), 2 * math.pi)
    i = exact_currents(mid, vdc, 1.0, 1.0)
    three = np.all(np.abs(i) > 1e-10 * (1.0 + vdc), axis=0)
    return float(np.sum((seg[:, 1] - seg[:, 0])[three]) / (2 * math.pi))


def exact_optimum_here():
    res = minimize_scalar(lambda kv: -exact_power(S3 * kv, 1.0, 1.0), bounds=(0.3, 0.7),
                          method="bounded", options={"xatol": 1e-10})
    return float(res.x), float(-res.fun)


@pytest.fixture(scope="module")
def reference():
    kv, c = exact_optimum_here()
    return {"kv": kv, "c": c, "frac": three_diode_share(S3 * kv)}


# -- 1. the paper's derivation, symbolically --------------------------------------------------
def test_two_diode_derivation_symbolic():
    r = mppt.two_diode_result()
    Ke, w, R, V, th = mppt.Ke, mppt.w, mppt.R, mppt.Vdc, mppt.theta
    assert sp.simplify(r["K_v"] - 3 / (2 * sp.pi)) == 0                # exactly 3/(2 pi)
    assert abs(float(r["K_v"]) - 0.4775) < 5e-5
    eq14 = 3 * sp.sqrt(3) * Ke * w * V / (2 * sp.pi * R) - V ** 2 / (2 * R)
    assert sp.simplify(r["P_dc"] - eq14) == 0
    assert sp.simplify(r["V_opt"] - 3 * sp.sqrt(3) / (2 * sp.pi) * Ke * w) == 0
    assert sp.simplify(r["P_max"] - sp.Rational(27, 8) * (Ke * w) ** 2 / (sp.pi ** 2 * R)) == 0
    # eq. (11) corrected: E_ab = sqrt(3) K_e w sin(theta + pi/6), conducting on [pi/6, pi/2]
    assert sp.simplify(r["ea"] - r["eb"] - sp.sqrt(3) * Ke * w * sp.sin(th + sp.pi / 6)) == 0
    assert (r["theta_1"], r["theta_peak"], r["theta_2"]) == (sp.pi / 6, sp.pi / 3, sp.pi / 2)
    assert sp.simplify(r["E_ab_min"] - sp.Rational(3, 2) * Ke * w) == 0  # no clipping below
    # the two-diode solution is self-consistent for 6/pi*asin(sqrt(3)/(2 pi)) of the cycle
    assert sp.simplify(r["assumption_fraction_opt"]
                       - 6 / sp.pi * sp.asin(sp.sqrt(3) / (2 * sp.pi))) == 0
    assert abs(float(r["assumption_fraction_opt"]) - 0.533387) < 1e-6


def test_two_diode_formula_matches_bridge_only_where_two_diodes_conduct():
    """Numerically: where the exact solution has two diodes on, its DC current is the
    two-diode (E_ll - V)/(2R) of the conducting pair; eq. (14) is not the exact average."""
    vdc = 3 * S3 / (2 * math.pi) * E
    th = np.linspace(0, 2 * math.pi, 2001)
    i = exact_currents(th, vdc)
    e = E * np.sin(th[None, :] - PHI[:, None])
    two = np.sum(np.abs(i) > 1e-9, axis=0) == 2
    e_ll = e.max(axis=0) - e.min(axis=0)
    np.testing.assert_allclose(np.maximum(i, 0).sum(axis=0)[two],
                               (e_ll[two] - vdc) / (2 * RI), rtol=0, atol=1e-12)
    assert 0.3 < np.mean(~two) < 0.6          # a third diode conducts about half the time
    p14 = 3 * S3 * E * vdc / (2 * math.pi * RI) - vdc ** 2 / (2 * RI)
    assert exact_power(vdc) > 1.05 * p14


# -- 2. the design module's exact optimum against the test's own solver -----------------------
def test_design_exact_optimum_matches_independent_solver(reference):
    opt = mppt.exact_optimum()
    print(f"\nK_v* = {opt.kv:.9f} (here {reference['kv']:.9f}), P_max = {opt.p_coeff:.9f} E^2/R "
          f"(here {reference['c']:.9f}), three diodes {opt.three_diode_fraction:.9f} "
          f"(here {reference['frac']:.9f})")
    # Both optima come from a bounded Brent search with xatol = 1e-10 on a function that is
    # flat at the top (P to ~1e-15 -> K_v to ~1e-8); both integrals are exact between the
    # switching angles (closed form there, Gauss-Legendre here), so 1e-6 has ample margin.
    assert opt.kv == pytest.approx(reference["kv"], rel=1e-6)
    assert opt.p_coeff == pytest.approx(reference["c"], rel=1e-6)
    assert opt.three_diode_fraction == pytest.approx(reference["frac"], rel=1e-6)
    # three diodes conduct exactly where the two-diode solution is inconsistent:
    # 1 - (6/pi)*asin(V_dc/(3E)) of the cycle (mechanet.design, step 11)
    assert reference["frac"] == pytest.approx(
        1 - 6 / math.pi * math.asin(S3 * reference["kv"] / 3), rel=1e-9)
    assert opt.kv == pytest.approx(0.457, abs=5e-4)
    assert opt.p_coeff == pytest.approx(0.365, abs=5e-4)
    assert opt.p_coeff_eq14 == pytest.approx(27 / (8 * math.pi ** 2), rel=1e-15)
    assert 0.064 < opt.gain_over_eq14 < 0.068
    # the closed form derived in the design module (piecewise integration, nsolve)
    cf = mppt.exact_closed_form()
    assert float(cf["K_v_opt"]) == pytest.approx(reference["kv"], rel=1e-6)
    assert float(cf["P_max_coeff"]) == pytest.approx(reference["c"], rel=1e-6)
    assert float(cf["three_diode_fraction_opt"]) == pytest.approx(reference["frac"], rel=1e-6)
    # the closed-form average against the test's solver over the range where it holds
    x = sp.Symbol("x")
    f = sp.lambdify(x, sp.simplify((cf["P_exact"] * mppt.R / (mppt.Ke * mppt.w) ** 2).subs(
        mppt.Vdc, x * mppt.Ke * mppt.w)))
    for v in (0.1, 0.5, 0.8, 1.2, 1.5):
        assert f(v) == pytest.approx(exact_power(v, 1.0, 1.0), rel=1e-7)
    # the per-angle enumeration of the design module against the scalar solve here
    th = np.linspace(0, 2 * math.pi, 997)
    for v in (0.2, 0.79, 1.4, 2.0):
        np.testing.assert_allclose(mppt.bridge_currents(th, v), exact_currents(th, v, 1, 1),
                                   rtol=0, atol=1e-12)


def test_main_mppt_text():
    text = mppt.main_mppt(False)
    assert "K_v = 3/(2*pi) = 0.477465" in text
    assert "K_v* = 0.4571" in text and "P_max = 0.3646" in text
    assert "E_ab = sqrt(3)*K_e*omega_ge*sin(theta + pi/6)" in text
    tex = mppt.main_mppt(True)
    assert r"\begin{align*}" in tex and r"\frac{3}{2 \pi}" in tex


# -- 3. THE MUST-SHOW TEST: mechanet simulation of the ideal circuit --------------------------
NETLIST = """ideal PMSG into an ideal bridge and a constant DC voltage
.param vdc=30
Xw  shaft speed DC {w}
Xg  shaft a b c n pmsg ke={ke} kt={ke} ri={ri} li=0 p={p}
D1 a p DSW
D2 b p DSW
D3 c p DSW
D4 0 a DSW
D5 0 b DSW
D6 0 c DSW
Vdc p 0 DC {{vdc}}
* the floating neutral needs a reference while all six diodes block (structure check);
* 1e9 ohm leaks ~1e-9 of the power
Rn  n 0 1e9
.model DSW DSW(VF=0 RON=0)
.options reltol=1e-6
.end
""".format(w=W, ke=KE, ri=RI, p=POLES)


def simulated_power(kv):
    """Average power into the DC source over one electrical period.  With li = 0 the circuit
    is algebraic (the only state is the rotor angle, driven by the speed source), so the first
    period is already the periodic steady state.  The step is capped at T/500: the power is a
    piecewise sinusoid, and the trapezoid rule on the solver's own ~270 steps would
    underestimate it by 0.18 %; at T/500 the quadrature error is ~3e-5."""
    vdc = S3 * kv * E
    model = mn.loads(NETLIST, params={"vdc": vdc}, jit=False)
    res = model.tran(PERIOD, tmax=PERIOD / 500)
    t = res.t
    assert t[0] == 0.0 and t[-1] == pytest.approx(PERIOD, rel=1e-12)
    # SPICE convention: i(Vdc) flows into the + terminal, so v(p)*i(Vdc) is the absorbed power
    p_t = res["v(p)"] * res["i(vdc)"]
    p_avg = float(np.trapezoid(p_t, t) / (t[-1] - t[0]))
    e_src = next(x.joules for x in res.energy.terms if x.element == "Vdc")
    assert -e_src / (t[-1] - t[0]) == pytest.approx(p_avg, rel=1e-9)  # energy report agrees
    assert np.allclose(res["v(p)"], vdc)
    return p_avg


def test_simulated_optimum_matches_exact(reference):
    grid = np.round(np.arange(0.40, 0.5201, 0.02), 4)                  # 0.40 ... 0.52
    sim = np.array([simulated_power(k) for k in grid])
    exact = np.array([exact_power(S3 * k * E) for k in grid])
    for k, ps, pe in zip(grid, sim, exact):
        print(f"K_v = {k:.2f}: simulated {ps:.4f} W, exact {pe:.4f} W ({ps / pe - 1:+.2e})")
    # pointwise: quadrature ~3e-5 at tmax = T/500, diode events located to reltol, leakage 1e-9
    np.testing.assert_allclose(sim, exact, rtol=2e-4)
    # optimum: parabola through the best three grid points (spacing 0.02; on the exact
    # curve that recovers K_v* to 1e-4 and P_max to 2e-6, well inside the 0.5 % asked for)
    j = int(np.argmax(sim))
    assert 0 < j < len(grid) - 1
    a, b, c = np.polyfit(grid[j - 1:j + 2], sim[j - 1:j + 2], 2)
    kv_sim = -b / (2 * a)
    p_sim = c - b * b / (4 * a)
    kv_ex, p_ex = reference["kv"], reference["c"] * E ** 2 / RI
    err_kv, err_p = kv_sim / kv_ex - 1, p_sim / p_ex - 1
    # against the paper: eq. (14)'s maximum and K_v = 3/(2 pi)
    kv17 = 3 / (2 * math.pi)
    p14_max = 27 / (8 * math.pi ** 2) * E ** 2 / RI
    p_sim_17 = simulated_power(kv17)
    print(f"simulated optimum K_v = {kv_sim:.5f} (exact {kv_ex:.5f}, {100 * err_kv:+.3f} %), "
          f"P_max = {p_sim:.4f} W (exact {p_ex:.4f} W, {100 * err_p:+.4f} %)")
    print(f"eq. (17) K_v = {kv17:.5f}: simulated optimum is {100 * (kv_sim / kv17 - 1):+.2f} % "
          f"from it; eq. (14) maximum {p14_max:.4f} W: simulated maximum is "
          f"{100 * (p_sim / p14_max - 1):+.2f} % above it")
    print(f"simulated P at K_v = {kv17:.4f}: {p_sim_17:.4f} W, {100 * (1 - p_sim_17 / p_ex):.3f} "
          f"% below the true maximum (eq. 14 predicts "
          f"{3 * S3 * E * S3 * kv17 * E / (2 * math.pi * RI) - (S3 * kv17 * E) ** 2 / (2 * RI):.4f}"
          " W there)")
    assert abs(err_kv) < 5e-3
    assert abs(err_p) < 5e-3
    # distance from the paper: the optimum is 4.3 % below eq. (17)'s K_v (0.457 vs 0.4775,
    # 20x the simulation's error), the maximum 6.6 % above eq. (14)'s
    assert kv_sim / kv17 - 1 == pytest.approx(kv_ex / kv17 - 1, abs=5e-3)
    assert -0.048 < kv_sim / kv17 - 1 < -0.038
    assert 0.061 < p_sim / p14_max - 1 < 0.071
    # at K_v = 0.4775 the circuit delivers less than its true maximum (exact shortfall 0.18 %,
    # the simulation's pointwise error is < 2e-4 of that power)
    assert p_sim_17 < p_ex * (1 - 1e-3)
    assert p_sim_17 == pytest.approx(exact_power(S3 * kv17 * E), rel=2e-4)
