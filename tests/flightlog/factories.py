"""Synthetic flight logs and hand-made archives for the flight-log tests (no simulator)."""

from __future__ import annotations

import io
import json
import zipfile
from typing import Any

import numpy as np

from navhealth.flightlog import (
    AirData,
    FlightLog,
    GnssData,
    ImuData,
    Initial,
    Manifest,
    Truth,
)

G = 9.81  # close enough to normal gravity for a stationary start (limit 0.2 m/s^2)


def make_log(
    duration_s: float = 20.0,
    imu_rate: float = 100.0,
    gnss_rate: float = 10.0,
    *,
    seed: int = 0,
    attitude: bool = True,
    sigma: bool = False,
    air: bool = False,
    tas: bool = False,
    truth: bool = False,
) -> FlightLog:
    """A plausible log: stationary-ish IMU plus noise, GNSS near Moscow, random float64 data."""
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * imu_rate))
    t = 1.0 + np.arange(n) / imu_rate  # starts at 1 s after start_utc
    dt = 1.0 / imu_rate
    f = np.array([0.0, 0.0, -G]) + rng.normal(scale=0.01, size=(n, 3))
    w = rng.normal(scale=1e-3, size=(n, 3))
    imu = ImuData(t=t, dv=f * dt, dtheta=w * dt)
    m = int(round(duration_s * gnss_rate))
    tg = t[0] + np.arange(m) / gnss_rate
    gnss = GnssData(
        t=tg,
        lat_deg=55.75 + rng.normal(scale=1e-5, size=m),
        lon_deg=37.6 + rng.normal(scale=1e-5, size=m),
        alt_m=180.0 + rng.normal(scale=1.0, size=m),
        v_n=rng.normal(scale=0.05, size=(m, 3)),
        sigma_pos=rng.uniform(1.0, 3.0, size=(m, 3)) if sigma else None,
        sigma_vel=rng.uniform(0.01, 0.1, size=(m, 3)) if sigma else None,
    )
    air_data = None
    if air:
        air_data = AirData(
            t=tg.copy(),
            baro_alt_m=170.0 + rng.normal(size=m),
            tas_mps=rng.uniform(0.0, 3.0, size=m) if tas else None,
        )
    truth_data = None
    if truth:
        truth_data = Truth(
            t=t.copy(),
            lat_deg=55.75 + rng.normal(scale=1e-6, size=n),
            lon_deg=37.6 + rng.normal(scale=1e-6, size=n),
            alt_m=180.0 + rng.normal(size=n),
            v_n=rng.normal(scale=0.01, size=(n, 3)),
            euler_deg=rng.uniform(-10, 10, size=(n, 3)),
            accel_err=rng.normal(scale=1e-3, size=(n, 3)),
            gyro_err=rng.normal(scale=1e-6, size=(n, 3)),
        )
    initial = Initial(
        lat_deg=55.75,
        lon_deg=37.6,
        alt_m=180.0,
        roll_deg=0.1 if attitude else None,
        pitch_deg=0.2 if attitude else None,
        heading_deg=30.0 if attitude else None,
    )
    manifest = Manifest(
        tail="RA-89001",
        flight_id="RA-89001-0042",
        start_utc="2026-12-01T08:00:00Z",
        imu_kind="increments",
        imu_rate_hz=imu_rate,
        initial=initial,
        imu_serial="IMU-123",
        gnss_serial="GNSS-456",
        gnss_rate_hz=gnss_rate,
        aircraft_type="generic-jet",
    )
    return FlightLog(manifest=manifest, imu=imu, gnss=gnss, air=air_data, truth=truth_data)


def manifest_doc(**changes: Any) -> dict[str, Any]:
    """A valid manifest dict (DESIGN section 4 example); ``changes`` override top-level keys
    (a value of ``None`` deletes the key)."""
    doc: dict[str, Any] = {
        "format": "navhealth.flightlog",
        "version": 1,
        "tail": "RA-89001",
        "flight_id": "RA-89001-0042",
        "start_utc": "2026-12-01T08:00:00Z",
        "aircraft_type": "generic-jet",
        "imu": {"serial": "IMU-123", "kind": "increments", "frame": "FRD", "rate_hz": 100},
        "gnss": {"serial": "GNSS-456", "rate_hz": 10, "lever_arm_m": [0, 0, 0]},
        "initial": {
            "lat_deg": 55.75,
            "lon_deg": 37.6,
            "alt_m": 180.0,
            "vn": 0,
            "ve": 0,
            "vd": 0,
            "roll_deg": 0.1,
            "pitch_deg": 0.2,
            "heading_deg": 30.0,
        },
    }
    for k, v in changes.items():
        if v is None:
            doc.pop(k, None)
        else:
            doc[k] = v
    return doc


def imu_rows(n: int = 500, rate: float = 100.0, seed: int = 1) -> list[list[str]]:
    """Stationary increment rows as strings (t from 0.01 s)."""
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate
    rows = []
    for k in range(n):
        dv = (np.array([0.0, 0.0, -G]) + rng.normal(scale=0.01, size=3)) * dt
        dth = rng.normal(scale=1e-3, size=3) * dt
        rows.append([repr((k + 1) * dt)] + [repr(float(x)) for x in (*dv, *dth)])
    return rows


def gnss_rows(n: int = 50, rate: float = 10.0) -> list[list[str]]:
    return [[repr((k + 1) / rate), "55.75", "37.6", "180.0", "0.0", "0.0", "0.0"] for k in range(n)]


IMU_HEADER = ["t", "dvx", "dvy", "dvz", "dthx", "dthy", "dthz"]
GNSS_HEADER = ["t", "lat_deg", "lon_deg", "alt_m", "vn", "ve", "vd"]


def csv_text(header: list[str], rows: list[list[str]]) -> str:
    return "\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n"


def make_zip(members: dict[str, bytes | str], *, method: int = zipfile.ZIP_DEFLATED) -> bytes:
    """Archive of the given members (str is UTF-8 encoded), in the given order."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=method) as zf:
        for name, blob in members.items():
            zf.writestr(name, blob.encode() if isinstance(blob, str) else blob)
    return buf.getvalue()


def good_members(**changes: bytes | str | None) -> dict[str, bytes | str]:
    """Members of a valid small log (hand-written text); ``changes`` replace or drop members."""
    members: dict[str, bytes | str] = {
        "manifest.json": json.dumps(manifest_doc()),
        "imu.csv": csv_text(IMU_HEADER, imu_rows()),
        "gnss.csv": csv_text(GNSS_HEADER, gnss_rows()),
    }
    for k, v in changes.items():
        k = k.replace("_", ".", 1) if k.endswith(("_csv", "_json")) else k
        if v is None:
            members.pop(k, None)
        else:
            members[k] = v
    return members
