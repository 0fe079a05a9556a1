"""Everything the aircraft page shows: trends per sensor and channel, prognosis, advisories,
sensor-model versions, pooled identifications and installed units."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from navhealth.diagnostics.prognosis import MIN_POINTS
from navhealth.fleet import model_marks
from navhealth.fleet import service as fleet
from navhealth.fleet.model_effect import model_effects
from navhealth.fleet.model_marks import point_model
from navhealth.fleet.models import Aircraft, PooledIdentification, SensorModelVersion
from navhealth.flights.models import (
    Advisory,
    AdvisoryAction,
    Flight,
    FlightReport,
    IdentifiedParameter,
    MetricValue,
)
from navhealth.sensor_model import SENSORS

from .outlook_queries import current_models
from .query_common import (
    CHANNEL_METRICS,
    SENSOR_METRICS,
    core_rows,
    hours_at,
    hours_index,
    iso,
    maintenance_times,
)
from .sensor_outlook import BIAS_LIMIT_NAME, BIAS_LIMIT_SIGMA, sensor_outlook
from .sensor_trends import (
    TOLERANCE_METRICS,
    flight_verdicts,
    insufficient_flights,
    mark_sensor_points,
)
from .trends import Prognosis, format_hours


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
        core_rows(
            session,
            select(
                Flight.id,
                Flight.flight_id,
                Flight.start_utc,
                Flight.duration_s,
                Flight.status,
                Flight.condition,
                Flight.imu_serial,
                Flight.model_version_id,
                Flight.model_source,
            )
            .where(Flight.aircraft_id == aircraft.id)
            .order_by(Flight.start_utc, Flight.id),
        )
    )
    hours = hours_index(flights)
    dur_h = {f.id: (f.duration_s or 0.0) / 3600.0 for f in flights}
    total_hours = sum((f.duration_s or 0.0) for f in flights) / 3600.0
    # flight id -> (name, flight hours before it) once, not once per stored metric value
    info = {f.id: (f.flight_id, round(hours[f.id], 4)) for f in flights}
    numbers = model_marks.version_numbers(session, aircraft_id=aircraft.id)
    # the sensor model each flight was analysed under, shared by all its points (issue 15.4)
    models = {f.id: point_model(f.model_version_id, f.model_source, numbers) for f in flights}
    verdicts = flight_verdicts(session, Flight.aircraft_id == aircraft.id)
    series: dict[tuple[str, str], list[dict[str, Any]]] = {}
    tolerances: dict[tuple[str, str], dict[str, float | None]] = {}
    rows = core_rows(
        session,
        select(MetricValue.flight_id, MetricValue.subject, MetricValue.metric, MetricValue.value)
        .where(
            MetricValue.aircraft_id == aircraft.id,
            MetricValue.metric.in_(SENSOR_METRICS + CHANNEL_METRICS + tuple(TOLERANCE_METRICS)),
        )
        .order_by(MetricValue.start_utc, MetricValue.flight_id),
    )
    for fid, subject, metric, value in rows:
        tol_name = TOLERANCE_METRICS.get(metric)
        if tol_name is not None:
            tolerances.setdefault((fid, subject), {})[tol_name] = value
            continue
        key = (subject, metric)
        pts = series.get(key)
        if pts is None:
            pts = series[key] = []
        name, h = info.get(fid) or (fid, 0.0)
        v = verdicts.get((fid, subject))
        pts.append(
            {
                "flight": fid,
                "flight_id": name,
                "flight_hours": h,
                "value": value,
                "state": v.state if v else None,
                **models.get(fid, {}),
            }
        )
    tau_series = [
        (s, series[(s, "identified.tau_s")]) for s in SENSORS if (s, "identified.tau_s") in series
    ]
    if tau_series:
        cis = {
            (fid, sensor): (lo, hi)
            for fid, sensor, lo, hi in core_rows(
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
    insufficient = insufficient_flights(session, Flight.aircraft_id == aircraft.id)
    report = _latest_report(session, aircraft.id)
    model = current_models(session, [aircraft.id])[aircraft.id]
    events = maintenance_times(session, [aircraft.id])[aircraft.id]
    markers_imu: list[dict[str, Any]] = []
    markers_gnss: list[dict[str, Any]] = []
    maint_by_sensor: dict[str | None, list[dict[str, Any]]] = {}
    for e in events:
        h = round(hours_at(flights, e["at"]), 4)
        if e["kind"] == "replacement":
            m = {
                "hours": h,
                "kind": "replacement",
                "unit": e["unit"],
                "serial": e["serial"],
                "label": f"{e['unit']} {e['serial']}",
            }
            (markers_imu if e["unit"] == "imu" else markers_gnss).append(m)
        else:
            m = {"hours": h, "kind": "maintenance", "label": "maintenance"}
            maint_by_sensor.setdefault(e["sensor"], []).append(m)
    sensors = []
    for s in SENSORS:
        kind, ax = s.split("_")
        axis = (model.get(kind) or {}).get(ax) or {}
        marks = markers_imu + maint_by_sensor.get(s, []) + maint_by_sensor.get(None, [])
        limits = sensor_limits(report, s)
        sensor_series = {m: series.get((s, m), []) for m in SENSOR_METRICS}
        mark_sensor_points(
            sensor_series, sensor=s, verdicts=verdicts, tolerances=tolerances, limits=limits
        )
        fs = sensor_series["F_S_max"]
        outlook = sensor_outlook(
            fs,
            sensor_series["bias_mean"],
            breaks=[m["hours"] for m in markers_imu],
            limits=limits,
            bias_sigma=axis.get("bias_sigma"),
            duration_h=dur_h,
        )
        sensors.append(
            {
                "sensor": s,
                "state": fs[-1]["state"] if fs else None,
                "level": fs[-1]["level"] if fs else None,
                "relation": fs[-1]["relation"] if fs else None,
                "insufficient": fs[-1]["insufficient"] if fs else False,
                "limits": limits,
                "bias_sigma": axis.get("bias_sigma"),
                "tau_s": axis.get("tau_s"),
                "series": sensor_series,
                "markers": marks,
                # the sensor's prognosis: the nearer of the F_S and the bias crossings
                "prognosis": outlook.chosen.prognosis,
                "outlook": outlook,
                "segment_flights": outlook.fs.points,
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
                "start_utc": iso(f.start_utc),
                "duration_min": (f.duration_s or 0.0) / 60.0,
                "status": f.status,
                "condition": f.condition,
                "insufficient": f.id in insufficient,
                "imu_serial": f.imu_serial,
            }
            for f in reversed(flights)
        ],
        "total_hours": total_hours,
        "sensors": sensors,
        "channels": channels,
        "advisories": advisories_of(session, aircraft=aircraft),
        "versions": model_versions(session, aircraft=aircraft),
        "effects": model_effects(session, aircraft_id=aircraft.id),
        "pooled": pooled_of(session, aircraft=aircraft),
        "units": [
            {
                "kind": u.kind,
                "serial": u.serial,
                "installed_at": iso(u.installed_at),
                "removed_at": iso(u.removed_at),
                "source": u.source,
            }
            for u in fleet.units(session, aircraft=aircraft)
        ],
    }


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
                    "at": iso(act.created_at),
                }
            )
    return [
        {
            "id": a.id,
            "flight": a.flight_id,
            "flight_id": name,
            "start_utc": iso(start),
            "sensor": a.sensor,
            "severity": a.severity,
            "state": (a.data or {}).get("state"),
            "kind": (a.data or {}).get("kind"),
            "data": a.data or {},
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
                "created_at": iso(v.created_at),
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
            "updated_at": iso(p.updated_at),
        }
        for p in session.scalars(
            select(PooledIdentification)
            .where(PooledIdentification.aircraft_id == aircraft.id)
            .order_by(PooledIdentification.unit_serial, PooledIdentification.sensor)
        )
    ]


def prognosis_text(p: Prognosis, t: Any, state_name: Any, *, reason: str | None = None) -> str:
    """The prognosis sentence in the page's language (``reason``: why a ``too_few`` is one,
    :class:`.sensor_outlook.StatPrognosis`)."""
    limit = (
        t("bias_limit", k=f"{BIAS_LIMIT_SIGMA:g}")
        if p.limit_name == BIAS_LIMIT_NAME
        else state_name(p.limit_name)
    )
    if p.status == "to_limit" and p.hours is not None:
        if p.hours_hi is None or p.hours_hi == float("inf"):
            return t("to_limit_open", h=format_hours(p.hours), limit=limit)
        return t(
            "to_limit",
            h=format_hours(p.hours),
            limit=limit,
            lo=format_hours(p.hours_lo or 0.0),
            hi=format_hours(p.hours_hi),
        )
    if p.status == "beyond":
        return t("beyond_limit", limit=limit)
    if p.status == "too_few":
        return t(f"too_few_{reason}" if reason else "too_few", n=p.n, need=MIN_POINTS)
    return t("no_trend")
