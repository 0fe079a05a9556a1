"""Issue 16 deliver 1: an upload's validation read runs in an inspection process, not in the API.

The answer is the one an in-process read gives (202 for a valid log, 422 with the reader's
own problems for an invalid one); an inspection that dies, runs out of memory or times out is
503 with ``Retry-After``, and leaves no row, raw file or temp file. The stand-in tasks are
this module's functions (a pool process imports them by name).
"""

from __future__ import annotations

import os
import signal
import time

import pytest
from tests.reliability import bombs

from navhealth.flightlog import DEFAULT_LIMITS, FlightLogError, detect_format, read_any
from navhealth.flightlog.limits import for_upload
from navhealth.flights.inspector import Inspector
from navhealth.storage import RawStore

from .helpers import flight_zip, make_org, table_counts, upload


def kill_self(path: str, limits, overrides) -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def out_of_memory(path: str, limits, overrides) -> None:
    raise MemoryError


def hang(path: str, limits, overrides) -> None:
    time.sleep(3600)


@pytest.fixture(scope="module", autouse=True)
def quiet_after(service):
    """Wait for this module's analyses to end: a test after it may need the database idle
    (tests/api/test_db_availability.py takes SQLite's write lock with no wait)."""
    client = service[0]
    yield
    t0 = time.monotonic()
    while time.monotonic() - t0 < 300:
        jobs = client.get("/healthz").json().get("jobs", {})
        if not jobs.get("queued") and not jobs.get("running"):
            return
        time.sleep(0.5)


@pytest.fixture
def org(settings):
    return make_org(settings.database_url)


@pytest.fixture
def no_read_here(monkeypatch):
    """Every reader entry point of this (the API's) process fails the test if it is called."""
    import navhealth.flightlog as fl
    import navhealth.flightlog.detect as detect
    import navhealth.flightlog.inspection as inspection

    def refuse(*a, **k):
        raise AssertionError("the API process read the log itself")

    for mod in (fl, detect, inspection):
        monkeypatch.setattr(mod, "read_any", refuse)
        monkeypatch.setattr(mod, "detect_format", refuse)


@pytest.fixture
def stand_in(client):
    """``use(task)`` gives the app an inspector running ``task``; the app's own comes back
    after the test (the stand-ins are closed)."""
    state = client.app.state
    own, made = state.inspector, []

    def use(task, timeout_s: float = 60.0) -> Inspector:
        state.inspector = Inspector(1, timeout_s=timeout_s, task=task)
        made.append(state.inspector)
        return state.inspector

    yield use
    state.inspector = own
    for insp in made:
        insp.close()


#: the rows an upload writes (analyses of earlier tests' uploads may add results meanwhile)
UPLOAD_TABLES = ("flights", "jobs", "idempotency_keys", "aircraft", "sensor_units")


def _stored(settings) -> tuple[dict[str, int], set, list]:
    """Upload rows, raw files and temp files as they are now."""
    counts = table_counts(settings.database_url)
    tmp = settings.data_dir / "tmp"
    temps = sorted(p.name for p in tmp.iterdir()) if tmp.exists() else []
    rows = {t: counts[t] for t in UPLOAD_TABLES}
    return rows, RawStore(settings.data_dir).files(), temps


def test_valid_upload_is_read_in_an_inspection_process(client, settings, org, no_read_here):
    _, key = org
    r = upload(client, key, flight_zip(31, tail="INS-1"))
    assert r.status_code == 202, r.text  # no reader of this process was called
    pids = client.app.state.inspector.pids()
    assert pids and os.getpid() not in pids


def test_inspector_summary_comes_from_another_process(tmp_path):
    path = tmp_path / "f.zip"
    path.write_bytes(flight_zip(35, tail="INS-5"))
    insp = Inspector(1, timeout_s=60.0)
    try:
        summary = insp.inspect(path, DEFAULT_LIMITS, {})
    finally:
        insp.close()
    log = read_any(path)
    assert summary.pid != os.getpid()
    assert (summary.tail, summary.flight_id, summary.start_utc) == (
        log.manifest.tail,
        log.manifest.flight_id,
        log.manifest.start_utc,
    )
    assert summary.duration_s == log.duration_s
    assert summary.format == detect_format(path)


def test_valid_upload_records_what_the_log_says(client, settings, org):
    _, key = org
    blob = flight_zip(32, tail="INS-2", imu_serial="IMU-INS-2")
    r = upload(client, key, blob)
    assert r.status_code == 202, r.text
    f = client.get(
        f"/api/v1/flights/{r.json()['flight']}", headers={"Authorization": f"Bearer {key}"}
    ).json()
    log = read_any(blob)
    m = log.manifest
    assert (f["tail"], f["flight_id"], f["imu_serial"]) == (m.tail, m.flight_id, m.imu_serial)
    assert f["start_utc"] == m.start_utc.replace("+00:00", "Z")
    assert f["duration_s"] == pytest.approx(log.duration_s)
    assert f["format"] == detect_format(blob)


@pytest.mark.parametrize(
    "make",
    [
        lambda: bombs.v1_bomb("imu.csv", b"t\n"),  # manifest keys missing, empty members
        lambda: flight_zip(33)[:-2000],  # truncated archive
        lambda: b"not a flight log at all\n" * 10,
    ],
    ids=["v1-missing-keys", "truncated", "unrecognised"],
)
def test_invalid_upload_is_422_with_the_readers_own_problems(client, settings, org, make):
    _, key = org
    blob = make()
    with pytest.raises(FlightLogError) as inline:
        read_any(blob, limits=for_upload(settings.max_upload_bytes))
    before = _stored(settings)
    r = upload(client, key, blob)
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["error"] == "invalid_flight_log"
    assert body["problems"] == inline.value.to_json()
    assert body["detail"] == f"invalid flight log: {len(inline.value.problems)} problem(s)"
    assert _stored(settings) == before


@pytest.mark.parametrize(
    ("task", "timeout_s", "reason", "text"),
    [
        (kill_self, 60.0, "inspection_failed", "died"),
        (out_of_memory, 60.0, "inspection_failed", "ran out of memory"),
        (hang, 1.0, "inspection_timeout", "longer than 1 s"),
    ],
    ids=["killed", "MemoryError", "timeout"],
)
def test_failed_inspection_is_503_and_stores_nothing(
    client, settings, org, stand_in, task, timeout_s, reason, text
):
    _, key = org
    stand_in(task, timeout_s)
    before = _stored(settings)
    r = upload(client, key, flight_zip(34, tail="INS-4"))
    assert r.status_code == 503, r.text
    body = r.json()
    assert body["error"] == "unavailable" and body["reason"] == reason, body
    assert text in body["detail"] and "nothing was stored" in body["detail"]
    assert int(r.headers["Retry-After"]) > 0
    assert _stored(settings) == before  # no row, no raw file, no temp file
    # the same upload through a real inspector goes through (nothing half-stored was in its way)
    stand_in(None)
    again = upload(client, key, flight_zip(34, tail="INS-4"))
    assert again.status_code in (200, 202), again.text
