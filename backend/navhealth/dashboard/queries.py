"""Read queries and the few writes of the dashboard pages (bulk, one organisation at a time).

The pages need more at once than the REST views (every trend of an aircraft, the fleet's
glyphs), so these queries fetch in bulk: an aircraft page with 200 flights is a handful of
SELECTs. Writes: advisory actions (with an optional unit replacement), job retry, and the
upload history of rejected files (a JSON-lines file per organisation under the data dir:
accepted uploads are the flights themselves).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable
from datetime import datetime
from pathlib import Path
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from navhealth.db import utcnow
from navhealth.errors import InvalidInput, NotFound
from navhealth.fleet import service as fleet
from navhealth.fleet.models import (
    Aircraft,
    PooledIdentification,
    SensorModelVersion,
    SensorUnit,
)
from navhealth.flights import service as flights_service
from navhealth.flights.models import (
    Advisory,
    AdvisoryAction,
    Flight,
    FlightReport,
    FlightSeries,
    IdentifiedParameter,
    Job,
    MetricValue,
)
from navhealth.sensor_model import SENSORS

from .trends import Prognosis, prognosis, segment_start, sparkline

STATE_ORDER = {"serviceable": 0, "degraded": 1, "failed": 2}
SENSOR_METRICS = ("F_S_max", "beta_S_max", "identified.tau_s", "identified.sigma", "bias_mean")
CHANNEL_METRICS = ("F_max", "beta_max", "beta_exceed_fraction")
GLYPH_FLIGHTS = 20


def _iso(dt: datetime | None) -> str | None:
    return flights_service.iso(dt)


def _rows(session: Session, stmt: Any) -> Iterable[Any]:
    """The rows of a column SELECT at the Core level, streamed (the bulk queries of the aircraft
    page return thousands of rows: no ORM row loading, and no list of them all kept alive for
    the garbage collector to scan), after flushing what the session holds."""
    session.flush()
    return session.connection().execute(stmt)


def _hours_index(flights: list[Any]) -> dict[str, float]:
    """Flight id -> cumulative flight hours before it began (flights in start order)."""
    out, acc = {}, 0.0
    for f in flights:
        out[f.id] = acc
        acc += (f.duration_s or 0.0) / 3600.0
    return out


def _hours_at(flights: list[Any], when: datetime) -> float:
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
                "last_flight_utc": _iso(last.start_utc) if last else None,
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
    # NOT IN over a NULL would match nothing: actions without an advisory are left out
    acted = select(AdvisoryAction.advisory_id).where(AdvisoryAction.advisory_id.is_not(None))
    return dict(
        session.execute(
            select(Advisory.flight_id, func.count())
            .where(Advisory.flight_id.in_(flight_ids), Advisory.id.not_in(acted))
            .group_by(Advisory.flight_id)
        ).all()
    )


def _latest_report(session: Session, aircraft_id: str) -> dict[str, Any] | None:
    return session.scalar(
        select(FlightReport.report)
        .join(Flight, Flight.id == FlightReport.flight_id)
        .where(Flight.aircraft_id == aircraft_id)
        .order_by(Flight.start_utc.desc())
        .limit(1)
    )


def sensor_limits(report: dict[str, Any] | None, sensor: str) -> list[tuple[str, float]]:
    """The F_S tolerances ``[("degraded", x), ("failed", y)]`` of ``sensor`` in ``report``."""
    if not report:
        return []
    tol = ((report.get("sensors") or {}).get(sensor) or {}).get("tolerances") or {}
    out = []
    for name in ("degraded", "failed"):
        v = tol.get(f"F_S_{name}")
        if isinstance(v, int | float):
            out.append((name, float(v)))
    return out


def channel_limits(report: dict[str, Any] | None, channel: str) -> dict[str, float]:
    if not report:
        return {}
    tol = ((report.get("channels") or {}).get(channel) or {}).get("tolerances") or {}
    glob = report.get("tolerances") or {}
    out = {}
    for key in ("gamma2", "eta2_N", "beta_gross"):
        v = tol.get(key, glob.get(key))
        if isinstance(v, int | float):
            out[key] = float(v)
    return out


def aircraft_view(session: Session, *, aircraft: Aircraft) -> dict[str, Any]:
    """Everything the aircraft page shows, in a few bulk queries."""
    flights = list(
        _rows(
            session,
            select(
                Flight.id,
                Flight.flight_id,
                Flight.start_utc,
                Flight.duration_s,
                Flight.status,
                Flight.condition,
                Flight.imu_serial,
            )
            .where(Flight.aircraft_id == aircraft.id)
            .order_by(Flight.start_utc, Flight.id),
        )
    )
    hours = _hours_index(flights)
    dur_h = {f.id: (f.duration_s or 0.0) / 3600.0 for f in flights}
    total_hours = sum((f.duration_s or 0.0) for f in flights) / 3600.0
    # flight id -> (name, flight hours before it) once, not once per stored metric value
    info = {f.id: (f.flight_id, round(hours[f.id], 4)) for f in flights}
    from navhealth.flights.models import FlightResult

    states = {
        (fid, name): state
        for fid, name, state in _rows(
            session,
            select(FlightResult.flight_id, FlightResult.name, FlightResult.state)
            .join(Flight, Flight.id == FlightResult.flight_id)
            .where(Flight.aircraft_id == aircraft.id),
        )
    }
    series: dict[tuple[str, str], list[dict[str, Any]]] = {}
    rows = _rows(
        session,
        select(MetricValue.flight_id, MetricValue.subject, MetricValue.metric, MetricValue.value)
        .where(
            MetricValue.aircraft_id == aircraft.id,
            MetricValue.metric.in_(SENSOR_METRICS + CHANNEL_METRICS),
        )
        .order_by(MetricValue.start_utc, MetricValue.flight_id),
    )
    state_of = states.get
    for fid, subject, metric, value in rows:
        key = (subject, metric)
        pts = series.get(key)
        if pts is None:
            pts = series[key] = []
        name, h = info.get(fid) or (fid, 0.0)
        pts.append(
            {
                "flight": fid,
                "flight_id": name,
                "flight_hours": h,
                "value": value,
                "state": state_of((fid, subject)),
            }
        )
    tau_series = [
        (s, series[(s, "identified.tau_s")]) for s in SENSORS if (s, "identified.tau_s") in series
    ]
    if tau_series:
        cis = {
            (fid, sensor): (lo, hi)
            for fid, sensor, lo, hi in _rows(
                session,
                select(
                    IdentifiedParameter.flight_id,
                    IdentifiedParameter.sensor,
                    IdentifiedParameter.tau_ci_lo_s,
                    IdentifiedParameter.tau_ci_hi_s,
                )
                .join(Flight, Flight.id == IdentifiedParameter.flight_id)
                .where(Flight.aircraft_id == aircraft.id),
            )
        }
        for s, pts in tau_series:
            for p in pts:
                p["lo"], p["hi"] = cis.get((p["flight"], s), (None, None))
    report = _latest_report(session, aircraft.id)
    model = _current_model(session, aircraft, report)
    events = maintenance_times(session, [aircraft.id])[aircraft.id]
    markers_imu, markers_gnss, maint_by_sensor = [], [], {}
    for e in events:
        h = round(_hours_at(flights, e["at"]), 4)
        if e["kind"] == "replacement":
            m = {"hours": h, "kind": "replacement", "label": f"{e['unit']} {e['serial']}"}
            (markers_imu if e["unit"] == "imu" else markers_gnss).append(m)
        else:
            m = {"hours": h, "kind": "maintenance", "label": "maintenance"}
            maint_by_sensor.setdefault(e["sensor"], []).append(m)
    sensors = []
    for s in SENSORS:
        kind, ax = s.split("_")
        axis = (model.get(kind) or {}).get(ax) or {}
        marks = markers_imu + maint_by_sensor.get(s, []) + maint_by_sensor.get(None, [])
        fs = series.get((s, "F_S_max"), [])
        start = segment_start([p["flight_hours"] for p in fs], [m["hours"] for m in markers_imu])
        limits = sensor_limits(report, s)
        top = max((v for _, v in limits), default=math.inf)
        # a serviceable flight beyond the limits was explained by another sensor (affected_by):
        # it is not this sensor's trend
        seg = [
            p
            for p in fs[start:]
            if not (p["state"] == "serviceable" and (p["value"] or 0.0) >= top)
        ]
        prog = prognosis(
            [p["flight_hours"] + dur_h.get(p["flight"], 0.0) for p in seg],
            [p["value"] for p in seg],
            limits,
        )
        sensors.append(
            {
                "sensor": s,
                "state": fs[-1]["state"] if fs else None,
                "limits": limits,
                "bias_sigma": axis.get("bias_sigma"),
                "tau_s": axis.get("tau_s"),
                "series": {m: series.get((s, m), []) for m in SENSOR_METRICS},
                "markers": marks,
                "prognosis": prog,
                "segment_flights": len(seg),
            }
        )
    channels = []
    for c in sorted({subj for subj, _ in series} - set(SENSORS)):
        channels.append(
            {
                "channel": c,
                "limits": channel_limits(report, c),
                "series": {m: series.get((c, m), []) for m in CHANNEL_METRICS},
                "state": (series.get((c, "F_max")) or [{}])[-1].get("state"),
                "markers": markers_gnss,
            }
        )
    return {
        "flights": [
            {
                "id": f.id,
                "flight_id": f.flight_id,
                "start_utc": _iso(f.start_utc),
                "duration_min": (f.duration_s or 0.0) / 60.0,
                "status": f.status,
                "condition": f.condition,
                "imu_serial": f.imu_serial,
            }
            for f in reversed(flights)
        ],
        "total_hours": total_hours,
        "sensors": sensors,
        "channels": channels,
        "advisories": advisories_of(session, aircraft=aircraft),
        "versions": model_versions(session, aircraft=aircraft),
        "pooled": pooled_of(session, aircraft=aircraft),
        "units": [
            {
                "kind": u.kind,
                "serial": u.serial,
                "installed_at": _iso(u.installed_at),
                "removed_at": _iso(u.removed_at),
                "source": u.source,
            }
            for u in fleet.units(session, aircraft=aircraft)
        ],
    }


def _current_model(
    session: Session, aircraft: Aircraft, report: dict[str, Any] | None
) -> dict[str, Any]:
    v = fleet.current_model_version(session, aircraft_id=aircraft.id)
    if v is not None:
        return v.model
    return (report or {}).get("model_used") or {}


def advisories_of(session: Session, *, aircraft: Aircraft, limit: int = 50) -> list[dict]:
    """The aircraft's advisories, newest flight first, with their actions."""
    rows = session.execute(
        select(Advisory, Flight.flight_id, Flight.start_utc)
        .join(Flight, Flight.id == Advisory.flight_id)
        .where(Flight.aircraft_id == aircraft.id)
        .order_by(Flight.start_utc.desc(), Advisory.created_at)
        .limit(limit)
    ).all()
    ids = [a.id for a, _, _ in rows]
    actions: dict[str, list[dict]] = {}
    if ids:
        from navhealth.accounts.models import User

        for act, username in session.execute(
            select(AdvisoryAction, User.username)
            .outerjoin(User, User.id == AdvisoryAction.user_id)
            .where(AdvisoryAction.advisory_id.in_(ids))
            .order_by(AdvisoryAction.created_at)
        ):
            actions.setdefault(act.advisory_id, []).append(
                {
                    "kind": act.kind,
                    "note": act.note,
                    "user": username,
                    "at": _iso(act.created_at),
                }
            )
    return [
        {
            "id": a.id,
            "flight": a.flight_id,
            "flight_id": name,
            "start_utc": _iso(start),
            "sensor": a.sensor,
            "severity": a.severity,
            "state": (a.data or {}).get("state"),
            "text": a.text,
            "actions": actions.get(a.id, []),
            "open": not actions.get(a.id),
        }
        for a, name, start in rows
    ]


def model_versions(session: Session, *, aircraft: Aircraft) -> list[dict[str, Any]]:
    out = []
    for v in session.scalars(
        select(SensorModelVersion)
        .where(SensorModelVersion.aircraft_id == aircraft.id)
        .order_by(SensorModelVersion.version.desc())
    ):
        prov = v.provenance or {}
        out.append(
            {
                "version": v.version,
                "source": v.source,
                "created_at": _iso(v.created_at),
                "adopted": prov.get("adopted") or [],
                "n_flights": len(prov.get("flights") or []),
                "unit_serial": prov.get("unit_serial"),
                "flight": v.created_from_flight_id,
            }
        )
    return out


def pooled_of(session: Session, *, aircraft: Aircraft) -> list[dict[str, Any]]:
    return [
        {
            "sensor": p.sensor,
            "unit_serial": p.unit_serial,
            "n_flights": p.n_flights,
            "tau_s": p.tau_s,
            "sigma": p.sigma,
            "tau_ci_s": [p.tau_ci_lo_s, p.tau_ci_hi_s],
            "updated_at": _iso(p.updated_at),
        }
        for p in session.scalars(
            select(PooledIdentification)
            .where(PooledIdentification.aircraft_id == aircraft.id)
            .order_by(PooledIdentification.unit_serial, PooledIdentification.sensor)
        )
    ]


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
                "stats": {
                    "β_S max": e.get("beta_S_max"),
                    "F_S max": e.get("F_S_max"),
                    "first violation [s]": e.get("first_violation_s"),
                    "onset (estimate) [s]": e.get("onset_s"),
                },
                "tolerances": e.get("tolerances") or {},
                "evidence": e.get("evidence") or [],
                "affected_by": e.get("affected_by"),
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
                    "β max": e.get("beta_max"),
                    "F max": e.get("F_max"),
                    "β exceed fraction": e.get("beta_exceed_fraction"),
                },
                "tolerances": {
                    k: v
                    for k, v in (e.get("tolerances") or {}).items()
                    if isinstance(v, int | float)
                },
                "evidence": [],
                "affected_by": None,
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
            "created_at": _iso(j.created_at),
            "finished_at": _iso(j.finished_at),
            "duration_s": j.duration_s,
        }
        for j, name, tail in rows
    ]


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
        text = f"{text + '; ' if text else ''}IMU replaced, new serial {new_serial.strip()}"
    act = AdvisoryAction(advisory_id=adv.id, user_id=user_id, kind=kind, note=text)
    session.add(act)
    session.flush()
    return act


# --- upload history ----------------------------------------------------------------------------


def _history_file(data_dir: Path | str, org_id: str) -> Path:
    return Path(data_dir) / "uploads" / f"rejected-{org_id}.jsonl"


def record_rejection(
    data_dir: Path | str,
    *,
    org_id: str,
    username: str,
    filename: str,
    size: int | None,
    status: int,
    detail: str,
    problems: Iterable[Any] = (),
) -> None:
    """Append a rejected upload to the organisation's history (one JSON line, O_APPEND)."""
    path = _history_file(data_dir, org_id)
    path.parent.mkdir(parents=True, exist_ok=True)
    line = json.dumps(
        {
            "at": _iso(utcnow()),
            "user": username,
            "file": filename[:200],
            "size": size,
            "status": status,
            "detail": detail[:500],
            "problems": list(problems)[:50],
        },
        ensure_ascii=False,
    )
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o640)
    with os.fdopen(fd, "a", encoding="utf-8") as f:
        f.write(line + "\n")


def upload_history(
    session: Session, *, org_id: str, data_dir: Path | str, limit: int = 100
) -> list[dict[str, Any]]:
    """Accepted uploads (flights) and rejected ones (with reasons), newest first."""
    from navhealth.accounts.models import ApiKey, User

    who = dict(session.execute(select(User.id, User.username).where(User.org_id == org_id)).all())
    who.update(session.execute(select(ApiKey.id, ApiKey.name).where(ApiKey.org_id == org_id)).all())
    out: list[dict[str, Any]] = []
    for f in session.scalars(
        select(Flight)
        .where(Flight.org_id == org_id)
        .order_by(Flight.created_at.desc())
        .limit(limit)
    ):
        out.append(
            {
                "at": _iso(f.created_at),
                "user": who.get(f.uploaded_by or "", f.uploaded_by),
                "file": f"{f.tail} {f.flight_id}",
                "outcome": "accepted",
                "flight": f.id,
                "status": f.status,
                "detail": f.format,
                "problems": [],
            }
        )
    path = _history_file(data_dir, org_id)
    if path.is_file():
        lines = path.read_text(encoding="utf-8").splitlines()[-limit:]
        for ln in lines:
            try:
                r = json.loads(ln)
            except json.JSONDecodeError:
                continue
            out.append({**r, "outcome": "rejected", "flight": None})
    out.sort(key=lambda r: r.get("at") or "", reverse=True)
    return out[:limit]


def prognosis_text(p: Prognosis, t: Any, state_name: Any) -> str:
    """The prognosis sentence in the page's language."""
    if p.status == "to_limit" and p.hours is not None:
        limit = state_name(p.limit_name)
        if p.hours_hi is None or p.hours_hi == float("inf"):
            return t("to_limit_open", h=_fmt_h(p.hours), limit=limit)
        return t(
            "to_limit",
            h=_fmt_h(p.hours),
            limit=limit,
            lo=_fmt_h(p.hours_lo or 0.0),
            hi=_fmt_h(p.hours_hi),
        )
    if p.status == "beyond":
        return t("beyond_limit", limit=state_name(p.limit_name))
    if p.status == "too_few":
        return t("too_few")
    return t("no_trend")


def _fmt_h(h: float) -> str:
    return f"{h:.0f}" if h >= 10 else f"{h:.1f}"
