"""What the service needs to know about an uploaded log, read where memory may be spent.

:func:`inspect_log` validates a log with :func:`navhealth.flightlog.read_any` and keeps only
what registering the upload needs (the manifest's identifying fields, the duration, the
format): a few hundred bytes that cross a process boundary, where the parsed arrays of a large
log would not. The service runs it in a separate process (:mod:`navhealth.flights.inspector`),
so the API process never holds a parsed log (issue 16 deliver 1).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .detect import detect_format, read_any
from .errors import FlightLogError
from .limits import DEFAULT_LIMITS, Limits


@dataclass(frozen=True)
class LogSummary:
    """A valid log's identifying fields (``manifest``), its length and its format.

    ``pid`` and ``peak_rss_kib`` say which process read it and its peak resident memory
    then (``VmHWM``; None where ``/proc`` is absent).
    """

    tail: str
    flight_id: str
    start_utc: str
    aircraft_type: str | None
    imu_serial: str | None
    gnss_serial: str | None
    duration_s: float
    format: str
    pid: int
    peak_rss_kib: int | None = None


@dataclass(frozen=True)
class InvalidLog:
    """An invalid log: ``problems`` as :meth:`FlightLogError.to_json` gives them.

    Returned, not raised, by :func:`inspect_log`: a ``FlightLogError`` does not survive
    pickling (its constructor takes the problems, not the message).
    """

    problems: list[dict[str, Any]]
    pid: int


def inspect_log(
    path: str | Path,
    limits: Limits = DEFAULT_LIMITS,
    overrides: dict[str, str] | None = None,
) -> LogSummary | InvalidLog:
    """Validate the log at ``path`` and summarise it.

    Parameters
    ----------
    path
        The uploaded file.
    limits
        The reader's limits (the API's: :func:`navhealth.flightlog.limits.for_upload`).
    overrides
        ``tail``, ``flight_id``, ``start_utc`` for formats that lack them (``read_any``).

    Returns
    -------
    LogSummary or InvalidLog
        The summary of a valid log, or every problem of an invalid one.
    """
    o = overrides or {}
    try:
        log = read_any(
            path,
            limits=limits,
            tail=o.get("tail"),
            flight_id=o.get("flight_id"),
            start_utc=o.get("start_utc"),
        )
    except FlightLogError as exc:
        return InvalidLog(exc.to_json(), os.getpid())
    m = log.manifest
    return LogSummary(
        tail=m.tail,
        flight_id=m.flight_id,
        start_utc=m.start_utc,
        aircraft_type=m.aircraft_type,
        imu_serial=m.imu_serial,
        gnss_serial=m.gnss_serial,
        duration_s=float(log.duration_s),
        format=detect_format(path) or "unknown",
        pid=os.getpid(),
        peak_rss_kib=peak_rss_kib(),
    )


def limit_memory(max_memory_mb: float) -> None:
    """Bound this process's address space (``RLIMIT_AS``) to ``max_memory_mb`` (0: no bound).

    A read past it fails with ``MemoryError`` in this process instead of waking the kernel's
    OOM killer on the host (an inspection process's initializer).
    """
    if max_memory_mb > 0:
        import resource

        cap = int(max_memory_mb * (1 << 20))
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))


def peak_rss_kib() -> int | None:
    """This process's peak resident memory (``VmHWM``) [KiB]; None where ``/proc`` is absent."""
    return _proc_status_kib("VmHWM")


def rss_kib() -> int | None:
    """This process's resident memory now (``VmRSS``) [KiB]; None where ``/proc`` is absent."""
    return _proc_status_kib("VmRSS")


def _proc_status_kib(field: str) -> int | None:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
    except OSError:
        pass
    return None
