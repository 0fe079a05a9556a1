"""Celery on a real Redis with a real worker process: upload -> job succeeds -> report; a
worker killed mid-analysis -> the job is re-run and succeeds with exactly one result."""

from __future__ import annotations

from fastapi.testclient import TestClient
from sqlalchemy import text
from tests.api.helpers import auth, flight_zip, make_org, upload, wait_job

from navhealth.db import make_engine
from navhealth.main import create_app

from .conftest import wait_status


def _reports(url: str, flight: str) -> list[str]:
    eng = make_engine(url)
    try:
        with eng.connect() as c:
            return list(
                c.execute(
                    text("SELECT job_id FROM flight_reports WHERE flight_id = :f"), {"f": flight}
                ).scalars()
            )
    finally:
        eng.dispose()


def test_celery_upload_runs_on_a_worker_and_survives_a_killed_worker(celery_env):
    settings, start_worker, log_path = celery_env
    worker = start_worker()
    _, key = make_org(settings.database_url)
    with TestClient(create_app(settings)) as client:
        assert client.get("/healthz").json()["queue"].startswith("ok")
        ids = upload(client, key, flight_zip(41, tail="CEL-1")).json()
        job = wait_job(client, key, ids["job"], timeout=180)
        assert job["status"] == "succeeded", (job, log_path.read_text()[-3000:])
        rep = client.get(f"/api/v1/flights/{ids['flight']}/report", headers=auth(key))
        assert rep.status_code == 200 and rep.json()["flight_id"] == "CEL-1-0041"

        # crash: kill the whole worker (main process and its pool child) mid-analysis
        ids2 = upload(client, key, flight_zip(42, tail="CEL-1", duration_s=1800.0)).json()

        def read():
            return client.get(f"/api/v1/jobs/{ids2['job']}", headers=auth(key)).json()

        running = wait_status(read, ("running", "succeeded", "failed"), timeout=120)
        assert running["status"] == "running", running
        worker.kill()
        start_worker()  # a replacement; the sweeper re-sends the job once its heartbeat is stale
        done = wait_job(client, key, ids2["job"], timeout=180)
        assert done["status"] == "succeeded", (done, log_path.read_text()[-3000:])
        assert done["attempts"] == 2
        assert _reports(settings.database_url, ids2["flight"]) == [ids2["job"]]
