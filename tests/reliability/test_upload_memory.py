"""Issue 16 deliver 1: the API process's memory does not follow the size of the log it checks.

The soak's near-limit case (an honest v1 member at 0.9 x the expansion limit of a 6 MiB
upload limit: 43 MiB of numeric CSV, ~2 MiB sent) took the API process ~660 MiB above idle
while it parsed it in place (docs/reliability.md, Soak 1). Here the same case goes through a
real app: the test process (which is the API process under TestClient) peaks a few MiB,
and an inspection process bounded below what the read needs answers 503 with nothing stored.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from tests.api.helpers import flight_zip, make_org, new_database, service_settings, upload
from tests.reliability import bombs

from navhealth.flightlog.limits import for_upload
from navhealth.flights.inspector import Inspector
from navhealth.main import create_app
from navhealth.storage import RawStore

MAX_UPLOAD_MB = 6.0  # the soak corpus server's limit (tests/soak/run.py)
MIB = 1 << 20


def _status_mib(pid: int | str, field: str) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024
    raise KeyError(field)


@pytest.fixture(scope="module")
def near_limit() -> bytes:
    """tests/soak/corpus.py's ``near/v1-imu-0.9x-expanded-limit`` (no tail: 422 after the
    whole member is parsed)."""
    size = int(8 * MAX_UPLOAD_MB * MIB * 0.9)  # limits.for_upload: 8 x the upload limit
    head = b"t,dvx,dvy,dvz,dthx,dthy,dthz\n"
    return bombs.v1_bomb("imu.csv", head + bombs.low_entropy(size))


@pytest.fixture(scope="module")
def app_client(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("upload-memory")
    url, drop = new_database("sqlite", tmp)
    settings = service_settings(url, tmp / "data", max_upload_mb=MAX_UPLOAD_MB, warmup=False)
    with TestClient(create_app(settings)) as client:
        yield client, settings, make_org(url)[1]
    drop()


@pytest.mark.skipif(not Path("/proc/self/clear_refs").exists(), reason="needs Linux /proc")
def test_near_limit_log_leaves_the_api_process_flat(app_client, near_limit):
    client, settings, key = app_client
    assert len(near_limit) < settings.max_upload_bytes
    # the inspection process is started by a first upload, so its spawn is not measured
    assert upload(client, key, b"warm-up: not a log").status_code == 422
    Path("/proc/self/clear_refs").write_text("5")  # VmHWM := VmRSS
    before = _status_mib("self", "VmRSS")
    r = upload(client, key, near_limit)
    peak = _status_mib("self", "VmHWM") - before
    assert r.status_code == 422, r.text
    assert any(p["column"] == "tail" for p in r.json()["problems"])
    # the read itself needs ~620 MiB (docs/reliability.md); sending ~2 MiB needs a few
    assert peak < 64, f"the API process peaked {peak:.0f} MiB above its RSS before the upload"


def test_inspection_past_its_memory_bound_is_503_and_stores_nothing(app_client, near_limit):
    client, settings, key = app_client
    state = client.app.state
    own = state.inspector
    probe = Inspector(1, timeout_s=120.0)
    try:  # the address space an inspection process has after reading a normal log
        tmp = settings.data_dir / "probe.zip"
        tmp.write_bytes(flight_zip(7))
        probe.inspect(tmp, for_upload(settings.max_upload_bytes), {})
        vm_mib = _status_mib(probe.pids()[0], "VmSize")
        tmp.unlink()
    finally:
        probe.close()
    state.inspector = Inspector(1, timeout_s=120.0, max_memory_mb=vm_mib + 256)
    try:
        store = RawStore(settings.data_dir)
        files = store.files()
        r = upload(client, key, near_limit)
        assert r.status_code == 503, r.text
        body = r.json()
        assert body["reason"] == "inspection_failed", body
        assert r.headers["Retry-After"]
        assert store.files() == files
        assert not list((settings.data_dir / "tmp").glob("*"))
        # a normal log still goes through under the same bound
        ok = upload(client, key, flight_zip(7))
        assert ok.status_code == 202, ok.text
    finally:
        state.inspector.close()
        state.inspector = own
