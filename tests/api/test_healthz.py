"""``/healthz`` reports the job queue (issue 16 deliver 5): length, running jobs, the age of the
oldest queued job, and ``degraded`` once that age passes NAVHEALTH_HEALTH_MAX_QUEUE_AGE_S."""

from __future__ import annotations

from datetime import timedelta

from fastapi.testclient import TestClient
from tests.api.helpers import flight_zip, make_org, new_database, service_settings, upload

from navhealth.db import make_engine, make_sessionmaker, utcnow
from navhealth.flights.models import Job
from navhealth.main import create_app


class _Null:
    """A runner that never runs anything: jobs stay queued."""

    name = "test"

    def submit(self, job_id):
        pass

    def pending(self, job_id):
        return False

    def healthy(self):
        return True, "test"

    def close(self):
        pass


def test_healthz_reports_the_queue_and_degrades_on_an_old_job(tmp_path):
    url, drop = new_database("sqlite", tmp_path)
    settings = service_settings(url, tmp_path / "data", health_max_queue_age_s=3600.0)
    _, key = make_org(url)
    try:
        with TestClient(create_app(settings, runner=_Null())) as client:
            body = client.get("/healthz").json()
            assert body["status"] == "ok"
            assert body["jobs"] == {"queued": 0, "running": 0, "oldest_queued_s": 0.0}
            a = upload(client, key, flight_zip(1, tail="HZ-1")).json()["job"]
            b = upload(client, key, flight_zip(2, tail="HZ-1")).json()["job"]
            engine = make_engine(url)
            try:
                with make_sessionmaker(engine).begin() as s:
                    s.get_one(Job, a).created_at = utcnow() - timedelta(hours=2)
                    s.get_one(Job, b).status = "running"
            finally:
                engine.dispose()
            r = client.get("/healthz")
            body = r.json()
            assert r.status_code == 200 and body["status"] == "degraded", body
            jobs = body["jobs"]
            assert (jobs["queued"], jobs["running"]) == (1, 1)
            assert 7200 <= jobs["oldest_queued_s"] < 7300
    finally:
        drop()
