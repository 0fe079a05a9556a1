"""Issue 16 M1: concurrent first uploads of a new tail (PostgreSQL) create one aircraft, no 500."""

from __future__ import annotations

import json
import secrets
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from sqlalchemy import func, select, text
from tests.flightlog.factories import good_members, make_zip, manifest_doc

from navhealth.db import make_engine, make_sessionmaker

from .helpers import PG_ENV, make_org, upload, wait_job


@pytest.fixture
def pg_settings(settings):
    if not settings.database_url.startswith("postgresql"):
        pytest.skip(f"the race needs PostgreSQL (SQLite's write lock serialises); set {PG_ENV}")
    return settings


def test_second_insert_of_a_new_tail_reads_the_first(pg_settings):
    """Deterministic: B's INSERT waits on A's uncommitted row, then finds it after A commits."""
    from navhealth.accounts.models import Org
    from navhealth.fleet import service as fleet
    from navhealth.fleet.models import Aircraft

    url = pg_settings.database_url
    org_id, _ = make_org(url)
    tail = f"RACE-{secrets.token_hex(3)}"
    engine = make_engine(url)
    try:
        sessions = make_sessionmaker(engine)
        assert sessions().get(Org, org_id) is not None
        a = sessions()
        fleet.get_or_create_aircraft(a, org_id=org_id, tail=tail)  # flushed, not committed
        got: dict[str, object] = {}

        def second() -> None:
            try:
                with sessions.begin() as b:
                    got["id"] = fleet.get_or_create_aircraft(b, org_id=org_id, tail=tail).id
            except Exception as exc:  # the defect: IntegrityError uq_aircraft_org_id_tail
                got["error"] = exc

        t = threading.Thread(target=second)
        t.start()
        with engine.connect() as c:  # wait until B is blocked on A's row, so the race is real
            t0 = time.monotonic()
            while not c.execute(text("SELECT count(*) FROM pg_locks WHERE NOT granted")).scalar():
                assert time.monotonic() - t0 < 10, "the second insert never waited"
                time.sleep(0.02)
        a.commit()
        a.close()
        t.join(10)
        assert "error" not in got, got.get("error")
        with sessions() as s:
            ids = s.scalars(
                select(Aircraft.id).where(Aircraft.org_id == org_id, Aircraft.tail == tail)
            ).all()
        assert ids == [got["id"]]
    finally:
        engine.dispose()


def test_parallel_first_uploads_of_a_new_tail(client, pg_settings):
    from navhealth.fleet.models import Aircraft, SensorUnit

    url = pg_settings.database_url
    _, key = make_org(url)
    tail = f"PAR-{secrets.token_hex(3)}"
    logs = [
        make_zip(
            good_members(manifest_json=json.dumps(manifest_doc(tail=tail, flight_id=f"{tail}-{i}")))
        )
        for i in range(4)
    ]
    with ThreadPoolExecutor(4) as pool:
        answers = list(pool.map(lambda b: upload(client, key, b), logs))
    assert [r.status_code for r in answers] == [202] * 4, [r.text for r in answers]
    for r in answers:  # let the analyses end before the test database goes
        wait_job(client, key, r.json()["job"])
    engine = make_engine(url)
    try:
        with make_sessionmaker(engine)() as s:
            ac = s.scalars(select(Aircraft).where(Aircraft.tail == tail)).all()
            assert len(ac) == 1
            n_units = s.scalar(
                select(func.count())
                .select_from(SensorUnit)
                .where(SensorUnit.aircraft_id == ac[0].id, SensorUnit.kind == "imu")
            )
            assert n_units == 1  # one IMU serial: one unit, not one per racing upload
    finally:
        engine.dispose()
