"""Readers for foreign flight-log formats, each mapping onto the in-memory :class:`FlightLog`.

PX4 ULog (:func:`read_ulog`), ArduPilot DataFlash (:func:`read_dataflash`), RTKLIB ``.pos`` +
IMU CSV + time tags in one ZIP (:func:`read_rtklib`) and KF-GINS text files in one ZIP
(:func:`read_kfgins`). :data:`ENTRIES` lists ``(format name, sniff, read)`` for
:data:`navhealth.flightlog.detect.READERS`. Units, frames and time bases: docs/formats.md.
"""

from __future__ import annotations

from . import dataflash, kfgins, rtklib, ulog
from .dataflash import read_dataflash
from .kfgins import read_kfgins
from .rtklib import read_rtklib
from .ulog import read_ulog

ENTRIES = [
    (ulog.FORMAT, ulog.sniff, ulog.read_ulog),
    (dataflash.FORMAT, dataflash.sniff, dataflash.read_dataflash),
    (rtklib.FORMAT, rtklib.sniff, rtklib.read_rtklib),
    (kfgins.FORMAT, kfgins.sniff, kfgins.read_kfgins),
]

__all__ = ["ENTRIES", "read_dataflash", "read_kfgins", "read_rtklib", "read_ulog"]
