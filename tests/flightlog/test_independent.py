"""A log written by hand with csv + zipfile, following docs/flightlog-v1.md (not the writer)."""

from __future__ import annotations

import csv
import io
import json
import math
import zipfile

import numpy as np
import pytest

from navhealth.flightlog import read_flightlog
from navhealth.kinematics.increments import rates_to_increments


def _csv(header, rows) -> bytes:
    buf = io.StringIO()
    w = csv.writer(buf)  # default dialect: CRLF line ends, str(float) values
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue().encode("utf-8")


def _zip(members) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, blob in members.items():
            zf.writestr(name, blob)
    return buf.getvalue()


def _manifest(kind: str, **initial_extra) -> bytes:
    return json.dumps(
        {
            "format": "navhealth.flightlog",
            "version": 1,
            "tail": "RA-89002",
            "flight_id": "RA-89002-0001",
            "start_utc": "2026-12-01T08:00:00Z",
            "imu": {"kind": kind, "rate_hz": 50},
            "initial": {"lat_deg": 45.0, "lon_deg": -73.5, "alt_m": 30, **initial_extra},
        }
    ).encode()


def test_hand_written_increments_log_with_reordered_columns_and_crlf():
    rate = 50
    imu_rows = []
    for k in range(300):  # 6 s at 50 Hz, stationary
        t = 0.02 * (k + 1)
        dth = 1e-6 * math.sin(k)
        # columns deliberately in another order than the document lists them
        imu_rows.append([0.0, 0.0, -9.806 * 0.02, t, 0.0, dth, 1e-5 * k])
    header = ["dthx", "dvy", "dvz", "t", "dthz", "dthy", "dvx"]
    gnss = [
        [0.1 * (k + 1), 45.0, -73.5, 30.0, 0.0, 0.0, 0.0, 1.5, 1.5, 3.0, 0.05, 0.05, 0.08]
        for k in range(50)
    ]
    air = [[0.5 * (k + 1), 25 + k] for k in range(10)]  # ints are numbers too
    blob = _zip(
        {
            "manifest.json": _manifest("increments"),  # no attitude: stationary start
            "imu.csv": _csv(header, imu_rows),
            "gnss.csv": _csv(
                [
                    "t",
                    "lat_deg",
                    "lon_deg",
                    "alt_m",
                    "vn",
                    "ve",
                    "vd",
                    "sn",
                    "se",
                    "sd",
                    "svn",
                    "sve",
                    "svd",
                ],
                gnss,
            ),
            "air.csv": _csv(["t", "baro_alt_m"], air),
        }
    )
    log = read_flightlog(blob)
    rows = np.array(imu_rows)
    assert log.imu.t.tolist() == rows[:, 3].tolist()
    assert log.imu.dv.tolist() == rows[:, [6, 1, 2]].tolist()
    assert log.imu.dtheta.tolist() == rows[:, [0, 5, 4]].tolist()
    assert log.manifest.imu_rate_hz == rate and log.manifest.imu_kind == "increments"
    assert log.manifest.initial.has_attitude is False
    assert log.gnss.sigma_pos.tolist() == [[1.5, 1.5, 3.0]] * 50
    assert log.air.baro_alt_m.tolist() == [float(25 + k) for k in range(10)]
    assert log.air.tas_mps is None and log.truth is None


def test_hand_written_rates_log_is_integrated_by_the_trapezoid_rule():
    rate = 50.0
    t = 0.02 * np.arange(1, 201)
    acc = np.column_stack([0.1 * t, np.zeros_like(t), -9.8 + 0.0 * t])  # linear in time
    gyr = np.column_stack([np.zeros_like(t), 0.01 * np.sin(t), np.full_like(t, 0.002)])
    rows = np.column_stack([t, acc, gyr]).tolist()
    blob = _zip(
        {
            "manifest.json": _manifest("rates", roll_deg=0, pitch_deg=0, heading_deg=90),
            "imu.csv": _csv(["t", "ax", "ay", "az", "wx", "wy", "wz"], rows),
            "gnss.csv": _csv(
                ["t", "lat_deg", "lon_deg", "alt_m", "vn", "ve", "vd"],
                [[1.0, 45.0, -73.5, 30.0, 0.0, 0.0, 0.0]],
            ),
        }
    )
    log = read_flightlog(blob)
    assert log.manifest.imu_kind == "rates"
    # closed forms: integral of 0.1 t over (t-dt, t] is 0.05 (t^2 - (t-dt)^2); the first row
    # is the rectangle f(t0) / rate
    dt = 0.02
    expect_dvx = 0.05 * (t[1:] ** 2 - t[:-1] ** 2)
    np.testing.assert_allclose(log.imu.dv[1:, 0], expect_dvx, rtol=1e-12)
    assert log.imu.dv[0, 0] == pytest.approx(0.1 * t[0] / rate, rel=1e-15)
    np.testing.assert_allclose(log.imu.dv[:, 2], -9.8 * dt, rtol=1e-12)
    np.testing.assert_allclose(log.imu.dtheta[:, 2], 0.002 * dt, rtol=1e-12)
    exact = 0.01 * (np.cos(t[:-1]) - np.cos(t[1:]))  # integral of 0.01 sin t
    err = np.abs(log.imu.dtheta[1:, 1] - exact)
    assert err.max() <= 0.01 * dt**3 / 12 * 1.0001  # |f''| <= 0.01: the documented bound
    inc = rates_to_increments(t, acc, gyr, rate)
    assert inc.dv.tobytes() == log.imu.dv.tobytes()


def test_rates_to_increments_validates_inputs():
    t = np.array([0.0, 0.01, 0.01])
    with pytest.raises(ValueError, match="strictly increasing"):
        rates_to_increments(t, np.zeros((3, 3)), np.zeros((3, 3)), 100.0)
    with pytest.raises(ValueError, match="shape|need"):
        rates_to_increments(t, np.zeros((3, 2)), np.zeros((3, 3)), 100.0)
    with pytest.raises(ValueError, match="rate_hz"):
        rates_to_increments([0.0, 0.01], np.zeros((2, 3)), np.zeros((2, 3)), 0.0)


def test_rates_form_implausible_values_are_per_sample():
    rows = [[0.02 * (k + 1), 0.0, 0.0, -9.8, 0.0, 0.0, 0.0] for k in range(100)]
    rows[10][1] = 250.0
    rows[20][6] = -25.0
    blob = _zip(
        {
            "manifest.json": _manifest("rates", roll_deg=0, pitch_deg=0, heading_deg=90),
            "imu.csv": _csv(["t", "ax", "ay", "az", "wx", "wy", "wz"], rows),
            "gnss.csv": _csv(
                ["t", "lat_deg", "lon_deg", "alt_m", "vn", "ve", "vd"],
                [[1.0, 45.0, -73.5, 30.0, 0.0, 0.0, 0.0]],
            ),
        }
    )
    from conftest import find, problems_of

    probs = problems_of(blob)
    find(probs, "implausible specific force", member="imu.csv", line=12, column="ax,ay,az")
    find(probs, "implausible angular rate", member="imu.csv", line=22, column="wx,wy,wz")
