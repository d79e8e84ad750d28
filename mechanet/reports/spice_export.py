"""Export a circuit as an ngspice netlist, mechanical parts replaced by their mobility analogs.

Mobility analogy: velocity / angular speed -> node voltage, force / torque -> branch current.

==========================  ==================================================================
mechanet element            ngspice
==========================  ==================================================================
R L C V I E F G H B         themselves (hierarchical names sanitised: ``X1.R2`` -> ``R_X1_R2``)
diode (IS N RS)             ``D`` with ``.model D_<name> D(IS= N= RS=)``
sdiode (VF RON), clutch     ``D`` with the near-ideal model ``DSWITCH``-style
                            ``D(IS=1e-12 N=0.05 RS=<RON or 1e-4>)``: N*Vt = 1.29 mV, so the
                            forward drop is 36 mV at 1 A and grows by only 3 mV per decade of
                            current (reverse leakage 1e-12); VF > 0 adds a series DC source
mass, inertia               C = m (J) to ground
spring                      L = 1/k; the spring force is the inductor current
damper                      R = 1/b (b = 0: left out, an open circuit)
coulomb                     B current source fc*tanh(v/vs), a smooth approximation (stated in
                            the output); stiction (fs) is not modelled
force, torque               ``I<name> ref n`` (SPICE current flows n+ -> n- through the source,
                            so it enters node n, as mechanet's source pushes on n)
velocity, speed             ``V<name> n ref``; mechanet's F(el) = -i(V<name>)
position, angle             V source of the derivative: SIN -> damped SIN with the amplitude
                            and phase of the derivative; PWL / table -> PWL of the slopes;
                            TRI -> repeating PWL of its (analytic) velocity
gear lever screw rack       ideal transformer: ``E`` (v2 = n*v1) in series with a 0 V sense
transformer                 source, and ``F`` (i1 = -n*i2) on port 1
pmsg                        per phase a B voltage source Ke*w*sin(p*theta+theta0-phi), a 0 V
                            current sense, Ri and Li; the rotor angle is the voltage of a 1 F
                            capacitor charged by a G source equal to w (.ic 0); the electrical
                            torque is a B current source loading the shaft node
==========================  ==================================================================

Sources keep their waveform (DC SIN PULSE PWL EXP; CSV tables become PWL; TRI, which ngspice
lacks, becomes a repeating PWL of one period of the displacement, or of the velocity for a
position source, with 64 segments per rounded reversal).  SPICE reads a zero PULSE rise/fall
time as TSTEP, so zero edges are written as a tiny time instead.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..netlist.circuit import GROUND, TRI_ROUND, Circuit, Element, Waveform

# Near-ideal switch diode (see the module docstring).
SWITCH_IS = 1e-12
SWITCH_N = 0.05
SWITCH_RS = 1e-4
# Coulomb friction smoothing velocity: F = fc*tanh(v/vs).
COULOMB_VS = 1e-4
PMSG_PHASES = (0.0, 2 * math.pi / 3, -2 * math.pi / 3)
# TRI has no ngspice equivalent: it is written as a repeating PWL with this many segments
# across each rounded reversal (plateaus are exact with their two end points).
TRI_PWL_POINTS = 64

_PROBE = re.compile(r"\b([A-Za-z_]\w*)\s*\(([^()]*)\)")
_ACROSS = {"v", "vel", "w", "omega"}
_THROUGH = {"i", "f", "t", "force", "torque"}
_FLOW_SOURCES = ("velocity", "speed", "position", "angle")
_TRANSFORMERS = {"gear", "lever", "screw", "rack", "transformer"}


def _num(x: float) -> str:
    return f"{float(x):.12g}"


@dataclass
class SpiceNetlist:
    """The exported text with the name maps (mechanet name -> SPICE name)."""

    text: str
    nodes: dict[str, str] = field(default_factory=dict)
    elements: dict[str, str] = field(default_factory=dict)
    # mechanet element -> (SPICE V source whose current is its through variable, sign)
    currents: dict[str, tuple[str, float]] = field(default_factory=dict)

    def __str__(self) -> str:
        return self.text


class _Exporter:
    def __init__(self, circuit: Circuit):
        self.c = circuit
        self.nodes: dict[str, str] = {GROUND: "0"}
        self.used_nodes: set[str] = {"0"}
        self.elements: dict[str, str] = {}
        self.used_names: set[str] = set()
        self.currents: dict[str, tuple[str, float]] = {}
        self.lines: list[str] = []
        self.models: dict[tuple, str] = {}
        self.model_lines: list[str] = []
        self.mapping: list[str] = []
        self.ic: dict[str, float] = {}
        tr = next((a for a in circuit.analyses if a.kind == "tran"), None)
        self.tstop = float(tr.args.get("tstop", 0.0) or 0.0) if tr else 0.0
        for name in sorted(circuit.nodes, key=str):   # deterministic, independent of order
            self.node(name)
        # Every element's SPICE name first: F/H/B lines may refer to later elements.
        for el in circuit.elements.values():
            self._name_of(el)

    # -- names ----------------------------------------------------------------------------
    @staticmethod
    def _clean(text: str) -> str:
        s = re.sub(r"[^A-Za-z0-9_]", "_", text)
        return s or "_"

    def node(self, name: str) -> str:
        if name in self.nodes:
            return self.nodes[name]
        base = self._clean(name)
        s, k = base, 1
        while s.lower() in self.used_nodes:
            k += 1
            s = f"{base}_{k}"
        self.used_nodes.add(s.lower())
        self.nodes[name] = s
        return s

    def aux_node(self, el: Element, tag: str) -> str:
        return self.node(f"{el.name}#{tag}")

    def unique(self, letter: str, base: str) -> str:
        s = base if base[:1].upper() == letter else f"{letter}_{base}"
        out, k = s, 1
        while out.lower() in self.used_names:
            k += 1
            out = f"{s}_{k}"
        self.used_names.add(out.lower())
        return out

    def _letter(self, el: Element) -> str:
        prim = {"resistor": "R", "inductor": "L", "capacitor": "C", "vsource": "V",
                "isource": "I", "diode": "D", "sdiode": "D", "vcvs": "E", "vccs": "G",
                "cccs": "F", "ccvs": "H", "bvsource": "B", "bisource": "B", "mass": "C",
                "inertia": "C", "spring": "L", "damper": "R", "coulomb": "B", "clutch": "D",
                "force": "I", "torque": "I", "velocity": "V", "speed": "V", "position": "V",
                "angle": "V"}
        if el.kind in ("vcvs", "vccs") and el.expr:
            return "B"
        return prim.get(el.kind, "X")

    def _name_of(self, el: Element) -> str:
        if el.name not in self.elements:
            letter = self._letter(el)
            if letter == "X":      # composite: its parts get their own names
                self.elements[el.name] = self._clean(el.name)
            else:
                self.elements[el.name] = self.unique(letter, self._clean(el.name))
            if el.kind == "vsource":
                self.currents[el.name] = (self.elements[el.name], 1.0)
            elif el.kind in _FLOW_SOURCES:
                self.currents[el.name] = (self.elements[el.name], -1.0)
        return self.elements[el.name]

    def sub(self, el: Element, letter: str, tag: str) -> str:
        return self.unique(letter, f"{self._clean(el.name)}_{tag}")

    def err(self, el: Element, msg: str, hint: str | None = None) -> InputError:
        return InputError(f"cannot export '{el.name}' ({el.kind}) to SPICE: {msg}", el.loc, hint)

    # -- helpers --------------------------------------------------------------------------
    def n(self, el: Element, k: int) -> str:
        return self.node(el.nodes[k]) if k < len(el.nodes) else "0"

    def p(self, el: Element, name: str, default: float | None = None) -> float:
        for k, v in el.params.items():
            if k.lower() == name:
                return float(v)
        if default is None:
            raise self.err(el, f"parameter '{name}' is missing")
        return default

    def note(self, text: str) -> None:
        self.mapping.append(text)

    def current_ref(self, el: Element, ref: str) -> tuple[str, float]:
        key = ref if ref in self.currents else next(
            (k for k in self.currents if k.lower() == ref.lower()), None)
        if key is None:
            raise self.err(el, f"its controlling element '{ref}' is not a voltage, velocity "
                           "or speed source", hint="SPICE controls F/H/B sources by the "
                           "current of a V source only")
        return self.currents[key]

    def expr(self, el: Element, text: str) -> str:
        """A behavioural expression in ngspice syntax (node and source names mapped)."""
        def probe(m: re.Match) -> str:
            fn, args = m.group(1).lower(), [a.strip() for a in m.group(2).split(",")]
            if fn in _ACROSS:
                if len(args) == 1:
                    return f"v({self._expr_node(el, args[0])})"
                return f"v({self._expr_node(el, args[0])},{self._expr_node(el, args[1])})"
            if fn in _THROUGH and len(args) == 1:
                vname, sign = self.current_ref(el, args[0])
                return f"i({vname})" if sign > 0 else f"(-i({vname}))"
            if fn == "sign":
                return f"sgn({m.group(2)})"
            return m.group(0)
        # Probes have no nested parentheses: translate them, and the rest piece by piece.
        pieces, pos = [], 0
        for m in _PROBE.finditer(text):
            if m.group(1).lower() not in _ACROSS | _THROUGH:
                continue
            pieces.append(self._expr_rest(text[pos:m.start()]))
            pieces.append(probe(m))
            pos = m.end()
        pieces.append(self._expr_rest(text[pos:]))
        return "".join(pieces)

    @staticmethod
    def _expr_rest(text: str) -> str:
        text = re.sub(r"\bsign\s*\(", "sgn(", text, flags=re.I)
        return re.sub(r"(?<![\w.])e(?![\w(])", _num(math.e), text)

    def _expr_node(self, el: Element, name: str) -> str:
        if name == GROUND:
            return "0"
        if name not in self.nodes:
            hit = next((k for k in self.nodes if k.lower() == name.lower()), None)
            if hit is None:
                raise self.err(el, f"its expression refers to an unknown node '{name}'")
            name = hit
        return self.nodes[name]

    # -- waveforms ------------------------------------------------------------------------
    def wave(self, el: Element, order: int = 0) -> str:
        wf: Waveform | None = el.waveform
        if wf is None:
            return "DC 0"
        if wf.derivative:
            order += 1
        if order > 1:
            raise self.err(el, "a second derivative of a waveform cannot be written as a "
                           "SPICE source")
        dc = f"DC {_num(wf.dc)} " if wf.dc is not None and order == 0 else ""
        a = list(wf.args)
        k = wf.kind
        if k == "dc":
            return f"DC {_num(a[0] * wf.scale if a else 0.0) if order == 0 else 0}"
        if k == "sin":
            vo, va, freq = a[0], a[1], a[2]
            td = a[3] if len(a) > 3 else 0.0
            theta = a[4] if len(a) > 4 else 0.0
            phase = a[5] if len(a) > 5 else 0.0
            if order == 0:
                return dc + "SIN(" + " ".join(_num(x) for x in (vo, va, freq, td, theta, phase)) + ")"
            if td != 0:
                raise self.err(el, "the derivative of a delayed SIN (TD > 0) is not a SIN")
            # d/dt va*exp(-theta*t)*sin(w*t + ph) = va*|w - j*theta|*exp(-theta*t)*sin(w*t+ph+arg)
            w = 2 * math.pi * freq
            amp = va * math.hypot(w, theta)
            shift = math.degrees(math.atan2(w, -theta))
            self.note(f"  {el.name}: SIN derivative -> SIN(0 {amp:.6g} {freq:.6g} 0 "
                      f"{theta:.6g} {phase + shift:.6g})")
            return "SIN(" + " ".join(_num(x) for x in (0.0, amp, freq, 0.0, theta,
                                                         phase + shift)) + ")"
        if k == "pulse":
            if order:
                raise self.err(el, "the derivative of a PULSE is not exported",
                               hint="describe the position as a PWL")
            v1, v2 = a[0], a[1]
            td = a[2] if len(a) > 2 else 0.0
            tr = a[3] if len(a) > 3 else 0.0
            tf = a[4] if len(a) > 4 else 0.0
            pw = a[5] if len(a) > 5 else math.inf
            per = a[6] if len(a) > 6 else math.inf
            tiny = (self.tstop or 1.0) * 1e-9
            vals = [v1, v2, td, tr if tr > 0 else tiny, tf if tf > 0 else tiny]
            if math.isfinite(pw):
                vals.append(pw)
                if math.isfinite(per):
                    vals.append(per)
            return dc + "PULSE(" + " ".join(_num(x) for x in vals) + ")"
        if k in ("pwl", "table"):
            ts = np.asarray(wf.t, dtype=float)
            ys = np.asarray(wf.y, dtype=float) * wf.scale
            rep = f" r={_num(wf.repeat)}" if (k == "pwl" and wf.repeat is not None) else ""
            if order:
                if rep:
                    raise self.err(el, "the derivative of a repeating PWL is not exported")
                if np.any((np.diff(ts) <= 0) & (np.diff(ys) != 0)):
                    raise self.err(el, "its waveform jumps, so its derivative is an impulse")
                ts, ys = _pwl_slopes(ts, ys)
                self.note(f"  {el.name}: PWL derivative -> PWL of the segment slopes "
                          "(ramps centred on the corners keep the integral exact)")
            pts = " ".join(f"{_num(x)} {_num(y)}" for x, y in zip(ts, ys))
            return dc + f"PWL({pts}){rep}"
        if k == "tri":
            return dc + self.tri_pwl(el, a, order)
        if k == "exp":
            if order:
                raise self.err(el, "the derivative of an EXP source is not exported")
            return dc + "EXP(" + " ".join(_num(x) for x in a) + ")"
        raise self.err(el, f"unknown waveform '{k}'")

    def tri_pwl(self, el: Element, args: list[float], order: int) -> str:
        """TRI (no ngspice equivalent) as a repeating PWL of one period of the waveform
        (order 0) or of its velocity (order 1, position sources), sampled from the solver's
        own routine: the plateau ends (where x is linear and v constant, so the PWL is exact
        between them) and TRI_PWL_POINTS segments across every rounded reversal.  The period
        starts at td and repeats with r=td; before td ngspice holds the first value, which is
        the waveform's value at td, as in mechanet.  Sampled error inside a reversal: about
        (pi/N)^2/8 of V*tau/pi on x, of V on v (N = TRI_PWL_POINTS)."""
        from ..solvers.kernels_common import tri_eval

        xo, xa, freq, td, rnd, phase = (list(args) + [0.0, TRI_ROUND, 0.0][len(args) - 3:])[:6]
        period = 1.0 / freq
        ts = {td, td + period}
        # every reversal transition touching [td, td + T], split into TRI_PWL_POINTS segments
        # (its end points are the plateau ends)
        tau = rnd * period
        j = math.floor(2.0 * (phase / 360.0 - 0.25)) - 2
        while True:
            t_rev = td + (0.25 + 0.5 * j - phase / 360.0) * period
            if t_rev - 0.5 * tau > td + period:
                break
            for i in range(TRI_PWL_POINTS + 1):
                x = t_rev - 0.5 * tau + tau * i / TRI_PWL_POINTS
                if td <= x <= td + period:
                    ts.add(x)
            j += 1
        ts_sorted = sorted(ts)
        keep = [ts_sorted[0]]
        for x in ts_sorted[1:]:
            if x - keep[-1] > period * 1e-12:
                keep.append(x)
        keep[-1] = td + period
        ys = [tri_eval(xo, xa, freq, td, rnd, phase, x, order) for x in keep]
        ys[-1] = ys[0]               # exactly periodic
        what = "velocity" if order else "displacement"
        self.note(f"  {el.name}: TRI -> PWL of the {what} over one period, "
                  f"{TRI_PWL_POINTS} segments per rounded reversal, repeated (r={td:.6g})")
        pts = " ".join(f"{_num(x)} {_num(y)}" for x, y in zip(keep, ys))
        return f"PWL({pts}) r={_num(td)}"

    # -- elements -------------------------------------------------------------------------
    def element(self, el: Element) -> None:
        kind = el.kind
        nm = self._name_of(el)
        N = lambda k: self.n(el, k)  # noqa: E731
        L = self.lines.append
        if kind == "resistor":
            L(f"{nm} {N(0)} {N(1)} {_num(self.p(el, 'r'))}")
        elif kind == "inductor":
            L(f"{nm} {N(0)} {N(1)} {_num(self.p(el, 'l'))}")
        elif kind == "capacitor":
            L(f"{nm} {N(0)} {N(1)} {_num(self.p(el, 'c'))}")
        elif kind in ("vsource", "isource"):
            L(f"{nm} {N(0)} {N(1)} {self.wave(el)}")
        elif kind == "diode":
            key = ("D", self.p(el, "is", 1e-14), self.p(el, "n", 1.0), self.p(el, "rs", 0.0))
            model = self.model(key, el.model or f"D_{self._clean(el.name)}",
                               f"D(IS={_num(key[1])} N={_num(key[2])} RS={_num(key[3])})")
            L(f"{nm} {N(0)} {N(1)} {model}")
        elif kind in ("sdiode", "clutch"):
            self.switch_diode(el, nm)
        elif kind in ("vcvs", "vccs"):
            if el.expr:
                q = "V" if kind == "vcvs" else "I"
                L(f"{nm} {N(0)} {N(1)} {q}={self.expr(el, el.expr)}")
            else:
                g = self.p(el, "gain" if kind == "vcvs" else "gm")
                L(f"{nm} {N(0)} {N(1)} {N(2)} {N(3)} {_num(g)}")
        elif kind in ("cccs", "ccvs"):
            if not el.refs:
                raise self.err(el, "no controlling source")
            vname, sign = self.current_ref(el, el.refs[0])
            g = self.p(el, "gain" if kind == "cccs" else "r") * sign
            L(f"{nm} {N(0)} {N(1)} {vname} {_num(g)}")
        elif kind in ("bvsource", "bisource"):
            q = "V" if kind == "bvsource" else "I"
            L(f"{nm} {N(0)} {N(1)} {q}={self.expr(el, el.expr or '0')}")
        elif kind in ("mass", "inertia"):
            pn = "m" if kind == "mass" else "j"
            v = self.p(el, pn)
            L(f"{nm} {N(0)} 0 {_num(v)}")
            self.note(f"  {el.name}: {kind} {pn}={v:.6g} -> {nm} = {v:.6g} F to ground")
        elif kind == "spring":
            k = self.p(el, "k")
            L(f"{nm} {N(0)} {N(1)} {_num(1.0 / k)}")
            self.note(f"  {el.name}: spring k={k:.6g} -> {nm} = 1/k = {1 / k:.6g} H "
                      f"(i({nm}) = spring force)")
        elif kind == "damper":
            b = self.p(el, "b")
            if b == 0:
                L(f"* {el.name}: damper with b = 0 is an open circuit; left out")
                self.note(f"  {el.name}: damper b=0 -> left out (open)")
            else:
                L(f"{nm} {N(0)} {N(1)} {_num(1.0 / b)}")
                self.note(f"  {el.name}: damper b={b:.6g} -> {nm} = 1/b = {1 / b:.6g} ohm")
        elif kind == "coulomb":
            fc = self.p(el, "fc")
            L(f"* {el.name}: Coulomb friction approximated by fc*tanh(v/vs), vs = "
              f"{COULOMB_VS:g} (no stiction)")
            L(f"{nm} {N(0)} {N(1)} I={_num(fc)}*tanh(v({N(0)},{N(1)})/{_num(COULOMB_VS)})")
            self.note(f"  {el.name}: coulomb fc={fc:.6g} -> {nm} I = fc*tanh(v/{COULOMB_VS:g}) "
                      "(APPROXIMATION: smooth, no stick-slip)")
        elif kind in ("force", "torque"):
            L(f"{nm} {N(1)} {N(0)} {self.wave(el)}")
            self.note(f"  {el.name}: {kind} source -> {nm} from {N(1)} to {N(0)} "
                      f"(current enters {N(0)})")
        elif kind in _FLOW_SOURCES:
            order = 1 if kind in ("position", "angle") else 0
            L(f"{nm} {N(0)} {N(1)} {self.wave(el, order)}")
            what = "d/dt of the waveform" if order else "the waveform"
            self.note(f"  {el.name}: {kind} source -> {nm} = {what} "
                      f"(F({el.name}) = -i({nm}))")
        elif kind in _TRANSFORMERS:
            self.transformer(el)
        elif kind == "pmsg":
            self.pmsg(el)
        else:
            raise self.err(el, "no SPICE equivalent is known for this component")

    def model(self, key: tuple, name: str, body: str) -> str:
        if key in self.models:
            return self.models[key]
        name = self._clean(name)
        taken = {m.lower() for m in self.models.values()}
        base, k = name, 1
        while name.lower() in taken:
            k += 1
            name = f"{base}_{k}"
        self.models[key] = name
        self.model_lines.append(f".model {name} {body}")
        return name

    def switch_diode(self, el: Element, nm: str) -> None:
        vf = self.p(el, "vf", 0.0) if el.kind == "sdiode" else 0.0
        ron = self.p(el, "ron", 0.0) if el.kind == "sdiode" else 0.0
        rs = ron if ron > 0 else SWITCH_RS
        model = self.model(("DSW", rs), "DSWITCH" if rs == SWITCH_RS else f"DSWITCH_{len(self.models)}",
                           f"D(IS={_num(SWITCH_IS)} N={_num(SWITCH_N)} RS={_num(rs)})")
        anode = self.n(el, 0)
        if vf > 0:
            mid = self.aux_node(el, "vf")
            self.lines.append(f"{self.sub(el, 'V', 'vf')} {anode} {mid} DC {_num(vf)}")
            anode = mid
        self.lines.append(f"{nm} {anode} {self.n(el, 1)} {model}")
        what = "clutch (anode = driving side a)" if el.kind == "clutch" else "switched diode"
        self.note(f"  {el.name}: {what} -> {nm} model {model} (IS={SWITCH_IS:g} N={SWITCH_N:g} "
                  f"RS={rs:g})" + (f" + series VF={vf:g}" if vf > 0 else ""))

    def transformer(self, el: Element) -> None:
        kind = el.kind
        if kind in ("gear", "lever"):
            ratio = self.p(el, "ratio")
            p1, n1, p2, n2 = self.n(el, 0), "0", self.n(el, 1), "0"
        elif kind == "screw":
            ratio = 2 * math.pi / self.p(el, "lead")
            p1, n1, p2, n2 = self.n(el, 0), "0", self.n(el, 1), "0"
        elif kind == "rack":
            ratio = 1.0 / self.p(el, "radius")
            p1, n1, p2, n2 = self.n(el, 0), "0", self.n(el, 1), "0"
        else:
            ratio = self.p(el, "n")
            p1, n1, p2, n2 = (self.n(el, k) for k in range(4))
        mid = self.aux_node(el, "t")
        vs = self.sub(el, "V", "s")
        e = self.sub(el, "E", "v")
        f = self.sub(el, "F", "i")
        L = self.lines.append
        L(f"* {el.name}: {kind}, ideal transformer n = {ratio:.9g}: v2 = n*v1, i1 = -n*i2")
        L(f"{vs} {p2} {mid} DC 0")
        L(f"{e} {mid} {n2} {p1} {n1} {_num(ratio)}")
        L(f"{f} {p1} {n1} {vs} {_num(-ratio)}")
        self.note(f"  {el.name}: {kind} -> ideal transformer n={ratio:.6g}: {e} (v2 = n*v1), "
                  f"{vs} (0 V sense of i2), {f} (i1 = -n*i2)")

    def pmsg(self, el: Element) -> None:
        ke, kt = self.p(el, "ke", 0.11), self.p(el, "kt", 0.11)
        ri, li = self.p(el, "ri", 6.89), self.p(el, "li", 5.85e-3)
        pp, th0 = self.p(el, "p", 8), self.p(el, "theta0", 0.0)
        shaft = self.n(el, 0)
        term = [self.n(el, 1), self.n(el, 2), self.n(el, 3)]
        neutral = self.n(el, 4)
        th = self.aux_node(el, "theta")
        L = self.lines.append
        L(f"* {el.name}: PMSG; rotor angle = v({th}) (1 F charged by i = w); "
          f"EMF_k = ke*w*sin(p*theta + theta0 - phi_k)")
        L(f"{self.sub(el, 'G', 'theta')} 0 {th} {shaft} 0 1")
        L(f"{self.sub(el, 'C', 'theta')} {th} 0 1")
        self.ic[th] = 0.0
        sines, senses = [], []
        for k, phi in enumerate(PMSG_PHASES):
            ph = "abc"[k]
            s = f"sin({_num(pp)}*v({th})+{_num(th0)}-({_num(phi)}))"
            sines.append(s)
            e_node = self.aux_node(el, f"e{ph}")
            s_node = self.aux_node(el, f"s{ph}") if (ri > 0 or li > 0) else term[k]
            L(f"{self.sub(el, 'B', 'e' + ph)} {e_node} {neutral} V={_num(ke)}*v({shaft})*{s}")
            sense = self.sub(el, "V", "i" + ph)
            senses.append(sense)
            L(f"{sense} {e_node} {s_node} DC 0")
            if ri > 0 and li > 0:
                r_node = self.aux_node(el, f"r{ph}")
                L(f"{self.sub(el, 'R', ph)} {s_node} {r_node} {_num(ri)}")
                L(f"{self.sub(el, 'L', ph)} {r_node} {term[k]} {_num(li)}")
            elif ri > 0:
                L(f"{self.sub(el, 'R', ph)} {s_node} {term[k]} {_num(ri)}")
            elif li > 0:
                L(f"{self.sub(el, 'L', ph)} {s_node} {term[k]} {_num(li)}")
        torque = "+".join(f"i({v})*{s}" for v, s in zip(senses, sines))
        L(f"{self.sub(el, 'B', 'te')} {shaft} 0 I={_num(kt)}*({torque})")
        self.note(f"  {el.name}: pmsg -> 3 x (B EMF + 0 V sense + R={ri:.6g} + L={li:.6g}), "
                  f"angle integrator (G + 1 F), torque B current source on {shaft}")

    # -- control lines --------------------------------------------------------------------
    def analyses(self) -> list[str]:
        out = []
        for an in self.c.analyses:
            a = an.args
            if an.kind == "tran":
                tstop = float(a.get("tstop"))
                tstep = float(a.get("tstep") or 0.0) or tstop / 1000.0
                parts = [".tran", _num(tstep), _num(tstop), _num(a.get("tstart") or 0.0)]
                if a.get("tmax"):
                    parts.append(_num(a["tmax"]))
                if a.get("uic"):
                    parts.append("uic")
                out.append(" ".join(parts))
            elif an.kind == "op":
                out.append(".op")
            elif an.kind == "dc":
                src = a["source"]
                name = self.elements.get(src) or next(
                    (v for k, v in self.elements.items() if k.lower() == str(src).lower()), src)
                out.append(f".dc {name} {_num(a['start'])} {_num(a['stop'])} {_num(a['step'])}")
        return out

    def options(self) -> list[str]:
        opts, notes = [], []
        for k, v in self.c.options.items():
            key = k.lower()
            if key == "reltol":
                opts.append(f"reltol={_num(v)}")
            elif key == "abstol":
                # mechanet's abstol applies to every unknown: SPICE's current and voltage tols.
                opts.append(f"abstol={_num(v)} vntol={_num(v)}")
            elif key == "method":
                m = str(v).lower()
                m = {"bdf": "gear", "gear": "gear", "trap": "trap", "trapezoidal": "trap"}.get(m)
                if m:
                    opts.append(f"method={m}")
                else:
                    notes.append(f"* option method={v} has no ngspice equivalent; ignored")
            elif key == "maxord":
                opts.append(f"maxord={int(v)}")
            else:
                notes.append(f"* option {k}={v} is not exported")
        return notes + ([".options " + " ".join(opts)] if opts else [])

    def floating_groups(self) -> list[list[str]]:
        """Groups of nodes with no DC path to node 0 (SPICE's operating point would be
        singular): masses/inertias driven only by force sources, gears between them."""
        parent: dict[str, str] = {n: n for n in self.c.nodes}
        parent.setdefault(GROUND, GROUND)

        def find(n: str) -> str:
            while parent[n] != n:
                parent[n] = parent[parent[n]]
                n = parent[n]
            return n

        def join(a: str, b: str) -> None:
            parent.setdefault(a, a)
            parent.setdefault(b, b)
            ra, rb = find(a), find(b)
            if ra != rb:
                parent[ra if ra != GROUND else rb] = rb if ra != GROUND else ra

        for el in self.c.elements.values():
            nd = list(el.nodes) + [GROUND] * 2
            k = el.kind
            if k in ("resistor", "inductor", "vsource", "diode", "sdiode", "bvsource", "vcvs",
                     "ccvs", "spring", "coulomb", "clutch", *_FLOW_SOURCES,
                     "gear", "lever", "screw", "rack"):
                join(nd[0], nd[1])
            elif k == "damper" and self.p(el, "b", 0.0) != 0:
                join(nd[0], nd[1])
            elif k == "transformer":
                join(nd[0], nd[1])
                join(nd[2], nd[3])
            elif k == "pmsg":
                for t in nd[1:4]:
                    join(t, nd[4])
        groups: dict[str, list[str]] = {}
        for n in self.c.nodes:
            if n != GROUND and find(n) != find(GROUND):
                groups.setdefault(find(n), []).append(n)
        return list(groups.values())

    def run(self) -> SpiceNetlist:
        for el in self.c.elements.values():
            self.element(el)
        ic = {self.node(n): float(v) for n, v in self.c.ic.items() if n != GROUND}
        ic.update({n: v for n, v in self.ic.items() if n not in ic})
        held = []
        for group in self.floating_groups():
            if not any(self.node(n) in ic for n in group):
                ic[self.node(group[0])] = 0.0
                held.append(self.node(group[0]))
        if held:
            self.note("  no DC path to node 0 from " + ", ".join(held) + " (only masses/"
                      "inertias and sources): .ic holds it at rest (0) for the operating point")
        title = (self.c.title or "mechanet circuit").splitlines()[0]
        head = [f"* {title}",
                f"* exported by mechanet from {self.c.source} (mobility analogy: velocity/"
                "speed -> voltage, force/torque -> current)"]
        if self.mapping:
            head.append("* analog mappings used:")
            head += ["*" + m for m in self.mapping]
        renamed = [(k, v) for k, v in self.nodes.items() if k != v and "#" not in k]
        if renamed:
            head.append("* node names: " + ", ".join(f"{k} -> {v}" for k, v in renamed))
        lines = head + self.model_lines + self.lines + self.options() + self.analyses()
        if ic:
            lines.append(".ic " + " ".join(f"v({n})={_num(v)}" for n, v in ic.items()))
        lines.append(".end")
        return SpiceNetlist("\n".join(lines) + "\n", dict(self.nodes), dict(self.elements),
                            dict(self.currents))


def _pwl_slopes(ts: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The derivative of a PWL as a PWL: each corner's slope change becomes a short linear ramp
    centred on the corner (same integral as the ideal step)."""
    if len(ts) < 2:
        return np.array([0.0]), np.array([0.0])
    dt = np.diff(ts)
    slopes = np.where(dt > 0, np.diff(ys) / np.where(dt > 0, dt, 1.0), 0.0)
    pos = dt[dt > 0]
    eps = 1e-4 * (float(pos.min()) if len(pos) else 1.0)
    s = np.concatenate([[0.0], slopes, [0.0]])   # slope before, on each segment, after
    tt, yy = [], []
    for k, tk in enumerate(ts):
        before, after = s[k], s[k + 1]
        if k == 0 and tk <= 0:
            tt.append(float(tk))
            yy.append(after)
            continue
        tt += [tk - eps / 2, tk + eps / 2]
        yy += [before, after]
    if tt[0] > 0:
        tt.insert(0, 0.0)
        yy.insert(0, 0.0)
    return np.array(tt), np.array(yy)


def export_spice_netlist(circuit: Circuit) -> SpiceNetlist:
    """Export with the node/element name maps (see :class:`SpiceNetlist`)."""
    return _Exporter(circuit).run()


def export_spice(circuit: Circuit) -> str:
    """An ngspice netlist of ``circuit`` (mechanical parts as mobility analogs)."""
    return export_spice_netlist(circuit).text
