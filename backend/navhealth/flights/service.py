"""Flights service: register uploads, read flights and jobs, store an analysis's results.

Functions take the session first and the rest by keyword; they flush and never commit.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import delete, func, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from navhealth.db import after_commit, new_id, on_rollback, utcnow
from navhealth.errors import Conflict, InvalidFlightLog, InvalidInput, NotFound
from navhealth.fleet import service as fleet
from navhealth.storage import RawStore, TempUpload

from .models import (
    Advisory,
    AdvisoryAction,
    Flight,
    FlightReport,
    FlightResult,
    FlightSeries,
    IdempotencyKey,
    IdentifiedParameter,
    Job,
    MetricValue,
)

log = logging.getLogger(__name__)

STATE_ORDER = {"serviceable": 0, "degraded": 1, "failed": 2}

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
    max_upload_bytes: int | None = None,
    file_name: str | None = None,
) -> UploadOutcome:
    """Validate an uploaded temp file, store it, and record flight + job (one transaction).

    ``file_name`` is the file's own name as the client sent it (kept on the flight for the
    upload history). An empty file is rejected as such (422, ``reason: "empty_file"``), not as
    an unrecognised format. The temp file is always consumed: moved into the store or removed.
    The job is sent with ``dispatch(job_id)`` only after the transaction commits; a rollback
    removes the file if this upload created it. ``max_upload_bytes`` scales the archive
    expansion limits (:func:`navhealth.flightlog.limits.for_upload`).
    """
    from navhealth.flightlog import DEFAULT_LIMITS, FlightLogError, detect_format, read_any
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
        try:
            flight_log = read_any(upload.path, limits=limits, **overrides)
        except FlightLogError as exc:
            raise InvalidFlightLog(
                f"invalid flight log: {len(exc.problems)} problem(s)", problems=exc.to_json()
            ) from None
        m = flight_log.manifest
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
        fmt = detect_format(upload.path) or "unknown"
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
        duration_s=float(flight_log.duration_s),
        sha256=stored.sha256,
        size_bytes=stored.size,
        format=fmt,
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


# --- results -----------------------------------------------------------------------------------


def numeric_fields(entry: dict[str, Any], prefix: str = "") -> dict[str, float | None]:
    """Every numeric field of a report entry by dotted path (``identified.tau_s``).

    Lists and the pooling input ``acf`` are left out; ``None`` values are kept (no estimate).
    """
    out: dict[str, float | None] = {}
    for key, value in entry.items():
        if key == "acf":
            continue
        path = f"{prefix}{key}"
        if isinstance(value, bool):
            continue
        if isinstance(value, int | float):
            out[path] = float(value)
        elif value is None:
            out[path] = None
        elif isinstance(value, dict):
            out.update(numeric_fields(value, path + "."))
    return out


def condition_of(report: dict[str, Any]) -> str | None:
    states = [e.get("state") for e in report.get("sensors", {}).values()]
    states += [e.get("state") for e in report.get("channels", {}).values()]
    known = [s for s in states if s in STATE_ORDER]
    return max(known, key=STATE_ORDER.__getitem__) if known else None


def _actions_to_relink(session: Session, *, flight_id: str) -> list[tuple[str, str | None, Any]]:
    """(action id, sensor, state) of every action on the flight, from its current advisory."""
    rows = session.execute(
        select(
            AdvisoryAction.id, AdvisoryAction.sensor, AdvisoryAction.advisory_data, Advisory.data
        )
        .outerjoin(Advisory, Advisory.id == AdvisoryAction.advisory_id)
        .where(AdvisoryAction.flight_id == flight_id)
    ).all()
    out = []
    for act_id, sensor, snapshot, current in rows:
        state = (current or snapshot or {}).get("state")
        out.append((act_id, sensor, state))
    return out


def _relink_actions(
    session: Session, kept: list[tuple[str, str | None, Any]], advisories: list[Advisory]
) -> None:
    """Point each kept action at the new advisory of its sensor (same state first), or none.

    Explicit UPDATEs: the delete above already set ``advisory_id`` NULL in the database.
    """
    now = utcnow()
    for act_id, sensor, state in kept:
        same_sensor = [a for a in advisories if a.sensor == sensor]
        same_state = [a for a in same_sensor if (a.data or {}).get("state") == state]
        match = (same_state or same_sensor or [None])[0]
        session.execute(
            update(AdvisoryAction)
            .where(AdvisoryAction.id == act_id)
            .values(advisory_id=match.id if match else None, relinked_at=now)
            .execution_options(synchronize_session=False)
        )
    for obj in list(session.identity_map.values()):
        if isinstance(obj, AdvisoryAction):  # loaded actions must not keep their old link
            session.expire(obj)


def _keep_previous(
    session: Session,
    *,
    flight: Flight,
    report: dict[str, Any],
    model_source: str,
    model_version_id: str | None,
) -> None:
    """Put the replaced analysis's ``previous_analysis`` block into ``report`` (see
    :mod:`navhealth.flights.previous`): its summary when the model changes, else the block it
    kept itself."""
    from navhealth.fleet.models import SensorModelVersion

    from . import previous

    old = session.get(FlightReport, flight.id)
    if old is None or not isinstance(old.report, dict):
        return
    old_key = previous.model_key(flight.model_source, flight.model_version_id)
    if old_key != previous.model_key(model_source, model_version_id):
        version = (
            session.get(SensorModelVersion, flight.model_version_id)
            if flight.model_version_id
            else None
        )
        block = previous.summary_of(
            old.report,
            model_source=flight.model_source,
            model_version_id=flight.model_version_id,
            model_version=version.version if version is not None else None,
            analyzed_at=iso(flight.analyzed_at),
            job_id=old.job_id,
        )
    else:
        block = old.report.get("previous_analysis")
    if isinstance(block, dict):
        report["previous_analysis"] = block


def store_results(
    session: Session,
    *,
    flight: Flight,
    job: Job,
    report: dict[str, Any],
    series: tuple[list[str], Any] | None,
    model_source: str,
    model_version_id: str | None,
) -> None:
    """Replace the flight's results with this analysis's (the caller's one transaction)."""
    from navhealth.flights import series as series_mod

    _keep_previous(session, flight=flight, report=report, model_source=model_source,
                   model_version_id=model_version_id)  # fmt: skip
    kept = _actions_to_relink(session, flight_id=flight.id)
    for table in (
        FlightReport,
        FlightResult,
        MetricValue,
        IdentifiedParameter,
        Advisory,  # actions on them are kept (ON DELETE SET NULL) and re-linked below
        FlightSeries,
    ):
        session.execute(delete(table).where(table.flight_id == flight.id))
    session.add(FlightReport(flight_id=flight.id, job_id=job.id, report=report))
    metric_rows = []
    for kind, section in (("channel", "channels"), ("sensor", "sensors")):
        for name, entry in (report.get(section) or {}).items():
            if not isinstance(entry, dict):
                continue
            session.add(
                FlightResult(
                    flight_id=flight.id, kind=kind, name=name, state=entry.get("state"), data=entry
                )
            )
            for metric, value in numeric_fields(entry).items():
                metric_rows.append(
                    {
                        "flight_id": flight.id,
                        "aircraft_id": flight.aircraft_id,
                        "subject": name,
                        "metric": metric,
                        "value": value,
                        "start_utc": flight.start_utc,
                    }
                )
    if metric_rows:
        session.execute(MetricValue.__table__.insert(), metric_rows)
    unit = flight.imu_serial or flight.tail
    for sensor, entry in (report.get("sensors") or {}).items():
        if not isinstance(entry, dict) or ("identified" not in entry and "acf" not in entry):
            continue
        ident = entry.get("identified") if isinstance(entry.get("identified"), dict) else None
        ci = (ident or {}).get("tau_ci_s") or [None, None]
        session.add(
            IdentifiedParameter(
                org_id=flight.org_id,
                flight_id=flight.id,
                unit_serial=unit,
                sensor=sensor,
                tau_s=(ident or {}).get("tau_s"),
                sigma=(ident or {}).get("sigma"),
                tau_ci_lo_s=ci[0],
                tau_ci_hi_s=ci[1],
                identified=ident,
                acf=entry.get("acf"),
            )
        )
    new_advisories = []
    for adv in report.get("advisories") or []:
        row = Advisory(
            id=new_id("adv"),
            flight_id=flight.id,
            sensor=adv.get("sensor"),
            severity=str(adv.get("severity", "info")),
            text=str(adv.get("text", "")),
            data=adv,
        )
        session.add(row)
        new_advisories.append(row)
    session.flush()
    _relink_actions(session, kept, new_advisories)
    if series is not None:
        cols, matrix = series
        session.add(
            FlightSeries(
                flight_id=flight.id,
                encoding=series_mod.ENCODING,
                columns=cols,
                n_rows=int(matrix.shape[0]),
                data=series_mod.encode(matrix),
            )
        )
    versions = report.get("versions") or {}
    flight.status = "analyzed"
    flight.condition = condition_of(report)
    flight.model_source = model_source
    flight.model_version_id = model_version_id
    flight.algorithm_version = versions.get("algorithm")
    flight.navhealth_version = versions.get("navhealth")
    flight.analyzed_at = utcnow()
    session.flush()
