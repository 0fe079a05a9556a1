"""Calibration jobs on Celery/Redis: a flight analysed without a calibration for its profile
queues one; the worker that analysed it sends it, a worker runs it (a reduced size), and the
flight is analysed again under it."""

from __future__ import annotations

import time

from fastapi.testclient import TestClient
from tests.api.helpers import auth, make_org, upload, wait_job
from tests.api.test_calibration_jobs import MID_FP, PROFILE, _zip

from navhealth.diagnostics.calibration_cache import CalibrationCache
from navhealth.main import create_app

REDUCED_ENV = {
    "NAVHEALTH_CALIBRATE_ON_DEMAND": "true",
    "NAVHEALTH_CALIBRATION_FLIGHTS": "10",
    "NAVHEALTH_CALIBRATION_FLIGHT_S": "600",
}


def test_celery_worker_runs_the_calibration_the_analysis_queued(celery_env):
    settings, start_worker, log_path = celery_env
    start_worker(**REDUCED_ENV)
    _, key = make_org(settings.database_url)
    with TestClient(create_app(settings)) as client:
        ids = upload(client, key, _zip(721, "CAL-0003", 1)).json()
        assert wait_job(client, key, ids["job"], timeout=240)["status"] == "succeeded"
        (job,) = client.get("/api/v1/calibration-jobs", headers=auth(key)).json()
        t0 = time.monotonic()
        while job["status"] not in ("succeeded", "failed"):
            assert time.monotonic() - t0 < 240, (job, log_path.read_text()[-3000:])
            time.sleep(0.3)
            job = client.get(f"/api/v1/calibration-jobs/{job['id']}", headers=auth(key)).json()
        assert job["status"] == "succeeded", (job, log_path.read_text()[-3000:])
        assert job["progress"] == 1.0 and job["flights"] == 10
        # the flight that waited is re-analysed under it (the API's sweeper sends that job)
        assert job["result"]["reanalysed"] == [ids["flight"]]
        t0 = time.monotonic()
        while True:
            rep = client.get(f"/api/v1/flights/{ids['flight']}/report", headers=auth(key))
            if rep.status_code == 200 and rep.json()["tolerances"]["source"]["calibrated"]:
                break
            assert time.monotonic() - t0 < 240, (rep.text[:300], log_path.read_text()[-3000:])
            time.sleep(0.3)
    assert CalibrationCache(settings.data_dir / "calibrations").get(MID_FP, PROFILE)
    text = log_path.read_text()
    assert any("navhealth.calibrate[" in ln and "succeeded" in ln for ln in text.splitlines())
