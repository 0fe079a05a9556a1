"""Identification jobs on both runners: a local pool process killed mid-pass -> the job resumes
from the per-flight curves already stored and succeeds; Celery on Redis -> each pass is a chord
of one task per flight (the worker's log shows them). Correctly modelled flights: nothing to
adopt, so the passes are few (the adoption itself is tests/api/test_identification.py)."""

from __future__ import annotations

import os
import signal
import time

from fastapi.testclient import TestClient
from sqlalchemy import select
from tests.api.helpers import (
    ID_PRIOR_TAU,
    ID_SERIAL,
    auth,
    identification_flights,
    make_org,
    new_database,
    service_settings,
    upload,
    wait_job,
)

from navhealth.db import make_engine, make_sessionmaker
from navhealth.main import create_app


def _curve_rows(url: str) -> dict[tuple[str, str, str], int]:
    from navhealth.fleet.models import TauCurveSet

    engine = make_engine(url)
    try:
        with make_sessionmaker(engine)() as s:
            return {
                (r.flight_id, r.model_hash, r.request): r.id for r in s.scalars(select(TauCurveSet))
            }
    finally:
        engine.dispose()


def _job(client, key, job_id):
    r = client.get(f"/api/v1/identification-jobs/{job_id}", headers=auth(key))
    assert r.status_code == 200, r.text
    return r.json()


def _wait(client, key, job_id, pred, timeout=240.0, step=0.1):
    t0 = time.monotonic()
    while True:
        body = _job(client, key, job_id)
        if pred(body) or body["status"] in ("succeeded", "failed"):
            return body
        assert time.monotonic() - t0 < timeout, body
        time.sleep(step)


def _upload_all(client, key, paths):
    for p in paths:
        ids = upload(client, key, p.read_bytes()).json()
        assert wait_job(client, key, ids["job"], timeout=240)["status"] == "succeeded"


def test_killed_pool_process_mid_pass_resumes_from_stored_curves(tmp_path):
    url, drop = new_database("sqlite", tmp_path)
    settings = service_settings(url, tmp_path / "data")
    _, key = make_org(url)
    paths = identification_flights(tmp_path, (121, 122), true_tau_s=ID_PRIOR_TAU)
    try:
        with TestClient(create_app(settings)) as client:
            runner = client.app.state.runner
            _upload_all(client, key, paths)
            job_id = client.post(f"/api/v1/units/{ID_SERIAL}/identify", headers=auth(key)).json()[
                "id"
            ]
            # the first flight's curves are stored, the second's being computed: kill the pool
            mid = _wait(client, key, job_id, lambda b: b["tasks_done"] >= 1)
            assert mid["status"] == "running" and mid["tasks_done"] == 1, mid
            before = _curve_rows(url)
            assert len(before) == 1
            (pid,) = runner.pids()
            os.kill(pid, signal.SIGKILL)
            done = _wait(client, key, job_id, lambda b: False)
            assert done["status"] == "succeeded", done
            assert done["attempts"] == 2 and "worker process died" in (done["error"] or "")
            after = _curve_rows(url)
            for k, v in before.items():  # the stored curve was kept, not computed again
                assert after[k] == v
            # every curve stored once; the task the kill lost was asked for a second time
            assert done["tasks_done"] == len(after) and done["tasks_total"] == len(after) + 1
            assert done["result"]["adopted"] == []
            assert runner.pids() and pid not in runner.pids()
    finally:
        drop()


def test_celery_fans_each_pass_out_as_a_chord_and_survives_a_killed_worker(celery_env):
    settings, start_worker, log_path = celery_env
    worker = start_worker()
    _, key = make_org(settings.database_url)
    paths = identification_flights(log_path.parent, (131, 132), true_tau_s=ID_PRIOR_TAU)
    with TestClient(create_app(settings)) as client:
        _upload_all(client, key, paths)
        r = client.post(f"/api/v1/units/{ID_SERIAL}/identify", headers=auth(key))
        assert r.status_code == 202, r.text
        job_id = r.json()["id"]
        # the chord of the first pass: one flight's curves stored, the other's being computed
        mid = _wait(client, key, job_id, lambda b: b["tasks_done"] >= 1)
        assert mid["status"] == "running" and mid["tasks_done"] == 1, mid
        before = _curve_rows(settings.database_url)
        worker.kill()  # the whole worker, main process and pool child
        start_worker()  # redelivery (acks_late) or the sweeper's re-sent step resumes the job
        done = _wait(client, key, job_id, lambda b: False, step=0.3)
        assert done["status"] == "succeeded", (done, log_path.read_text()[-3000:])
    after = _curve_rows(settings.database_url)
    for k, v in before.items():  # the curves stored before the kill were kept
        assert after[k] == v
    text = log_path.read_text()
    # the flights' tasks ran as separate Celery tasks, and the step once per pass and at the end
    lines = text.splitlines()
    n_curve = [ln for ln in lines if "navhealth.identify_curve[" in ln and "succeeded" in ln]
    assert len(n_curve) >= len(after) >= 2, text[-3000:]
    n_step = [
        ln for ln in text.splitlines() if "navhealth.identify_step[" in ln and "received" in ln
    ]
    assert len(n_step) >= done["passes"] + 1, text[-3000:]
    assert done["result"]["adopted"] == [] and done["tasks_done"] == len(after)
