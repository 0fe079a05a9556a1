"""Job runners: the in-server process pool (``NAVHEALTH_QUEUE=local``) and Celery on Redis.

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
import multiprocessing
import os
import threading
import time
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from functools import lru_cache
from typing import Any, Protocol

from sqlalchemy.orm import Session, sessionmaker

from navhealth.calibrations import tasks as calibration_tasks
from navhealth.config import Settings
from navhealth.fleet import identify_tasks
from navhealth.flights import tasks
from navhealth.worker_calibrations import (
    CALIBRATE,
    CalibrationPool,
    add_calibration_task,
    send_calibrations_from_worker,
)

log = logging.getLogger(__name__)


class Runner(Protocol):
    name: str

    def submit(self, job_id: str) -> None: ...
    def submit_identification(self, job_id: str) -> None: ...
    def submit_calibration(self, job_id: str) -> None: ...
    def pending(self, job_id: str) -> bool: ...
    def healthy(self) -> tuple[bool, str]: ...
    def close(self) -> None: ...


# --- local process pool ------------------------------------------------------------------------


def _pool_init(settings_json: str) -> None:
    settings = Settings.model_validate_json(settings_json)
    logging.basicConfig(level=logging.INFO)
    tasks.init_context(settings)
    if settings.warmup:
        log.info("pool process %d warmed up in %.1f s", os.getpid(), tasks.warm_up())


def _pool_run(job_id: str) -> str:
    return tasks.run_job(job_id)


def _pool_ident_step(job_id: str) -> identify_tasks.StepOutcome:
    return identify_tasks.run_step(job_id)


def _pool_ident_curve(job_id: str, spec: dict[str, Any]) -> str:
    return identify_tasks.run_curve(job_id, spec)


class LocalRunner(CalibrationPool):
    """A process pool owned by the server (spawned processes, sized to the CPUs).

    A pool process that dies (killed, out of memory) breaks the pool: the pool is rebuilt and
    every job it held is re-queued (or failed when out of attempts) and sent again.
    """

    name = "local"

    def __init__(self, settings: Settings, sessions: sessionmaker[Session]) -> None:
        self.settings = settings
        self.sessions = sessions
        self._lock = threading.RLock()
        self._inflight: dict[str, int] = {}  # job id -> pool generation
        self._generation = 0
        self._closed = False
        self._pool = self._new_pool()

    def _new_pool(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            max_workers=self.settings.pool_size,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_pool_init,
            initargs=(self.settings.model_dump_json(),),
        )

    def pids(self) -> list[int]:
        """Process ids of the pool's workers (tests kill one)."""
        procs = getattr(self._pool, "_processes", None) or {}
        return list(procs)

    def pending(self, job_id: str) -> bool:
        with self._lock:
            return job_id in self._inflight

    def submit(self, job_id: str) -> None:
        with self._lock:
            if self._closed or job_id in self._inflight:
                return
            try:
                fut = self._pool.submit(_pool_run, job_id)
            except BrokenProcessPool:
                self._rebuild(self._generation)
                fut = self._pool.submit(_pool_run, job_id)
            self._inflight[job_id] = self._generation
            gen = self._generation
        fut.add_done_callback(lambda f: self._done(job_id, gen, f))

    def _rebuild(self, generation: int) -> None:
        with self._lock:
            if generation != self._generation or self._closed:
                return  # already rebuilt
            log.warning("a pool process died; rebuilding the pool")
            old = self._pool
            self._generation += 1
            self._pool = self._new_pool()
        old.shutdown(wait=False, cancel_futures=True)

    def _done(self, job_id: str, generation: int, fut: Future[str]) -> None:
        with self._lock:
            self._inflight.pop(job_id, None)
        if fut.cancelled():
            return
        exc = fut.exception()
        if isinstance(exc, BrokenProcessPool):
            self._rebuild(generation)
            if tasks.requeue_lost(self.sessions, job_id, "worker process died"):
                self.submit(job_id)
        elif exc is not None:
            log.error("job %s raised in the pool: %r", job_id, exc)
            tasks.fail_unexpected(self.sessions, job_id, f"{type(exc).__name__}: {exc}")
        elif fut.result() == "retry":
            self.submit(job_id)
        elif fut.result() == "succeeded":
            self._send_calibrations()

    # identification: the step runs in the pool; its per-flight tasks are pool tasks each, and
    # the last of them to finish sends the step again. The job id stays in ``_inflight`` until
    # then, so the sweeper leaves it alone.

    def submit_identification(self, job_id: str) -> None:
        with self._lock:
            if self._closed or job_id in self._inflight:
                return
            fut, gen = self._submit_pool(_pool_ident_step, job_id)
            self._inflight[job_id] = gen
        fut.add_done_callback(lambda f: self._ident_step_done(job_id, gen, f))

    def _submit_pool(self, fn: Any, *args: Any) -> tuple[Future[Any], int]:
        with self._lock:
            try:
                return self._pool.submit(fn, *args), self._generation
            except BrokenProcessPool:
                self._rebuild(self._generation)
                return self._pool.submit(fn, *args), self._generation

    def _ident_step_done(self, job_id: str, generation: int, fut: Future[Any]) -> None:
        if fut.cancelled():
            self._release(job_id)
            return
        exc = fut.exception()
        if isinstance(exc, BrokenProcessPool):
            self._rebuild(generation)
            self._release(job_id)
            if identify_tasks.requeue_lost(self.sessions, job_id, "worker process died"):
                self.submit_identification(job_id)
            return
        if exc is not None:
            self._release(job_id)
            log.error("identification %s raised in the pool: %r", job_id, exc)
            identify_tasks.fail_unexpected(self.sessions, job_id, f"{type(exc).__name__}: {exc}")
            return
        outcome = fut.result()
        if outcome.kind != "fanout" or self._closed:  # closed: the sweeper resumes it later
            self._release(job_id)
            if outcome.kind == "succeeded":  # an adopted model queues its calibrations
                self._send_calibrations()
            return
        left = [len(outcome.specs)]
        lost = [False]

        def one_done(f: Future[Any], gen: int) -> None:
            if not f.cancelled() and isinstance(f.exception(), BrokenProcessPool):
                self._rebuild(gen)
                lost[0] = True
            elif not f.cancelled() and f.exception() is not None:
                log.error("identification task of %s raised: %r", job_id, f.exception())
            with self._lock:
                left[0] -= 1
                last = left[0] == 0
            if last:
                self._release(job_id)
                if not lost[0] or identify_tasks.requeue_lost(
                    self.sessions, job_id, "worker process died"
                ):
                    self.submit_identification(job_id)  # resumes from the stored curves

        for spec in outcome.specs:
            f, gen = self._submit_pool(_pool_ident_curve, job_id, spec)
            f.add_done_callback(lambda f, gen=gen: one_done(f, gen))

    def _release(self, job_id: str) -> None:
        with self._lock:
            self._inflight.pop(job_id, None)

    def healthy(self) -> tuple[bool, str]:
        return (not self._closed, f"local pool of {self.settings.pool_size}")

    def close(self) -> None:
        with self._lock:
            self._closed = True
        self._pool.shutdown(wait=False, cancel_futures=True)


# --- Celery ------------------------------------------------------------------------------------

TASK_NAME = "navhealth.run_job"
IDENT_STEP = "navhealth.identify_step"
IDENT_CURVE = "navhealth.identify_curve"


@lru_cache(maxsize=4)
def celery_app(broker_url: str, queue: str, max_attempts: int) -> Any:
    """The Celery app for one broker and queue (only job ids travel through it)."""
    from celery import Celery
    from celery.signals import worker_process_init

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

    @app.task(name=TASK_NAME, bind=True, max_retries=max_attempts)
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
        self.app = celery_app(settings.broker_url, settings.celery_queue, settings.max_attempts)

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
    app = celery_app(settings.broker_url, settings.celery_queue, settings.max_attempts)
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
        sent = tasks.sweep(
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
