"""The file's own name on accepted uploads, empty files, and REST rejections kept with their
reasons for the upload history (issue 17 item 5)."""

from __future__ import annotations

import io

import pytest

from navhealth.flights.rejections import read_rejections
from navhealth.flights.upload import clean_file_name

from .helpers import auth, flight_zip, make_org, table_counts, wait_job


def _post(client, key, name, data, **kw):
    files = {"file": (name, io.BytesIO(data), "application/zip")}
    return client.post("/api/v1/flights", files=files, headers=auth(key), **kw)


def test_accepted_upload_keeps_the_files_own_name(client, settings):
    _, key = make_org(settings.database_url)
    r = _post(client, key, "RA 89001 / leg 2.zip", flight_zip(51, tail="FN-1"))
    assert r.status_code == 202, r.text
    f = client.get(f"/api/v1/flights/{r.json()['flight']}", headers=auth(key)).json()
    assert f["file_name"] == "leg 2.zip"  # the last path part of what the client sent
    raw = client.post(
        "/api/v1/flights",
        content=flight_zip(52, tail="FN-1"),
        headers={**auth(key), "Content-Type": "application/zip", "X-File-Name": "raw%20%D0%BF.zip"},
    )
    assert raw.status_code == 202, raw.text
    f = client.get(f"/api/v1/flights/{raw.json()['flight']}", headers=auth(key)).json()
    assert f["file_name"] == "raw п.zip"
    for ids in (r.json(), raw.json()):
        wait_job(client, key, ids["job"])


def test_empty_file_says_so_and_rest_rejections_are_kept(client, settings):
    org, key = make_org(settings.database_url)
    before = table_counts(settings.database_url)
    r = _post(client, key, "empty.zip", b"")
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["reason"] == "empty_file" and "empty file" in body["detail"]
    assert [p["message"] for p in body["problems"]] == ["empty file (0 bytes)"]
    assert "unrecognised" not in r.text
    bad = _post(client, key, "broken.zip", b"PK\x03\x04 not a flight log")
    assert bad.status_code == 422 and bad.json()["problems"]
    typ = client.post(
        "/api/v1/flights", content=b"x", headers={**auth(key), "Content-Type": "text/plain"}
    )
    assert typ.status_code == 415
    assert table_counts(settings.database_url) == before  # nothing stored
    rows = read_rejections(settings.data_dir, org_id=org)
    assert [(x["file"], x["status"], x["reason"], x["via"], x["user"]) for x in rows] == [
        ("empty.zip", 422, "empty_file", "api", "station"),
        ("broken.zip", 422, None, "api", "station"),
        (None, 415, None, "api", "station"),
    ]
    assert rows[1]["problems"] == bad.json()["problems"]
    # not a verdict on a file: no history line for a missing key or a key that may not upload
    _, reader = make_org(settings.database_url, scopes=("read",))
    assert _post(client, "nhk_wrong", "x.zip", b"x").status_code == 401
    assert _post(client, reader, "x.zip", b"x").status_code == 403
    assert len(read_rejections(settings.data_dir, org_id=org)) == 3


@pytest.mark.parametrize(
    ("raw", "name"),
    [
        (b"f.zip", "f.zip"),
        ("C:\\logs\\RA-89001.zip", "RA-89001.zip"),
        ("/home/u/a b.zip", "a b.zip"),
        ("bad\x00\x1fname.zip", "badname.zip"),
        ("п.zip".encode(), "п.zip"),
        ("dir/", None),
        ("", None),
        (None, None),
        ("x" * 300, "x" * 255),
    ],
)
def test_clean_file_name(raw, name):
    assert clean_file_name(raw) == name
