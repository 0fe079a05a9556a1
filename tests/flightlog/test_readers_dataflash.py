"""ArduPilot DataFlash reader on the real logs in ../shared/data (numbers from SOURCE.md)."""

from __future__ import annotations

import numpy as np
import pytest
from _realdata import real

from navhealth.flightlog import FlightLogError, read_any

COPTER = "ardupilot-erlerobot-logs/pxf/copter/"
# file, IMU n, boot span, GPS fixes (Status >= 3, upper bound), first-fix date
CASES = [
    ("10-11-2014/105.BIN", 4795, (47.1, 143.0), 520, "2014-11-10"),
    ("26-11-2014/181.BIN", 6223, (35.3, 159.7), 675, "2014-11-26"),
    ("17-11-2014/119.BIN", 1150, (995.0, 1018.0), 125, "2014-11-17"),
]


def _rates(log):
    dt = np.diff(log.imu.t)
    return log.imu.dv[1:] / dt[:, None], log.imu.dtheta[1:] / dt[:, None]


@pytest.mark.parametrize(("rel", "n", "span", "n_gps", "day"), CASES)
def test_old_layout_copters(rel, n, span, n_gps, day):
    log = read_any(real(COPTER + rel))
    m = log.manifest
    assert m.extra["source_format"] == "ardupilot.dataflash"
    assert len(log.imu.t) == n
    assert m.extra["file_clock_start_s"] == pytest.approx(span[0], abs=0.06)
    assert log.duration_s == pytest.approx(span[1] - span[0], abs=0.15)
    assert m.imu_rate_hz == pytest.approx(50.0, rel=0.01)
    assert n_gps - 3 <= len(log.gnss.t) <= n_gps
    assert log.imu.t[0] == 0.0 and np.all(np.diff(log.imu.t) > 0)
    assert np.all(np.abs(log.gnss.lat_deg - 42.846) < 0.01)
    assert np.all(np.abs(log.gnss.lon_deg + 2.688) < 0.01)
    assert m.height_reference == "msl+unknown-constant"
    assert m.start_utc.startswith(day)
    assert m.aircraft_type == "multirotor"
    f, w = _rates(log)
    # on the ground before take-off: |f| ~ g with z ~ -g (FRD), gyro small
    head = log.imu.t[1:] < 1.0
    assert np.linalg.norm(f[head].mean(axis=0)) == pytest.approx(9.8, abs=0.5)
    assert f[head, 2].mean() < -9.0
    assert np.linalg.norm(w[head].mean(axis=0)) < 0.05
    assert m.initial.has_attitude and "ATT" in m.extra["initial_attitude_source"]


def test_181_gnss_fault_visible_in_the_read_log():
    log = read_any(real(COPTER + "26-11-2014/181.BIN"))
    t0 = log.manifest.extra["file_clock_start_s"]
    # SOURCE.md: Alt 318-826 m and speed up to 72 m/s in 91.9-159.6 s boot time
    fault = (log.gnss.t + t0 > 91.0) & (log.gnss.t + t0 < 160.0)
    assert log.gnss.alt_m[fault].max() > 800.0 and log.gnss.alt_m[~fault].max() < 600.0
    assert np.linalg.norm(log.gnss.v_n[fault], axis=1).max() > 60.0


def test_gps_velocity_is_ned_from_speed_course_vz():
    log = read_any(real(COPTER + "5-12-2014/218.BIN"))
    v = log.gnss.v_n
    pos_rate = np.gradient(np.radians(log.gnss.lat_deg), log.gnss.t) * 6.37e6
    assert np.corrcoef(pos_rate, v[:, 0])[0, 1] > 0.7  # north velocity ~ d(lat)/dt
    up_rate = np.gradient(log.gnss.alt_m, log.gnss.t)
    assert np.corrcoef(up_rate, -v[:, 2])[0, 1] > 0.3  # VZ is down-positive


def test_plane_10hz():
    log = read_any(real("ardupilot-erlerobot-logs/pxf/plane/4-12-2014/329.BIN"))
    assert len(log.imu.t) == 6144
    assert log.manifest.imu_rate_hz == pytest.approx(10.0, rel=0.01)
    assert log.manifest.aircraft_type == "fixed-wing"
    assert log.air is None  # planes of 2014 log no BARO


def test_modern_layout_test_bin():
    log = read_any(real("ardupilot-pymavlink/tests/test.BIN"))
    m = log.manifest
    assert len(log.imu.t) == 45 and len(log.gnss.t) == 5
    assert log.duration_s == pytest.approx(82.77 - 81.79, abs=0.02)
    assert m.start_utc.startswith("2017-10-29T01:47")
    assert log.gnss.sigma_pos is not None and m.extra["gnss_sigma_source"].startswith("GPA")
    assert log.gnss.lat_deg[0] == pytest.approx(-35.36263, abs=1e-4)


def test_log_cut_mid_flight_reads_as_the_shorter_log():
    # a recorder stopping mid-message is normal for DataFlash: the partial message is dropped
    full = real(COPTER + "26-11-2014/181.BIN").read_bytes()
    log = read_any(full[:300000])
    assert 0 < log.duration_s < 124.0 and len(log.imu.t) < 6223


@pytest.mark.parametrize("cut", [3, 500, 2000])
def test_truncated_dataflash_is_an_error_with_place(cut):
    blob = real(COPTER + "26-11-2014/181.BIN").read_bytes()[:cut]
    with pytest.raises(FlightLogError) as info:
        read_any(blob)
    probs = info.value.problems
    assert probs and all(p.member and p.member.startswith("upload.BIN") for p in probs)
