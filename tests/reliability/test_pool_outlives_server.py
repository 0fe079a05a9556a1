"""No pool process outlives ``navhealth serve`` (issue 16 M9), and the job a killed server was
running is queued again without an attempt counted (M5).

A real server on a fresh SQLite database runs a real analysis in its pool; the server is
SIGKILL-ed mid-analysis (its pool processes must be gone within 5 s), started again (the job
is re-run with ``attempts`` still 1), then SIGTERM-ed (pool gone, the job back to ``queued``
with ``attempts`` 0). The fast check of the mechanism alone is in ``test_procpool.py``.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time

import httpx
import pytest
from tests.api.helpers import auth, flight_zip, make_org, new_database

from navhealth.db import make_engine, make_sessionmaker
from navhealth.flights.models import Job


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    if int(fh.read().rsplit(")", 1)[1].split()[1]) == pid:
                        out.append(int(entry))
            except (OSError, ValueError, IndexError):
                pass
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie is dead
    except OSError:
        return False


def _wait(cond, timeout: float, what: str):
    t0 = time.monotonic()
    while True:
        value = cond()
        if value:
            return value
        assert time.monotonic() - t0 < timeout, f"{what}: not within {timeout} s"
        time.sleep(0.05)


class _Server:
    def __init__(self, env: dict[str, str], port: int, log) -> None:
        self.base = f"http://127.0.0.1:{port}"
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "navhealth.cli", "serve", "--port", str(port)],
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
        )

        def up() -> bool:
            assert self.proc.poll() is None, "navhealth serve exited"
            try:
                return httpx.get(f"{self.base}/healthz", timeout=2).status_code == 200
            except httpx.HTTPError:
                return False

        _wait(up, 120, "navhealth serve up")

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)


def _job(url: str, job_id: str) -> Job:
    engine = make_engine(url)
    try:
        with make_sessionmaker(engine)() as s:
            job = s.get_one(Job, job_id)
            s.expunge(job)
            return job
    finally:
        engine.dispose()


@pytest.mark.slow  # two server starts: ~20 s each on this loaded 2-core machine
def test_pool_dies_with_the_server_and_its_job_is_not_charged(tmp_path):
    url, drop = new_database("sqlite", tmp_path)
    _, key = make_org(url)
    env = {
        **os.environ,
        "NAVHEALTH_DATABASE_URL": url,
        "NAVHEALTH_DATA_DIR": str(tmp_path / "data"),
        "NAVHEALTH_QUEUE": "local",
        "NAVHEALTH_POOL_WORKERS": "1",
        "NAVHEALTH_WARMUP": "false",
        "NAVHEALTH_COOKIE_SECURE": "false",
        "NAVHEALTH_JOB_STALE_S": "120",
    }
    port = _free_port()
    servers: list[_Server] = []
    log = open(tmp_path / "serve.log", "ab")  # noqa: SIM115
    try:
        servers.append(first := _Server(env, port, log))
        files = {"file": ("f.zip", flight_zip(95, tail="PD-1"), "application/zip")}
        r = httpx.post(f"{first.base}/api/v1/flights", files=files, headers=auth(key), timeout=60)
        assert r.status_code == 202, r.text
        job_id = r.json()["job"]
        running = _wait(
            lambda: (j := _job(url, job_id)).status == "running" and j, 120, "job running"
        )
        pool = _children(first.proc.pid)
        assert pool, "the server has no pool process"
        os.kill(first.proc.pid, signal.SIGKILL)
        first.proc.wait(10)
        t0 = time.monotonic()
        _wait(lambda: not any(_alive(p) for p in pool), 5, "pool gone after SIGKILL")
        sigkill_s = time.monotonic() - t0
        assert _job(url, job_id).status == "running"  # what the dead server left

        servers.append(second := _Server(env, port, log))
        again = _wait(
            lambda: (j := _job(url, job_id)).status == "running" and j.worker != running.worker
            and j, 60, "job re-run by the new server",
        )  # fmt: skip
        assert again.attempts == 1, (again.attempts, again.error)
        pool = _children(second.proc.pid)
        assert pool
        os.kill(second.proc.pid, signal.SIGTERM)
        # uvicorn re-raises the signal after its graceful shutdown (lifespan shutdown ran)
        assert second.proc.wait(30) in (0, -signal.SIGTERM)
        t0 = time.monotonic()
        _wait(lambda: not any(_alive(p) for p in pool), 5, "pool gone after SIGTERM")
        sigterm_s = time.monotonic() - t0
        left = _job(url, job_id)
        assert (left.status, left.attempts) == ("queued", 0), (left.status, left.attempts)
        assert left.error == "interrupted by a server shutdown (attempt not counted)"
        print(f"pool gone {sigkill_s:.2f} s after SIGKILL, {sigterm_s:.2f} s after SIGTERM")
    finally:
        for s in servers:
            s.stop()
        log.close()
        drop()
