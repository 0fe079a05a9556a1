"""``/api/v1/aircraft``: fleet overview, aircraft, its flights, trends, sensor models."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Query, Request
from fastapi.responses import JSONResponse

from navhealth.accounts import deps
from navhealth.errors import InvalidInput
from navhealth.flights import service as flights
from navhealth.flights.schemas import FlightOut
from navhealth.sensor_model import SENSORS

from . import repository, service
from .schemas import AircraftDetail, AircraftSummary, FlightPage, ReprocessOut, TrendOut, UnitOut

router = APIRouter(prefix="/api/v1/aircraft", tags=["aircraft"])


@router.get("", response_model=list[AircraftSummary])
def list_aircraft(principal: deps.CurrentPrincipal, session: deps.DbSession) -> Any:
    """Every aircraft of the caller's organisation with a condition summary."""
    deps.require(principal, "read")
    return repository.aircraft_summaries(session, org_id=principal.org_id)


@router.get("/{tail}", response_model=AircraftDetail)
def aircraft_detail(tail: str, principal: deps.CurrentPrincipal, session: deps.DbSession) -> Any:
    deps.require(principal, "read")
    ac = service.get_aircraft(session, org_id=principal.org_id, tail=tail)
    units = [
        UnitOut(
            kind=u.kind,
            serial=u.serial,
            installed_at=flights.iso(u.installed_at),
            removed_at=flights.iso(u.removed_at),
            source=u.source,
        )
        for u in service.units(session, aircraft=ac)
    ]
    return AircraftDetail(**repository.summary(session, aircraft=ac), units=units)


@router.get("/{tail}/flights", response_model=FlightPage)
def aircraft_flights(
    tail: str,
    principal: deps.CurrentPrincipal,
    session: deps.DbSession,
    limit: int = Query(50, ge=1, le=500),
    offset: int = Query(0, ge=0),
) -> Any:
    """The tail's flights, newest first, paginated."""
    deps.require(principal, "read")
    ac = service.get_aircraft(session, org_id=principal.org_id, tail=tail)
    rows, total = flights.flights_of(session, aircraft_id=ac.id, limit=limit, offset=offset)
    return FlightPage(
        tail=tail,
        total=total,
        limit=limit,
        offset=offset,
        flights=[FlightOut.of(f).model_dump() for f in rows],
    )


@router.get("/{tail}/trends", response_model=TrendOut)
def aircraft_trend(
    tail: str,
    principal: deps.CurrentPrincipal,
    session: deps.DbSession,
    sensor: str = Query(..., description="sensor (accel_x ... gyro_z) or channel (gnss_vel_n ...)"),
    metric: str = Query(..., description="numeric field by dotted path, e.g. F_S_max"),
) -> Any:
    """Per-flight series of one metric, its tolerance, and the sensor-replacement markers; for
    an IMU sensor also its ``prognosis``: the nearer crossing of its F_S max and bias trends
    (``statistic`` says which) with both prognoses under ``F_S_max`` and ``bias_mean``."""
    deps.require(principal, "read")
    ac = service.get_aircraft(session, org_id=principal.org_id, tail=tail)
    out = repository.trend(session, aircraft=ac, subject=sensor, metric=metric)
    if not out["points"]:
        known = repository.known_metrics(session, aircraft=ac, subject=sensor)
        if known and metric not in known:
            raise InvalidInput(f"no metric {metric!r} for {sensor}; known: {', '.join(known)}")
    if sensor in SENSORS:  # the sensor's prognosis, whichever metric was asked for (issue 17.4)
        from navhealth.dashboard.outlook_queries import sensor_outlook_of
        from navhealth.dashboard.sensor_outlook import outlook_json

        out["prognosis"] = outlook_json(
            sensor_outlook_of(session, aircraft_id=ac.id, sensor=sensor)
        )
    return JSONResponse(out)  # already plain JSON: skip re-validating 1 000s of points


@router.get("/{tail}/sensors/{sensor}/model")
def sensor_model(
    tail: str, sensor: str, principal: deps.CurrentPrincipal, session: deps.DbSession
) -> dict[str, Any]:
    """Current tau and sigma (model version and pooled estimate with its CI) and history."""
    deps.require(principal, "read")
    if sensor not in SENSORS:
        raise InvalidInput(f"sensor must be one of {', '.join(SENSORS)}")
    ac = service.get_aircraft(session, org_id=principal.org_id, tail=tail)
    return repository.sensor_model_info(session, aircraft=ac, sensor=sensor)


@router.post("/{tail}/reprocess", status_code=202, response_model=ReprocessOut)
def reprocess(
    tail: str, request: Request, principal: deps.CurrentPrincipal, session: deps.DbSession
) -> Any:
    """Re-run every flight of the tail with the current model and algorithm (one job each)."""
    deps.require(principal, "reprocess")
    jobs = flights.reprocess_aircraft(
        session,
        org_id=principal.org_id,
        tail=tail,
        max_attempts=request.app.state.settings.max_attempts,
        dispatch=request.app.state.dispatch,
    )
    return ReprocessOut(tail=tail, jobs=[j.id for j in jobs])
