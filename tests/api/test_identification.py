"""Likelihood identification in the service, per unit serial, on short flights.

Two 10-minute flights of one IMU whose accel z has a true tau of 400 s against a prior (in the
manifests) of 50 s, x8, with a 0.5 mg bias the vertical channel (GNSS height and vertical
velocity at 5 Hz) observes well, so the innovation likelihood tells 50 s from 400 s on 20
minutes of data (tests/api/helpers.py, identification_flights). Uploads -> analyses ->
POST identify -> per-flight curves stored -> pooled, refined, adopted one at a time -> a new
model version for the aircraft; and ``navhealth identify`` on the same files gives the same
model (the one code path, navhealth.identification.unit_model).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from sqlalchemy import select

from navhealth.db import make_engine, make_sessionmaker
from navhealth.sensor_model import SENSORS

from .helpers import ID_PRIOR_TAU as PRIOR_TAU
from .helpers import ID_SERIAL as SERIAL
from .helpers import ID_TAIL as TAIL
from .helpers import ID_TRUE_TAU as TRUE_TAU
from .helpers import auth, identification_flights, identification_prior, make_org, upload, wait_job

_prior = identification_prior
PASSWORD = "identify-pw-1"


@pytest.fixture(scope="module")
def flight_files(tmp_path_factory) -> list[Path]:
    return identification_flights(tmp_path_factory.mktemp("ident"))


def _wait_ident(client, key, job_id, timeout=240.0):
    seen = []
    t0 = time.monotonic()
    while True:
        r = client.get(f"/api/v1/identification-jobs/{job_id}", headers=auth(key))
        assert r.status_code == 200, r.text
        body = r.json()
        seen.append((body["progress"], body["stage"], body["tasks_done"], body["tasks_total"]))
        if body["status"] in ("succeeded", "failed"):
            return body, seen
        assert time.monotonic() - t0 < timeout, body
        time.sleep(0.3)


@pytest.fixture(scope="module")
def identified(service, flight_files):
    """The service's loop over the two flights: (client, settings, key, job, seconds)."""
    client, settings = service
    _, key = make_org(
        settings.database_url, scopes=("upload", "read"), users={"id-eng": (PASSWORD, "engineer")}
    )
    for path in flight_files:
        ids = upload(client, key, path.read_bytes()).json()
        assert wait_job(client, key, ids["job"])["status"] == "succeeded"
    t0 = time.perf_counter()
    r = client.post(f"/api/v1/units/{SERIAL}/identify", headers=auth(key))
    assert r.status_code == 202, r.text
    job, seen = _wait_ident(client, key, r.json()["id"])
    return client, settings, key, job, seen, time.perf_counter() - t0


def test_service_stores_curves_pools_and_adopts_the_mis_modelled_accel(identified):
    from navhealth.fleet.identify import GRID, filter_model_hash
    from navhealth.fleet.models import TauCurveSet

    client, settings, key, job, seen, seconds = identified
    assert job["status"] == "succeeded", job
    assert job["n_flights"] == 2 and job["passes"] >= 2 and job["tasks_done"] == job["tasks_total"]
    # progress was visible while it ran, and it is listed with the organisation's jobs
    assert any(0 < p < 1 and done < total for p, _, done, total in seen), seen
    assert any(stage and stage.startswith("pass 1: first pass") for _, stage, *_ in seen)
    listed = client.get("/api/v1/identification-jobs", headers=auth(key)).json()
    assert [j["id"] for j in listed] == [job["id"]] and listed[0]["progress"] == 1.0
    # the first pass of each flight: six sensors on the six-point grid under the prior
    engine = make_engine(settings.database_url)
    try:
        with make_sessionmaker(engine)() as s:
            rows = list(s.scalars(select(TauCurveSet).where(TauCurveSet.unit_serial == SERIAL)))
    finally:
        engine.dispose()
    first = [r for r in rows if r.request == GRID and r.model_hash == filter_model_hash(_prior())]
    assert len(first) == 2 and len(rows) == job["tasks_total"]
    for r in first:
        assert set(r.curves) == set(SENSORS)
        assert r.curves["accel_z"]["schema"] == "navhealth.tau-likelihood/1"
        assert r.curves["accel_z"]["taus_s"][2] == PRIOR_TAU
    # adopted: accel z moved from 50 s most of the way to its true 400 s
    res = job["result"]
    assert "accel_z" in res["adopted"] and res["adoption_order"][0] == "accel_z"
    assert TRUE_TAU / 2 < res["taus_s"]["accel_z"] < TRUE_TAU * 2
    assert res["model_version"] == 1 and job["model_version"]
    detail = client.get(f"/api/v1/aircraft/{TAIL}", headers=auth(key)).json()
    assert detail["model_version"] == 1
    info = client.get(f"/api/v1/aircraft/{TAIL}/sensors/accel_z/model", headers=auth(key)).json()
    assert info["pooled"]["identified"]["method"] == "innovation-likelihood+wilks"
    assert info["pooled"]["n_flights"] == 2 and info["model"]["tau_s"] == res["taus_s"]["accel_z"]
    assert info["versions"][-1]["provenance"]["method"] == "likelihood"
    print(f"service identification of 2 x 600 s: {seconds:.1f} s, {job['tasks_total']} tasks")


def test_cli_gives_the_same_model_from_the_same_files(identified, flight_files, tmp_path):
    from navhealth.cli import main

    _, _, _, job, _, _ = identified
    prior = tmp_path / "prior.json"
    prior.write_text(json.dumps(_prior().to_dict()))
    out = tmp_path / "tuned.json"
    t0 = time.perf_counter()
    args = ["identify", *map(str, flight_files), "--model", str(prior), "--out", str(out)]
    assert main([*args, "--jobs", "1"]) == 0
    print(f"navhealth identify on the same files: {time.perf_counter() - t0:.1f} s")
    cli = json.loads(out.read_text())
    adopted = sorted(s for s, e in cli["identified"].items() if e["adopted"])
    assert adopted == job["result"]["adopted"]
    for s in SENSORS:
        kind, ax = s.split("_")
        assert cli[kind][ax]["tau_s"] == pytest.approx(job["result"]["taus_s"][s], rel=0.01), s


def _reprocessed(client, key, job, timeout=120.0) -> list[dict]:
    """Wait until the adoption's re-analyses are stored: every flight of the unit analysed
    under the adopted version (issue 15.4). Returns the flights."""
    fids = job["result"]["reprocessing"]["flights"]
    t0 = time.monotonic()
    while True:
        out = [client.get(f"/api/v1/flights/{f}", headers=auth(key)).json() for f in fids]
        if all(f["status"] == "analyzed" and f["model_version"] == job["model_version"]
               for f in out):  # fmt: skip
            return out
        assert time.monotonic() - t0 < timeout, out
        time.sleep(0.3)


def test_adoption_reanalyses_the_units_flights_and_the_trends_carry_the_versions(identified):
    client, _, key, job, _, _ = identified
    assert job["result"]["reprocessing"]["after_calibration"] == []
    flights = _reprocessed(client, key, job)
    assert len(flights) == 2 and {f["model_source"] for f in flights} == {"aircraft"}
    trend = client.get(f"/api/v1/aircraft/{TAIL}/trends", headers=auth(key),
                       params={"sensor": "accel_z", "metric": "beta_S_mean"}).json()  # fmt: skip
    assert [p["model_version"] for p in trend["points"]] == [1, 1]
    info = client.get(f"/api/v1/aircraft/{TAIL}/sensors/accel_z/model", headers=auth(key)).json()
    (effect,) = info["versions"][-1]["effect"]
    # compared with the analyses under the manifests' prior they replaced
    assert effect["compared_with"] == {"model_version": None, "model_source": "manifest"}
    assert effect["n_flights"] == 2 and effect["beta_S_mean"]["n_flights"] == 2
    reports = [client.get(f"/api/v1/flights/{f['id']}/report", headers=auth(key)).json()
               for f in flights]  # fmt: skip
    before = [r["previous_analysis"]["sensors"]["accel_z"]["beta_S_mean"] for r in reports]
    after = [r["sensors"]["accel_z"]["beta_S_mean"] for r in reports]
    assert effect["beta_S_mean"]["before"] == pytest.approx(sum(before) / 2)
    assert effect["beta_S_mean"]["after"] == pytest.approx(sum(after) / 2)
    print(f"accel_z mean beta_S, prior -> adopted: {before} -> {after};"
          f" closer to 1: {effect['closer_to_nominal']}")  # fmt: skip


def test_a_second_pass_resumes_from_the_stored_curves(identified):
    client, _, key, job, _, _ = identified
    _reprocessed(client, key, job)  # its prior is the adopted model the flights now use
    r = client.post(f"/api/v1/units/{SERIAL}/identify", headers=auth(key))
    assert r.status_code == 202 and r.json()["id"] != job["id"]
    second, _ = _wait_ident(client, key, r.json()["id"])
    assert second["status"] == "succeeded", second
    assert second["result"]["model_version"] is None  # the adopted model stands
    t0 = time.perf_counter()
    r = client.post(f"/api/v1/units/{SERIAL}/identify", headers=auth(key))
    again, _ = _wait_ident(client, key, r.json()["id"])
    # every curve it needs is stored: no flight re-filtered, the same taus, no new version
    assert again["status"] == "succeeded" and again["tasks_total"] == 0, again
    assert again["result"]["taus_s"] == second["result"]["taus_s"]
    assert again["result"]["model_version"] is None
    assert time.perf_counter() - t0 < 30


def test_identify_needs_the_right_and_the_organisation(identified):
    client, settings, _, _, _, _ = identified
    _, reader = make_org(settings.database_url, scopes=("read",))
    _, other = make_org(settings.database_url, scopes=("upload", "read"))
    r = client.post(f"/api/v1/units/{SERIAL}/identify", headers=auth(other))
    assert r.status_code == 404 and SERIAL in r.text
    assert client.post(f"/api/v1/units/{SERIAL}/identify", headers=auth(reader)).status_code == 403
    assert (
        client.get(f"/api/v1/units/{SERIAL}/identification-jobs", headers=auth(other)).status_code
        == 404
    )


def test_new_healthy_hours_queue_an_identification(tmp_path, flight_files, warm_numba):
    """NAVHEALTH_IDENTIFY_AFTER_HOURS: a flight that brings the serial to 0.15 new healthy
    flight-hours queues a job after its analysis (not inside it), which the sweeper sends."""
    from fastapi.testclient import TestClient

    from navhealth.main import create_app

    from .helpers import new_database, service_settings

    url, drop = new_database("sqlite", tmp_path)
    settings = service_settings(url, tmp_path / "data", identify_after_hours=0.15)
    _, key = make_org(url)
    try:
        with TestClient(create_app(settings)) as client:
            ids = upload(client, key, flight_files[0].read_bytes()).json()
            analysis = wait_job(client, key, ids["job"])
            assert analysis["status"] == "succeeded"
            t0 = time.monotonic()
            while True:
                jobs = client.get(f"/api/v1/units/{SERIAL}/identification-jobs",
                                  headers=auth(key)).json()  # fmt: skip
                if jobs and jobs[0]["status"] != "queued":
                    break
                assert time.monotonic() - t0 < 30, jobs
                time.sleep(0.2)
            assert len(jobs) == 1 and jobs[0]["trigger"] == "hours" and jobs[0]["n_flights"] == 1
            assert jobs[0]["flight_hours"] == pytest.approx(600.0 / 3600.0)
    finally:
        drop()


def test_the_jobs_page_lists_the_identification_with_its_progress(identified):
    import re

    client, _, _, job, _, _ = identified
    client.cookies.clear()
    token = re.search(r'name="csrf_token" value="([^"]+)"', client.get("/login").text).group(1)
    form = {"username": "id-eng", "password": PASSWORD, "csrf_token": token, "next": "/"}
    r = client.post("/login", data=form, follow_redirects=False)
    assert r.status_code == 303, r.text
    # the aircraft page's button queues an identification of the IMU unit (the same job code)
    ac_page = client.get(f"/aircraft/{TAIL}").text
    action = f"/aircraft/{TAIL}/units/{SERIAL}/identify"
    assert action in ac_page
    csrf = re.search(r'name="csrf_token" value="([^"]+)"', ac_page).group(1)
    r = client.post(action, data={"csrf_token": csrf}, follow_redirects=False)
    assert r.status_code == 303 and r.headers["location"] == "/jobs", r.text
    page = client.get("/jobs").text
    client.cookies.clear()
    assert page.count("<td>engineer</td>") == 4  # the three API ones and the page's
    table = page[page.index('id="identification-jobs-table"') :]
    assert job["id"] in table and SERIAL in table and "accel_z" in table
    assert f"{job['tasks_done']}/{job['tasks_total']}" in table and "100 %" in table


def test_adoption_is_announced_as_a_model_updated_advisory_that_reanalysis_keeps(identified):
    """Issue 15.5: the adoption puts a ``model_updated`` advisory per adopted sensor on the
    unit's latest healthy flight; the re-analyses the adoption queues (that flight among them)
    keep it, so an engineer can acknowledge it in the advisory lifecycle."""
    from navhealth.flights.models import Advisory, Flight

    client, settings, key, job, _, _ = identified
    _reprocessed(client, key, job)  # the flight it sits on has been re-analysed since
    engine = make_engine(settings.database_url)
    try:
        with make_sessionmaker(engine)() as s:
            rows = s.execute(
                select(Advisory, Flight.flight_id)
                .join(Flight, Flight.id == Advisory.flight_id)
                .where(Flight.tail == TAIL)
            ).all()
    finally:
        engine.dispose()
    updated = [(a, fid) for a, fid in rows if (a.data or {}).get("kind") == "model_updated"]
    assert [a.sensor for a, _ in updated] == job["result"]["adopted"] == ["accel_z"]
    adv, _ = updated[0]
    assert adv.flight_id == job["result"]["flights"][-1]  # the latest (oldest first)
    assert adv.severity == "info" and adv.data["version"] == job["result"]["model_version"]
    assert adv.data["tau_from_s"] == pytest.approx(PRIOR_TAU)
    assert adv.data["tau_to_s"] == pytest.approx(job["result"]["taus_s"]["accel_z"])
    assert adv.data["n_flights"] == 2 and "sigma held" in adv.text
    client.cookies.clear()
    try:
        r = client.post("/api/v1/session", json={"username": "id-eng", "password": PASSWORD})
        csrf = {"X-CSRF-Token": r.json()["csrf_token"]}
        r = client.post(f"/api/v1/advisories/{adv.id}/actions", headers=csrf,
                        json={"kind": "acknowledge", "note": "model v1 seen"})  # fmt: skip
    finally:
        client.cookies.clear()
    assert r.status_code == 201, r.text


def test_the_unit_page_shows_each_flights_tau_the_pooled_curve_and_the_adoption(identified):
    import re

    client, _, _, job, _, _ = identified
    client.cookies.clear()
    token = re.search(r'name="csrf_token" value="([^"]+)"', client.get("/login").text).group(1)
    form = {"username": "id-eng", "password": PASSWORD, "csrf_token": token, "next": "/"}
    assert client.post("/login", data=form, follow_redirects=False).status_code == 303
    try:
        assert f'href="/units/{SERIAL}"' in client.get(f"/aircraft/{TAIL}").text
        page = client.get(f"/units/{SERIAL}").text
        missing = client.get("/units/NO-SUCH-UNIT")
    finally:
        client.cookies.clear()
    row = page[page.index('id="unit-accel_z-row"') :]
    row = row[: row.index("</tr>")]
    tau = job["result"]["taus_s"]["accel_z"]
    assert f"{tau:.3g}" in row and "v1" in row  # the adopted value and its version
    section = page[page.index('id="unit-accel_z"') :]
    section = section[: section.index("</details>")]
    figs = re.findall(r'data-figure="([^"]+)"', section)
    assert len(figs) == 2  # tau per flight, and the pooled likelihood curve
    import html

    per_flight, curve = (json.loads(html.unescape(f)) for f in figs)
    (points,) = [d for d in per_flight["data"] if d.get("mode") == "markers"]
    assert len(points["y"]) == 2  # each of the two flights' own tau
    (pooled,) = [d for d in curve["data"] if d.get("mode") == "lines+markers"]
    assert max(pooled["y"]) == 0.0 and min(pooled["y"]) < -1.92
    assert "navhealth" in page[page.index("unit-history") :]  # provenance: the code version
    assert missing.status_code == 404 and "NO-SUCH-UNIT" in missing.text
