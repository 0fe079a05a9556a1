"""The one analysis task, run by either runner (local process pool or Celery).

``run_job(job_id)`` takes only an id, opens its own units of work, and is idempotent:

1. *claim* (one UPDATE): ``queued`` -> ``running`` (or a ``running`` job whose heartbeat is
   stale, i.e. its worker died), attempts + 1, a fresh worker token. Losing the race, or a job
   already finished, means there is nothing to do.
2. run the cycle while a heartbeat thread refreshes ``heartbeat_at`` and the progress callback
   writes ``stage`` / ``progress``.
3. *finish* (one transaction): only if the job is still ours, replace the flight's results,
   mark the job ``succeeded``; an identification of the serial may be queued in a savepoint
   (``NAVHEALTH_IDENTIFY_AFTER_HOURS``), never run here.

A deterministic failure (invalid log, ``ValueError`` from the cycle) fails the job at once
with its reason; anything else is retried until ``max_attempts``. The sweeper re-sends jobs
left ``queued`` or ``running`` by a crash.
"""

from __future__ import annotations

import logging
import os
import secrets
import socket
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from datetime import timedelta
from typing import Any

from sqlalchemy import or_, select, update
from sqlalchemy.orm import Session, sessionmaker

from navhealth.config import Settings
from navhealth.db import make_engine, make_sessionmaker, utcnow
from navhealth.fleet import service as fleet
from navhealth.storage import RawStore

from . import service
from .models import Flight, Job

log = logging.getLogger(__name__)


@dataclass
class WorkerContext:
    """What a task needs in one process: settings, its own engine, the raw store."""

    settings: Settings
    sessions: sessionmaker[Session]
    store: RawStore
    pid: int
    #: ``local-<runner id>`` in a local pool process: claims carry it, so a server's next
    #: start can tell the jobs its dead predecessor was running (not their own crash)
    runner_tag: str | None = None


_CTX: WorkerContext | None = None


def init_context(settings: Settings, runner_tag: str | None = None) -> WorkerContext:
    """Build (or rebuild after a fork) this process's context."""
    global _CTX
    from navhealth.all_models import import_models

    import_models()
    old = _CTX
    if old is not None:  # its pooled connections closed now, not whenever it is collected
        bind = old.sessions.kw.get("bind")
        if bind is not None:
            bind.dispose(close=old.pid == os.getpid())  # after a fork: the parent's sockets
    engine = make_engine(settings.database_url)
    _CTX = WorkerContext(
        settings, make_sessionmaker(engine), RawStore(settings.data_dir), os.getpid(), runner_tag
    )
    return _CTX


def context() -> WorkerContext:
    if _CTX is None or _CTX.pid != os.getpid():
        from navhealth.config import get_settings

        return init_context(get_settings())
    return _CTX


def warm_up() -> float:
    """Compile/load the numba kernels with a short analysis; returns the seconds it took."""
    t0 = time.perf_counter()
    from navhealth.cycle import analyze_flight
    from navhealth.sensor_model import default_model
    from navhealth.simulation import simulate_flight

    analyze_flight(
        simulate_flight(duration_s=600.0, seed=1, imu_hz=50.0, gnss_hz=5.0), default_model()
    )
    return time.perf_counter() - t0


#: exceptions meaning "the job outlived NAVHEALTH_JOB_TIMEOUT_S" (the Celery app registers its
#: soft time limit's), reported as such instead of by their class name
timeout_errors: tuple[type[BaseException], ...] = ()


class _Permanent(Exception):
    """A failure that another attempt cannot fix."""


def claim(ctx: WorkerContext, job_id: str) -> str | None:
    """Take the job for this process; returns the worker token, or None when not ours."""
    token = f"{socket.gethostname()[:40]}:{os.getpid()}:{secrets.token_hex(4)}"
    if ctx.runner_tag:
        token += f"@{ctx.runner_tag}"
    now = utcnow()
    stale_before = now - timedelta(seconds=ctx.settings.job_stale_s)
    with ctx.sessions.begin() as s:
        res = s.execute(
            update(Job)
            .where(
                Job.id == job_id,
                Job.attempts < Job.max_attempts,
                or_(
                    Job.status == "queued",
                    (Job.status == "running")
                    & (or_(Job.heartbeat_at.is_(None), Job.heartbeat_at < stale_before)),
                ),
            )
            .values(
                status="running",
                attempts=Job.attempts + 1,
                worker=token,
                started_at=now,
                heartbeat_at=now,
                stage="starting",
                progress=0.0,
                error=None,
            )
        )
        if res.rowcount != 1:
            return None
        job = s.get_one(Job, job_id)
        s.execute(update(Flight).where(Flight.id == job.flight_id).values(status="running"))
    return token


def _touch(ctx: WorkerContext, job_id: str, token: str, **values: Any) -> bool:
    with ctx.sessions.begin() as s:
        res = s.execute(
            update(Job)
            .where(Job.id == job_id, Job.worker == token, Job.status == "running")
            .values(heartbeat_at=utcnow(), **values)
        )
        return res.rowcount == 1


class Heartbeat(threading.Thread):
    """Refreshes a claimed job's heartbeat every ``heartbeat_s`` until stopped.

    ``touch(ctx, job_id, token)`` writes it (the analysis jobs' :func:`_touch` by default;
    the calibration jobs pass their own table's).
    """

    def __init__(
        self,
        ctx: WorkerContext,
        job_id: str,
        token: str,
        touch: Callable[[WorkerContext, str, str], bool] | None = None,
    ) -> None:
        super().__init__(name=f"heartbeat-{job_id}", daemon=True)
        self.ctx, self.job_id, self.token = ctx, job_id, token
        self.touch = touch or _touch
        self.stopped = threading.Event()

    def run(self) -> None:
        while not self.stopped.wait(self.ctx.settings.heartbeat_s):
            try:
                self.touch(self.ctx, self.job_id, self.token)
            except Exception:  # a busy database must not kill the job
                log.warning("heartbeat of %s failed", self.job_id, exc_info=True)


def _progress(ctx: WorkerContext, job_id: str, token: str) -> Callable[[str, float], None]:
    last = [0.0]

    def report(stage: str, fraction: float) -> None:
        now = time.monotonic()
        if now - last[0] < 0.5 and fraction < 1.0:
            return
        last[0] = now
        try:
            _touch(ctx, job_id, token, stage=stage[:32], progress=float(min(max(fraction, 0), 1)))
        except Exception:
            log.warning("progress of %s not written", job_id, exc_info=True)

    return report


def _analyze(ctx: WorkerContext, job_id: str, token: str) -> dict[str, Any]:
    from navhealth.calibrations import service as calibrations_service
    from navhealth.cycle import analyze_flight
    from navhealth.flightlog import FlightLogError, read_any

    from .series import build_series

    with ctx.sessions() as s:
        job = s.get_one(Job, job_id)
        flight = s.get_one(Flight, job.flight_id)
        path = ctx.store.path_for(flight.sha256)
        read_options, explicit = dict(flight.read_options or {}), flight.explicit_model
        aircraft_id = flight.aircraft_id
    if not path.is_file():
        raise _Permanent(f"raw log {path.name} is missing from the store")
    try:
        flight_log = read_any(path, truth=False, **read_options)  # analysis never uses truth
    except FlightLogError as exc:
        raise _Permanent(f"the stored log no longer reads: {exc}") from None
    with ctx.sessions() as s:
        try:
            model, source, version_id = fleet.choose_model(
                s,
                aircraft_id=aircraft_id,
                explicit=explicit,
                manifest_model=flight_log.manifest.sensor_model,
            )
        except ValueError as exc:
            raise _Permanent(str(exc)) from None
        # until a tuned version has its own calibration, the last calibrated one judges
        earlier = calibrations_service.earlier_models(
            s,
            aircraft_id=aircraft_id,
            version_id=version_id,
            manifest_model=flight_log.manifest.sensor_model,
        )
    progress = _progress(ctx, job_id, token)
    t0 = time.perf_counter()
    try:
        # tolerances calibrated on demand for a model and profile live beside the raw logs
        report = analyze_flight(
            flight_log,
            model,
            progress=progress,
            calibrations=calibrations_service.cache_of(ctx.settings),
            earlier_models=earlier,
        )
    except ValueError as exc:
        raise _Permanent(f"analysis failed: {exc}") from None
    doc = report.to_json()
    try:
        series = build_series(report)
    except Exception:
        log.warning("figure series of job %s not built", job_id, exc_info=True)
        series = None
    return {
        "doc": doc,
        "series": series,
        "model": model,
        "source": source,
        "version_id": version_id,
        "seconds": time.perf_counter() - t0,
    }


def _finish(ctx: WorkerContext, job_id: str, token: str, out: dict[str, Any]) -> bool:
    with ctx.sessions.begin() as s:
        job = s.scalar(select(Job).where(Job.id == job_id).with_for_update())
        if job is None or job.worker != token or job.status != "running":
            log.warning("job %s was taken over or finished elsewhere; result dropped", job_id)
            return False
        flight = s.get_one(Flight, job.flight_id)
        _queue_calibration(ctx, s, flight, out)
        service.store_results(
            s,
            flight=flight,
            job=job,
            report=out["doc"],
            series=out["series"],
            model_source=out["source"],
            model_version_id=out["version_id"],
        )
        # the likelihood identification never runs here: a separate job, queued once the serial
        # has NAVHEALTH_IDENTIFY_AFTER_HOURS new healthy flight-hours (0: only on request)
        if ctx.settings.identify_after_hours > 0 and not (out["doc"].get("summary") or {}).get(
            "failed"
        ):
            from navhealth.fleet import identify

            try:
                with s.begin_nested():
                    identify.queue_after_flight(
                        s,
                        flight=flight,
                        after_hours=ctx.settings.identify_after_hours,
                        max_attempts=ctx.settings.max_attempts,
                    )
            except Exception:
                log.exception("queueing the identification after job %s failed", job_id)
        job.status, job.stage, job.progress = "succeeded", "done", 1.0
        job.finished_at = utcnow()
        job.duration_s = out["seconds"]
        job.error = None
    return True


def _queue_calibration(ctx: WorkerContext, s: Session, flight: Flight, out: dict[str, Any]) -> None:
    """A flight judged without tolerances calibrated for its model and profile queues that
    calibration (one job per key; the report names it); never fails the analysis."""
    from navhealth.calibrations import service as calibrations_service

    try:
        with s.begin_nested():
            calibrations_service.after_analysis(
                s, org_id=flight.org_id, flight_id=flight.id, aircraft_id=flight.aircraft_id,
                model=out["model"], report=out["doc"], settings=ctx.settings,
            )  # fmt: skip
    except Exception:
        log.exception("queueing the calibration after flight %s failed", flight.id)


def _fail(ctx: WorkerContext, job_id: str, token: str, reason: str, *, permanent: bool) -> str:
    with ctx.sessions.begin() as s:
        job = s.scalar(select(Job).where(Job.id == job_id).with_for_update())
        if job is None or job.worker != token or job.status != "running":
            return "skipped"
        flight = s.get_one(Flight, job.flight_id)
        if permanent or job.attempts >= job.max_attempts:
            job.status, job.finished_at = "failed", utcnow()
            tries = "" if permanent else f" (after {job.attempts} attempts)"
            job.error = f"{reason}{tries}"[:4000]
            flight.status = "failed"
            return "failed"
        job.status, job.worker, job.error = (
            "queued",
            None,
            f"attempt {job.attempts}: {reason}"[:4000],
        )
        job.dispatched_at = utcnow()
        flight.status = "queued"
        return "retry"


def run_job(job_id: str, ctx: WorkerContext | None = None) -> str:
    """Run analysis job ``job_id``; returns ``succeeded``, ``failed``, ``retry`` or ``skipped``.

    ``retry`` asks the runner to send the job again (it is ``queued`` with attempts left).
    """
    ctx = ctx or context()
    token = claim(ctx, job_id)
    if token is None:
        return "skipped"
    beat = Heartbeat(ctx, job_id, token)
    beat.start()
    try:
        try:
            out = _analyze(ctx, job_id, token)
        except _Permanent as exc:
            return _fail(ctx, job_id, token, str(exc), permanent=True)
        except Exception as exc:
            log.error("job %s attempt failed:\n%s", job_id, traceback.format_exc())
            reason = f"{type(exc).__name__}: {exc}"
            if isinstance(exc, timeout_errors):
                reason = f"timed out after {ctx.settings.job_timeout_s:g} s"
            return _fail(ctx, job_id, token, reason, permanent=False)
    finally:
        beat.stopped.set()
    try:
        return "succeeded" if _finish(ctx, job_id, token, out) else "skipped"
    except Exception as exc:
        log.error("job %s results not stored:\n%s", job_id, traceback.format_exc())
        return _fail(
            ctx, job_id, token, f"storing results: {type(exc).__name__}: {exc}", permanent=False
        )


# --- recovery ----------------------------------------------------------------------------------


def requeue_lost(sessions: sessionmaker[Session], job_id: str, reason: str) -> bool:
    """A job's worker process is known dead: queue it again, or fail it when out of attempts.

    Returns True when the job should be sent again.
    """
    with sessions.begin() as s:
        job = s.scalar(select(Job).where(Job.id == job_id).with_for_update())
        if job is None or job.status in ("succeeded", "failed"):
            return False
        if job.status == "running":
            flight = s.get_one(Flight, job.flight_id)
            if job.attempts >= job.max_attempts:
                job.status, job.finished_at, flight.status = "failed", utcnow(), "failed"
                job.error = f"{reason} during each of {job.attempts} attempts"
                return False
            job.status, job.worker, job.error = "queued", None, f"attempt {job.attempts}: {reason}"
            flight.status = "queued"
        job.dispatched_at = utcnow()
        return True


def fail_unexpected(sessions: sessionmaker[Session], job_id: str, reason: str) -> None:
    """The task itself raised outside its own handling (a bug): fail the job, readable."""
    with sessions.begin() as s:
        job = s.scalar(select(Job).where(Job.id == job_id).with_for_update())
        if job is None or job.status in ("succeeded", "failed"):
            return
        flight = s.get_one(Flight, job.flight_id)
        job.status, job.finished_at, flight.status = "failed", utcnow(), "failed"
        job.error = f"internal error: {reason}"[:4000]


def sweep(
    sessions: sessionmaker[Session],
    settings: Settings,
    dispatch: Callable[[str], None],
    *,
    all_queued: bool = False,
    skip: Callable[[str], bool] = lambda _id: False,
) -> list[str]:
    """Re-send jobs left behind by a crash; returns the ids sent again.

    ``running`` with a heartbeat older than ``job_stale_s``: its worker died (re-queued, or
    failed when out of attempts). ``queued`` and sent more than ``job_stale_s`` ago (or
    ``all_queued``, at the local runner's start): the message was lost.
    """
    now = utcnow()
    stale_before = now - timedelta(seconds=settings.job_stale_s)
    resend: list[str] = []
    with sessions.begin() as s:
        lost = s.scalars(
            select(Job)
            .where(
                Job.status == "running",
                or_(Job.heartbeat_at.is_(None), Job.heartbeat_at < stale_before),
            )
            .with_for_update()
        )
        for job in lost:
            if skip(job.id):  # its runner still holds it (and bounds it by the job timeout)
                continue
            flight = s.get_one(Flight, job.flight_id)
            if job.attempts >= job.max_attempts:
                job.status, job.finished_at, flight.status = "failed", now, "failed"
                job.error = f"worker lost during each of {job.attempts} attempts"
                continue
            job.status, job.worker, flight.status = "queued", None, "queued"
            job.error = f"attempt {job.attempts}: worker lost (no heartbeat)"
            job.dispatched_at = now
            resend.append(job.id)
        q = select(Job).where(Job.status == "queued")
        if not all_queued:
            q = q.where(or_(Job.dispatched_at.is_(None), Job.dispatched_at < stale_before))
        for job in s.scalars(q.with_for_update()):
            if job.id in resend or skip(job.id):
                continue
            job.dispatched_at = now
            resend.append(job.id)
    for job_id in resend:
        try:
            dispatch(job_id)
        except Exception:
            log.exception("re-sending job %s failed; the next sweep retries", job_id)
    if resend:
        log.info("sweeper re-sent %d job(s)", len(resend))
    return resend
