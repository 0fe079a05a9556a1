"""Issue 16 deliver 7: every route of the app against every kind of caller.

The routes are enumerated from the app itself (``app.routes``, included routers flattened);
each must have a rule in :data:`RULES`, so a new route without one fails
:func:`test_every_route_has_a_rule`. The callers: anonymous; users of the owning
organisation as viewer, engineer and admin (browser sessions with their CSRF token); API keys
with the ``read``, ``upload`` and ``metrics`` scopes; an admin user and a read+upload key of
another organisation. Expected:

* anonymous: 401 on the API, a redirect to the sign-in page for the dashboard pages;
* a caller whose role or scope lacks the route's permission: 403;
* a caller of another organisation (with the permission) on a route addressing one of the
  owner's resources by its path: 404 (the resource's existence is not revealed);
* the owner's callers with the permission: anything but 5xx, 401 and 403 (and 404 only where
  the rule says the resource may legitimately be absent, e.g. a report before analysis).

API keys never open dashboard pages (they count as anonymous there).
"""

from __future__ import annotations

import io
import json
import secrets
from dataclasses import dataclass, field
from typing import Any

import pytest
from fastapi import routing
from tests.flightlog.factories import good_members, make_zip, manifest_doc

from navhealth.accounts import service as accounts
from navhealth.all_models import import_models
from navhealth.db import make_engine, make_sessionmaker

PASSWORD = "access-matrix-pw"


@dataclass(frozen=True)
class Rule:
    """How a route is gated. ``gate``: ``public`` (anyone), ``api`` (401 when anonymous),
    ``page`` (redirect to sign-in when anonymous), ``session`` (signing in and out: anyone,
    never 5xx)."""

    gate: str
    #: permission the route needs (``read``, ``upload``, ``reprocess``, ``acknowledge``,
    #: ``admin``, ``metrics``); None: any signed-in caller
    perm: str | None = None
    #: the path names one of the organisation's resources: other organisations get 404
    scoped: bool = False
    #: the owner may get 404 (the resource exists but has no analysis, or the id is made up)
    own_may_404: bool = False
    #: a dashboard form post (sends the session's CSRF token as ``csrf_token``)
    form: bool = False
    json: dict[str, Any] | None = None
    query: dict[str, str] = field(default_factory=dict)
    upload: bool = False
    #: a page's script endpoint (JSON): 401 instead of the sign-in redirect
    anon_401: bool = False


READ, PAGE = Rule("api", "read", scoped=True), Rule("page", "read", scoped=True)
RULES: dict[tuple[str, str], Rule] = {
    # public: documentation, health, static files
    ("GET", "/openapi.json"): Rule("public"),
    ("GET", "/docs"): Rule("public"),
    ("GET", "/docs/oauth2-redirect"): Rule("public"),
    ("GET", "/redoc"): Rule("public"),
    ("GET", "/static/api-docs/{name}"): Rule("public"),
    ("GET", "/static/vendor/plotly.min.js"): Rule("public"),
    ("GET", "/static/{name}"): Rule("public"),
    ("GET", "/healthz"): Rule("public"),
    ("GET", "/lang/{code}"): Rule("public"),
    ("GET", "/login"): Rule("public"),
    # signing in and out (run last: they end the callers' sessions)
    # an empty body (422): a wrong password would count against the shared client's address
    # in the sign-in back-off that the other tests of the session share
    ("POST", "/api/v1/session"): Rule("session", json={}),
    ("DELETE", "/api/v1/session"): Rule("session"),
    ("POST", "/login"): Rule("session", form=True),
    ("POST", "/logout"): Rule("session", form=True),
    ("GET", "/logout"): Rule("session"),
    # API
    ("GET", "/metrics"): Rule("api", "metrics"),
    ("GET", "/api/v1/me"): Rule("api"),
    ("POST", "/api/v1/flights"): Rule("api", "upload", upload=True),
    ("GET", "/api/v1/flights/{flight_id}"): READ,
    ("GET", "/api/v1/flights/{flight_id}/report"): Rule(
        "api", "read", scoped=True, own_may_404=True
    ),
    ("GET", "/api/v1/flights/{flight_id}/series"): Rule(
        "api", "read", scoped=True, own_may_404=True
    ),
    ("GET", "/api/v1/flights/{flight_id}/actions"): READ,
    ("GET", "/api/v1/jobs/{job_id}"): READ,
    # the event streams run until their jobs end: here they are asked for a made-up job (404),
    # which checks their gates; tests/api/test_job_events.py streams real jobs and checks the
    # other organisation's 404
    ("GET", "/api/v1/jobs/events"): Rule(
        "api", "read", own_may_404=True, query={"id": "job_matrix_none"}
    ),
    ("GET", "/api/v1/jobs/{job_id}/events"): Rule("api", "read", scoped=True, own_may_404=True),
    # no calibration job exists in this world: the owner's 404 is the made-up id's
    ("GET", "/api/v1/calibration-jobs"): Rule("api", "read"),
    ("GET", "/api/v1/calibration-jobs/{job_id}"): Rule(
        "api", "read", scoped=True, own_may_404=True
    ),
    ("POST", "/api/v1/advisories/{advisory_id}/actions"): Rule(
        "api", "acknowledge", scoped=True, json={"kind": "acknowledge", "note": "matrix"}
    ),
    ("GET", "/api/v1/aircraft"): Rule("api", "read"),
    ("GET", "/api/v1/aircraft/{tail}"): READ,
    ("GET", "/api/v1/aircraft/{tail}/flights"): READ,
    ("GET", "/api/v1/aircraft/{tail}/trends"): Rule(
        "api", "read", scoped=True, query={"sensor": "gyro_x", "metric": "F_S_max"}
    ),
    ("GET", "/api/v1/aircraft/{tail}/sensors/{sensor}/model"): Rule(
        "api", "read", scoped=True, own_may_404=True
    ),
    ("POST", "/api/v1/aircraft/{tail}/reprocess"): Rule("api", "reprocess", scoped=True),
    ("POST", "/api/v1/units/{serial}/identify"): Rule("api", "reprocess", scoped=True),
    ("GET", "/api/v1/units/{serial}/identification-jobs"): READ,
    ("GET", "/api/v1/identification-jobs"): Rule("api", "read"),
    ("GET", "/api/v1/identification-jobs/{job_id}"): READ,
    # dashboard pages
    ("GET", "/"): Rule("page", "read"),
    ("GET", "/aircraft/{tail}"): PAGE,
    ("GET", "/aircraft/{tail}/trends.csv"): Rule(
        "page", "read", scoped=True, query={"subject": "gyro_x", "metric": "F_S_max"}
    ),
    ("POST", "/aircraft/{tail}/advisories/{advisory_id}"): Rule(
        "page", "acknowledge", scoped=True, form=True
    ),
    ("GET", "/units/{serial}"): PAGE,
    ("POST", "/aircraft/{tail}/units/{serial}/identify"): Rule(
        "page", "reprocess", scoped=True, form=True
    ),
    ("GET", "/flights/{flight_id}"): PAGE,
    ("GET", "/flights/{flight_id}/report.json"): Rule(
        "page", "read", scoped=True, own_may_404=True
    ),
    ("GET", "/flights/{flight_id}/log"): PAGE,
    # the upload page shows the organisation's upload history: viewers may see it
    ("GET", "/upload"): Rule("page", "read"),
    # the upload page's script endpoints: JSON, CSRF token in X-CSRF-Token
    ("POST", "/upload/file"): Rule("page", "upload", upload=True, anon_401=True),
    ("GET", "/jobs/{job_id}/status"): Rule("page", "read", scoped=True, anon_401=True),
    ("GET", "/jobs"): Rule("page", "read"),
    ("POST", "/jobs/{job_id}/retry"): Rule("page", "admin", scoped=True, form=True),
    ("GET", "/admin"): Rule("page", "admin"),
    ("POST", "/admin/{what}"): Rule("page", "admin", own_may_404=True, form=True),
}


def app_routes(app) -> list[tuple[str, str]]:
    """(method, path) of every route, included routers flattened; HEAD is GET's twin."""
    contexts = getattr(routing, "iter_route_contexts", None)
    routes = [c.original_route for c in contexts(app.routes)] if contexts else app.routes
    out = set()
    for r in routes:
        for m in getattr(r, "methods", None) or ():
            if m != "HEAD":
                out.add((m, r.path))
    return sorted(out)


@dataclass
class Caller:
    name: str
    org: str  # "own" | "other" | ""
    perms: frozenset[str]
    key: str | None = None
    cookie: str | None = None
    csrf: str | None = None


@pytest.fixture
def world(client, settings):
    """Two organisations, their callers, and the owner's resources (a flight, its job, an
    advisory, an identification job)."""
    import_models()
    engine = make_engine(settings.database_url)
    tag = secrets.token_hex(3)
    keys: dict[str, str] = {}
    try:
        with make_sessionmaker(engine).begin() as s:
            own = accounts.create_org(s, name=f"matrix-own-{tag}")
            other = accounts.create_org(s, name=f"matrix-other-{tag}")
            for name in ("read", "upload", "metrics"):  # one key per scope
                keys[name] = accounts.create_api_key(s, org=own, name=name, scopes=[name])[1]
            keys["other"] = accounts.create_api_key(
                s, org=other, name="other", scopes=["read", "upload"]
            )[1]
            for role in ("viewer", "engineer", "admin"):
                accounts.create_user(
                    s, org=own, username=f"m-{role}-{tag}", password=PASSWORD, role=role
                )
            accounts.create_user(
                s, org=other, username=f"m-other-{tag}", password=PASSWORD, role="admin"
            )
    finally:
        engine.dispose()

    def session_of(username: str) -> tuple[str, str]:
        r = client.post("/api/v1/session", json={"username": username, "password": PASSWORD})
        assert r.status_code == 200, r.text
        cookie = client.cookies.get(settings.session_cookie)
        client.cookies.clear()
        return f"{settings.session_cookie}={cookie}", r.json()["csrf_token"]

    roles = accounts.ROLE_PERMISSIONS
    scopes = accounts.SCOPE_PERMISSIONS
    callers = [Caller("anonymous", "", frozenset())]
    for role in ("viewer", "engineer", "admin"):
        cookie, csrf = session_of(f"m-{role}-{tag}")
        callers.append(Caller(role, "own", frozenset(roles[role]), cookie=cookie, csrf=csrf))
    for name in ("read", "upload", "metrics"):
        callers.append(Caller(f"key:{name}", "own", frozenset(scopes[name]), key=keys[name]))
    cookie, csrf = session_of(f"m-other-{tag}")
    callers.append(
        Caller("other:admin", "other", frozenset(roles["admin"]), cookie=cookie, csrf=csrf)
    )
    callers.append(
        Caller(
            "other:key", "other", frozenset(scopes["read"] | scopes["upload"]), key=keys["other"]
        )
    )

    # the owner's resources
    tail = f"MX-{tag}"
    doc = manifest_doc()
    doc["tail"], doc["flight_id"] = tail, f"{tail}-1"
    serial = doc["imu"]["serial"] = f"IMU-MX-{tag}"  # other uploads carry the default serial
    data = make_zip(good_members(manifest_json=json.dumps(doc)))
    files = {"file": ("f.zip", io.BytesIO(data), "application/zip")}
    r = client.post(
        "/api/v1/flights", files=files, headers={"Authorization": f"Bearer {keys['upload']}"}
    )
    assert r.status_code == 202, r.text
    flight_id, job_id = r.json()["flight"], r.json()["job"]
    engine = make_engine(settings.database_url)
    try:
        from navhealth.flights.models import Advisory

        with make_sessionmaker(engine).begin() as s:
            adv = Advisory(flight_id=flight_id, sensor="gyro_x", severity="medium", text="m")
            s.add(adv)
            s.flush()
            advisory_id = adv.id
    finally:
        engine.dispose()
    r = client.post(
        f"/api/v1/units/{serial}/identify", headers={"Authorization": f"Bearer {keys['upload']}"}
    )
    ident_job = r.json()["id"] if r.status_code == 202 else "idj_none"
    params = {
        "flight_id": flight_id,
        "job_id": job_id,
        "advisory_id": advisory_id,
        "tail": tail,
        "serial": serial,
        "sensor": "gyro_x",
        "name": "app.css",
        "code": "en",
        "what": "revoke",
    }
    return {"callers": callers, "params": params, "ident_job": ident_job}


def test_every_route_has_a_rule(client):
    missing = [r for r in app_routes(client.app) if r not in RULES]
    assert not missing, f"routes without a rule in RULES: {missing}"
    stale = [r for r in RULES if r not in app_routes(client.app)]
    assert not stale, f"rules for routes that no longer exist: {stale}"


def _url(path: str, params: dict[str, str], ident_job: str) -> str:
    values = dict(params)
    if path.startswith("/api/v1/identification-jobs/"):
        values["job_id"] = ident_job
    if path in ("/api/v1/jobs/{job_id}/events", "/api/v1/calibration-jobs/{job_id}"):
        values["job_id"] = "job_matrix_none"  # see RULES: a stream of a real job would not end
    if path == "/static/api-docs/{name}":
        values["name"] = "swagger-ui.css"
    return path.format(**values)


def _send(client, method: str, path: str, rule: Rule, caller: Caller, url: str):
    headers: dict[str, str] = {}
    if caller.key:
        headers["Authorization"] = f"Bearer {caller.key}"
    if caller.cookie:
        headers["Cookie"] = caller.cookie
        if caller.csrf and not rule.form:
            headers["X-CSRF-Token"] = caller.csrf
    kw: dict[str, Any] = {"headers": headers, "params": rule.query, "follow_redirects": False}
    if rule.json is not None:
        kw["json"] = rule.json
    if rule.upload:
        data = make_zip(good_members())
        kw["files"] = {"file": ("f.zip", io.BytesIO(data), "application/zip")}
        if caller.csrf:
            kw["data"] = {"csrf_token": caller.csrf}
    elif rule.form:
        kw["data"] = {"csrf_token": caller.csrf or "", "key_id": "none", "kind": "acknowledge"}
    client.cookies.clear()
    return client.request(method, url, **kw)


def _expected(rule: Rule, caller: Caller) -> str:
    """``401``, ``login`` (redirect), ``403``, ``404`` or ``ok``."""
    if rule.gate in ("public", "session"):
        return "ok"
    if caller.org == "" or (rule.gate == "page" and caller.cookie is None):
        return "401" if rule.gate == "api" or rule.anon_401 else "login"
    if rule.perm is not None and rule.perm not in caller.perms:
        return "403"
    if caller.org == "other" and rule.scoped:
        return "404"
    return "ok"


def _order(item: tuple[str, str]) -> tuple[bool, str, str]:
    return (RULES[item].gate == "session", item[1], item[0])  # sign-outs last


def test_access_matrix(client, world):
    failures = []
    counts: dict[str, int] = {}
    for method, path in sorted((r for r in app_routes(client.app) if r in RULES), key=_order):
        rule = RULES[(method, path)]
        url = _url(path, world["params"], world["ident_job"])
        for caller in world["callers"]:
            r = _send(client, method, path, rule, caller, url)
            want = _expected(rule, caller)
            counts[want] = counts.get(want, 0) + 1
            code = r.status_code
            if want == "login":
                ok = code in (302, 303) and r.headers.get("location", "").startswith("/login")
            elif want == "ok" and rule.gate in ("public", "session"):
                ok = code < 500
            elif want == "ok":
                ok = code < 500 and code not in (401, 403) and (code != 404 or rule.own_may_404)
            else:
                ok = code == int(want)
            if not ok:
                failures.append(f"{method} {path} as {caller.name}: {code}, expected {want}")
    assert not failures, "\n".join(failures)
    assert counts.get("404", 0) > 0 and counts.get("403", 0) > 0 and counts.get("401", 0) > 0
