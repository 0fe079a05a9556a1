"""The calibration jobs' part of the runners (:mod:`navhealth.worker`): one task per job, on
the local pool or as the Celery task ``navhealth.calibrate``, sent as soon as the analysis or
identification that queued it is stored (:func:`navhealth.calibrations.service.send_new`)."""

from __future__ import annotations

import logging
import threading
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from typing import TYPE_CHECKING, Any

from sqlalchemy.orm import Session, sessionmaker

from navhealth.calibrations import service as calibrations
from navhealth.calibrations import tasks as calibration_tasks
from navhealth.config import Settings
from navhealth.flights import tasks

log = logging.getLogger(__name__)

CALIBRATE = "navhealth.calibrate"


def _pool_calibrate(job_id: str) -> str:
    return calibration_tasks.run_calibration(job_id)


class CalibrationPool:
    """What :class:`navhealth.local_runner.LocalRunner` does with calibration jobs (a mixin:
    it uses the runner's lock, in-flight map and pool). A calibration has no job timeout: it
    is minutes of Monte Carlo by design, sized by its settings."""

    sessions: sessionmaker[Session]
    settings: Settings
    _lock: threading.RLock
    _closed: bool
    _inflight: dict[str, Future[Any]]
    _pool: Any  # navhealth.procpool.ProcessPool

    if TYPE_CHECKING:  # the runner's own methods

        def submit(self, job_id: str) -> None: ...
        def pending(self, job_id: str) -> bool: ...
        def _release(self, job_id: str) -> None: ...

    def _send_calibrations(self) -> None:
        """Send the calibrations an analysis or identification just queued."""
        try:
            calibrations.send_new(self.sessions, self.submit_calibration)
        except Exception:  # the sweeper sends them later
            log.exception("sending the queued calibrations failed")

    def submit_calibration(self, job_id: str) -> None:
        with self._lock:
            if self._closed or job_id in self._inflight:
                return
            fut = self._pool.submit(_pool_calibrate, job_id)
            self._inflight[job_id] = fut
        fut.add_done_callback(lambda f: self._calibration_done(job_id, f))

    def _calibration_done(self, job_id: str, fut: Future[str]) -> None:
        self._release(job_id)
        if fut.cancelled() or self._closed:
            return
        exc = fut.exception()
        if isinstance(exc, BrokenProcessPool):  # its own process died: only this job is charged
            if calibration_tasks.requeue_lost(self.sessions, job_id, "worker process died"):
                self.submit_calibration(job_id)
        elif exc is not None:
            log.error("calibration %s raised in the pool: %r", job_id, exc)
            calibration_tasks.fail_unexpected(self.sessions, job_id, f"{type(exc).__name__}: {exc}")
        elif fut.result() == "retry":
            self.submit_calibration(job_id)
        elif fut.result() == "succeeded":  # send the re-analyses it queued (as the sweeper)
            try:
                tasks.sweep(self.sessions, self.settings, self.submit, skip=self.pending)
            except Exception:
                log.exception("sending the re-analyses after calibration %s failed", job_id)


def add_calibration_task(app: Any, max_attempts: int) -> Any:
    """Register the Celery task ``navhealth.calibrate`` (a job id in, retried while the job
    asks for it)."""

    @app.task(name=CALIBRATE, bind=True, max_retries=max_attempts)
    def calibrate_task(self: Any, job_id: str) -> str:
        outcome = calibration_tasks.run_calibration(job_id)
        if outcome == "retry":
            raise self.retry(countdown=min(30, 2 ** (self.request.retries or 0)))
        return outcome

    return calibrate_task


def send_calibrations_from_worker(app: Any) -> None:
    """In a Celery worker, after an analysis or identification: send the calibrations it
    queued (the sweeper sends any this misses)."""
    queue = app.conf.task_default_queue
    try:
        calibrations.send_new(
            tasks.context().sessions,
            lambda job_id: app.send_task(CALIBRATE, args=[job_id], queue=queue),
        )
    except Exception:
        log.exception("sending the queued calibrations failed")
