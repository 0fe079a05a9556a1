"""Fixtures of the integration tests: real worker processes, Redis, a crash in the middle."""

from __future__ import annotations

import os
import secrets
import signal
import subprocess
import sys
import time

import pytest

REDIS_URL = os.environ.get("NAVHEALTH_TEST_REDIS_URL", "redis://127.0.0.1:6379/0")


def redis_available() -> str | None:
    try:
        import redis

        redis.Redis.from_url(REDIS_URL, socket_timeout=1).ping()
        return None
    except Exception as exc:
        return f"no Redis at {REDIS_URL}: {exc}"


class WorkerProcess:
    """``navhealth worker`` in its own process group (so the test can kill all of it)."""

    def __init__(self, env: dict[str, str], log_path, command: list[str] | None = None) -> None:
        self.log = open(log_path, "ab")  # noqa: SIM115
        self.proc = subprocess.Popen(
            command or [sys.executable, "-m", "navhealth.cli", "worker", "--concurrency", "1"],
            env=env,
            stdout=self.log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

    def kill(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=10)

    def stop(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.kill()
        self.log.close()


@pytest.fixture
def celery_env(tmp_path):
    reason = redis_available()
    if reason:
        pytest.skip(reason)
    from tests.api.helpers import new_database, service_settings

    kind = "postgresql" if os.environ.get("NAVHEALTH_TEST_DATABASE_URL") else "sqlite"
    url, drop = new_database(kind, tmp_path)
    queue = f"navhealth-test-{secrets.token_hex(4)}"
    settings = service_settings(
        url, tmp_path / "data", queue="celery", broker_url=REDIS_URL, celery_queue=queue
    )
    env = {
        **os.environ,
        "NAVHEALTH_DATABASE_URL": url,
        "NAVHEALTH_DATA_DIR": str(tmp_path / "data"),
        "NAVHEALTH_QUEUE": "celery",
        "NAVHEALTH_BROKER_URL": REDIS_URL,
        "NAVHEALTH_CELERY_QUEUE": queue,
        "NAVHEALTH_JOB_STALE_S": "4",
        "NAVHEALTH_MAX_ATTEMPTS": "3",
        "NAVHEALTH_CALIBRATE_ON_DEMAND": "false",
    }
    workers: list[WorkerProcess] = []

    def start_worker(command: list[str] | None = None, **extra_env: str) -> WorkerProcess:
        w = WorkerProcess({**env, **extra_env}, tmp_path / "worker.log", command)
        workers.append(w)
        return w

    yield settings, start_worker, tmp_path / "worker.log"
    for w in workers:
        w.stop()
    import redis

    redis.Redis.from_url(REDIS_URL).delete(queue)
    drop()


def wait_status(read, want, timeout=90.0):
    t0 = time.monotonic()
    while True:
        body = read()
        if body["status"] in want:
            return body
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"still {body} after {timeout} s")
        time.sleep(0.05)
