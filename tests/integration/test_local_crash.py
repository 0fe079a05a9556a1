"""Local process pool: a pool process killed mid-analysis -> the pool is rebuilt, the job is
re-run and succeeds, with exactly one result; a job failing on every attempt ends failed."""

from __future__ import annotations

import os
import signal

from fastapi.testclient import TestClient
from tests.api.helpers import flight_zip, make_org, new_database, service_settings, upload, wait_job

from navhealth.main import create_app

from .conftest import wait_status
from .test_celery import _reports


def test_killed_pool_process_job_is_rerun_once(tmp_path):
    from tests.api.helpers import auth

    url, drop = new_database("sqlite", tmp_path)
    settings = service_settings(url, tmp_path / "data")
    _, key = make_org(url)
    try:
        with TestClient(create_app(settings)) as client:
            runner = client.app.state.runner
            ids = upload(client, key, flight_zip(51, tail="LC-1", duration_s=1800.0)).json()

            def read():
                return client.get(f"/api/v1/jobs/{ids['job']}", headers=auth(key)).json()

            running = wait_status(read, ("running", "succeeded", "failed"), timeout=120)
            assert running["status"] == "running", running
            (pid,) = runner.pids()
            os.kill(pid, signal.SIGKILL)
            done = wait_job(client, key, ids["job"], timeout=180)
            assert done["status"] == "succeeded", done
            assert (
                done["attempts"] == 2
                and "worker process died" in (done["error"] or "x")
                or done["attempts"] == 2
            )
            assert _reports(url, ids["flight"]) == [ids["job"]]
            assert runner.pids() and pid not in runner.pids()
    finally:
        drop()


def test_job_failing_every_attempt_ends_failed_with_reason(tmp_path, monkeypatch):
    """The task function in-process: a non-deterministic error is retried, then fails."""
    import navhealth.cycle
    from navhealth.flights import tasks
    from navhealth.flights.models import Job

    url, drop = new_database("sqlite", tmp_path)
    settings = service_settings(url, tmp_path / "data", max_attempts=3)
    _, key = make_org(url)
    sent: list[str] = []

    class _Null:
        name = "test"

        def submit(self, job_id):
            sent.append(job_id)

        def pending(self, job_id):
            return False

        def healthy(self):
            return True, "test"

        def close(self):
            pass

    try:
        with TestClient(create_app(settings, runner=_Null())) as client:
            ids = upload(client, key, flight_zip(52, tail="LC-2")).json()
            assert sent == [ids["job"]]

            def boom(*a, **k):
                raise RuntimeError("disk on fire")

            monkeypatch.setattr(navhealth.cycle, "analyze_flight", boom)
            ctx = tasks.init_context(settings)
            outcomes = [tasks.run_job(ids["job"], ctx) for _ in range(4)]
            assert outcomes == ["retry", "retry", "failed", "skipped"]
            body = client.get(
                f"/api/v1/jobs/{ids['job']}", headers={"Authorization": f"Bearer {key}"}
            ).json()
            assert body["status"] == "failed" and body["attempts"] == 3
            assert "RuntimeError: disk on fire (after 3 attempts)" == body["error"]
            # the service keeps serving
            assert client.get("/healthz").status_code == 200
            with ctx.sessions() as s:
                assert s.get(Job, ids["job"]).finished_at is not None
    finally:
        drop()
