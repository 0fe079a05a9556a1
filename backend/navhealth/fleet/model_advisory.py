"""The ``model updated`` advisory: an adopted sensor model announced in the advisory lifecycle.

When a unit's identification adopts a new tau (:mod:`navhealth.fleet.identify_tasks`), one
advisory per adopted sensor is put on the unit's latest healthy flight, so that it appears
among the aircraft's advisories, counts as open on the fleet page until an engineer
acknowledges it, and carries its actions like any other. It is not an analysis product:
re-analysing the flight keeps it (:data:`navhealth.flights.models.KEPT_ADVISORY_KINDS`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from sqlalchemy.orm import Session

from navhealth.flights.models import Advisory, Flight
from navhealth.sensor_model import SensorModel

KIND = "model_updated"


def _num(x: float | None) -> str:
    return "-" if x is None else f"{x:.4g}"


def advisory_text(data: Mapping[str, Any]) -> str:
    """The advisory in English from its data (the dashboard words it in other languages)."""
    lo, hi = (data.get("tau_ci_s") or [None, None])[:2]
    return (
        f"{data['sensor']} of IMU {data['unit_serial']}: sensor model updated to"
        f" v{data['version']}: tau {_num(data['tau_from_s'])} s -> {_num(data['tau_to_s'])} s"
        f" (95 % {_num(lo)}-{_num(hi)} s) from {data['n_flights']} healthy flights;"
        " sigma held. Later flights are judged under it."
    )


def add_model_updated(
    session: Session,
    *,
    flight: Flight,
    unit_serial: str,
    version: int,
    changed: Sequence[str],
    prior: SensorModel,
    adopted: SensorModel,
    n_flights: int,
) -> list[Advisory]:
    """One ``model_updated`` advisory per sensor whose tau the version changed.

    Parameters
    ----------
    flight : Flight
        The unit's latest healthy flight: the advisory is listed with it.
    unit_serial, version : str, int
        The IMU serial identified and the aircraft's new model version number.
    changed : sequence of str
        Sensors whose tau differs between ``prior`` and ``adopted``.
    prior, adopted : SensorModel
        The model the flights were pooled under and the one adopted.
    n_flights : int
        Healthy flights the identification pooled.
    """
    rows = []
    for sensor in changed:
        ident = (adopted.identified or {}).get(sensor) or {}
        data = {
            "kind": KIND,
            "sensor": sensor,
            "state": None,
            "unit_serial": unit_serial,
            "version": int(version),
            "tau_from_s": float(prior.axis(sensor).tau_s),
            "tau_to_s": float(adopted.axis(sensor).tau_s),
            "tau_ci_s": list(ident.get("tau_ci_s") or [None, None]),
            "n_flights": int(n_flights),
        }
        row = Advisory(
            flight_id=flight.id,
            sensor=sensor,
            severity="info",
            text=advisory_text(data),
            data=data,
        )
        session.add(row)
        rows.append(row)
    session.flush()
    return rows
