"""Read queries of the fleet views: condition summaries, trends, sensor-model history."""

from __future__ import annotations

from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from navhealth.flights.models import (
    Advisory,
    Flight,
    FlightReport,
    FlightResult,
    IdentifiedParameter,
    MetricValue,
)
from navhealth.flights.service import iso
from navhealth.sensor_model import SENSORS

from . import model_effect, model_marks, service
from .models import Aircraft, PooledIdentification, SensorModelVersion


def aircraft_summaries(session: Session, *, org_id: str) -> list[dict[str, Any]]:
    """Every aircraft of the organisation with its latest analysed condition."""
    counts = dict(
        session.execute(
            select(Flight.aircraft_id, func.count())
            .where(Flight.org_id == org_id)
            .group_by(Flight.aircraft_id)
        ).all()
    )
    out = []
    for ac in session.scalars(
        select(Aircraft).where(Aircraft.org_id == org_id).order_by(Aircraft.tail)
    ):
        out.append(summary(session, aircraft=ac, n_flights=int(counts.get(ac.id, 0))))
    return out


def summary(session: Session, *, aircraft: Aircraft, n_flights: int | None = None) -> dict:
    last = session.scalar(
        select(Flight).where(Flight.aircraft_id == aircraft.id).order_by(Flight.start_utc.desc())
    )
    analyzed = session.scalar(
        select(Flight)
        .where(Flight.aircraft_id == aircraft.id, Flight.status == "analyzed")
        .order_by(Flight.start_utc.desc())
    )
    sensors: dict[str, str | None] = {}
    advisories = 0
    if analyzed is not None:
        for r in session.scalars(
            select(FlightResult).where(
                FlightResult.flight_id == analyzed.id, FlightResult.kind == "sensor"
            )
        ):
            sensors[r.name] = r.state
        advisories = int(
            session.scalar(
                select(func.count()).select_from(Advisory).where(Advisory.flight_id == analyzed.id)
            )
            or 0
        )
    if n_flights is None:
        n_flights = int(
            session.scalar(
                select(func.count()).select_from(Flight).where(Flight.aircraft_id == aircraft.id)
            )
            or 0
        )
    version = service.current_model_version(session, aircraft_id=aircraft.id)
    return {
        "tail": aircraft.tail,
        "aircraft_type": aircraft.aircraft_type,
        "flights": n_flights,
        "last_flight": last.id if last else None,
        "last_flight_utc": iso(last.start_utc) if last else None,
        "condition": analyzed.condition if analyzed else None,
        "condition_flight": analyzed.id if analyzed else None,
        "sensors": sensors,
        "advisories": advisories,
        "model_version": version.version if version else None,
    }


def _tolerance(
    sensor_tol: dict[str, Any] | None, glob: dict[str, Any] | None, metric: str
) -> tuple[float | None, float | None]:
    """(failed, degraded) tolerance of ``metric``: the sensor's calibrated F_S thresholds for
    F_S statistics, the forward eta^2_N / gamma^2 for the channels' F / beta, else none."""
    tol = sensor_tol if isinstance(sensor_tol, dict) else {}
    if metric.startswith("F_S") and isinstance(tol.get("F_S_failed"), int | float):
        degraded = tol.get("F_S_degraded")
        return float(tol["F_S_failed"]), (
            float(degraded) if isinstance(degraded, int | float) else None
        )
    glob = glob if isinstance(glob, dict) else {}
    if metric.startswith("F"):
        value = glob.get("eta2_N")
    elif metric.startswith("beta") and "fraction" not in metric:
        value = glob.get("gamma2")
    else:
        value = None
    return (float(value) if isinstance(value, int | float) else None), None


def trend(session: Session, *, aircraft: Aircraft, subject: str, metric: str) -> dict[str, Any]:
    """Per-flight values of ``subject``'s ``metric`` with flight-time axis and unit changes."""
    flights = session.execute(
        select(Flight.id, Flight.start_utc, Flight.duration_s)
        .where(Flight.aircraft_id == aircraft.id)
        .order_by(Flight.start_utc, Flight.id)
    ).all()
    hours: dict[str, float] = {}
    acc = 0.0
    for fid, _start, dur in flights:
        hours[fid] = acc  # flight hours before this flight began
        acc += (dur or 0.0) / 3600.0
    rows = session.execute(
        select(
            MetricValue.flight_id,
            MetricValue.start_utc,
            MetricValue.value,
            Flight.flight_id,
            Flight.imu_serial,
            FlightResult.state,
            Flight.model_version_id,
            Flight.model_source,
        )
        .join(Flight, Flight.id == MetricValue.flight_id)
        .outerjoin(
            FlightResult,
            (FlightResult.flight_id == MetricValue.flight_id)
            & (FlightResult.name == MetricValue.subject),
        )
        .where(
            MetricValue.aircraft_id == aircraft.id,
            MetricValue.subject == subject,
            MetricValue.metric == metric,
        )
        .order_by(MetricValue.start_utc, MetricValue.flight_id)
    ).all()
    numbers = model_marks.version_numbers(session, aircraft_id=aircraft.id)
    points = [
        {
            "flight": fid,
            "flight_id": name,
            "start_utc": iso(start),
            "flight_hours": hours.get(fid),
            "value": value,
            "state": state,
            "unit_serial": serial,
            # the sensor model the point was analysed under (issue 15.4)
            **model_marks.point_model(version_id, source, numbers),
        }
        for fid, start, value, name, serial, state, version_id, source in rows
    ]
    # only the two small parts of the latest report that hold tolerances, not the whole JSON
    latest = session.execute(
        select(
            FlightReport.report[("sensors", subject, "tolerances")],
            FlightReport.report["tolerances"],
        )
        .join(Flight, Flight.id == FlightReport.flight_id)
        .where(Flight.aircraft_id == aircraft.id)
        .order_by(Flight.start_utc.desc())
        .limit(1)
    ).first()
    failed, degraded = _tolerance(*latest, metric) if latest else (None, None)
    kind = "imu" if subject in SENSORS else "gnss"
    replacements = [
        {"at": iso(u.installed_at), "serial": u.serial, "kind": u.kind, "source": u.source}
        for u in service.units(session, aircraft=aircraft)
        if u.kind == kind
    ][1:]  # the first unit is the start, not a replacement
    return {
        "tail": aircraft.tail,
        "sensor": subject,
        "metric": metric,
        "tolerance": failed,
        "tolerance_degraded": degraded,
        "points": points,
        "replacements": replacements,
        "model_changes": model_marks.model_changes(points),
    }


def known_metrics(session: Session, *, aircraft: Aircraft, subject: str) -> list[str]:
    return sorted(
        session.scalars(
            select(MetricValue.metric)
            .where(MetricValue.aircraft_id == aircraft.id, MetricValue.subject == subject)
            .distinct()
        )
    )


def sensor_model_info(session: Session, *, aircraft: Aircraft, sensor: str) -> dict[str, Any]:
    """Current tau and sigma of ``sensor`` (model and pooled estimate with CI) and history."""
    version = service.current_model_version(session, aircraft_id=aircraft.id)
    unit = service.installed_unit(session, aircraft=aircraft, kind="imu")
    serial = unit.serial if unit else aircraft.tail
    pooled = session.scalar(
        select(PooledIdentification).where(
            PooledIdentification.org_id == aircraft.org_id,
            PooledIdentification.unit_serial == serial,
            PooledIdentification.sensor == sensor,
        )
    )
    model_axis = None
    if version is not None:
        kind, ax = sensor.split("_")
        model_axis = (version.model.get(kind) or {}).get(ax)
    per_flight = session.execute(
        select(IdentifiedParameter, Flight.flight_id, Flight.start_utc)
        .join(Flight, Flight.id == IdentifiedParameter.flight_id)
        .where(Flight.aircraft_id == aircraft.id, IdentifiedParameter.sensor == sensor)
        .order_by(Flight.start_utc)
    ).all()
    versions = session.scalars(
        select(SensorModelVersion)
        .where(SensorModelVersion.aircraft_id == aircraft.id)
        .order_by(SensorModelVersion.version)
    )
    effects = model_effect.model_effects(session, aircraft_id=aircraft.id)
    return {
        "tail": aircraft.tail,
        "sensor": sensor,
        "unit_serial": serial,
        "model_version": version.version if version else None,
        "model": model_axis,
        "pooled": None
        if pooled is None
        else {
            "tau_s": pooled.tau_s,
            "sigma": pooled.sigma,
            "tau_ci_s": [pooled.tau_ci_lo_s, pooled.tau_ci_hi_s],
            "n_flights": pooled.n_flights,
            "identified": pooled.data,
            "updated_at": iso(pooled.updated_at),
        },
        "flights": [
            {
                "flight": p.flight_id,
                "flight_id": name,
                "start_utc": iso(start),
                "tau_s": p.tau_s,
                "sigma": p.sigma,
                "tau_ci_s": [p.tau_ci_lo_s, p.tau_ci_hi_s],
                "unit_serial": p.unit_serial,
            }
            for p, name, start in per_flight
        ],
        "versions": [
            {
                "version": v.version,
                "source": v.source,
                "created_at": iso(v.created_at),
                "flight": v.created_from_flight_id,
                "axis": (v.model.get(sensor.split("_")[0]) or {}).get(sensor.split("_")[1]),
                "provenance": v.provenance,
                # what the change did to this sensor on the flights re-analysed under it
                "effect": [
                    {
                        "compared_with": c["compared_with"],
                        "n_flights": c["n_flights"],
                        **c["sensors"][sensor],
                    }
                    for c in effects.get(v.version, [])
                ],
            }
            for v in versions
        ],
    }
