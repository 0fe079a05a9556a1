"""Issue 16 M2: over-long identifiers, control characters and '/' in a tail are 422 naming the
field (SQLite and PostgreSQL), the reader and `navhealth validate` say the same."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from tests.flightlog.factories import good_members, make_zip, manifest_doc

from navhealth.flightlog import FlightLogError, read_any
from navhealth.storage import RawStore

from .helpers import auth, make_org, table_counts, upload


def _with_manifest(**changes) -> bytes:
    """A small valid v1 log (hand-written, 5 s) whose manifest has ``changes`` (dotted keys)."""
    doc = manifest_doc()
    for path, value in changes.items():
        obj = doc
        *parents, key = path.split(".")
        for p in parents:
            obj = obj[p]
        obj[key] = value
    return make_zip(good_members(manifest_json=json.dumps(doc)))


CASES = {
    "tail_too_long": ({"tail": "T" * 65}, "tail", "tail is 65 characters long; at most 64"),
    "tail_900k": ({"tail": "T" * 900_000}, "tail", "at most 64 are allowed"),
    "flight_id_too_long": (
        {"flight_id": "F" * 129},
        "flight_id",
        "flight_id is 129 characters long; at most 128",
    ),
    "imu_serial_too_long": (
        {"imu.serial": "S" * 101},
        "imu.serial",
        "imu.serial is 101 characters long; at most 100",
    ),
    "tail_nul": ({"tail": "LIM\x00-1"}, "tail", "control or format character U+0000"),
    "flight_id_newline": ({"flight_id": "a\nb"}, "flight_id", "character U+000A at position 2"),
    "tail_slash": ({"tail": "LIM/1"}, "tail", "contains '/'"),
}


@pytest.fixture
def org(settings):
    return make_org(settings.database_url)


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_identifier_is_422_naming_the_field(client, settings, org, case):
    changes, field, text = CASES[case]
    _, key = org
    rows, files = table_counts(settings.database_url), RawStore(settings.data_dir).files()
    r = upload(client, key, _with_manifest(**changes))
    assert r.status_code == 422, r.text[:500]
    (p,) = [p for p in r.json()["problems"] if p["column"] == field]
    assert p["member"] == "manifest.json" and text in p["message"]
    assert table_counts(settings.database_url) == rows
    assert RawStore(settings.data_dir).files() == files


def test_override_of_a_foreign_log_is_held_to_the_same_rules(client, settings, org, tmp_path):
    """KF-GINS logs take their tail from the upload's form field: '/' there is 422 too."""
    from tests.flightlog.test_readers_kfgins import _zip as kfgins_zip

    src = kfgins_zip(tmp_path)
    assert read_any(src, tail="KF-1").manifest.tail == "KF-1"
    with pytest.raises(FlightLogError) as err:
        read_any(src, tail="KF/1")
    assert [(p.column, "'/'" in p.message) for p in err.value.problems] == [("tail", True)]
    _, key = org
    rows = table_counts(settings.database_url)
    files = {"file": ("kf.zip", src.read_bytes(), "application/zip")}
    r = client.post("/api/v1/flights", files=files, data={"tail": "KF/1"}, headers=auth(key))
    assert r.status_code == 422, r.text
    assert [p["column"] for p in r.json()["problems"]] == ["tail"]
    assert table_counts(settings.database_url) == rows


def test_cli_validate_says_the_same(tmp_path):
    path = tmp_path / "bad.zip"
    path.write_bytes(_with_manifest(tail="T" * 65))
    r = subprocess.run(
        [sys.executable, "-m", "navhealth.cli", "validate", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode != 0
    assert "tail is 65 characters long; at most 64 are allowed" in r.stdout + r.stderr
