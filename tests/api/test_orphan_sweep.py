"""Issue 16 M3: temp uploads and unreferenced raw logs left by crashes are swept (startup and
periodically), never a referenced log nor one still inside its grace period."""

from __future__ import annotations

import hashlib
import os
import time

from fastapi.testclient import TestClient

from navhealth.main import create_app
from navhealth.storage import RawStore

from .helpers import flight_zip, make_org, new_database, service_settings, upload

HOUR = 3600.0


def _age(path, seconds: float) -> None:
    t = time.time() - seconds
    os.utime(path, (t, t))


def _raw(store: RawStore, data: bytes):
    p = store.path_for(hashlib.sha256(data).hexdigest())
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_bytes(data)
    return p


def test_store_sweep_removes_only_stale_orphans(tmp_path):
    store = RawStore(tmp_path)
    store.tmp.mkdir(parents=True)
    stale_part, live_part = store.tmp / "upload-a.part", store.tmp / "upload-b.part"
    stale_part.write_bytes(b"x")
    live_part.write_bytes(b"y")
    kept, orphan, young = _raw(store, b"kept"), _raw(store, b"orphan"), _raw(store, b"young")
    for p in (stale_part, kept, orphan):
        _age(p, 2 * HOUR)
    removed = store.sweep_orphans(lambda: {kept.name}, older_than_s=HOUR)
    assert removed == (1, 1)
    assert not stale_part.exists() and not orphan.exists()
    assert live_part.exists() and kept.exists() and young.exists()


def test_reused_file_gets_a_fresh_grace_period(tmp_path):
    """A crash left the file; a new upload of the same content re-uses it before its row
    commits: commit() refreshes the mtime, so the sweep leaves it alone."""
    import asyncio
    from concurrent.futures import ThreadPoolExecutor

    store = RawStore(tmp_path)
    orphan = _raw(store, b"same content")
    _age(orphan, 2 * HOUR)

    async def chunks():
        yield b"same content"

    # in a thread of its own: the test's thread may already run a loop (another file's fixture)
    with ThreadPoolExecutor(1) as pool:
        up = pool.submit(asyncio.run, store.receive(chunks(), limit=1 << 20)).result()
    assert store.commit(up).created is False
    assert store.sweep_orphans(set, older_than_s=HOUR) == (0, 0)
    assert orphan.exists()


def test_app_start_sweeps_crash_leftovers(tmp_path):
    url, _ = new_database("sqlite", tmp_path)
    settings = service_settings(url, tmp_path / "data", warmup=False)
    store = RawStore(settings.data_dir)
    with TestClient(create_app(settings)) as c:  # a first run stores one real flight
        _, key = make_org(url)
        r = upload(c, key, flight_zip(61, tail="SW-1"))
        assert r.status_code == 202, r.text
    (stored,) = [p for p in store.files() if p.parent.parent.parent == store.raw]
    _age(stored, 2 * HOUR)
    orphan = _raw(store, b"left by a crash between rename and commit")
    part = store.tmp / "upload-dead.part"
    part.write_bytes(b"killed mid-upload")
    for p in (orphan, part):
        _age(p, 2 * HOUR)
    with TestClient(create_app(settings)):
        t0 = time.monotonic()
        while (orphan.exists() or part.exists()) and time.monotonic() - t0 < 10:
            time.sleep(0.05)
    assert not orphan.exists() and not part.exists()
    assert stored.exists()  # referenced by its flight
