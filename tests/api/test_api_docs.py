"""The API docs work offline: /docs and /redoc reference only same-origin URLs, every asset
they reference answers 200 from the installed package; the OpenAPI document declares the
bearer scheme on the operations that need a caller and on no others."""

from __future__ import annotations

import re
from urllib.parse import urlsplit

import pytest
from fastapi.testclient import TestClient

from navhealth.main import create_app

from .helpers import auth, make_org, new_database, service_settings


@pytest.fixture(scope="module")
def docs_client(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("apidocs")
    url, drop = new_database("sqlite", tmp)
    settings = service_settings(url, tmp / "data")
    with TestClient(create_app(settings)) as client:
        yield client, url
    drop()


def _refs(html: str) -> list[str]:
    """Every URL the page loads or points at: src/href attributes and quoted URLs in scripts."""
    refs = re.findall(r'(?:src|href)\s*=\s*"([^"]*)"', html)
    refs += re.findall(r"""(?:url|openapi_url)\s*:\s*['"]([^'"]+)['"]""", html)
    refs += re.findall(r"https?://[^\s'\"<>)]+", html)
    return refs


@pytest.mark.parametrize("path", ["/docs", "/redoc"])
def test_docs_pages_load_nothing_from_outside(docs_client, path):
    client, _ = docs_client
    r = client.get(path)
    assert r.status_code == 200 and "text/html" in r.headers["content-type"]
    refs = _refs(r.text)
    assert refs, "the page references its assets"
    for ref in refs:
        parts = urlsplit(ref)
        assert not parts.scheme and not parts.netloc, f"{path} loads {ref} from outside"
        assert ref.startswith("/"), ref
    assets = [u for u in refs if u.startswith("/static/api-docs/")]
    assert len(assets) >= (3 if path == "/docs" else 2)  # js (+ css) and favicon
    for ref in assets + ["/openapi.json"]:
        a = client.get(ref)
        assert a.status_code == 200 and len(a.content) > 1000, ref
    csp = r.headers["content-security-policy"]
    for directive in ("default-src 'self'", "img-src 'self' data:", "connect-src 'self'"):
        assert directive in csp, csp
    if path == "/docs":
        assert "validatorUrl" in r.text and '"validatorUrl": null' in r.text
    assert client.get("/static/api-docs/../../pyproject.toml").status_code == 404
    assert client.get("/static/api-docs/core.py").status_code == 404


def test_openapi_declares_the_bearer_scheme(docs_client):
    client, url = docs_client
    spec = client.get("/openapi.json").json()
    schemes = spec["components"]["securitySchemes"]
    assert schemes["bearerAuth"] == {**schemes["bearerAuth"], "type": "http", "scheme": "bearer"}
    assert schemes["sessionCookie"]["in"] == "cookie"
    secured = {
        (path, method)
        for path, ops in spec["paths"].items()
        for method, op in ops.items()
        if {"bearerAuth": []} in op.get("security", [])
    }
    assert ("post", "/api/v1/flights") in {(m, p) for p, m in secured}
    assert ("/api/v1/aircraft/{tail}/trends", "get") in secured
    assert ("/healthz", "get") not in secured and ("/metrics", "get") in secured
    # what the document says is what the server does: a secured path answers 401 without a
    # key, 200 with one
    _, key = make_org(url)
    assert client.get("/api/v1/aircraft").status_code == 401
    assert client.get("/api/v1/aircraft", headers=auth(key)).status_code == 200
    assert ("/api/v1/aircraft", "get") in secured


def test_serve_help_says_what_it_serves(capsys):
    from navhealth.cli import build_parser

    parser = build_parser()
    with pytest.raises(SystemExit):
        parser.parse_args(["serve", "--help"])
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps to the terminal's width
    assert "later" not in text
    assert "dashboard" in text and "/docs" in text and "Bearer" in text
    assert "NAVHEALTH_QUEUE=celery" in text and "navhealth worker" in text
    with pytest.raises(SystemExit):
        parser.parse_args(["--help"])
    assert "later the dashboard" not in " ".join(capsys.readouterr().out.split())
