"""Issue 16 L: logs in g instead of m/s^2 or deg/s instead of rad/s are refused when the
log's own magnitudes prove it, warned about when they only suggest it (flightlog.units)."""

from __future__ import annotations

import dataclasses
import functools
import io
import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from factories import make_log, make_zip

from navhealth.flightlog import FlightLogError, detect, read_any, write_flightlog
from navhealth.flightlog.units import WARNINGS_KEY, check_units, log_unit_evidence

G0 = 9.80665


@functools.lru_cache(maxsize=2)
def _flight(seed: int = 1):
    """A simulated 10-minute maneuvering flight (take-off, turns, landing), rad/s and m/s^2."""
    from navhealth.simulation import simulate_flight

    return simulate_flight(duration_s=600.0, seed=seed, tail="UNIT-1")


def _scaled(log, *, accel: float = 1.0, gyro: float = 1.0):
    imu = dataclasses.replace(log.imu, dv=log.imu.dv * accel, dtheta=log.imu.dtheta * gyro)
    return dataclasses.replace(log, imu=imu)


def _written(tmp_path, log):
    path = tmp_path / "f.zip"
    write_flightlog(path, log)
    return path


def _evidence(log):
    return log_unit_evidence(log)


def test_normal_flight_is_accepted_without_warnings(tmp_path):
    log = read_any(_written(tmp_path, _flight()))
    assert WARNINGS_KEY not in log.manifest.extra
    ev = _evidence(log)
    assert ev.errors == [] and ev.warnings == []
    assert ev.median_force == pytest.approx(ev.gravity, rel=0.05)
    assert 0.5 <= ev.gyro_slope <= 1.0 and ev.gyro_correlation > 0.95  # cos(bank) ~ 0.7-0.8
    assert np.degrees(ev.turning_rad) > 90


def test_accelerometer_in_g_is_refused_naming_the_columns(tmp_path):
    with pytest.raises(FlightLogError) as err:
        read_any(_written(tmp_path, _scaled(_flight(), accel=1 / G0)))
    (p,) = err.value.problems
    assert (p.member, p.column) == ("imu.csv", "dvx,dvy,dvz")
    assert p.message.startswith("accelerometer: median |specific force| over the log is 1 m/s^2")
    assert "the channel is in g, not m/s^2" in p.message


def test_gyro_in_deg_per_s_is_refused_naming_the_columns(tmp_path):
    with pytest.raises(FlightLogError) as err:
        read_any(_written(tmp_path, _scaled(_flight(), gyro=np.degrees(1.0))))
    (p,) = err.value.problems
    assert (p.member, p.column) == ("imu.csv", "dthx,dthy,dthz")
    assert "the channel is in deg/s, not rad/s" in p.message
    slope = float(p.message.split(" x the GNSS track")[0].rsplit(" ", 1)[1])
    assert 20 <= slope <= 60  # 57.3 x the rad/s slope of ~0.7


def test_rate_form_log_is_checked_too(tmp_path):
    """``imu_kind = rates`` (ax..wz columns): the same proof, on the rate columns."""
    path = _written(tmp_path, _scaled(_flight(), gyro=np.degrees(1.0)))
    with zipfile.ZipFile(path) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    doc = json.loads(members["manifest.json"])
    doc["imu"]["kind"] = "rates"
    members["manifest.json"] = json.dumps(doc)
    imu = np.loadtxt(io.BytesIO(members["imu.csv"]), delimiter=",", skiprows=1)
    imu[:, 1:] *= doc["imu"]["rate_hz"]  # constant-rate increments -> rates
    text = io.StringIO()
    np.savetxt(text, imu, delimiter=",", fmt="%.17g", header="t,ax,ay,az,wx,wy,wz", comments="")
    members["imu.csv"] = text.getvalue()
    with pytest.raises(FlightLogError) as err:
        read_any(make_zip(members))
    assert [p.column for p in err.value.problems] == ["wx,wy,wz"]


def test_both_wrong_gives_both_problems(tmp_path):
    with pytest.raises(FlightLogError) as err:
        read_any(_written(tmp_path, _scaled(_flight(), accel=1 / G0, gyro=np.degrees(1.0))))
    assert [p.column for p in err.value.problems] == ["dvx,dvy,dvz", "dthx,dthy,dthz"]


def test_suggestive_accelerometer_scale_is_a_warning_kept_for_the_report(tmp_path):
    """Half-scale accelerometer (median |f| ~ 4.9 m/s^2): wrong, but not the g signature."""
    log = read_any(_written(tmp_path, _scaled(_flight(), accel=0.5)))
    (w,) = log.manifest.extra[WARNINGS_KEY]
    assert w.startswith("accelerometer:") and "0.50 x local gravity" in w


def test_high_median_rate_without_turns_is_a_warning_then_proof():
    """No GNSS turns (stationary log): a median |omega| of 2 rad/s is suggestive, of 8 proof."""
    log = make_log(duration_s=20.0)
    n = log.imu.t.size
    for rate, errors, warnings in ((2.0, 0, 1), (8.0, 1, 0)):
        w = np.tile([0.0, 0.0, rate], (n, 1)) / 100.0  # 100 Hz increments
        ev = check_units(
            log.imu.t, log.imu.dv, w, log.gnss.t, log.gnss.v_n, rate_hz=100.0,
            lat_deg=55.75, alt_m=180.0,
        )  # fmt: skip
        assert (len(ev.errors), len(ev.warnings)) == (errors, warnings), ev
        assert (ev.errors + ev.warnings)[0].startswith("gyro: median |angular rate|")
        assert ev.turning_rad == 0.0


def test_stationary_factory_log_and_short_logs_are_not_judged():
    log = make_log(duration_s=20.0)
    ev = _evidence(log)
    assert ev.errors == [] and ev.warnings == [] and np.isnan(ev.gyro_slope)
    short = make_log(duration_s=5.0)
    assert np.isnan(_evidence(_scaled(short, accel=1 / G0)).median_force)


def test_foreign_formats_are_checked_by_read_any(monkeypatch):
    """A reader other than v1 (here a stand-in) gets the same check; the problem has no member."""
    bad = _scaled(_flight(), accel=1 / G0)
    entry = ("test.format", lambda head, path: head == b"FAKE", lambda data, limits: bad)
    monkeypatch.setattr(detect, "READERS", [*detect.READERS[:1], entry])
    with pytest.raises(FlightLogError) as err:
        read_any(b"FAKE")
    (p,) = err.value.problems
    assert p.member is None and p.message.startswith("accelerometer:")


def test_check_units_validates_its_inputs():
    with pytest.raises(ValueError, match="need t"):
        check_units(np.zeros(3), np.zeros((2, 3)), np.zeros((3, 3)), np.zeros(1),
                    np.zeros((1, 3)), rate_hz=1.0, lat_deg=0.0, alt_m=0.0)  # fmt: skip
    with pytest.raises(ValueError, match="rate_hz"):
        check_units(np.zeros(3), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(1),
                    np.zeros((1, 3)), rate_hz=0.0, lat_deg=0.0, alt_m=0.0)  # fmt: skip


def test_cli_validate_prints_the_reason(tmp_path):
    path = _written(tmp_path, _scaled(_flight(), gyro=np.degrees(1.0)))
    r = subprocess.run(
        [sys.executable, "-m", "navhealth.cli", "validate", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode != 0
    out = r.stdout + r.stderr
    assert "imu.csv, column dthx,dthy,dthz: gyro:" in out and "deg/s, not rad/s" in out
