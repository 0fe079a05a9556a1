"""The fleet overview's rows: one per aircraft of an organisation, in bulk queries."""

from __future__ import annotations

from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from navhealth.fleet.models import Aircraft
from navhealth.flights.models import Advisory, AdvisoryAction, Flight, MetricValue

from .query_common import GLYPH_FLIGHTS, STATE_ORDER, iso, maintenance_times
from .trends import sparkline


def fleet_rows(session: Session, *, org_id: str) -> list[dict[str, Any]]:
    """One row per aircraft of the organisation for the fleet overview."""
    aircraft = session.scalars(
        select(Aircraft).where(Aircraft.org_id == org_id).order_by(Aircraft.tail)
    ).all()
    ids = [a.id for a in aircraft]
    flights = session.execute(
        select(
            Flight.id,
            Flight.aircraft_id,
            Flight.flight_id,
            Flight.start_utc,
            Flight.duration_s,
            Flight.status,
            Flight.condition,
        )
        .where(Flight.org_id == org_id)
        .order_by(Flight.start_utc, Flight.id)
    ).all()
    by_ac: dict[str, list[Any]] = {a: [] for a in ids}
    for f in flights:
        by_ac.setdefault(f.aircraft_id, []).append(f)
    worst = dict(
        session.execute(
            select(MetricValue.flight_id, func.max(MetricValue.value))
            .where(MetricValue.aircraft_id.in_(ids), MetricValue.metric == "F_S_max")
            .group_by(MetricValue.flight_id)
        ).all()
    )
    latest = {}
    for ac, fl in by_ac.items():
        done = [f for f in fl if f.status == "analyzed"]
        latest[ac] = done[-1] if done else None
    open_counts = open_advisory_counts(session, [f.id for f in latest.values() if f is not None])
    maint = maintenance_times(session, ids)
    rows = []
    for a in aircraft:
        fl = by_ac.get(a.id, [])
        last = fl[-1] if fl else None
        lat = latest.get(a.id)
        events = maint.get(a.id, [])
        since = max((e["at"] for e in events), default=None)
        hours = sum(
            (f.duration_s or 0.0) / 3600.0 for f in fl if since is None or f.start_utc >= since
        )
        glyph_vals = [worst.get(f.id) for f in fl if f.status == "analyzed"][-GLYPH_FLIGHTS:]
        rows.append(
            {
                "tail": a.tail,
                "aircraft_type": a.aircraft_type or "",
                "condition": lat.condition if lat else None,
                "condition_rank": STATE_ORDER.get(lat.condition if lat else "", -1),
                "flights": len(fl),
                "pending": sum(1 for f in fl if f.status in ("queued", "running")),
                "last_flight": last.id if last else None,
                "last_flight_name": last.flight_id if last else None,
                "last_flight_utc": iso(last.start_utc) if last else None,
                "open_advisories": open_counts.get(lat.id, 0) if lat else 0,
                "hours_since_maintenance": hours,
                "maintenance_recorded": since is not None,
                "glyph": sparkline(glyph_vals),
                "glyph_last": glyph_vals[-1] if glyph_vals else None,
            }
        )
    return rows


def open_advisory_counts(session: Session, flight_ids: list[str]) -> dict[str, int]:
    """Flight id -> advisories with no acknowledgement or maintenance action yet."""
    if not flight_ids:
        return {}
    acted = select(AdvisoryAction.advisory_id)
    return dict(
        session.execute(
            select(Advisory.flight_id, func.count())
            .where(Advisory.flight_id.in_(flight_ids), Advisory.id.not_in(acted))
            .group_by(Advisory.flight_id)
        ).all()
    )
