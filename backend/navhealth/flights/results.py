"""A flight analysis's results in the database: the report, per-unit rows, the long-format
metrics the trends read, identified parameters, advisories (their actions re-linked) and the
figure series. ``store_results`` replaces a flight's results with a new analysis's, keeping
what the replaced one said under another model (:mod:`navhealth.flights.previous`).

Functions take the session first and the rest by keyword; they flush and never commit.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import delete, select, update
from sqlalchemy.orm import Session

from navhealth.db import new_id, utcnow

from .models import (
    KEPT_ADVISORY_KINDS,
    Advisory,
    AdvisoryAction,
    Flight,
    FlightReport,
    FlightResult,
    FlightSeries,
    IdentifiedParameter,
    Job,
    MetricValue,
)

STATE_ORDER = {"serviceable": 0, "degraded": 1, "failed": 2}


def numeric_fields(entry: dict[str, Any], prefix: str = "") -> dict[str, float | None]:
    """Every numeric field of a report entry by dotted path (``identified.tau_s``).

    Lists and the pooling input ``acf`` are left out; ``None`` values are kept (no estimate).
    """
    out: dict[str, float | None] = {}
    for key, value in entry.items():
        if key == "acf":
            continue
        path = f"{prefix}{key}"
        if isinstance(value, bool):
            continue
        if isinstance(value, int | float):
            out[path] = float(value)
        elif value is None:
            out[path] = None
        elif isinstance(value, dict):
            out.update(numeric_fields(value, path + "."))
    return out


def condition_of(report: dict[str, Any]) -> str | None:
    states = [e.get("state") for e in report.get("sensors", {}).values()]
    states += [e.get("state") for e in report.get("channels", {}).values()]
    known = [s for s in states if s in STATE_ORDER]
    return max(known, key=STATE_ORDER.__getitem__) if known else None


def kept_advisory_ids(session: Session, *, flight_id: str) -> list[str]:
    """The flight's advisories a re-analysis keeps (:data:`KEPT_ADVISORY_KINDS`)."""
    rows = session.execute(
        select(Advisory.id, Advisory.data).where(Advisory.flight_id == flight_id)
    ).all()
    return [i for i, data in rows if (data or {}).get("kind") in KEPT_ADVISORY_KINDS]


def _actions_to_relink(
    session: Session, *, flight_id: str, kept_advisories: list[str]
) -> list[tuple[str, str | None, Any]]:
    """(action id, sensor, state) of every action on the flight, from its current advisory;
    actions on a kept advisory stay where they are."""
    rows = session.execute(
        select(
            AdvisoryAction.id,
            AdvisoryAction.sensor,
            AdvisoryAction.advisory_data,
            Advisory.data,
            AdvisoryAction.advisory_id,
        )
        .outerjoin(Advisory, Advisory.id == AdvisoryAction.advisory_id)
        .where(AdvisoryAction.flight_id == flight_id)
    ).all()
    out = []
    for act_id, sensor, snapshot, current, advisory_id in rows:
        if advisory_id is not None and advisory_id in kept_advisories:
            continue
        state = (current or snapshot or {}).get("state")
        out.append((act_id, sensor, state))
    return out


def _relink_actions(
    session: Session, kept: list[tuple[str, str | None, Any]], advisories: list[Advisory]
) -> None:
    """Point each kept action at the new advisory of its sensor (same state first), or none.

    Explicit UPDATEs: the delete above already set ``advisory_id`` NULL in the database.
    """
    now = utcnow()
    for act_id, sensor, state in kept:
        same_sensor = [a for a in advisories if a.sensor == sensor]
        same_state = [a for a in same_sensor if (a.data or {}).get("state") == state]
        match = (same_state or same_sensor or [None])[0]
        session.execute(
            update(AdvisoryAction)
            .where(AdvisoryAction.id == act_id)
            .values(advisory_id=match.id if match else None, relinked_at=now)
            .execution_options(synchronize_session=False)
        )
    for obj in list(session.identity_map.values()):
        if isinstance(obj, AdvisoryAction):  # loaded actions must not keep their old link
            session.expire(obj)


def _keep_previous(
    session: Session,
    *,
    flight: Flight,
    report: dict[str, Any],
    model_source: str,
    model_version_id: str | None,
) -> None:
    """Put the replaced analysis's ``previous_analysis`` block into ``report`` (see
    :mod:`navhealth.flights.previous`): its summary when the model changes, else the block it
    kept itself."""
    from navhealth.fleet.models import SensorModelVersion

    from . import previous
    from .service import iso as _iso

    old = session.get(FlightReport, flight.id)
    if old is None or not isinstance(old.report, dict):
        return
    old_key = previous.model_key(flight.model_source, flight.model_version_id)
    if old_key != previous.model_key(model_source, model_version_id):
        version = (
            session.get(SensorModelVersion, flight.model_version_id)
            if flight.model_version_id
            else None
        )
        block = previous.summary_of(
            old.report,
            model_source=flight.model_source,
            model_version_id=flight.model_version_id,
            model_version=version.version if version is not None else None,
            analyzed_at=_iso(flight.analyzed_at),
            job_id=old.job_id,
        )
    else:
        block = old.report.get("previous_analysis")
    if isinstance(block, dict):
        report["previous_analysis"] = block


def store_results(
    session: Session,
    *,
    flight: Flight,
    job: Job,
    report: dict[str, Any],
    series: tuple[list[str], Any] | None,
    model_source: str,
    model_version_id: str | None,
) -> None:
    """Replace the flight's results with this analysis's (the caller's one transaction)."""
    from navhealth.flights import series as series_mod

    _keep_previous(session, flight=flight, report=report, model_source=model_source,
                   model_version_id=model_version_id)  # fmt: skip
    kept_advisories = kept_advisory_ids(session, flight_id=flight.id)
    kept = _actions_to_relink(session, flight_id=flight.id, kept_advisories=kept_advisories)
    for table in (FlightReport, FlightResult, MetricValue, IdentifiedParameter, FlightSeries):
        session.execute(delete(table).where(table.flight_id == flight.id))
    # actions on the analysis's advisories are kept (ON DELETE SET NULL) and re-linked below
    session.execute(
        delete(Advisory).where(Advisory.flight_id == flight.id, Advisory.id.not_in(kept_advisories))
    )
    session.add(FlightReport(flight_id=flight.id, job_id=job.id, report=report))
    metric_rows = []
    for kind, section in (("channel", "channels"), ("sensor", "sensors")):
        for name, entry in (report.get(section) or {}).items():
            if not isinstance(entry, dict):
                continue
            session.add(
                FlightResult(
                    flight_id=flight.id, kind=kind, name=name, state=entry.get("state"), data=entry
                )
            )
            for metric, value in numeric_fields(entry).items():
                metric_rows.append(
                    {
                        "flight_id": flight.id,
                        "aircraft_id": flight.aircraft_id,
                        "subject": name,
                        "metric": metric,
                        "value": value,
                        "start_utc": flight.start_utc,
                    }
                )
    if metric_rows:
        session.execute(MetricValue.__table__.insert(), metric_rows)
    unit = flight.imu_serial or flight.tail
    for sensor, entry in (report.get("sensors") or {}).items():
        if not isinstance(entry, dict) or ("identified" not in entry and "acf" not in entry):
            continue
        ident = entry.get("identified") if isinstance(entry.get("identified"), dict) else None
        ci = (ident or {}).get("tau_ci_s") or [None, None]
        session.add(
            IdentifiedParameter(
                org_id=flight.org_id,
                flight_id=flight.id,
                unit_serial=unit,
                sensor=sensor,
                tau_s=(ident or {}).get("tau_s"),
                sigma=(ident or {}).get("sigma"),
                tau_ci_lo_s=ci[0],
                tau_ci_hi_s=ci[1],
                identified=ident,
                acf=entry.get("acf"),
            )
        )
    new_advisories = []
    for adv in report.get("advisories") or []:
        row = Advisory(
            id=new_id("adv"),
            flight_id=flight.id,
            sensor=adv.get("sensor"),
            severity=str(adv.get("severity", "info")),
            text=str(adv.get("text", "")),
            data=adv,
        )
        session.add(row)
        new_advisories.append(row)
    session.flush()
    _relink_actions(session, kept, new_advisories)
    if series is not None:
        cols, matrix = series
        session.add(
            FlightSeries(
                flight_id=flight.id,
                encoding=series_mod.ENCODING,
                columns=cols,
                n_rows=int(matrix.shape[0]),
                data=series_mod.encode(matrix),
            )
        )
    versions = report.get("versions") or {}
    flight.status = "analyzed"
    flight.condition = condition_of(report)
    flight.model_source = model_source
    flight.model_version_id = model_version_id
    flight.algorithm_version = versions.get("algorithm")
    flight.navhealth_version = versions.get("navhealth")
    flight.analyzed_at = utcnow()
    session.flush()
