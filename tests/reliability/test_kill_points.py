"""Issue 16 deliver 4: SIGKILL at each deterministic point of the ingest, then a restart.

A child process (``kill_point_child.py``) serves one upload and kills itself at the point;
a fresh app on the same database and data directory then starts (its start-up sweep acts on
leftovers older than ``orphan_grace_s`` 0.5 s). After every point: the database is
consistent (SQLite's ``integrity_check``; every flight row has its raw file and a job), no
temp or raw file is left that no flight names, and the client's retry of the same upload
ends with one flight: 202 where the kill came before the commit (nothing was confirmed,
nothing kept), 200 with the flight the killed server had committed where it came after (and
that flight's job, committed but never sent, is analysed after the restart).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from sqlalchemy import text
from tests.api.helpers import (
    PG_ENV,
    flight_zip,
    make_org,
    new_database,
    service_settings,
    wait_job,
)

from navhealth.db import make_engine

ROOT = Path(__file__).resolve().parents[2]
POINTS = ("after_fsync", "after_rename", "before_commit", "after_commit")
#: the file-system points are the same code on either database: PostgreSQL runs the two
#: transaction points
CASES = [(p, "sqlite") for p in POINTS] + (
    [(p, "postgresql") for p in ("before_commit", "after_commit")] if os.environ.get(PG_ENV) else []
)


def _state(url: str, kind: str, data: Path) -> dict:
    engine = make_engine(url)
    try:
        with engine.connect() as c:
            rows = dict(c.execute(text("SELECT id, sha256 FROM flights")).all())
            jobs = {r[0] for r in c.execute(text("SELECT flight_id FROM jobs")).all()}
            integrity = (
                c.execute(text("PRAGMA integrity_check")).scalar_one() if kind == "sqlite" else "ok"
            )
    finally:
        engine.dispose()
    raw = {p.name for p in (data / "raw").rglob("*") if p.is_file()}
    temps = [p.name for p in (data / "tmp").glob("*")] if (data / "tmp").exists() else []
    return {"rows": rows, "jobs": jobs, "integrity": integrity, "raw": raw, "temps": temps}


@pytest.mark.parametrize(("point", "kind"), CASES)
def test_a_kill_at_each_ingest_point_loses_nothing_confirmed_and_leaves_no_orphan(
    point, kind, tmp_path
):
    from fastapi.testclient import TestClient

    from navhealth.main import create_app

    url, drop = new_database(kind, tmp_path)
    data = tmp_path / "data"
    _, key = make_org(url)
    blob = flight_zip(seed=16)
    upload = tmp_path / "k.zip"
    upload.write_bytes(blob)
    try:
        child = subprocess.run(
            [sys.executable, "-m", "tests.reliability.kill_point_child",
             url, str(data), key, point, str(upload)],
            cwd=ROOT, capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert child.returncode == -9, (child.returncode, child.stdout, child.stderr[-2000:])
        killed = _state(url, kind, data)
        committed = point == "after_commit"
        assert len(killed["rows"]) == (1 if committed else 0), killed
        time.sleep(0.6)  # the leftovers are older than the grace below: the sweep takes them
        settings = service_settings(url, data, orphan_grace_s=0.5)
        with TestClient(create_app(settings)) as client:
            deadline = time.monotonic() + 20
            while True:  # the start-up sweep runs in the sweeper's thread
                now = _state(url, kind, data)
                if not now["temps"] and now["raw"] <= set(now["rows"].values()):
                    break
                assert time.monotonic() < deadline, now
                time.sleep(0.2)
            assert now["integrity"] == "ok"
            assert set(now["rows"].values()) <= now["raw"]  # every row has its raw file
            assert set(now["rows"]) <= now["jobs"]  # and a job
            # the client never got an answer: it retries the same upload
            r = client.post(
                "/api/v1/flights",
                files={"file": ("k.zip", blob, "application/zip")},
                headers={"Authorization": f"Bearer {key}"},
            )
            assert r.status_code == (200 if committed else 202), r.text
            if committed:  # the job the killed server committed runs after the restart
                assert r.json()["flight"] == next(iter(killed["rows"]))
                assert wait_job(client, key, r.json()["job"])["status"] == "succeeded"
        final = _state(url, kind, data)
        assert len(final["rows"]) == 1 and final["integrity"] == "ok" and not final["temps"]
        assert final["raw"] == set(final["rows"].values())
    finally:
        drop()
