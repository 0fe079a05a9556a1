"""Fleet service: aircraft, installed units, the model a flight uses, pooling and tuning."""

from __future__ import annotations

import logging
from datetime import datetime
from typing import Any

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from navhealth.db import utcnow
from navhealth.errors import InvalidInput, NotFound
from navhealth.flightlog.identifiers import identifier_problem
from navhealth.sensor_model import SENSORS, SensorModel, default_model, parse_model

from .models import Aircraft, PooledIdentification, SensorModelVersion, SensorUnit

log = logging.getLogger(__name__)

UNIT_KINDS = ("imu", "gnss")


def get_or_create_aircraft(
    session: Session,
    *,
    org_id: str,
    tail: str,
    aircraft_type: str | None = None,
    lock: bool = False,
) -> Aircraft:
    """The organisation's aircraft ``tail``, created when new; safe against concurrent uploads.

    Two first uploads of a new tail both see no row; the second INSERT then violates
    ``uq_aircraft_org_id_tail`` once the first commits. The INSERT runs in a savepoint, so that
    violation only rolls the savepoint back and the committed row is read instead. With
    ``lock`` the row is locked (``SELECT ... FOR UPDATE``; SQLite's write transaction already
    serialises) until the transaction ends, so the caller's unit bookkeeping for this
    aircraft cannot interleave with another upload's.
    """
    where = (Aircraft.org_id == org_id, Aircraft.tail == tail)
    ac = session.scalar(select(Aircraft).where(*where))
    if ac is None:
        why = identifier_problem("tail", tail)  # the rules every log's tail meets (M2)
        if why is not None:
            raise InvalidInput(why)
        try:
            with session.begin_nested():
                ac = Aircraft(org_id=org_id, tail=tail, aircraft_type=aircraft_type)
                session.add(ac)
                session.flush()
        except IntegrityError:
            ac = session.scalar(select(Aircraft).where(*where))
            if ac is None:  # not a duplicate tail after all
                raise
    if lock:
        session.execute(select(Aircraft.id).where(Aircraft.id == ac.id).with_for_update())
    if aircraft_type and not ac.aircraft_type:
        ac.aircraft_type = aircraft_type
    return ac


def get_aircraft(session: Session, *, org_id: str, tail: str) -> Aircraft:
    """The organisation's aircraft by tail; another organisation's answers 404."""
    ac = session.scalar(select(Aircraft).where(Aircraft.org_id == org_id, Aircraft.tail == tail))
    if ac is None:
        raise NotFound(f"no aircraft {tail!r}")
    return ac


def installed_unit(session: Session, *, aircraft: Aircraft, kind: str) -> SensorUnit | None:
    return session.scalar(
        select(SensorUnit)
        .where(
            SensorUnit.aircraft_id == aircraft.id,
            SensorUnit.kind == kind,
            SensorUnit.removed_at.is_(None),
        )
        .order_by(SensorUnit.installed_at.desc())
    )


def record_unit(
    session: Session,
    *,
    aircraft: Aircraft,
    kind: str,
    serial: str,
    at: datetime,
    source: str = "log",
    user_id: str | None = None,
) -> SensorUnit:
    """Note that unit ``serial`` is installed from ``at`` on; a changed serial is a replacement.

    Only a flight at or after the current unit's installation replaces it; an older flight
    uploaded late with another serial records that unit as a closed historical segment.
    """
    if kind not in UNIT_KINDS:
        raise ValueError(f"unit kind must be one of {UNIT_KINDS}; got {kind!r}")
    current = installed_unit(session, aircraft=aircraft, kind=kind)
    if current is not None and current.serial == serial:
        if at < current.installed_at and source == "log":
            current.installed_at = at  # an older flight of the same unit extends its segment
        return current
    if current is not None and at < current.installed_at:
        unit = SensorUnit(
            aircraft_id=aircraft.id,
            kind=kind,
            serial=serial,
            installed_at=at,
            removed_at=current.installed_at,
            source=source,
            recorded_by=user_id,
        )
        session.add(unit)
        session.flush()
        return unit
    if current is not None:
        current.removed_at = at
    unit = SensorUnit(
        aircraft_id=aircraft.id,
        kind=kind,
        serial=serial,
        installed_at=at,
        source=source,
        recorded_by=user_id,
    )
    session.add(unit)
    session.flush()
    return unit


def units(session: Session, *, aircraft: Aircraft) -> list[SensorUnit]:
    return list(
        session.scalars(
            select(SensorUnit)
            .where(SensorUnit.aircraft_id == aircraft.id)
            .order_by(SensorUnit.installed_at)
        )
    )


def current_model_version(session: Session, *, aircraft_id: str) -> SensorModelVersion | None:
    return session.scalar(
        select(SensorModelVersion)
        .where(SensorModelVersion.aircraft_id == aircraft_id)
        .order_by(SensorModelVersion.version.desc())
    )


def choose_model(
    session: Session,
    *,
    aircraft_id: str,
    explicit: dict[str, Any] | None,
    manifest_model: dict[str, Any] | None,
) -> tuple[SensorModel, str, str | None]:
    """The model for a flight by DESIGN section 5 precedence: ``(model, source, version id)``.

    explicit / the aircraft's current tuned version / the manifest's ``sensor_model`` / default.
    """
    if explicit is not None:
        return parse_model(explicit, where="explicit sensor model"), "explicit", None
    version = current_model_version(session, aircraft_id=aircraft_id)
    if version is not None:
        return parse_model(version.model, where="aircraft model"), "aircraft", version.id
    if manifest_model is not None:
        return parse_model(manifest_model, where="manifest sensor_model"), "manifest", None
    return default_model(), "default", None


def add_model_version(
    session: Session,
    *,
    aircraft: Aircraft,
    model: dict[str, Any],
    source: str,
    provenance: dict[str, Any] | None = None,
    decisions: list[Any] | None = None,
    flight_id: str | None = None,
) -> SensorModelVersion:
    current = current_model_version(session, aircraft_id=aircraft.id)
    v = SensorModelVersion(
        aircraft_id=aircraft.id,
        version=(current.version + 1) if current else 1,
        model=model,
        source=source,
        provenance=provenance or {},
        decisions=decisions or [],
        created_from_flight_id=flight_id,
    )
    session.add(v)
    session.flush()
    return v


# --- pooling and tuning ------------------------------------------------------------------------


def _identification_api() -> Any:
    """The identification library, or None while it is incomplete (pooling is then skipped)."""
    try:
        from navhealth import identification as ident

        ident.AcfEstimate, ident.pool, ident.tune_model  # noqa: B018 - probe the API
    except (ImportError, AttributeError) as exc:
        log.info("pooled identification skipped: navhealth.identification unavailable (%s)", exc)
        return None
    return ident


def update_pooling(
    session: Session,
    *,
    org_id: str,
    aircraft: Aircraft,
    unit_serial: str,
    model: SensorModel,
    flight_id: str,
    versions: dict[str, str],
) -> dict[str, Any]:
    """Pool every stored flight ACF of ``unit_serial`` per sensor, store it, and tune.

    Returns ``{"pooled": [sensors], "new_version": id or None, "skipped": reason or None}``.
    A new sensor-model version is created when the tuning rules accept a change; the
    aircraft's next flights use it.
    """
    from navhealth.flights.models import IdentifiedParameter

    ident = _identification_api()
    if ident is None:
        return {"pooled": [], "new_version": None, "skipped": "identification unavailable"}
    rows = list(
        session.scalars(
            select(IdentifiedParameter).where(
                IdentifiedParameter.org_id == org_id,
                IdentifiedParameter.unit_serial == unit_serial,
            )
        )
    )
    by_sensor: dict[str, list[IdentifiedParameter]] = {}
    for r in rows:
        if r.acf:
            by_sensor.setdefault(r.sensor, []).append(r)
    pooled: dict[str, Any] = {}
    for sensor in SENSORS:
        group = by_sensor.get(sensor, [])
        if not group:
            continue
        acfs = [ident.AcfEstimate.from_json(r.acf) for r in group]
        # ACFs pool only on one lag grid; flights analysed with another model version were
        # decimated differently (the grid follows the prior tau): keep the grid holding the
        # most record time
        grids: dict[float, list[Any]] = {}
        for a in acfs:
            grids.setdefault(round(a.dt_s, 6), []).append(a)
        acfs = max(grids.values(), key=lambda g: sum(a.T_s for a in g))
        result = ident.pool(acfs, tau_prior_s=model.axis(sensor).tau_s)
        block = result.to_json() if result is not None else None
        row = session.scalar(
            select(PooledIdentification).where(
                PooledIdentification.org_id == org_id,
                PooledIdentification.unit_serial == unit_serial,
                PooledIdentification.sensor == sensor,
            )
        )
        if row is None:
            row = PooledIdentification(
                org_id=org_id,
                aircraft_id=aircraft.id,
                unit_serial=unit_serial,
                sensor=sensor,
                n_flights=0,
            )
            session.add(row)
        ci = (block or {}).get("tau_ci_s") or [None, None]
        row.aircraft_id = aircraft.id
        row.n_flights = len(group)
        row.tau_s = (block or {}).get("tau_s")
        row.sigma = (block or {}).get("sigma")
        row.tau_ci_lo_s, row.tau_ci_hi_s = ci[0], ci[1]
        row.data = block
        row.flight_ids = sorted(r.flight_id for r in group)
        row.updated_at = utcnow()
        if result is not None:
            pooled[sensor] = result
    session.flush()
    new_version = None
    if pooled:
        flights = sorted({r.flight_id for g in by_sensor.values() for r in g})
        new_model, decisions = ident.tune_model(model, pooled, flights=flights, versions=versions)
        adopted = [
            s for s, d in dict(decisions).items() if isinstance(d, dict) and d.get("adopted")
        ]
        if adopted:  # the tuning rules accepted a change: the aircraft's next flights use it
            new_dict = new_model.to_dict()
            v = add_model_version(
                session,
                aircraft=aircraft,
                model=new_dict,
                source="tuned",
                provenance={
                    "unit_serial": unit_serial,
                    "flights": flights,
                    "versions": versions,
                    "adopted": adopted,
                },
                decisions=_jsonable_decisions(decisions),
                flight_id=flight_id,
            )
            new_version = v.id
    return {"pooled": sorted(pooled), "new_version": new_version, "skipped": None}


def _jsonable_decisions(decisions: Any) -> list[Any]:
    out = []
    items = decisions.items() if isinstance(decisions, dict) else enumerate(decisions or [])
    for key, d in items:
        if hasattr(d, "to_json"):
            d = d.to_json()
        elif hasattr(d, "_asdict"):
            d = d._asdict()
        elif hasattr(d, "__dict__") and not isinstance(d, dict):
            d = dict(vars(d))
        out.append({"key": key, "decision": d} if isinstance(decisions, dict) else d)
    from navhealth.cycle import jsonable

    return jsonable(out)
