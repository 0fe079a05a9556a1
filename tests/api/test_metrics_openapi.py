"""Issue 16 L: /metrics authenticated by default (admin or a ``metrics`` key, or an address
in NAVHEALTH_METRICS_OPEN_TO); the OpenAPI documents the error body served, 401/403/404 and
the security schemes."""

from __future__ import annotations

import pytest

from navhealth.errors import ErrorOut

from .helpers import auth, make_org


def test_metrics_needs_a_metrics_key_or_an_admin(client, settings):
    r = client.get("/metrics")
    assert r.status_code == 401 and r.headers["WWW-Authenticate"] == "Bearer"
    _, reader = make_org(settings.database_url, scopes=("read",))
    assert client.get("/metrics", headers=auth(reader)).status_code == 403
    _, scraper = make_org(settings.database_url, scopes=("metrics",))
    r = client.get("/metrics", headers=auth(scraper))
    assert r.status_code == 200 and "navhealth_jobs" in r.text


@pytest.fixture
def open_to(settings):
    old = settings.metrics_open_to
    yield settings
    settings.metrics_open_to = old


def test_metrics_open_to_listed_addresses(client, open_to):
    open_to.metrics_open_to = "10.0.0.0/8, not-an-address"
    assert client.get("/metrics").status_code == 401  # the test client is not in 10/8
    open_to.metrics_open_to = "10.0.0.0/8,testclient"
    assert client.get("/metrics").status_code == 401  # host names are not addresses


def test_metrics_open_to_the_client_address(open_to, tmp_path):
    """A real client address (uvicorn's would be 127.0.0.1) in the list reads without a key."""
    from fastapi.testclient import TestClient

    from navhealth.main import create_app

    from .helpers import new_database, service_settings

    url, _ = new_database("sqlite", tmp_path)
    s = service_settings(url, tmp_path / "d", warmup=False, metrics_open_to="127.0.0.0/8")
    with TestClient(create_app(s), client=("127.0.0.1", 50000)) as c:
        assert c.get("/metrics").status_code == 200
        s.metrics_open_to = ""
        assert c.get("/metrics").status_code == 401


def test_openapi_documents_the_served_errors(client):
    spec = client.get("/openapi.json").json()
    text = str(spec)
    assert "HTTPValidationError" not in text
    bearer = spec["components"]["securitySchemes"]["bearerAuth"]
    assert (bearer["type"], bearer["scheme"]) == ("http", "bearer")
    ref = {"$ref": "#/components/schemas/ErrorOut"}
    for path, item in spec["paths"].items():
        if not path.startswith("/api/v1/") and path != "/metrics":
            continue
        for method, op in item.items():
            codes = set(op["responses"])
            assert "503" in codes, (path, method)
            if path != "/api/v1/session":  # sign-in and sign-out answer without credentials
                assert {"401", "403"} <= codes, (path, method)
                assert op["security"] == [{"bearerAuth": []}, {"sessionCookie": []}]
            else:
                assert "security" not in op, (path, method)
                assert ("401" in codes) == (method == "post"), (path, method)  # wrong password
            if "{" in path:
                assert "404" in codes, (path, method)
            for code, resp in op["responses"].items():
                if code[0] in "45":
                    assert resp["content"]["application/json"]["schema"] == ref, (path, code)
    assert "429" in spec["paths"]["/api/v1/session"]["post"]["responses"]


@pytest.mark.parametrize(
    ("path", "status", "authenticated"),
    [
        ("/api/v1/flights/fl_nope", 404, True),
        ("/api/v1/aircraft", 401, False),
        ("/api/v1/aircraft/x/trends", 422, True),  # required query parameters missing
    ],
)
def test_served_errors_match_the_model(client, settings, path, status, authenticated):
    _, key = make_org(settings.database_url)
    r = client.get(path, headers=auth(key) if authenticated else {})
    assert r.status_code == status, r.text
    ErrorOut.model_validate(r.json())
