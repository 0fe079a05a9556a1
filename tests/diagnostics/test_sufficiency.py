"""Logs too short to judge carry ``insufficient_data``: a record shorter than the F_S window has
no sensor statistic, a channel with fewer than 4 N updates could never be found failed; the
state stays what it was (a flag, not a fourth state), and the CLI summary says so."""

from __future__ import annotations

import dataclasses as dc
import functools
import inspect

import pytest

from navhealth.diagnostics.decision import channel_state
from navhealth.diagnostics.sensors import WINDOW_S
from navhealth.diagnostics.sufficiency import FAILED_WINDOWS, channel_needs, mark_insufficient

AXES = ("accel_x", "gyro_z")


def test_failed_rule_windows_match_the_channel_decision():
    assert inspect.signature(channel_state).parameters["k_failed"].default == FAILED_WINDOWS
    assert channel_needs(30) == 120


def test_mark_insufficient_per_unit_and_reasons():
    sensors = {
        "accel_x": {"state": "serviceable", "F_S_max": 2.1},
        "gyro_z": {"state": "serviceable", "F_S_max": None},
        "gnss": {"state": "serviceable"},
    }
    channels = {"gnss_pos_n": {"n_updates": 600}, "gnss_vel_n": {"n_updates": 119}}
    reasons = mark_insufficient(
        sensors, channels, imu_axes=AXES, window_s=120.0, N=30, duration_s=600.0
    )
    assert [sensors[k]["insufficient_data"] for k in ("accel_x", "gyro_z", "gnss")] == [
        False,
        True,
        True,  # one of its channels has too few updates
    ]
    assert channels["gnss_pos_n"]["insufficient_data"] is False
    assert channels["gnss_vel_n"]["insufficient_data"] is True
    assert reasons == [
        "gyro_z: no 120 s F_S window with enough testable epochs",
        "gnss_vel_n: 119 updates, fewer than the 120 (4 windows of N = 30) its failed rule needs",
    ]
    assert sensors["gyro_z"]["state"] == "serviceable"  # the state is left alone
    sensors = {"accel_x": {"F_S_max": None}, "gyro_z": {"F_S_max": float("nan")}}
    reasons = mark_insufficient(sensors, {}, imu_axes=AXES, window_s=120.0, N=30, duration_s=6.0)
    assert reasons == [
        "record of 6.0 s is shorter than the 120 s F_S window: no sensor statistic "
        "(accel_x, gyro_z)"
    ]


@functools.lru_cache(maxsize=1)
def _full_log():
    from navhealth.simulation import simulate_flight

    return simulate_flight(duration_s=600.0, seed=5, imu_hz=50.0, gnss_hz=5.0)


def crop(log, seconds: float):
    """The first ``seconds`` of a flight log (IMU and GNSS; no truth, no air data)."""
    t0 = log.imu.t[0]
    ki = log.imu.t <= t0 + seconds
    kg = log.gnss.t <= t0 + seconds
    g = log.gnss
    gnss = dc.replace(
        g,
        t=g.t[kg],
        lat_deg=g.lat_deg[kg],
        lon_deg=g.lon_deg[kg],
        alt_m=g.alt_m[kg],
        v_n=g.v_n[kg],
        sigma_pos=None if g.sigma_pos is None else g.sigma_pos[kg],
        sigma_vel=None if g.sigma_vel is None else g.sigma_vel[kg],
    )
    imu = dc.replace(log.imu, t=log.imu.t[ki], dv=log.imu.dv[ki], dtheta=log.imu.dtheta[ki])
    return dc.replace(log, imu=imu, gnss=gnss, truth=None, air=None)


@pytest.mark.parametrize("seconds", [1.0, 6.0])
def test_a_log_of_seconds_is_flagged_not_called_serviceable_silently(seconds):
    from navhealth.cli import _summary_table
    from navhealth.cycle import analyze_flight
    from navhealth.sensor_model import SENSORS, default_model

    doc = analyze_flight(crop(_full_log(), seconds), default_model()).to_json()
    assert doc["insufficient_data"] is True
    assert all(doc["sensors"][s]["insufficient_data"] for s in SENSORS)
    assert all(c["insufficient_data"] for c in doc["channels"].values())
    assert doc["sensors"]["gnss"]["insufficient_data"] is True
    assert f"shorter than the {WINDOW_S:.0f} s F_S window" in doc["insufficient_data_reasons"][0]
    assert doc["summary"]["state"] == "serviceable"  # a flag beside the state
    text = _summary_table(doc)
    assert "INSUFFICIENT DATA" in text.splitlines()[0]
    assert "insufficient data: record of" in text


def test_a_log_past_the_windows_is_judged():
    from navhealth.cycle import analyze_flight
    from navhealth.sensor_model import default_model

    doc = analyze_flight(crop(_full_log(), 300.0), default_model()).to_json()
    for name, s in doc["sensors"].items():
        if name in ("gnss", "baro"):
            continue
        # the flag is exactly "this axis has no F_S"
        assert s["insufficient_data"] is (s["F_S_max"] is None), name
    assert not any(c["insufficient_data"] for c in doc["channels"].values())
    assert doc["insufficient_data"] is bool(doc["insufficient_data_reasons"])
