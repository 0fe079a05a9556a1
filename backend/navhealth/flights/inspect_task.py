"""What an inspection process runs; imports nothing at module level.

The pool pickles these functions by reference, so the API process imports this module and the
inspection process imports it again: the reader (numpy, numba) is imported inside the
functions, so it is loaded only where a log is read, and the inspection process loads no web
code (:mod:`navhealth.flights.inspector` keeps that side).
"""

from __future__ import annotations

from typing import Any


def init(max_memory_mb: float) -> None:
    """Pool initializer: bound the address space, then load the reader before the first log."""
    from navhealth.flightlog.inspection import limit_memory

    limit_memory(max_memory_mb)


def run(path: str, limits: Any, overrides: dict[str, str]) -> Any:
    """:func:`navhealth.flightlog.inspection.inspect_log` (a ``LogSummary`` or ``InvalidLog``)."""
    from navhealth.flightlog.inspection import inspect_log

    return inspect_log(path, limits, overrides)
