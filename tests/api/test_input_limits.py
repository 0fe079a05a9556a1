"""Issue 16 H1 through the API: bombs are refused with 422 naming member and limit, nothing kept."""

from __future__ import annotations

import pytest
from tests.reliability import bombs

from navhealth.storage import RawStore

from .helpers import make_org, table_counts, upload

MIB = 1 << 20


@pytest.fixture
def org(settings):
    return make_org(settings.database_url)


@pytest.fixture
def half_mib_uploads(settings):
    """Uploads of at most 0.5 MiB: archives may expand to 4 MiB (the app reads it per request)."""
    old = settings.max_upload_mb
    settings.max_upload_mb = 0.5
    yield settings
    settings.max_upload_mb = old


CASES = {
    "rtklib_ratio_bomb": (lambda: bombs.rtklib_bomb(3 * MIB), "imu.csv", "compression ratio"),
    "kfgins_ratio_bomb": (lambda: bombs.kfgins_bomb(3 * MIB), "imu.txt", "compression ratio"),
    "v1_over_expanded_limit": (
        lambda: bombs.v1_bomb("imu.csv", bombs.low_entropy(5 * MIB)),
        "imu.csv",
        "exceeds the limit of 4194304 bytes",
    ),
    "many_empty_members": (
        lambda: bombs.many_empty_members(3000),
        None,
        "archive lists 3000 members; at most 16 allowed",
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bomb_upload_is_422_naming_member_and_limit(client, half_mib_uploads, org, case):
    settings = half_mib_uploads
    make, member, text = CASES[case]
    blob = make()
    assert len(blob) < settings.max_upload_bytes
    _, key = org
    rows, files = table_counts(settings.database_url), RawStore(settings.data_dir).files()
    r = upload(client, key, blob)
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["error"] == "invalid_flight_log"
    hits = [p for p in body["problems"] if text in p["message"]]
    assert hits and hits[0]["member"] == member, body
    assert table_counts(settings.database_url) == rows
    assert RawStore(settings.data_dir).files() == files
