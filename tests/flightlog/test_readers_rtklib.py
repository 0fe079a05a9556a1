"""RTKLIB .pos + IMU CSV + time-tag ZIP reader on the rtklibexplorer sets (SOURCE.md numbers)."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from _realdata import rtklib_zip

from navhealth.flightlog import FlightLogError, read_any


def _rates(log):
    dt = np.diff(log.imu.t)
    return log.imu.dv[1:] / dt[:, None], log.imu.dtheta[1:] / dt[:, None]


def test_drive(tmp_path):
    log = read_any(rtklib_zip(tmp_path, "drive"))
    m = log.manifest
    # SOURCE.md: 54858 rows (1138 exact repeats), 548.73 s from 19:34:21.854 GPST, 99.97 Hz
    assert m.extra["imu_rows_raw"] == 54858
    assert m.extra["imu_repeated_rows_dropped"] == 1138
    assert len(log.imu.t) == 54858 - 1138
    assert log.duration_s == pytest.approx(548.73, abs=0.02)
    assert m.imu_rate_hz == pytest.approx(100.0, rel=0.01)
    assert m.start_utc == "2025-07-08T19:34:03.854Z"  # GPST - 18 s
    # GNSS: 2197 epochs from 19:34:18.499 GPST, the ones inside the IMU span kept
    t0_gnss = 18.499 - 21.854
    tg = t0_gnss + 0.25 * np.arange(2197)
    n_inside = int(np.sum((tg >= 0) & (tg <= 548.73)))
    assert len(log.gnss.t) == n_inside
    assert np.median(np.diff(log.gnss.t)) == pytest.approx(0.25, abs=1e-3)
    assert np.all((log.gnss.lat_deg > 40.0959) & (log.gnss.lat_deg < 40.1027))
    assert np.max(np.linalg.norm(log.gnss.v_n[:, :2], axis=1)) == pytest.approx(16.3, abs=0.3)
    assert m.height_reference == "msl+unknown-constant"
    assert np.median(log.gnss.sigma_pos[:, 0]) == pytest.approx(0.0099, abs=1e-4)
    # units/frames: |f| mean 1.020 g; after the [180, 0, 180] mounting z reads -g at rest
    f, w = _rates(log)
    assert np.mean(np.linalg.norm(f, axis=1)) == pytest.approx(1.020 * 9.80665, abs=0.05)
    assert np.mean(f[:100, 2]) == pytest.approx(-1.004 * 9.80665, abs=0.1)
    # yaw rate (low-frequency turning) keeps the raw std 9.3 deg/s; at rest the gyro is small
    assert np.degrees(np.std(w[:, 2])) == pytest.approx(9.3, rel=0.05)
    assert np.linalg.norm(w[:100].mean(axis=0)) < 0.02
    assert m.lever_arm_m == (0.0, 0.05, 0.0)
    assert m.initial.has_attitude and "GNSS course" in m.extra["initial_attitude_source"]
    assert abs(m.initial.pitch_deg) < 10 and abs(m.initial.roll_deg) < 10


def test_walk_without_options_takes_flu(tmp_path):
    log = read_any(rtklib_zip(tmp_path, "walk", options=False))
    m = log.manifest
    assert m.extra["imu_rows_raw"] == 20455
    assert log.duration_s == pytest.approx(134.27, abs=0.02)
    assert m.start_utc == "2025-08-28T17:30:22.961Z"
    assert "FLU" in m.extra["imu_axes"]
    f, _ = _rates(log)
    assert np.mean(f[:100, 2]) < -9.0
    assert not m.initial.has_attitude  # walking: never 3 m/s, so coarse alignment
    assert m.extra["gnss_q_counts"] == {"1": 349, "2": 187}


def test_missing_member_and_broken_pos_listed(tmp_path):
    src = rtklib_zip(tmp_path, "walk")
    with zipfile.ZipFile(src) as zf:
        parts = {n: zf.read(n) for n in zf.namelist()}
    pos = parts["m2"].decode().splitlines()
    pos[5] = pos[5][:40]  # a cut solution line
    pos[9] = pos[9].replace("40.0966", "4x.0966", 1)
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(bad, "w") as zf:
        zf.writestr("m2", "\n".join(pos))
        zf.writestr("m3", parts["m3"])
        zf.writestr("m1", parts["m1"])
    with pytest.raises(FlightLogError) as info:
        read_any(bad)
    lines = sorted(p.line for p in info.value.problems if p.member == "m2")
    assert lines == [6, 10]
    nobody = tmp_path / "noimu.zip"
    with zipfile.ZipFile(nobody, "w") as zf:
        zf.writestr("m2", parts["m2"])
        zf.writestr("m3", parts["m3"])
    with pytest.raises(FlightLogError, match="lacks the raw IMU CSV"):
        read_any(nobody)
