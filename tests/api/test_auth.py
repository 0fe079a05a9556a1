"""Passwords (argon2id), API keys (hashed, prefix lookup), sessions with CSRF, roles, CLI."""

from __future__ import annotations

import io
import subprocess
import sys

from sqlalchemy import select

from navhealth.accounts import security
from navhealth.accounts.models import ApiKey, User
from navhealth.db import make_engine, make_sessionmaker

from .helpers import flight_zip, make_org


def test_password_hash_is_argon2id_and_verifies():
    h = security.hash_password("correct horse")
    assert h.startswith("$argon2id$")
    assert security.verify_password(h, "correct horse")
    assert not security.verify_password(h, "wrong horse")
    assert not security.verify_password("garbage", "correct horse")


def test_api_key_is_stored_hashed_with_prefix(settings):
    org_id, key = make_org(settings.database_url)
    eng = make_engine(settings.database_url)
    with make_sessionmaker(eng)() as s:
        row = s.scalar(select(ApiKey).where(ApiKey.org_id == org_id))
        assert key.startswith(f"nh_{row.prefix}_") and key not in (row.key_hash, row.prefix)
        assert row.key_hash == security.hash_api_key(key)
    eng.dispose()


def _login(client, username, password):
    return client.post("/api/v1/session", json={"username": username, "password": password})


def test_session_cookie_csrf_and_roles(client, settings):
    org_id, key = make_org(
        settings.database_url,
        users={
            "eng-" + settings.database_url[-6:]: ("engineer-pw", "engineer"),
            "view-" + settings.database_url[-6:]: ("viewer-pw1", "viewer"),
        },
    )
    eng_name, view_name = "eng-" + settings.database_url[-6:], "view-" + settings.database_url[-6:]
    assert _login(client, eng_name, "nope-nope").status_code == 401
    r = _login(client, eng_name, "engineer-pw")
    assert r.status_code == 200
    cookie = r.headers["set-cookie"].lower()
    assert "httponly" in cookie and "samesite=lax" in cookie
    csrf = r.json()["csrf_token"]
    assert client.get("/api/v1/me").json()["kind"] == "user"
    data = flight_zip(71, tail="AUTH-1")
    files = {"file": ("f.zip", io.BytesIO(data), "application/zip")}
    assert client.post("/api/v1/flights", files=files).status_code == 403  # no CSRF token
    files = {"file": ("f.zip", io.BytesIO(data), "application/zip")}
    r = client.post("/api/v1/flights", files=files, data={"csrf_token": csrf})
    assert r.status_code == 202, r.text
    assert client.post("/api/v1/aircraft/AUTH-1/reprocess").status_code == 403  # header missing
    assert (
        client.post("/api/v1/aircraft/AUTH-1/reprocess", headers={"X-CSRF-Token": csrf}).status_code
        == 202
    )
    client.delete("/api/v1/session")
    client.cookies.clear()
    assert client.get("/api/v1/me").status_code == 401
    r = _login(client, view_name, "viewer-pw1")
    csrf = r.json()["csrf_token"]
    files = {"file": ("f.zip", io.BytesIO(flight_zip(72, tail="AUTH-1")), "application/zip")}
    r = client.post("/api/v1/flights", files=files, data={"csrf_token": csrf})
    assert r.status_code == 403  # viewers read, never write
    assert client.get("/api/v1/aircraft/AUTH-1", headers={}).status_code == 200
    client.cookies.clear()


def _cli(env, *args, stdin=""):
    return subprocess.run(
        [sys.executable, "-m", "navhealth.cli", *args],
        input=stdin,
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )


def test_admin_cli(settings, tmp_path):
    import os

    env = {**os.environ, "NAVHEALTH_DATABASE_URL": settings.database_url}
    name = "cli-org-" + os.urandom(3).hex()
    r = _cli(env, "admin", "create-org", name)
    assert r.returncode == 0, r.stderr
    r = _cli(
        env,
        "admin",
        "create-user",
        "--org",
        name,
        "--username",
        name + "-u",
        "--role",
        "engineer",
        stdin="s3cret-password\n",
    )
    assert r.returncode == 0, r.stderr
    r = _cli(env, "admin", "create-api-key", "--org", name, "--name", "gs1", "--scope", "read")
    assert r.returncode == 0, r.stderr
    key = r.stdout.strip().splitlines()[-1]
    assert key.startswith("nh_")
    r = _cli(env, "admin", "list-api-keys", "--org", name)
    assert "gs1" in r.stdout and key not in r.stdout and "active" in r.stdout
    key_id = r.stdout.split()[0]
    assert _cli(env, "admin", "revoke-api-key", key_id).returncode == 0
    assert "revoked" in _cli(env, "admin", "list-api-keys", "--org", name).stdout
    bad = _cli(
        env,
        "admin",
        "create-user",
        "--org",
        name,
        "--username",
        "x",
        "--role",
        "engineer",
        stdin="short\n",
    )
    assert bad.returncode == 2 and "8 characters" in bad.stderr
    eng = make_engine(settings.database_url)
    with make_sessionmaker(eng)() as s:
        u = s.scalar(select(User).where(User.username == name + "-u"))
        assert u.password_hash.startswith("$argon2id$")
    eng.dispose()
