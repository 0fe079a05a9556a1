"""The in-server job runner (``NAVHEALTH_QUEUE=local``) on :class:`navhealth.procpool.ProcessPool`.

A job is charged an attempt only for its own crash (issue 16 M5): a pool process that dies
costs the job it was running and nothing else; an analysis that outlives
``NAVHEALTH_JOB_TIMEOUT_S`` has its process killed and is charged like a crash (M6); jobs
interrupted by the server's own stop or death are queued again uncounted — at shutdown, and at
the next start for a server that was killed. A server proves it is alive by holding an
exclusive ``flock`` on ``<data dir>/runners/<runner id>.lock`` (the kernel releases it however
the process ends).
"""

from __future__ import annotations

import logging
import os
import secrets
import socket
import threading
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from navhealth.config import Settings
from navhealth.fleet import identify_tasks
from navhealth.flights import tasks
from navhealth.flights.interrupted import LOCAL_TAG, release_interrupted
from navhealth.procpool import ProcessPool, TaskTimedOut, WorkerDied
from navhealth.worker_calibrations import CalibrationPool

log = logging.getLogger(__name__)
#: identification job ids (``navhealth.fleet.models.IdentificationJob``) begin so
IDENT_PREFIX = "idj_"


def _pool_init(settings_json: str, runner_tag: str) -> None:
    settings = Settings.model_validate_json(settings_json)
    logging.basicConfig(level=logging.INFO)
    tasks.init_context(settings, runner_tag)
    if settings.warmup:
        log.info("pool process %d warmed up in %.1f s", os.getpid(), tasks.warm_up())


def _pool_run(job_id: str) -> str:
    return tasks.run_job(job_id)


def _pool_ident_step(job_id: str) -> identify_tasks.StepOutcome:
    return identify_tasks.run_step(job_id)


def _pool_ident_curve(job_id: str, spec: dict[str, Any]) -> str:
    return identify_tasks.run_curve(job_id, spec)


def _lost_reason(exc: BaseException | None) -> str:
    """Why a pool task ended without a result: its timeout, or its process's death."""
    return str(exc) if isinstance(exc, TaskTimedOut) else "worker process died"


class RunnerLock:
    """``<data dir>/runners/<id>.lock``, flock-ed for the life of a runner."""

    def __init__(self, data_dir: Path, runner_id: str) -> None:
        import fcntl

        self.dir = Path(data_dir) / "runners"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.path = self.dir / f"{runner_id}.lock"
        self._fh = open(self.path, "a+")  # noqa: SIM115 - held until release()
        fcntl.flock(self._fh, fcntl.LOCK_EX | fcntl.LOCK_NB)

    def dead(self, runner_id: str) -> bool:
        """Whether runner ``runner_id`` (of this data directory) is gone; removes its lock."""
        import fcntl

        path = self.dir / f"{runner_id}.lock"
        if path == self.path:
            return False
        try:
            fh = open(path, "a+")  # noqa: SIM115
        except OSError:
            return True
        with fh:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return False  # another live server on this data directory
            path.unlink(missing_ok=True)
            return True

    def release(self) -> None:
        self.path.unlink(missing_ok=True)
        self._fh.close()

    def remove_dead(self) -> None:
        """Remove the lock files dead runners left (the ones their jobs did not name)."""
        for path in self.dir.glob("*.lock"):
            self.dead(path.stem)


class LocalRunner(CalibrationPool):
    """The server's own process pool (spawned processes, sized to the CPUs).

    Parameters
    ----------
    settings, sessions
        The service's settings and units of work.
    job_fn
        What a pool process runs for an analysis job id (tests pass a poison job).
    ident_step_fn, ident_curve_fn
        What it runs for an identification's step and per-flight task (likewise).
    """

    name = "local"

    def __init__(
        self,
        settings: Settings,
        sessions: sessionmaker[Session],
        *,
        job_fn: Any = _pool_run,
        ident_step_fn: Any = _pool_ident_step,
        ident_curve_fn: Any = _pool_ident_curve,
    ) -> None:
        self.settings, self.sessions, self._job_fn = settings, sessions, job_fn
        self._ident_step_fn, self._ident_curve_fn = ident_step_fn, ident_curve_fn
        self.runner_id = secrets.token_hex(6)
        self.tag = f"{LOCAL_TAG[1:]}{self.runner_id}"
        self._host = socket.gethostname()[:40]
        self._lock = threading.RLock()
        self._inflight: dict[str, Future[Any]] = {}  # job id -> its (first) pool future
        self._closed = False
        self._runner_lock = RunnerLock(settings.data_dir, self.runner_id)
        self._pool = ProcessPool(
            settings.pool_size,
            initializer=_pool_init,
            initargs=(settings.model_dump_json(), self.tag),
        )

    def pids(self) -> list[int]:
        """Process ids of the pool's workers (tests kill one)."""
        return self._pool.pids()

    def pid_of(self, job_id: str) -> int | None:
        """The pool process running ``job_id`` (None when queued or not ours)."""
        with self._lock:
            fut = self._inflight.get(job_id)
        return None if fut is None else self._pool.pid_of(fut)

    def pending(self, job_id: str) -> bool:
        with self._lock:
            return job_id in self._inflight

    def recover_interrupted(self) -> list[str]:
        """Queue again, uncounted, the jobs a dead server on this host and data dir was running.

        Returns the ids; the sweeper sends them.
        """

        def gone(host: str, runner_id: str) -> bool:
            return host == self._host and self._runner_lock.dead(runner_id)

        released = release_interrupted(self.sessions, "server restart", gone)
        self._runner_lock.remove_dead()
        return released

    def submit(self, job_id: str) -> None:
        timeout = self._timeout()
        with self._lock:
            if self._closed or job_id in self._inflight:
                return
            fut = self._pool.submit(self._job_fn, job_id, timeout_s=timeout)
            self._inflight[job_id] = fut
        fut.add_done_callback(lambda f: self._done(job_id, f))

    def _done(self, job_id: str, fut: Future[str]) -> None:
        self._release(job_id)
        if fut.cancelled() or self._closed:
            return  # shutting down: close() gives the running jobs back
        exc = fut.exception()
        if isinstance(exc, TaskTimedOut):
            log.warning("job %s %s; its pool process was killed", job_id, exc)
            if tasks.requeue_lost(self.sessions, job_id, str(exc)):
                self.submit(job_id)
        elif isinstance(exc, WorkerDied):
            log.warning("job %s: %s", job_id, exc)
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
            fut = self._pool.submit(self._ident_step_fn, job_id, timeout_s=self._timeout())
            self._inflight[job_id] = fut
        fut.add_done_callback(lambda f: self._ident_step_done(job_id, f))

    def _ident_step_done(self, job_id: str, fut: Future[Any]) -> None:
        if fut.cancelled() or self._closed:
            self._release(job_id)
            return
        exc = fut.exception()
        if isinstance(exc, BrokenProcessPool):  # a crash or timeout of its own: an attempt
            self._release(job_id)
            if identify_tasks.requeue_lost(self.sessions, job_id, _lost_reason(exc)):
                self.submit_identification(job_id)
            return
        if exc is not None:
            self._release(job_id)
            log.error("identification %s raised in the pool: %r", job_id, exc)
            identify_tasks.fail_unexpected(self.sessions, job_id, f"{type(exc).__name__}: {exc}")
            return
        outcome = fut.result()
        if outcome.kind != "fanout":
            self._release(job_id)
            if outcome.kind == "succeeded":  # an adopted model queues its calibrations
                self._send_calibrations()
                try:  # and the re-analyses of the unit's flights (as the sweeper would)
                    tasks.sweep(self.sessions, self.settings, self.submit, skip=self.pending)
                except Exception:
                    log.exception("sending the re-analyses after identification %s failed", job_id)
            return
        left = [len(outcome.specs)]
        lost: list[str | None] = [None]

        def one_done(f: Future[Any]) -> None:
            if not f.cancelled() and isinstance(f.exception(), BrokenProcessPool):
                lost[0] = _lost_reason(f.exception())
            elif not f.cancelled() and f.exception() is not None:
                log.error("identification task of %s raised: %r", job_id, f.exception())
            with self._lock:
                left[0] -= 1
                last = left[0] == 0
            if last:
                self._release(job_id)
                if self._closed:  # the sweeper resumes it at the next start
                    return
                if lost[0] is None or identify_tasks.requeue_lost(self.sessions, job_id, lost[0]):
                    self.submit_identification(job_id)  # resumes from the stored curves

        for spec in outcome.specs:
            self._pool.submit(
                self._ident_curve_fn, job_id, spec, timeout_s=self._timeout()
            ).add_done_callback(one_done)

    def _timeout(self) -> float | None:
        """Every pool task's bound: an identification's step and each of its per-flight
        re-filterings have the analysis's ``NAVHEALTH_JOB_TIMEOUT_S`` (issue 16 M6)."""
        return self.settings.job_timeout_s or None

    def _release(self, job_id: str) -> None:
        with self._lock:
            self._inflight.pop(job_id, None)

    def healthy(self) -> tuple[bool, str]:
        return (not self._closed, f"local pool of {self.settings.pool_size}")

    def close(self) -> None:
        """Stop the pool's processes and queue their analyses again, uncounted."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            identifications = [j for j in self._inflight if j.startswith(IDENT_PREFIX)]
        self._pool.shutdown()
        try:
            release_interrupted(
                self.sessions, "server shutdown", lambda _h, rid: rid == self.runner_id
            )
            identify_tasks.release_interrupted(self.sessions, identifications, "server shutdown")
        except Exception:  # the next start recovers them (the lock is released below)
            log.exception("jobs interrupted by the shutdown not released")
        self._runner_lock.release()
