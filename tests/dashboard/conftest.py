"""A running app with two organisations: ``A`` (viewer, engineer, admin; one tail with a
developing accelerometer fault over four short flights) and ``B`` (one tail of its own)."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from navhealth.main import create_app

from .helpers import flight_zip, make_org, settings_for, upload, wait_jobs

TAIL = "DASH-1"
OTHER_TAIL = "OTHER-1"


@pytest.fixture(scope="session")
def fleet(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("dashboard")
    settings = settings_for(tmp)
    org_a, key_a = make_org(
        settings.database_url,
        {"d-viewer": "viewer", "d-engineer": "engineer", "d-admin": "admin"},
    )
    org_b, key_b = make_org(settings.database_url, {"b-engineer": "engineer"})
    app = create_app(settings)
    with TestClient(app) as client:
        jobs = []
        faults = [(), (), ("accel_x:step:200:8sigma",), ("accel_x:step:200:30sigma",)]
        for day, f in enumerate(faults, start=1):
            jobs.append(upload(client, key_a, flight_zip(10 + day, tail=TAIL, day=day, faults=f)))
        jobs.append(upload(client, key_b, flight_zip(99, tail=OTHER_TAIL, day=1)))
        wait_jobs(client, key_a, [j["job"] for j in jobs[:4]])
        wait_jobs(client, key_b, [jobs[4]["job"]])
        yield {
            "client": client,
            "settings": settings,
            "key_a": key_a,
            "key_b": key_b,
            "flights": [j["flight"] for j in jobs[:4]],
            "other_flight": jobs[4]["flight"],
        }
