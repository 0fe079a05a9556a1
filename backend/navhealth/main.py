"""The FastAPI application: ``create_app()``; ``navhealth serve`` runs it with uvicorn.

On start the app checks that the database is migrated (and refuses to start with a clear
message otherwise), starts the job runner chosen by ``NAVHEALTH_QUEUE`` and the sweeper.
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator, Iterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse, PlainTextResponse, Response
from prometheus_client import CONTENT_TYPE_LATEST, CollectorRegistry, Counter, generate_latest
from prometheus_client.core import GaugeMetricFamily, SummaryMetricFamily
from sqlalchemy import func, select
from sqlalchemy.orm import Session, sessionmaker

from navhealth import ALGORITHM_VERSION, __version__
from navhealth.all_models import import_models
from navhealth.config import Settings, get_settings
from navhealth.db import (
    check_durable,
    check_migrated,
    make_engine,
    make_sessionmaker,
    ping,
    read_only,
)
from navhealth.errors import document_errors, error_responses, install_handlers
from navhealth.storage import RawStore

log = logging.getLogger(__name__)


class _JobsCollector:
    """Jobs by state and analysis durations, read from the database at each scrape."""

    def __init__(self, sessions: sessionmaker[Session]) -> None:
        self.sessions = sessions

    def collect(self) -> Iterator[Any]:
        from navhealth.flights.models import JOB_STATES, Job

        try:
            with self.sessions() as s:
                counts = dict(
                    s.execute(select(Job.status, func.count()).group_by(Job.status)).all()
                )
                n, total = s.execute(
                    select(
                        func.count(Job.duration_s), func.coalesce(func.sum(Job.duration_s), 0)
                    ).where(Job.status == "succeeded")
                ).one()
        except Exception:
            log.warning("metrics: database not readable", exc_info=True)
            return
        g = GaugeMetricFamily("navhealth_jobs", "Analysis jobs by state", labels=["state"])
        for state in JOB_STATES:
            g.add_metric([state], float(counts.get(state, 0)))
        yield g
        yield SummaryMetricFamily(
            "navhealth_job_duration_seconds",
            "Wall time of successful analyses",
            count_value=int(n or 0),
            sum_value=float(total or 0.0),
        )


class Metrics:
    def __init__(self, sessions: sessionmaker[Session]) -> None:
        self.registry = CollectorRegistry()
        self.uploads = Counter(
            "navhealth_uploads", "Uploads by outcome", ["outcome"], registry=self.registry
        )
        self.upload_bytes = Counter(
            "navhealth_upload_bytes", "Bytes received in uploads", registry=self.registry
        )
        self.errors = Counter(
            "navhealth_http_errors", "Error responses by status", ["status"], registry=self.registry
        )
        self.registry.register(_JobsCollector(sessions))  # type: ignore[arg-type]


def create_app(settings: Settings | None = None, *, runner: Any = None) -> FastAPI:
    """The application for ``settings`` (default: the environment's).

    ``runner`` replaces the one ``NAVHEALTH_QUEUE`` selects (tests pass their own).
    """
    settings = settings or get_settings()
    import_models()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        from navhealth.flights.inspector import Inspector
        from navhealth.worker import Sweeper, make_runner

        engine = make_engine(settings.database_url)
        try:
            check_migrated(engine)  # refuses to start on an unmigrated database
            check_durable(engine)  # ... and on PostgreSQL with fsync & co. off
        except BaseException:
            engine.dispose()  # a refused start leaves no pooled connection behind
            raise
        sessions = make_sessionmaker(engine)
        app.state.settings = settings
        app.state.engine = engine
        app.state.sessions = sessions
        app.state.read_sessions = make_sessionmaker(read_only(engine))
        app.state.store = RawStore(settings.data_dir)
        app.state.metrics = Metrics(sessions)
        own_runner = runner is None
        app.state.runner = runner or make_runner(settings, sessions)
        app.state.dispatch = app.state.runner.submit
        # uploads are validated in processes of their own, started at the first upload
        app.state.inspector = Inspector.from_settings(settings)
        sweeper = Sweeper(settings, sessions, app.state.runner)
        app.state.sweeper = sweeper
        sweeper.start()
        log.info(
            "navhealth %s up: %s, queue %s",
            __version__,
            engine.url.render_as_string(hide_password=True),
            app.state.runner.name,
        )
        try:
            yield
        finally:
            app.state.inspector.close()
            sweeper.stop()
            if own_runner:
                app.state.runner.close()
            engine.dispose()

    app = FastAPI(
        title="NavHealth",
        version=__version__,
        description="Fleet condition monitoring of aircraft INS/GNSS navigation complexes.",
        lifespan=lifespan,
        docs_url=None,  # served from installed assets, no CDN: navhealth.api_docs
        redoc_url=None,
    )
    install_handlers(app, on_error=lambda status: _count_error(app, status))
    from navhealth.early_answer import DrainBodyMiddleware

    # an answer given before the body was read must reach clients still sending it (H4)
    app.add_middleware(
        DrainBodyMiddleware, max_bytes=settings.drain_max_bytes, timeout_s=settings.drain_timeout_s
    )
    document_errors(app, settings.session_cookie)
    app.state.login_throttle = _login_throttle(settings)

    from navhealth.accounts.endpoints import router as accounts_router
    from navhealth.calibrations.endpoints import router as calibrations_router
    from navhealth.fleet.endpoints import router as fleet_router
    from navhealth.fleet.identify_endpoints import router as identify_router
    from navhealth.flights.endpoints import router as flights_router
    from navhealth.flights.job_events import router as job_events_router

    app.include_router(accounts_router)
    app.include_router(job_events_router)  # before flights: /jobs/events ahead of /jobs/{id}
    app.include_router(flights_router)
    app.include_router(fleet_router)
    app.include_router(identify_router)
    app.include_router(calibrations_router)
    from navhealth.dashboard.pages import router as dashboard_router

    app.include_router(dashboard_router)  # dashboard pages and static files (issue 6)
    from navhealth.api_docs import install_docs, install_security_scheme

    install_docs(app)
    # /metrics checks its caller in the body (an admin key, or an address it is open to)
    install_security_scheme(
        app, session_cookie=settings.session_cookie, also_secured=frozenset({("/metrics", "get")})
    )

    @app.get("/healthz", tags=["operations"])
    def healthz(request: Request) -> JSONResponse:
        """200 when the database answers and the queue is usable, 503 otherwise.

        ``jobs`` gives the queue's length, the running jobs and the age of the oldest queued
        job; ``status`` is ``degraded`` (still 200) when that age exceeds
        ``NAVHEALTH_HEALTH_MAX_QUEUE_AGE_S``.
        """
        checks: dict[str, Any] = {}
        ok, degraded = True, False
        try:
            ping(request.app.state.engine)
            checks["database"] = "ok"
            checks["jobs"] = _job_queue(request.app.state.read_sessions)
            degraded = checks["jobs"]["oldest_queued_s"] > settings.health_max_queue_age_s
        except Exception as exc:
            ok, checks["database"] = False, f"error: {exc}"
        q_ok, detail = request.app.state.runner.healthy()
        ok = ok and q_ok
        checks["queue"] = ("ok: " if q_ok else "error: ") + detail
        body = {
            "status": "error" if not ok else "degraded" if degraded else "ok",
            "version": __version__,
            "algorithm": ALGORITHM_VERSION,
            **checks,
        }
        return JSONResponse(body, status_code=200 if ok else 503)

    @app.get(
        "/metrics",
        tags=["operations"],
        response_class=PlainTextResponse,  # documents the Prometheus text format, not JSON
        responses=error_responses(401, 403),
    )
    def metrics(request: Request) -> Response:
        """Prometheus text format: jobs by state, durations, uploads, errors.

        Needs an admin user or an API key with the ``metrics`` scope, unless the client's
        address is in ``NAVHEALTH_METRICS_OPEN_TO``.
        """
        if not _open_to(request, settings.metrics_open_to):
            from navhealth.accounts import deps

            with request.app.state.read_sessions() as s:
                principal = deps.get_principal(request, s)
            deps.require(principal, "metrics")
        return Response(
            generate_latest(request.app.state.metrics.registry), media_type=CONTENT_TYPE_LATEST
        )

    return app


def _job_queue(sessions: sessionmaker[Session]) -> dict[str, Any]:
    """Queued and running analysis jobs, and how long the oldest queued one has waited [s]."""
    from navhealth.db import utcnow
    from navhealth.flights.models import Job

    with sessions() as s:
        counts = dict(
            s.execute(
                select(Job.status, func.count())
                .where(Job.status.in_(("queued", "running")))
                .group_by(Job.status)
            ).all()
        )
        oldest = s.scalar(select(func.min(Job.created_at)).where(Job.status == "queued"))
    age = 0.0 if oldest is None else max(0.0, (utcnow() - oldest).total_seconds())
    return {
        "queued": int(counts.get("queued", 0)),
        "running": int(counts.get("running", 0)),
        "oldest_queued_s": round(age, 1),
    }


def _open_to(request: Request, networks: str) -> bool:
    """Whether the client's address is in the comma list ``networks``."""
    import ipaddress

    if not networks.strip() or request.client is None:
        return False
    try:
        addr = ipaddress.ip_address(request.client.host)
    except ValueError:
        return False
    for item in networks.split(","):
        try:
            if item.strip() and addr in ipaddress.ip_network(item.strip(), strict=False):
                return True
        except ValueError:
            log.warning("NAVHEALTH_METRICS_OPEN_TO: %r is not an address or network", item)
    return False


def _login_throttle(settings: Settings) -> Any:
    """Sign-in back-off state: one throttle per user name, a laxer one per client address."""
    from types import SimpleNamespace

    from navhealth.accounts.throttle import LoginThrottle

    def make(n: int) -> LoginThrottle:
        return LoginThrottle(n, settings.login_backoff_s, settings.login_backoff_max_s)

    return SimpleNamespace(
        users=make(settings.login_max_failures),
        addresses=make(settings.login_max_failures_per_address),
    )


def _count_error(app: FastAPI, status: int) -> None:
    m = getattr(app.state, "metrics", None)
    if m is not None:
        m.errors.labels(str(status)).inc()
