"""Issue 16 H3: re-analysis keeps the engineers' advisory actions, re-linked and with history."""

from __future__ import annotations

import functools
import secrets
import tempfile
from pathlib import Path

from sqlalchemy import select

from navhealth.db import make_engine, make_sessionmaker

from .helpers import auth, make_org, upload, wait_job


@functools.lru_cache(maxsize=2)
def faulty_zip(tail: str) -> bytes:
    """A short flight whose accelerometer steps by 30 sigma: the analysis raises an advisory."""
    from navhealth.flightlog import write_flightlog
    from navhealth.simulation import simulate_flight

    log = simulate_flight(
        duration_s=600.0,
        seed=41,
        tail=tail,
        flight_id=f"{tail}-0001",
        imu_serial=f"IMU-{tail}",
        start_utc="2026-12-02T08:00:00Z",
        faults=["accel_x:step:200:30sigma"],
        imu_hz=50.0,
        gnss_hz=5.0,
    )
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "f.zip"
        write_flightlog(p, log)
        return p.read_bytes()


def _advisories(url: str, flight: str) -> list:
    from navhealth.flights.models import Advisory

    engine = make_engine(url)
    try:
        with make_sessionmaker(engine)() as s:
            return list(s.scalars(select(Advisory).where(Advisory.flight_id == flight)))
    finally:
        engine.dispose()


def _login(client, username: str, password: str) -> dict[str, str]:
    r = client.post("/api/v1/session", json={"username": username, "password": password})
    assert r.status_code == 200, r.text
    return {"X-CSRF-Token": r.json()["csrf_token"]}


def test_reprocessing_keeps_and_relinks_actions(client, settings):
    tail = f"EV-{secrets.token_hex(2)}"
    user = f"eng-{secrets.token_hex(3)}"
    _, key = make_org(settings.database_url, users={user: ("correct horse 1", "engineer")})
    r = upload(client, key, faulty_zip(tail))
    assert r.status_code == 202, r.text
    flight = r.json()["flight"]
    assert wait_job(client, key, r.json()["job"])["status"] == "succeeded"
    before = _advisories(settings.database_url, flight)
    assert before, "the faulty flight raised an advisory"
    adv = before[0]
    client.cookies.clear()
    try:
        csrf = _login(client, user, "correct horse 1")
        r = client.post(
            f"/api/v1/advisories/{adv.id}/actions",
            json={"kind": "maintenance", "note": "accelerometer replaced"},
            headers=csrf,
        )
        assert r.status_code == 201, r.text
        action = r.json()
        assert action["flight"] == flight and action["sensor"] == adv.sensor
        r = client.post(f"/api/v1/aircraft/{tail}/reprocess", headers=csrf)
        assert r.status_code == 202, r.text
        (job,) = r.json()["jobs"]
    finally:
        client.cookies.clear()
    assert wait_job(client, key, job)["status"] == "succeeded"

    after = _advisories(settings.database_url, flight)
    assert after and {a.id for a in after}.isdisjoint({a.id for a in before})  # all replaced
    r = client.get(f"/api/v1/flights/{flight}/actions", headers=auth(key))
    assert r.status_code == 200, r.text
    (kept,) = r.json()
    assert kept["id"] == action["id"] and kept["note"] == "accelerometer replaced"
    new = {a.id: a for a in after}[kept["advisory"]]  # linked to the new analysis's advisory
    assert new.sensor == adv.sensor
    assert kept["relinked_at"] is not None
    assert kept["advisory_at_action"]["text"] == adv.text  # what the engineer acted on


def test_action_without_a_matching_advisory_stays_on_its_flight(client, settings):
    """A re-analysis that no longer flags the sensor unlinks the action but keeps it."""
    from navhealth.dashboard.fleet_queries import open_advisory_counts
    from navhealth.flights import service
    from navhealth.flights.models import AdvisoryAction, Flight

    tail = f"EW-{secrets.token_hex(2)}"
    _, key = make_org(settings.database_url)
    r = upload(client, key, faulty_zip(tail))
    flight_id = r.json()["flight"]
    assert wait_job(client, key, r.json()["job"])["status"] == "succeeded"
    engine = make_engine(settings.database_url)
    try:
        sessions = make_sessionmaker(engine)
        with sessions.begin() as s:
            adv = _advisories(settings.database_url, flight_id)[0]
            s.add(AdvisoryAction(advisory_id=adv.id, kind="acknowledge", note="seen"))
        with sessions.begin() as s:
            flight = s.get_one(Flight, flight_id)
            report = dict(service.get_report(s, org_id=flight.org_id, flight_id=flight_id))
            report["advisories"] = []
            job = service.latest_job(s, flight_id=flight_id)
            service.store_results(
                s,
                flight=flight,
                job=job,
                report=report,
                series=None,
                model_source="test",
                model_version_id=None,
            )
        with sessions() as s:
            (act,) = s.scalars(select(AdvisoryAction).where(AdvisoryAction.flight_id == flight_id))
            assert act.advisory_id is None and act.note == "seen"
            assert act.advisory_data["sensor"] == adv.sensor
            # the dashboard's open-advisory count copes with an unlinked action (NOT IN + NULL)
            flight = s.get_one(Flight, flight_id)
            assert open_advisory_counts(s, org_id=flight.org_id) == {}
    finally:
        engine.dispose()
    (listed,) = client.get(f"/api/v1/flights/{flight_id}/actions", headers=auth(key)).json()
    assert listed["advisory"] is None and listed["sensor"] == adv.sensor


def test_reanalysis_keeps_a_model_updated_advisory_and_its_action(client, settings):
    """A ``model_updated`` advisory is the service's, not the analysis's: a re-analysis of its
    flight keeps it (same id) with its action still linked, and replaces only the others."""
    from navhealth.flights import service
    from navhealth.flights.models import Advisory, AdvisoryAction, Flight

    tail = f"EM-{secrets.token_hex(2)}"
    _, key = make_org(settings.database_url)
    r = upload(client, key, faulty_zip(tail))
    flight_id = r.json()["flight"]
    assert wait_job(client, key, r.json()["job"])["status"] == "succeeded"
    analysis_ids = {a.id for a in _advisories(settings.database_url, flight_id)}
    assert analysis_ids
    engine = make_engine(settings.database_url)
    try:
        sessions = make_sessionmaker(engine)
        with sessions.begin() as s:
            upd = Advisory(flight_id=flight_id, sensor="accel_x", severity="info", text="m",
                           data={"kind": "model_updated", "state": None, "version": 2})  # fmt: skip
            s.add(upd)
            s.flush()
            upd_id = upd.id
            s.add(AdvisoryAction(advisory_id=upd_id, kind="acknowledge", note="model seen"))
        with sessions.begin() as s:
            flight = s.get_one(Flight, flight_id)
            report = dict(service.get_report(s, org_id=flight.org_id, flight_id=flight_id))
            service.store_results(
                s, flight=flight, job=service.latest_job(s, flight_id=flight_id), report=report,
                series=None, model_source="test", model_version_id=None,
            )  # fmt: skip
        with sessions() as s:
            (act,) = s.scalars(select(AdvisoryAction).where(AdvisoryAction.flight_id == flight_id))
            assert act.advisory_id == upd_id and act.relinked_at is None
    finally:
        engine.dispose()
    after = {a.id: a for a in _advisories(settings.database_url, flight_id)}
    assert upd_id in after and after[upd_id].data["kind"] == "model_updated"
    rest = set(after) - {upd_id}
    assert rest and rest.isdisjoint(analysis_ids)  # the analysis's own advisories replaced


def test_migration_0003_backfills_existing_actions(tmp_path):
    """Actions recorded before 0003 get their flight, sensor and advisory snapshot."""
    from datetime import datetime

    from alembic import command

    from navhealth.accounts.models import Org
    from navhealth.all_models import import_models
    from navhealth.db import alembic_config, migrate
    from navhealth.fleet.models import Aircraft
    from navhealth.flights.models import Advisory, AdvisoryAction, Flight

    url = f"sqlite:///{tmp_path / 'm.db'}"
    migrate(url)
    import_models()
    engine = make_engine(url)
    try:
        with make_sessionmaker(engine).begin() as s:
            org = Org(name="o")
            s.add(org)
            s.flush()
            ac = Aircraft(org_id=org.id, tail="M-1")
            s.add(ac)
            s.flush()
            f = Flight(
                org_id=org.id,
                aircraft_id=ac.id,
                tail="M-1",
                flight_id="M-1-1",
                start_utc=datetime(2026, 12, 1),
                duration_s=600.0,
                sha256="0" * 64,
                size_bytes=1,
                format="navhealth.flightlog/1",
            )
            s.add(f)
            s.flush()
            adv = Advisory(
                flight_id=f.id, sensor="accel", severity="high", text="t", data={"state": "failed"}
            )
            s.add(adv)
            s.flush()
            s.add(AdvisoryAction(advisory_id=adv.id, kind="acknowledge"))
        command.downgrade(alembic_config(url), "0002")
        command.upgrade(alembic_config(url), "head")
        with make_sessionmaker(engine)() as s:
            (act,) = s.scalars(select(AdvisoryAction))
            assert (act.advisory_id, act.flight_id, act.sensor) == (adv.id, f.id, "accel")
            assert act.advisory_data == {
                "state": "failed",
                "sensor": "accel",
                "severity": "high",
                "text": "t",
            }
    finally:
        engine.dispose()
