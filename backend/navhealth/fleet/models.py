"""Tables of aircraft, installed sensor units, pooled identification and model versions."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, ForeignKey, Index, String, UniqueConstraint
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
