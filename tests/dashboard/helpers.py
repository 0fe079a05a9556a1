"""Shared helpers of the dashboard tests: a migrated database, two organisations, real flights."""

from __future__ import annotations

import functools
import io
import re
import secrets
import tempfile
import time
from pathlib import Path
from typing import Any

from navhealth.all_models import import_models
from navhealth.config import Settings
from navhealth.db import make_engine, make_sessionmaker, migrate

PASSWORD = "dashboard-pw-1"


def settings_for(tmp: Path, **over: Any) -> Settings:
    url = f"sqlite:///{tmp / 'navhealth.db'}"
    migrate(url)
    values: dict[str, Any] = {
        "database_url": url,
        "data_dir": tmp / "data",
        "queue": "local",
        "pool_workers": 1,
        "cookie_secure": False,
        "secret_key": "dashboard-test-secret",
        "job_stale_s": 30.0,
        "sweep_interval_s": 0.0,
        # tests opt in to calibration jobs (and a reduced size): test_calibration_jobs.py
        "calibrate_on_demand": False,
    }
    values.update(over)
    return Settings(**values)


def make_org(url: str, users: dict[str, str]) -> tuple[str, str]:
    """A new organisation with users ``{username: role}`` (password PASSWORD) and an API key."""
    from navhealth.accounts import service

    import_models()
    engine = make_engine(url)
    try:
        with make_sessionmaker(engine).begin() as s:
            org = service.create_org(s, name=f"org-{secrets.token_hex(4)}")
            _, key = service.create_api_key(s, org=org, name="station", scopes=["upload", "read"])
            for username, role in users.items():
                service.create_user(s, org=org, username=username, password=PASSWORD, role=role)
            return org.id, key
    finally:
        engine.dispose()


@functools.lru_cache(maxsize=16)
def flight_zip(
    seed: int,
    *,
    tail: str,
    day: int,
    duration_s: float = 600.0,
    faults: tuple[str, ...] = (),
    imu_serial: str = "IMU-D-1",
) -> bytes:
    from navhealth.flightlog import write_flightlog
    from navhealth.simulation import simulate_flight

    log = simulate_flight(
        duration_s=duration_s,
        seed=seed,
        tail=tail,
        flight_id=f"{tail}-{day:04d}",
        imu_serial=imu_serial,
        start_utc=f"2026-11-{day:02d}T08:00:00Z",
        faults=list(faults),
        imu_hz=50.0,
        gnss_hz=5.0,
    )
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "f.zip"
        write_flightlog(p, log)
        return p.read_bytes()


def upload(client: Any, key: str, data: bytes) -> dict[str, Any]:
    files = {"file": ("flight.zip", io.BytesIO(data), "application/zip")}
    r = client.post("/api/v1/flights", files=files, headers={"Authorization": f"Bearer {key}"})
    assert r.status_code in (200, 202), r.text
    return r.json()


def wait_jobs(client: Any, key: str, job_ids: list[str], timeout: float = 180.0) -> None:
    t0 = time.monotonic()
    for job in job_ids:
        while True:
            r = client.get(f"/api/v1/jobs/{job}", headers={"Authorization": f"Bearer {key}"})
            body = r.json()
            if body["status"] in ("succeeded", "failed"):
                assert body["status"] == "succeeded", body
                break
            assert time.monotonic() - t0 < timeout, f"job {job} still {body}"
            time.sleep(0.2)


def login(client: Any, username: str, password: str = PASSWORD) -> str:
    """Sign in through the login form; returns the session's CSRF token (from a page)."""
    client.cookies.clear()
    r = client.get("/login")
    token = re.search(r'name="csrf_token" value="([^"]+)"', r.text).group(1)
    r = client.post(
        "/login",
        data={"username": username, "password": password, "csrf_token": token, "next": "/"},
        follow_redirects=False,
    )
    assert r.status_code == 303, r.text
    page = client.get("/")
    return re.search(r'name="csrf_token" value="([^"]+)"', page.text).group(1)


@functools.lru_cache(maxsize=4)
def short_flight_zip(seconds: float, *, tail: str, seed: int = 7) -> bytes:
    """The first ``seconds`` of a simulated flight as a v1 log (too short to judge)."""
    import dataclasses as dc

    from navhealth.flightlog import write_flightlog
    from navhealth.simulation import simulate_flight

    log = simulate_flight(
        duration_s=600.0,
        seed=seed,
        tail=tail,
        flight_id=f"{tail}-short",
        start_utc="2026-11-20T08:00:00Z",
        imu_hz=50.0,
        gnss_hz=5.0,
    )
    t0 = log.imu.t[0]
    ki, g = log.imu.t <= t0 + seconds, log.gnss
    kg = g.t <= t0 + seconds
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
    short = dc.replace(log, imu=imu, gnss=gnss, truth=None, air=None)
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "f.zip"
        write_flightlog(p, short)
        return p.read_bytes()
