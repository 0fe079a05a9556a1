"""Per-flight verdicts of the sensors for the trend pages: decision, own level, relation.

Shared by the aircraft page (every trend point is marked) and the fleet page (the prognosis of
every tail): both read the decision's state and its relation fields (``affected_by``,
``secondary_to``) straight from the stored report entries with a JSON path, and each flight's
F_S tolerances from the stored metrics, in bulk (see :mod:`.point_states` for what is drawn).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

from sqlalchemy import select
from sqlalchemy.orm import Session

from navhealth.flights.models import Flight, FlightReport, FlightResult

from .point_states import Relation, drawn_category, own_level, relation_of
from .query_common import core_rows
from .trends import Prognosis, prognosis, segment_start

#: the per-flight F_S tolerances, as stored among a sensor's metrics
TOLERANCE_METRICS = {"tolerances.F_S_degraded": "degraded", "tolerances.F_S_failed": "failed"}

__all__ = [
    "TOLERANCE_METRICS",
    "Verdict",
    "flight_verdicts",
    "insufficient_flights",
    "mark_sensor_points",
    "point_hours",
    "segment_points",
    "sensor_prognosis",
]


class Verdict(NamedTuple):
    """One stored result of a flight: the decision's state and the relation it reports."""

    state: str | None
    relation: Relation | None
    insufficient: bool = False


def flight_verdicts(
    session: Session, *where: Any, related_only: bool = False
) -> dict[tuple[str, str], Verdict]:
    """``(flight id, sensor or channel) -> Verdict`` of the stored results matching ``where``
    (conditions on :class:`Flight`, e.g. ``Flight.aircraft_id == x``); with ``related_only``
    only the results that name a relation or say ``insufficient_data`` (what the fleet page's
    prognosis leaves out)."""
    data = FlightResult.data
    if related_only:
        where = (
            *where,
            data["affected_by"].as_string().is_not(None)
            | data["secondary_to"].as_string().is_not(None)
            | data["insufficient_data"].as_boolean().is_(True),
        )
    stmt = (
        select(
            FlightResult.flight_id,
            FlightResult.name,
            FlightResult.state,
            data["affected_by"].as_string(),
            data["secondary_to"].as_string(),
            data["insufficient_data"].as_boolean(),
        )
        .join(Flight, Flight.id == FlightResult.flight_id)
        .where(*where)
    )
    return {
        (fid, name): Verdict(state, relation_of(aff, sec), bool(insufficient))
        for fid, name, state, aff, sec, insufficient in core_rows(session, stmt)
    }


def insufficient_flights(session: Session, *where: Any) -> set[str]:
    """Ids of the flights matching ``where`` whose report says ``insufficient_data``."""
    flag = FlightReport.report["insufficient_data"].as_boolean()
    stmt = (
        select(FlightReport.flight_id)
        .join(Flight, Flight.id == FlightReport.flight_id)
        .where(*where, flag.is_(True))
    )
    return {fid for (fid,) in core_rows(session, stmt)}


def mark_sensor_points(
    series: Mapping[str, Sequence[dict[str, Any]]],
    *,
    sensor: str,
    verdicts: Mapping[tuple[str, str], Verdict],
    tolerances: Mapping[tuple[str, str], Mapping[str, float | None]],
    limits: Sequence[tuple[str, float]],
) -> None:
    """Add ``level``, ``relation``, ``insufficient`` and ``drawn`` to every point of a sensor.

    Parameters
    ----------
    series : mapping
        Metric -> points (``flight``, ``value``, ``state``) of ``sensor``; ``F_S_max`` gives
        the level every metric of the same flight shares.
    verdicts : mapping
        :func:`flight_verdicts`.
    tolerances : mapping
        ``(flight id, sensor) -> {"degraded": x, "failed": y}``: that flight's F_S
        tolerances (the ones its decision used).
    limits : sequence of (name, value)
        The tolerances drawn on the page, for flights that stored none.
    """
    fallback = dict(limits)
    level_of: dict[str, str | None] = {}
    for p in series.get("F_S_max", ()):
        tol = tolerances.get((p["flight"], sensor)) or fallback
        level_of[p["flight"]] = own_level(p["value"], tol.get("degraded"), tol.get("failed"))
    for pts in series.values():
        for p in pts:
            v = verdicts.get((p["flight"], sensor))
            relation = v.relation if v else None
            level = level_of.get(p["flight"])
            p["level"] = level
            p["relation"] = relation
            p["insufficient"] = bool(v and v.insufficient)
            p["drawn"] = drawn_category(p.get("state"), level, relation, p["insufficient"])


def segment_points(
    points: Sequence[Mapping[str, Any]], *, breaks: Sequence[float]
) -> list[Mapping[str, Any]]:
    """The points of a sensor's trend that its prognosis fits (any statistic: F_S, bias).

    The segment starts at the latest unit replacement (``breaks``, flight hours); a flight
    whose result the decision explained by another sensor (``affected_by``) is left out: it
    is that sensor's fault, not this one's trend; so is a flight whose result says
    ``insufficient_data`` (``insufficient``: too short or too quiet to judge the sensor, its
    statistic says nothing about the trend).
    """
    start = segment_start([p["flight_hours"] for p in points], breaks)
    return [
        p
        for p in points[start:]
        if not (p.get("relation") is not None and p["relation"].kind == "affected_by")
        and not p.get("insufficient")
    ]


def point_hours(
    points: Sequence[Mapping[str, Any]], duration_h: Mapping[str, float]
) -> list[float]:
    """Each point's abscissa for a prognosis: the flight's end (the hours flown when its
    statistic was known)."""
    return [p["flight_hours"] + duration_h.get(p["flight"], 0.0) for p in points]


def sensor_prognosis(
    fs_points: Sequence[Mapping[str, Any]],
    *,
    breaks: Sequence[float],
    limits: Sequence[tuple[str, float]],
    duration_h: Mapping[str, float],
) -> tuple[Prognosis, int]:
    """The F_S prognosis of one sensor over its current trend segment, and the points used.

    The points are :func:`segment_points` (current segment, ``affected_by`` flights left
    out), each placed at its flight's end (:func:`point_hours`).
    """
    seg = segment_points(fs_points, breaks=breaks)
    prog = prognosis(point_hours(seg, duration_h), [p["value"] for p in seg], limits)
    return prog, len(seg)
