"""Job runners: the in-server process pool (``NAVHEALTH_QUEUE=local``, in
:mod:`navhealth.local_runner`) and Celery on Redis.

Both run :func:`navhealth.flights.tasks.run_job` with a job id and nothing else, the
identification jobs of :mod:`navhealth.fleet.identify_tasks`: a step, the per-flight tasks it
asks for (one pool task each, or a Celery chord whose body is the next step), the step again,
and the calibration jobs of :mod:`navhealth.calibrations.tasks` (one task each), sent as soon
as the analysis or identification that queued them is over.
The API process owns a :class:`Sweeper` thread that re-sends jobs left behind by a crash, at
start and every ``NAVHEALTH_SWEEP_INTERVAL_S``.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from functools import lru_cache
from typing import Any, Protocol

from sqlalchemy.orm import Session, sessionmaker

from navhealth.calibrations import tasks as calibration_tasks
from navhealth.config import Settings
from navhealth.fleet import identify_tasks
from navhealth.flights import tasks
from navhealth.local_runner import LocalRunner
from navhealth.worker_calibrations import (
    CALIBRATE,
    add_calibration_task,
    send_calibrations_from_worker,
)

__all__ = ["CeleryRunner", "LocalRunner", "Runner", "Sweeper", "make_runner"]

log = logging.getLogger(__name__)


class Runner(Protocol):
    name: str

    def submit(self, job_id: str) -> None: ...
    def submit_identification(self, job_id: str) -> None: ...
    def submit_calibration(self, job_id: str) -> None: ...
    def pending(self, job_id: str) -> bool: ...
    def healthy(self) -> tuple[bool, str]: ...
    def close(self) -> None: ...


# --- Celery ------------------------------------------------------------------------------------

TASK_NAME = "navhealth.run_job"
IDENT_STEP = "navhealth.identify_step"
IDENT_CURVE = "navhealth.identify_curve"


#: seconds between Celery's soft time limit (an exception in the task) and its hard one (the
#: child killed), for an analysis stuck where the exception cannot reach it
HARD_LIMIT_GRACE_S = 30.0


@lru_cache(maxsize=4)
def celery_app(broker_url: str, queue: str, max_attempts: int, timeout_s: float = 0.0) -> Any:
    """The Celery app for one broker and queue (only job ids travel through it).

    ``timeout_s`` > 0 bounds an analysis (``NAVHEALTH_JOB_TIMEOUT_S``): the soft time limit
    fails the attempt as ``timed out after N s``; the hard limit kills the child and the
    sweeper re-sends the job once its heartbeat is stale.
    """
    from celery import Celery
    from celery.exceptions import SoftTimeLimitExceeded
    from celery.signals import worker_process_init

    tasks.timeout_errors = (SoftTimeLimitExceeded,)
    limits: dict[str, float] = {}
    if timeout_s > 0:
        limits = {"soft_time_limit": timeout_s, "time_limit": timeout_s + HARD_LIMIT_GRACE_S}

    # the result backend carries only the identification chords' counters and small results
    app = Celery("navhealth", broker=broker_url, backend=broker_url)
    app.conf.update(
        task_default_queue=queue,
        task_serializer="json",
        accept_content=["json"],
        task_acks_late=True,  # ack after the task ran: a crash mid-task re-delivers it
        task_reject_on_worker_lost=True,  # a killed child's message goes back to the queue
        worker_prefetch_multiplier=1,
        task_ignore_result=True,  # the job row is the truth, not a result backend
        broker_connection_retry_on_startup=True,
        broker_transport_options={"visibility_timeout": 3600},
        worker_hijack_root_logger=False,
    )

    @app.task(name=TASK_NAME, bind=True, max_retries=max_attempts, **limits)
    def run_job_task(self: Any, job_id: str) -> str:
        outcome = tasks.run_job(job_id)
        if outcome == "retry":
            raise self.retry(countdown=min(30, 2 ** (self.request.retries or 0)))
        if outcome == "succeeded":
            send_calibrations_from_worker(app)
        return outcome

    add_calibration_task(app, max_attempts)

    @app.task(name=IDENT_CURVE, ignore_result=False, acks_late=True)
    def identify_curve_task(job_id: str, spec: dict[str, Any]) -> str:
        return identify_tasks.run_curve(job_id, spec)

    @app.task(name=IDENT_STEP)
    def identify_step_task(job_id: str) -> str:
        from celery import chord, group

        outcome = identify_tasks.run_step(job_id)
        if outcome.kind == "fanout":  # one task per flight, then this step again
            chord(
                group(identify_curve_task.si(job_id, spec) for spec in outcome.specs),
                identify_step_task.si(job_id),
            ).apply_async()
        elif outcome.kind == "succeeded":
            send_calibrations_from_worker(app)
        return outcome.kind

    @worker_process_init.connect(weak=False)
    def _init(**_: Any) -> None:
        from navhealth.config import get_settings

        settings = get_settings()
        tasks.init_context(settings)
        if settings.warmup:
            log.info("celery process %d warmed up in %.1f s", os.getpid(), tasks.warm_up())

    return app


class CeleryRunner:
    name = "celery"

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.app = celery_app(
            settings.broker_url,
            settings.celery_queue,
            settings.max_attempts,
            settings.job_timeout_s,
        )

    def submit(self, job_id: str) -> None:
        self.app.send_task(TASK_NAME, args=[job_id], queue=self.settings.celery_queue)

    def submit_identification(self, job_id: str) -> None:
        self.app.send_task(IDENT_STEP, args=[job_id], queue=self.settings.celery_queue)

    def submit_calibration(self, job_id: str) -> None:
        self.app.send_task(CALIBRATE, args=[job_id], queue=self.settings.celery_queue)

    def pending(self, job_id: str) -> bool:
        return False

    def healthy(self) -> tuple[bool, str]:
        try:
            import redis

            redis.Redis.from_url(self.settings.broker_url, socket_timeout=2).ping()
            return True, "broker reachable"
        except Exception as exc:
            return False, f"broker unreachable: {exc}"

    def close(self) -> None:
        return None


def make_runner(settings: Settings, sessions: sessionmaker[Session]) -> Runner:
    if settings.queue == "celery":
        return CeleryRunner(settings)
    return LocalRunner(settings, sessions)


def run_celery_worker(settings: Settings, *, concurrency: int | None = None) -> None:
    """``navhealth worker``: a Celery worker consuming the job queue (blocks)."""
    app = celery_app(
        settings.broker_url, settings.celery_queue, settings.max_attempts, settings.job_timeout_s
    )
    argv = [
        "worker",
        "--loglevel=INFO",
        f"--queues={settings.celery_queue}",
        "--pool=prefork",
        f"--concurrency={concurrency or settings.pool_size}",
        "--without-gossip",
        "--without-mingle",
    ]
    app.worker_main(argv)


# --- sweeper -----------------------------------------------------------------------------------


class Sweeper(threading.Thread):
    """Re-sends lost jobs at start (every queued job for the local pool) and periodically."""

    def __init__(self, settings: Settings, sessions: sessionmaker[Session], runner: Runner):
        super().__init__(name="navhealth-sweeper", daemon=True)
        self.settings, self.sessions, self.runner = settings, sessions, runner
        self.stopped = threading.Event()

    def sweep(self, *, startup: bool = False) -> list[str]:
        all_queued = startup and self.runner.name == "local"
        # first the jobs a dead server of this host was running: back to queued, uncounted,
        # before the stale-heartbeat rule below would charge them
        recover = getattr(self.runner, "recover_interrupted", None)
        recovered = recover() if recover is not None else []
        for job_id in recovered:
            self.runner.submit(job_id)
        sent = recovered + tasks.sweep(
            self.sessions,
            self.settings,
            self.runner.submit,
            all_queued=all_queued,
            skip=self.runner.pending,
        )
        submit = getattr(self.runner, "submit_identification", None)  # a test's runner may lack it
        if submit is None:
            return sent
        sent += identify_tasks.sweep(
            self.sessions, self.settings, submit, all_queued=all_queued, skip=self.runner.pending
        )
        calibrate = getattr(self.runner, "submit_calibration", None)
        if calibrate is None:
            return sent
        return sent + calibration_tasks.sweep(
            self.sessions, self.settings, calibrate, all_queued=all_queued, skip=self.runner.pending
        )

    def sweep_orphans(self) -> tuple[int, int]:
        """Remove temp uploads and unreferenced raw logs that crashes left (issue 16 M3)."""
        from sqlalchemy import select

        from navhealth.flights.models import Flight
        from navhealth.storage import RawStore

        def referenced() -> set[str]:
            with self.sessions() as s:
                return set(s.scalars(select(Flight.sha256).distinct()))

        n_tmp, n_raw = RawStore(self.settings.data_dir).sweep_orphans(
            referenced, older_than_s=self.settings.orphan_grace_s
        )
        if n_tmp or n_raw:
            log.info("removed %d stale temp upload(s) and %d unreferenced raw log(s)", n_tmp, n_raw)
        return n_tmp, n_raw

    def _orphans_safely(self) -> None:
        try:
            self.sweep_orphans()
        except Exception:
            log.exception("orphan sweep failed")

    def run(self) -> None:
        try:
            self.sweep(startup=True)
        except Exception:
            log.exception("startup sweep failed")
        if self.settings.orphan_sweep_interval_s > 0:
            self._orphans_safely()
        last_orphans = time.monotonic()
        interval = self.settings.sweep_interval_s
        if interval <= 0:
            return
        while not self.stopped.wait(interval):
            try:
                self.sweep()
            except Exception:
                log.exception("sweep failed")
            every = self.settings.orphan_sweep_interval_s
            if every > 0 and time.monotonic() - last_orphans >= every:
                self._orphans_safely()
                last_orphans = time.monotonic()

    def stop(self) -> None:
        self.stopped.set()
