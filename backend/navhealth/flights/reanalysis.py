"""Re-analysis of a unit's stored flights once its aircraft adopts a new model version
(issue 15.4): one analysis job per flight, the usual fan-out of the runners.

The jobs are queued without being sent (``dispatched_at`` unset): the runner's sweep sends
them, as it does the re-analyses after a calibration. Each job analyses its flight with the
aircraft's current version (:func:`navhealth.fleet.service.choose_model`), and
:func:`navhealth.flights.results.store_results` keeps what the replaced analysis said under the
old model (``previous_analysis``), from which the dashboard says what the change did.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy import or_, select
from sqlalchemy.orm import Session

from .models import Flight, Job

#: an analysis job still to finish
ACTIVE = ("queued", "running")


def reanalyse_unit(
    session: Session,
    *,
    org_id: str,
    aircraft_id: str,
    serial: str,
    version_id: str,
    max_attempts: int,
) -> list[str]:
    """Queue a new analysis of every stored flight of unit ``serial`` on the aircraft that is
    not analysed under model version ``version_id`` yet; returns the flight ids, oldest first.

    Left out: flights with an explicit model (the version does not apply to them), flights
    never analysed successfully nor failed (still queued), and flights with an analysis
    queued or running (it will read the current version itself).
    """
    flights = session.scalars(
        select(Flight)
        .where(
            Flight.org_id == org_id,
            Flight.aircraft_id == aircraft_id,
            or_(Flight.imu_serial == serial, Flight.imu_serial.is_(None) & (Flight.tail == serial)),
            Flight.status.in_(("analyzed", "failed")),
            or_(Flight.model_version_id.is_(None), Flight.model_version_id != version_id),
        )
        .order_by(Flight.start_utc, Flight.id)
    ).all()
    # JSON None may be stored as JSON null, not SQL NULL: tested here, not in the query
    return queue_unsent(session, [f for f in flights if f.explicit_model is None], max_attempts)


def queue_unsent(session: Session, flights: Sequence[Flight], max_attempts: int) -> list[str]:
    """A queued analysis job for each of ``flights`` that has none queued or running, left for
    the runner's sweep to send (``dispatched_at`` unset); returns their ids in order."""
    busy = set(
        session.scalars(
            select(Job.flight_id).where(
                Job.flight_id.in_([f.id for f in flights]), Job.status.in_(ACTIVE)
            )
        )
    )
    out = []
    for flight in flights:
        if flight.id in busy:
            continue
        session.add(
            Job(
                org_id=flight.org_id, flight_id=flight.id, max_attempts=max_attempts, stage="queued"
            )
        )
        flight.status = "queued"
        out.append(flight.id)
    session.flush()
    return out


def reanalyse_adopted(
    session: Session, *, org_id: str, aircraft_id: str, version_id: str, settings: Any
) -> list[str]:
    """After the calibration of a newly adopted version: its unit's stored flights not analysed
    under it yet, when it is still the aircraft's current version (the re-analysis the
    identification left for this moment). Returns the flight ids."""
    from navhealth.fleet.models import SensorModelVersion
    from navhealth.fleet.service import current_model_version

    if not settings.reprocess_on_adoption:
        return []
    version = session.get(SensorModelVersion, version_id)
    current = current_model_version(session, aircraft_id=aircraft_id)
    serial = ((version.provenance or {}) if version is not None else {}).get("unit_serial")
    if version is None or current is None or current.id != version.id or not serial:
        return []
    return reanalyse_unit(
        session, org_id=org_id, aircraft_id=aircraft_id, serial=serial, version_id=version.id,
        max_attempts=settings.max_attempts,
    )  # fmt: skip
