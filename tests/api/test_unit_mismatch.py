"""Issue 16 L: an upload whose IMU is in g or deg/s (proved by the log's own magnitudes) is
422 ``invalid_flight_log`` naming the channel, and nothing is stored (SQLite and PostgreSQL)."""

from __future__ import annotations

import dataclasses
import functools
import tempfile
from pathlib import Path

import numpy as np
import pytest

from navhealth.storage import RawStore

from .helpers import make_org, table_counts, upload


@functools.lru_cache(maxsize=4)
def _scaled_zip(accel: float, gyro: float) -> bytes:
    from navhealth.flightlog import write_flightlog
    from navhealth.simulation import simulate_flight

    log = simulate_flight(duration_s=600.0, seed=7, tail="UNIT-API")
    log = dataclasses.replace(
        log, imu=dataclasses.replace(log.imu, dv=log.imu.dv * accel, dtheta=log.imu.dtheta * gyro)
    )
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "f.zip"
        write_flightlog(path, log)
        return path.read_bytes()


CASES = {
    "accel_in_g": (1 / 9.80665, 1.0, "dvx,dvy,dvz", "in g, not m/s^2"),
    "gyro_in_deg_per_s": (1.0, float(np.degrees(1.0)), "dthx,dthy,dthz", "in deg/s, not rad/s"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_unit_mismatch_is_422_and_nothing_is_stored(client, settings, case):
    accel, gyro, column, text = CASES[case]
    _, key = make_org(settings.database_url)
    rows, files = table_counts(settings.database_url), RawStore(settings.data_dir).files()
    r = upload(client, key, _scaled_zip(accel, gyro))
    assert r.status_code == 422, r.text[:500]
    body = r.json()
    assert body["error"] == "invalid_flight_log"
    (p,) = body["problems"]
    assert (p["member"], p["column"]) == ("imu.csv", column) and text in p["message"]
    assert table_counts(settings.database_url) == rows
    assert RawStore(settings.data_dir).files() == files
