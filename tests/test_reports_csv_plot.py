"""CSV output (units in the header, round trip, uniform resampling) and PNG plots."""
from __future__ import annotations

import numpy as np
import pytest

from mechanet.errors import InputError
from mechanet.reports.csvout import interpolate, read_csv_result, write_csv
from mechanet.reports.plot import plot
from mechanet.solvers.result import Result


def _result():
    t = np.concatenate([[0.0], np.cumsum(np.linspace(1e-4, 3e-3, 400))])
    return Result("tran", t, {
        "v(out)": np.sin(2 * np.pi * 3 * t),
        "i(r1)": 1e-3 * np.cos(2 * np.pi * 3 * t),
        "vel(nut)": 0.2 * t,
        "pos(nut)": 0.1 * t * t,
        "f(xk)": -40.0 * np.exp(-t),
        "t(xg)": 1.5 * t,
        "w(shaft)": 100.0 * (1 - np.exp(-3 * t)),
    }, {"v(out)": "V", "i(r1)": "A", "vel(nut)": "m/s", "pos(nut)": "m", "f(xk)": "N",
        "t(xg)": "N*m", "w(shaft)": "rad/s"})


def test_csv_header_and_round_trip(tmp_path):
    r = _result()
    path = tmp_path / "out.csv"
    cols = write_csv(r, path)
    head = path.read_text().splitlines()[0].split(",")
    assert head[0] == "time [s]"
    assert "vel(nut) [m/s]" in head and "t(xg) [N*m]" in head and "v(out) [V]" in head
    assert cols == list(r.signals)
    back = read_csv_result(path)
    assert back.analysis == "tran"
    assert back.units == r.units
    np.testing.assert_allclose(back.t, r.t, rtol=1e-8)
    for k in r.signals:
        np.testing.assert_allclose(back[k], r[k], rtol=1e-8, atol=1e-300)


def test_csv_number_format(tmp_path):
    r = Result("tran", np.array([0.0, 1e-6, 1 / 3]), {"v(a)": np.array([1.0, np.pi, -2e-20])},
               {"v(a)": "V"})
    write_csv(r, tmp_path / "a.csv")
    rows = (tmp_path / "a.csv").read_text().splitlines()
    assert rows == ["time [s],v(a) [V]", "0,1", "1e-06,3.14159265", "0.333333333,-2e-20"]


def test_csv_probes_select_resolved_names(tmp_path):
    r = _result()
    cols = write_csv(r, tmp_path / "p.csv", probes=["VEL(nut)", "v(shaft)", "F(Xk)", "vel(nut)"])
    assert cols == ["vel(nut)", "w(shaft)", "f(xk)"]
    head = (tmp_path / "p.csv").read_text().splitlines()[0]
    assert head == "time [s],vel(nut) [m/s],w(shaft) [rad/s],f(xk) [N]"
    with pytest.raises(InputError, match="unknown signal"):
        write_csv(r, tmp_path / "x.csv", probes=["v(nowhere)"])


def test_interpolate_uniform_grid():
    r = _result()
    u = interpolate(r, 0.01)
    dt = np.diff(u.t)
    np.testing.assert_allclose(dt, 0.01, rtol=1e-9)
    assert u.t[0] == r.t[0] and u.t[-1] <= r.t[-1] + 1e-12
    assert r.t[-1] - u.t[-1] < 0.01
    # linear signals are reproduced exactly
    np.testing.assert_allclose(u["vel(nut)"], 0.2 * u.t, rtol=1e-12, atol=1e-15)
    assert u.units == r.units
    with pytest.raises(InputError):
        interpolate(r, 0.0)


def test_plot_writes_png(tmp_path):
    r = _result()
    path = plot(r, tmp_path / "all.png")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    # size: 9 in wide at 120 dpi
    import struct
    w, h = struct.unpack(">II", data[16:24])
    assert w == 1080 and h > 1000
    p2 = plot(r, tmp_path / "two.png", probes=["vel(nut)", "F(Xk)"], title="nut")
    w2, h2 = struct.unpack(">II", p2.read_bytes()[16:24])
    assert w2 == 1080 and h2 < h
    with pytest.raises(InputError):
        plot(r, tmp_path / "bad.png", probes=["v(zz)"])
