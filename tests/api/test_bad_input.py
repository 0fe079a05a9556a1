"""Every rejected request: its status, a JSON error body, no rows and no files left."""

from __future__ import annotations

import io
import json
import zipfile

import pytest

from navhealth.storage import RawStore

from .helpers import auth, flight_zip, make_org, table_counts, upload


def _zip(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return buf.getvalue()


def _members(data: bytes) -> dict[str, bytes]:
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        return {n: zf.read(n) for n in zf.namelist()}


def _bad_logs() -> dict[str, bytes]:
    good = _members(flight_zip(31, tail="BAD-1"))
    manifest = json.loads(good["manifest.json"])
    no_tail = dict(manifest)
    del no_tail["tail"]
    imu_lines = good["imu.csv"].decode().splitlines()
    imu_lines[5] = imu_lines[5].split(",")[0] + ",x,1,2,3,4,5"
    return {
        "not_a_zip": b"hello, this is not a flight log\n" * 10,
        "broken_zip": flight_zip(31, tail="BAD-1")[:5000],
        "missing_member": _zip({k: v for k, v in good.items() if k != "gnss.csv"}),
        "extra_member": _zip({**good, "notes.txt": b"hi"}),
        "manifest_missing_field": _zip({**good, "manifest.json": json.dumps(no_tail).encode()}),
        "manifest_not_json": _zip({**good, "manifest.json": b"{not json"}),
        "bad_csv_value": _zip({**good, "imu.csv": "\n".join(imu_lines).encode()}),
    }


@pytest.fixture
def org(settings):
    return make_org(settings.database_url)


def _assert_nothing_left(settings, before_rows, before_files):
    assert table_counts(settings.database_url) == before_rows
    assert RawStore(settings.data_dir).files() == before_files


@pytest.mark.parametrize("case", sorted(_bad_logs()))
def test_invalid_log_is_422_with_problems_and_leaves_nothing(client, settings, org, case):
    _, key = org
    rows, files = table_counts(settings.database_url), RawStore(settings.data_dir).files()
    r = upload(client, key, _bad_logs()[case])
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["error"] == "invalid_flight_log"
    assert body["problems"] and {"member", "line", "column", "message"} <= set(body["problems"][0])
    _assert_nothing_left(settings, rows, files)


def test_oversized_upload_is_413_cut_off_while_streaming(client, settings, org):
    _, key = org
    settings.max_upload_mb = 0.25  # the app reads its settings per request
    try:
        rows, files = table_counts(settings.database_url), RawStore(settings.data_dir).files()
        data = flight_zip(32, tail="BAD-2")
        assert len(data) > 2 * settings.max_upload_bytes
        r = upload(client, key, data)
        assert r.status_code == 413 and r.json()["error"] == "payload_too_large"

        def chunks():  # no Content-Length: the limit is enforced on the stream itself
            for i in range(0, len(data), 65536):
                yield data[i : i + 65536]

        r2 = client.post(
            "/api/v1/flights",
            content=chunks(),
            headers={**auth(key), "Content-Type": "application/zip"},
        )
        assert r2.status_code == 413
        _assert_nothing_left(settings, rows, files)
    finally:
        settings.max_upload_mb = 512.0


@pytest.mark.parametrize("ctype", ["text/plain", "application/json", None])
def test_wrong_content_type_is_415(client, settings, org, ctype):
    _, key = org
    rows, files = table_counts(settings.database_url), RawStore(settings.data_dir).files()
    headers = auth(key) | ({"Content-Type": ctype} if ctype else {})
    r = client.post("/api/v1/flights", content=flight_zip(33, tail="BAD-3"), headers=headers)
    assert r.status_code == 415 and r.json()["error"] == "unsupported_media_type"
    _assert_nothing_left(settings, rows, files)


def test_multipart_without_file_part_is_422(client, settings, org):
    _, key = org
    rows, files = table_counts(settings.database_url), RawStore(settings.data_dir).files()
    r = client.post(
        "/api/v1/flights", data={"tail": "X"}, files={"other": ("a", b"b")}, headers=auth(key)
    )
    assert r.status_code == 422 and "file" in r.json()["detail"]
    _assert_nothing_left(settings, rows, files)


def test_missing_malformed_and_revoked_keys_are_401(client, settings, org):
    from navhealth.accounts import service
    from navhealth.db import make_engine, make_sessionmaker

    org_id, key = org
    rows, files = table_counts(settings.database_url), RawStore(settings.data_dir).files()
    data = flight_zip(34, tail="BAD-4")
    for headers in (
        {},
        {"Authorization": "Basic abc"},
        auth("nh_deadbeef_wrong"),
        auth(key[:-2] + "xx"),
    ):
        r = client.post("/api/v1/flights", files={"file": ("f.zip", data)}, headers=headers)
        assert r.status_code == 401, headers
        assert r.json()["error"] == "unauthorized" and r.headers["www-authenticate"] == "Bearer"
    eng = make_engine(settings.database_url)
    with make_sessionmaker(eng).begin() as s:
        (row,) = [k for k in service.list_api_keys(s) if k.org_id == org_id]
        service.revoke_api_key(s, key_id=row.id)
    eng.dispose()
    rows = table_counts(settings.database_url)
    assert upload(client, key, data).status_code == 401
    assert client.get("/api/v1/aircraft", headers=auth(key)).status_code == 401
    _assert_nothing_left(settings, rows, files)


def test_read_only_key_cannot_upload(client, settings):
    _, key = make_org(settings.database_url, scopes=("read",))
    rows, files = table_counts(settings.database_url), RawStore(settings.data_dir).files()
    r = upload(client, key, flight_zip(35, tail="BAD-5"))
    assert r.status_code == 403 and r.json()["error"] == "forbidden"
    assert client.get("/api/v1/aircraft", headers=auth(key)).status_code == 200
    _assert_nothing_left(settings, rows, files)


def test_upload_only_key_cannot_read(client, settings):
    _, key = make_org(settings.database_url, scopes=("upload",))
    assert client.get("/api/v1/aircraft", headers=auth(key)).status_code == 403


def test_another_organisations_objects_answer_404(client, settings):
    _, key_a = make_org(settings.database_url)
    _, key_b = make_org(settings.database_url)
    ids = upload(client, key_a, flight_zip(36, tail="ISO-1")).json()
    rows = table_counts(settings.database_url)
    for path in (
        f"/api/v1/flights/{ids['flight']}",
        f"/api/v1/flights/{ids['flight']}/report",
        f"/api/v1/jobs/{ids['job']}",
        "/api/v1/aircraft/ISO-1",
        "/api/v1/aircraft/ISO-1/flights",
        "/api/v1/aircraft/ISO-1/trends?sensor=accel_x&metric=beta_S_max",
        "/api/v1/aircraft/ISO-1/sensors/accel_x/model",
    ):
        r = client.get(path, headers=auth(key_b))
        assert r.status_code == 404, path
        assert r.json()["error"] == "not_found"
    assert client.post("/api/v1/aircraft/ISO-1/reprocess", headers=auth(key_b)).status_code == 404
    assert client.get("/api/v1/aircraft", headers=auth(key_b)).json() == []
    # uploading the same content in another organisation is a new flight there, not a 200
    assert upload(client, key_b, flight_zip(36, tail="ISO-1")).status_code == 202
    assert table_counts(settings.database_url)["flights"] == rows["flights"] + 1
