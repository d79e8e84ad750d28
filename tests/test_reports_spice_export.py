"""SPICE export: the netlist text, and ngspice runs of exported circuits against closed forms."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mechanet.errors import InputError
from mechanet.netlist.circuit import Analysis, Circuit, Element, Waveform
from mechanet.reports.spice_export import export_spice, export_spice_netlist
from ngspice_util import have_ngspice, run_ngspice

needs_ngspice = pytest.mark.skipif(not have_ngspice(), reason="ngspice not installed")


def _tran(c: Circuit, tstop, tstep, tmax=None, uic=False):
    args = {"tstep": tstep, "tstop": tstop, "tstart": 0.0, "uic": uic}
    if tmax:
        args["tmax"] = tmax
    c.analyses.append(Analysis("tran", args))


def rc_circuit() -> Circuit:
    c = Circuit(title="RC step, hierarchical names")
    c.add(Element("V1", "vsource", ("in", "0"), waveform=Waveform("pulse", (0, 1, 0, 0, 0))))
    c.add(Element("X1.R1", "resistor", ("in", "X1.mid"), {"r": 1e3}))
    c.add(Element("X1.C1", "capacitor", ("X1.mid", "0"), {"c": 1e-6}))
    c.node_domains = {"in": "electrical", "X1.mid": "electrical"}
    _tran(c, 5e-3, 1e-5, tmax=1e-6)
    c.options = {"reltol": 1e-6}
    return c


M, K, B, F0 = 2.0, 800.0, 4.0, 10.0


def msd_circuit() -> Circuit:
    """Force step on a mass with spring and damper to the frame (all in parallel: mobility)."""
    c = Circuit(title="mass-spring-damper")
    c.add(Element("Xf", "force", ("nut", "0"), waveform=Waveform("dc", (F0,))))
    c.add(Element("Xm", "mass", ("nut",), {"m": M}))
    c.add(Element("Xk", "spring", ("nut", "0"), {"k": K}))
    c.add(Element("Xb", "damper", ("nut", "0"), {"b": B}))
    c.node_domains = {"nut": "translational"}
    _tran(c, 2.0, 1e-3, tmax=2e-5, uic=True)
    c.options = {"reltol": 1e-7, "method": "gear"}
    return c


def gear_circuit() -> Circuit:
    """Speed source -> gear 1:2 -> gear 1:3 -> inertia + damper."""
    c = Circuit(title="gear train")
    c.add(Element("Xw", "speed", ("a", "0"), waveform=Waveform("sin", (0, 10, 5))))
    c.add(Element("Xg1", "gear", ("a", "b"), {"ratio": 2.0}))
    c.add(Element("Xg2", "gear", ("b", "c"), {"ratio": 3.0}))
    c.add(Element("Xj", "inertia", ("c",), {"j": 0.01}))
    c.add(Element("Xd", "damper", ("c", "0"), {"b": 0.5}))
    c.node_domains = {"a": "rotational", "b": "rotational", "c": "rotational"}
    _tran(c, 0.6, 1e-3, tmax=1e-4)
    c.options = {"reltol": 1e-6}
    return c


# ----------------------------------------------------------------------------- text

def test_header_lists_mappings_and_ends_with_control_lines():
    text = export_spice(msd_circuit())
    lines = text.strip().splitlines()
    assert lines[0] == "* mass-spring-damper"
    assert any("mass m=2" in ln and "C_Xm" in ln for ln in lines if ln.startswith("*"))
    assert any("spring k=800" in ln and "1/k" in ln for ln in lines if ln.startswith("*"))
    assert any("damper b=4" in ln and "1/b" in ln for ln in lines if ln.startswith("*"))
    assert "I_Xf 0 nut DC 10" in lines            # current enters node nut
    assert "C_Xm nut 0 2" in lines
    assert "L_Xk nut 0 0.00125" in lines
    assert "R_Xb nut 0 0.25" in lines
    assert lines[-1] == ".end"
    assert lines[-2].startswith(".tran 0.001 2 0 2e-05 uic")
    assert ".options reltol=1e-07 method=gear" in lines


def test_sanitised_names():
    net = export_spice_netlist(rc_circuit())
    assert net.nodes["X1.mid"] == "X1_mid"
    assert net.elements["X1.R1"] == "R_X1_R1" and net.elements["V1"] == "V1"
    assert "R_X1_R1 in X1_mid 1000" in net.text
    assert "PULSE(0 1 0 5e-12 5e-12)" in net.text      # zero edges -> tiny, not TSTEP
    assert ".options reltol=1e-06" in net.text


def test_velocity_force_sources_orientation_and_current_map():
    c = Circuit(title="src")
    c.add(Element("Xv", "velocity", ("n1", "0"), waveform=Waveform("dc", (2.0,))))
    c.add(Element("Xt", "torque", ("s", "h"), waveform=Waveform("dc", (3.0,))))
    c.add(Element("R1", "resistor", ("n1", "0"), {"r": 1.0}))
    c.add(Element("H1", "ccvs", ("o", "0"), {"r": 5.0}, refs=("Xv",)))
    net = export_spice_netlist(c)
    assert "V_Xv n1 0 DC 2" in net.text
    assert "I_Xt h s DC 3" in net.text
    assert net.currents["Xv"] == ("V_Xv", -1.0)
    assert "H1 o 0 V_Xv -5" in net.text        # F(Xv) = -i(V_Xv)


def test_transducer_ratios():
    c = Circuit(title="transducers")
    c.add(Element("Xs", "screw", ("nut", "sh"), {"lead": 0.01}))
    c.add(Element("Xr", "rack", ("r", "p"), {"radius": 0.05}))
    c.add(Element("Xl", "lever", ("u", "w"), {"ratio": 0.5}))
    c.add(Element("Xt", "transformer", ("p1", "n1", "p2", "n2"), {"n": 10.0}))
    text = export_spice(c)
    assert f"E_Xs_v Xs_t 0 nut 0 {2 * math.pi / 0.01:.12g}" in text
    assert "F_Xr_i r 0 V_Xr_s -20" in text
    assert "E_Xl_v Xl_t 0 u 0 0.5" in text
    assert "V_Xt_s p2 Xt_t DC 0" in text and "E_Xt_v Xt_t n2 p1 n1 10" in text


def test_position_source_derivatives():
    c = Circuit(title="pos")
    c.add(Element("Xp", "position", ("n", "0"), waveform=Waveform("sin", (0, 0.01, 50))))
    c.add(Element("Xq", "angle", ("s", "0"),
                  waveform=Waveform("pwl", t=np.array([0.0, 1.0, 3.0]),
                                    y=np.array([0.0, 2.0, 2.0]))))
    text = export_spice(c)
    amp = 0.01 * 2 * math.pi * 50
    assert f"V_Xp n 0 SIN(0 {amp:.12g} 50 0 0 90)" in text
    pwl = next(ln for ln in text.splitlines() if ln.startswith("V_Xq"))
    assert pwl.startswith("V_Xq s 0 PWL(0 2 0.99995 2 1.00005 0")
    bad = Circuit(title="bad")
    bad.add(Element("Xp", "position", ("n", "0"), waveform=Waveform("pulse", (0, 1, 0, 1, 1, 1))))
    with pytest.raises(InputError, match="cannot export 'Xp'"):
        export_spice(bad)
    delayed = Circuit(title="bad")
    delayed.add(Element("Xp", "position", ("n", "0"),
                        waveform=Waveform("sin", (0, 1, 5, 0.1))))
    with pytest.raises(InputError, match="TD"):
        export_spice(delayed)


def test_switches_friction_diode_models():
    c = Circuit(title="switches")
    c.add(Element("D1", "sdiode", ("a", "b"), {"vf": 0.7, "ron": 0.0}))
    c.add(Element("D2", "sdiode", ("a", "c"), {"vf": 0.0, "ron": 0.5}))
    c.add(Element("Xc", "clutch", ("s1", "s2")))
    c.add(Element("Xf", "coulomb", ("s1", "0"), {"fc": 3.0, "fs": 4.0}))
    c.add(Element("D3", "diode", ("a", "0"), {"is": 1e-14, "n": 1.0, "rs": 0.0}))
    text = export_spice(c)
    assert ".model DSWITCH D(IS=1e-12 N=0.05 RS=0.0001)" in text
    assert "V_D1_vf a D1_vf DC 0.7" in text and "D1 D1_vf b DSWITCH" in text
    assert "RS=0.5)" in text
    assert "D_Xc s1 s2 DSWITCH" in text
    assert "tanh(v(s1,0)/0.0001)" in text and "approximat" in text.lower()
    assert ".model D_D3 D(IS=1e-14 N=1 RS=0)" in text


def test_unknown_component_is_an_input_error():
    c = Circuit(title="x")
    c.add(Element("Xq", "quantum", ("a", "0")))
    with pytest.raises(InputError, match="Xq"):
        export_spice(c)


# ----------------------------------------------------------------------------- ngspice runs

@needs_ngspice
def test_rc_step_runs_in_ngspice(tmp_path):
    net = export_spice_netlist(rc_circuit())
    out = run_ngspice(net.text, tmp_path, [f"v({net.nodes['X1.mid']})"])
    t, v = out["time"], out[f"v({net.nodes['X1.mid']})"]
    exact = 1 - np.exp(-t / 1e-3)
    assert t[-1] == pytest.approx(5e-3)
    assert np.max(np.abs(v - exact)) < 1e-4


@needs_ngspice
def test_mass_spring_damper_matches_damped_oscillation(tmp_path):
    net = export_spice_netlist(msd_circuit())
    out = run_ngspice(net.text, tmp_path, ["v(nut)", f"i({net.elements['Xk']})"])
    t, v = out["time"], out["v(nut)"]
    wn = math.sqrt(K / M)
    zeta = B / (2 * math.sqrt(K * M))
    wd = wn * math.sqrt(1 - zeta**2)
    v_exact = F0 / (M * wd) * np.exp(-zeta * wn * t) * np.sin(wd * t)
    x_exact = F0 / K * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t)
                                                     + zeta / math.sqrt(1 - zeta**2)
                                                     * np.sin(wd * t)))
    assert np.max(np.abs(v - v_exact)) / np.max(np.abs(v_exact)) < 1e-3
    # spring force = inductor current = k*x
    f = out[f"i({net.elements['Xk']})"]
    assert np.max(np.abs(f - K * x_exact)) / (K * np.max(np.abs(x_exact))) < 1e-3


@needs_ngspice
def test_gear_train_in_ngspice(tmp_path):
    net = export_spice_netlist(gear_circuit())
    vs = net.currents["Xw"][0]
    out = run_ngspice(net.text, tmp_path, ["v(a)", "v(b)", "v(c)", f"i({vs})"])
    t = out["time"]
    wa = 10 * np.sin(2 * np.pi * 5 * t)
    dwa = 10 * 2 * np.pi * 5 * np.cos(2 * np.pi * 5 * t)
    np.testing.assert_allclose(out["v(a)"], wa, atol=1e-9)
    np.testing.assert_allclose(out["v(b)"], 2 * wa, atol=1e-6)
    np.testing.assert_allclose(out["v(c)"], 6 * wa, atol=1e-6)
    # torque the source applies = 6 * (J*dwc/dt + b*wc), wc = 6*wa
    # (t = 0 is ngspice's operating point, a DC solution where d/dt = 0)
    torque = -out[f"i({vs})"][1:]
    exact = (6 * (0.01 * 6 * dwa + 0.5 * 6 * wa))[1:]
    assert np.max(np.abs(torque - exact)) / np.max(np.abs(exact)) < 1e-3


@needs_ngspice
def test_position_pwl_source_in_ngspice(tmp_path):
    """A displacement ramp 0 -> 0.2 m over 0.1..0.3 s drives a damper: velocity = slope."""
    c = Circuit(title="position ramp")
    c.add(Element("Xp", "position", ("n", "0"),
                  waveform=Waveform("pwl", t=np.array([0.1, 0.3]), y=np.array([0.0, 0.2]))))
    c.add(Element("Xd", "damper", ("n", "0"), {"b": 2.0}))
    c.node_domains = {"n": "translational"}
    _tran(c, 0.5, 1e-3, tmax=1e-3)
    out = run_ngspice(export_spice(c), tmp_path, ["v(n)"])
    t, v = out["time"], out["v(n)"]
    mid = (t > 0.11) & (t < 0.29)
    assert np.allclose(v[mid], 1.0, atol=1e-9)
    assert np.allclose(v[(t < 0.09) | (t > 0.31)], 0.0, atol=1e-9)
    pos = np.concatenate([[0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    assert pos[-1] == pytest.approx(0.2, rel=1e-6)


@needs_ngspice
def test_pmsg_power_balance_in_ngspice(tmp_path):
    """A PMSG at constant speed into a resistive wye load: open-circuit EMF amplitude and
    shaft power = electrical losses on average."""
    ke, p, w, rl = 0.11, 4, 50.0, 20.0
    c = Circuit(title="pmsg")
    c.add(Element("Xw", "speed", ("sh", "0"), waveform=Waveform("dc", (w,))))
    c.add(Element("Xg", "pmsg", ("sh", "a", "b", "c", "0"),
                  {"ke": ke, "kt": ke, "ri": 1.0, "li": 1e-3, "p": p, "theta0": 0.0}))
    for ph in "abc":
        c.add(Element(f"RL{ph}", "resistor", (ph, "0"), {"r": rl}))
    c.node_domains = {"sh": "rotational"}
    _tran(c, 0.2, 1e-4, tmax=2e-5)
    c.options = {"reltol": 1e-6}
    net = export_spice_netlist(c)
    vs = net.currents["Xw"][0]
    out = run_ngspice(net.text, tmp_path, ["v(a)", "v(b)", "v(c)", f"i({vs})"])
    t = out["time"]
    late = t > 0.05
    ts = t[late]
    torque = -out[f"i({vs})"][late]
    pin = np.trapezoid(torque * w, ts)
    ri = 1.0
    ploss = sum(np.trapezoid(out[f"v({ph})"][late] ** 2 * (rl + ri) / rl**2, ts) for ph in "abc")
    assert pin == pytest.approx(ploss, rel=1e-3)
    # amplitude of a phase voltage: E*RL/|RL + Ri + j*p*w*L|
    amp = ke * w * rl / abs(rl + ri + 1j * p * w * 1e-3)
    assert np.max(out["v(a)"][late]) == pytest.approx(amp, rel=2e-3)


@needs_ngspice
@pytest.mark.parametrize("make,probes", [
    (msd_circuit, [("vel(nut)", "v(nut)", 1.0), ("f(xk)", "i(L_Xk)", 1.0)]),
    (gear_circuit, [("w(c)", "v(c)", 1.0), ("t(xw)", "i(V_Xw)", -1.0)]),
])
def test_mechanet_and_ngspice_agree(tmp_path, make, probes):
    """The same circuit simulated by mechanet and, exported, by ngspice."""
    from mechanet.solvers.analysis import Model

    c = make()
    a = c.analyses[0].args
    ours = Model(c).tran(a["tstop"], a["tstep"], tmax=a.get("tmax", 0.0), uic=a["uic"],
                         reltol=1e-6)
    out = run_ngspice(export_spice(c), tmp_path, [p[1] for p in probes])
    t = out["time"]
    for mine, theirs, sign in probes:
        ref = sign * out[theirs][1:]
        got = np.interp(t[1:], ours.t, ours[mine])
        assert np.max(np.abs(got - ref)) / np.max(np.abs(ref)) < 2e-3, mine


def test_op_dc_ic_and_options():
    c = rc_circuit()
    c.analyses = [Analysis("op", {}), Analysis("dc", {"source": "V1", "start": 0.0, "stop": 2.0,
                                                      "step": 0.5})]
    c.options = {"abstol": 1e-9, "method": "trap", "maxord": 2, "zeno_events": 5}
    c.ic = {"X1.mid": 0.25}
    lines = export_spice(c).strip().splitlines()
    assert ".op" in lines and ".dc V1 0 2 0.5" in lines
    assert ".options abstol=1e-09 vntol=1e-09 method=trap maxord=2" in lines
    assert any(ln.startswith("*") and "zeno_events" in ln for ln in lines)
    assert lines[-2:] == [".ic v(X1_mid)=0.25", ".end"]


@needs_ngspice
def test_exported_switches_and_behavioural_sources_run(tmp_path):
    """Clutch, switched diode with VF, Coulomb friction and a B source all parse and run."""
    c = Circuit(title="switches")
    c.add(Element("Xw", "speed", ("s1", "0"), waveform=Waveform("sin", (0, 1, 5))))
    c.add(Element("Xc", "clutch", ("s1", "s2")))
    c.add(Element("Xj", "inertia", ("s2",), {"j": 0.1}))
    c.add(Element("Xf", "coulomb", ("s2", "0"), {"fc": 0.05}))
    c.add(Element("V1", "vsource", ("a", "0"), waveform=Waveform("sin", (0, 5, 50))))
    c.add(Element("D1", "sdiode", ("a", "b"), {"vf": 0.7, "ron": 0.0}))
    c.add(Element("R1", "resistor", ("b", "0"), {"r": 100.0}))
    c.add(Element("B1", "bvsource", ("o", "0"), expr="2*v(a,b) + i(V1)*sign(v(b))"))
    c.add(Element("R2", "resistor", ("o", "0"), {"r": 1.0}))
    c.node_domains = {"s1": "rotational", "s2": "rotational"}
    _tran(c, 0.4, 1e-4, tmax=1e-4)
    out = run_ngspice(export_spice(c), tmp_path, ["v(s1)", "v(s2)", "v(a)", "v(b)"])
    # the clutch only drives forward: s2 never turns backwards (to within the leakage)
    assert out["v(s2)"].min() > -1e-3
    assert out["v(s2)"].max() == pytest.approx(1.0, abs=0.05)
    # the rectifier: v(b) <= max(v(a) - 0.7, 0), and near it while conducting
    assert np.max(out["v(b)"] - np.maximum(out["v(a)"] - 0.7, 0.0)) < 1e-3
    assert out["v(b)"].max() == pytest.approx(5 - 0.7, abs=0.05)


@needs_ngspice
def test_floating_inertias_are_held_at_rest_for_the_operating_point(tmp_path):
    """Torque step on J1 geared 1:4 to J2, no DC path to ground: w_in = T*t/(J1 + 16*J2)."""
    c = Circuit(title="floating gear train")
    c.add(Element("Xt", "torque", ("in", "0"), waveform=Waveform("dc", (1.0,))))
    c.add(Element("Xj1", "inertia", ("in",), {"j": 0.01}))
    c.add(Element("Xg", "gear", ("in", "out"), {"ratio": 4.0}))
    c.add(Element("Xj2", "inertia", ("out",), {"j": 2.5e-3}))
    c.node_domains = {"in": "rotational", "out": "rotational"}
    _tran(c, 1.0, 1e-3)
    text = export_spice(c)
    assert ".ic v(in)=0" in text and "no DC path" in text
    out = run_ngspice(text, tmp_path, ["v(in)", "v(out)"])
    t = out["time"]
    np.testing.assert_allclose(out["v(in)"], t / 0.05, atol=1e-6)
    np.testing.assert_allclose(out["v(out)"], 4 * t / 0.05, atol=1e-5)
    # a damper to ground on one side gives the whole train a DC path: nothing is held
    c.add(Element("Xd", "damper", ("out", "0"), {"b": 0.1}))
    assert ".ic" not in export_spice(c)


def test_behavioural_expression_translation():
    c = Circuit(title="b")
    c.add(Element("V1", "vsource", ("e", "0")))
    c.add(Element("Xv", "velocity", ("X1.n", "0")))
    c.add(Element("B1", "bvsource", ("o", "0"),
                  expr="e*v(e) + sin(v(o,e))*sign(i(V1)) + vel(X1.n)*i(Xv)"))
    c.add(Element("G1", "vccs", ("o", "0", "e", "0"), {"gm": 1.0}, expr="v(e)^2"))
    text = export_spice(c)
    assert ("B1 o 0 V=2.71828182846*v(e) + sin(v(o,e))*sgn(i(V1)) + v(X1_n)*(-i(V_Xv))"
            in text)
    assert "B_G1 o 0 I=v(e)^2" in text
    bad = Circuit(title="b")
    bad.add(Element("R1", "resistor", ("a", "0"), {"r": 1.0}))
    bad.add(Element("B1", "bisource", ("a", "0"), expr="i(R1)"))
    with pytest.raises(InputError, match="R1"):
        export_spice(bad)
