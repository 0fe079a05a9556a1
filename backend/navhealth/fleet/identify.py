"""Likelihood identification of one unit serial: its jobs, its flights' stored curves, adoption.

The pooling, refinement and adoption are :func:`navhealth.identification.unit_model.
identify_unit_model`, the code ``navhealth identify`` runs; this module feeds it from the
database. Every curve it needs is looked up in ``tau_curve_sets`` by (flight, model hash,
request); when some are missing the lookup raises :class:`CurvesMissing` with one task spec
per flight, the runner computes and stores them (:mod:`navhealth.fleet.identify_tasks`) and
the job's next step replays the same deterministic loop from the stored curves and goes on.
So a pass that loses a worker resumes from the curves already stored.

Functions take the session first and flush, never commit.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from sqlalchemy import or_, select
from sqlalchemy.orm import Session

from navhealth.db import after_commit, utcnow
from navhealth.errors import NotFound
from navhealth.flights.models import Flight, FlightReport
from navhealth.identification.likelihood import LIKELIHOOD_METHOD
from navhealth.sensor_model import SENSORS, SensorModel, default_model, parse_model

from .models import Aircraft, IdentificationJob, PooledIdentification, TauCurveSet

#: top-level model keys the filter does not read: left out of the curves' model hash
NON_FILTER_KEYS = ("name", "identified", "provenance", "tolerances", "schema")
GRID = "grid"
ACTIVE = ("queued", "running")


def filter_model_hash(model: SensorModel) -> str:
    """Hash of what the filter uses of ``model`` (a tuned copy with the same taus hashes alike).

    The likelihood method's version is part of it, so curves stored by an earlier method
    (``likelihood.LIKELIHOOD_METHOD``) are recomputed, never pooled with today's.
    """
    data = {k: v for k, v in model.to_dict().items() if k not in NON_FILTER_KEYS}
    data["likelihood_method"] = LIKELIHOOD_METHOD
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def request_key(extra: Mapping[str, list[float]] | None) -> str:
    """``grid`` for the coarse grid, else a key of the refinement's tau values (exact floats)."""
    if extra is None:
        return GRID
    text = json.dumps({s: [float(v) for v in t] for s, t in sorted(extra.items())})
    return "refine:" + hashlib.sha256(text.encode()).hexdigest()[:40]


@dataclass(frozen=True)
class UnitFlights:
    """A serial's analysed flights split by health, oldest first, and the prior to pool under."""

    healthy: list[Flight]
    excluded: list[Flight]
    prior: SensorModel

    @property
    def hours(self) -> float:
        return sum(f.duration_s for f in self.healthy) / 3600.0


def _serial_filter(org_id: str, serial: str) -> Any:
    return (Flight.org_id == org_id) & or_(
        Flight.imu_serial == serial, Flight.imu_serial.is_(None) & (Flight.tail == serial)
    )


def unit_flights(session: Session, *, org_id: str, serial: str) -> UnitFlights:
    """Healthy (no unit failed in the latest analysis) and excluded analysed flights.

    The prior is the model the latest healthy flight was analysed under (the model the service
    judges the unit with now); every healthy flight is pooled under it.
    """
    rows = session.execute(
        select(
            Flight, FlightReport.report[("summary", "failed")], FlightReport.report["model_used"]
        )
        .join(FlightReport, FlightReport.flight_id == Flight.id)
        .where(_serial_filter(org_id, serial), Flight.status == "analyzed")
        .order_by(Flight.start_utc, Flight.id)
    ).all()
    healthy, excluded, prior = [], [], None
    for flight, failed, model in rows:
        if failed:
            excluded.append(flight)
            continue
        healthy.append(flight)
        if model:
            prior = model
    return UnitFlights(
        healthy,
        excluded,
        parse_model(prior, where="model_used") if prior else default_model(),
    )


def serial_aircraft(session: Session, *, org_id: str, serial: str) -> Aircraft:
    """The aircraft of the serial's latest flight; 404 for a serial the organisation lacks."""
    flight = session.scalar(
        select(Flight).where(_serial_filter(org_id, serial)).order_by(Flight.start_utc.desc())
    )
    if flight is None:
        raise NotFound(f"no unit {serial!r}")
    return session.get_one(Aircraft, flight.aircraft_id)


def create_job(
    session: Session,
    *,
    org_id: str,
    serial: str,
    trigger: str,
    max_attempts: int,
    created_by: str | None = None,
    dispatch: Callable[[str], None] | None = None,
) -> IdentificationJob:
    """A queued identification of ``serial``, or the one already queued or running.

    ``dispatch(job_id)`` runs after the commit; without it the sweeper sends the job.
    """
    aircraft = serial_aircraft(session, org_id=org_id, serial=serial)
    active = session.scalar(
        select(IdentificationJob).where(
            IdentificationJob.org_id == org_id,
            IdentificationJob.unit_serial == serial,
            IdentificationJob.status.in_(ACTIVE),
        )
    )
    if active is not None:
        return active
    unit = unit_flights(session, org_id=org_id, serial=serial)
    job = IdentificationJob(
        org_id=org_id,
        aircraft_id=aircraft.id,
        unit_serial=serial,
        trigger=trigger,
        status="queued",
        stage="queued",
        n_flights=len(unit.healthy),
        flight_hours=unit.hours,
        max_attempts=max_attempts,
        created_by=created_by,
        dispatched_at=utcnow() if dispatch else None,
    )
    session.add(job)
    session.flush()
    if dispatch is not None:
        after_commit(session, dispatch, job.id)
    return job


def queue_after_flight(
    session: Session, *, flight: Flight, after_hours: float, max_attempts: int = 3
) -> str | None:
    """Queue an identification of the flight's serial once it has ``after_hours`` new healthy
    flight-hours since its last identification job (``NAVHEALTH_IDENTIFY_AFTER_HOURS``).

    Returns the new job's id or None. The sweeper sends it (the analysis worker has no runner).
    """
    if after_hours <= 0:
        return None
    serial = flight.imu_serial or flight.tail
    last = session.scalar(
        select(IdentificationJob)
        .where(
            IdentificationJob.org_id == flight.org_id,
            IdentificationJob.unit_serial == serial,
            IdentificationJob.status != "failed",
        )
        .order_by(IdentificationJob.created_at.desc())
    )
    if last is not None and last.status in ACTIVE:
        return None
    hours = unit_flights(session, org_id=flight.org_id, serial=serial).hours
    if hours - (last.flight_hours if last else 0.0) < after_hours:
        return None
    job = create_job(
        session, org_id=flight.org_id, serial=serial, trigger="hours", max_attempts=max_attempts
    )
    return job.id


def get_job(session: Session, *, org_id: str, job_id: str) -> IdentificationJob:
    job = session.get(IdentificationJob, job_id)
    if job is None or job.org_id != org_id:
        raise NotFound(f"no identification job {job_id!r}")
    return job


def jobs_of(
    session: Session, *, org_id: str, serial: str | None = None, limit: int = 200
) -> list[IdentificationJob]:
    q = select(IdentificationJob).where(IdentificationJob.org_id == org_id)
    if serial is not None:
        q = q.where(IdentificationJob.unit_serial == serial)
    q = q.order_by(IdentificationJob.created_at.desc(), IdentificationJob.id).limit(limit)
    return list(session.scalars(q))


# --- the curves ---------------------------------------------------------------------------------


class CurvesMissing(Exception):
    """Curves a step needs are not stored: ``specs`` are the per-flight tasks to run."""

    def __init__(self, specs: list[dict[str, Any]], label: str) -> None:
        super().__init__(f"{len(specs)} flight(s) to re-filter ({label})")
        self.specs, self.label = specs, label


def stored_curves(session: Session, *, flight_ids: list[str]) -> dict[tuple[str, str, str], dict]:
    """Every stored curve set of the flights by (flight id, model hash, request)."""
    if not flight_ids:
        return {}
    rows = session.execute(
        select(TauCurveSet.flight_id, TauCurveSet.model_hash, TauCurveSet.request,
               TauCurveSet.curves).where(TauCurveSet.flight_id.in_(flight_ids))
    ).all()  # fmt: skip
    return {(f, h, r): c for f, h, r, c in rows}


def curve_spec(
    flight: Flight, model: SensorModel, extra: Mapping[str, list[float]] | None
) -> dict[str, Any]:
    """The JSON message of one per-flight task (flight, model, refinement taus)."""
    return {
        "flight": flight.id,
        "model": model.to_dict(),
        "model_hash": filter_model_hash(model),
        "request": request_key(extra),
        "extra": None if extra is None else {s: [float(v) for v in t] for s, t in extra.items()},
    }


def store_curves(
    session: Session,
    *,
    flight: Flight,
    spec: dict[str, Any],
    curves: dict[str, Any],
    seconds: float,
) -> bool:
    """Store one task's curves unless a twin task did; returns True when stored now."""
    exists = session.scalar(
        select(TauCurveSet.id).where(
            TauCurveSet.flight_id == flight.id,
            TauCurveSet.model_hash == spec["model_hash"],
            TauCurveSet.request == spec["request"],
        )
    )
    if exists is not None:
        return False
    session.add(
        TauCurveSet(
            org_id=flight.org_id,
            flight_id=flight.id,
            unit_serial=flight.imu_serial or flight.tail,
            model_hash=spec["model_hash"],
            request=spec["request"],
            curves=curves,
            seconds=seconds,
        )
    )
    session.flush()
    return True


def store_pooled(
    session: Session,
    *,
    job: IdentificationJob,
    model: SensorModel,
    flight_ids: list[str],
) -> None:
    """The serial's pooled identification per sensor (the tuned model's ``identified``)."""
    for sensor in SENSORS:
        block = (model.identified or {}).get(sensor)
        row = session.scalar(
            select(PooledIdentification).where(
                PooledIdentification.org_id == job.org_id,
                PooledIdentification.unit_serial == job.unit_serial,
                PooledIdentification.sensor == sensor,
            )
        )
        if row is None:
            row = PooledIdentification(
                org_id=job.org_id, unit_serial=job.unit_serial, sensor=sensor, n_flights=0
            )
            session.add(row)
        ci = (block or {}).get("tau_ci_s") or [None, None]
        row.aircraft_id = job.aircraft_id
        row.n_flights = len(flight_ids)
        row.tau_s, row.sigma = (block or {}).get("tau_s"), (block or {}).get("sigma")
        row.tau_ci_lo_s, row.tau_ci_hi_s = ci[0], ci[1]
        row.data = block
        row.flight_ids = list(flight_ids)
        row.updated_at = utcnow()
    session.flush()


def job_rows(session: Session, *, org_id: str, limit: int = 100) -> list[dict[str, Any]]:
    """The organisation's identification jobs as rows of the jobs page, newest first."""
    from navhealth.flights.service import iso

    tails = dict(
        session.execute(select(Aircraft.id, Aircraft.tail).where(Aircraft.org_id == org_id)).all()
    )
    return [
        {
            "id": j.id,
            "tail": tails.get(j.aircraft_id),
            "unit_serial": j.unit_serial,
            "trigger": j.trigger,
            "status": j.status,
            "progress": j.progress or 0.0,
            "stage": j.stage,
            "tasks_done": j.tasks_done,
            "tasks_total": j.tasks_total,
            "attempts": j.attempts,
            "max_attempts": j.max_attempts,
            "error": j.error,
            "adopted": (j.result or {}).get("adopted") or [],
            "created_at": iso(j.created_at),
        }
        for j in jobs_of(session, org_id=org_id, limit=limit)
    ]
