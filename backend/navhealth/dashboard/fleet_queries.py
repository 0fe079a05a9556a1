"""The fleet overview's rows: one per aircraft of an organisation, in bulk queries.

Rows come worst first: by condition (failed, degraded, serviceable, then tails not yet
analysed), then by the hours to the nearest limit of any sensor's prognosis (the aircraft
page's own, :mod:`.sensor_outlook`: the nearer of the F_S and the bias crossings; a tail
without one after those with one), then by tail. ``open_advisories`` counts every advisory of
the tail's flights that nobody has acknowledged or acted on, whichever flight raised it.
"""

from __future__ import annotations

import math
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from navhealth.fleet.models import Aircraft
from navhealth.flights.models import Advisory, AdvisoryAction, Flight, MetricValue

from .outlook_queries import sensor_outlooks
from .query_common import GLYPH_FLIGHTS, STATE_ORDER, iso, maintenance_times
from .sensor_outlook import BIAS_LIMIT_SIGMA
from .sensor_trends import insufficient_flights
from .trends import Prognosis, format_hours, sparkline


def fleet_rows(session: Session, *, org_id: str) -> list[dict[str, Any]]:
    """One row per aircraft of the organisation for the fleet overview, worst first.

    Each row carries ``open_advisories`` (every unacknowledged advisory of the tail) and
    ``due`` (the nearest limit: ``{"hours", "hours_text", "limit", "sensor", "status"}``, or
    None when no sensor's prognosis reaches one).
    """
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
    open_counts = open_advisory_counts(session, org_id=org_id)
    insufficient = insufficient_flights(
        session, Flight.id.in_([f.id for f in latest.values() if f is not None])
    )
    maint = maintenance_times(session, ids)
    due = nearest_limits(session, flights=by_ac, events=maint)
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
                "insufficient": lat is not None and lat.id in insufficient,
                "flights": len(fl),
                "pending": sum(1 for f in fl if f.status in ("queued", "running")),
                "last_flight": last.id if last else None,
                "last_flight_name": last.flight_id if last else None,
                "last_flight_utc": iso(last.start_utc) if last else None,
                "open_advisories": open_counts.get(a.id, 0),
                "due": due.get(a.id),
                "hours_since_maintenance": hours,
                "maintenance_recorded": since is not None,
                "glyph": sparkline(glyph_vals),
                "glyph_last": glyph_vals[-1] if glyph_vals else None,
            }
        )
    rows.sort(key=_worst_first)
    return rows


def _worst_first(row: dict[str, Any]) -> tuple[int, float, str]:
    due = row["due"]
    return (-row["condition_rank"], due["hours"] if due else math.inf, row["tail"])


def open_advisory_counts(session: Session, *, org_id: str) -> dict[str, int]:
    """Aircraft id -> advisories of its flights with no acknowledgement or action yet."""
    # NOT IN over a NULL would match nothing: actions without an advisory are left out
    acted = select(AdvisoryAction.advisory_id).where(AdvisoryAction.advisory_id.is_not(None))
    return dict(
        session.execute(
            select(Flight.aircraft_id, func.count())
            .select_from(Advisory)
            .join(Flight, Flight.id == Advisory.flight_id)
            .where(Flight.org_id == org_id, Advisory.id.not_in(acted))
            .group_by(Flight.aircraft_id)
        ).all()
    )


def nearest_limits(
    session: Session,
    *,
    flights: dict[str, list[Any]],
    events: dict[str, list[dict]],
) -> dict[str, dict[str, Any]]:
    """Aircraft id -> the sensor prognosis nearest to a limit (see :func:`fleet_rows`).

    The same prognosis as the aircraft page's (:mod:`.sensor_outlook`): per sensor, the nearer
    crossing of F_S max against its tolerances and of the estimated bias against the model's
    bias limit, over the current IMU's flights, the flights another sensor explains left out.
    """
    out: dict[str, dict[str, Any]] = {}
    for (ac, sensor), o in sensor_outlooks(session, flights=flights, events=events).items():
        cand = _due(o.chosen.prognosis, sensor, o.chosen.statistic)
        if cand is not None and (ac not in out or cand["hours"] < out[ac]["hours"]):
            out[ac] = cand
    return out


def _due(prog: Prognosis, sensor: str, statistic: str) -> dict[str, Any] | None:
    if prog.status == "to_limit" and prog.hours is not None:
        hours = prog.hours
    elif prog.status == "beyond":
        hours = 0.0
    else:
        return None
    return {
        "hours": hours,
        "hours_text": format_hours(hours),
        "limit": prog.limit_name,
        "sensor": sensor,
        "status": prog.status,
        "statistic": statistic,  #: F_S_max or bias_mean: which trend meets the limit
        "limit_sigma": f"{BIAS_LIMIT_SIGMA:g}",  #: the bias limit's multiple of bias_sigma
    }
