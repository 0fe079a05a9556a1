"""Service settings, read once from the environment (prefix ``NAVHEALTH_``).

Only the service edges (app, workers, CLI service commands) read settings; the numerical core
takes everything as arguments (STYLE section 9).
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Every knob of the service; see docs/operations.md."""

    model_config = SettingsConfigDict(env_prefix="NAVHEALTH_", extra="ignore")

    #: SQLAlchemy URL; SQLite (WAL) by default, PostgreSQL as ``postgresql+psycopg://...``
    database_url: str = "sqlite:///var/navhealth.db"
    #: root of the content-addressed raw-log store (``raw/``) and upload temp files (``tmp/``)
    data_dir: Path = Path("var")
    #: job runner: an in-server process pool, or Celery workers on Redis
    queue: Literal["local", "celery"] = "local"
    broker_url: str = "redis://127.0.0.1:6379/0"
    #: Celery queue name (several deployments may share one Redis)
    celery_queue: str = "navhealth"
    max_upload_mb: float = 512.0
    #: a request answered before its body was read (401/413/415 ...) has the rest of its body
    #: read and discarded first, so that clients that send the whole body before reading see
    #: the answer (issue 16 H4): bodies up to this size [MiB]; 0 means the upload limit + 64
    drain_max_mb: float = Field(default=0.0, ge=0)
    #: ... and for at most this long [s]
    drain_timeout_s: float = Field(default=30.0, ge=0)
    #: local pool size; 0 means one process per CPU
    pool_workers: int = 0
    #: processes that validate uploads (the API process never parses a log itself; started at
    #: the first upload; two, so that one large log does not hold up every other upload)
    inspect_processes: int = Field(default=2, ge=1)
    #: an upload's validation read running longer is killed and answered 503 [s]; 0: no limit
    inspect_timeout_s: float = Field(default=300.0, ge=0)
    #: an inspection process resident past this after a read is replaced [MiB]; 0: never
    inspect_recycle_mb: float = Field(default=512.0, ge=0)
    #: address-space bound of an inspection process [MiB] (a read past it answers 503, not an
    #: OOM kill on the host); 0: none
    inspect_max_memory_mb: float = Field(default=0.0, ge=0)
    #: warm the numba kernels in each pool/worker process before the first job
    warmup: bool = True
    #: a job fails for good after this many attempts
    max_attempts: int = Field(default=3, ge=1)
    #: a running job whose heartbeat is older than this is taken as lost [s]
    job_stale_s: float = Field(default=120.0, gt=0)
    #: an analysis running longer than this is killed and charged one attempt [s]; 0: no limit
    #: (local pool: the process is killed; Celery: soft limit, hard limit 30 s later)
    job_timeout_s: float = Field(default=1800.0, ge=0)
    #: ``/healthz`` says ``degraded`` (still 200) when the oldest queued job waited longer [s]
    health_max_queue_age_s: float = Field(default=3600.0, gt=0)
    #: how often the sweeper looks for lost jobs [s]; 0 disables the periodic sweep
    sweep_interval_s: float = 30.0
    #: temp uploads and unreferenced raw logs untouched this long are crash leftovers [s]
    orphan_grace_s: float = Field(default=3600.0, gt=0)
    #: how often the sweeper removes them [s] (also once at start); 0 disables
    orphan_sweep_interval_s: float = 3600.0
    #: queue a likelihood identification of a unit serial once it has this many new healthy
    #: flight-hours since its last one; 0 (default) only on request (POST .../identify), so the
    #: demo seeding and the tests do not pay for it
    identify_after_hours: float = Field(default=0.0, ge=0)
    #: queue a calibration job when a flight is analysed under a (model, profile) that has no
    #: calibrated tolerances, and when a unit's model is adopted (docs/operations.md)
    calibrate_on_demand: bool = True
    #: size of such a calibration: healthy simulated flights, their length [s], first seed
    #: (the defaults are ``navhealth calibrate``'s; tests use 10 flights of 600 s)
    calibration_flights: int = Field(default=50, ge=10)
    calibration_flight_s: float = Field(default=3600.0, ge=600.0, le=36000.0)
    calibration_seed0: int = Field(default=900_000, ge=0)
    #: once a calibration job has succeeded, re-analyse the flights judged while it was missing
    #: (their reports name the job), so that none keeps a verdict made under borrowed tolerances
    calibration_reanalyse: bool = True
    #: once a unit's aircraft adopts a new model version, re-analyse the unit's stored flights
    #: under it (after the version's first calibration when one is running; issue 15.4)
    reprocess_on_adoption: bool = True
    #: signing key for session cookies and CSRF tokens (set it in production)
    secret_key: str = "dev-insecure-change-me"
    session_cookie: str = "navhealth_session"
    session_max_age_s: int = 8 * 3600
    #: the session cookie's Secure flag (keep True outside local development over http)
    cookie_secure: bool = True
    #: client addresses or networks (comma list, e.g. ``127.0.0.1,10.0.0.0/8``) that may read
    #: ``/metrics`` without a key; everyone else needs an admin user or a ``metrics`` key
    metrics_open_to: str = ""
    #: failed sign-ins allowed per user name (and per client address) before the back-off
    login_max_failures: int = Field(default=5, ge=1)
    login_max_failures_per_address: int = Field(default=20, ge=1)
    #: first lockout after the limit, doubling per further failure, and the longest [s]
    login_backoff_s: float = Field(default=1.0, gt=0)
    login_backoff_max_s: float = Field(default=900.0, gt=0)

    @property
    def max_upload_bytes(self) -> int:
        return int(self.max_upload_mb * (1 << 20))

    @property
    def drain_max_bytes(self) -> int:
        """Largest request body drained before an early answer (``drain_max_mb``)."""
        if self.drain_max_mb > 0:
            return int(self.drain_max_mb * (1 << 20))
        return self.max_upload_bytes + (64 << 20)

    @property
    def heartbeat_s(self) -> float:
        """Interval of the running job's heartbeat: well inside ``job_stale_s``."""
        return max(0.2, self.job_stale_s / 4.0)

    @property
    def pool_size(self) -> int:
        return self.pool_workers or (os.cpu_count() or 1)


@lru_cache
def get_settings() -> Settings:
    """The process's settings (cached; tests build their own ``Settings``)."""
    return Settings()
