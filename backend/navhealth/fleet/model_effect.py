"""What a sensor-model change did: the flights re-analysed under a version against their
analysis under the model before it (issue 15.4).

A flight re-analysed under another model keeps the replaced analysis's statistics in its report
(``previous_analysis``, :mod:`navhealth.flights.previous`). For each model version of an
aircraft, the flights now analysed under it that carry such a block are compared per sensor:
the mean over those flights of the per-flight mean β_S (``beta_S_mean``; 1 under a correct
model, χ²(1)) before and after, whether it moved closer to that nominal 1, and the mean of the
per-flight F_S maxima before and after. Means are over the flights that have the statistic in
both analyses, so before and after are over the same flights.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from navhealth.flights.models import Flight, FlightReport, MetricValue
from navhealth.sensor_model import SENSORS

from .model_marks import version_numbers

#: β_S's mean under a correct model (χ²(1))
BETA_NOMINAL = 1.0
#: the per-flight statistics compared
COMPARED = ("beta_S_mean", "F_S_max")


def _mean(values: Iterable[float]) -> float | None:
    v = [float(x) for x in values]
    return sum(v) / len(v) if v else None


def _finite(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def sensor_effect(pairs: dict[str, list[tuple[float, float]]]) -> dict[str, Any]:
    """One sensor's effect from its ``metric -> [(before, after), ...]`` pairs."""
    out: dict[str, Any] = {}
    for metric in COMPARED:
        ps = pairs.get(metric) or []
        out[metric] = {
            "n_flights": len(ps),
            "before": _mean(b for b, _ in ps),
            "after": _mean(a for _, a in ps),
        }
    beta = out["beta_S_mean"]
    if beta["before"] is not None and beta["after"] is not None:
        d0, d1 = abs(beta["before"] - BETA_NOMINAL), abs(beta["after"] - BETA_NOMINAL)
        out["distance_before"], out["distance_after"] = d0, d1
        out["closer_to_nominal"] = d1 < d0
    else:
        out["distance_before"] = out["distance_after"] = out["closer_to_nominal"] = None
    fs = out["F_S_max"]
    out["F_S_max_lower"] = (
        fs["after"] < fs["before"] if fs["before"] is not None and fs["after"] is not None else None
    )
    return out


def model_effects(session: Session, *, aircraft_id: str) -> dict[int, list[dict[str, Any]]]:
    """``version number -> comparisons`` of the aircraft (one per model the flights were
    analysed under before; usually one), each ``{"model_version", "compared_with":
    {"model_version", "model_source"}, "n_flights", "flights", "sensors": {sensor: effect}}``
    (see :func:`sensor_effect`). Versions no flight was re-analysed under are absent."""
    numbers = version_numbers(session, aircraft_id=aircraft_id)
    rows = session.execute(
        select(Flight.id, Flight.model_version_id, FlightReport.report["previous_analysis"])
        .join(FlightReport, FlightReport.flight_id == Flight.id)
        .where(
            Flight.aircraft_id == aircraft_id,
            Flight.model_version_id.is_not(None),
            Flight.status == "analyzed",
        )
        .order_by(Flight.start_utc, Flight.id)
    ).all()
    prev: dict[str, tuple[int | None, dict[str, Any]]] = {
        str(fid): (numbers.get(str(vid)), p) for fid, vid, p in rows if isinstance(p, dict)
    }
    if not prev:
        return {}
    now: dict[tuple[str, str, str], float] = {}
    for fid, subject, metric, value in session.execute(
        select(
            MetricValue.flight_id, MetricValue.subject, MetricValue.metric, MetricValue.value
        ).where(
            MetricValue.aircraft_id == aircraft_id,
            MetricValue.metric.in_(COMPARED),
            MetricValue.subject.in_(SENSORS),
        )
    ):
        if fid in prev and value is not None and _finite(value):
            now[(str(fid), str(subject), str(metric))] = float(value)
    groups: dict[tuple[int | None, Any, Any], list[str]] = {}
    for fid, (version, block) in prev.items():
        key = (version, block.get("model_version"), block.get("model_source"))
        groups.setdefault(key, []).append(fid)
    out: dict[int, list[dict[str, Any]]] = {}
    for (version, old_version, old_source), fids in groups.items():
        if version is None:
            continue
        sensors = {}
        for sn in SENSORS:
            pairs: dict[str, list[tuple[float, float]]] = {m: [] for m in COMPARED}
            for fid in fids:
                before = (prev[fid][1].get("sensors") or {}).get(sn) or {}
                for m in COMPARED:
                    b, a = before.get(m), now.get((fid, sn, m))
                    if b is not None and _finite(b) and a is not None:
                        pairs[m].append((float(b), a))
            sensors[sn] = sensor_effect(pairs)
        out.setdefault(version, []).append(
            {
                "model_version": version,
                "compared_with": {"model_version": old_version, "model_source": old_source},
                "n_flights": len(fids),
                "flights": fids,
                "sensors": sensors,
            }
        )
    for comps in out.values():  # the comparison over the most flights first
        comps.sort(key=lambda c: -c["n_flights"])
    return out
