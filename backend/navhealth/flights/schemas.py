"""Response bodies of the flights and jobs endpoints."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel

from .models import Flight, Job


def _iso(dt: Any) -> str | None:
    from .service import iso

    return iso(dt)


class UploadOut(BaseModel):
    flight: str
    job: str
    duplicate: bool = False


class JobOut(BaseModel):
    id: str
    flight: str
    status: str
    progress: float
    stage: str | None
    error: str | None
    attempts: int
    max_attempts: int
    created_at: str | None
    started_at: str | None
    finished_at: str | None
    duration_s: float | None

    @classmethod
    def of(cls, job: Job) -> JobOut:
        return cls(
            id=job.id,
            flight=job.flight_id,
            status=job.status,
            progress=job.progress,
            stage=job.stage,
            error=job.error,
            attempts=job.attempts,
            max_attempts=job.max_attempts,
            created_at=_iso(job.created_at),
            started_at=_iso(job.started_at),
            finished_at=_iso(job.finished_at),
            duration_s=job.duration_s,
        )


class FlightOut(BaseModel):
    id: str
    tail: str
    flight_id: str
    start_utc: str | None
    duration_s: float
    sha256: str
    size_bytes: int
    format: str
    imu_serial: str | None
    gnss_serial: str | None
    status: str
    condition: str | None
    model_source: str | None
    model_version: str | None
    algorithm_version: str | None
    navhealth_version: str | None
    created_at: str | None
    analyzed_at: str | None
    job: str | None = None
    #: the uploaded file's own name (None: the client sent none, or uploaded before it was kept)
    file_name: str | None = None

    @classmethod
    def of(cls, f: Flight, job: Job | None = None) -> FlightOut:
        return cls(
            id=f.id,
            tail=f.tail,
            flight_id=f.flight_id,
            start_utc=_iso(f.start_utc),
            duration_s=f.duration_s,
            sha256=f.sha256,
            size_bytes=f.size_bytes,
            format=f.format,
            imu_serial=f.imu_serial,
            gnss_serial=f.gnss_serial,
            status=f.status,
            condition=f.condition,
            model_source=f.model_source,
            model_version=f.model_version_id,
            algorithm_version=f.algorithm_version,
            navhealth_version=f.navhealth_version,
            created_at=_iso(f.created_at),
            analyzed_at=_iso(f.analyzed_at),
            job=job.id if job else None,
            file_name=f.file_name,
        )


class ActionIn(BaseModel):
    kind: str  # acknowledge | maintenance
    note: str | None = None


class ActionOut(BaseModel):
    id: str
    #: the advisory it is linked to now (re-linked on re-analysis; None: no matching advisory)
    advisory: str | None
    kind: str
    note: str | None
    user: str | None
    created_at: str | None
    flight: str | None = None
    sensor: str | None = None
    #: the advisory as it was when the action was recorded (sensor, severity, state, text)
    advisory_at_action: dict[str, Any] | None = None
    #: when a re-analysis last moved the action to a new advisory
    relinked_at: str | None = None

    @classmethod
    def of(cls, act: Any) -> ActionOut:
        return cls(
            id=act.id,
            advisory=act.advisory_id,
            kind=act.kind,
            note=act.note,
            user=act.user_id,
            created_at=_iso(act.created_at),
            flight=act.flight_id,
            sensor=act.sensor,
            advisory_at_action=act.advisory_data,
            relinked_at=_iso(act.relinked_at),
        )
