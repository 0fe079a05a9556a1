"""What an inspection process runs; imports nothing at module level.

The pool pickles these functions by reference, so the inspection process imports this module
by name: it holds no web code (the API side, :mod:`navhealth.flights.inspector`, imports the
settings, the HTTP errors and FastAPI), and the reader is imported inside the functions.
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
