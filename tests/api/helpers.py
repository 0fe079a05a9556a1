"""Shared helpers of the service tests: databases built by migrations, factories, waiting."""

from __future__ import annotations

import functools
import io
import os
import secrets
import time
from pathlib import Path
from typing import Any

from sqlalchemy import create_engine, inspect, text
from sqlalchemy.engine import make_url

from navhealth.config import Settings
from navhealth.db import make_engine, make_sessionmaker, migrate

PG_ENV = "NAVHEALTH_TEST_DATABASE_URL"


def backends() -> list[str]:
    return ["sqlite", "postgresql"] if os.environ.get(PG_ENV) else ["sqlite"]


def new_database(kind: str, tmp: Path) -> tuple[str, Any]:
    """A fresh, migrated database; returns (url, drop callable)."""
    if kind == "sqlite":
        url = f"sqlite:///{tmp / 'navhealth.db'}"
        migrate(url)
        return url, lambda: None
    base = os.environ[PG_ENV]
    name = f"navhealth_t_{secrets.token_hex(4)}"
    admin = create_engine(base, isolation_level="AUTOCOMMIT")
    with admin.connect() as c:
        c.execute(text(f'CREATE DATABASE "{name}"'))
    url = make_url(base).set(database=name).render_as_string(hide_password=False)
    migrate(url)

    def drop() -> None:
        with admin.connect() as c:
            c.execute(
                text("SELECT pg_terminate_backend(pid) FROM pg_stat_activity WHERE datname = :n"),
                {"n": name},
            )
            c.execute(text(f'DROP DATABASE IF EXISTS "{name}"'))
        admin.dispose()

    return url, drop


def service_settings(url: str, data_dir: Path, **over: Any) -> Settings:
    values: dict[str, Any] = {
        "database_url": url,
        "data_dir": data_dir,
        "queue": "local",
        "pool_workers": 1,
        "cookie_secure": False,
        "secret_key": "test-secret",
        "job_stale_s": 4.0,
        "sweep_interval_s": 1.0,
        "max_attempts": 3,
        # tests opt in to calibration jobs (and a reduced size): test_calibration_jobs.py
        "calibrate_on_demand": False,
    }
    values.update(over)
    return Settings(**values)


def table_counts(url: str) -> dict[str, int]:
    engine = make_engine(url)
    try:
        names = [n for n in inspect(engine).get_table_names() if n != "alembic_version"]
        with engine.connect() as c:
            return {n: c.execute(text(f'SELECT COUNT(*) FROM "{n}"')).scalar_one() for n in names}
    finally:
        engine.dispose()


@functools.lru_cache(maxsize=32)
def flight_zip(
    seed: int = 1,
    *,
    duration_s: float = 600.0,
    tail: str = "T-0001",
    flight_id: str | None = None,
    imu_serial: str = "IMU-T-1",
    start_utc: str = "2026-12-01T08:00:00Z",
) -> bytes:
    """A real simulated flight log (format v1) as bytes, cached per arguments."""
    import tempfile

    from navhealth.flightlog import write_flightlog
    from navhealth.simulation import simulate_flight

    log = simulate_flight(
        duration_s=duration_s,
        seed=seed,
        tail=tail,
        flight_id=flight_id or f"{tail}-{seed:04d}",
        imu_serial=imu_serial,
        start_utc=start_utc,
    )
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "f.zip"
        write_flightlog(p, log)
        return p.read_bytes()


def make_org(url: str, *, scopes: tuple[str, ...] = ("upload", "read"), users: dict | None = None):
    """A new organisation with one API key; returns (org_id, key)."""
    from navhealth.accounts import service
    from navhealth.all_models import import_models

    import_models()
    engine = make_engine(url)
    try:
        with make_sessionmaker(engine).begin() as s:
            org = service.create_org(s, name=f"org-{secrets.token_hex(4)}")
            _, key = service.create_api_key(s, org=org, name="station", scopes=list(scopes))
            for username, (password, role) in (users or {}).items():
                service.create_user(s, org=org, username=username, password=password, role=role)
            return org.id, key
    finally:
        engine.dispose()


def auth(key: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {key}"}


def upload(client, key: str, data: bytes, **kw: Any):
    files = {"file": ("flight.zip", io.BytesIO(data), "application/zip")}
    headers = {**auth(key), **kw.pop("headers", {})}
    return client.post("/api/v1/flights", files=files, headers=headers, **kw)


def wait_job(client, key: str, job_id: str, timeout: float = 120.0, until=("succeeded", "failed")):
    t0 = time.monotonic()
    while True:
        r = client.get(f"/api/v1/jobs/{job_id}", headers=auth(key))
        assert r.status_code == 200, r.text
        body = r.json()
        if body["status"] in until:
            return body
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"job {job_id} still {body} after {timeout} s")
        time.sleep(0.2)


# --- short flights for the likelihood identification (tests/api/test_identification.py) -------

#: accel z: true tau x8 the prior of the manifests, and a bias of 0.5 mg (5x mid-grade's, in
#: both models: only tau is mis-modelled) that the vertical channel (GNSS height and vertical
#: velocity) observes well within minutes; at mid-grade's 0.1 mg two 10-minute flights do not
#: always tell 50 s from 400 s (seeds 121 + 122 did not)
ID_PRIOR_TAU, ID_TRUE_TAU, ID_ACCEL_Z_SIGMA = 50.0, 400.0, 5e-3
ID_SERIAL, ID_TAIL = "IMU-ID-1", "ID-0001"


def _accel_z_model(tau_s: float):
    from navhealth.sensor_model import default_model

    model = default_model().with_taus({"accel_z": tau_s})
    model.axis("accel_z").bias_sigma = ID_ACCEL_Z_SIGMA
    return model


def identification_prior():
    return _accel_z_model(ID_PRIOR_TAU)


def identification_flights(
    tmp: Path,
    seeds: tuple[int, ...] = (101, 102),
    *,
    tail: str = ID_TAIL,
    serial: str = ID_SERIAL,
    true_tau_s: float = ID_TRUE_TAU,
) -> list[Path]:
    """10-minute flights (50 Hz IMU, 5 Hz GNSS) of one IMU whose accel z has tau 400 s, with a
    50 s prior in their manifests (:data:`ID_PRIOR_TAU` ...); ``true_tau_s = ID_PRIOR_TAU``
    gives correctly modelled flights (nothing to adopt: fewer passes)."""
    import dataclasses

    from navhealth.flightlog import write_flightlog
    from navhealth.simulation import simulate_flight

    out = []
    for n, seed in enumerate(seeds):
        log = simulate_flight(
            duration_s=600.0, seed=seed, imu_hz=50.0, gnss_hz=5.0, tail=tail,
            flight_id=f"{tail}-{seed}", imu_serial=serial,
            start_utc=f"2026-12-{n + 1:02d}T08:00:00Z",
            true_model=_accel_z_model(true_tau_s),
        )  # fmt: skip
        manifest = dataclasses.replace(log.manifest, sensor_model=identification_prior().to_dict())
        path = tmp / f"{tail}-{seed}.zip"
        write_flightlog(path, dataclasses.replace(log, manifest=manifest))
        out.append(path)
    return out
