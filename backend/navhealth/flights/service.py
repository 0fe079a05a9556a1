"""Flights service: register uploads, read flights and jobs (an analysis's results are stored
by :mod:`navhealth.flights.results`, re-exported here).

Functions take the session first and the rest by keyword; they flush and never commit.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any

from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from navhealth.db import after_commit, on_rollback, utcnow
from navhealth.errors import Conflict, InvalidFlightLog, InvalidInput, NotFound
from navhealth.fleet import service as fleet
from navhealth.storage import RawStore, TempUpload

from .models import Flight, FlightReport, IdempotencyKey, Job

# the results' code lives in .results; callers (and tests that stub it) use service.store_results
from .results import STATE_ORDER, condition_of, numeric_fields, store_results  # noqa: F401

if TYPE_CHECKING:
    from .inspector import Inspect

log = logging.getLogger(__name__)

Dispatch = Callable[[str], None]


@dataclass(frozen=True)
class UploadOutcome:
    flight: Flight
    job: Job
    created: bool


def parse_utc(text: str) -> datetime:
    """ISO-8601 time (``Z`` or offset) as naive UTC."""
    dt = datetime.fromisoformat(text.replace("Z", "+00:00"))
    if dt.tzinfo is not None:
        dt = dt.astimezone(UTC).replace(tzinfo=None)
    return dt


def iso(dt: datetime | None) -> str | None:
    return None if dt is None else dt.replace(tzinfo=None).isoformat(timespec="seconds") + "Z"


def latest_job(session: Session, *, flight_id: str) -> Job:
    job = session.scalar(
        select(Job).where(Job.flight_id == flight_id).order_by(Job.created_at.desc(), Job.id)
    )
    assert job is not None, "every flight has a job"
    return job


def _parse_explicit_model(spec: str | None) -> dict[str, Any] | None:
    if spec is None or not spec.strip():
        return None
    import json

    from navhealth.sensor_model import PRESETS, parse_model, preset

    try:
        if spec.strip() in PRESETS:
            return preset(spec.strip()).to_dict()
        data = json.loads(spec)
        if not isinstance(data, dict):
            raise ValueError("a sensor model must be a JSON object")
        return parse_model(data, where="form field model").to_dict()
    except (ValueError, json.JSONDecodeError) as exc:
        raise InvalidInput(f"form field model: {exc}") from None


#: the one problem of an empty upload (the reader's own wording, see flightlog.detect)
_EMPTY_PROBLEM = {"member": None, "line": None, "column": None, "message": "empty file (0 bytes)"}


def register_upload(
    session: Session,
    *,
    org_id: str,
    store: RawStore,
    upload: TempUpload,
    fields: dict[str, str],
    idempotency_key: str | None,
    uploaded_by: str | None,
    max_attempts: int,
    dispatch: Dispatch,
    inspect: Inspect,
    max_upload_bytes: int | None = None,
    file_name: str | None = None,
) -> UploadOutcome:
    """Validate an uploaded temp file, store it, and record flight + job (one transaction).

    ``file_name`` is the file's own name as the client sent it (kept on the flight for the
    upload history). An empty file is rejected as such (422, ``reason: "empty_file"``), not as
    an unrecognised format. The temp file is always consumed: moved into the store or removed.
    The job is sent with ``dispatch(job_id)`` only after the transaction commits; a rollback
    removes the file if this upload created it. ``max_upload_bytes`` scales the archive
    expansion limits (:func:`navhealth.flightlog.limits.for_upload`). ``inspect`` reads and
    validates the log (the server's :meth:`navhealth.flights.inspector.Inspector.inspect`, in
    processes of its own; raises the 422 of an invalid log, or 503 when it cannot finish).
    """
    from navhealth.flightlog import DEFAULT_LIMITS
    from navhealth.flightlog.limits import for_upload

    limits = DEFAULT_LIMITS if max_upload_bytes is None else for_upload(max_upload_bytes)
    try:
        if upload.size == 0:
            raise InvalidFlightLog(
                "empty file: 0 bytes received",
                problems=[_EMPTY_PROBLEM],
                reason="empty_file",
            )
        explicit = _parse_explicit_model(fields.get("model"))
        overrides = {k: fields[k] for k in ("tail", "flight_id", "start_utc") if fields.get(k)}
        m = inspect(upload.path, limits, overrides)
        try:
            start = parse_utc(m.start_utc)
        except ValueError:
            raise InvalidFlightLog(
                "invalid flight log: start_utc",
                problems=[
                    {
                        "member": "manifest.json",
                        "line": None,
                        "column": "start_utc",
                        "message": f"not an ISO-8601 time: {m.start_utc!r}",
                    }
                ],
            ) from None
        if idempotency_key:
            seen = session.scalar(
                select(IdempotencyKey).where(
                    IdempotencyKey.org_id == org_id, IdempotencyKey.key == idempotency_key
                )
            )
            if seen is not None:
                if seen.sha256 != upload.sha256:
                    raise Conflict(
                        "Idempotency-Key was already used for different content",
                        flight=seen.flight_id,
                    )
                upload.discard()
                return UploadOutcome(
                    session.get_one(Flight, seen.flight_id),
                    session.get_one(Job, seen.job_id),
                    False,
                )
        existing = session.scalar(
            select(Flight).where(Flight.org_id == org_id, Flight.sha256 == upload.sha256)
        )
        if existing is not None:
            upload.discard()
            job = latest_job(session, flight_id=existing.id)
            _remember_key(session, org_id, idempotency_key, upload.sha256, existing, job)
            return UploadOutcome(existing, job, False)
        clash = session.scalar(
            select(Flight).where(
                Flight.org_id == org_id, Flight.tail == m.tail, Flight.flight_id == m.flight_id
            )
        )
        if clash is not None:
            raise Conflict(
                f"flight {m.tail} {m.flight_id} exists as {clash.id} with different content",
                flight=clash.id,
            )
    except BaseException:
        upload.discard()
        raise

    stored = store.commit(upload)
    if stored.created:
        on_rollback(session, store.remove, stored.sha256)
    aircraft = fleet.get_or_create_aircraft(
        session, org_id=org_id, tail=m.tail, aircraft_type=m.aircraft_type, lock=True
    )
    if m.imu_serial:
        fleet.record_unit(session, aircraft=aircraft, kind="imu", serial=m.imu_serial, at=start)
    if m.gnss_serial:
        fleet.record_unit(session, aircraft=aircraft, kind="gnss", serial=m.gnss_serial, at=start)
    flight = Flight(
        org_id=org_id,
        aircraft_id=aircraft.id,
        tail=m.tail,
        flight_id=m.flight_id,
        start_utc=start,
        duration_s=m.duration_s,
        sha256=stored.sha256,
        size_bytes=stored.size,
        format=m.format,
        imu_serial=m.imu_serial,
        gnss_serial=m.gnss_serial,
        read_options=overrides,
        explicit_model=explicit,
        uploaded_by=uploaded_by,
        file_name=file_name,
    )
    session.add(flight)
    try:
        session.flush()
    except IntegrityError:
        raise Conflict("a concurrent upload recorded this flight; retry to get its ids") from None
    job = new_job(session, flight=flight, max_attempts=max_attempts, dispatch=dispatch)
    _remember_key(session, org_id, idempotency_key, stored.sha256, flight, job)
    return UploadOutcome(flight, job, True)


def _remember_key(
    session: Session, org_id: str, key: str | None, sha: str, flight: Flight, job: Job
) -> None:
    if (
        key
        and session.scalar(
            select(IdempotencyKey).where(IdempotencyKey.org_id == org_id, IdempotencyKey.key == key)
        )
        is None
    ):
        session.add(
            IdempotencyKey(org_id=org_id, key=key, sha256=sha, flight_id=flight.id, job_id=job.id)
        )
        session.flush()


def new_job(session: Session, *, flight: Flight, max_attempts: int, dispatch: Dispatch) -> Job:
    """A queued analysis job for ``flight``, sent once the transaction commits."""
    job = Job(
        org_id=flight.org_id,
        flight_id=flight.id,
        max_attempts=max_attempts,
        dispatched_at=utcnow(),
        stage="queued",
    )
    session.add(job)
    flight.status = "queued"
    session.flush()
    after_commit(session, dispatch, job.id)
    return job


def reprocess_aircraft(
    session: Session, *, org_id: str, tail: str, max_attempts: int, dispatch: Dispatch
) -> list[Job]:
    """A new job for each flight of the tail (the current model and algorithm are used)."""
    ac = fleet.get_aircraft(session, org_id=org_id, tail=tail)
    flights = session.scalars(
        select(Flight).where(Flight.aircraft_id == ac.id).order_by(Flight.start_utc)
    )
    return [
        new_job(session, flight=f, max_attempts=max_attempts, dispatch=dispatch) for f in flights
    ]


def get_flight(session: Session, *, org_id: str, flight_id: str) -> Flight:
    flight = session.get(Flight, flight_id)
    if flight is None or flight.org_id != org_id:
        raise NotFound(f"no flight {flight_id!r}")
    return flight


def get_job(session: Session, *, org_id: str, job_id: str) -> Job:
    job = session.get(Job, job_id)
    if job is None or job.org_id != org_id:
        raise NotFound(f"no job {job_id!r}")
    return job


def get_report(session: Session, *, org_id: str, flight_id: str) -> dict[str, Any]:
    flight = get_flight(session, org_id=org_id, flight_id=flight_id)
    row = session.get(FlightReport, flight.id)
    if row is None:
        raise NotFound(f"flight {flight_id!r} has no report yet (status {flight.status})")
    return row.report


def flights_of(
    session: Session, *, aircraft_id: str, limit: int, offset: int
) -> tuple[list[Flight], int]:
    total = session.scalar(
        select(func.count()).select_from(Flight).where(Flight.aircraft_id == aircraft_id)
    )
    rows = session.scalars(
        select(Flight)
        .where(Flight.aircraft_id == aircraft_id)
        .order_by(Flight.start_utc.desc(), Flight.id)
        .limit(limit)
        .offset(offset)
    )
    return list(rows), int(total or 0)
