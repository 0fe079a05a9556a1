"""Tables of flights, jobs and per-flight results.

Results of one analysis: the whole report JSON (``flight_reports``), one row per channel and
per sensor with its state and statistics (``flight_results``), every numeric statistic as a
long-format row for trend queries (``metric_values``, indexed by aircraft x subject x metric x
flight start), identified parameters (``identified_parameters``), advisories, and the figure
time series (``flight_series``, see :mod:`navhealth.flights.series` for the encoding).
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import (
    JSON,
    CheckConstraint,
    Float,
    ForeignKey,
    Index,
    LargeBinary,
    String,
    Text,
    UniqueConstraint,
    event,
    select,
)
from sqlalchemy.orm import Mapped, mapped_column

from navhealth.db import Base, new_id, utcnow

JOB_STATES = ("queued", "running", "succeeded", "failed")


class Flight(Base):
    __tablename__ = "flights"
    __table_args__ = (
        UniqueConstraint("org_id", "tail", "flight_id"),
        UniqueConstraint("org_id", "sha256"),
        Index("ix_flights_aircraft_start", "aircraft_id", "start_utc"),
    )

    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=lambda: new_id("fl"))
    org_id: Mapped[str] = mapped_column(ForeignKey("orgs.id", ondelete="CASCADE"))
    aircraft_id: Mapped[str] = mapped_column(ForeignKey("aircraft.id", ondelete="CASCADE"))
    tail: Mapped[str] = mapped_column(String(64))
    flight_id: Mapped[str] = mapped_column(String(128))
    start_utc: Mapped[datetime]
    duration_s: Mapped[float]
    sha256: Mapped[str] = mapped_column(String(64))
    size_bytes: Mapped[int]
    format: Mapped[str] = mapped_column(String(64))
    imu_serial: Mapped[str | None] = mapped_column(String(100))
    gnss_serial: Mapped[str | None] = mapped_column(String(100))
    #: form fields given with the upload (tail, flight_id, start_utc), to re-read the file alike
    read_options: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    #: an explicit sensor model given with the upload (highest precedence), or None
    explicit_model: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    #: queued | running | analyzed | failed (mirrors the latest job)
    status: Mapped[str] = mapped_column(String(16), default="queued")
    #: which model the last analysis used: explicit | aircraft | manifest | default
    model_source: Mapped[str | None] = mapped_column(String(16))
    model_version_id: Mapped[str | None] = mapped_column(
        ForeignKey("sensor_model_versions.id", ondelete="SET NULL")
    )
    algorithm_version: Mapped[str | None] = mapped_column(String(32))
    navhealth_version: Mapped[str | None] = mapped_column(String(32))
    #: overall condition of the last analysis: serviceable | degraded | failed
    condition: Mapped[str | None] = mapped_column(String(16))
    uploaded_by: Mapped[str | None] = mapped_column(String(32))
    #: the uploaded file's own name (multipart filename or ``X-File-Name``), when it had one
    file_name: Mapped[str | None] = mapped_column(String(255))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    analyzed_at: Mapped[datetime | None]


class Job(Base):
    """One analysis of one flight: ``queued -> running -> succeeded | failed``."""

    __tablename__ = "jobs"
    __table_args__ = (
        CheckConstraint(
            "status IN ('queued', 'running', 'succeeded', 'failed')", name="status_known"
        ),
        Index("ix_jobs_status", "status"),
        Index("ix_jobs_flight", "flight_id"),
    )

    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=lambda: new_id("job"))
    org_id: Mapped[str] = mapped_column(ForeignKey("orgs.id", ondelete="CASCADE"))
    flight_id: Mapped[str] = mapped_column(ForeignKey("flights.id", ondelete="CASCADE"))
    kind: Mapped[str] = mapped_column(String(16), default="analyze")
    status: Mapped[str] = mapped_column(String(16), default="queued")
    attempts: Mapped[int] = mapped_column(default=0)
    max_attempts: Mapped[int] = mapped_column(default=3)
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    stage: Mapped[str | None] = mapped_column(String(32))
    error: Mapped[str | None] = mapped_column(Text)
    #: host:pid:nonce of the process running it (``@local-<runner id>`` from a local pool)
    worker: Mapped[str | None] = mapped_column(String(100))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    dispatched_at: Mapped[datetime | None]
    started_at: Mapped[datetime | None]
    heartbeat_at: Mapped[datetime | None]
    finished_at: Mapped[datetime | None]
    #: wall time of the successful attempt's analysis [s]
    duration_s: Mapped[float | None]


class FlightReport(Base):
    """The whole ``navhealth.report/1`` document of a flight's latest analysis."""

    __tablename__ = "flight_reports"

    flight_id: Mapped[str] = mapped_column(
        ForeignKey("flights.id", ondelete="CASCADE"), primary_key=True
    )
    job_id: Mapped[str] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"))
    report: Mapped[dict[str, Any]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class FlightResult(Base):
    """One channel's or one sensor's entry of a report: its state and statistics."""

    __tablename__ = "flight_results"
    __table_args__ = (UniqueConstraint("flight_id", "kind", "name"),)

    id: Mapped[int] = mapped_column(primary_key=True, autoincrement=True)
    flight_id: Mapped[str] = mapped_column(ForeignKey("flights.id", ondelete="CASCADE"))
    kind: Mapped[str] = mapped_column(String(8))  # channel | sensor
    name: Mapped[str] = mapped_column(String(32))
    state: Mapped[str | None] = mapped_column(String(16))
    data: Mapped[dict[str, Any]] = mapped_column(JSON)


class MetricValue(Base):
    """A numeric statistic of one flight (``subject`` a sensor or channel, ``metric`` dotted)."""

    __tablename__ = "metric_values"
    __table_args__ = (
        Index("ix_metric_values_trend", "aircraft_id", "subject", "metric", "start_utc"),
        Index("ix_metric_values_flight", "flight_id"),
    )

    id: Mapped[int] = mapped_column(primary_key=True, autoincrement=True)
    flight_id: Mapped[str] = mapped_column(ForeignKey("flights.id", ondelete="CASCADE"))
    aircraft_id: Mapped[str] = mapped_column(ForeignKey("aircraft.id", ondelete="CASCADE"))
    subject: Mapped[str] = mapped_column(String(32))
    metric: Mapped[str] = mapped_column(String(64))
    value: Mapped[float | None] = mapped_column(Float)
    start_utc: Mapped[datetime]


class IdentifiedParameter(Base):
    """A sensor's Gauss-Markov parameters identified on one flight (and its ACF for pooling)."""

    __tablename__ = "identified_parameters"
    __table_args__ = (
        UniqueConstraint("flight_id", "sensor"),
        Index("ix_identified_parameters_unit", "org_id", "unit_serial", "sensor"),
    )

    id: Mapped[int] = mapped_column(primary_key=True, autoincrement=True)
    org_id: Mapped[str] = mapped_column(ForeignKey("orgs.id", ondelete="CASCADE"))
    flight_id: Mapped[str] = mapped_column(ForeignKey("flights.id", ondelete="CASCADE"))
    unit_serial: Mapped[str] = mapped_column(String(100))
    sensor: Mapped[str] = mapped_column(String(16))
    tau_s: Mapped[float | None]
    sigma: Mapped[float | None]
    tau_ci_lo_s: Mapped[float | None]
    tau_ci_hi_s: Mapped[float | None]
    identified: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    acf: Mapped[dict[str, Any] | None] = mapped_column(JSON)


#: advisory kinds (``data["kind"]``) not produced by the flight's analysis: re-analysing the
#: flight keeps them (a model update is announced on the unit's latest flight at adoption,
#: and the adoption re-analyses that very flight)
KEPT_ADVISORY_KINDS = ("model_updated",)


class Advisory(Base):
    """An advisory on a flight: from its analysis's report, or a kept kind
    (:data:`KEPT_ADVISORY_KINDS`) the service added."""

    __tablename__ = "advisories"
    __table_args__ = (Index("ix_advisories_flight", "flight_id"),)

    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=lambda: new_id("adv"))
    flight_id: Mapped[str] = mapped_column(ForeignKey("flights.id", ondelete="CASCADE"))
    sensor: Mapped[str | None] = mapped_column(String(16))
    severity: Mapped[str] = mapped_column(String(16))
    text: Mapped[str] = mapped_column(Text)
    data: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class AdvisoryAction(Base):
    """An engineer's acknowledgement of, or maintenance action on, an advisory.

    Maintenance evidence: it outlives the advisory it was recorded on. Re-analysing the flight
    replaces the advisories and re-links each action to the new analysis's matching advisory
    (same flight, sensor and state, else same sensor; ``relinked_at`` says when); with no
    match ``advisory_id`` becomes NULL and the action stays on its flight. ``advisory_data``
    keeps the advisory as the engineer saw it (sensor, severity, state, text).
    """

    __tablename__ = "advisory_actions"
    __table_args__ = (Index("ix_advisory_actions_flight", "flight_id"),)

    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=lambda: new_id("act"))
    advisory_id: Mapped[str | None] = mapped_column(
        ForeignKey("advisories.id", ondelete="SET NULL")
    )
    flight_id: Mapped[str] = mapped_column(ForeignKey("flights.id", ondelete="CASCADE"))
    sensor: Mapped[str | None] = mapped_column(String(16))
    advisory_data: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    user_id: Mapped[str | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    kind: Mapped[str] = mapped_column(String(16))  # acknowledge | maintenance
    note: Mapped[str | None] = mapped_column(Text)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    relinked_at: Mapped[datetime | None] = mapped_column(default=None)


@event.listens_for(AdvisoryAction, "before_insert")
def _action_context(_mapper: Any, connection: Any, action: AdvisoryAction) -> None:
    """Fill the action's flight, sensor and advisory snapshot from its advisory.

    Every writer (API, dashboard) then records the evidence the same way without repeating it.
    """
    if action.advisory_id is None or (action.flight_id and action.advisory_data):
        return
    row = connection.execute(
        select(
            Advisory.flight_id, Advisory.sensor, Advisory.severity, Advisory.text, Advisory.data
        ).where(Advisory.id == action.advisory_id)
    ).first()
    if row is None:
        return
    action.flight_id = action.flight_id or row.flight_id
    action.sensor = action.sensor or row.sensor
    if action.advisory_data is None:
        data = dict(row.data or {})
        data.update(sensor=row.sensor, severity=row.severity, text=row.text)
        action.advisory_data = data


class FlightSeries(Base):
    """Figure time series of a flight, one compact blob (see ``flights.series``)."""

    __tablename__ = "flight_series"

    flight_id: Mapped[str] = mapped_column(
        ForeignKey("flights.id", ondelete="CASCADE"), primary_key=True
    )
    encoding: Mapped[str] = mapped_column(String(32))
    columns: Mapped[list[str]] = mapped_column(JSON)
    n_rows: Mapped[int]
    data: Mapped[bytes] = mapped_column(LargeBinary)


class IdempotencyKey(Base):
    """An ``Idempotency-Key`` seen on an upload and the answer it got."""

    __tablename__ = "idempotency_keys"
    __table_args__ = (UniqueConstraint("org_id", "key"),)

    id: Mapped[int] = mapped_column(primary_key=True, autoincrement=True)
    org_id: Mapped[str] = mapped_column(ForeignKey("orgs.id", ondelete="CASCADE"))
    key: Mapped[str] = mapped_column(String(200))
    sha256: Mapped[str] = mapped_column(String(64))
    flight_id: Mapped[str] = mapped_column(ForeignKey("flights.id", ondelete="CASCADE"))
    job_id: Mapped[str] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
