"""Celery: an analysis that hangs is stopped by the soft time limit (NAVHEALTH_JOB_TIMEOUT_S)
and ends ``failed`` after exactly ``max_attempts``, with the reason (issue 16 M6)."""

from __future__ import annotations

import sys

from fastapi.testclient import TestClient
from tests.api.helpers import make_org, upload, wait_job
from tests.reliability import pool_jobs
from tests.reliability.test_job_runner import short_log

from navhealth.main import create_app


def test_celery_hanging_job_times_out_on_every_attempt_then_fails(celery_env):
    settings, start_worker, log_path = celery_env
    start_worker([sys.executable, "-c", pool_jobs.CELERY_WORKER], NAVHEALTH_JOB_TIMEOUT_S="1")
    _, key = make_org(settings.database_url)
    with TestClient(create_app(settings)) as client:
        hang = upload(client, key, short_log("hang-c")).json()["job"]
        quick = upload(client, key, short_log("quick-c")).json()["job"]
        done = wait_job(client, key, hang, timeout=120)
        assert done["status"] == "failed", (done, log_path.read_text()[-3000:])
        assert done["attempts"] == 3
        assert done["error"] == "timed out after 1 s (after 3 attempts)"
        ok = wait_job(client, key, quick, timeout=60)
        assert ok["status"] == "succeeded" and ok["attempts"] == 1, ok
