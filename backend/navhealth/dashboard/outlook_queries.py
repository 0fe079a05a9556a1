"""The sensors' outlooks (:mod:`.sensor_outlook`) of a set of aircraft, in bulk queries.

Used by the fleet page (the nearest limit of every tail) and the trends API (the prognosis of
the sensor asked for); the aircraft page computes the same :func:`.sensor_outlook.sensor_outlook`
from the series it draws. Per aircraft and sensor: F_S max and bias_mean of every flight, the
relations the decisions report, the F_S tolerances of the latest flight that stored them, the
IMU replacements (trend breaks) and the axis's ``bias_sigma`` in the aircraft's current
sensor model (:func:`current_models`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from navhealth.fleet.models import SensorModelVersion
from navhealth.flights.models import Flight, FlightReport, MetricValue
from navhealth.sensor_model import SENSORS

from .query_common import core_rows, hours_at, maintenance_times
from .sensor_outlook import BIAS, FS, Outlook, sensor_outlook
from .sensor_trends import TOLERANCE_METRICS, flight_verdicts

__all__ = ["axis_bias_sigma", "current_models", "sensor_outlook_of", "sensor_outlooks"]


def current_models(session: Session, aircraft_ids: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Aircraft id -> its current sensor model as a dict: the highest adopted version, else the
    model its latest analysed flight used (``model_used`` of the report); ``{}`` without
    either."""
    out: dict[str, dict[str, Any]] = {a: {} for a in aircraft_ids}
    if not aircraft_ids:
        return out
    top = (
        select(SensorModelVersion.aircraft_id, func.max(SensorModelVersion.version).label("v"))
        .where(SensorModelVersion.aircraft_id.in_(aircraft_ids))
        .group_by(SensorModelVersion.aircraft_id)
        .subquery()
    )
    for ac, model in session.execute(
        select(SensorModelVersion.aircraft_id, SensorModelVersion.model).join(
            top,
            (top.c.aircraft_id == SensorModelVersion.aircraft_id)
            & (top.c.v == SensorModelVersion.version),
        )
    ):
        out[ac] = model or {}
    for ac in [a for a, m in out.items() if not m]:
        # the latest report's flight first, then one JSON extraction (not one per flight)
        latest = session.scalar(
            select(FlightReport.flight_id)
            .join(Flight, Flight.id == FlightReport.flight_id)
            .where(Flight.aircraft_id == ac)
            .order_by(Flight.start_utc.desc())
            .limit(1)
        )
        used = None
        if latest is not None:
            used = session.scalar(
                select(FlightReport.report["model_used"]).where(FlightReport.flight_id == latest)
            )
        out[ac] = used if isinstance(used, dict) else {}
    return out


def axis_bias_sigma(model: dict[str, Any], sensor: str) -> float | None:
    """``bias_sigma`` of ``sensor``'s axis in a model dict (None when it has none)."""
    kind, ax = sensor.split("_")
    v = ((model.get(kind) or {}).get(ax) or {}).get("bias_sigma")
    return float(v) if isinstance(v, int | float) else None


def sensor_outlooks(
    session: Session,
    *,
    flights: dict[str, list[Any]],
    events: dict[str, list[dict]],
    sensors: Sequence[str] = SENSORS,
) -> dict[tuple[str, str], Outlook]:
    """``(aircraft id, sensor) -> Outlook`` for every aircraft of ``flights`` and sensor.

    Parameters
    ----------
    flights : dict
        Aircraft id -> its flights in start order (rows with ``id``, ``start_utc``,
        ``duration_s``).
    events : dict
        Aircraft id -> its maintenance events (:func:`.query_common.maintenance_times`); the
        IMU replacements start a new trend segment.
    sensors : sequence of str
        The sensors wanted.
    """
    ids = list(flights)
    if not ids:
        return {}
    info: dict[str, tuple[float, float]] = {}
    for fl in flights.values():
        acc = 0.0
        for f in fl:
            info[f.id] = (acc, (f.duration_s or 0.0) / 3600.0)
            acc += (f.duration_s or 0.0) / 3600.0
    relations = flight_verdicts(session, Flight.aircraft_id.in_(ids), related_only=True)
    series: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    limits: dict[tuple[str, str], dict[str, float]] = {}
    rows = core_rows(
        session,
        select(
            MetricValue.aircraft_id,
            MetricValue.flight_id,
            MetricValue.subject,
            MetricValue.metric,
            MetricValue.value,
        )
        .where(
            MetricValue.aircraft_id.in_(ids),
            MetricValue.subject.in_(list(sensors)),
            MetricValue.metric.in_((FS, BIAS, *TOLERANCE_METRICS)),
        )
        .order_by(MetricValue.start_utc, MetricValue.flight_id),
    )
    for ac, fid, sensor, metric, value in rows:
        tol = TOLERANCE_METRICS.get(metric)
        if tol is not None:
            if value is not None:  # the latest flight's tolerances win (rows in time order)
                limits.setdefault((ac, sensor), {})[tol] = value
            continue
        v = relations.get((fid, sensor))
        before, _ = info.get(fid, (0.0, 0.0))
        series.setdefault((ac, sensor, metric), []).append(
            {
                "flight": fid,
                "flight_hours": before,
                "value": value,
                "relation": v.relation if v else None,
                "insufficient": bool(v and v.insufficient),
            }
        )
    duration_h = {fid: d for fid, (_, d) in info.items()}
    models = current_models(session, ids)
    out: dict[tuple[str, str], Outlook] = {}
    for ac in ids:
        breaks = [
            hours_at(flights[ac], e["at"])
            for e in events.get(ac, [])
            if e["kind"] == "replacement" and e.get("unit") == "imu"
        ]
        for sensor in sensors:
            lim = sorted(limits.get((ac, sensor), {}).items(), key=lambda kv: kv[1])
            out[(ac, sensor)] = sensor_outlook(
                series.get((ac, sensor, FS), []),
                series.get((ac, sensor, BIAS), []),
                breaks=breaks,
                limits=lim,
                bias_sigma=axis_bias_sigma(models[ac], sensor),
                duration_h=duration_h,
            )
    return out


def sensor_outlook_of(session: Session, *, aircraft_id: str, sensor: str) -> Outlook:
    """The outlook of one sensor of one aircraft (the trends API's ``prognosis``)."""
    flights = session.execute(
        select(Flight.id, Flight.start_utc, Flight.duration_s)
        .where(Flight.aircraft_id == aircraft_id)
        .order_by(Flight.start_utc, Flight.id)
    ).all()
    events = maintenance_times(session, [aircraft_id])
    out = sensor_outlooks(
        session, flights={aircraft_id: list(flights)}, events=events, sensors=(sensor,)
    )
    return out[(aircraft_id, sensor)]
