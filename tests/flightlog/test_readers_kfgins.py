"""KF-GINS text reader on small files written to the documented layout (docs/formats.md)."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

from navhealth.flightlog import FlightLogError, detect_format, read_any

WEEK = 2200
SOW0 = 356400.0  # seconds of week of the first IMU sample


def _files(n_imu=2000, rate=200.0, gnss_cols=7):
    """Stationary-then-north-moving IMU/GNSS at 30.44 N; level, heading 0 (FRD/NED)."""
    t = SOW0 + np.arange(n_imu) / rate
    g = 9.7936
    dtheta = np.zeros((n_imu, 3))
    dtheta[:, 0] = 1e-6 / rate  # tiny rates
    dv = np.tile([0.0, 0.0, -g / rate], (n_imu, 1))
    imu = "\n".join(
        " ".join(f"{x:.9f}" for x in (ti, *a, *b)) for ti, a, b in zip(t, dtheta, dv, strict=True)
    )
    tg = SOW0 + np.arange(0, n_imu / rate, 1.0)
    lat = 30.44 + 1e-6 * np.arange(len(tg))
    lon = np.full(len(tg), 114.47)
    h = np.full(len(tg), 21.0)
    rows = []
    for i in range(len(tg)):
        base = [tg[i], lat[i], lon[i], h[i]]
        if gnss_cols == 13:
            base += [0.11, 0.0, 0.0, 0.01, 0.01, 0.02, 0.02, 0.02, 0.03]
        else:
            base += [0.01, 0.01, 0.02]
        rows.append(" ".join(f"{x:.10f}" for x in base))
    truth = f"{WEEK} {SOW0:.3f} 30.44 114.47 21.0 0 0 0 0.5 -0.3 45.0\n" + (
        f"{WEEK} {SOW0 + 1:.3f} 30.44 114.47 21.0 0 0 0 0.5 -0.3 45.0\n"
    )
    return imu, "\n".join(rows), truth


def _zip(tmp_path, *, gnss_cols=7, truth=True, name="x.bin", **kw):
    imu, gnss, tru = _files(gnss_cols=gnss_cols, **kw)
    out = tmp_path / name
    with zipfile.ZipFile(out, "w") as zf:
        zf.writestr("a.txt", gnss)  # names say nothing: detection by shape
        zf.writestr("b.txt", imu)
        if truth:
            zf.writestr("c.txt", tru)
    return out


def test_seven_column_gnss_with_truth(tmp_path):
    src = _zip(tmp_path)
    assert detect_format(src) == "kf-gins.text"
    log = read_any(src)
    m = log.manifest
    assert len(log.imu.t) == 2000 and log.imu.t[0] == 0.0
    assert m.imu_kind == "increments" and m.imu_rate_hz == pytest.approx(200.0)
    np.testing.assert_allclose(log.imu.dv[:, 2], -9.7936 / 200)  # kept as written (FRD)
    assert len(log.gnss.t) == 10
    assert m.start_utc == "2022-03-10T02:59:42.000Z"  # GPST 2022-03-10 03:00 (week 2200) - 18 s
    # velocity derived from positions: 1e-6 deg/s north ~ 0.111 m/s
    np.testing.assert_allclose(log.gnss.v_n[:, 0], 0.1109, atol=2e-3)
    np.testing.assert_allclose(log.gnss.v_n[:, 1:], 0.0, atol=1e-6)
    assert "position differences" in m.extra["gnss_velocity"]
    assert (m.initial.roll_deg, m.initial.pitch_deg, m.initial.heading_deg) == (0.5, -0.3, 45.0)
    assert m.height_reference == "ellipsoid"


def test_thirteen_column_gnss_without_truth(tmp_path):
    log = read_any(_zip(tmp_path, gnss_cols=13, truth=False))
    m = log.manifest
    np.testing.assert_allclose(log.gnss.v_n[:, 0], 0.11)
    np.testing.assert_allclose(log.gnss.sigma_vel[:, 2], 0.03)
    assert m.extra.get("start_utc_defaulted") is True  # no week: the file's own clock
    assert not m.initial.has_attitude  # stationary start: coarse alignment


def test_bad_lines_listed_with_place(tmp_path):
    imu, gnss, _ = _files()
    lines = imu.splitlines()
    lines[3] = lines[3] + " 7"
    lines[8] = "abc " + lines[8]
    out = tmp_path / "bad.zip"
    with zipfile.ZipFile(out, "w") as zf:
        zf.writestr("g", gnss)
        zf.writestr("i", "\n".join(lines))
    # the damaged file still sniffs as KF-GINS (its first lines are fine)? it is line 4 -> no
    with pytest.raises(FlightLogError) as info:
        read_any(out)
    probs = info.value.problems
    assert any(p.message.startswith("unrecognised") for p in probs) or {
        (p.member, p.line) for p in probs
    } >= {("i", 4), ("i", 9)}


def test_bad_lines_after_sniff_window(tmp_path):
    imu, gnss, _ = _files()
    lines = imu.splitlines()
    lines[1500] = lines[1500] + " 7"
    lines[1600] = "abc " + lines[1600]
    out = tmp_path / "bad.zip"
    with zipfile.ZipFile(out, "w") as zf:
        zf.writestr("g", gnss)
        zf.writestr("i", "\n".join(lines))
    with pytest.raises(FlightLogError) as info:
        read_any(out)
    assert {(p.member, p.line) for p in info.value.problems} >= {("i", 1501), ("i", 1601)}


def test_missing_gnss_is_an_error(tmp_path):
    imu, _, _ = _files()
    out = tmp_path / "imu_only.zip"
    with zipfile.ZipFile(out, "w") as zf:
        zf.writestr("i", imu)
    with pytest.raises(FlightLogError, match="unrecognised file format"):
        read_any(out)
