"""The calibration task, run by either runner (local process pool or Celery).

``run_calibration(job_id)`` takes only an id: it claims the job (``queued`` -> ``running``, or
a ``running`` job whose heartbeat is stale), runs
:func:`navhealth.diagnostics.on_demand.calibrate_and_cache` — the function ``navhealth
calibrate --cache`` runs — with the job's model, profile and size while a heartbeat thread
keeps the row fresh and each simulated flight advances ``progress``, and marks the job
``succeeded`` if it is still ours. The block is written atomically to the cache before the row
says so, so a job that dies after it is harmlessly redone (or finds it: a block already cached
finishes the job at once). A ``ValueError`` fails the job for good; anything else is retried
until ``max_attempts``.
"""

from __future__ import annotations

import logging
import os
import secrets
import socket
import time
import traceback
from collections.abc import Callable
from datetime import timedelta
from typing import Any

from sqlalchemy import or_, select, update
from sqlalchemy.orm import Session, sessionmaker

from navhealth.config import Settings
from navhealth.db import utcnow
from navhealth.flights.tasks import Heartbeat, WorkerContext, context

from . import service
from .models import CalibrationJob

log = logging.getLogger(__name__)


def claim(ctx: WorkerContext, job_id: str) -> str | None:
    """Take the job for this process; the worker token, or None when it is not ours to run."""
    token = f"{socket.gethostname()}:{os.getpid()}:{secrets.token_hex(4)}"
    now = utcnow()
    stale = now - timedelta(seconds=ctx.settings.job_stale_s)
    with ctx.sessions.begin() as s:
        res = s.execute(
            update(CalibrationJob)
            .where(
                CalibrationJob.id == job_id,
                CalibrationJob.attempts < CalibrationJob.max_attempts,
                or_(
                    CalibrationJob.status == "queued",
                    (CalibrationJob.status == "running")
                    & or_(
                        CalibrationJob.heartbeat_at.is_(None), CalibrationJob.heartbeat_at < stale
                    ),
                ),
            )
            .values(
                status="running",
                attempts=CalibrationJob.attempts + 1,
                worker=token,
                started_at=now,
                heartbeat_at=now,
                stage="starting",
                progress=0.0,
            )
        )
        return token if res.rowcount == 1 else None


def _update(ctx: WorkerContext, job_id: str, token: str, **values: Any) -> bool:
    """Update the job's row if this worker still holds it running (False: it lost the claim)."""
    with ctx.sessions.begin() as s:
        res = s.execute(
            update(CalibrationJob)
            .where(
                CalibrationJob.id == job_id,
                CalibrationJob.worker == token,
                CalibrationJob.status == "running",
            )
            .values(**values)
        )
        return res.rowcount == 1


def _touch(ctx: WorkerContext, job_id: str, token: str, **values: Any) -> bool:
    return _update(ctx, job_id, token, heartbeat_at=utcnow(), **values)


def _progress(ctx: WorkerContext, job_id: str, token: str) -> Callable[[int, int], None]:
    def report(done: int, total: int) -> None:
        try:
            _touch(ctx, job_id, token, stage=f"flight {done}/{total}", progress=done / total)
        except Exception:
            log.warning("progress of %s not written", job_id, exc_info=True)

    return report


def _end(ctx: WorkerContext, job_id: str, token: str, **values: Any) -> bool:
    return _update(ctx, job_id, token, finished_at=utcnow(), **values)


def _fail(ctx: WorkerContext, job_id: str, token: str, reason: str, *, permanent: bool) -> str:
    with ctx.sessions.begin() as s:
        job = s.get(CalibrationJob, job_id)
        if job is None or job.worker != token or job.status != "running":
            return "skipped"
        if permanent or job.attempts >= job.max_attempts:
            tries = "" if permanent else f" (after {job.attempts} attempts)"
            job.status, job.stage, job.finished_at = "failed", "failed", utcnow()
            job.error = f"{reason}{tries}"[:4000]
            return "failed"
        job.status, job.worker, job.dispatched_at = "queued", None, utcnow()
        job.error = f"attempt {job.attempts}: {reason}"[:4000]
        return "retry"


def run_calibration(job_id: str, ctx: WorkerContext | None = None) -> str:
    """Run calibration job ``job_id``: ``succeeded``, ``failed``, ``retry`` (send it again) or
    ``skipped`` (not ours, or over)."""
    from navhealth.diagnostics.on_demand import CalibrationSize, calibrate_and_cache
    from navhealth.diagnostics.profile import FlightProfile
    from navhealth.sensor_model import parse_model

    ctx = ctx or context()
    token = claim(ctx, job_id)
    if token is None:
        return "skipped"
    with ctx.sessions() as s:
        job = s.get_one(CalibrationJob, job_id)
        model_json, profile_json = job.model, job.profile
        size = CalibrationSize(flights=job.flights, flight_s=job.flight_s, seed0=job.seed0)
        fp = job.model_fingerprint
    cache = service.cache_of(ctx.settings)
    beat = Heartbeat(ctx, job_id, token, _touch)
    beat.start()
    t0 = time.perf_counter()
    try:
        model, profile = parse_model(model_json), FlightProfile.from_json(profile_json)
        if cache.get(fp, profile) is not None:  # a twin job, or the CLI, made it already
            path, note = cache.path(fp, profile), "found in the cache"
        else:
            done = calibrate_and_cache(
                model, profile, cache=cache, size=size, progress=_progress(ctx, job_id, token)
            )
            path, note = done.path, "calibrated"
    except ValueError as exc:
        return _fail(ctx, job_id, token, f"calibration failed: {exc}", permanent=True)
    except Exception as exc:
        log.error("calibration %s attempt failed:\n%s", job_id, traceback.format_exc())
        return _fail(ctx, job_id, token, f"{type(exc).__name__}: {exc}", permanent=False)
    finally:
        beat.stopped.set()
    result = {"path": str(path), "outcome": note, "seconds": round(time.perf_counter() - t0, 2)}
    ok = _end(ctx, job_id, token, status="succeeded", stage="done", progress=1.0, result=result)
    if ok and ctx.settings.calibration_reanalyse:
        _reanalyse(ctx, job_id)
    return "succeeded" if ok else "skipped"


def _reanalyse(ctx: WorkerContext, job_id: str) -> None:
    """The flights judged while this calibration was missing are analysed again under it."""
    try:
        with ctx.sessions.begin() as s:
            job = s.get_one(CalibrationJob, job_id)
            flights = service.reanalyse_waiting(s, job=job, max_attempts=ctx.settings.max_attempts)
            if job.trigger == "adopted" and job.aircraft_id and job.model_version_id:
                from navhealth.flights.reanalysis import reanalyse_adopted

                flights += reanalyse_adopted(
                    s, org_id=job.org_id, aircraft_id=job.aircraft_id,
                    version_id=job.model_version_id, settings=ctx.settings,
                )  # fmt: skip
            if job.result is not None:
                job.result = dict(job.result, reanalysed=flights)
    except Exception:  # the calibration stands; an engineer can reprocess the aircraft
        log.exception("queueing the re-analyses after calibration %s failed", job_id)


# --- recovery ----------------------------------------------------------------------------------


def requeue_lost(sessions: sessionmaker[Session], job_id: str, reason: str) -> bool:
    """The job's worker process died: queue it again (True) or fail it when out of attempts."""
    with sessions.begin() as s:
        job = s.get(CalibrationJob, job_id)
        if job is None or job.status not in service.ACTIVE:
            return False
        if job.status == "running" and job.attempts >= job.max_attempts:
            job.status, job.finished_at = "failed", utcnow()
            job.error = f"{reason} during each of {job.attempts} attempts"
            return False
        job.status, job.worker, job.dispatched_at = "queued", None, utcnow()
        job.error = f"attempt {job.attempts}: {reason}"
        return True


def fail_unexpected(sessions: sessionmaker[Session], job_id: str, reason: str) -> None:
    """The task raised outside its own handling (a bug): fail the job, readable."""
    with sessions.begin() as s:
        s.execute(
            update(CalibrationJob)
            .where(CalibrationJob.id == job_id, CalibrationJob.status.in_(service.ACTIVE))
            .values(status="failed", error=f"internal error: {reason}"[:4000], finished_at=utcnow())
        )


def sweep(
    sessions: sessionmaker[Session],
    settings: Settings,
    dispatch: Callable[[str], None],
    *,
    all_queued: bool = False,
    skip: Callable[[str], bool] = lambda _id: False,
) -> list[str]:
    """Send calibration jobs queued and never sent (or sent long ago), and running ones whose
    heartbeat is stale (their worker died; out of attempts they fail)."""
    now = utcnow()
    stale = now - timedelta(seconds=settings.job_stale_s)
    resend: list[str] = []
    with sessions.begin() as s:
        queued = CalibrationJob.status == "queued"
        if not all_queued:
            queued = queued & or_(
                CalibrationJob.dispatched_at.is_(None), CalibrationJob.dispatched_at < stale
            )
        lost = (CalibrationJob.status == "running") & or_(
            CalibrationJob.heartbeat_at.is_(None), CalibrationJob.heartbeat_at < stale
        )
        for job in s.scalars(select(CalibrationJob).where(or_(queued, lost)).with_for_update()):
            if skip(job.id):
                continue
            if job.status == "running":
                if job.attempts >= job.max_attempts:
                    job.status, job.finished_at = "failed", now
                    job.error = f"worker lost during each of {job.attempts} attempts"
                    continue
                job.status, job.worker = "queued", None
                job.error = f"attempt {job.attempts}: worker lost (no heartbeat)"
            job.dispatched_at = now
            resend.append(job.id)
    for job_id in resend:
        try:
            dispatch(job_id)
        except Exception:
            log.exception("re-sending calibration %s failed; the next sweep retries", job_id)
    if resend:
        log.info("sweeper sent %d calibration job(s)", len(resend))
    return resend
