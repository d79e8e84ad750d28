"""The value-reading rule (mechanet.netlist.values): SPICE suffixes vs SI units."""
from __future__ import annotations

import pytest

from mechanet.errors import InputError, Loc
from mechanet.netlist.values import (CONTROL, PARAM, SPICE_LINE, X_LINE, Quantity, read_value,
                                     to_unit)
from mechanet.units import unit

L = Loc("t.cir", 3, 7)
KG = (1, 0, 0, 0, 0)


def rv(text, u=None, ctx=PARAM, name="p"):
    return read_value(text, L, unit(u) if u else None, ctx, name)


@pytest.mark.parametrize("text,value", [
    ("1e-3", 1e-3), (".5", 0.5), ("-2", -2.0), ("1.5e+3k", 1.5e6), ("10k", 1e4),
    ("1meg", 1e6), ("1MEG", 1e6), ("2.2u", 2.2e-6), ("3n", 3e-9), ("4p", 4e-12),
    ("1f", 1e-15), ("10u", 1e-5), ("+7", 7.0), ("10Volts", 10.0),
])
def test_spice_reading_plain(text, value):
    q = rv(text, ctx=SPICE_LINE)
    assert q.value == value


@pytest.mark.parametrize("text", ["2g", "1F", "30m", "5t"])
def test_lone_letter_ambiguous_without_context(text):
    with pytest.raises(InputError) as e:
        rv(text, ctx=CONTROL)
    assert "ambiguous" in e.value.message and "SPICE reads" in e.value.message
    assert "unit reads" in e.value.message
    assert e.value.loc == L


def test_2g_names_giga_and_gram():
    with pytest.raises(InputError) as e:
        rv("2g", "kg", X_LINE, "m")
    msg = e.value.message
    assert "2e9" in msg and "giga" in msg and "0.002 kg" in msg


def test_1F_names_femto_and_farad():
    with pytest.raises(InputError) as e:
        rv("1F", "F", SPICE_LINE, "c")
    assert "1e-15" in e.value.message and "femto" in e.value.message and "1 F" in e.value.message


def test_30m_length_context_is_ambiguous():
    with pytest.raises(InputError) as e:
        rv("30m", "m", X_LINE, "lead")
    assert "0.03" in e.value.message and "30 m" in e.value.message


def test_30m_on_resistor_is_milliohm():
    q = rv("30m", "ohm", SPICE_LINE, "r")
    assert q.value == 0.03 and q.dim is None


def test_5t_mass_context_ambiguous_else_tera():
    with pytest.raises(InputError) as e:
        rv("5t", "kg", X_LINE, "m")
    assert "5e12" in e.value.message and "5000 kg" in e.value.message
    assert rv("5t", "ohm", SPICE_LINE, "r").value == 5e12


@pytest.mark.parametrize("text,u,value", [
    ("10uF", "F", 1e-5), ("1kohm", "ohm", 1000.0), ("30mm", "m", 0.03), ("5ms", "s", 0.005),
    ("10V", "V", 10.0),
])
def test_readings_agree(text, u, value):
    q = rv(text, u, SPICE_LINE if u != "m" else X_LINE)
    assert q.value == pytest.approx(value, rel=1e-15)
    assert q.dim == unit(u).dim


def test_agreeing_unit_of_wrong_dimension():
    with pytest.raises(InputError) as e:
        rv("10mV", "ohm", SPICE_LINE, "r")
    assert e.value.message.startswith("unit mV does not match parameter r [ohm]")


@pytest.mark.parametrize("text,u,value", [
    ("20kg", "kg", 20.0), ("1.2MN/m", "N/m", 1.2e6), ("0.01kg*m^2", "kg*m^2", 0.01),
    ("2kN*s/m", "N*s/m", 2000.0), ("10N", "N", 10.0), ("100rpm", "rad/s", 10.471975511965976),
])
def test_xline_disagreement_uses_unit(text, u, value):
    q = rv(text, u, X_LINE)
    assert q.value == pytest.approx(value, rel=1e-12)


def test_xline_unit_of_other_dimension():
    with pytest.raises(InputError) as e:
        rv("20kg", "N/m", X_LINE, "k")
    assert "unit kg does not match parameter k [N/m]" in e.value.message


def test_xline_non_unit_tail():
    with pytest.raises(InputError) as e:
        rv("20kgs", "kg", X_LINE, "m")
    assert "not a unit" in e.value.message


@pytest.mark.parametrize("text,spice,unitv", [
    ("1Mohm", "0.001", "1e6"), ("10MHz", "0.01", "1e7"),
])
def test_spice_line_disagreement_names_both(text, spice, unitv):
    with pytest.raises(InputError) as e:
        rv(text, None if "Hz" in text else "ohm", SPICE_LINE, "r")
    msg = e.value.message
    assert f"'{text}' is ambiguous" in msg and spice in msg and unitv in msg
    assert "meg" in e.value.hint


def test_mass_as_capacitor_disagreement():
    with pytest.raises(InputError) as e:
        rv("20kg", "kg", SPICE_LINE, "c")
    assert "20000" in e.value.message and "20 kg" in e.value.message


def test_param_mechanical_unit_kept_with_dimension():
    q = rv("20kg", None, PARAM)
    assert q.value == 20.0 and q.dim == KG
    q = rv("1.2MN/m", None, PARAM)
    assert q.value == 1.2e6
    assert to_unit(q, unit("N/m"), L, "k") == 1.2e6
    with pytest.raises(InputError) as e:
        to_unit(rv("20kg"), unit("N/m"), L, "k")
    assert "does not match parameter k [N/m]" in e.value.message


def test_param_electrical_disagreement_is_error():
    with pytest.raises(InputError):
        rv("1Mohm", None, PARAM)


def test_param_lone_m_deferred_to_use():
    q = rv("5.85m", None, PARAM)
    assert q.value == 0.00585
    assert to_unit(q, unit("H"), L, "l") == 0.00585
    with pytest.raises(InputError) as e:
        to_unit(q, unit("m"), L, "lead")
    assert "ambiguous" in e.value.message


@pytest.mark.parametrize("text", ["abc", "1.2.3", "3-4", "--1", "", "1e999"])
def test_not_a_number(text):
    with pytest.raises(InputError) as e:
        rv(text)
    assert e.value.loc == L


def test_plain_number_takes_declared_unit_scale():
    assert to_unit(Quantity(2.0), unit("mm"), L) == pytest.approx(0.002)
    assert rv("2", "mm", X_LINE).value == pytest.approx(0.002)


def test_kelvin_letter_on_resistor_is_kilo():
    assert rv("5K", "ohm", SPICE_LINE, "r").value == 5e3
