"""The local job runner charges a job an attempt only for its own crash, and bounds its run.

Issue 16 M5 and M6: a pool process killed under one job leaves its siblings alone; a job
that hangs, kills its process or raises ends ``failed`` after exactly ``max_attempts``; jobs
a server's shutdown or death interrupted are queued again without an attempt counted.
The jobs are :mod:`tests.reliability.pool_jobs` (the service's claim and bookkeeping, a
stubbed analysis), so each test takes seconds.
"""

from __future__ import annotations

import functools
import io
import json
import os
import signal
import socket
import time
import zipfile
from contextlib import contextmanager
from datetime import timedelta

import pytest
from fastapi.testclient import TestClient
from tests.api.helpers import (
    auth,
    backends,
    flight_zip,
    make_org,
    new_database,
    service_settings,
    upload,
    wait_job,
)
from tests.reliability import pool_jobs

from navhealth.db import make_engine, make_sessionmaker, utcnow
from navhealth.flights.models import Flight, Job
from navhealth.local_runner import LocalRunner, RunnerLock
from navhealth.main import create_app


@contextmanager
def service(tmp_path, **over):
    """An app whose local runner runs :func:`pool_jobs.run`; yields (client, key, runner)."""
    url, drop = new_database("sqlite", tmp_path)
    values = {"pool_workers": 2, "warmup": False, "job_timeout_s": 0.0, "max_attempts": 3}
    settings = service_settings(url, tmp_path / "data", **{**values, **over})
    _, key = make_org(url)
    engine = make_engine(url)
    runner = LocalRunner(settings, make_sessionmaker(engine), job_fn=pool_jobs.run)
    try:
        with TestClient(create_app(settings, runner=runner)) as client:
            yield client, key, runner
    finally:
        runner.close()
        engine.dispose()
        drop()


@functools.lru_cache(maxsize=1)
def _short_members() -> dict[str, bytes]:
    """The first 60 s of one simulated flight: uploads that parse in milliseconds (the
    runner is under test, not the reader)."""
    z = zipfile.ZipFile(io.BytesIO(flight_zip(60)))
    out = {"manifest.json": z.read("manifest.json")}
    for name in ("imu.csv", "gnss.csv", "air.csv"):
        lines = z.read(name).decode().splitlines()
        out[name] = "\n".join([lines[0], *(ln for ln in lines[1:] if float(ln.split(",")[0]) < 60)])
        out[name] = (out[name] + "\n").encode()
    return out


def short_log(flight_id: str) -> bytes:
    members = dict(_short_members())
    manifest = json.loads(members["manifest.json"])
    manifest["flight_id"] = flight_id
    members["manifest.json"] = json.dumps(manifest).encode()
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return buf.getvalue()


def send(client, key, name: str, seed: int = 0) -> str:
    r = upload(client, key, short_log(name))
    assert r.status_code == 202, r.text
    return r.json()["job"]


def job(client, key, job_id: str) -> dict:
    return client.get(f"/api/v1/jobs/{job_id}", headers=auth(key)).json()


def wait_running(client, key, job_ids, timeout=180.0) -> None:
    t0 = time.monotonic()
    while any(job(client, key, j)["status"] != "running" for j in job_ids):
        assert time.monotonic() - t0 < timeout, [job(client, key, j) for j in job_ids]
        time.sleep(0.05)


def test_poison_jobs_fail_after_exactly_max_attempts_and_spare_a_sibling(tmp_path):
    # 2 attempts, not the default 3: "exactly the setting" is proven either way, and every
    # killed or timed-out attempt costs a pool process respawn (seconds of imports)
    with service(tmp_path, job_timeout_s=1.0, max_attempts=2) as (client, key, runner):
        ids = {n: send(client, key, f"{n}-1", seed) for seed, n in enumerate(
            ("hang", "kill", "raise", "quick"), start=61)}  # fmt: skip
        done = {n: wait_job(client, key, j, timeout=90) for n, j in ids.items()}
        for name in ("hang", "kill", "raise"):
            assert done[name]["status"] == "failed", done[name]
            assert done[name]["attempts"] == 2, done[name]
        assert done["hang"]["error"] == "timed out after 1 s during each of 2 attempts"
        assert done["kill"]["error"] == "worker process died during each of 2 attempts"
        assert done["raise"]["error"] == "RuntimeError: poison (after 2 attempts)"
        assert done["quick"]["status"] == "succeeded" and done["quick"]["attempts"] == 1
        assert client.get("/healthz").status_code == 200


def test_killed_pool_process_charges_only_its_own_job(tmp_path):
    with service(tmp_path) as (client, key, runner):
        pool_jobs_slow = [send(client, key, f"slow-{n}", 70 + n) for n in (1, 2)]
        a, b = pool_jobs_slow
        wait_running(client, key, [a, b])
        pid_a, pid_b = runner.pid_of(a), runner.pid_of(b)
        assert pid_a and pid_b and pid_a != pid_b
        os.kill(pid_a, signal.SIGKILL)
        done_a, done_b = wait_job(client, key, a), wait_job(client, key, b)
        assert done_b["status"] == "succeeded" and done_b["attempts"] == 1, done_b
        assert done_a["status"] == "succeeded" and done_a["attempts"] == 2, done_a
        assert pid_b in runner.pids() or not runner.pids()  # b's process was never touched


def _mark_running(url: str, job_id: str, token: str) -> None:
    engine = make_engine(url)
    try:
        with make_sessionmaker(engine).begin() as s:
            j = s.get_one(Job, job_id)
            j.status, j.attempts, j.worker = "running", 1, token
            j.started_at = j.heartbeat_at = utcnow() - timedelta(seconds=1)
            s.get_one(Flight, j.flight_id).status = "running"
    finally:
        engine.dispose()


@pytest.mark.parametrize("kind", backends())
def test_jobs_of_a_dead_server_are_requeued_uncounted_at_start(tmp_path, kind):
    """What a SIGKILL-ed server leaves: jobs ``running`` with its runner's tag and a fresh
    heartbeat. A new server gives their attempt back; a live server's jobs are left alone."""
    url, drop = new_database(kind, tmp_path)
    data = tmp_path / "data"
    settings = service_settings(
        url, data, pool_workers=2, warmup=False, sweep_interval_s=0.5, job_stale_s=60.0
    )
    _, key = make_org(url)

    class _Null:
        name = "test"

        def submit(self, job_id):
            pass

        def pending(self, job_id):
            return False

        def healthy(self):
            return True, "test"

        def close(self):
            pass

    with TestClient(create_app(settings, runner=_Null())) as client:
        dead, live = send(client, key, "quick-d"), send(client, key, "quick-l")
    host = socket.gethostname()[:40]
    _mark_running(url, dead, f"{host}:999999:ab12cd34@local-0123456789ab")  # no lock: dead
    alive = RunnerLock(data, "ba9876543210")  # another server on this data directory
    _mark_running(url, live, f"{host}:999998:ab12cd35@local-ba9876543210")
    engine = make_engine(url)
    runner = LocalRunner(settings, make_sessionmaker(engine), job_fn=pool_jobs.run)
    try:
        with TestClient(create_app(settings, runner=runner)) as client:
            done = wait_job(client, key, dead)
            assert done["status"] == "succeeded" and done["attempts"] == 1, done
            held = job(client, key, live)
            assert held["status"] == "running" and held["attempts"] == 1, held
            alive.release()  # that server dies: the next sweep gives its job back
            done = wait_job(client, key, live)
            assert done["status"] == "succeeded" and done["attempts"] == 1, done
    finally:
        runner.close()
        engine.dispose()
        drop()


def test_shutdown_requeues_running_jobs_uncounted(tmp_path):
    url, drop = new_database("sqlite", tmp_path)
    settings = service_settings(url, tmp_path / "data", pool_workers=1, warmup=False)
    _, key = make_org(url)
    engine = make_engine(url)
    runner = LocalRunner(settings, make_sessionmaker(engine), job_fn=pool_jobs.run)
    try:
        with TestClient(create_app(settings, runner=runner)) as client:
            j = send(client, key, "hang-s", 91)
            wait_running(client, key, [j])
            (pid,) = runner.pids()
            runner.close()  # what the app's shutdown does with its own runner
            body = job(client, key, j)
        assert body["status"] == "queued" and body["attempts"] == 0, body
        assert body["error"] == "interrupted by a server shutdown (attempt not counted)"
        assert not _alive(pid)
    finally:
        engine.dispose()
        drop()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as fh:  # a zombie is dead
        return fh.read().rsplit(")", 1)[1].split()[0] != "Z"


@contextmanager
def ident_service(tmp_path, **over):
    """As :func:`service`, with identification steps that always fan out one task that hangs."""
    url, drop = new_database("sqlite", tmp_path)
    values = {"pool_workers": 2, "warmup": False, "job_timeout_s": 0.0, "max_attempts": 3}
    settings = service_settings(url, tmp_path / "data", **{**values, **over})
    _, key = make_org(url)
    engine = make_engine(url)
    runner = LocalRunner(
        settings, make_sessionmaker(engine), job_fn=pool_jobs.run,
        ident_step_fn=pool_jobs.ident_step, ident_curve_fn=pool_jobs.ident_hang,
    )  # fmt: skip
    try:
        with TestClient(create_app(settings, runner=runner)) as client:
            yield client, key, runner, url
    finally:
        runner.close()
        engine.dispose()
        drop()


def _identify(client, key) -> str:
    serial = json.loads(_short_members()["manifest.json"])["imu"]["serial"]
    assert wait_job(client, key, send(client, key, "quick-ident"))["status"] == "succeeded"
    r = client.post(f"/api/v1/units/{serial}/identify", headers=auth(key))
    assert r.status_code == 202, r.text
    return r.json()["id"]


def _ident(client, key, job_id: str) -> dict:
    return client.get(f"/api/v1/identification-jobs/{job_id}", headers=auth(key)).json()


def test_a_hanging_identification_task_times_out_and_fails_after_max_attempts(tmp_path):
    """M6 for identification: each per-flight task has the job timeout; its kill is the job's
    own attempt, and the job ends ``failed`` after exactly ``max_attempts``."""
    with ident_service(tmp_path, job_timeout_s=1.0, max_attempts=2) as (client, key, _, _):
        job_id = _identify(client, key)
        t0 = time.monotonic()
        while (body := _ident(client, key, job_id))["status"] not in ("succeeded", "failed"):
            assert time.monotonic() - t0 < 120, body
            time.sleep(0.2)
    assert body["status"] == "failed" and body["attempts"] == 2, body
    assert body["error"] == "attempt 2: timed out after 1 s (after 2 attempts)", body
    assert body["passes"] == 2 and body["tasks_total"] == 2  # one planned task per attempt


def test_shutdown_requeues_a_running_identification_uncounted(tmp_path):
    from navhealth.fleet.models import IdentificationJob

    with ident_service(tmp_path) as (client, key, runner, url):
        job_id = _identify(client, key)
        t0 = time.monotonic()
        while not ((body := _ident(client, key, job_id))["stage"] or "").startswith("pass 1"):
            assert time.monotonic() - t0 < 60, body
            time.sleep(0.1)
        assert body["status"] == "running" and body["attempts"] == 1
        runner.close()  # the server stops while its per-flight task runs
        engine = make_engine(url)
        try:
            with make_sessionmaker(engine)() as s:
                job = s.get_one(IdentificationJob, job_id)
                state = (job.status, job.attempts, job.error, job.dispatched_at)
        finally:
            engine.dispose()
    assert state == ("queued", 0, "interrupted by a server shutdown (attempt not counted)", None)
