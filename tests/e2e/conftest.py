"""A real server (``navhealth serve`` in a subprocess on 127.0.0.1) with two tails analysed,
and Debian's Chromium driven by Playwright. Outside CI the tests skip with a clear reason
when ``/usr/bin/chromium`` or the playwright package is absent; in CI (NAVHEALTH_CI=1) they
never skip: a missing browser is a failure."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from dashboard.helpers import flight_zip, make_org, settings_for

CHROMIUM = "/usr/bin/chromium"
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
USERS = {"e2e-viewer": "viewer", "e2e-engineer": "engineer", "e2e-admin": "admin"}


def _need(ok: bool, reason: str) -> None:
    if ok:
        return
    if os.environ.get("NAVHEALTH_CI"):
        pytest.fail(f"{reason} (CI must run the browser tests: `make e2e-deps`)")
    pytest.skip(reason)


# module scope, not session: Playwright's sync API keeps an event loop running in the thread
# while it is open, and under pytest-xdist the worker goes on to other files (asyncio.run()
# there would fail with "cannot be called from a running event loop")
@pytest.fixture(scope="module")
def browser():
    _need(Path(CHROMIUM).is_file(), f"{CHROMIUM} is absent: `apt-get install chromium`")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _need(False, "the playwright package is absent: `pip install playwright`")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server(tmp_path_factory, browser):
    tmp = tmp_path_factory.mktemp("e2e")
    settings = settings_for(tmp)
    _, key = make_org(settings.database_url, USERS)
    port = _free_port()
    env = {
        **os.environ,
        "NAVHEALTH_DATABASE_URL": settings.database_url,
        "NAVHEALTH_DATA_DIR": str(settings.data_dir),
        "NAVHEALTH_COOKIE_SECURE": "false",
        "NAVHEALTH_POOL_WORKERS": "1",
        "NAVHEALTH_SECRET_KEY": "e2e-secret",
        "NAVHEALTH_CALIBRATE_ON_DEMAND": "false",  # no Monte Carlo behind the browser tests
    }
    exe = Path(sys.executable).with_name("navhealth")
    log = open(tmp / "server.log", "w")  # noqa: SIM115 - closed below
    proc = subprocess.Popen(
        [str(exe), "serve", "--host", "127.0.0.1", "--port", str(port)],
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    base = f"http://127.0.0.1:{port}"
    try:
        t0 = time.monotonic()
        while True:
            try:
                if httpx.get(f"{base}/healthz", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            assert proc.poll() is None, (tmp / "server.log").read_text()
            assert time.monotonic() - t0 < 60, "server did not start"
            time.sleep(0.3)
        auth = {"Authorization": f"Bearer {key}"}
        jobs = []
        plan = [
            ("E2E-AOK", 1, ()),  # healthy, sorts before E2E-BAD by name: the fleet's order
            ("E2E-OK", 1, ()),
            ("E2E-OK", 2, ()),
            ("E2E-BAD", 1, ()),
            ("E2E-BAD", 2, ("accel_x:step:200:8sigma",)),
            ("E2E-BAD", 3, ("accel_x:step:200:30sigma",)),
        ]
        for n, (tail, day, faults) in enumerate(plan):
            data = flight_zip(200 + n, tail=tail, day=day, faults=faults)
            r = httpx.post(
                f"{base}/api/v1/flights",
                files={"file": ("f.zip", data, "application/zip")},
                headers=auth,
                timeout=60,
            )
            assert r.status_code == 202, r.text
            jobs.append(r.json()["job"])
        for job in jobs:
            while True:
                body = httpx.get(f"{base}/api/v1/jobs/{job}", headers=auth, timeout=10).json()
                if body["status"] in ("succeeded", "failed"):
                    assert body["status"] == "succeeded", body
                    break
                assert time.monotonic() - t0 < 240, f"job {job}: {body}"
                time.sleep(0.3)
        upload = tmp / "upload-E2E-NEW-0001.zip"
        upload.write_bytes(flight_zip(300, tail="E2E-NEW", day=5))
        yield {"base": base, "port": port, "upload": upload, "tmp": tmp}
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


@pytest.fixture
def page(browser, server):
    """A fresh browser context whose every request is recorded; anything not to 127.0.0.1 is
    aborted (and the test asserts none was attempted)."""
    ctx = browser.new_context(viewport={"width": 1400, "height": 1000}, locale="en-US")
    seen: list[str] = []
    outside: list[str] = []
    errors: list[str] = []

    def route(r):
        url = r.request.url
        seen.append(url)
        if url.startswith(server["base"] + "/") or url.startswith("data:"):
            r.continue_()
        else:
            outside.append(url)
            r.abort()

    ctx.route("**/*", route)
    pg = ctx.new_page()
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.seen, pg.outside, pg.errors = seen, outside, errors
    yield pg
    ctx.close()
    assert outside == [], f"requests left 127.0.0.1: {outside}"
