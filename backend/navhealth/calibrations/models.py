"""The calibration job table: one row per (organisation, model fingerprint, profile key)."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, Float, ForeignKey, String, Text, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from navhealth.db import Base, new_id, utcnow


class CalibrationJob(Base):
    """A Monte-Carlo calibration of one model for one flight profile: ``queued -> running ->
    succeeded | failed``. The unique key makes the job its own deduplication: every flight
    that needs the calibration finds the one row (re-queued only when its block is gone)."""

    __tablename__ = "calibration_jobs"
    __table_args__ = (UniqueConstraint("org_id", "model_fingerprint", "profile_key"),)

    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=lambda: new_id("calj"))
    org_id: Mapped[str] = mapped_column(ForeignKey("orgs.id", ondelete="CASCADE"))
    #: :func:`navhealth.diagnostics.profile.model_fingerprint` of ``model``
    model_fingerprint: Mapped[str] = mapped_column(String(64))
    #: :meth:`FlightProfile.key` of the calibration profile, and the profile itself
    profile_key: Mapped[str] = mapped_column(String(64))
    profile: Mapped[dict[str, Any]] = mapped_column(JSON)
    model: Mapped[dict[str, Any]] = mapped_column(JSON)
    #: ``flight`` (analysed without a calibration) or ``adopted`` (a unit's new model)
    trigger: Mapped[str] = mapped_column(String(16))
    #: the flight or model version that asked first (plain ids: informative only)
    flight_id: Mapped[str | None] = mapped_column(String(32))
    aircraft_id: Mapped[str | None] = mapped_column(String(32))
    model_version_id: Mapped[str | None] = mapped_column(String(32))
    #: the calibration's size (settings when queued): flights, their length, first seed
    flights: Mapped[int]
    flight_s: Mapped[float] = mapped_column(Float)
    seed0: Mapped[int]
    status: Mapped[str] = mapped_column(String(16), default="queued")
    stage: Mapped[str | None] = mapped_column(String(64))
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    attempts: Mapped[int] = mapped_column(default=0)
    max_attempts: Mapped[int] = mapped_column(default=3)
    worker: Mapped[str | None] = mapped_column(String(128))
    error: Mapped[str | None] = mapped_column(Text)
    #: where the block was kept and its thresholds' summary
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    dispatched_at: Mapped[datetime | None]
    started_at: Mapped[datetime | None]
    heartbeat_at: Mapped[datetime | None]
    finished_at: Mapped[datetime | None]
