"""What the dashboard's read queries share: Core-level row streaming, flight-hour arithmetic,
maintenance events, and the state order.

The pages need more at once than the REST views (every trend of an aircraft, the fleet's
glyphs), so the queries fetch in bulk: an aircraft page with 200 flights is a handful of
SELECTs.
"""

from __future__ import annotations

from collections.abc import Iterable
from datetime import datetime
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from navhealth.fleet.models import SensorUnit
from navhealth.flights import service as flights_service
from navhealth.flights.models import AdvisoryAction, Flight

STATE_ORDER = {"serviceable": 0, "degraded": 1, "failed": 2}
SENSOR_METRICS = ("F_S_max", "beta_S_max", "identified.tau_s", "identified.sigma", "bias_mean")
CHANNEL_METRICS = ("F_max", "beta_max", "beta_exceed_fraction")
GLYPH_FLIGHTS = 20


def iso(dt: datetime | None) -> str | None:
    return flights_service.iso(dt)


def core_rows(session: Session, stmt: Any) -> Iterable[Any]:
    """The rows of a column SELECT at the Core level, streamed (the bulk queries of the aircraft
    page return thousands of rows: no ORM row loading, and no list of them all kept alive for
    the garbage collector to scan), after flushing what the session holds."""
    session.flush()
    return session.connection().execute(stmt)


def hours_index(flights: list[Any]) -> dict[str, float]:
    """Flight id -> cumulative flight hours before it began (flights in start order)."""
    out, acc = {}, 0.0
    for f in flights:
        out[f.id] = acc
        acc += (f.duration_s or 0.0) / 3600.0
    return out


def hours_at(flights: list[Any], when: datetime) -> float:
    """Cumulative flight hours of the flights that started before ``when``."""
    return sum((f.duration_s or 0.0) / 3600.0 for f in flights if f.start_utc < when)


def maintenance_times(session: Session, aircraft_ids: list[str]) -> dict[str, list[dict]]:
    """Aircraft id -> its maintenance events (actions and engineer-recorded or log unit changes)."""
    out: dict[str, list[dict]] = {a: [] for a in aircraft_ids}
    if not aircraft_ids:
        return out
    rows = session.execute(
        # by the action's own flight and sensor: an action outlives its advisory (issue 16 H3)
        select(
            Flight.aircraft_id,
            AdvisoryAction.created_at,
            AdvisoryAction.sensor,
            AdvisoryAction.note,
        )
        .join(Flight, Flight.id == AdvisoryAction.flight_id)
        .where(Flight.aircraft_id.in_(aircraft_ids), AdvisoryAction.kind == "maintenance")
    ).all()
    for ac, at, sensor, note in rows:
        out[ac].append({"at": at, "kind": "maintenance", "sensor": sensor, "note": note})
    units = session.scalars(
        select(SensorUnit)
        .where(SensorUnit.aircraft_id.in_(aircraft_ids))
        .order_by(SensorUnit.installed_at)
    ).all()
    first: set[tuple[str, str]] = set()
    for u in units:
        key = (u.aircraft_id, u.kind)
        if key not in first:
            first.add(key)
            continue
        out[u.aircraft_id].append(
            {"at": u.installed_at, "kind": "replacement", "unit": u.kind, "serial": u.serial}
        )
    return out
