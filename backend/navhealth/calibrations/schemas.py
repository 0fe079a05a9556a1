"""The calibration job as the API shows it."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel

from navhealth.flights.service import iso


class CalibrationJobOut(BaseModel):
    id: str
    status: str
    progress: float
    stage: str | None
    model_fingerprint: str
    profile_key: str
    profile: dict[str, Any]
    trigger: str
    flights: int
    flight_s: float
    seed0: int
    attempts: int
    max_attempts: int
    error: str | None
    result: dict[str, Any] | None
    created_at: str | None
    finished_at: str | None

    @classmethod
    def of(cls, job: Any) -> CalibrationJobOut:
        return cls(
            id=job.id, status=job.status, progress=job.progress or 0.0, stage=job.stage,
            model_fingerprint=job.model_fingerprint, profile_key=job.profile_key,
            profile=job.profile, trigger=job.trigger, flights=job.flights,
            flight_s=job.flight_s, seed0=job.seed0, attempts=job.attempts,
            max_attempts=job.max_attempts, error=job.error, result=job.result,
            created_at=iso(job.created_at), finished_at=iso(job.finished_at),
        )  # fmt: skip
