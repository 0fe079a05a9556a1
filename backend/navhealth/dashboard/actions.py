"""The dashboard's writes on advisories and jobs: acknowledgement, maintenance action (with an
optional unit replacement), and the retry of a failed job."""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

from sqlalchemy.orm import Session

from navhealth.db import utcnow
from navhealth.errors import InvalidInput, NotFound
from navhealth.fleet import service as fleet
from navhealth.fleet.models import Aircraft
from navhealth.flights import service as flights_service
from navhealth.flights.models import Advisory, AdvisoryAction, Flight, Job

#: the words a maintenance action with a new serial adds to its note (stored, in English)
REPLACED_NOTE = "IMU replaced, new serial {serial}"
_REPLACED = re.compile(r"(?:^|; )IMU replaced, new serial (?P<serial>.+)$")


def split_note(note: str | None, t: Callable[..., str]) -> tuple[str, str]:
    """An action's note as (what the engineer typed, the dashboard's own words in the page's
    language): the replacement sentence :func:`record_action` appends is translated."""
    if not note:
        return "", ""
    m = _REPLACED.search(note)
    if m is None:
        return note, ""
    return note[: m.start()], t("imu_replaced", serial=m["serial"])


def retry_job(
    session: Session, *, org_id: str, job_id: str, max_attempts: int, dispatch: Any
) -> Job:
    """A new analysis job for the flight of a failed job (admins)."""
    job = flights_service.get_job(session, org_id=org_id, job_id=job_id)
    if job.status != "failed":
        raise InvalidInput(f"job {job_id} is {job.status}; only failed jobs are retried")
    flight = session.get_one(Flight, job.flight_id)
    return flights_service.new_job(
        session, flight=flight, max_attempts=max_attempts, dispatch=dispatch
    )


def record_action(
    session: Session,
    *,
    org_id: str,
    user_id: str,
    advisory_id: str,
    kind: str,
    note: str | None,
    new_serial: str | None = None,
) -> AdvisoryAction:
    """Acknowledge an advisory, or record a maintenance action on it.

    A maintenance action with ``new_serial`` records the IMU replacement (an engineer-sourced
    unit from now on), which starts a new trend segment for that aircraft's sensors.
    """
    if kind not in ("acknowledge", "maintenance"):
        raise InvalidInput("kind must be 'acknowledge' or 'maintenance'")
    adv = session.get(Advisory, advisory_id)
    flight = session.get(Flight, adv.flight_id) if adv else None
    if adv is None or flight is None or flight.org_id != org_id:
        raise NotFound(f"no advisory {advisory_id!r}")
    text = (note or "").strip() or None
    if kind == "maintenance" and new_serial and new_serial.strip():
        ac = session.get_one(Aircraft, flight.aircraft_id)
        fleet.record_unit(
            session,
            aircraft=ac,
            kind="imu",
            serial=new_serial.strip(),
            at=utcnow(),
            source="engineer",
            user_id=user_id,
        )
        text = f"{text + '; ' if text else ''}{REPLACED_NOTE.format(serial=new_serial.strip())}"
    act = AdvisoryAction(advisory_id=adv.id, user_id=user_id, kind=kind, note=text)
    session.add(act)
    session.flush()
    return act
