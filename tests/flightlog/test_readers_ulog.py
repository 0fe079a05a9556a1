"""PX4 ULog reader on the real logs in ../shared/data (numbers from their SOURCE.md)."""

from __future__ import annotations

import numpy as np
import pytest
from _realdata import real

from navhealth.flightlog import FlightLogError, read_any
from navhealth.flightlog.limits import DEFAULT_LIMITS
from navhealth.flightlog.readers import read_ulog

SMALL = "px4-pyulog/test/sample_log_small.ulg"
ESC = "px4-ulog-rs/tests/fixtures/esc_status_log.ulg"
INDOOR = "px4-ulog-rs/tests/fixtures/quadrotor_local.ulg"


def _rates(log):
    dt = np.diff(log.imu.t)
    return log.imu.dv[1:] / dt[:, None], log.imu.dtheta[1:] / dt[:, None]


def test_sample_log_small_counts_units_frames_clock():
    log = read_ulog(real(SMALL), DEFAULT_LIMITS)
    m = log.manifest
    # SOURCE.md: 1298 IMU samples over 20.327 ... 26.823 s, 32 GPS fixes (fix 3), one 161 ms gap
    assert len(log.imu.t) == 1298
    assert log.imu.t[0] == 0.0 and np.all(np.diff(log.imu.t) > 0)
    assert log.duration_s == pytest.approx(26.823 - 20.327, abs=2e-3)
    assert len(log.gnss.t) == 32
    assert m.extra["imu_max_gap_s"] == pytest.approx(0.161, abs=2e-3)
    assert m.extra["file_clock_start_s"] == pytest.approx(20.327, abs=1e-3)
    assert m.imu_kind == "increments"  # averages x integral_dt
    f, w = _rates(log)
    # vehicle nearly still: |f| ~ g (mean 9.62 per SOURCE), z down reads -g in FRD, gyro small
    assert np.mean(np.linalg.norm(f, axis=1)) == pytest.approx(9.62, abs=0.1)
    assert np.median(f[:, 2]) < -9.0
    assert np.max(np.linalg.norm(w, axis=1)) < 0.03
    # GNSS: Trondheim, ellipsoidal 102.9 ... 106.8 m, |v| <= 0.27 m/s
    assert np.all((log.gnss.lat_deg > 63.41704) & (log.gnss.lat_deg < 63.41707))
    assert np.all((log.gnss.lon_deg > 10.40821) & (log.gnss.lon_deg < 10.40823))
    assert np.all((log.gnss.alt_m > 102.8) & (log.gnss.alt_m < 106.9))
    assert np.max(np.linalg.norm(log.gnss.v_n[:, :2], axis=1)) < 0.3
    assert m.height_reference == "ellipsoid"
    assert log.gnss.sigma_pos is not None and np.median(log.gnss.sigma_pos[:, 2]) > 0
    # one clock: first fix UTC 06:30:58.600, 0.145 s after the first IMU sample
    assert m.start_utc.startswith("2021-04-21T06:30:58.4")
    assert log.gnss.t[0] == pytest.approx(20.472 - 20.327, abs=2e-3)
    assert m.initial.has_attitude and "vehicle_attitude" in m.extra["initial_attitude_source"]
    assert abs(m.initial.roll_deg) < 10 and abs(m.initial.pitch_deg) < 10
    assert log.air is not None and len(log.air.t) > 50


def test_esc_status_low_rate_imu_gnss_dgps():
    log = read_any(real(ESC))
    # SOURCE.md: 341 IMU samples 5080.904 ... 5120.453 s (8.6 Hz), 179 GPS fixes (4 = DGPS)
    assert len(log.imu.t) == 341
    assert log.duration_s == pytest.approx(5120.453 - 5080.904, abs=2e-3)
    assert log.manifest.imu_kind == "rates"  # integrals cover 4 ms of each ~100 ms step
    assert 170 <= len(log.gnss.t) <= 179  # fixes outside the IMU span are dropped
    assert np.all((log.gnss.lat_deg > 47.3563) & (log.gnss.lat_deg < 47.3566))
    assert np.all((log.gnss.alt_m > 472.0) & (log.gnss.alt_m < 482.8))
    assert log.manifest.start_utc.startswith("2019-05-13T14:09:1")
    f, _ = _rates(log)
    assert np.median(f[:, 2]) < -5.0  # hovering: mean z = -10.59 m/s^2 (FRD)


def test_indoor_log_without_fix_is_a_clear_error():
    with pytest.raises(FlightLogError) as info:
        read_any(real(INDOOR))
    (p,) = info.value.problems
    assert p.member == "quadrotor_local.ulg:vehicle_gps_position"
    assert "lacks usable GNSS fixes" in p.message and "926" in p.message


@pytest.mark.parametrize("cut", [7, 3000, 20000])
def test_truncated_ulog_is_an_error_with_place(tmp_path, cut):
    blob = real(SMALL).read_bytes()[:cut]
    with pytest.raises(FlightLogError) as info:
        read_any(blob)
    assert info.value.problems and all(p.message for p in info.value.problems)
    assert any("upload.ulg" in (p.member or "") for p in info.value.problems)


def test_bad_magic_is_not_ulog():
    blob = b"ULog\x01\x00\x00" + real(SMALL).read_bytes()[7:2000]
    with pytest.raises(FlightLogError, match="unrecognised file format"):
        read_any(blob)
