"""Everything the unit page shows of one IMU serial's likelihood identification (issue 15.5):
per sensor the prior, every healthy flight's own tau with its 95 % interval, the pooled
estimate with its interval and pooled likelihood curve, the adopted value and when (sigma
held), and the unit's model history with provenance.

Per-flight taus come from the curves the identification stored (``tau_curve_sets``, every
request of the flight under the pooled prior merged), through the same
:func:`navhealth.identification.likelihood.identify_from_likelihood` as the pooled one.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from navhealth.fleet import identify
from navhealth.fleet.models import (
    Aircraft,
    IdentificationJob,
    PooledIdentification,
    SensorModelVersion,
    TauCurveSet,
)
from navhealth.fleet.service import current_model_version
from navhealth.flights.models import Flight
from navhealth.identification.likelihood import (
    TauLikelihood,
    identify_from_likelihood,
    merge_curves,
)
from navhealth.sensor_model import SENSORS, parse_model

from .query_common import iso

#: dense points of the per-flight spline search (the pooled estimate uses the library default)
FLIGHT_DENSE = 401


def _latest_job(session: Session, *, org_id: str, serial: str) -> IdentificationJob | None:
    return session.scalar(
        select(IdentificationJob)
        .where(
            IdentificationJob.org_id == org_id,
            IdentificationJob.unit_serial == serial,
            IdentificationJob.status == "succeeded",
        )
        .order_by(IdentificationJob.finished_at.desc(), IdentificationJob.id.desc())
    )


def _curve_rows(
    session: Session, *, org_id: str, serial: str, model_hash: str | None
) -> list[TauCurveSet]:
    """The serial's stored curve sets under one prior: ``model_hash``, or (a job from before
    the hash was recorded) the hash of the newest grid pass."""
    rows = list(
        session.scalars(
            select(TauCurveSet)
            .where(TauCurveSet.org_id == org_id, TauCurveSet.unit_serial == serial)
            .order_by(TauCurveSet.created_at, TauCurveSet.id)
        )
    )
    if model_hash is None:
        grids = [r for r in rows if r.request == identify.GRID]
        model_hash = grids[-1].model_hash if grids else None
    return [r for r in rows if r.model_hash == model_hash]


def _flight_curves(rows: list[TauCurveSet]) -> dict[str, dict[str, TauLikelihood]]:
    """flight id -> sensor -> that flight's curve on the union of its stored requests."""
    out: dict[str, dict[str, TauLikelihood]] = {}
    for r in rows:
        per = out.setdefault(r.flight_id, {})
        for sensor, doc in (r.curves or {}).items():
            try:
                c = TauLikelihood.from_json(doc)
            except ValueError:
                continue  # a malformed stored curve is left out of the picture, not fatal
            per[sensor] = merge_curves(per[sensor], c) if sensor in per else c
    return out


def _flight_points(
    flights: list[Flight], curves: dict[str, dict[str, TauLikelihood]], sensor: str
) -> tuple[list[dict[str, Any]], int]:
    """Each flight's own tau (a point with its interval) and the count with no estimate."""
    points, none = [], 0
    hours = 0.0
    for f in flights:
        c = curves.get(f.id, {}).get(sensor)
        start_h = hours
        hours += (f.duration_s or 0.0) / 3600.0
        if c is None:
            continue
        ident = identify_from_likelihood(c, n_dense=FLIGHT_DENSE)
        if ident.tau_s is None:
            none += 1
            continue
        lo, hi = ident.tau_ci_s if ident.tau_ci_s else (None, None)
        points.append(
            {
                "flight": f.id,
                "flight_id": f.flight_id,
                "flight_hours": round(start_h, 4),
                "value": ident.tau_s,
                "lo": lo,
                "hi": hi,
                "state": None,
            }
        )
    return points, none


def _adoptions(versions: list[SensorModelVersion], serial: str) -> dict[str, dict[str, Any]]:
    """sensor -> its latest adoption from this serial's identifications (value and when)."""
    out: dict[str, dict[str, Any]] = {}
    for v in sorted(versions, key=lambda v: v.version):
        prov = v.provenance or {}
        if v.source != "tuned" or prov.get("unit_serial") != serial:
            continue
        model = parse_model(v.model, where=f"model version {v.version}")
        for sensor in prov.get("adopted") or []:
            out[sensor] = {
                "tau_s": float(model.axis(sensor).tau_s),
                "version": v.version,
                "at": iso(v.created_at),
            }
    return out


def unit_history(versions: list[SensorModelVersion], serial: str) -> list[dict[str, Any]]:
    """The aircraft's model versions that came from this serial's identifications."""
    out = []
    for v in sorted(versions, key=lambda v: -v.version):
        prov = v.provenance or {}
        if prov.get("unit_serial") != serial:
            continue
        out.append(
            {
                "version": v.version,
                "source": v.source,
                "created_at": iso(v.created_at),
                "adopted": list(prov.get("adopted") or []),
                "n_flights": len(prov.get("flights") or []),
                "method": prov.get("method"),
                "job": prov.get("identification_job"),
                "code_version": prov.get("code_version"),
                "algorithm": prov.get("algorithm"),
            }
        )
    return out


def unit_view(session: Session, *, org_id: str, serial: str) -> dict[str, Any]:
    """The unit page's data; raises :class:`navhealth.errors.NotFound` for an unknown serial.

    Returns
    -------
    dict
        ``serial``, ``aircraft`` (tail), ``healthy``/``excluded`` flight counts and
        ``hours``; ``job`` (the latest succeeded identification: id, when, flights); per
        IMU sensor in ``sensors``: ``prior_tau_s``, ``current_tau_s`` and ``sigma`` (held),
        ``pooled`` (tau, interval, quality, the pooled curve), ``adopted`` (value, version,
        when) and ``points`` (each flight's tau with its interval), ``not_identified``;
        ``history`` (:func:`unit_history`).
    """
    aircraft: Aircraft = identify.serial_aircraft(session, org_id=org_id, serial=serial)
    unit = identify.unit_flights(session, org_id=org_id, serial=serial)
    job = _latest_job(session, org_id=org_id, serial=serial)
    result = (job.result if job else None) or {}
    rows = _curve_rows(
        session, org_id=org_id, serial=serial, model_hash=result.get("prior_model_hash")
    )
    curves = _flight_curves(rows)
    pooled = {
        p.sensor: p
        for p in session.scalars(
            select(PooledIdentification).where(
                PooledIdentification.org_id == org_id, PooledIdentification.unit_serial == serial
            )
        )
    }
    versions = list(
        session.scalars(
            select(SensorModelVersion).where(SensorModelVersion.aircraft_id == aircraft.id)
        )
    )
    adopted = _adoptions(versions, serial)
    current = current_model_version(session, aircraft_id=aircraft.id)
    model = parse_model(current.model) if current is not None else unit.prior
    prior_taus = result.get("prior_taus_s") or {}
    sensors = []
    for s in SENSORS:
        points, none = _flight_points(unit.healthy, curves, s)
        p = pooled.get(s)
        block = (p.data if p else None) or {}
        curve = block.get("likelihood")
        sensors.append(
            {
                "sensor": s,
                "prior_tau_s": prior_taus.get(s, float(unit.prior.axis(s).tau_s)),
                "current_tau_s": float(model.axis(s).tau_s),
                "sigma": float(model.axis(s).bias_sigma),
                "pooled": {
                    "tau_s": p.tau_s if p else None,
                    "tau_ci_s": [p.tau_ci_lo_s, p.tau_ci_hi_s] if p else [None, None],
                    "quality": block.get("quality"),
                    "reason": block.get("reason"),
                    "n_flights": p.n_flights if p else 0,
                    "updated_at": iso(p.updated_at) if p else None,
                    "curve": curve,
                },
                "adopted": adopted.get(s),
                "points": points,
                "not_identified": none,
            }
        )
    return {
        "serial": serial,
        "aircraft": aircraft.tail,
        "healthy": len(unit.healthy),
        "excluded": len(unit.excluded),
        "hours": unit.hours,
        "job": (
            {"id": job.id, "finished_at": iso(job.finished_at), "n_flights": job.n_flights}
            if job
            else None
        ),
        "sensors": sensors,
        "history": unit_history(versions, serial),
    }
