"""The upload inspector: an upload's validation read, in processes of its own.

Reading a log parses all of it: an honest member near the expansion limit took the API
process to ~660 MiB above idle, and the parse held the GIL beside page rendering (issue 16
deliver 1). :class:`Inspector` runs :func:`navhealth.flightlog.inspection.inspect_log` in a
small :class:`navhealth.procpool.ProcessPool` (``NAVHEALTH_INSPECT_PROCESSES``, spawned at
the first upload, stopped with the app) and gets back a summary of a few hundred bytes.

What a user gets when an inspection does not finish (nothing is stored; the temp upload is
removed): 503 with ``Retry-After`` — the log is not known to be invalid, so a 422 would say
something the server does not know:

* the inspection outlived ``NAVHEALTH_INSPECT_TIMEOUT_S``: its process is killed,
  ``reason: "inspection_timeout"``;
* its process died (killed, out of memory) or ran out of memory (``MemoryError``, e.g. under
  ``NAVHEALTH_INSPECT_MAX_MEMORY_MB``): ``reason: "inspection_failed"``.

A process whose resident memory is past ``NAVHEALTH_INSPECT_RECYCLE_MB`` after an inspection
exits and is replaced, so one large log does not leave a large process behind.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from navhealth.config import Settings
from navhealth.errors import InvalidFlightLog, ServiceUnavailable
from navhealth.procpool import ProcessPool, TaskTimedOut, WorkerDied

from . import inspect_task

if TYPE_CHECKING:  # imported when first needed: importing this module stays light
    from navhealth.flightlog.inspection import InvalidLog, LogSummary
    from navhealth.flightlog.limits import Limits

log = logging.getLogger(__name__)

#: Retry-After [s] of a 503 for an inspection that timed out or whose process died
RETRY_AFTER_S = 30

#: ``inspect(path, limits, overrides)``: the validation read, wherever it runs
Inspect = Callable[[Path, "Limits", dict[str, str]], "LogSummary"]


def summary_of(result: LogSummary | InvalidLog) -> LogSummary:
    """The summary of a valid log; an invalid one raises its 422 (the problems as they are)."""
    from navhealth.flightlog.inspection import InvalidLog

    if isinstance(result, InvalidLog):
        raise InvalidFlightLog(
            f"invalid flight log: {len(result.problems)} problem(s)", problems=result.problems
        )
    return result


def inspect_inline(path: Path, limits: Limits, overrides: dict[str, str]) -> LogSummary:
    """The validation read in this process (the CLI's demo seeders: no server to protect)."""
    from navhealth.flightlog.inspection import inspect_log

    return summary_of(inspect_log(path, limits, overrides))


class Inspector:
    """A lazily started pool of inspection processes.

    Parameters
    ----------
    processes
        Most inspections at once (pool processes).
    timeout_s
        An inspection running longer has its process killed (503); 0: no limit.
    recycle_mb
        A process resident past this after an inspection is replaced; 0: never.
    max_memory_mb
        Address-space bound of each process (``RLIMIT_AS``); 0: none.
    task
        What a process runs (default :func:`navhealth.flights.inspect_task.run`; tests pass
        one that dies or hangs).
    """

    def __init__(
        self,
        processes: int,
        *,
        timeout_s: float,
        recycle_mb: float = 0.0,
        max_memory_mb: float = 0.0,
        task: Callable[..., LogSummary | InvalidLog] | None = None,
    ) -> None:
        self.processes, self.timeout_s = max(1, processes), timeout_s
        self.recycle_mb, self.max_memory_mb = recycle_mb, max_memory_mb
        self._task = task
        self._pool: ProcessPool | None = None
        self._lock = threading.Lock()
        self._closed = False

    @classmethod
    def from_settings(cls, settings: Settings, **kw: Any) -> Inspector:
        return cls(
            settings.inspect_processes,
            timeout_s=settings.inspect_timeout_s,
            recycle_mb=settings.inspect_recycle_mb,
            max_memory_mb=settings.inspect_max_memory_mb,
            **kw,
        )

    def _get_pool(self) -> ProcessPool:
        with self._lock:
            if self._closed:
                raise ServiceUnavailable(
                    "the server is stopping", reason="shutting_down", retry_after=RETRY_AFTER_S
                )
            if self._pool is None:
                self._pool = ProcessPool(
                    self.processes,
                    initializer=inspect_task.init,
                    initargs=(self.max_memory_mb,),
                    max_rss_kib=int(self.recycle_mb * 1024) or None,
                )
            return self._pool

    def pids(self) -> list[int]:
        """Process ids of the live inspection processes (none before the first upload)."""
        with self._lock:
            return [] if self._pool is None else self._pool.pids()

    def inspect(self, path: Path, limits: Limits, overrides: dict[str, str]) -> LogSummary:
        """Validate and summarise the log at ``path`` in an inspection process.

        Raises
        ------
        InvalidFlightLog
            422: the log is invalid (the same problems as an in-process read gives).
        ServiceUnavailable
            503: the inspection timed out, or its process died or ran out of memory.
        """
        pool = self._get_pool()
        task = self._task or inspect_task.run
        fut = pool.submit(task, str(path), limits, overrides, timeout_s=self.timeout_s)
        try:
            result = fut.result()
        except TaskTimedOut:
            log.warning("inspection of %s outlived %g s: killed", path.name, self.timeout_s)
            raise ServiceUnavailable(
                f"checking the upload took longer than {self.timeout_s:g} s "
                "(NAVHEALTH_INSPECT_TIMEOUT_S); nothing was stored, try again later",
                reason="inspection_timeout",
                retry_after=RETRY_AFTER_S,
            ) from None
        except (WorkerDied, MemoryError) as exc:
            log.warning("inspection of %s failed: %r", path.name, exc)
            raise ServiceUnavailable(
                "the process checking the upload "
                + ("ran out of memory" if isinstance(exc, MemoryError) else "died")
                + "; nothing was stored, try again later",
                reason="inspection_failed",
                retry_after=RETRY_AFTER_S,
            ) from None
        return summary_of(result)

    def close(self) -> None:
        """Stop the inspection processes (an inspection still running answers 503)."""
        with self._lock:
            self._closed = True
            pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown()
