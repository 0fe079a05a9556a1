"""Fixtures of the API tests: one migrated database per backend (SQLite always, PostgreSQL
when NAVHEALTH_TEST_DATABASE_URL is set), the real app with its local process pool, and a
TestClient (httpx) against it. Tests isolate by organisation (each makes its own)."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from navhealth.main import create_app

from .helpers import backends, new_database, service_settings


@pytest.fixture(scope="session")
def warm_numba():
    """Compile/load the numba kernels once per test session (in this process)."""
    from navhealth.flights.tasks import warm_up

    return warm_up()


@pytest.fixture(scope="session", params=backends())
def service(request, tmp_path_factory, warm_numba):
    """(client, settings) of a running app on a fresh migrated database of one backend."""
    tmp = tmp_path_factory.mktemp(f"svc-{request.param}")
    url, drop = new_database(request.param, tmp)
    settings = service_settings(url, tmp / "data")
    app = create_app(settings)
    with TestClient(app) as client:
        yield client, settings
    drop()


@pytest.fixture
def client(service):
    return service[0]


@pytest.fixture
def settings(service):
    return service[1]
