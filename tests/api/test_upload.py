"""Upload -> job -> results, idempotency, conflicts, raw bodies."""

from __future__ import annotations

import hashlib

from navhealth.storage import RawStore

from .helpers import auth, flight_zip, make_org, table_counts, upload, wait_job


def test_upload_analyses_and_serves_the_report(client, settings):
    _, key = make_org(settings.database_url)
    data = flight_zip(11, tail="UP-1")
    r = upload(client, key, data)
    assert r.status_code == 202, r.text
    ids = r.json()
    assert ids["flight"].startswith("fl_") and ids["job"].startswith("job_")
    job = wait_job(client, key, ids["job"])
    assert job["status"] == "succeeded", job
    assert job["progress"] == 1.0 and job["attempts"] == 1
    rep = client.get(f"/api/v1/flights/{ids['flight']}/report", headers=auth(key))
    assert rep.status_code == 200
    doc = rep.json()
    assert doc["schema"] == "navhealth.report/1" and doc["flight_id"] == "UP-1-0011"
    assert set(doc["channels"]) >= {"gnss_pos_n", "gnss_vel_d"}
    f = client.get(f"/api/v1/flights/{ids['flight']}", headers=auth(key)).json()
    assert f["status"] == "analyzed" and f["sha256"] == hashlib.sha256(data).hexdigest()
    assert f["model_source"] in ("default", "manifest", "aircraft")
    assert f["algorithm_version"] == doc["versions"]["algorithm"]
    # content-addressed: the stored file is the upload, under its own hash
    stored = RawStore(settings.data_dir).path_for(f["sha256"])
    assert stored.read_bytes() == data
    s = client.get(f"/api/v1/flights/{ids['flight']}/series", headers=auth(key)).json()
    cols = s["columns"]
    assert abs(len(cols["t"]) - doc["duration_s"]) <= 2  # 1 s buckets
    # bucket maxima never hide the flight's maximum beta
    ch = "gnss_vel_n"
    assert max(v for v in cols[f"beta_{ch}"] if v is not None) == __import__("pytest").approx(
        doc["channels"][ch]["beta_max"], rel=1e-6
    )


def test_same_content_again_returns_existing_ids_without_a_second_job(client, settings):
    _, key = make_org(settings.database_url)
    data = flight_zip(12, tail="UP-2")
    first = upload(client, key, data)
    assert first.status_code == 202
    wait_job(client, key, first.json()["job"])
    before = table_counts(settings.database_url)
    again = upload(client, key, data)
    assert again.status_code == 200
    assert again.json()["flight"] == first.json()["flight"]
    assert again.json()["job"] == first.json()["job"] and again.json()["duplicate"] is True
    assert table_counts(settings.database_url) == before


def test_known_flight_with_different_content_is_409_naming_it(client, settings):
    _, key = make_org(settings.database_url)
    a = upload(client, key, flight_zip(13, tail="UP-3", flight_id="UP-3-X"))
    assert a.status_code == 202
    files_before = RawStore(settings.data_dir).files()
    b = upload(client, key, flight_zip(14, tail="UP-3", flight_id="UP-3-X"))
    assert b.status_code == 409
    body = b.json()
    assert body["error"] == "conflict" and body["flight"] == a.json()["flight"]
    assert a.json()["flight"] in body["detail"]
    assert RawStore(settings.data_dir).files() == files_before


def test_idempotency_key_replays_and_rejects_other_content(client, settings):
    _, key = make_org(settings.database_url)
    h = {"Idempotency-Key": "station-7-upload-0001"}
    a = upload(client, key, flight_zip(15, tail="UP-4"), headers=h)
    assert a.status_code == 202
    b = upload(client, key, flight_zip(15, tail="UP-4"), headers=h)
    assert b.status_code == 200 and b.json()["job"] == a.json()["job"]
    c = upload(client, key, flight_zip(16, tail="UP-4"), headers=h)
    assert c.status_code == 409 and c.json()["flight"] == a.json()["flight"]


def test_raw_zip_body_with_query_fields(client, settings):
    _, key = make_org(settings.database_url)
    data = flight_zip(17, tail="UP-5")
    r = client.post(
        "/api/v1/flights",
        content=data,
        headers={**auth(key), "Content-Type": "application/zip"},
        params={"tail": "UP-5"},  # equal to the manifest: accepted
    )
    assert r.status_code == 202, r.text
    # a value that contradicts the manifest is a 422 listing the problem
    r2 = client.post(
        "/api/v1/flights",
        content=flight_zip(18, tail="UP-5"),
        headers={**auth(key), "Content-Type": "application/zip"},
        params={"tail": "OTHER"},
    )
    assert r2.status_code == 422
    assert r2.json()["problems"][0]["column"] == "tail"


def test_reprocess_fans_out_one_job_per_flight_and_keeps_one_result(client, settings):
    _, key = make_org(settings.database_url)
    jobs = [upload(client, key, flight_zip(s, tail="UP-6")).json()["job"] for s in (19, 20)]
    for j in jobs:
        assert wait_job(client, key, j)["status"] == "succeeded"
    r = client.post("/api/v1/aircraft/UP-6/reprocess", headers=auth(key))
    assert r.status_code == 202
    new = r.json()["jobs"]
    assert len(new) == 2 and not set(new) & set(jobs)
    for j in new:
        assert wait_job(client, key, j)["status"] == "succeeded"
    from sqlalchemy import text

    from navhealth.db import make_engine

    eng = make_engine(settings.database_url)
    with eng.connect() as c:
        n = c.execute(
            text(
                "SELECT COUNT(*) FROM flight_reports r JOIN flights f ON f.id = r.flight_id "
                "WHERE f.tail = 'UP-6'"
            )
        ).scalar_one()
        owners = set(
            c.execute(
                text(
                    "SELECT r.job_id FROM flight_reports r JOIN flights f ON f.id = r.flight_id "
                    "WHERE f.tail = 'UP-6'"
                )
            ).scalars()
        )
    eng.dispose()
    assert n == 2 and owners == set(new)
