"""Calibration jobs: queued, deduplicated per (organisation, model fingerprint, profile key).

A flight analysed under a model and profile with no calibrated tolerances queues one
(:func:`after_analysis`, called in the analysis's finishing transaction, which also notes the
job in the report); so does a unit's adopted model, for the profiles of the unit's flights
(:func:`after_adoption`). The runner sends the job (:func:`send_new`, then the sweeper);
:mod:`navhealth.calibrations.tasks` runs it.

Functions take the session first and flush, never commit.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from sqlalchemy import or_, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from navhealth.config import Settings
from navhealth.db import utcnow
from navhealth.diagnostics.calibration_cache import CalibrationCache
from navhealth.diagnostics.on_demand import CalibrationSize, can_calibrate
from navhealth.diagnostics.profile import FlightProfile, model_fingerprint
from navhealth.sensor_model import SensorModel, default_model, parse_model

from .models import CalibrationJob

ACTIVE = ("queued", "running")


def cache_of(settings: Settings) -> CalibrationCache:
    """The service's calibration cache: beside the raw logs, shared by every worker."""
    return CalibrationCache(Path(settings.data_dir) / "calibrations")


def size_of(settings: Settings) -> CalibrationSize:
    """The calibration size the settings ask for (``NAVHEALTH_CALIBRATION_*``)."""
    return CalibrationSize(
        flights=settings.calibration_flights,
        flight_s=settings.calibration_flight_s,
        seed0=settings.calibration_seed0,
    )


def request_calibration(
    session: Session,
    *,
    org_id: str,
    model: SensorModel,
    profile: FlightProfile,
    settings: Settings,
    trigger: str,
    flight_id: str | None = None,
    aircraft_id: str | None = None,
    model_version_id: str | None = None,
) -> CalibrationJob | None:
    """The calibration job of ``model`` for a flight of ``profile``: queued now, or the one
    that exists for the key. None when the calibration is cached already or the simulator
    cannot fly the profile. A failed job, or a succeeded one whose block this worker does not
    find, is returned as it is (an admin retries it from the jobs page: a deterministic
    failure would only fail again on every flight)."""
    if not can_calibrate(profile):
        return None
    cal = profile.calibration_profile()
    fp = model_fingerprint(model)
    if cache_of(settings).get(fp, cal) is not None:
        return None
    key = cal.key()
    job = _job_for(session, org_id=org_id, fingerprint=fp, key=key)
    if job is not None:
        # succeeded but its block is not here: never calibrated again by itself (a worker
        # without the shared data directory would calibrate and re-analyse for ever); the
        # report says so and an admin retries it
        return job
    size = size_of(settings)
    job = CalibrationJob(
        org_id=org_id,
        model_fingerprint=fp,
        profile_key=key,
        profile=cal.to_json(),
        model=model.to_dict(),
        trigger=trigger,
        flight_id=flight_id,
        aircraft_id=aircraft_id,
        model_version_id=model_version_id,
        flights=size.flights,
        flight_s=size.flight_s,
        seed0=size.seed0,
        status="queued",
        stage="queued",
        max_attempts=settings.max_attempts,
    )
    try:
        with session.begin_nested():  # a twin analysis may insert the same key first
            session.add(job)
            session.flush()
    except IntegrityError:
        return _job_for(session, org_id=org_id, fingerprint=fp, key=key)
    return job


def _job_for(session: Session, *, org_id: str, fingerprint: str, key: str) -> CalibrationJob | None:
    return session.scalar(
        select(CalibrationJob).where(
            CalibrationJob.org_id == org_id,
            CalibrationJob.model_fingerprint == fingerprint,
            CalibrationJob.profile_key == key,
        )
    )


def _requeue(job: CalibrationJob, settings: Settings) -> None:
    size = size_of(settings)
    job.status, job.stage, job.progress, job.attempts = "queued", "queued", 0.0, 0
    job.flights, job.flight_s, job.seed0 = size.flights, size.flight_s, size.seed0
    job.error, job.worker, job.dispatched_at, job.finished_at = None, None, None, None


def after_analysis(
    session: Session,
    *,
    org_id: str,
    flight_id: str,
    aircraft_id: str | None,
    model: SensorModel,
    report: dict[str, Any],
    settings: Settings,
) -> CalibrationJob | None:
    """Queue the calibration a flight was judged without, and say so in its report.

    Reads the report's ``tolerances.source``; when the flight was not judged under tolerances
    calibrated for its model and profile, the job's id and status go to
    ``tolerances.source.calibration_job`` and a sentence to ``warnings``.
    """
    tol = report.get("tolerances") or {}
    source = tol.get("source")
    if not settings.calibrate_on_demand or not source or source.get("calibrated"):
        return None
    profile = FlightProfile.from_json(report["flight_profile"])
    job = request_calibration(
        session,
        org_id=org_id,
        model=model,
        profile=profile,
        settings=settings,
        trigger="flight",
        flight_id=flight_id,
        aircraft_id=aircraft_id,
    )
    if job is None:
        return None
    source["calibration_job"] = {"id": job.id, "status": job.status}
    what = f"the calibration of model {job.model_fingerprint} for {job.profile_key} (job {job.id})"
    if job.status == "failed":
        text = f"{what} failed: {job.error}; an admin can retry it on the jobs page"
    elif job.status == "succeeded":
        text = (
            f"{what} succeeded but its block is not in this worker's calibration cache (every"
            " worker must share NAVHEALTH_DATA_DIR); an admin can retry it on the jobs page"
        )
    else:
        text = (
            f"{what} is {job.status}; flights analysed after it has succeeded are judged under it"
        )
    report.setdefault("warnings", []).append(text)
    return job


def after_adoption(
    session: Session,
    *,
    org_id: str,
    serial: str,
    aircraft_id: str,
    model: SensorModel,
    model_version_id: str | None,
    settings: Settings,
) -> list[CalibrationJob]:
    """Queue the calibration of a unit's newly adopted model for the profile of each of the
    unit's analysed flights (before the next flight is judged under it, the workers calibrate;
    until then flights are judged under the last calibrated version)."""
    if not settings.calibrate_on_demand:
        return []
    jobs, seen = [], set()
    for profile in unit_profiles(session, org_id=org_id, serial=serial):
        key = profile.calibration_profile().key()
        if key in seen:
            continue
        seen.add(key)
        job = request_calibration(
            session,
            org_id=org_id,
            model=model,
            profile=profile,
            settings=settings,
            trigger="adopted",
            aircraft_id=aircraft_id,
            model_version_id=model_version_id,
        )
        if job is not None:
            jobs.append(job)
    return jobs


def unit_profiles(session: Session, *, org_id: str, serial: str) -> list[FlightProfile]:
    """The measured profiles of a unit's analysed flights (from their reports), oldest first."""
    from navhealth.flights.models import Flight, FlightReport

    rows: list[Any] = session.scalars(
        select(FlightReport.report["flight_profile"])
        .join(Flight, FlightReport.flight_id == Flight.id)
        .where(
            Flight.org_id == org_id,
            or_(Flight.imu_serial == serial, Flight.imu_serial.is_(None) & (Flight.tail == serial)),
        )
        .order_by(Flight.start_utc, Flight.id)
    ).all()
    return [FlightProfile.from_json(p) for p in rows if isinstance(p, dict)]


def earlier_models(
    session: Session,
    *,
    aircraft_id: str | None,
    version_id: str | None,
    manifest_model: dict[str, Any] | None,
) -> list[SensorModel]:
    """Models the aircraft was judged under before the version a flight is analysed with,
    newest first: earlier versions, then the manifest's model or the default (the first
    version's prior). Empty for a flight not analysed under an aircraft's version."""
    from navhealth.fleet.models import SensorModelVersion

    out: list[SensorModel] = []
    if aircraft_id is None or version_id is None:
        return out
    current = session.get(SensorModelVersion, version_id)
    if current is None:
        return out
    rows = session.scalars(
        select(SensorModelVersion)
        .where(
            SensorModelVersion.aircraft_id == aircraft_id,
            SensorModelVersion.version < current.version,
        )
        .order_by(SensorModelVersion.version.desc())
    )
    out += [parse_model(v.model, where="aircraft model") for v in rows]
    try:  # what the aircraft used before its first version (DESIGN 5 precedence)
        out.append(
            parse_model(manifest_model, where="manifest sensor_model")
            if manifest_model is not None
            else default_model()
        )
    except ValueError:
        pass  # an unreadable manifest model gives no earlier model
    return out


def reanalyse_waiting(session: Session, *, job: CalibrationJob, max_attempts: int) -> list[str]:
    """Queue a new analysis of every flight whose latest report waited for ``job`` (its
    ``tolerances.source.calibration_job.id``) and that has no analysis queued or running.

    The jobs are left for the runner's sweep to send (``dispatched_at`` unset). Returns the
    flight ids.
    """
    from navhealth.flights.models import Flight, FlightReport
    from navhealth.flights.reanalysis import queue_unsent

    waited = FlightReport.report[("tolerances", "source", "calibration_job", "id")].as_string()
    flights = session.scalars(
        select(Flight)
        .join(FlightReport, FlightReport.flight_id == Flight.id)
        .where(Flight.org_id == job.org_id, waited == job.id)
        .order_by(Flight.start_utc, Flight.id)
    ).all()
    return queue_unsent(session, flights, max_attempts)


def send_new(sessions: sessionmaker[Session], dispatch: Callable[[str], None]) -> list[str]:
    """Send every queued calibration job that was never sent (right after the analysis or
    identification that queued it; the sweeper catches what this misses)."""
    with sessions.begin() as s:
        jobs = list(
            s.scalars(
                select(CalibrationJob)
                .where(CalibrationJob.status == "queued", CalibrationJob.dispatched_at.is_(None))
                .with_for_update()
            )
        )
        for job in jobs:
            job.dispatched_at = utcnow()
        ids = [j.id for j in jobs]
    for job_id in ids:
        dispatch(job_id)
    return ids


def retry(
    session: Session,
    *,
    org_id: str,
    job_id: str,
    settings: Settings,
    dispatch: Callable[[str], None] | None = None,
) -> CalibrationJob:
    """Queue a failed calibration job again (or a succeeded one whose block has gone from the
    cache), at the current settings' size (admins)."""
    from navhealth.db import after_commit
    from navhealth.errors import InvalidInput

    job = get_job(session, org_id=org_id, job_id=job_id)
    gone = job.status == "succeeded" and (
        cache_of(settings).get(job.model_fingerprint, FlightProfile.from_json(job.profile)) is None
    )
    if job.status != "failed" and not gone:
        raise InvalidInput(
            f"job {job_id} is {job.status}; only failed jobs (or succeeded ones whose block is"
            " gone) are retried"
        )
    _requeue(job, settings)
    if dispatch is not None:
        job.dispatched_at = utcnow()
        after_commit(session, dispatch, job.id)
    session.flush()
    return job


def get_job(session: Session, *, org_id: str, job_id: str) -> CalibrationJob:
    from navhealth.errors import NotFound

    job = session.get(CalibrationJob, job_id)
    if job is None or job.org_id != org_id:
        raise NotFound(f"no calibration job {job_id!r}")
    return job


def job_rows(
    session: Session, *, org_id: str, settings: Settings | None = None, limit: int = 100
) -> list[dict[str, Any]]:
    """The organisation's calibration jobs as rows of the jobs page, newest first."""
    from navhealth.flights.service import iso

    cache = cache_of(settings) if settings is not None else None

    def retryable(j: CalibrationJob) -> bool:
        if j.status == "failed":
            return True
        profile = FlightProfile.from_json(j.profile)
        return (
            j.status == "succeeded"
            and cache is not None
            and (cache.get(j.model_fingerprint, profile) is None)
        )

    jobs = session.scalars(
        select(CalibrationJob)
        .where(CalibrationJob.org_id == org_id)
        .order_by(CalibrationJob.created_at.desc(), CalibrationJob.id)
        .limit(limit)
    )
    return [
        {
            "id": j.id,
            "model_fingerprint": j.model_fingerprint,
            "profile": FlightProfile.from_json(j.profile).describe(),
            "trigger": j.trigger,
            "status": j.status,
            "progress": j.progress or 0.0,
            "stage": j.stage,
            "size": f"{j.flights} × {j.flight_s:g} s",
            "attempts": j.attempts,
            "max_attempts": j.max_attempts,
            "error": j.error,
            "retryable": retryable(j),
            "created_at": iso(j.created_at),
        }
        for j in jobs
    ]
