"""Issue 16 H2 (reads and password hashing hold no SQLite write lock) and M4 (a busy or
unreachable database is 503 + Retry-After; the CLI says so in one line)."""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
import time

import pytest
from sqlalchemy.engine import make_url

from navhealth.accounts import security
from navhealth.db import make_engine, make_sessionmaker, read_only

from .helpers import auth, make_org

UNREACHABLE = "postgresql+psycopg://nobody:secret@127.0.0.1:9/none"


@pytest.fixture
def sqlite_file(settings):
    if not settings.database_url.startswith("sqlite"):
        pytest.skip("SQLite's write lock only")
    return make_url(settings.database_url).database


def _hold_write_lock(path: str) -> sqlite3.Connection:
    """Another process's writer: the database write lock, held until rollback."""
    c = sqlite3.connect(path, timeout=0, isolation_level=None)
    c.execute("BEGIN IMMEDIATE")
    return c


def test_reads_do_not_wait_for_a_writer(client, settings, sqlite_file):
    _, key = make_org(settings.database_url)
    writer = _hold_write_lock(sqlite_file)
    try:
        t0 = time.monotonic()
        r = client.get("/api/v1/aircraft", headers=auth(key))
        waited = time.monotonic() - t0
    finally:
        writer.rollback()
        writer.close()
    assert r.status_code == 200, r.text
    assert waited < 10.0  # busy_timeout is 30 s: a read taking the write lock would wait it out


def test_password_hash_runs_without_the_write_lock(client, settings, sqlite_file, monkeypatch):
    make_org(settings.database_url, users={"h2-user": ("correct horse 3", "viewer")})
    seen = []
    real = security.verify_password

    def verify(h: str, p: str) -> bool:
        try:  # during the ~0.5 s hash another writer must get the lock at once
            c = _hold_write_lock(sqlite_file)
            c.rollback()
            c.close()
            seen.append("free")
        except sqlite3.OperationalError as exc:
            seen.append(str(exc))
        return real(h, p)

    monkeypatch.setattr(security, "verify_password", verify)
    client.cookies.clear()
    try:
        r = client.post(
            "/api/v1/session", json={"username": "h2-user", "password": "correct horse 3"}
        )
    finally:
        client.cookies.clear()
    assert r.status_code == 200, r.text
    assert seen == ["free"]


@pytest.fixture
def unreachable(client):
    state = client.app.state
    old = state.sessions, state.read_sessions
    engine = make_engine(UNREACHABLE)
    state.sessions = make_sessionmaker(engine)
    state.read_sessions = make_sessionmaker(read_only(engine))
    yield
    state.sessions, state.read_sessions = old
    engine.dispose()


@pytest.mark.parametrize("method", ["GET", "POST"])
def test_unreachable_database_is_503_with_retry_after(client, unreachable, method):
    key = "nh_00000000_" + "x" * 32
    if method == "GET":
        r = client.get("/api/v1/aircraft", headers=auth(key))
    else:
        r = client.post("/api/v1/aircraft/T-1/reprocess", headers=auth(key))
    assert r.status_code == 503, r.text
    assert r.headers["Retry-After"] == "5"
    assert r.json()["error"] == "database_unavailable"
    assert "secret" not in r.text


@pytest.mark.parametrize("command", [["migrate"], ["serve", "--port", "1"]])
def test_cli_names_an_unreachable_database_in_one_line(command):
    env = {**os.environ, "NAVHEALTH_DATABASE_URL": UNREACHABLE}
    r = subprocess.run(
        [sys.executable, "-m", "navhealth.cli", *command],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert r.returncode != 0
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert "Traceback" not in r.stderr, r.stderr
    assert len(lines) == 1 and "cannot use the database" in lines[0], r.stderr
    assert "127.0.0.1:9/none" in lines[0] and "secret" not in lines[0]
