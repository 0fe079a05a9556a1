"""``navhealth demo``: seed a demo organisation, user and API key, and a few demo flights.

Idempotent: what exists is kept. The API key is shown once when created and kept in
``<data dir>/demo-credentials.txt`` (mode 600) so later runs can print it again; this is a
demo convenience, never done for real keys. Flights are simulated from the demo fleet plan
(``navhealth.simulation.demo_fleet_plan``), registered through the service layer exactly as an
upload is, and analysed in this process (or left queued for the server with ``analyze=False``).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

from sqlalchemy import select

DEMO_ORG = "demo"
DEMO_USER = "demo"
DEMO_PASSWORD = "navhealth-demo"
DEMO_KEY_NAME = "demo-ground-station"
#: (tail index, flight index) of the demo plan uploaded by default, in this order
DEMO_FLIGHTS = [(0, 0), (1, 0), (2, 0), (0, 1), (1, 1), (2, 1)]


def _simulate(plan: Any, i: int, j: int) -> Any:
    from datetime import datetime, timedelta

    from navhealth.simulation import simulate_flight

    tail = plan.tail(i)
    t0 = datetime.fromisoformat(plan.start_utc) + timedelta(days=j, hours=i)
    return simulate_flight(
        duration_s=plan.flight_duration(i, j),
        seed=plan.flight_seed(i, j),
        imu_hz=plan.imu_hz,
        gnss_hz=plan.gnss_hz,
        true_model=plan.true_model(i, j),
        faults=list(plan.faults.get((i, j), ())),
        tail=tail,
        flight_id=f"{tail}-{j + 1:04d}",
        start_utc=t0.strftime("%Y-%m-%dT%H:%M:%SZ"),
        imu_serial=f"IMU-SIM-{i + 1:04d}",
        gnss_serial=f"GNSS-SIM-{i + 1:04d}",
    )


def seed_demo(settings: Any, *, flights: int = 3, analyze: bool = True) -> str:
    """Create what is missing of the demo; returns the text to print (credentials included)."""
    from navhealth.accounts import service as accounts
    from navhealth.accounts.models import ApiKey, Org, User
    from navhealth.all_models import import_models
    from navhealth.db import check_migrated, make_engine, make_sessionmaker
    from navhealth.flightlog import write_flightlog
    from navhealth.flights import service as flights_service
    from navhealth.flights import tasks
    from navhealth.flights.inspector import inspect_inline
    from navhealth.flights.models import Flight
    from navhealth.simulation import demo_fleet_plan
    from navhealth.storage import RawStore

    import_models()
    engine = make_engine(settings.database_url)
    check_migrated(engine)
    sessions = make_sessionmaker(engine)
    store = RawStore(settings.data_dir)
    cred_file = Path(settings.data_dir) / "demo-credentials.txt"
    lines = []
    with sessions.begin() as s:
        org = s.scalar(select(Org).where(Org.name == DEMO_ORG)) or accounts.create_org(
            s, name=DEMO_ORG
        )
        if s.scalar(select(User).where(User.username == DEMO_USER)) is None:
            accounts.create_user(
                s, org=org, username=DEMO_USER, password=DEMO_PASSWORD, role="admin"
            )
        key_row = s.scalar(
            select(ApiKey).where(
                ApiKey.org_id == org.id, ApiKey.name == DEMO_KEY_NAME, ApiKey.revoked_at.is_(None)
            )
        )
        key = None
        if key_row is not None and cred_file.is_file():
            key = cred_file.read_text().strip() or None
        if key is None:
            if key_row is not None:
                accounts.revoke_api_key(s, key_id=key_row.id)
            _, key = accounts.create_api_key(
                s, org=org, name=DEMO_KEY_NAME, scopes=["upload", "read"]
            )
            cred_file.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(cred_file, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            with os.fdopen(fd, "w") as f:
                f.write(key + "\n")
        org_id = org.id
    plan = demo_fleet_plan()
    queued: list[str] = []
    for i, j in DEMO_FLIGHTS[: max(0, min(flights, len(DEMO_FLIGHTS)))]:
        fid = f"{plan.tail(i)}-{j + 1:04d}"
        with sessions() as s:
            if s.scalar(select(Flight).where(Flight.org_id == org_id, Flight.flight_id == fid)):
                continue
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"{fid}.zip"
            write_flightlog(path, _simulate(plan, i, j))
            writer = store.writer()
            writer.write(path.read_bytes())
            upload = writer.finish()
        with sessions.begin() as s:
            out = flights_service.register_upload(
                s,
                org_id=org_id,
                store=store,
                upload=upload,
                fields={},
                idempotency_key=None,
                uploaded_by="demo",
                max_attempts=settings.max_attempts,
                dispatch=queued.append,
                inspect=inspect_inline,  # a one-off seeding process: read in place
            )
        lines.append(f"uploaded {fid}: flight {out.flight.id}, job {out.job.id}")
    if analyze and queued:
        ctx = tasks.init_context(settings)
        for job_id in queued:
            lines.append(f"analysed job {job_id}: {tasks.run_job(job_id, ctx)}")
    engine.dispose()
    lines += [
        "demo credentials (development only):",
        f"  organisation: {DEMO_ORG}",
        f"  user: {DEMO_USER}  password: {DEMO_PASSWORD}",
        f"  API key ({DEMO_KEY_NAME}, upload+read): {key}",
    ]
    return "\n".join(lines)
