"""The flight page's view (report, decision table, stored series, latest job) and the jobs list."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from navhealth.flights import service as flights_service
from navhealth.flights.models import Flight, FlightReport, FlightSeries, Job

from .point_states import relation_of
from .query_common import iso


def flight_view(session: Session, *, flight: Flight) -> dict[str, Any]:
    """The flight page: report, decision table, stored series, latest job."""
    from navhealth.flights.series import decode

    row = session.get(FlightReport, flight.id)
    report = row.report if row else None
    job = flights_service.latest_job(session, flight_id=flight.id)
    columns = None
    srow = session.get(FlightSeries, flight.id)
    if srow is not None:
        dec = decode(srow.data, srow.columns, srow.n_rows)
        columns = {
            k: [None if v != v else round(float(v), 6) for v in a.tolist()] for k, a in dec.items()
        }
    decisions = []
    for name, e in ((report or {}).get("sensors") or {}).items():
        decisions.append(
            {
                "kind": "sensor",
                "name": name,
                "state": e.get("state"),
                # i18n key -> value
                "stats": {
                    "stat_beta_s_max": e.get("beta_S_max"),
                    "stat_fs_max": e.get("F_S_max"),
                    "stat_first_violation": e.get("first_violation_s"),
                    "stat_onset": e.get("onset_s"),
                },
                "tolerances": e.get("tolerances") or {},
                "evidence": e.get("evidence") or [],
                "affected_by": e.get("affected_by"),
                "relation": relation_of(e.get("affected_by"), e.get("secondary_to")),
                "insufficient": bool(e.get("insufficient_data")),
                "ambiguous": e.get("ambiguous"),
                "identified": e.get("identified"),
                "identified_reason": e.get("identified_reason"),
            }
        )
    for name, e in ((report or {}).get("channels") or {}).items():
        decisions.append(
            {
                "kind": "channel",
                "name": name,
                "state": e.get("state"),
                "stats": {
                    "stat_beta_max": e.get("beta_max"),
                    "stat_f_max": e.get("F_max"),
                    "stat_beta_exceed": e.get("beta_exceed_fraction"),
                },
                "tolerances": {
                    k: v
                    for k, v in (e.get("tolerances") or {}).items()
                    if isinstance(v, int | float)
                },
                "evidence": [],
                "affected_by": None,
                "relation": None,
                "insufficient": bool(e.get("insufficient_data")),
                "ambiguous": None,
                "identified": None,
                "identified_reason": None,
            }
        )
    return {"report": report, "job": job, "columns": columns, "decisions": decisions}


def jobs_rows(session: Session, *, org_id: str, limit: int = 200) -> list[dict[str, Any]]:
    rows = session.execute(
        select(Job, Flight.flight_id, Flight.tail)
        .join(Flight, Flight.id == Job.flight_id)
        .where(Job.org_id == org_id)
        .order_by(Job.created_at.desc(), Job.id)
        .limit(limit)
    ).all()
    return [
        {
            "id": j.id,
            "flight": j.flight_id,
            "flight_id": name,
            "tail": tail,
            "status": j.status,
            "progress": j.progress or 0.0,
            "stage": j.stage,
            "error": j.error,
            "attempts": j.attempts,
            "max_attempts": j.max_attempts,
            "created_at": iso(j.created_at),
            "finished_at": iso(j.finished_at),
            "duration_s": j.duration_s,
        }
        for j, name, tail in rows
    ]
