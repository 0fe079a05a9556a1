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
    #: the aircraft's sensor-model version the flight was analysed under (None: not a version)
    model_version: int | None = None
    #: which model it was: aircraft (a version) | explicit | manifest | default
    model_source: str | None = None


class ModelChange(BaseModel):
    """A point of the trend whose sensor model differs from the point before it."""

    flight: str
    flight_hours: float | None
    model_version: int | None
    model_source: str | None
    previous_model_version: int | None
    previous_model_source: str | None


class StatPrognosisOut(BaseModel):
    """One statistic's degradation model: a straight line over flight hours to its limit."""

    statistic: str  #: F_S_max | bias_mean
    #: to_limit | beyond | no_trend | too_few (insufficient data: see ``reason``)
    status: str
    hours: float | None  #: predicted flight hours from the latest point to the limit
    hours_lo: float | None  #: 95 % interval; with to_limit, hours_hi None = no upper bound
    hours_hi: float | None
    slope_per_h: float | None
    slope_se_per_h: float | None
    n: int  #: points in the fit
    segment_flights: int  #: flights of the current trend segment
    limit: float | None  #: the limit aimed at (a bias limit carries the side's sign)
    limit_name: str | None  #: degraded | failed (F_S), bias (±limit_sigma bias_sigma)
    #: too_few's reason: no_points | few_points | no_spread | no_limit
    reason: str | None


class BiasPrognosisOut(StatPrognosisOut):
    bias_limit: float | None  #: limit_sigma x the current sensor model's bias_sigma
    limit_sigma: float


class SensorPrognosisOut(StatPrognosisOut):
    """The sensor's prognosis: the nearer crossing of its two statistics, and both."""

    F_S_max: StatPrognosisOut
    bias_mean: BiasPrognosisOut


class TrendOut(BaseModel):
    tail: str
    sensor: str
    metric: str
    tolerance: float | None
    points: list[TrendPoint]
    replacements: list[dict[str, Any]]
    model_changes: list[ModelChange] = []
    #: an IMU sensor's prognosis (issue 17.4); absent for a GNSS channel
    prognosis: SensorPrognosisOut | None = None


class FlightPage(BaseModel):
    tail: str
    total: int
    limit: int
    offset: int
    flights: list[Any]


class ReprocessOut(BaseModel):
    tail: str
    jobs: list[str]


class IdentificationJobOut(BaseModel):
    """A likelihood identification of one unit serial and its progress."""

    id: str
    unit_serial: str
    tail: str | None = None
    trigger: str
    status: str
    stage: str | None
    progress: float
    n_flights: int
    flight_hours: float
    passes: int
    tasks_total: int
    tasks_done: int
    attempts: int
    max_attempts: int
    error: str | None
    result: dict[str, Any] | None
    model_version: str | None
    created_at: str | None
    started_at: str | None
    finished_at: str | None

    @classmethod
    def of(cls, job: Any, tail: str | None = None) -> IdentificationJobOut:
        from navhealth.flights.service import iso

        return cls(
            id=job.id,
            unit_serial=job.unit_serial,
            tail=tail,
            trigger=job.trigger,
            status=job.status,
            stage=job.stage,
            progress=job.progress or 0.0,
            n_flights=job.n_flights,
            flight_hours=job.flight_hours,
            passes=job.passes,
            tasks_total=job.tasks_total,
            tasks_done=job.tasks_done,
            attempts=job.attempts,
            max_attempts=job.max_attempts,
            error=job.error,
            result=job.result,
            model_version=job.model_version_id,
            created_at=iso(job.created_at),
            started_at=iso(job.started_at),
            finished_at=iso(job.finished_at),
        )
