"""Issue 16 (accounts/ops): the app refuses PostgreSQL with synchronous_commit (fsync,
full_page_writes) off. Only a throwaway database the test creates is changed: fsync and
full_page_writes are server-wide and are never touched; synchronous_commit is set per database."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

from navhealth.db import NotDurableError, check_durable, make_engine
from navhealth.main import create_app

from .helpers import PG_ENV, new_database, service_settings


@pytest.fixture
def lax_database(tmp_path):
    if not os.environ.get(PG_ENV):
        pytest.skip(f"needs PostgreSQL ({PG_ENV})")
    url, drop = new_database("postgresql", tmp_path)
    name = make_url(url).database
    admin = create_engine(os.environ[PG_ENV], isolation_level="AUTOCOMMIT")
    with admin.connect() as c:
        c.execute(text(f'ALTER DATABASE "{name}" SET synchronous_commit = off'))
    admin.dispose()
    yield url
    drop()


def test_app_and_serve_refuse_synchronous_commit_off(lax_database, tmp_path):
    engine = make_engine(lax_database)
    try:
        with pytest.raises(NotDurableError, match="synchronous_commit=off"):
            check_durable(engine)
    finally:
        engine.dispose()
    with pytest.raises(NotDurableError, match="could lose confirmed uploads"):
        with TestClient(create_app(service_settings(lax_database, tmp_path / "d"))):
            pass
    env = {**os.environ, "NAVHEALTH_DATABASE_URL": lax_database}
    r = subprocess.run(
        [sys.executable, "-m", "navhealth.cli", "serve", "--port", "1"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode != 0 and len(lines) == 1 and "synchronous_commit=off" in lines[0]


def test_the_machines_server_is_durable():
    if not os.environ.get(PG_ENV):
        pytest.skip(f"needs PostgreSQL ({PG_ENV})")
    engine = make_engine(os.environ[PG_ENV])
    try:
        check_durable(engine)  # the test service databases start, so this must hold
    finally:
        engine.dispose()
