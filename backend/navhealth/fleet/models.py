"""Tables of aircraft, installed sensor units, pooled identification, model versions, and
the likelihood identification of a unit (its jobs and the flights' tau curves)."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, Float, ForeignKey, Index, String, Text, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from navhealth.db import Base, new_id, utcnow


class Aircraft(Base):
    __tablename__ = "aircraft"
    __table_args__ = (UniqueConstraint("org_id", "tail"),)

    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=lambda: new_id("ac"))
    org_id: Mapped[str] = mapped_column(ForeignKey("orgs.id", ondelete="CASCADE"), index=True)
    tail: Mapped[str] = mapped_column(String(64))
    aircraft_type: Mapped[str | None] = mapped_column(String(100))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class SensorUnit(Base):
    """An installed unit (``imu``/``gnss``) by serial; a replacement starts a trend segment."""

    __tablename__ = "sensor_units"
    __table_args__ = (Index("ix_sensor_units_aircraft_kind", "aircraft_id", "kind"),)

    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=lambda: new_id("su"))
    aircraft_id: Mapped[str] = mapped_column(ForeignKey("aircraft.id", ondelete="CASCADE"))
    kind: Mapped[str] = mapped_column(String(16))
    serial: Mapped[str] = mapped_column(String(100))
    #: start time (UTC) of the first flight with this unit, or when an engineer recorded it
    installed_at: Mapped[datetime]
    removed_at: Mapped[datetime | None] = mapped_column(default=None)
    #: ``log`` (a changed serial seen in a flight) or ``engineer``
    source: Mapped[str] = mapped_column(String(16), default="log")
    recorded_by: Mapped[str | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))


class SensorModelVersion(Base):
    """A sensor model adopted for an aircraft, with how it came to be.

    The aircraft's current model is its highest ``version``; flights record the version used.
    """

    __tablename__ = "sensor_model_versions"
    __table_args__ = (UniqueConstraint("aircraft_id", "version"),)

    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=lambda: new_id("smv"))
    aircraft_id: Mapped[str] = mapped_column(ForeignKey("aircraft.id", ondelete="CASCADE"))
    version: Mapped[int]
    model: Mapped[dict[str, Any]] = mapped_column(JSON)
    #: ``tuned`` (tuning rules accepted pooled identification), ``manual``
    source: Mapped[str] = mapped_column(String(16))
    provenance: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    decisions: Mapped[list[Any]] = mapped_column(JSON, default=list)
    #: the flight whose analysis triggered the tuning (plain id: flights reference versions)
    created_from_flight_id: Mapped[str | None] = mapped_column(String(32))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class PooledIdentification(Base):
    """Identification of one sensor pooled over the flights of one unit serial."""

    __tablename__ = "pooled_identifications"
    __table_args__ = (UniqueConstraint("org_id", "unit_serial", "sensor"),)

    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=lambda: new_id("pid"))
    org_id: Mapped[str] = mapped_column(ForeignKey("orgs.id", ondelete="CASCADE"))
    aircraft_id: Mapped[str] = mapped_column(ForeignKey("aircraft.id", ondelete="CASCADE"))
    unit_serial: Mapped[str] = mapped_column(String(100))
    sensor: Mapped[str] = mapped_column(String(16))
    n_flights: Mapped[int]
    tau_s: Mapped[float | None]
    sigma: Mapped[float | None]
    tau_ci_lo_s: Mapped[float | None]
    tau_ci_hi_s: Mapped[float | None]
    #: the pooled ``identified`` block as the identification library returned it
    data: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    flight_ids: Mapped[list[str]] = mapped_column(JSON, default=list)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)


class TauCurveSet(Base):
    """One flight's innovation log-likelihood curves over tau (``navhealth.tau-likelihood/1``).

    One row per flight, model and request: ``request`` is ``grid`` for the coarse grid of
    every sensor (the first pass) or the key of a refinement's tau values. ``model_hash``
    covers only what the filter uses (:func:`navhealth.fleet.identify.filter_model_hash`), so
    a tuned version with the same taus finds the rows its adoption round computed.
    """

    __tablename__ = "tau_curve_sets"
    __table_args__ = (
        UniqueConstraint("flight_id", "model_hash", "request"),
        Index("ix_tau_curve_sets_unit", "org_id", "unit_serial"),
    )

    id: Mapped[int] = mapped_column(primary_key=True, autoincrement=True)
    org_id: Mapped[str] = mapped_column(ForeignKey("orgs.id", ondelete="CASCADE"))
    flight_id: Mapped[str] = mapped_column(ForeignKey("flights.id", ondelete="CASCADE"))
    unit_serial: Mapped[str] = mapped_column(String(100))
    model_hash: Mapped[str] = mapped_column(String(64))
    request: Mapped[str] = mapped_column(String(64))
    #: sensor -> ``navhealth.tau-likelihood/1`` document
    curves: Mapped[dict[str, Any]] = mapped_column(JSON)
    #: wall time of the re-filtering [s]
    seconds: Mapped[float | None]
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class IdentificationJob(Base):
    """A likelihood identification of one unit serial: ``queued -> running -> succeeded |
    failed``; its passes fan out one task per flight (``tau_curve_sets`` hold their results)."""

    __tablename__ = "identification_jobs"
    __table_args__ = (Index("ix_identification_jobs_unit", "org_id", "unit_serial"),)

    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=lambda: new_id("idj"))
    org_id: Mapped[str] = mapped_column(ForeignKey("orgs.id", ondelete="CASCADE"))
    aircraft_id: Mapped[str] = mapped_column(ForeignKey("aircraft.id", ondelete="CASCADE"))
    unit_serial: Mapped[str] = mapped_column(String(100))
    #: ``engineer`` (POST .../identify) or ``hours`` (NAVHEALTH_IDENTIFY_AFTER_HOURS)
    trigger: Mapped[str] = mapped_column(String(16))
    status: Mapped[str] = mapped_column(String(16), default="queued")
    stage: Mapped[str | None] = mapped_column(String(64))
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    #: healthy flights pooled and their flight-hours when the job was created
    n_flights: Mapped[int] = mapped_column(default=0)
    flight_hours: Mapped[float] = mapped_column(Float, default=0.0)
    #: per-flight tasks asked for so far over all passes, and those done
    tasks_total: Mapped[int] = mapped_column(default=0)
    tasks_done: Mapped[int] = mapped_column(default=0)
    passes: Mapped[int] = mapped_column(default=0)
    attempts: Mapped[int] = mapped_column(default=0)
    max_attempts: Mapped[int] = mapped_column(default=3)
    error: Mapped[str | None] = mapped_column(Text)
    #: adopted sensors, final taus, the new model version (if any)
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    model_version_id: Mapped[str | None] = mapped_column(String(32))
    created_by: Mapped[str | None] = mapped_column(String(32))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    dispatched_at: Mapped[datetime | None]
    started_at: Mapped[datetime | None]
    heartbeat_at: Mapped[datetime | None]
    finished_at: Mapped[datetime | None]
