"""Reading numbers written with SPICE scale suffixes or SI units.

A value token is a number followed by a *tail* (``20kg``: number 20, tail ``kg``).  The tail
has two possible readings:

* **SPICE reading**: the tail's leading letters are a scale suffix, case-insensitive
  (``f`` 1e-15, ``p`` 1e-12, ``n`` 1e-9, ``u``/``µ`` 1e-6, ``m`` 1e-3, ``k`` 1e3, ``meg`` 1e6,
  ``g`` 1e9, ``t`` 1e12); any letters after the suffix are ignored (``10uF``, ``1kohm``).
* **Unit reading**: the whole tail is an SI unit expression (:func:`mechanet.units.parse_unit`,
  case-sensitive prefixes: ``M`` mega, ``m`` milli): ``20kg``, ``1.2MN/m``, ``30mm``.

The rule:

1. No tail, or a tail that is not a unit (``10k``, ``1meg``, ``10Volts``): SPICE reading.
2. A lone letter that is both a suffix and a unit is ambiguous and an error naming both
   readings: ``g`` (giga / gram) and ``F`` (femto / farad) always; ``m`` (milli / metre) and
   ``t`` (tera / tonne) when the value's declared unit has the same dimension as the letter's
   unit or no unit is declared.  When the declared unit has another dimension, the letter is the
   SPICE suffix: ``R1 a b 30m`` is 30 milliohm.  (``T``, ``K``, ``N`` follow rule 4 in that case.)
   In ``.param`` and inside expressions the unit is not known where the value is written:
   ``.param ls=5.85m`` is read as milli, and using ``{ls}`` directly for a length (``m``) or
   mass (``t``) parameter is the ambiguity error.
3. The readings agree (``10uF``, ``1kohm``, ``30mm``, ``5ms``): that value.  If the declared unit
   has another dimension it is an error ("unit mV does not match parameter r [ohm]").
4. The readings disagree (``20kg``, ``1.2MN/m``, ``1Mohm``, ``10MHz``):
   on X-lines (library components) whose parameter has the unit's dimension the unit reading
   is used; in ``.param`` the unit reading is used when its dimension involves mass or length
   and no current (a mechanical quantity: kg, N/m, N*s/m, m/s), and the value keeps its dimension so that using it for a parameter
   of another dimension is an error; everywhere else (SPICE element lines R L C V I D E F G H B,
   ``.model``, ``.tran``, ``.options``..., electrical primitives on mechanical nodes such as
   ``C1 nut 0 20kg``) it is an error naming both readings and how to write each one.

A plain number is in the declared unit (SI for library parameters).  On X-lines a tail that is
neither a unit nor a bare SPICE suffix (``m=20kgs``) is an error rather than silently ignored.
"""
from __future__ import annotations

import math
import re
import unicodedata
from dataclasses import dataclass

from ..errors import InputError, Loc
from ..units import BASE_UNITS, DIMLESS, Dim, Unit, format_dim, parse_unit
from .quoting import q as _q

SPICE_SUFFIXES: dict[str, float] = {
    "f": 1e-15, "p": 1e-12, "n": 1e-9, "u": 1e-6, "\u00b5": 1e-6, "m": 1e-3, "k": 1e3,
    "g": 1e9, "t": 1e12,
}
SUFFIX_NAMES = {"f": "femto", "p": "pico", "n": "nano", "u": "micro", "\u00b5": "micro",
                "m": "milli", "k": "kilo", "g": "giga", "t": "tera", "meg": "mega"}

# contexts: where a value is written
SPICE_LINE = "spice"      # R L C V I D E F G H B lines, .model parameters
X_LINE = "xline"          # library components
PARAM = "param"           # .param and numbers inside expressions
CONTROL = "control"       # .tran .dc .options .ic .meas

# ASCII digits only: Python's \d (and float()) also take fullwidth and other scripts' digits,
# which would make '１k' a kilo-ohm
_NUMBER = re.compile(r"([+-]?(?:\d+\.?\d*|\.\d+))(?:[eE]([+-]?\d+))?", re.ASCII)
_ALWAYS_AMBIGUOUS = {"g", "F"}
_CONTEXT_AMBIGUOUS = {"m", "t"}


@dataclass(frozen=True)
class Quantity:
    """A value in SI.  ``dim`` is the dimension the text carried (a unit was written and used),
    or None for a plain number, which takes the unit of wherever it is used."""

    value: float
    dim: Dim | None = None
    text: str = ""
    # a lone ``m``/``t`` read as a SPICE suffix where no unit was declared (``.param
    # ls=5.85m``): the unit reading (SI value, dimension) it could also mean.  Using the value
    # directly for a parameter of that dimension is an error (see rule 2).
    alt: tuple[float, Dim] | None = None


def _unit_name(dim: Dim) -> str:
    """A short SI name for a dimension (``ohm``, ``N``, ``kg``), else base units."""
    if dim == (1, 0, 0, 0, 0):
        return "kg"
    if dim == DIMLESS:
        return ""
    for sym, (scale, d) in BASE_UNITS.items():
        if d == dim and scale == 1.0 and sym not in ("rad", "Ohm"):
            return sym
    return format_dim(dim)


def fmt(x: float) -> str:
    """Format a float compactly for messages (``1e-3``, ``20``, ``1.2e6``)."""
    s = f"{x:.6g}"
    if "e" in s:
        mant, exp = s.split("e")
        s = f"{mant}e{int(exp)}"
    return s


def non_ascii_digit(text: str) -> int | None:
    """Index of the first digit in ``text`` that is not one of ASCII 0-9 (fullwidth ``１``,
    Arabic-Indic ``٣``, superscript ``²``...), or None."""
    if text.isascii():
        return None
    return next((i for i, ch in enumerate(text) if ch.isdigit() and not ch.isascii()), None)


def check_ascii_digits(text: str, loc: Loc | None) -> None:
    """Raise InputError at the first non-ASCII digit of ``text`` (whose first character is at
    ``loc``): such digits are not numbers in a netlist, whatever Python's float() accepts."""
    i = non_ascii_digit(text)
    if i is None:
        return
    ch = text[i]
    at = Loc(loc.file, loc.line, loc.col + i) if loc is not None else None
    name = unicodedata.name(ch, f"U+{ord(ch):04X}")
    raise InputError(f"{_q(ch)} (U+{ord(ch):04X} {name}) in {_q(text)} is not an ASCII digit",
                     at, "write numbers with the digits 0-9")


def split_number(text: str) -> tuple[float, str] | None:
    """Split ``text`` into (number, tail), or None when it does not start with a number."""
    m = _NUMBER.match(text)
    if not m:
        return None
    return float(m.group(0)), text[m.end():]


def scaled(text: str, scale: float) -> float:
    """``number(text) * scale`` computed in decimal when ``scale`` is a power of ten, so that
    ``10u`` is exactly 1e-05 (not 9.999999999999999e-06)."""
    m = _NUMBER.match(text)
    assert m is not None
    mant, exp = m.group(1), int(m.group(2) or 0)
    if scale > 0:
        k = round(math.log10(scale))
        if abs(k) < 400 and 10.0 ** k == scale:
            try:
                return float(f"{mant}e{exp + k}")
            except (ValueError, OverflowError):  # pragma: no cover
                pass
    return float(m.group(0)) * scale


def spice_suffix(tail: str) -> tuple[float, str]:
    """The SPICE scale of ``tail`` and the suffix letters it used ('' when none)."""
    low = tail.lower()
    if low.startswith("meg"):
        return 1e6, tail[:3]
    if low[:1] in SPICE_SUFFIXES:
        return SPICE_SUFFIXES[low[:1]], tail[:1]
    return 1.0, ""


def is_number(text: str) -> bool:
    """Whether ``text`` starts like a number (digit, sign or dot followed by digits)."""
    return split_number(text) is not None


def _where(name: str | None, context_unit: Unit | None) -> str:
    if name is None:
        return ""
    return f" for {name}" + (f" [{context_unit.text}]" if context_unit else "")


def read_value(text: str, loc: Loc | None, context_unit: Unit | None = None,
               context: str = PARAM, name: str | None = None) -> Quantity:
    """Read one value token by the module's rule and return it in SI.

    text: the token as written; loc: its location (for errors); context_unit: the declared unit
    of the parameter it sets (None when unknown); context: one of ``SPICE_LINE``, ``X_LINE``,
    ``PARAM``, ``CONTROL``; name: the parameter's name for messages.
    """
    check_ascii_digits(text, loc)
    split = split_number(text)
    if split is None:
        raise InputError(f"{_q(text)} is not a number", loc,
                         "write a number such as 1e-3, 2.5k or 20kg, or {expression}")
    num, tail = split
    if not math.isfinite(num):
        raise InputError(f"{_q(text)} is out of range", loc, "write a finite number")
    scale_unit = context_unit.scale if context_unit is not None else 1.0
    if not tail:
        return Quantity(_finite(num * scale_unit, text, loc), None, text)
    if not (tail[0].isalpha() or tail[0] == "\u00b5"):
        raise InputError(f"{_q(text)} is not a number: unexpected {_q(tail)} after {fmt(num)}", loc,
                         "write a number such as 1e-3, 2.5k or 20kg, or {expression}")
    s_scale, suffix = spice_suffix(tail)
    spice_val = _finite(scaled(text, s_scale * scale_unit), text, loc)
    u = parse_unit(tail)
    ctx_dim = context_unit.dim if context_unit is not None else None
    if u is None:
        if context == X_LINE and tail.lower() != suffix.lower():
            want = f" (expected a unit of {context_unit.text})" if context_unit else ""
            raise InputError(f"{_q(tail)} in {_q(text)} is not a unit{want}", loc,
                             "write e.g. 20kg, 1.2MN/m, 30mm, or a plain SI number")
        return Quantity(spice_val, None, text)
    unit_val = _finite(scaled(text, u.scale), text, loc)
    pname = SUFFIX_NAMES.get(suffix.lower(), "")
    uname = _unit_name(u.dim)

    def ambiguous() -> InputError:
        spice_txt = fmt(scaled(text, s_scale))
        return InputError(
            f"{_q(text)} is ambiguous: SPICE reads {spice_txt} ({suffix} = {pname}) but the unit "
            f"reads {fmt(unit_val)} {uname}".rstrip() + _where(name, context_unit),
            loc,
            f"write {fmt(scaled(text, s_scale))} for the SPICE reading, or "
            f"{_unit_spelling(unit_val, uname)} for the unit reading")

    if len(tail) == 1 and suffix:
        if tail in _ALWAYS_AMBIGUOUS:
            raise ambiguous()
        if ctx_dim is not None and u.dim != ctx_dim:
            return Quantity(spice_val, None, text)       # the letter can only be the suffix
        if tail in _CONTEXT_AMBIGUOUS:
            if ctx_dim is None and context == PARAM:
                return Quantity(spice_val, None, text, (unit_val, u.dim))
            raise ambiguous()
    if math.isclose(scaled(text, s_scale), unit_val, rel_tol=1e-9, abs_tol=0.0):
        if ctx_dim is not None and u.dim != ctx_dim:
            raise _mismatch(text, tail, loc, name, context_unit)
        return Quantity(unit_val, u.dim, text)
    # the readings disagree
    if ctx_dim is not None and u.dim != ctx_dim:
        if context == X_LINE:
            raise _mismatch(text, tail, loc, name, context_unit)
        raise ambiguous()
    if context == X_LINE:
        return Quantity(unit_val, u.dim, text)
    if context == PARAM and ctx_dim is None and _mechanical(u.dim):
        return Quantity(unit_val, u.dim, text)
    raise ambiguous()


def _mechanical(dim: Dim) -> bool:
    """A mechanical dimension: involves mass or length and no electric current (N, kg, N/m,
    m/s, kg*m^2 but not ohm, V, F, H)."""
    return dim[3] == 0 and (dim[0] != 0 or dim[1] != 0)


def _mismatch(text: str, tail: str, loc: Loc | None, name: str | None,
              context_unit: Unit | None) -> InputError:
    assert context_unit is not None
    what = f"parameter {name}" if name else "the value"
    return InputError(f"unit {tail} does not match {what} [{context_unit.text}] in {_q(text)}",
                      loc, f"write the value in {context_unit.text} (a plain number is in "
                           f"{context_unit.text})")


def _finite(x: float, text: str, loc: Loc | None) -> float:
    if not math.isfinite(x):
        raise InputError(f"{_q(text)} is out of range", loc, "write a finite number")
    return x


def _unit_spelling(v: float, name: str) -> str:
    """How to write the unit reading ``v`` (SI) unambiguously: the plain SI number, or with
    ``meg`` for millions."""
    unit_txt = f" ({name})" if name else ""
    if 1e6 <= abs(v) < 1e9:
        return f"{fmt(v / 1e6)}meg or {fmt(v)}{unit_txt}"
    return f"{fmt(v)}{unit_txt}"


def dims_compatible(q: Quantity, u: Unit | None) -> bool:
    """Whether quantity ``q`` may set a value declared in unit ``u``."""
    return q.dim is None or u is None or q.dim == u.dim


def to_unit(q: Quantity, u: Unit | None, loc: Loc | None, name: str | None = None) -> float:
    """The SI value of ``q`` used for a value declared in unit ``u``: plain numbers are in ``u``
    (scaled to SI), dimensioned ones must match ``u``'s dimension."""
    if q.dim is None:
        if q.alt is not None and u is not None and q.alt[1] == u.dim:
            raise InputError(
                f"{_q(q.text)} is ambiguous for {('parameter ' + name) if name else 'a value'} "
                f"[{u.text}]: SPICE reads {fmt(q.value)} ({q.text[-1]} = "
                f"{SUFFIX_NAMES.get(q.text[-1].lower(), '')}) but the unit reads "
                f"{fmt(q.alt[0])} {_unit_name(q.alt[1])}", loc,
                f"write {fmt(q.value)} for the SPICE reading, or "
                f"{_unit_spelling(q.alt[0], _unit_name(q.alt[1]))} for the unit reading")
        return q.value * (u.scale if u is not None else 1.0)
    if u is not None and q.dim != u.dim:
        what = f"parameter {name}" if name else "the value"
        raise InputError(f"value {q.text or fmt(q.value)} has unit {_unit_name(q.dim) or '1'}"
                         f" which does not match {what} [{u.text}]", loc,
                         f"give {what} a value in {u.text}")
    return q.value
