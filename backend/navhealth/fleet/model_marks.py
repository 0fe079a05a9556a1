"""The sensor-model version of every trend point, and where it changes along a trend.

A flight's analysis used the aircraft's model version ``flights.model_version_id`` (source
``aircraft``), or an explicit, manifest or default model (``flights.model_source``, no
version). Trend points carry both (``model_version``: the version number or None,
``model_source``); a *model change* is a point whose model differs from the point before it
(the REST trend's ``model_changes``, the figures' vertical marks).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from .models import SensorModelVersion


def version_numbers(session: Session, *, aircraft_id: str) -> dict[str, int]:
    """``model version id -> version number`` of the aircraft's versions."""
    return dict(
        session.execute(
            select(SensorModelVersion.id, SensorModelVersion.version).where(
                SensorModelVersion.aircraft_id == aircraft_id
            )
        ).all()
    )


def point_model(
    version_id: str | None, source: str | None, numbers: Mapping[str, int]
) -> dict[str, Any]:
    """The ``model_version`` and ``model_source`` fields of a trend point."""
    return {
        "model_version": numbers.get(version_id) if version_id else None,
        "model_source": source,
    }


def model_changes(points: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Where the model changes along ``points`` (in flight order): one entry per point whose
    ``(model_version, model_source)`` differs from the previous point's, with the flight hours
    it starts at and the model before it. Points not analysed yet (no source) are skipped."""
    out: list[dict[str, Any]] = []
    before: tuple[Any, Any] | None = None
    for p in points:
        key = (p.get("model_version"), p.get("model_source"))
        if key[1] is None:
            continue
        if before is not None and key != before:
            out.append(
                {
                    "flight": p.get("flight"),
                    "flight_hours": p.get("flight_hours"),
                    "model_version": key[0],
                    "model_source": key[1],
                    "previous_model_version": before[0],
                    "previous_model_source": before[1],
                }
            )
        before = key
    return out
