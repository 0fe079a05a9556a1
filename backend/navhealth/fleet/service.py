"""Fleet service: aircraft, installed units, the model a flight uses, its model versions."""

from __future__ import annotations

import logging
from datetime import datetime
from typing import Any

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from navhealth.errors import InvalidInput, NotFound
from navhealth.flightlog.identifiers import identifier_problem
from navhealth.sensor_model import SensorModel, default_model, parse_model

from .models import Aircraft, SensorModelVersion, SensorUnit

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


# --- tuning ----------------------------------------------------------------------------------
# The service adopts a tau by the likelihood route only (navhealth.fleet.identify); the ACF of
# each flight stays in its report and in identified_parameters as a per-flight diagnostic.


def jsonable_decisions(decisions: Any) -> list[Any]:
    """Tuning decisions (dicts or objects) as a JSON-ready list."""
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
