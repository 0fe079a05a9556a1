"""One entry point for every supported input format, chosen by content (not by file name).

Format v1 is a ZIP whose members include ``manifest.json``. Readers for other formats (PX4
ULog, ArduPilot DataFlash, RTKLIB ``.pos`` + IMU CSV, KF-GINS text) register a sniffer and a
reader in :data:`READERS`; :func:`read_any` tries them in order.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

from ._zipguard import ZIP_ERRORS, directory_problem
from .errors import FlightLogError, Problem
from .identifiers import manifest_problems
from .limits import DEFAULT_LIMITS, Limits
from .log import FlightLog
from .reader import read_flightlog
from .units import log_unit_evidence, with_unit_warnings

#: (name, sniff(head_bytes, path) -> bool, read(path_or_bytes, limits) -> FlightLog)
Sniffer = Callable[[bytes, Path | None], bool]
Reader = Callable[[Path | bytes, Limits], FlightLog]


def _is_v1(head: bytes, path: Path | None) -> bool:
    if not head.startswith(b"PK"):
        return False
    try:
        src: Path | BinaryIO = path if path is not None else io.BytesIO(head)
        with open(src, "rb") if isinstance(src, Path) else contextlib.nullcontext(src) as fh:
            if directory_problem(fh, DEFAULT_LIMITS) is not None:
                return True  # too many entries: the v1 reader says so without walking them
        with zipfile.ZipFile(src) as zf:
            return "manifest.json" in zf.namelist()
    except ZIP_ERRORS:
        return True  # a broken ZIP is reported by the v1 reader, with its reason


def _read_v1(source: Path | bytes, limits: Limits, truth: bool = True) -> FlightLog:
    return read_flightlog(source, limits=limits, truth=truth)


READERS: list[tuple[str, Sniffer, Reader]] = [("navhealth.flightlog/1", _is_v1, _read_v1)]


def _register_foreign() -> None:
    from .readers import ENTRIES

    READERS.extend(ENTRIES)


_register_foreign()


def detect_format(source: str | Path | bytes) -> str | None:
    """Name of the format of ``source`` (by content), or None when no reader recognises it."""
    path, head = _head(source)
    for name, sniff, _ in READERS:
        if sniff(head, path):
            return name
    return None


def _head(source: str | Path | bytes) -> tuple[Path | None, bytes]:
    if isinstance(source, bytes):
        return None, source
    path = Path(source)
    with path.open("rb") as f:
        return path, f.read(1 << 16) if path.stat().st_size > (1 << 20) else f.read()


def read_any(
    source: str | Path | bytes,
    *,
    tail: str | None = None,
    flight_id: str | None = None,
    start_utc: str | None = None,
    limits: Limits = DEFAULT_LIMITS,
    truth: bool = True,
) -> FlightLog:
    """Read a flight log of any supported format, detected by content.

    Parameters
    ----------
    source : path or bytes
        The uploaded file.
    tail, flight_id, start_utc : str, optional
        Values for formats that lack them (they never override what a v1 manifest says;
        a conflicting value is an error).
    truth : bool
        Read a v1 log's ``truth.csv`` (simulated flights); ``False`` skips the member unread
        (analysis never uses it: it is a large share of a simulated log's bytes).

    Raises
    ------
    FlightLogError
        When the format is not recognised or the log is invalid (every problem listed).
    """
    path, head = _head(source)
    if not head:  # no reader's "unrecognised format": there is nothing to recognise
        raise FlightLogError(
            [Problem(None, None, None, "empty file (0 bytes)")],
            str(path) if path is not None else None,
        )
    data: Path | bytes = path if path is not None else head
    for name, sniff, read in READERS:
        if sniff(head, path):
            # only format v1 carries truth; the others' readers have nothing to skip
            log = read(data, limits) if read is not _read_v1 else _read_v1(data, limits, truth)
            if "source_format" not in log.manifest.extra:  # the report names the format
                extra = dict(log.manifest.extra, source_format=name)
                log = dataclasses.replace(
                    log, manifest=dataclasses.replace(log.manifest, extra=extra)
                )
            log = _apply_overrides(log, tail=tail, flight_id=flight_id, start_utc=start_utc)
            problems = manifest_problems(log.manifest)  # every format, and the overrides
            if name != READERS[0][0]:  # the v1 reader checks its units itself
                units = log_unit_evidence(log)
                problems += [Problem(None, None, None, e) for e in units.errors]
                log = with_unit_warnings(log, units.warnings)
            if problems:
                raise FlightLogError(problems, str(path) if path is not None else None)
            return log
    raise FlightLogError(
        [
            Problem(
                None,
                None,
                None,
                "unrecognised file format: expected a NavHealth flight log v1 (ZIP with "
                "manifest.json)" + "".join(f", {n}" for n, _, _ in READERS[1:]),
            )
        ]
    )


def _apply_overrides(log: FlightLog, **given: str | None) -> FlightLog:
    m = log.manifest
    changes: dict[str, Any] = {}
    problems = []
    for key, value in given.items():
        if value is None:
            continue
        current = getattr(m, key)
        if current and current != value and not m.extra.get(f"{key}_defaulted"):
            problems.append(
                Problem("manifest.json", None, key, f"is {current!r} but the upload says {value!r}")
            )
        else:
            changes[key] = value
    if problems:
        raise FlightLogError(problems)
    if not changes:
        return log
    return dataclasses.replace(log, manifest=dataclasses.replace(m, **changes))
