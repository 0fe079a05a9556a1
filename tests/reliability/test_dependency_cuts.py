"""PostgreSQL and Redis cut through a TCP proxy while uploads arrive (issue 16 deliver 5).

A real ``navhealth serve`` reaches its dependency through :class:`TcpProxy` (the machine's
services are never touched); two uploader threads send distinct short logs back to back
while the proxy is cut for ~5 s, once refusing new connections and once blackholing them
(accepted, never answered). Every answer must be 202/200 or 503 with ``Retry-After`` within
a bounded time (no 500, no connection left without an answer), every confirmed upload must
be stored with its raw file and its job must succeed, and after the restore a new upload must
be confirmed (PostgreSQL) or analysed (Redis) within 10 s.

The analyses are stubbed (:mod:`tests.reliability.pool_jobs`: the service's claim,
heartbeat and bookkeeping, no numerics), so each case takes well under a minute.
"""

from __future__ import annotations

import os
import secrets
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import pytest
from sqlalchemy import text
from sqlalchemy.engine import make_url
from tests.api.helpers import PG_ENV, make_org, new_database
from tests.integration.conftest import REDIS_URL, WorkerProcess, redis_available
from tests.reliability import pool_jobs
from tests.reliability.tcp_proxy import TcpProxy
from tests.reliability.test_job_runner import short_log
from tests.soak.server import Server

from navhealth.db import make_engine
from navhealth.storage import RawStore

CUT_S = 5.0
RECOVERY_S = 10.0
#: longest acceptable answer: the dependency's connect/socket timeout (5 s) and margin
ANSWER_MAX_S = 15.0
SERVER_ENV = {"job_stale_s": 4, "sweep_interval_s": 1, "max_attempts": 3}


@dataclass
class Answer:
    name: str
    sent: float  # monotonic
    seconds: float
    status: int | str  # HTTP status, or the transport error's class name
    retry_after: str | None = None
    body: dict = field(default_factory=dict)


class Uploaders:
    """Threads uploading distinct short logs (``quick-*``) back to back until stopped."""

    def __init__(self, base: str, key: str, threads: int = 2) -> None:
        self.base, self.key = base, key
        self.answers: list[Answer] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.go = threading.Event()  # cleared: the threads wait before their next upload
        self.go.set()
        self._n = 0
        self._threads = [threading.Thread(target=self._run, daemon=True) for _ in range(threads)]

    def start(self) -> None:
        for t in self._threads:
            t.start()

    def stop(self) -> None:
        self._stop.set()
        self.go.set()
        for t in self._threads:
            t.join(60)

    def confirmed(self) -> list[Answer]:
        with self._lock:
            return [a for a in self.answers if a.status in (200, 202)]

    def _run(self) -> None:
        with httpx.Client(timeout=60) as client:
            while not self._stop.is_set():
                self.go.wait()
                with self._lock:
                    self._n += 1
                    name = f"quick-{self._n:04d}-{secrets.token_hex(2)}"
                self.answers_append(self.send(client, name))
                time.sleep(0.1)

    def answers_append(self, a: Answer) -> None:
        with self._lock:
            self.answers.append(a)

    def send(self, client: httpx.Client, name: str) -> Answer:
        t0 = time.monotonic()
        files = {"file": ("f.zip", short_log(name), "application/zip")}
        try:
            r = client.post(
                self.base + "/api/v1/flights",
                headers={"Authorization": f"Bearer {self.key}"},
                files=files,
            )
        except httpx.HTTPError as exc:
            return Answer(name, t0, time.monotonic() - t0, type(exc).__name__)
        body = r.json() if r.headers.get("content-type", "").startswith("application/json") else {}
        return Answer(
            name, t0, time.monotonic() - t0, r.status_code, r.headers.get("retry-after"), body
        )


def _wait(pred, timeout: float, what: str) -> float:
    t0 = time.monotonic()
    while not pred():
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"{what}: not within {timeout} s")
        time.sleep(0.2)
    return time.monotonic() - t0


def _jobs(url: str) -> dict[str, tuple[str, str, int, str | None]]:
    """Flight name -> (sha256, job status, attempts, error) of every stored upload."""
    engine = make_engine(url)
    try:
        with engine.connect() as c:
            rows = c.execute(
                text(
                    "SELECT f.flight_id, f.sha256, j.status, j.attempts, j.error "
                    "FROM jobs j JOIN flights f ON f.id = j.flight_id"
                )
            ).all()
    finally:
        engine.dispose()
    return {r[0]: (r[1], r[2], r[3], r[4]) for r in rows}


def _healthz(base: str) -> tuple[int | str, float, dict]:
    t0 = time.monotonic()
    try:
        r = httpx.get(base + "/healthz", timeout=60)
        return r.status_code, time.monotonic() - t0, r.json()
    except httpx.HTTPError as exc:
        return type(exc).__name__, time.monotonic() - t0, {}


def _cut_and_restore(
    proxy: TcpProxy, ups: Uploaders, base: str, mode: str, idle_s: float = 0.0
) -> dict:
    """Two uploads confirmed, ``idle_s`` without uploads, the cut (``/healthz`` probed in it),
    the restore; returns the times (monotonic) and the probe."""
    ups.start()
    _wait(lambda: len(ups.confirmed()) >= 2, 60, "two uploads before the cut")
    if idle_s:
        ups.go.clear()
        time.sleep(idle_s)
    proxy.cut(mode)  # type: ignore[arg-type]
    ups.go.set()
    cut_at = time.monotonic()
    time.sleep(0.5)
    health = _healthz(base)
    time.sleep(max(0.0, CUT_S - (time.monotonic() - cut_at)))
    proxy.restore()
    return {"cut": cut_at, "restore": time.monotonic(), "healthz": health}


def _check_answers(ups: Uploaders, log: Path, cut_at: float) -> dict[str, int]:
    """Every answer 200/202/503 (+ Retry-After); from the cut on, none slower than
    :data:`ANSWER_MAX_S` (before it the server's first uploads pay its imports: 19 s seen)."""
    by_status: dict[str, int] = {}
    for a in ups.answers:
        by_status[str(a.status)] = by_status.get(str(a.status), 0) + 1
        assert a.status in (200, 202, 503), (a, log.read_text()[-3000:])
        if a.status == 503:
            assert a.retry_after, a
        assert a.sent < cut_at or a.seconds < ANSWER_MAX_S, a
    assert "unhandled error" not in log.read_text()
    return by_status


def _check_nothing_lost(url: str, data_dir: Path, ups: Uploaders) -> dict:
    """Every confirmed upload stored with its raw file, every stored job succeeded."""
    store = RawStore(data_dir)
    names = {a.name for a in ups.confirmed()}

    def settled() -> bool:
        return all(j[1] in ("succeeded", "failed") for j in _jobs(url).values())

    _wait(settled, 60, "every job finished")
    jobs = _jobs(url)
    assert names <= set(jobs), sorted(names - set(jobs))
    for name, (sha, status, _attempts, error) in jobs.items():
        assert status == "succeeded", (name, status, error)
        assert store.path_for(sha).is_file(), name
    return {"confirmed": len(names), "stored": len(jobs)}


def _report(label: str, **figures: object) -> None:
    # the figures of docs/reliability.md come from these lines (pytest -s)
    print(f"\n[{label}] " + ", ".join(f"{k}={v}" for k, v in figures.items()))


@pytest.fixture
def pg_url(tmp_path):
    if not os.environ.get(PG_ENV):
        pytest.skip(f"PostgreSQL cut: {PG_ENV} is not set")
    url, drop = new_database("postgresql", tmp_path)
    yield url
    drop()


@pytest.mark.parametrize("mode", ["refuse", "blackhole"])
def test_postgresql_cut(tmp_path, pg_url, mode):
    u = make_url(pg_url)
    with TcpProxy((u.host or "127.0.0.1", u.port or 5432)) as proxy:
        via_proxy = u.set(host="127.0.0.1", port=proxy.port).render_as_string(hide_password=False)
        _, key = make_org(pg_url)
        server = Server(
            via_proxy,
            tmp_path / "data",
            tmp_path / "server.log",
            [sys.executable, *pool_jobs.STUBBED_SERVER],
            **SERVER_ENV,
        )
        server.start()
        ups = Uploaders(server.base, key)
        try:
            t = _cut_and_restore(proxy, ups, server.base, mode)
            first = _wait(
                lambda: any(a.sent >= t["restore"] for a in ups.confirmed()),
                RECOVERY_S + ANSWER_MAX_S,
                "an upload confirmed after the restore",
            )
            ups.stop()
            recovery = min(
                a.sent + a.seconds - t["restore"] for a in ups.confirmed() if a.sent >= t["restore"]
            )
            by_status = _check_answers(ups, server.log_path, t["cut"])
            lost = _check_nothing_lost(pg_url, tmp_path / "data", ups)
        finally:
            ups.stop()
            server.stop()
    status, seconds, body = t["healthz"]
    _report(
        f"postgresql {mode}",
        answers=by_status,
        max_answer_s=round(max(a.seconds for a in ups.answers if a.sent >= t["cut"]), 2),
        recovery_s=round(recovery, 2),
        healthz=f"{status} in {seconds:.2f} s: {body.get('status')}, {body.get('database')!r:.60}",
        **lost,
    )
    assert by_status.get("503", 0) >= 1  # the cut was felt
    assert recovery <= RECOVERY_S, recovery
    assert first <= RECOVERY_S + ANSWER_MAX_S
    assert status == 503 and body["status"] == "error", body
    assert body["database"].startswith("error") and seconds < ANSWER_MAX_S


@pytest.fixture
def redis_upstream():
    reason = redis_available()
    if reason:
        pytest.skip(f"Redis cut: {reason}")
    u = make_url(REDIS_URL.replace("redis://", "redis+x://", 1))
    return u.host or "127.0.0.1", u.port or 6379, u.database or "0"


@pytest.mark.parametrize("mode", ["refuse", "blackhole"])
def test_redis_cut(tmp_path, redis_upstream, mode):
    host, port, db = redis_upstream
    url, drop = new_database("sqlite", tmp_path)
    queue = f"navhealth-test-{secrets.token_hex(4)}"
    _, key = make_org(url)
    with TcpProxy((host, port)) as proxy:
        broker = f"redis://127.0.0.1:{proxy.port}/{db}"
        env = {"queue": "celery", "broker_url": broker, "celery_queue": queue, **SERVER_ENV}
        server = Server(url, tmp_path / "data", tmp_path / "server.log", **env)
        worker: WorkerProcess | None = None
        ups = Uploaders(server.base, key)
        try:
            server.start()
            worker = WorkerProcess(
                server.env, tmp_path / "worker.log", [sys.executable, "-c", pool_jobs.CELERY_WORKER]
            )
            # idle connections first: a cut right after a send did not show the hang of the
            # publish on a blackholed broker that a cut after 8 quiet seconds showed (measured)
            t = _cut_and_restore(proxy, ups, server.base, mode, idle_s=8.0)

            def analysed_after_restore() -> bool:
                jobs = _jobs(url)
                return any(
                    a.name in jobs and jobs[a.name][1] == "succeeded"
                    for a in ups.confirmed()
                    if a.sent >= t["restore"]
                )

            recovery = _wait(analysed_after_restore, 3 * RECOVERY_S, "a job after the restore")
            ups.stop()
            by_status = _check_answers(ups, server.log_path, t["cut"])
            lost = _check_nothing_lost(url, tmp_path / "data", ups)
            all_done = time.monotonic() - t["restore"]
        finally:
            ups.stop()
            if worker is not None:
                worker.stop()
            server.stop()
            import redis

            redis.Redis.from_url(REDIS_URL).delete(queue)
            drop()
    status, seconds, body = t["healthz"]
    during = [a for a in ups.answers if t["cut"] <= a.sent < t["restore"]]
    _report(
        f"redis {mode}",
        answers=by_status,
        during_cut={str(a.status) for a in during},
        max_answer_s=round(max(a.seconds for a in ups.answers if a.sent >= t["cut"]), 2),
        recovery_s=round(recovery, 2),
        all_succeeded_s=round(all_done, 1),
        healthz=f"{status} in {seconds:.2f} s: {body.get('status')}, {body.get('queue')!r:.60}",
        **lost,
    )
    assert during and all(a.status == 202 for a in during), during  # the rows are committed
    assert recovery <= RECOVERY_S, recovery
    assert status == 503 and body["queue"].startswith("error"), body
    assert body["database"] == "ok" and seconds < ANSWER_MAX_S
