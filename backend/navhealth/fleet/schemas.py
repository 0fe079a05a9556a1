"""Response bodies of the aircraft endpoints (the nested parts stay plain JSON objects)."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel


class AircraftSummary(BaseModel):
    tail: str
    aircraft_type: str | None
    flights: int
    last_flight: str | None
    last_flight_utc: str | None
    condition: str | None
    condition_flight: str | None
    sensors: dict[str, str | None]
    advisories: int
    model_version: int | None


class UnitOut(BaseModel):
    kind: str
    serial: str
    installed_at: str | None
    removed_at: str | None
    source: str


class AircraftDetail(AircraftSummary):
    units: list[UnitOut]


class TrendPoint(BaseModel):
    flight: str
    flight_id: str
    start_utc: str | None
    flight_hours: float | None
    value: float | None
    state: str | None
    unit_serial: str | None


class TrendOut(BaseModel):
    tail: str
    sensor: str
    metric: str
    tolerance: float | None
    points: list[TrendPoint]
    replacements: list[dict[str, Any]]


class FlightPage(BaseModel):
    tail: str
    total: int
    limit: int
    offset: int
    flights: list[Any]


class ReprocessOut(BaseModel):
    tail: str
    jobs: list[str]
