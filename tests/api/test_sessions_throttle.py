"""Issue 16 M7 (sign-out revokes the session server-side) and M8 (sign-in back-off)."""

from __future__ import annotations

import secrets
from types import SimpleNamespace

import pytest

from navhealth.accounts import security
from navhealth.accounts.throttle import LoginThrottle

from .helpers import make_org

PASSWORD = "correct horse 2"


@pytest.fixture
def user(settings):
    name = f"u-{secrets.token_hex(4)}"
    make_org(settings.database_url, users={name: (PASSWORD, "engineer")})
    return name


@pytest.fixture
def fresh_client(client):
    client.cookies.clear()
    yield client
    client.cookies.clear()


def _login(client, name, password=PASSWORD):
    return client.post("/api/v1/session", json={"username": name, "password": password})


def test_signed_out_cookie_no_longer_works(fresh_client, settings, user):
    c = fresh_client
    r = _login(c, user)
    assert r.status_code == 200, r.text
    csrf = r.json()["csrf_token"]
    cookie = c.cookies.get(settings.session_cookie)
    assert c.get("/api/v1/me").status_code == 200
    assert c.delete("/api/v1/session", headers={"X-CSRF-Token": csrf}).status_code == 204
    c.cookies.clear()
    c.cookies.set(settings.session_cookie, cookie)  # the copied cookie, still correctly signed
    r = c.get("/api/v1/me")
    assert r.status_code == 401, r.text
    r = c.get("/", follow_redirects=False)  # the dashboard refuses it too
    assert r.status_code in (302, 303, 307) and "/login" in r.headers["location"]


def test_dashboard_sign_out_revokes_the_session(fresh_client, settings, user):
    c = fresh_client
    assert _login(c, user).status_code == 200
    cookie = c.cookies.get(settings.session_cookie)
    assert c.get("/logout", follow_redirects=False).status_code == 303
    c.cookies.set(settings.session_cookie, cookie)
    assert c.get("/api/v1/me").status_code == 401


def test_throttle_backs_off_and_forgets():
    now = [0.0]
    t = LoginThrottle(max_failures=3, base_s=1.0, max_s=8.0, window_s=60.0, clock=lambda: now[0])
    for _ in range(2):
        t.failed("k")
    assert t.retry_after("k") == 0.0
    t.failed("k")
    assert t.retry_after("k") == pytest.approx(1.0)
    t.failed("k")
    assert t.retry_after("k") == pytest.approx(2.0)
    for _ in range(5):
        t.failed("k")
    assert t.retry_after("k") == pytest.approx(8.0)  # capped
    now[0] = 100.0  # beyond the window: the next failure starts a new count
    assert t.retry_after("k") == 0.0
    t.failed("k")
    assert t.retry_after("k") == 0.0
    t.succeeded("k")
    assert t.retry_after("other") == 0.0


@pytest.fixture
def strict_throttle(client):
    old = client.app.state.login_throttle
    client.app.state.login_throttle = SimpleNamespace(
        users=LoginThrottle(3, 30.0, 60.0), addresses=LoginThrottle(6, 30.0, 60.0)
    )
    yield client.app.state.login_throttle
    client.app.state.login_throttle = old


def test_locked_user_gets_429_without_argon2_work(fresh_client, user, strict_throttle, monkeypatch):
    calls = []
    real = security.verify_password
    monkeypatch.setattr(security, "verify_password", lambda h, p: calls.append(1) or real(h, p))
    for _ in range(3):
        assert _login(fresh_client, user, "wrong password").status_code == 401
    assert len(calls) == 3
    for password in ("wrong password", PASSWORD):  # locked: even the right one waits
        r = _login(fresh_client, user, password)
        assert r.status_code == 429, r.text
        assert r.json()["error"] == "too_many_requests"
        assert 1 <= int(r.headers["Retry-After"]) <= 30
    assert len(calls) == 3  # no hash was computed while locked


def test_one_address_guessing_many_users_is_locked(fresh_client, strict_throttle):
    for i in range(6):
        assert _login(fresh_client, f"nobody-{i}", "x").status_code == 401
    r = _login(fresh_client, "nobody-else", "x")
    assert r.status_code == 429 and "Retry-After" in r.headers


def test_parallel_burst_cannot_pass_the_check_together(
    fresh_client, user, strict_throttle, monkeypatch
):
    """Attempts in progress count: 12 parallel wrong sign-ins, limit 3 -> at most 3 hashes."""
    from concurrent.futures import ThreadPoolExecutor

    calls = []
    real = security.verify_password
    monkeypatch.setattr(security, "verify_password", lambda h, p: calls.append(1) or real(h, p))
    with ThreadPoolExecutor(12) as pool:
        codes = list(pool.map(lambda _: _login(fresh_client, user, "wrong").status_code, range(12)))
    assert sorted(set(codes)) == [401, 429] and codes.count(401) <= 3
    assert len(calls) == codes.count(401)
